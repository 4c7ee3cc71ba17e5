//! Forward kinematics and linear blend skinning.
//!
//! A pose gives each bone a rotation **in its own rest frame** (X, Y, Z of
//! [`RestSkeleton::frames`], Y along the bone), about its head, on top of its parent's motion,
//! plus a translation of the root in mesh axes and units (MakeHuman: decimetres). With `B_b` the
//! rest frame (bone → mesh) and `q_b` the bone's rotation, the posed frame is
//! `P_root = T(t) · B_root · q_root` and `P_b = P_parent · B_parent⁻¹ · B_b · q_b`; a vertex
//! moves by `v' = Σ_b w_b · P_b · B_b⁻¹ · v`. The identity pose leaves the mesh at rest. A
//! rotation `R` wanted in mesh axes at rest is `q_b = B_bᵀ · R · B_b` (rotation parts).

use crate::error::{Error, Result};
use crate::rig::Rig;
use crate::skeleton::RestSkeleton;
use crate::weights::Weights;
use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};

/// Per-bone local rotations and the root's translation.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// One rotation per bone of [`Rig::bones`], in that bone's rest frame.
    pub rotations: Vec<UnitQuaternion<f64>>,
    /// Translation of the whole body, mesh axes and units.
    pub root_translation: Vector3<f64>,
}

impl Pose {
    /// The rest pose of a rig with `bones` bones.
    pub fn identity(bones: usize) -> Pose {
        Pose {
            rotations: vec![UnitQuaternion::identity(); bones],
            root_translation: Vector3::zeros(),
        }
    }
}

/// Posed bone frames and ends.
#[derive(Debug, Clone, PartialEq)]
pub struct PosedSkeleton {
    /// Per bone, the posed frame (bone → mesh axes).
    pub frames: Vec<Isometry3<f64>>,
    /// Per bone, the posed head.
    pub heads: Vec<Vector3<f64>>,
    /// Per bone, the posed tail.
    pub tails: Vec<Vector3<f64>>,
}

/// Forward kinematics of `pose` on `rest` (bones in [`Rig::bones`] order, parents first).
pub fn pose_skeleton(rig: &Rig, rest: &RestSkeleton, pose: &Pose) -> Result<PosedSkeleton> {
    if pose.rotations.len() != rig.bones.len() {
        return Err(Error::Shape(format!(
            "pose has {} rotations, the rig {} bones",
            pose.rotations.len(),
            rig.bones.len()
        )));
    }
    let mut frames: Vec<Isometry3<f64>> = Vec::with_capacity(rig.bones.len());
    for (i, b) in rig.bones.iter().enumerate() {
        let local = Isometry3::from_parts(nalgebra::Translation3::identity(), pose.rotations[i]);
        let f = match b.parent {
            None => nalgebra::Translation3::from(pose.root_translation) * rest.frames[i] * local,
            Some(p) => frames[p] * rest.frames[p].inverse() * rest.frames[i] * local,
        };
        frames.push(f);
    }
    let heads = frames.iter().map(|f| f.translation.vector).collect();
    let tails = frames
        .iter()
        .zip(&rest.lengths)
        .map(|(f, &l)| f * nalgebra::Point3::new(0.0, l, 0.0))
        .map(|p| p.coords)
        .collect();
    Ok(PosedSkeleton {
        frames,
        heads,
        tails,
    })
}

/// Linear blend skinning of `rest_vertices` (the morphed rest mesh) to the posed skeleton.
pub fn skin(
    rest_vertices: &[Vector3<f64>],
    weights: &Weights,
    rest: &RestSkeleton,
    posed: &PosedSkeleton,
) -> Vec<Vector3<f64>> {
    // Skinning transforms P_b · B_b⁻¹ as a matrix and a translation, blended per vertex.
    let m: Vec<(Matrix3<f64>, Vector3<f64>)> = posed
        .frames
        .iter()
        .zip(&rest.frames)
        .map(|(p, b)| {
            let s = p * b.inverse();
            (
                *s.rotation.to_rotation_matrix().matrix(),
                s.translation.vector,
            )
        })
        .collect();
    rest_vertices
        .iter()
        .enumerate()
        .map(|(v, x)| {
            let mut r = Matrix3::zeros();
            let mut t = Vector3::zeros();
            for (b, w) in weights.of(v) {
                r += w * m[b].0;
                t += w * m[b].1;
            }
            r * x + t
        })
        .collect()
}
