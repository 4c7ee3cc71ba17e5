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

    /// The camera's optical centre (world frame) for a skull base `head` with orthonormal
    /// axes `forward` and `up`.
    pub fn optical_centre(&self, head: Joint, forward: Joint, up: Joint) -> Joint {
        head + forward * self.forward + up * self.up + forward.cross(&up) * self.right
    }

    /// Camera-to-world transform for a body pose (world Y up).
    pub fn camera_to_world(&self, pose: &BodyPose) -> Isometry3<f64> {
        let (f, u, _) = head_axes(pose);
        let origin = self.optical_centre(pose.head, f, u);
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

/// The head's orthonormal axes (forward, up, right = forward × up), world frame: `up` made
/// orthogonal to `forward`, with +z and +y as fallbacks for degenerate poses.
fn head_axes(pose: &BodyPose) -> (Joint, Joint, Joint) {
    let f = pose.head_forward.try_normalize(1e-12).unwrap_or(Joint::z());
    let u = (pose.head_up - f * pose.head_up.dot(&f))
        .try_normalize(1e-12)
        .unwrap_or(Joint::y());
    (f, u, f.cross(&u))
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

/// Where the wearer looks, on top of the clip's own head motion: per frame a pitch (degrees,
/// positive = looking further down) and a yaw (degrees, positive = towards the wearer's
/// right) of the head about the skull base. Mocap clips keep their actor's gaze (CMU 131_01
/// walks looking ahead, 131_02 looking at the floor); this widens the camera's views of the
/// body beyond the few clips there are.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadLook {
    /// (pitch, yaw) per frame, degrees.
    angles: Vec<(f64, f64)>,
}

impl HeadLook {
    /// Range of the sequence's mean pitch, degrees (down positive).
    pub const PITCH_DEG: std::ops::RangeInclusive<f64> = -15.0..=55.0;
    /// Range of the sequence's mean yaw, degrees.
    pub const YAW_DEG: std::ops::RangeInclusive<f64> = -35.0..=35.0;
    /// Largest slow wander around the mean, degrees.
    pub const WANDER_DEG: f64 = 12.0;

    /// A random gaze for `frames` frames at `fps`: a mean pitch and yaw drawn uniformly from
    /// [`Self::PITCH_DEG`] and [`Self::YAW_DEG`], each wandering sinusoidally around it (up to
    /// [`Self::WANDER_DEG`], a period of 2–6 s, a random phase).
    pub fn sample<R: Rng>(rng: &mut R, frames: usize, fps: f64) -> Self {
        let pitch = rng.gen_range(Self::PITCH_DEG);
        let yaw = rng.gen_range(Self::YAW_DEG);
        let mut wander = || {
            let amplitude = rng.gen_range(0.0..=Self::WANDER_DEG);
            let omega = std::f64::consts::TAU / rng.gen_range(2.0..=6.0);
            let phase = rng.gen_range(0.0..std::f64::consts::TAU);
            move |t: f64| amplitude * (omega * t + phase).sin()
        };
        let (wp, wy) = (wander(), wander());
        let angles = (0..frames)
            .map(|f| {
                let t = f as f64 / fps;
                (pitch + wp(t), yaw + wy(t))
            })
            .collect();
        HeadLook { angles }
    }

    /// One pitch and yaw (degrees) for every frame.
    pub fn constant(frames: usize, pitch_deg: f64, yaw_deg: f64) -> Self {
        HeadLook {
            angles: vec![(pitch_deg, yaw_deg); frames],
        }
    }

    /// The mean (pitch, yaw) over the frames, degrees.
    pub fn mean_deg(&self) -> (f64, f64) {
        let n = self.angles.len().max(1) as f64;
        let (p, y) = self
            .angles
            .iter()
            .fold((0.0, 0.0), |(p, y), a| (p + a.0, y + a.1));
        (p / n, y / n)
    }

    /// Turns frame `f`'s head (its forward and up directions; the skull base stays): first the
    /// yaw about the head's up axis, then the pitch about its left–right axis. Frames past the
    /// end keep the head as it is.
    pub fn apply(&self, f: usize, pose: &mut BodyPose) {
        let Some(&(pitch, yaw)) = self.angles.get(f) else {
            return;
        };
        let (fw, up, right) = head_axes(pose);
        let (sy, cy) = yaw.to_radians().sin_cos();
        let fw = fw * cy + right * sy;
        let (sp, cp) = pitch.to_radians().sin_cos();
        pose.head_forward = fw * cp - up * sp;
        pose.head_up = up * cp + fw * sp;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn standing() -> BodyPose {
        BodyPose {
            body: [Joint::zeros(); 15],
            pelvis: Joint::zeros(),
            head: Joint::new(0.0, 1.5, 0.0),
            head_forward: Joint::z(),
            head_up: Joint::y(),
            hand_axis: [-Joint::y(); 2],
            palm_normal: [Joint::x(); 2],
        }
    }

    #[test]
    fn a_head_look_turns_the_camera_by_its_angles() {
        let m = Mount::default();
        let before = m.camera_to_world(&standing());
        // Looking 30° further down tilts the optical axis by 30° about the wearer's left–right
        // axis: from 84° below straight ahead to 114°, i.e. past the vertical towards the back.
        let mut pose = standing();
        HeadLook::constant(1, 30.0, 0.0).apply(0, &mut pose);
        let after = m.camera_to_world(&pose);
        let axis = |c: &Isometry3<f64>| c.rotation * Joint::z();
        let angle = axis(&before).angle(&axis(&after)).to_degrees();
        assert!((angle - 30.0).abs() < 1e-9, "{angle}");
        let want = Joint::new(0.0, -114f64.to_radians().sin(), 114f64.to_radians().cos());
        assert!((axis(&after) - want).norm() < 1e-12, "{:?}", axis(&after));
        assert!((pose.head_forward - Joint::new(0.0, -0.5, 0.75f64.sqrt())).norm() < 1e-12);
        // Turning 90° right (yaw) faces −x for someone facing +z with up +y (right = f × u).
        let mut pose = standing();
        HeadLook::constant(1, 0.0, 90.0).apply(0, &mut pose);
        assert!(
            (pose.head_forward + Joint::x()).norm() < 1e-12,
            "{:?}",
            pose.head_forward
        );
        assert!((pose.head_up - Joint::y()).norm() < 1e-12);
        // The head stays orthonormal and in place; past the last frame nothing changes.
        let mut pose = standing();
        HeadLook::constant(1, 40.0, -25.0).apply(0, &mut pose);
        assert!((pose.head_forward.norm() - 1.0).abs() < 1e-12);
        assert!(pose.head_forward.dot(&pose.head_up).abs() < 1e-12);
        assert_eq!(pose.head, standing().head);
        let mut pose = standing();
        HeadLook::constant(1, 40.0, 0.0).apply(1, &mut pose);
        assert_eq!(pose, standing());
    }

    #[test]
    fn sampled_head_looks_stay_in_range_wander_smoothly_and_repeat_with_the_seed() {
        use rand::SeedableRng;
        let draw =
            |seed| HeadLook::sample(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed), 300, 30.0);
        assert_eq!(draw(4), draw(4));
        assert_ne!(draw(4), draw(5));
        let (lo_p, hi_p) = (*HeadLook::PITCH_DEG.start(), *HeadLook::PITCH_DEG.end());
        let (lo_y, hi_y) = (*HeadLook::YAW_DEG.start(), *HeadLook::YAW_DEG.end());
        let w = HeadLook::WANDER_DEG;
        let mut means = Vec::new();
        for seed in 0..200 {
            let look = draw(seed);
            for pair in look.angles.windows(2) {
                // At most 12° · 2π / 2 s per second: under 1.3° per frame at 30 frames/s.
                assert!((pair[1].0 - pair[0].0).abs() < 1.3 && (pair[1].1 - pair[0].1).abs() < 1.3);
            }
            for &(p, y) in &look.angles {
                assert!(p >= lo_p - w && p <= hi_p + w && y >= lo_y - w && y <= hi_y + w);
            }
            means.push(look.mean_deg().0);
        }
        // The sequences' mean pitches cover the range (uniform: about 20 mean values per 7°).
        let below = means.iter().filter(|&&p| p < 0.0).count();
        let far_down = means.iter().filter(|&&p| p > 40.0).count();
        assert!(below > 20 && far_down > 20, "{below} {far_down}");
    }

    #[test]
    fn camera_axes_are_a_right_handed_frame_looking_down_the_body() {
        let pose = standing();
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
