//! Acclaim ASF (skeleton) + AMC (motion), as in the CMU database.
//!
//! Conventions (those of the CMU tools): a bone's rest frame `C` comes from its `axis` angles
//! (applied in the order given, `XYZ` ⇒ `C = Rz·Ry·Rx`); its motion `M` from the AMC values in
//! the order of its `dof` list; the bone's world rotation is `L = L_parent · C · M · C⁻¹`, and its
//! end lies `length · L · direction` beyond its parent's end. Each joint of the output is a bone's
//! *end* (named by the bone), plus `root`. Lengths are converted with `0.0254 / length` metres per
//! unit (`:units length 0.45` ⇒ 1/0.45 inch, the CMU unit).

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Rotation3, Vector3};

use super::{axis_rotation, read_text, JointMotion, MocapError};
use crate::Joint;

#[derive(Debug, Clone)]
struct Bone {
    name: String,
    direction: Vector3<f64>,
    length: f64,
    c: Rotation3<f64>,
    dofs: Vec<usize>,
    parent: Option<usize>,
}

/// A parsed ASF skeleton.
#[derive(Debug, Clone)]
pub struct Asf {
    bones: Vec<Bone>,
    root_order: Vec<(bool, usize)>,
    root_c: Rotation3<f64>,
    root_position: Vector3<f64>,
    metres_per_unit: f64,
    degrees: bool,
}

fn axis_of(s: &str) -> Option<usize> {
    match s.chars().last()?.to_ascii_lowercase() {
        'x' => Some(0),
        'y' => Some(1),
        'z' => Some(2),
        _ => None,
    }
}

/// Rotation from Euler angles applied in `order` (first letter first).
fn euler(order: &str, angles_deg: [f64; 3]) -> Option<Rotation3<f64>> {
    let mut r = Rotation3::identity();
    for ch in order.chars() {
        let axis = axis_of(&ch.to_string())?;
        r = axis_rotation(axis, angles_deg[axis]) * r;
    }
    Some(r)
}

fn nums(path: &Path, line: usize, parts: &[&str]) -> Result<Vec<f64>, MocapError> {
    parts
        .iter()
        .map(|p| {
            p.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    MocapError::new(path, Some(line), format!("expected a number, found {p:?}"))
                })
        })
        .collect()
}

impl Asf {
    /// Reads an ASF file.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, MocapError> {
        let path = path.as_ref();
        Self::parse(path, &read_text(path)?)
    }

    /// Parses ASF text; `path` only names the source in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self, MocapError> {
        let mut asf = Asf {
            bones: Vec::new(),
            root_order: Vec::new(),
            root_c: Rotation3::identity(),
            root_position: Vector3::zeros(),
            metres_per_unit: 0.0254,
            degrees: true,
        };
        let mut section = String::new();
        let mut current: Option<Bone> = None;
        let mut index: HashMap<String, usize> = HashMap::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let l = raw.trim();
            if l.is_empty() || l.starts_with('#') {
                continue;
            }
            let parts: Vec<&str> = l.split_whitespace().collect();
            if let Some(name) = parts[0].strip_prefix(':') {
                section = name.to_ascii_lowercase();
                continue;
            }
            let err = |m: String| MocapError::new(path, Some(line), m);
            match section.as_str() {
                "units" => match parts[0] {
                    "length" if parts.len() > 1 => {
                        let v = nums(path, line, &parts[1..2])?[0];
                        if v <= 0.0 {
                            return Err(err(format!("length {v} must be positive")));
                        }
                        asf.metres_per_unit = 0.0254 / v;
                    }
                    "angle" if parts.len() > 1 => {
                        asf.degrees = parts[1].eq_ignore_ascii_case("deg")
                    }
                    _ => {}
                },
                "root" => match parts[0] {
                    "order" => {
                        asf.root_order = parts[1..]
                            .iter()
                            .map(|p| {
                                let pos = p.to_ascii_lowercase().starts_with('t');
                                axis_of(p)
                                    .map(|a| (pos, a))
                                    .ok_or_else(|| err(format!("unknown root channel {p:?}")))
                            })
                            .collect::<Result<_, _>>()?
                    }
                    "position" => {
                        let v = nums(path, line, &parts[1..])?;
                        if v.len() != 3 {
                            return Err(err("root position needs 3 numbers".into()));
                        }
                        asf.root_position = Vector3::new(v[0], v[1], v[2]);
                    }
                    "orientation" => {
                        let v = nums(path, line, &parts[1..])?;
                        if v.len() != 3 {
                            return Err(err("root orientation needs 3 numbers".into()));
                        }
                        asf.root_c = euler("XYZ", [v[0], v[1], v[2]]).expect("XYZ is valid");
                    }
                    _ => {}
                },
                "bonedata" => match parts[0] {
                    "begin" => {
                        current = Some(Bone {
                            name: String::new(),
                            direction: Vector3::zeros(),
                            length: 0.0,
                            c: Rotation3::identity(),
                            dofs: Vec::new(),
                            parent: None,
                        })
                    }
                    "end" => {
                        let bone = current
                            .take()
                            .ok_or_else(|| err("end without begin".into()))?;
                        if bone.name.is_empty() {
                            return Err(err("bone without a name".into()));
                        }
                        index.insert(bone.name.clone(), asf.bones.len());
                        asf.bones.push(bone);
                    }
                    key => {
                        let Some(bone) = current.as_mut() else {
                            continue;
                        };
                        match key {
                            "name" if parts.len() > 1 => bone.name = parts[1].to_string(),
                            "direction" => {
                                let v = nums(path, line, &parts[1..])?;
                                if v.len() != 3 {
                                    return Err(err("direction needs 3 numbers".into()));
                                }
                                bone.direction = Vector3::new(v[0], v[1], v[2]);
                            }
                            "length" if parts.len() > 1 => {
                                bone.length = nums(path, line, &parts[1..2])?[0]
                            }
                            "axis" if parts.len() >= 4 => {
                                let v = nums(path, line, &parts[1..4])?;
                                let order = parts.get(4).copied().unwrap_or("XYZ");
                                bone.c = euler(order, [v[0], v[1], v[2]])
                                    .ok_or_else(|| err(format!("unknown axis order {order:?}")))?;
                            }
                            "dof" => {
                                bone.dofs = parts[1..]
                                    .iter()
                                    .map(|p| {
                                        axis_of(p).ok_or_else(|| err(format!("unknown dof {p:?}")))
                                    })
                                    .collect::<Result<_, _>>()?
                            }
                            _ => {}
                        }
                    }
                },
                "hierarchy" => {
                    if parts[0] == "begin" || parts[0] == "end" {
                        continue;
                    }
                    let parent = if parts[0] == "root" {
                        None
                    } else {
                        Some(
                            *index
                                .get(parts[0])
                                .ok_or_else(|| err(format!("unknown bone {:?}", parts[0])))?,
                        )
                    };
                    for child in &parts[1..] {
                        let c = *index
                            .get(*child)
                            .ok_or_else(|| err(format!("unknown bone {child:?}")))?;
                        asf.bones[c].parent = parent;
                    }
                }
                _ => {}
            }
        }
        if asf.bones.is_empty() {
            return Err(MocapError::new(path, None, "no :bonedata"));
        }
        asf.sort_parents_first();
        Ok(asf)
    }

    /// Reorders bones so that parents precede children (the hierarchy may list them in any order).
    fn sort_parents_first(&mut self) {
        let n = self.bones.len();
        let mut order = Vec::with_capacity(n);
        let mut placed = vec![false; n];
        while order.len() < n {
            let before = order.len();
            for i in 0..n {
                if !placed[i] && self.bones[i].parent.is_none_or(|p| placed[p]) {
                    placed[i] = true;
                    order.push(i);
                }
            }
            if order.len() == before {
                // A cycle: leave the rest as they are (their parents stay unresolved).
                order.extend((0..n).filter(|i| !placed[*i]));
                for b in &mut self.bones {
                    if b.parent.is_some_and(|p| !placed[p]) {
                        b.parent = None;
                    }
                }
                break;
            }
        }
        let new_index: Vec<usize> = {
            let mut v = vec![0; n];
            for (new, &old) in order.iter().enumerate() {
                v[old] = new;
            }
            v
        };
        let old = std::mem::take(&mut self.bones);
        self.bones = order
            .iter()
            .map(|&o| {
                let mut b = old[o].clone();
                b.parent = b.parent.map(|p| new_index[p]);
                b
            })
            .collect();
    }

    /// Reads an AMC file for this skeleton and runs forward kinematics. `fps` is the capture rate
    /// (AMC files do not store it; CMU captured at 120).
    pub fn read_amc(&self, path: impl AsRef<Path>, fps: f64) -> Result<JointMotion, MocapError> {
        let path = path.as_ref();
        self.parse_amc(path, &read_text(path)?, fps)
    }

    /// Parses AMC text; `path` only names the source in errors.
    pub fn parse_amc(&self, path: &Path, text: &str, fps: f64) -> Result<JointMotion, MocapError> {
        let index: HashMap<&str, usize> = self
            .bones
            .iter()
            .enumerate()
            .map(|(i, b)| (b.name.as_str(), i))
            .collect();
        let mut frames: Vec<(Vec<f64>, Vec<Vec<f64>>)> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let l = raw.trim();
            if l.is_empty() || l.starts_with('#') || l.starts_with(':') {
                continue;
            }
            let parts: Vec<&str> = l.split_whitespace().collect();
            if parts.len() == 1 && parts[0].parse::<usize>().is_ok() {
                frames.push((Vec::new(), vec![Vec::new(); self.bones.len()]));
                continue;
            }
            let Some(frame) = frames.last_mut() else {
                return Err(MocapError::new(
                    path,
                    Some(line),
                    "values before the first frame number",
                ));
            };
            let values = nums(path, line, &parts[1..])?;
            if parts[0] == "root" {
                if values.len() != self.root_order.len() {
                    return Err(MocapError::new(
                        path,
                        Some(line),
                        format!("root needs {} values", self.root_order.len()),
                    ));
                }
                frame.0 = values;
            } else {
                let b = *index.get(parts[0]).ok_or_else(|| {
                    MocapError::new(
                        path,
                        Some(line),
                        format!("bone {:?} is not in the skeleton", parts[0]),
                    )
                })?;
                if values.len() != self.bones[b].dofs.len() {
                    return Err(MocapError::new(
                        path,
                        Some(line),
                        format!(
                            "bone {} has {} dofs, got {} values",
                            parts[0],
                            self.bones[b].dofs.len(),
                            values.len()
                        ),
                    ));
                }
                frame.1[b] = values;
            }
        }
        let mut names = vec!["root".to_string()];
        names.extend(self.bones.iter().map(|b| b.name.clone()));
        let mut parents = vec![None];
        parents.extend(
            self.bones
                .iter()
                .map(|b| Some(b.parent.map_or(0, |p| p + 1))),
        );
        let mut positions = Vec::with_capacity(frames.len());
        let mut orientations = Vec::with_capacity(frames.len());
        for (root, bones) in &frames {
            let (p, r) = self.pose(root, bones);
            positions.push(p);
            orientations.push(r);
        }
        let zeros: Vec<Vec<f64>> = self.bones.iter().map(|b| vec![0.0; b.dofs.len()]).collect();
        let root_rest: Vec<f64> = self
            .root_order
            .iter()
            .map(|&(is_pos, axis)| {
                if is_pos {
                    self.root_position[axis]
                } else {
                    0.0
                }
            })
            .collect();
        let rest = self.pose(&root_rest, &zeros).0;
        Ok(JointMotion {
            source: format!("{} (ASF/AMC)", path.display()),
            names,
            parents,
            fps,
            positions,
            orientations,
            rest,
        })
    }

    fn angle(&self, v: f64) -> f64 {
        if self.degrees {
            v
        } else {
            v.to_degrees()
        }
    }

    fn pose(&self, root: &[f64], bones: &[Vec<f64>]) -> (Vec<Joint>, Vec<Rotation3<f64>>) {
        let mut t = self.root_position;
        let mut rot = [0.0; 3];
        for (&(is_pos, axis), &v) in self.root_order.iter().zip(root) {
            if is_pos {
                t[axis] = v;
            } else {
                rot[axis] = self.angle(v);
            }
        }
        let m_root = euler(&self.root_order_string(), rot).unwrap_or_else(Rotation3::identity);
        let l_root = self.root_c * m_root * self.root_c.inverse();
        let mut pos = vec![t * self.metres_per_unit];
        let mut ori = vec![l_root];
        for (b, bone) in self.bones.iter().enumerate() {
            let mut angles = [0.0; 3];
            let mut order = String::new();
            for (&axis, &v) in bone.dofs.iter().zip(&bones[b]) {
                angles[axis] = self.angle(v);
                order.push(['X', 'Y', 'Z'][axis]);
            }
            let m = euler(&order, angles).unwrap_or_else(Rotation3::identity);
            let parent = bone.parent.map_or(0, |p| p + 1);
            let l = ori[parent] * bone.c * m * bone.c.inverse();
            let end = pos[parent] + l * bone.direction * (bone.length * self.metres_per_unit);
            pos.push(end);
            ori.push(l);
        }
        (pos, ori)
    }

    fn root_order_string(&self) -> String {
        self.root_order
            .iter()
            .filter(|(p, _)| !p)
            .map(|(_, a)| ['X', 'Y', 'Z'][*a])
            .collect()
    }
}
