//! The rest skeleton of a (morphed) mesh: joint positions and bone rest frames.

use crate::error::{Error, Result};
use crate::rig::Rig;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Joints and bone rest frames on one mesh, in the mesh's units and axes (MakeHuman: decimetres,
/// +Y up, facing +Z, left = +X).
#[derive(Debug, Clone, PartialEq)]
pub struct RestSkeleton {
    /// Position of each joint of [`Rig::joints`]: the mean of its vertices.
    pub joints: Vec<Vector3<f64>>,
    /// Per bone of [`Rig::bones`], its rest frame → mesh: origin at the head, Y along the bone.
    pub frames: Vec<Isometry3<f64>>,
    /// Per bone, head-to-tail length (mesh units).
    pub lengths: Vec<f64>,
}

/// The mean of `vertices`' positions.
pub fn mean_of(positions: &[Vector3<f64>], vertices: &[u32]) -> Vector3<f64> {
    let s: Vector3<f64> = vertices.iter().map(|&v| positions[v as usize]).sum();
    s / vertices.len() as f64
}

/// MakeHuman's rest rotation of a bone (columns X, Y, Z in mesh axes):
/// Y = normalize(tail − head); n = normalize(normalize(p3 − p2) × normalize(p2 − p1)) from the roll
/// plane; Z = normalize(n × Y); X = Y × Z. `None` when the bone has no length or the plane's
/// normal is zero or along the bone.
pub fn rest_rotation(
    head: Vector3<f64>,
    tail: Vector3<f64>,
    plane: [Vector3<f64>; 3],
) -> Option<Rotation3<f64>> {
    let y = (tail - head).try_normalize(1e-12)?;
    let a = (plane[2] - plane[1]).try_normalize(1e-12)?;
    let b = (plane[1] - plane[0]).try_normalize(1e-12)?;
    let n = a.cross(&b).try_normalize(1e-12)?;
    let z = n.cross(&y).try_normalize(1e-9)?;
    let x = y.cross(&z);
    Some(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
        x, y, z,
    ])))
}

impl RestSkeleton {
    /// Joints and rest frames of `rig` on `positions` (the morphed mesh, all vertices).
    pub fn new(rig: &Rig, positions: &[Vector3<f64>]) -> Result<RestSkeleton> {
        let joints: Vec<Vector3<f64>> = rig
            .joints
            .iter()
            .map(|j| mean_of(positions, &j.vertices))
            .collect();
        let mut frames = Vec::with_capacity(rig.bones.len());
        let mut lengths = Vec::with_capacity(rig.bones.len());
        for b in &rig.bones {
            let (h, t) = (joints[b.head], joints[b.tail]);
            let r = rest_rotation(h, t, b.plane.map(|p| joints[p])).ok_or_else(|| {
                Error::Degenerate {
                    bone: b.name.clone(),
                    msg: format!(
                        "no rest frame: length {:.3e} or its plane `{}`, `{}`, `{}` is degenerate or along the bone",
                        (t - h).norm(),
                        rig.joints[b.plane[0]].name,
                        rig.joints[b.plane[1]].name,
                        rig.joints[b.plane[2]].name
                    ),
                }
            })?;
            frames.push(Isometry3::from_parts(
                Translation3::from(h),
                UnitQuaternion::from_rotation_matrix(&r),
            ));
            lengths.push((t - h).norm());
        }
        Ok(RestSkeleton {
            joints,
            frames,
            lengths,
        })
    }
}
