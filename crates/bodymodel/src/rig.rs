//! The skeleton definition `default.mhskel`: bones (head, tail, parent, roll plane) whose ends
//! are *joints*, each the mean of a list of base-mesh vertices.

use crate::error::{self, Result};
use serde::Deserialize;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::Path;

/// A joint: a named list of mesh vertices whose mean is its position.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JointDef {
    /// The joint's name in the file, e.g. `upperarm01.L____head`.
    pub name: String,
    /// 0-based indices into the base mesh's vertices (never empty).
    pub vertices: Vec<u32>,
}

/// A bone of the rig, with its ends and roll plane given as joint indices.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Bone {
    /// The bone's name, e.g. `lowerarm01.L`.
    pub name: String,
    /// Index of the parent bone in [`Rig::bones`]; `None` only for the root. Parents precede
    /// their children.
    pub parent: Option<usize>,
    /// Joint index of the head (the bone's origin).
    pub head: usize,
    /// Joint index of the tail.
    pub tail: usize,
    /// Joint indices `(p1, p2, p3)` of the bone's `rotation_plane`, which sets its roll.
    pub plane: [usize; 3],
}

/// The rig: bones in breadth-first order from `root`, and their joints.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rig {
    /// Bones, breadth-first from the root; siblings in name order (JSON objects are unordered,
    /// so the name order makes the layout reproducible).
    pub bones: Vec<Bone>,
    /// Joints in name order.
    pub joints: Vec<JointDef>,
    bone_index: HashMap<String, usize>,
    joint_index: HashMap<String, usize>,
}

#[derive(Deserialize)]
struct RawBone {
    head: String,
    tail: String,
    parent: Option<String>,
    rotation_plane: Option<String>,
}

#[derive(Deserialize)]
struct RawSkel {
    bones: BTreeMap<String, RawBone>,
    joints: BTreeMap<String, Vec<u32>>,
    planes: BTreeMap<String, Vec<String>>,
}

impl Rig {
    /// Reads a `.mhskel` file; `vertex_count` is the base mesh's, for checking joint vertices.
    pub fn load(path: &Path, vertex_count: usize) -> Result<Rig> {
        Rig::parse(&error::read_to_string(path)?, path, vertex_count)
    }

    /// Parses `.mhskel` JSON; `path` only names the source in errors.
    pub fn parse(text: &str, path: &Path, vertex_count: usize) -> Result<Rig> {
        let raw: RawSkel = serde_json::from_str(text).map_err(|e| error::json(path, e))?;
        let mut joints = Vec::with_capacity(raw.joints.len());
        for (name, vertices) in raw.joints {
            if vertices.is_empty() {
                return Err(error::invalid(path, format!("joints.{name}: no vertices")));
            }
            if let Some(v) = vertices.iter().find(|&&v| v as usize >= vertex_count) {
                return Err(error::invalid(
                    path,
                    format!("joints.{name}: vertex {v} out of range ({vertex_count} vertices)"),
                ));
            }
            joints.push(JointDef { name, vertices });
        }
        let joint_index: HashMap<String, usize> = joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.clone(), i))
            .collect();
        let joint = |field: String, name: &str| -> Result<usize> {
            joint_index
                .get(name)
                .copied()
                .ok_or_else(|| error::invalid(path, format!("{field}: no joint `{name}`")))
        };

        // Breadth-first from the root, siblings in name order.
        let roots: Vec<&String> = raw
            .bones
            .iter()
            .filter(|(_, b)| b.parent.is_none())
            .map(|(n, _)| n)
            .collect();
        if roots.len() != 1 {
            return Err(error::invalid(
                path,
                format!(
                    "bones: {} bones without a parent, need exactly one",
                    roots.len()
                ),
            ));
        }
        let mut children: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
        for (name, b) in &raw.bones {
            if let Some(p) = &b.parent {
                if !raw.bones.contains_key(p) {
                    return Err(error::invalid(
                        path,
                        format!("bones.{name}.parent: no bone `{p}`"),
                    ));
                }
                children.entry(p.as_str()).or_default().push(name.as_str());
            }
        }
        let mut order: Vec<&str> = Vec::with_capacity(raw.bones.len());
        let mut queue = VecDeque::from([roots[0].as_str()]);
        while let Some(b) = queue.pop_front() {
            order.push(b);
            if let Some(c) = children.get(b) {
                queue.extend(c.iter().copied());
            }
        }
        if order.len() != raw.bones.len() {
            return Err(error::invalid(
                path,
                format!(
                    "bones: {} of {} bones are not reachable from `{}` (a parent cycle)",
                    raw.bones.len() - order.len(),
                    raw.bones.len(),
                    roots[0]
                ),
            ));
        }
        let bone_index: HashMap<String, usize> = order
            .iter()
            .enumerate()
            .map(|(i, n)| (n.to_string(), i))
            .collect();

        let mut bones = Vec::with_capacity(order.len());
        for name in &order {
            let b = &raw.bones[*name];
            let plane_name = b.rotation_plane.as_ref().ok_or_else(|| {
                error::invalid(path, format!("bones.{name}.rotation_plane: missing"))
            })?;
            let p = raw.planes.get(plane_name).ok_or_else(|| {
                error::invalid(
                    path,
                    format!("bones.{name}.rotation_plane: no plane `{plane_name}`"),
                )
            })?;
            if p.len() != 3 {
                return Err(error::invalid(
                    path,
                    format!("planes.{plane_name}: {} joints, need 3", p.len()),
                ));
            }
            let field = |k: usize| format!("planes.{plane_name}[{k}]");
            bones.push(Bone {
                name: name.to_string(),
                parent: b.parent.as_ref().map(|p| bone_index[p]),
                head: joint(format!("bones.{name}.head"), &b.head)?,
                tail: joint(format!("bones.{name}.tail"), &b.tail)?,
                plane: [
                    joint(field(0), &p[0])?,
                    joint(field(1), &p[1])?,
                    joint(field(2), &p[2])?,
                ],
            });
        }
        Ok(Rig {
            bones,
            joints,
            bone_index,
            joint_index,
        })
    }

    /// The index of bone `name` in [`Rig::bones`].
    pub fn bone(&self, name: &str) -> Option<usize> {
        self.bone_index.get(name).copied()
    }

    /// The index of joint `name` in [`Rig::joints`].
    pub fn joint(&self, name: &str) -> Option<usize> {
        self.joint_index.get(name).copied()
    }

    /// Whether bone `b` is `ancestor` or one of its descendants.
    pub fn is_in_subtree(&self, b: usize, ancestor: usize) -> bool {
        let mut cur = Some(b);
        while let Some(c) = cur {
            if c == ancestor {
                return true;
            }
            cur = self.bones[c].parent;
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SKEL: &str = r#"{
      "bones": {
        "b": {"head": "j1", "tail": "j2", "parent": "root", "rotation_plane": "p", "reference": null},
        "a": {"head": "j1", "tail": "j3", "parent": "root", "rotation_plane": "p", "reference": null},
        "c": {"head": "j2", "tail": "j3", "parent": "a", "rotation_plane": "p", "reference": null},
        "root": {"head": "j0", "tail": "j1", "parent": null, "rotation_plane": "p", "reference": null}
      },
      "joints": {"j0": [0], "j1": [1, 2], "j2": [3], "j3": [2]},
      "planes": {"p": ["j0", "j1", "j2"]}
    }"#;

    #[test]
    fn breadth_first_with_parents_first() {
        let r = Rig::parse(SKEL, Path::new("s.mhskel"), 4).unwrap();
        let names: Vec<&str> = r.bones.iter().map(|b| b.name.as_str()).collect();
        assert_eq!(names, ["root", "a", "b", "c"]);
        assert_eq!(r.bones[3].parent, Some(1));
        assert_eq!(r.joints[r.bones[1].tail].vertices, vec![2]);
        assert!(r.is_in_subtree(3, 1) && !r.is_in_subtree(2, 1));
    }

    #[test]
    fn errors_name_the_field() {
        let e = Rig::parse(SKEL, Path::new("s.mhskel"), 3)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.mhskel") && e.contains("joints.j2: vertex 3"),
            "{e}"
        );
        let bad = SKEL.replace(r#""parent": "a""#, r#""parent": "zz""#);
        let e = Rig::parse(&bad, Path::new("s.mhskel"), 4)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bones.c.parent: no bone `zz`"), "{e}");
        let e = Rig::parse("{\n\"bones\": 3}", Path::new("s.mhskel"), 4)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("s.mhskel:2:"), "{e}");
    }
}
