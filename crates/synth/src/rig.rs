//! The head-mounted camera: it hangs from the head joint (skull base), in front of the forehead,
//! and looks down at the body. Mount offsets and angles jitter per sequence; a small shake per
//! frame.
//!
//! Head frame: `forward` (where the face looks), `up` (chin → crown), `left = up × forward`.
//! Camera axes for pitch θ (0 = looking straight ahead, 90° = straight down the body):
//! `z = forward·cos θ − up·sin θ`, `y = −forward·sin θ − up·cos θ` (image down = towards the
//! chest when looking down), `x = y × z` (the wearer's right).

use egomocap_skeleton::Joint;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use rand::Rng;

use crate::retarget::BodyPose;

/// How the camera is mounted on the head. Distances in metres, angles in degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mount {
    /// Offset from the skull base along the face's forward direction.
    pub forward: f64,
    /// Offset from the skull base towards the crown.
    pub up: f64,
    /// Offset towards the wearer's right.
    pub right: f64,
    /// Pitch below straight ahead.
    pub pitch_deg: f64,
    /// Turn towards the wearer's right.
    pub yaw_deg: f64,
    /// Roll about the optical axis.
    pub roll_deg: f64,
}

impl Default for Mount {
    /// The mean mount: 20 cm in front of and 10 cm above the skull base (a camera on a short
    /// boom in front of the forehead), pitched 84° down. Fitted (grid search over up and pitch,
    /// forward capped at 20 cm) so that a 1.70 m subject walking (CMU 131_01) has its mean neck and
    /// feet near EgoWholeMocap's mean egocentric pose (reference-method §5.1): see the
    /// `mean_pose_resembles_the_reference` test.
    fn default() -> Self {
        Mount {
            forward: 0.20,
            up: 0.10,
            right: 0.0,
            pitch_deg: 84.0,
            yaw_deg: 0.0,
            roll_deg: 0.0,
        }
    }
}

impl Mount {
    /// The mean mount jittered by a few centimetres and several degrees.
    pub fn sample<R: Rng>(rng: &mut R) -> Self {
        let m = Mount::default();
        Mount {
            forward: m.forward + rng.gen_range(-0.02..=0.02),
            up: m.up + rng.gen_range(-0.02..=0.02),
            right: rng.gen_range(-0.015..=0.015),
            pitch_deg: m.pitch_deg + rng.gen_range(-6.0..=6.0),
            yaw_deg: rng.gen_range(-4.0..=4.0),
            roll_deg: rng.gen_range(-4.0..=4.0),
        }
    }

    /// Camera-to-world transform for a body pose (world Y up).
    pub fn camera_to_world(&self, pose: &BodyPose) -> Isometry3<f64> {
        let f = pose.head_forward.try_normalize(1e-12).unwrap_or(Joint::z());
        let u = (pose.head_up - f * pose.head_up.dot(&f))
            .try_normalize(1e-12)
            .unwrap_or(Joint::y());
        let right = f.cross(&u);
        let origin = pose.head + f * self.forward + u * self.up + right * self.right;
        let th = self.pitch_deg.to_radians();
        let z = f * th.cos() - u * th.sin();
        let y = -f * th.sin() - u * th.cos();
        let x = y.cross(&z);
        let base = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        // Yaw about the camera's y (towards the wearer's right = +x), then roll about z.
        let turn =
            Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), self.yaw_deg.to_radians())
                * Rotation3::from_axis_angle(
                    &nalgebra::Vector3::z_axis(),
                    self.roll_deg.to_radians(),
                );
        Isometry3::from_parts(
            Translation3::from(origin),
            UnitQuaternion::from_rotation_matrix(&(base * turn)),
        )
    }
}

/// A small per-frame shake: a smooth random walk of up to `deg` degrees and `metres`.
#[derive(Debug, Clone, PartialEq)]
pub struct Shake {
    offsets: Vec<(Joint, Joint)>,
}

impl Shake {
    /// `frames` samples of a smoothed random walk (exponential smoothing, 0.3 s time constant).
    pub fn sample<R: Rng>(rng: &mut R, frames: usize, fps: f64, deg: f64, metres: f64) -> Self {
        let alpha = 1.0 - (-1.0 / (0.3 * fps)).exp();
        let (mut r, mut t) = (Joint::zeros(), Joint::zeros());
        let mut offsets = Vec::with_capacity(frames);
        for _ in 0..frames {
            let target_r = Joint::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            ) * deg.to_radians();
            let target_t = Joint::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            ) * metres;
            r += (target_r - r) * alpha;
            t += (target_t - t) * alpha;
            offsets.push((r, t));
        }
        Shake { offsets }
    }

    /// No shake.
    pub fn none(frames: usize) -> Self {
        Shake {
            offsets: vec![(Joint::zeros(), Joint::zeros()); frames],
        }
    }

    /// Applies frame `f`'s shake to a camera-to-world transform (in camera coordinates).
    pub fn apply(&self, f: usize, cam_to_world: &Isometry3<f64>) -> Isometry3<f64> {
        let (r, t) = self.offsets.get(f).copied().unwrap_or_default();
        let delta = Isometry3::new(t, r);
        cam_to_world * delta
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_axes_are_a_right_handed_frame_looking_down_the_body() {
        let pose = BodyPose {
            body: [Joint::zeros(); 15],
            pelvis: Joint::zeros(),
            head: Joint::new(0.0, 1.5, 0.0),
            head_forward: Joint::z(),
            head_up: Joint::y(),
            hand_axis: [-Joint::y(); 2],
            palm_normal: [Joint::x(); 2],
        };
        let m = Mount {
            pitch_deg: 90.0,
            ..Mount::default()
        };
        let iso = m.camera_to_world(&pose);
        let r = iso.rotation.to_rotation_matrix();
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        let (x, y, z) = (r * Joint::x(), r * Joint::y(), r * Joint::z());
        // Straight down: optical axis −world y; image down = backwards (−z, towards the chest);
        // image right = the wearer's right = −x for someone facing +z.
        assert!((z + Joint::y()).norm() < 1e-12, "{z:?}");
        assert!((y + Joint::z()).norm() < 1e-12, "{y:?}");
        assert!((x + Joint::x()).norm() < 1e-12, "{x:?}");
        assert!((iso.translation.vector - Joint::new(0.0, 1.6, 0.2)).norm() < 1e-12);
    }
}
