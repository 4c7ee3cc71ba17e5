//! The per-frame feature vector the motion prior works on (reference-method §5.1), its
//! normalisation, and how per-joint uncertainties map onto its dimensions.
//!
//! A whole-body pose is 57 joints in the camera frame (metres, x right, y down, z forward):
//! body-15 (mo2cap2 order) then the left and the right hand (MANO order), each hand's joint 0
//! being its wrist (= body joint 6 / 3).

use egomocap_skeleton::joints::{BODY_JOINTS, HAND_JOINTS, LEFT_WRIST, RIGHT_WRIST};
use serde::{Deserialize, Serialize};

/// Joints of a whole-body pose: body-15, left hand 21, right hand 21.
pub const WHOLE: usize = BODY_JOINTS + 2 * HAND_JOINTS;
/// First joint of the left / right hand in a whole-body pose.
pub const LEFT: usize = BODY_JOINTS;
pub const RIGHT: usize = BODY_JOINTS + HAND_JOINTS;
const R_HIP: usize = 7;
const L_HIP: usize = 11;

/// One whole-body pose, camera frame, metres.
pub type WholeBody = [[f32; 3]; WHOLE];

/// How a pose becomes a feature vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Representation {
    /// The original's 171 numbers: body joints absolute in the camera frame; per hand its
    /// wrist absolute, then joints 1–20 minus the wrist.
    EgoCamera,
    /// 170 numbers: the pelvis (mid-hip) in the camera frame, the heading (cos, sin) of the
    /// across-hips direction about the camera's y axis, body joints relative to the pelvis and
    /// hand joints 1–20 relative to their wrist, both turned by the heading so that the hips
    /// lie along +x.
    PelvisForward,
}

impl Representation {
    /// Numbers per frame.
    pub fn dims(self) -> usize {
        match self {
            Representation::EgoCamera => 171,
            Representation::PelvisForward => 170,
        }
    }

    /// Dimensions that describe the body (the training loss weights them).
    pub fn body_dims(self) -> usize {
        match self {
            Representation::EgoCamera => 45,
            Representation::PelvisForward => 50,
        }
    }

    /// Where the hands' 20 relative joints start (left, right).
    pub(crate) fn hand_starts(self) -> (usize, usize) {
        match self {
            Representation::EgoCamera => (48, 111),
            Representation::PelvisForward => (50, 110),
        }
    }

    /// The feature vector of a pose (un-normalised).
    pub fn encode(self, p: &WholeBody) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.dims());
        let rel = |out: &mut Vec<f32>, hand: usize, turn: &dyn Fn([f32; 3]) -> [f32; 3]| {
            for k in 1..HAND_JOINTS {
                out.extend(turn(sub(p[hand + k], p[hand])));
            }
        };
        match self {
            Representation::EgoCamera => {
                for j in p.iter().take(BODY_JOINTS) {
                    out.extend(j);
                }
                out.extend(p[LEFT]);
                rel(&mut out, LEFT, &|v| v);
                out.extend(p[RIGHT]);
                rel(&mut out, RIGHT, &|v| v);
            }
            Representation::PelvisForward => {
                let root = mid(p[R_HIP], p[L_HIP]);
                let (c, s) = heading(p);
                out.extend(root);
                out.extend([c, s]);
                let turn = |v: [f32; 3]| yaw(v, c, s);
                for j in p.iter().take(BODY_JOINTS) {
                    out.extend(turn(sub(*j, root)));
                }
                rel(&mut out, LEFT, &turn);
                rel(&mut out, RIGHT, &turn);
            }
        }
        debug_assert_eq!(out.len(), self.dims());
        out
    }

    /// The pose of a feature vector. Hands hang at the body's wrists: the refined hand wrist of
    /// the camera representation is not used (as in the original, §5.7).
    pub fn decode(self, f: &[f32]) -> WholeBody {
        let mut p = [[0f32; 3]; WHOLE];
        let at = |i: usize| [f[i], f[i + 1], f[i + 2]];
        let (ls, rs) = self.hand_starts();
        let unturn: Box<dyn Fn([f32; 3]) -> [f32; 3]> = match self {
            Representation::EgoCamera => {
                for (j, q) in p.iter_mut().take(BODY_JOINTS).enumerate() {
                    *q = at(3 * j);
                }
                Box::new(|v| v)
            }
            Representation::PelvisForward => {
                let root = at(0);
                let n = (f[3] * f[3] + f[4] * f[4]).sqrt().max(1e-6);
                let (c, s) = (f[3] / n, f[4] / n);
                for (j, q) in p.iter_mut().take(BODY_JOINTS).enumerate() {
                    *q = add(yaw(at(5 + 3 * j), c, -s), root);
                }
                Box::new(move |v| yaw(v, c, -s))
            }
        };
        p[LEFT] = p[LEFT_WRIST];
        p[RIGHT] = p[RIGHT_WRIST];
        for k in 1..HAND_JOINTS {
            p[LEFT + k] = add(unturn(at(ls + 3 * (k - 1))), p[LEFT]);
            p[RIGHT + k] = add(unturn(at(rs + 3 * (k - 1))), p[RIGHT]);
        }
        p
    }

    /// Per-dimension values from per-joint ones (uncertainties): each coordinate takes its
    /// joint's value; a hand's wrist copy takes the body wrist's; the pelvis and heading take
    /// the mean of the hips.
    pub fn per_dimension(self, joint: &[f32; WHOLE]) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.dims());
        let hand = |out: &mut Vec<f32>, first: usize| {
            for k in 1..HAND_JOINTS {
                out.extend([joint[first + k]; 3]);
            }
        };
        match self {
            Representation::EgoCamera => {
                for j in joint.iter().take(BODY_JOINTS) {
                    out.extend([*j; 3]);
                }
                out.extend([joint[LEFT_WRIST]; 3]);
                hand(&mut out, LEFT);
                out.extend([joint[RIGHT_WRIST]; 3]);
                hand(&mut out, RIGHT);
            }
            Representation::PelvisForward => {
                let hips = 0.5 * (joint[R_HIP] + joint[L_HIP]);
                out.extend([hips; 5]);
                for j in joint.iter().take(BODY_JOINTS) {
                    out.extend([*j; 3]);
                }
                hand(&mut out, LEFT);
                hand(&mut out, RIGHT);
            }
        }
        out
    }
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn mid(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        0.5 * (a[0] + b[0]),
        0.5 * (a[1] + b[1]),
        0.5 * (a[2] + b[2]),
    ]
}

/// (cos θ, sin θ) of the across-hips direction (left hip → right hip) in the camera's x–z
/// plane; (1, 0) when the hips are level with the optical axis' up direction.
fn heading(p: &WholeBody) -> (f32, f32) {
    let a = sub(p[R_HIP], p[L_HIP]);
    let n = (a[0] * a[0] + a[2] * a[2]).sqrt();
    if n < 1e-6 {
        (1.0, 0.0)
    } else {
        (a[0] / n, a[2] / n)
    }
}

/// Rotation about the camera y axis taking (c, 0, s) to +x.
fn yaw(v: [f32; 3], c: f32, s: f32) -> [f32; 3] {
    [c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]]
}

/// Per-dimension mean and standard deviation of the training features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}

impl Normalisation {
    /// Statistics of `frames` (each a feature vector); standard deviations are floored at
    /// 1 mm so that a constant dimension does not blow up.
    pub fn fit<'a>(frames: impl Iterator<Item = &'a [f32]>, dims: usize) -> Self {
        let mut n = 0f64;
        let mut s = vec![0f64; dims];
        let mut s2 = vec![0f64; dims];
        for f in frames {
            n += 1.0;
            for (i, v) in f.iter().enumerate() {
                s[i] += f64::from(*v);
                s2[i] += f64::from(*v) * f64::from(*v);
            }
        }
        let n = n.max(1.0);
        let mean: Vec<f64> = s.iter().map(|v| v / n).collect();
        let std = s2
            .iter()
            .zip(&mean)
            .map(|(q, m)| ((q / n - m * m).max(0.0).sqrt().max(1e-3)) as f32)
            .collect();
        Normalisation {
            mean: mean.into_iter().map(|m| m as f32).collect(),
            std,
        }
    }

    pub fn apply(&self, f: &mut [f32]) {
        for ((v, m), s) in f.iter_mut().zip(&self.mean).zip(&self.std) {
            *v = (*v - m) / s;
        }
    }

    pub fn invert(&self, f: &mut [f32]) {
        for ((v, m), s) in f.iter_mut().zip(&self.mean).zip(&self.std) {
            *v = *v * s + m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plausible pose: body from the reference's mean joints (§5.1) where given, hands as
    /// fans of fingers off the wrists, the hips turned 20° about y.
    fn pose() -> WholeBody {
        let mut p = [[0f32; 3]; WHOLE];
        let body: [[f32; 3]; 15] = [
            [0.018, 0.311, 0.156],
            [0.17, 0.33, 0.2],
            [0.25, 0.3, 0.4],
            [0.247, 0.141, 0.511],
            [-0.15, 0.33, 0.2],
            [-0.22, 0.3, 0.4],
            [-0.207, 0.176, 0.536],
            [0.1, 0.25, 0.75],
            [0.15, 0.2, 1.1],
            [0.18, 0.18, 1.3],
            [0.203, 0.176, 1.386],
            [-0.08, 0.22, 0.78],
            [-0.1, 0.2, 1.12],
            [-0.11, 0.18, 1.33],
            [-0.112, 0.184, 1.392],
        ];
        p[..15].copy_from_slice(&body);
        for (first, wrist) in [(LEFT, LEFT_WRIST), (RIGHT, RIGHT_WRIST)] {
            p[first] = p[wrist];
            for k in 1..HAND_JOINTS {
                let a = k as f32 * 0.3;
                p[first + k] = add(p[wrist], [0.01 * a.cos(), 0.02 * a.sin(), 0.004 * k as f32]);
            }
        }
        p
    }

    #[test]
    fn both_representations_round_trip() {
        let p = pose();
        for r in [Representation::EgoCamera, Representation::PelvisForward] {
            let f = r.encode(&p);
            assert_eq!(f.len(), r.dims());
            let q = r.decode(&f);
            for (a, b) in p.iter().zip(&q) {
                for i in 0..3 {
                    assert!((a[i] - b[i]).abs() < 1e-6, "{r:?}: {a:?} vs {b:?}");
                }
            }
        }
    }

    #[test]
    fn camera_layout_is_the_originals() {
        let p = pose();
        let f = Representation::EgoCamera.encode(&p);
        // dims 45:48 = left wrist absolute = body joint 6; 108:111 = right wrist = joint 3.
        assert_eq!(&f[45..48], &p[6]);
        assert_eq!(&f[108..111], &p[3]);
        // dims 48:51 = left joint 1 minus the wrist.
        for i in 0..3 {
            assert!((f[48 + i] - (p[LEFT + 1][i] - p[6][i])).abs() < 1e-7);
        }
    }

    #[test]
    fn pelvis_forward_puts_the_hips_on_x() {
        let p = pose();
        let f = Representation::PelvisForward.encode(&p);
        // Right hip (5 + 3·7) and left hip (5 + 3·11) relative to the pelvis: opposite, on x.
        let r = &f[5 + 21..5 + 24];
        let l = &f[5 + 33..5 + 36];
        assert!(r[0] > 0.0 && (r[2]).abs() < 1e-6 && (l[2]).abs() < 1e-6);
        assert!((r[0] + l[0]).abs() < 1e-6);
        // The heading is a unit vector along the hips' x–z direction.
        let a = sub(p[R_HIP], p[L_HIP]);
        let n = (a[0] * a[0] + a[2] * a[2]).sqrt();
        assert!((f[3] - a[0] / n).abs() < 1e-6 && (f[4] - a[2] / n).abs() < 1e-6);
    }

    #[test]
    fn per_dimension_values_follow_their_joints() {
        let mut u = [0f32; WHOLE];
        for (j, v) in u.iter_mut().enumerate() {
            *v = j as f32;
        }
        let d = Representation::EgoCamera.per_dimension(&u);
        assert_eq!(d.len(), 171);
        assert_eq!(&d[9..12], &[3.0; 3]);
        assert_eq!(&d[45..48], &[6.0; 3]);
        assert_eq!(&d[48..51], &[16.0; 3]);
        assert_eq!(&d[108..111], &[3.0; 3]);
        assert_eq!(&d[168..171], &[56.0; 3]);
        let d = Representation::PelvisForward.per_dimension(&u);
        assert_eq!(d.len(), 170);
        assert_eq!(&d[0..5], &[9.0; 5]);
        assert_eq!(&d[167..170], &[56.0; 3]);
    }

    #[test]
    fn normalisation_is_undone_exactly() {
        let frames = [vec![1.0f32, 5.0], vec![3.0, 5.0]];
        let n = Normalisation::fit(frames.iter().map(|f| f.as_slice()), 2);
        assert_eq!(n.mean, vec![2.0, 5.0]);
        assert_eq!(n.std, vec![1.0, 1e-3]);
        let mut f = vec![3.0f32, 5.0];
        n.apply(&mut f);
        assert_eq!(f, vec![1.0, 0.0]);
        n.invert(&mut f);
        assert_eq!(f, vec![3.0, 5.0]);
    }
}
