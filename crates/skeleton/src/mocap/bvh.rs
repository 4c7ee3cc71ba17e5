//! BVH (Biovision hierarchy): any skeleton; units chosen by [`BvhUnits`].
//!
//! Conventions: a joint's local transform is `translate(offset + position channels) · R`, where
//! `R` is the product of its rotation channels in the order listed (`Zrotation Yrotation
//! Xrotation` ⇒ `R = Rz·Ry·Rx`), angles in degrees. End sites become joints named
//! `<parent>_end`.

use std::path::Path;

use nalgebra::{Rotation3, Vector3};

use super::{axis_rotation, read_text, JointMotion, MocapError};
use crate::Joint;

/// The length unit of a BVH file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BvhUnits {
    /// Guess from the rest-pose height (see [`guess_units`]).
    Auto,
    /// Metres per file unit.
    Scale(f64),
}

/// One CMU length unit: 1/0.45 inch = 0.056444 m (DATA.md).
pub const CMU_UNIT_M: f64 = 0.0254 / 0.45;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Channel {
    Position(usize),
    Rotation(usize),
}

#[derive(Debug, Clone)]
struct BvhJoint {
    name: String,
    parent: Option<usize>,
    offset: Vector3<f64>,
    channels: Vec<Channel>,
    /// Whether the position channels hold the whole translation (replacing OFFSET) rather
    /// than a displacement added to it; see [`translation_replaces_offset`].
    replaces_offset: bool,
}

/// A parsed BVH file: hierarchy plus raw channel values.
#[derive(Debug, Clone)]
pub struct Bvh {
    joints: Vec<BvhJoint>,
    frame_time: f64,
    values: Vec<Vec<f64>>,
}

struct Tokens<'a> {
    path: &'a Path,
    items: Vec<(usize, &'a str)>,
    pos: usize,
}

impl<'a> Tokens<'a> {
    fn new(path: &'a Path, text: &'a str) -> Self {
        let items = text
            .lines()
            .enumerate()
            .flat_map(|(i, l)| l.split_whitespace().map(move |t| (i + 1, t)))
            .collect();
        Tokens {
            path,
            items,
            pos: 0,
        }
    }

    fn line(&self) -> Option<usize> {
        self.items
            .get(self.pos.min(self.items.len().saturating_sub(1)))
            .map(|t| t.0)
    }

    fn err(&self, msg: impl Into<String>) -> MocapError {
        MocapError::new(self.path, self.line(), msg)
    }

    fn next(&mut self) -> Result<&'a str, MocapError> {
        let t = self
            .items
            .get(self.pos)
            .map(|t| t.1)
            .ok_or_else(|| self.err("unexpected end of file"))?;
        self.pos += 1;
        Ok(t)
    }

    fn peek(&self) -> Option<&'a str> {
        self.items.get(self.pos).map(|t| t.1)
    }

    fn expect(&mut self, want: &str) -> Result<(), MocapError> {
        let got = self.next()?;
        if got.eq_ignore_ascii_case(want) {
            Ok(())
        } else {
            self.pos -= 1;
            Err(self.err(format!("expected {want:?}, found {got:?}")))
        }
    }

    fn number(&mut self) -> Result<f64, MocapError> {
        let t = self.next()?;
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => {
                self.pos -= 1;
                Err(self.err(format!("expected a number, found {t:?}")))
            }
        }
    }
}

impl Bvh {
    /// Reads a BVH file.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, MocapError> {
        let path = path.as_ref();
        Self::parse(path, &read_text(path)?)
    }

    /// Parses BVH text; `path` only names the source in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self, MocapError> {
        let mut t = Tokens::new(path, text);
        t.expect("HIERARCHY")?;
        let mut joints = Vec::new();
        let keyword = t.next()?;
        if !keyword.eq_ignore_ascii_case("ROOT") {
            return Err(t.err(format!("expected ROOT, found {keyword:?}")));
        }
        parse_joint(&mut t, &mut joints, None)?;
        t.expect("MOTION")?;
        t.expect("Frames:")?;
        let frames = t.number()?;
        if frames < 0.0 || frames.fract() != 0.0 {
            return Err(t.err(format!("Frames: {frames} is not a whole number")));
        }
        t.expect("Frame")?;
        t.expect("Time:")?;
        let frame_time = t.number()?;
        if frame_time <= 0.0 {
            return Err(t.err(format!("Frame Time: {frame_time} must be positive")));
        }
        let per_frame: usize = joints.iter().map(|j: &BvhJoint| j.channels.len()).sum();
        // The header's count is not trusted for the allocation: each value takes at least two
        // characters of the text ("0 "), so a count beyond that is a damaged file whose values
        // run out below (an error naming the frame), not a reason to reserve terabytes.
        let fits = text.len() / (2 * per_frame.max(1)) + 1;
        let mut values = Vec::with_capacity((frames as usize).min(fits));
        for f in 0..frames as usize {
            let mut row = Vec::with_capacity(per_frame);
            for _ in 0..per_frame {
                row.push(t.number().map_err(|e| MocapError {
                    message: format!("frame {f}: {}", e.message),
                    ..e
                })?);
            }
            values.push(row);
        }
        if t.peek().is_some() {
            return Err(t.err(format!(
                "more values than {} frames × {per_frame} channels",
                frames as usize
            )));
        }
        let mut k = 0;
        for j in &mut joints {
            j.replaces_offset = translation_replaces_offset(j, k, &values);
            k += j.channels.len();
        }
        Ok(Bvh {
            joints,
            frame_time,
            values,
        })
    }

    /// Joint names in file order (end sites included as `<parent>_end`).
    pub fn names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Frames per second.
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// Rest-pose joint positions (all channels zero), file units.
    pub fn rest_pose(&self) -> Vec<Joint> {
        let mut out: Vec<Joint> = Vec::with_capacity(self.joints.len());
        for j in &self.joints {
            let base = j.parent.map_or(Joint::zeros(), |p| out[p]);
            out.push(base + j.offset);
        }
        out
    }

    /// Forward kinematics for every frame, scaled to metres.
    pub fn to_motion(&self, units: BvhUnits, source: &str) -> JointMotion {
        let scale = match units {
            BvhUnits::Scale(s) => s,
            BvhUnits::Auto => guess_units(&self.rest_pose()),
        };
        let mut positions = Vec::with_capacity(self.values.len());
        let mut orientations = Vec::with_capacity(self.values.len());
        for row in &self.values {
            let (p, r) = self.pose(row);
            positions.push(p.into_iter().map(|v| v * scale).collect());
            orientations.push(r);
        }
        JointMotion {
            source: source.to_string(),
            names: self.names(),
            parents: self.joints.iter().map(|j| j.parent).collect(),
            fps: self.fps(),
            positions,
            orientations,
            rest: self.rest_pose().into_iter().map(|v| v * scale).collect(),
        }
    }

    fn pose(&self, row: &[f64]) -> (Vec<Joint>, Vec<Rotation3<f64>>) {
        let n = self.joints.len();
        let mut pos: Vec<Joint> = Vec::with_capacity(n);
        let mut rot: Vec<Rotation3<f64>> = Vec::with_capacity(n);
        let mut k = 0;
        for j in &self.joints {
            let mut translation = j.offset;
            let mut local = Rotation3::identity();
            for ch in &j.channels {
                match *ch {
                    Channel::Position(axis) if j.replaces_offset => translation[axis] = row[k],
                    Channel::Position(axis) => translation[axis] += row[k],
                    Channel::Rotation(axis) => local *= axis_rotation(axis, row[k]),
                }
                k += 1;
            }
            let (p, r) = match j.parent {
                Some(parent) => (pos[parent] + rot[parent] * translation, rot[parent] * local),
                None => (translation, local),
            };
            pos.push(p);
            rot.push(r);
        }
        (pos, rot)
    }
}

/// BVH writers disagree on what a joint's position channels mean: a displacement added to the
/// joint's OFFSET (CMU, ReActIdle's root), or the whole translation with the OFFSET only its
/// rest value (Blender's export of every joint's channels, Axis Neuron, ACCAD's root, whose
/// channels hold the hips' height). The file tells which: the channels of a joint that replaces
/// its offset stay near that offset, so the offset-added reading would double every bone. The
/// joint (its first channel at `first` in each row) replaces its offset when its position
/// channels are on average nearer the offset than zero; ties (a zero offset) add, as before.
fn translation_replaces_offset(j: &BvhJoint, first: usize, values: &[Vec<f64>]) -> bool {
    let (mut to_offset, mut to_zero) = (0.0, 0.0);
    for row in values {
        for (c, ch) in j.channels.iter().enumerate() {
            if let Channel::Position(axis) = *ch {
                let v = row[first + c];
                to_offset += (v - j.offset[axis]).abs();
                to_zero += v.abs();
            }
        }
    }
    to_offset < to_zero
}

fn parse_joint(
    t: &mut Tokens,
    joints: &mut Vec<BvhJoint>,
    parent: Option<usize>,
) -> Result<(), MocapError> {
    let name = t.next()?.to_string();
    t.expect("{")?;
    t.expect("OFFSET")?;
    let offset = Vector3::new(t.number()?, t.number()?, t.number()?);
    let mut channels = Vec::new();
    if t.peek().is_some_and(|s| s.eq_ignore_ascii_case("CHANNELS")) {
        t.next()?;
        let count = t.number()?;
        if !(0.0..=6.0).contains(&count) || count.fract() != 0.0 {
            return Err(t.err(format!("joint {name}: CHANNELS {count} must be 0..6")));
        }
        for _ in 0..count as usize {
            let c = t.next()?;
            let axis = match c.chars().next().map(|ch| ch.to_ascii_lowercase()) {
                Some('x') => 0,
                Some('y') => 1,
                Some('z') => 2,
                _ => return Err(t.err(format!("joint {name}: unknown channel {c:?}"))),
            };
            let lower = c.to_ascii_lowercase();
            channels.push(if lower.ends_with("position") {
                Channel::Position(axis)
            } else if lower.ends_with("rotation") {
                Channel::Rotation(axis)
            } else {
                return Err(t.err(format!("joint {name}: unknown channel {c:?}")));
            });
        }
    }
    let index = joints.len();
    joints.push(BvhJoint {
        name: name.clone(),
        parent,
        offset,
        channels,
        replaces_offset: false,
    });
    loop {
        let keyword = t.next()?;
        if keyword == "}" {
            return Ok(());
        } else if keyword.eq_ignore_ascii_case("JOINT") {
            parse_joint(t, joints, Some(index))?;
        } else if keyword.eq_ignore_ascii_case("End") {
            t.expect("Site")?;
            t.expect("{")?;
            t.expect("OFFSET")?;
            let offset = Vector3::new(t.number()?, t.number()?, t.number()?);
            t.expect("}")?;
            joints.push(BvhJoint {
                name: format!("{name}_end"),
                parent: Some(index),
                offset,
                channels: Vec::new(),
                replaces_offset: false,
            });
        } else {
            t.pos -= 1;
            return Err(t.err(format!(
                "joint {name}: expected JOINT, End Site or }}, found {keyword:?}"
            )));
        }
    }
}

/// Metres per file unit, guessed from the rest pose's vertical extent h (file units), taking
/// a standing person to be 1.0–2.5 m tall: h in 0.8–2.5 ⇒ metres; 20–45 ⇒ CMU units
/// (1/0.45 inch); 45–80 ⇒ inches; 80–250 ⇒ centimetres; 800–2500 ⇒ millimetres;
/// anything else ⇒ metres.
pub fn guess_units(rest: &[Joint]) -> f64 {
    let (lo, hi) = rest.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p.y), hi.max(p.y))
    });
    let h = hi - lo;
    if (20.0..45.0).contains(&h) {
        CMU_UNIT_M
    } else if (45.0..80.0).contains(&h) {
        0.0254
    } else if (80.0..=250.0).contains(&h) {
        0.01
    } else if (800.0..=2500.0).contains(&h) {
        0.001
    } else {
        1.0
    }
}
