//! DeepMimic humanoid clips: a character file (`char_humanoid3d.txt`: joints, parents, attach
//! offsets, joint types) and motion files (`humanoid3d_*.txt`: rows of `[dt, root position (3),
//! root quaternion (w, x, y, z), then per joint a quaternion (spherical) or one angle in radians
//! about the local z axis (revolute)]`). Y up, metres, the character faces +x.
//!
//! DeepMimic has no toe joints: the reader adds `right_toe` / `left_toe` at
//! [`TOE_OFFSET`] in the ankle's frame, the ball of the foot box the character file defines
//! (box centre x = 0.045, half length 0.0885, bottom at y = −0.05).

use std::path::Path;

use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use super::{read_text, JointMotion, MocapError};
use crate::Joint;

/// Toe-ball position in the ankle's frame, metres: forward along +x, a little above the sole.
pub const TOE_OFFSET: [f64; 3] = [0.105, -0.03, 0.0];

#[derive(Deserialize)]
struct CharFile {
    #[serde(rename = "Skeleton")]
    skeleton: SkeletonDef,
}

#[derive(Deserialize)]
struct SkeletonDef {
    #[serde(rename = "Joints")]
    joints: Vec<JointDef>,
}

#[derive(Deserialize)]
struct JointDef {
    #[serde(rename = "Name")]
    name: String,
    #[serde(rename = "Type")]
    kind: String,
    #[serde(rename = "Parent")]
    parent: i64,
    #[serde(rename = "AttachX")]
    x: f64,
    #[serde(rename = "AttachY")]
    y: f64,
    #[serde(rename = "AttachZ")]
    z: f64,
}

#[derive(Deserialize)]
struct MotionFile {
    #[serde(rename = "Frames")]
    frames: Vec<Vec<f64>>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Root,
    Spherical,
    Revolute,
    Fixed,
}

/// The DeepMimic character: joint tree and attach offsets.
#[derive(Debug, Clone)]
pub struct Character {
    names: Vec<String>,
    parents: Vec<Option<usize>>,
    offsets: Vec<Vector3<f64>>,
    kinds: Vec<Kind>,
}

impl Character {
    /// Reads `char_humanoid3d.txt` (or another character file of the same format).
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, MocapError> {
        let path = path.as_ref();
        let file: CharFile = serde_json::from_str(&read_text(path)?).map_err(|e| {
            MocapError::new(
                path,
                Some(e.line()),
                format!("not a DeepMimic character file: {e}"),
            )
        })?;
        let mut c = Character {
            names: vec![],
            parents: vec![],
            offsets: vec![],
            kinds: vec![],
        };
        for (i, j) in file.skeleton.joints.iter().enumerate() {
            let parent = match j.parent {
                -1 => None,
                p if p >= 0 && (p as usize) < i => Some(p as usize),
                p => {
                    return Err(MocapError::new(
                        path,
                        None,
                        format!("joint {}: parent {p} must precede it", j.name),
                    ))
                }
            };
            let kind = match (j.kind.as_str(), parent) {
                (_, None) => Kind::Root,
                ("spherical", _) => Kind::Spherical,
                ("revolute", _) => Kind::Revolute,
                ("fixed", _) => Kind::Fixed,
                (other, _) => {
                    return Err(MocapError::new(
                        path,
                        None,
                        format!("joint {}: unknown type {other:?}", j.name),
                    ))
                }
            };
            c.names.push(j.name.clone());
            c.parents.push(parent);
            c.offsets.push(Vector3::new(j.x, j.y, j.z));
            c.kinds.push(kind);
        }
        if c.names.is_empty() {
            return Err(MocapError::new(path, None, "no joints"));
        }
        Ok(c)
    }

    /// Values per motion row: dt + root position and quaternion + the joints' rotations.
    fn row_len(&self) -> usize {
        1 + self
            .kinds
            .iter()
            .map(|k| match k {
                Kind::Root => 7,
                Kind::Spherical => 4,
                Kind::Revolute => 1,
                Kind::Fixed => 0,
            })
            .sum::<usize>()
    }

    /// Reads a motion clip and runs forward kinematics; the frame rate comes from the rows' dt.
    pub fn read_motion(&self, path: impl AsRef<Path>) -> Result<JointMotion, MocapError> {
        let path = path.as_ref();
        let file: MotionFile = serde_json::from_str(&read_text(path)?).map_err(|e| {
            MocapError::new(
                path,
                Some(e.line()),
                format!("not a DeepMimic motion file: {e}"),
            )
        })?;
        let want = self.row_len();
        let mut names = self.names.clone();
        let mut parents = self.parents.clone();
        let toes: Vec<(usize, String)> = ["right", "left"]
            .iter()
            .filter_map(|side| {
                self.names
                    .iter()
                    .position(|n| *n == format!("{side}_ankle"))
                    .map(|a| (a, format!("{side}_toe")))
            })
            .collect();
        for (ankle, name) in &toes {
            names.push(name.clone());
            parents.push(Some(*ankle));
        }
        let mut positions = Vec::with_capacity(file.frames.len());
        let mut orientations = Vec::with_capacity(file.frames.len());
        let mut dt_sum = 0.0;
        for (f, row) in file.frames.iter().enumerate() {
            if row.len() != want {
                return Err(MocapError::new(
                    path,
                    None,
                    format!(
                        "frame {f}: {} values, the character needs {want}",
                        row.len()
                    ),
                ));
            }
            if let Some(i) = row.iter().position(|v| !v.is_finite()) {
                return Err(MocapError::new(
                    path,
                    None,
                    format!("frame {f}: value {i} is not finite"),
                ));
            }
            dt_sum += row[0];
            let (mut p, mut r) = self.pose(&row[1..]);
            for (ankle, _) in &toes {
                p.push(p[*ankle] + r[*ankle] * Vector3::from(TOE_OFFSET));
                r.push(r[*ankle]);
            }
            positions.push(p);
            orientations.push(r);
        }
        // The last row's dt is the loop's wrap-around step; average the others.
        let steps = file.frames.len().saturating_sub(1).max(1);
        let last_dt = file.frames.last().map_or(0.0, |r| r[0]);
        let mean_dt = if file.frames.len() > 1 {
            (dt_sum - last_dt) / steps as f64
        } else {
            dt_sum
        };
        if mean_dt.is_nan() || mean_dt <= 0.0 {
            return Err(MocapError::new(
                path,
                None,
                "frame durations must be positive",
            ));
        }
        let mut identity = vec![0.0; want - 1];
        let mut k = 0;
        for kind in &self.kinds {
            match kind {
                Kind::Root => {
                    identity[k + 3] = 1.0;
                    k += 7;
                }
                Kind::Spherical => {
                    identity[k] = 1.0;
                    k += 4;
                }
                Kind::Revolute => k += 1,
                Kind::Fixed => {}
            }
        }
        let (mut rest, _) = self.pose(&identity);
        for (ankle, _) in &toes {
            rest.push(rest[*ankle] + Vector3::from(TOE_OFFSET));
        }
        Ok(JointMotion {
            source: format!("{} (DeepMimic)", path.display()),
            names,
            parents,
            fps: 1.0 / mean_dt,
            positions,
            orientations,
            rest,
        })
    }

    fn pose(&self, values: &[f64]) -> (Vec<Joint>, Vec<Rotation3<f64>>) {
        let quat = |v: &[f64]| -> Rotation3<f64> {
            let q = Quaternion::new(v[0], v[1], v[2], v[3]);
            if q.norm() > 1e-12 {
                UnitQuaternion::from_quaternion(q).to_rotation_matrix()
            } else {
                Rotation3::identity()
            }
        };
        let mut pos: Vec<Joint> = Vec::with_capacity(self.names.len());
        let mut rot: Vec<Rotation3<f64>> = Vec::with_capacity(self.names.len());
        let mut k = 0;
        for j in 0..self.names.len() {
            let (local_t, local_r) = match self.kinds[j] {
                Kind::Root => {
                    let t = Vector3::new(values[k], values[k + 1], values[k + 2]);
                    let r = quat(&values[k + 3..k + 7]);
                    k += 7;
                    (t, r)
                }
                Kind::Spherical => {
                    let r = quat(&values[k..k + 4]);
                    k += 4;
                    (self.offsets[j], r)
                }
                Kind::Revolute => {
                    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), values[k]);
                    k += 1;
                    (self.offsets[j], r)
                }
                Kind::Fixed => (self.offsets[j], Rotation3::identity()),
            };
            match self.parents[j] {
                Some(p) => {
                    pos.push(pos[p] + rot[p] * local_t);
                    rot.push(rot[p] * local_r);
                }
                None => {
                    pos.push(local_t);
                    rot.push(local_r);
                }
            }
        }
        (pos, rot)
    }
}
