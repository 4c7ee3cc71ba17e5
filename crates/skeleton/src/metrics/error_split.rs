//! Where an error is: along each joint's ray from the camera (its distance) or across it (its
//! direction), and on the joints the camera sees or on the hidden ones. Joints in the camera
//! frame, the camera at the origin; distances in the input's units (metres).

use crate::Joint;

/// Joint errors split along and across each true joint's ray from the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RaySplit {
    /// Mean |e · r|: how far off the distance from the camera is.
    pub along: f64,
    /// Mean |e − (e · r) r|: how far off the direction is, at the joint's distance.
    pub across: f64,
    /// Mean e · r: negative when the joints are placed too close to the camera.
    pub along_bias: f64,
    /// Σ (e · r)² / Σ |e|² (0 when there is no error): the share of the squared error that is
    /// distance.
    pub along_share: f64,
}

/// Mean error of the joints flagged visible and of the others.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisibilitySplit {
    pub visible_joints: usize,
    /// `None` when no joint is visible.
    pub visible_mpjpe: Option<f64>,
    pub hidden_joints: usize,
    /// `None` when no joint is hidden.
    pub hidden_mpjpe: Option<f64>,
}

/// [`RaySplit`] over every joint of every frame of `pred` against `gt` (same shapes; a true
/// joint at the camera's centre has no ray and counts its error as along the optical axis).
pub fn ray_split(pred: &[Vec<Joint>], gt: &[Vec<Joint>]) -> RaySplit {
    let (mut along, mut across, mut bias, mut sq_along, mut sq, mut n) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0usize);
    for (p, t) in pred.iter().zip(gt) {
        for (pj, tj) in p.iter().zip(t) {
            let e = pj - tj;
            let ray = tj.try_normalize(1e-12).unwrap_or(Joint::z());
            let a = e.dot(&ray);
            along += a.abs();
            across += (e - ray * a).norm();
            bias += a;
            sq_along += a * a;
            sq += e.norm_squared();
            n += 1;
        }
    }
    let n = n.max(1) as f64;
    RaySplit {
        along: along / n,
        across: across / n,
        along_bias: bias / n,
        along_share: if sq > 0.0 { sq_along / sq } else { 0.0 },
    }
}

/// [`VisibilitySplit`] of `pred` against `gt`, `visible` flagging each true joint.
pub fn visibility_split(
    pred: &[Vec<Joint>],
    gt: &[Vec<Joint>],
    visible: &[Vec<bool>],
) -> VisibilitySplit {
    let (mut seen, mut seen_err, mut hidden, mut hidden_err) = (0usize, 0.0, 0usize, 0.0);
    for ((p, t), v) in pred.iter().zip(gt).zip(visible) {
        for ((pj, tj), &vis) in p.iter().zip(t).zip(v) {
            let e = (pj - tj).norm();
            if vis {
                seen += 1;
                seen_err += e;
            } else {
                hidden += 1;
                hidden_err += e;
            }
        }
    }
    let mean = |sum: f64, k: usize| (k > 0).then(|| sum / k as f64);
    VisibilitySplit {
        visible_joints: seen,
        visible_mpjpe: mean(seen_err, seen),
        hidden_joints: hidden,
        hidden_mpjpe: mean(hidden_err, hidden),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_joint_pushed_along_its_ray_and_one_across_it() {
        // One frame, two joints: the first 3 m ahead moved 0.1 m further out, the second
        // (1, 0, 0) moved 0.2 m along y, across its ray.
        let gt = vec![vec![Joint::new(0.0, 0.0, 3.0), Joint::new(1.0, 0.0, 0.0)]];
        let pred = vec![vec![Joint::new(0.0, 0.0, 3.1), Joint::new(1.0, 0.2, 0.0)]];
        let s = ray_split(&pred, &gt);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(s.along, 0.05) && close(s.across, 0.1) && close(s.along_bias, 0.05));
        assert!(close(s.along_share, 0.01 / 0.05), "{s:?}");
        let v = visibility_split(&pred, &gt, &[vec![true, false]]);
        assert_eq!((v.visible_joints, v.hidden_joints), (1, 1));
        assert!(close(v.visible_mpjpe.unwrap(), 0.1) && close(v.hidden_mpjpe.unwrap(), 0.2));
        let none = visibility_split(&pred, &gt, &[vec![true, true]]);
        assert_eq!(none.hidden_mpjpe, None);
        // No error at all: nothing along, nothing across, a share of 0.
        let zero = ray_split(&gt, &gt);
        assert_eq!((zero.along, zero.across, zero.along_share), (0.0, 0.0, 0.0));
    }
}
