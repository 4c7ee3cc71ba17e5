//! Skinning weights (`.mhw`): `{"weights": {bone: [[vertex, weight], ...]}}`, normalised the way
//! MakeHuman's loader does it.

use crate::error::{self, Result};
use crate::rig::Rig;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Weights at or below this (after normalising) are dropped, as MakeHuman does.
pub const DROP_AT_OR_BELOW: f64 = 1e-4;

/// Per-vertex bone influences, stored compactly: vertex `v`'s influences are
/// `bones[offsets[v]..offsets[v + 1]]` with `weights[..]` beside them, sorted by bone index.
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    /// `vertex_count + 1` offsets into `bones` and `weights`.
    pub offsets: Vec<u32>,
    /// Bone indices into [`Rig::bones`].
    pub bones: Vec<u16>,
    /// Weights, per vertex summing to 1 up to the dropped ≤ 1e-4 parts.
    pub weights: Vec<f64>,
}

#[derive(Deserialize)]
struct RawWeights {
    weights: BTreeMap<String, Vec<(u32, f64)>>,
}

impl Weights {
    /// Reads a `.mhw` file for `rig` on a mesh of `vertex_count` vertices.
    pub fn load(path: &Path, rig: &Rig, vertex_count: usize) -> Result<Weights> {
        Weights::parse(&error::read_to_string(path)?, path, rig, vertex_count)
    }

    /// Parses `.mhw` JSON and normalises it as MakeHuman's loader does:
    /// 1. each weight is divided by its vertex's total;
    /// 2. duplicate (vertex, bone) pairs are merged (summed);
    /// 3. weights ≤ 1e-4 are dropped;
    /// 4. a vertex left without weights goes to the root bone with weight 1.
    pub fn parse(text: &str, path: &Path, rig: &Rig, vertex_count: usize) -> Result<Weights> {
        let raw: RawWeights = serde_json::from_str(text).map_err(|e| error::json(path, e))?;
        let mut per_vertex: Vec<Vec<(u16, f64)>> = vec![Vec::new(); vertex_count];
        for (bone, pairs) in &raw.weights {
            let b = rig.bone(bone).ok_or_else(|| {
                error::invalid(path, format!("weights.{bone}: not a bone of the rig"))
            })?;
            let b = u16::try_from(b).map_err(|_| error::invalid(path, "more than 65535 bones"))?;
            for (k, &(v, w)) in pairs.iter().enumerate() {
                if v as usize >= vertex_count {
                    return Err(error::invalid(
                        path,
                        format!("weights.{bone}[{k}]: vertex {v} out of range ({vertex_count} vertices)"),
                    ));
                }
                if !w.is_finite() || w < 0.0 {
                    return Err(error::invalid(
                        path,
                        format!(
                            "weights.{bone}[{k}]: weight {w} is not a finite non-negative number"
                        ),
                    ));
                }
                per_vertex[v as usize].push((b, w));
            }
        }
        let mut out = Weights {
            offsets: Vec::with_capacity(vertex_count + 1),
            bones: Vec::new(),
            weights: Vec::new(),
        };
        out.offsets.push(0);
        let root = 0u16; // Rig::bones is breadth-first: the root comes first.
        for mut infl in per_vertex {
            let total: f64 = infl.iter().map(|(_, w)| w).sum();
            infl.sort_by_key(|&(b, _)| b);
            let mut merged: Vec<(u16, f64)> = Vec::with_capacity(infl.len());
            if total > 0.0 {
                for (b, w) in infl {
                    let w = w / total;
                    match merged.last_mut() {
                        Some((lb, lw)) if *lb == b => *lw += w,
                        _ => merged.push((b, w)),
                    }
                }
            }
            merged.retain(|&(_, w)| w > DROP_AT_OR_BELOW);
            if merged.is_empty() {
                merged.push((root, 1.0));
            }
            for (b, w) in merged {
                out.bones.push(b);
                out.weights.push(w);
            }
            out.offsets.push(out.bones.len() as u32);
        }
        Ok(out)
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Vertex `v`'s `(bone, weight)` influences.
    pub fn of(&self, v: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (a, b) = (self.offsets[v] as usize, self.offsets[v + 1] as usize);
        self.bones[a..b]
            .iter()
            .zip(&self.weights[a..b])
            .map(|(&b, &w)| (b as usize, w))
    }

    /// The weight of `bone` at vertex `v` (0 when it has none).
    pub fn weight(&self, v: usize, bone: usize) -> f64 {
        self.of(v).find(|&(b, _)| b == bone).map_or(0.0, |(_, w)| w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> Rig {
        let skel = r#"{"bones": {
            "root": {"head": "j0", "tail": "j1", "parent": null, "rotation_plane": "p"},
            "a": {"head": "j1", "tail": "j0", "parent": "root", "rotation_plane": "p"}},
          "joints": {"j0": [0], "j1": [1]}, "planes": {"p": ["j0", "j1", "j0"]}}"#;
        Rig::parse(skel, Path::new("s"), 4).unwrap()
    }

    #[test]
    fn normalises_merges_drops_and_defaults_to_root() {
        // Vertex 0: a 0.2 + a 0.2 (duplicate) + root 0.4 → a 0.5, root 0.5.
        // Vertex 1: a 1.0 and root 0.00005 → root's share 0.00005/1.00005 ≈ 5e-5 ≤ 1e-4 is dropped.
        // Vertex 2: nothing → root 1. Vertex 3: a 0.3 only → a 1.
        let text = r#"{"weights": {"a": [[0, 0.2], [0, 0.2], [1, 1.0], [3, 0.3]],
                                    "root": [[0, 0.4], [1, 0.00005]]}}"#;
        let w = Weights::parse(text, Path::new("w.mhw"), &rig(), 4).unwrap();
        let a = rig().bone("a").unwrap();
        let v0: Vec<(usize, f64)> = w.of(0).collect();
        assert_eq!(v0.len(), 2);
        assert!((w.weight(0, a) - 0.5).abs() < 1e-12 && (w.weight(0, 0) - 0.5).abs() < 1e-12);
        let v1: Vec<(usize, f64)> = w.of(1).collect();
        assert_eq!(v1.len(), 1);
        assert!((v1[0].1 - 1.0 / 1.00005).abs() < 1e-12 && v1[0].0 == a);
        assert_eq!(w.of(2).collect::<Vec<_>>(), vec![(0, 1.0)]);
        assert_eq!(w.of(3).collect::<Vec<_>>(), vec![(a, 1.0)]);
    }

    #[test]
    fn errors_name_bone_and_entry() {
        let e = Weights::parse(
            r#"{"weights": {"zz": [[0, 1]]}}"#,
            Path::new("w.mhw"),
            &rig(),
            4,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("w.mhw") && e.contains("weights.zz"), "{e}");
        let e = Weights::parse(
            r#"{"weights": {"a": [[0, 1], [9, 1]]}}"#,
            Path::new("w.mhw"),
            &rig(),
            4,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("weights.a[1]: vertex 9"), "{e}");
    }
}
