//! Pose metrics of EgoWholeMocap (reference-method §6). Distances are in the units of the input
//! (metres for every egomocap array); multiply by 1000 for the millimetres the papers report.

use nalgebra::{Matrix3, Vector3};

use crate::joints::{BODY_BONE_LENGTHS_MM, BODY_JOINTS, BODY_PARENTS};
use crate::Joint;

mod error_split;
pub use error_split::{ray_split, visibility_split, RaySplit, VisibilitySplit};

/// Why a metric cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricError {
    #[error("prediction has {pred} frames × {pred_joints} joints but ground truth has {gt} × {gt_joints}")]
    ShapeMismatch {
        pred: usize,
        pred_joints: usize,
        gt: usize,
        gt_joints: usize,
    },
    #[error("no frames or no joints to evaluate")]
    Empty,
    #[error("{which} frame {frame} joint {joint} is NaN or infinite")]
    NonFinite {
        which: &'static str,
        frame: usize,
        joint: usize,
    },
    #[error("{metric} needs {want} joints per frame, got {got}")]
    WrongJointCount {
        metric: &'static str,
        want: usize,
        got: usize,
    },
}

/// A similarity transform `x ↦ s·R·x + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    /// Scale (≥ 0).
    pub scale: f64,
    /// Rotation (determinant +1).
    pub rotation: Matrix3<f64>,
    /// Translation, in the input's units.
    pub translation: Vector3<f64>,
}

impl Similarity {
    /// Applies the transform to a point.
    pub fn apply(&self, p: &Joint) -> Joint {
        self.rotation * p * self.scale + self.translation
    }
}

/// Euclidean distance of each joint pair. Panics on different lengths (a programming error;
/// [`SequenceMetrics::evaluate`] checks shapes for callers).
pub fn joint_errors(pred: &[Joint], gt: &[Joint]) -> Vec<f64> {
    assert_eq!(pred.len(), gt.len(), "joint counts differ");
    pred.iter().zip(gt).map(|(a, b)| (a - b).norm()).collect()
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

fn centroid(points: &[Joint]) -> Joint {
    points.iter().sum::<Joint>() / points.len().max(1) as f64
}

/// Mean per-joint position error of one frame.
pub fn mpjpe(pred: &[Joint], gt: &[Joint]) -> f64 {
    mean(&joint_errors(pred, gt))
}

/// The least-squares similarity transform taking `pred` onto `gt` (HMR's
/// `compute_similarity_transform`): `K = X1·X2ᵀ` of the centred sets, `U S Vᵀ = svd(K)`,
/// `R = V·diag(1, 1, sign det(U Vᵀ))·Uᵀ`, `s = tr(R K)/‖X1‖²`, `t = μ2 − s R μ1`.
///
/// Degenerate input stays defined: if `pred` collapses to a point the best scale is 0 (every
/// joint maps to the centroid of `gt`); reflections are never used, so a mirrored prediction
/// keeps an error.
pub fn similarity_transform(pred: &[Joint], gt: &[Joint]) -> Similarity {
    let mu1 = centroid(pred);
    let mu2 = centroid(gt);
    let mut k = Matrix3::zeros();
    let mut var1 = 0.0;
    for (a, b) in pred.iter().zip(gt) {
        let (x1, x2) = (a - mu1, b - mu2);
        k += x1 * x2.transpose();
        var1 += x1.norm_squared();
    }
    let svd = k.svd(true, true);
    let (u, v_t) = (svd.u.expect("requested U"), svd.v_t.expect("requested Vᵀ"));
    let v = v_t.transpose();
    let mut z = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        z[(2, 2)] = -1.0;
    }
    let rotation = v * z * u.transpose();
    let scale = if var1 > 0.0 {
        ((rotation * k).trace() / var1).max(0.0)
    } else {
        0.0
    };
    Similarity {
        scale,
        rotation,
        translation: mu2 - rotation * mu1 * scale,
    }
}

/// `pred` after the similarity transform that best fits it to `gt`.
pub fn procrustes_align(pred: &[Joint], gt: &[Joint]) -> Vec<Joint> {
    let t = similarity_transform(pred, gt);
    pred.iter().map(|p| t.apply(p)).collect()
}

/// Per-joint errors after Procrustes alignment with scale (PA-MPJPE's terms).
pub fn pa_joint_errors(pred: &[Joint], gt: &[Joint]) -> Vec<f64> {
    joint_errors(&procrustes_align(pred, gt), gt)
}

/// Rebuilds a body-15 pose with the reference's standard bone lengths (`mean3D.mat`), keeping
/// the neck and every bone's direction: `P[i] = P[parent] + dir(P⁰[i] − P⁰[parent])·L_i`.
/// A zero-length bone has no direction; its child is put on its parent.
///
/// Panics unless `pose` has 15 joints (checked by [`SequenceMetrics::evaluate`]).
pub fn rescale_to_standard_bones(pose: &[Joint]) -> Vec<Joint> {
    assert_eq!(pose.len(), BODY_JOINTS);
    let mut out = pose.to_vec();
    for i in 1..BODY_JOINTS {
        let p = BODY_PARENTS[i];
        let bone = pose[i] - pose[p];
        let len = bone.norm();
        let offset = if len > 0.0 {
            bone * (BODY_BONE_LENGTHS_MM[i] / 1000.0 / len)
        } else {
            Joint::zeros()
        };
        out[i] = out[p] + offset;
    }
    out
}

/// Per-joint errors of BA-MPJPE: both poses rebuilt with standard bones, then PA-aligned.
pub fn ba_joint_errors(pred: &[Joint], gt: &[Joint]) -> Vec<f64> {
    pa_joint_errors(
        &rescale_to_standard_bones(pred),
        &rescale_to_standard_bones(gt),
    )
}

/// Per-joint errors after subtracting each hand's wrist (joint 0) from both: the reference's
/// hand MPJPE, whose mean includes the wrist's zero.
pub fn root_aligned_joint_errors(pred: &[Joint], gt: &[Joint]) -> Vec<f64> {
    let (pr, gr) = (pred[0], gt[0]);
    pred.iter()
        .zip(gt)
        .map(|(a, b)| ((a - pr) - (b - gr)).norm())
        .collect()
}

/// Which joint set an evaluation is for; decides which metrics apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SkeletonKind {
    /// Body-15: MPJPE on camera-frame positions, PA-MPJPE, BA-MPJPE.
    Body,
    /// Hand-21: MPJPE after wrist alignment, PA-MPJPE.
    Hand,
}

/// Metrics of a sequence: means over every frame and joint, plus per-joint means over frames.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceMetrics {
    /// Number of frames evaluated.
    pub frames: usize,
    /// MPJPE (input units): raw positions for bodies, wrist-aligned for hands.
    pub mpjpe: f64,
    /// PA-MPJPE (input units).
    pub pa_mpjpe: f64,
    /// BA-MPJPE (input units); `None` for hands.
    pub ba_mpjpe: Option<f64>,
    /// Per-joint MPJPE.
    pub per_joint_mpjpe: Vec<f64>,
    /// Per-joint PA-MPJPE.
    pub per_joint_pa_mpjpe: Vec<f64>,
    /// Per-joint BA-MPJPE; `None` for hands.
    pub per_joint_ba_mpjpe: Option<Vec<f64>>,
}

impl SequenceMetrics {
    /// Evaluates `pred` against `gt`, frame by frame. Checks that both have the same, non-zero
    /// shape, the joint count the skeleton needs, and only finite values.
    pub fn evaluate(
        pred: &[Vec<Joint>],
        gt: &[Vec<Joint>],
        kind: SkeletonKind,
    ) -> Result<Self, MetricError> {
        let joints = gt.first().map_or(0, Vec::len);
        if pred.len() != gt.len() || pred.iter().chain(gt).any(|f| f.len() != joints) {
            let pj = pred
                .iter()
                .map(Vec::len)
                .find(|&l| l != joints)
                .unwrap_or(joints);
            return Err(MetricError::ShapeMismatch {
                pred: pred.len(),
                pred_joints: pj,
                gt: gt.len(),
                gt_joints: joints,
            });
        }
        if pred.is_empty() || joints == 0 {
            return Err(MetricError::Empty);
        }
        let (metric, want) = match kind {
            SkeletonKind::Body => ("body metrics", BODY_JOINTS),
            SkeletonKind::Hand => ("hand metrics", crate::joints::HAND_JOINTS),
        };
        if joints != want {
            return Err(MetricError::WrongJointCount {
                metric,
                want,
                got: joints,
            });
        }
        for (which, seq) in [("prediction", pred), ("ground truth", gt)] {
            for (frame, pose) in seq.iter().enumerate() {
                if let Some(joint) = pose.iter().position(|j| !j.iter().all(|c| c.is_finite())) {
                    return Err(MetricError::NonFinite {
                        which,
                        frame,
                        joint,
                    });
                }
            }
        }

        let mut sum_mp = vec![0.0; joints];
        let mut sum_pa = vec![0.0; joints];
        let mut sum_ba = vec![0.0; joints];
        for (p, g) in pred.iter().zip(gt) {
            let (mp, pa) = match kind {
                SkeletonKind::Body => (joint_errors(p, g), pa_joint_errors(p, g)),
                SkeletonKind::Hand => (root_aligned_joint_errors(p, g), pa_joint_errors(p, g)),
            };
            add_into(&mut sum_mp, &mp);
            add_into(&mut sum_pa, &pa);
            if kind == SkeletonKind::Body {
                add_into(&mut sum_ba, &ba_joint_errors(p, g));
            }
        }
        let n = pred.len() as f64;
        let per = |s: Vec<f64>| -> Vec<f64> { s.into_iter().map(|v| v / n).collect() };
        let (per_mp, per_pa, per_ba) = (per(sum_mp), per(sum_pa), per(sum_ba));
        let is_body = kind == SkeletonKind::Body;
        Ok(SequenceMetrics {
            frames: pred.len(),
            mpjpe: mean(&per_mp),
            pa_mpjpe: mean(&per_pa),
            ba_mpjpe: is_body.then(|| mean(&per_ba)),
            per_joint_mpjpe: per_mp,
            per_joint_pa_mpjpe: per_pa,
            per_joint_ba_mpjpe: is_body.then_some(per_ba),
        })
    }
}

fn add_into(acc: &mut [f64], values: &[f64]) {
    for (a, v) in acc.iter_mut().zip(values) {
        *a += v;
    }
}

#[cfg(test)]
mod tests;
