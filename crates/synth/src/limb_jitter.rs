//! Limb jitter: new poses from a mocap clip. The few clips there are repeat the same arm and
//! leg poses; the body network then meets a run or a kick it has not seen (validation error
//! on held-out clips is two to four times that of the procedural actions). A sequence with
//! limb jitter turns each shoulder and hip (ball joints) about an axis fixed in the body and
//! bends each elbow and knee (hinges) further, by angles that wander slowly over time, and
//! carries the rest of the limb along; the torso, the head and the clip's timing stay.
//!
//! Works on a [`BodyTrack`] in the mocap's own frame before retargeting, which keeps only
//! bone directions: the subject's bone lengths stay exact.

use egomocap_skeleton::mocap::body15::BodyTrack;
use egomocap_skeleton::Joint;
use nalgebra::{Rotation3, Unit};
use rand::Rng;

/// One limb's joints, body-15 mo2cap2.
#[derive(Clone, Copy)]
struct Limb {
    /// The ball joint (shoulder or hip), the hinge (elbow or knee), the end (wrist or ankle).
    root: usize,
    mid: usize,
    end: usize,
    /// The toe ball beyond the ankle.
    foot: Option<usize>,
    /// The hand at the wrist: its index in the track's (left, right) hand arrays.
    hand: Option<usize>,
}

/// Right arm, left arm, right leg, left leg.
const LIMBS: [Limb; 4] = [
    Limb {
        root: 1,
        mid: 2,
        end: 3,
        foot: None,
        hand: Some(1),
    },
    Limb {
        root: 4,
        mid: 5,
        end: 6,
        foot: None,
        hand: Some(0),
    },
    Limb {
        root: 7,
        mid: 8,
        end: 9,
        foot: Some(10),
        hand: None,
    },
    Limb {
        root: 11,
        mid: 12,
        end: 13,
        foot: Some(14),
        hand: None,
    },
];

/// A slow wander: offset + amplitude · sin(ω t + φ), degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Wander {
    offset: f64,
    amplitude: f64,
    omega: f64,
    phase: f64,
}

impl Wander {
    pub(crate) fn sample<R: Rng>(
        rng: &mut R,
        offset: std::ops::RangeInclusive<f64>,
        amplitude: f64,
    ) -> Self {
        Wander {
            offset: rng.gen_range(offset),
            amplitude: rng.gen_range(0.0..=amplitude),
            omega: std::f64::consts::TAU / rng.gen_range(1.5..=5.0),
            phase: rng.gen_range(0.0..std::f64::consts::TAU),
        }
    }

    pub(crate) fn at(&self, t: f64) -> f64 {
        self.offset + self.amplitude * (self.omega * t + self.phase).sin()
    }
}

/// One limb's jitter.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LimbTurn {
    /// Unit axis of the ball joint's turn in the body frame (right, up, forward).
    axis: [f64; 3],
    /// The ball joint's turn, degrees.
    turn: Wander,
    /// Extra bend of the hinge, degrees (negative values count as 0).
    bend: Wander,
}

/// Per-sequence limb jitter of the four limbs.
#[derive(Debug, Clone, PartialEq)]
pub struct LimbJitter {
    limbs: [LimbTurn; 4],
}

impl LimbJitter {
    /// Largest turn of a shoulder or hip, degrees (offset up to 15° plus a wander up to 20°).
    pub const MAX_TURN_DEG: f64 = 35.0;
    /// Largest extra bend of an elbow or knee, degrees.
    pub const MAX_BEND_DEG: f64 = 40.0;
    /// A hinge is never bent beyond this angle between its two bones, degrees.
    pub const MAX_HINGE_DEG: f64 = 150.0;

    /// Random jitter of every limb: a ball-joint axis uniform on the sphere (in the body's
    /// frame), a turn of ±15° offset plus a sinusoidal wander of up to 20° (periods 1.5–5 s),
    /// and an extra hinge bend of −10°–25° offset plus up to 15° of wander.
    pub fn sample<R: Rng>(rng: &mut R) -> Self {
        let limbs = std::array::from_fn(|_| {
            let axis = loop {
                let v = Joint::new(
                    rng.gen_range(-1.0..=1.0),
                    rng.gen_range(-1.0..=1.0),
                    rng.gen_range(-1.0..=1.0),
                );
                let n = v.norm();
                if (0.1..=1.0).contains(&n) {
                    break [v.x / n, v.y / n, v.z / n];
                }
            };
            LimbTurn {
                axis,
                turn: Wander::sample(rng, -15.0..=15.0, 20.0),
                bend: Wander::sample(rng, -10.0..=25.0, 15.0),
            }
        });
        LimbJitter { limbs }
    }

    /// The track with jittered limbs (`fps` of the track: the wander runs in seconds).
    pub fn apply(&self, track: &BodyTrack) -> BodyTrack {
        let mut out = track.clone();
        for (f, body) in out.body.iter_mut().enumerate() {
            let t = f as f64 / track.fps.max(1e-9);
            let src = track.body[f];
            let up = Joint::y();
            for (limb, joints) in self.limbs.iter().zip(&LIMBS) {
                let Limb {
                    root,
                    mid,
                    end,
                    foot,
                    hand,
                } = *joints;
                // The body frame of this limb's girdle: right from the hips or shoulders.
                let (r, l) = if root >= 7 { (7, 11) } else { (1, 4) };
                let right = (src[r] - src[l]).try_normalize(1e-9).unwrap_or(-Joint::x());
                let forward = up.cross(&right).try_normalize(1e-9).unwrap_or(Joint::z());
                let body_up = right.cross(&forward);
                let axis = right * limb.axis[0] + body_up * limb.axis[1] + forward * limb.axis[2];
                let ball = Rotation3::from_axis_angle(
                    &Unit::new_normalize(axis),
                    limb.turn.at(t).to_radians(),
                );
                let (upper, lower) = (src[mid] - src[root], src[end] - src[mid]);
                // Straight knees bend backwards (about the body's left), straight elbows
                // forwards (about its right).
                let fallback = if root >= 7 { -right } else { right };
                let hinge = hinge_turn(upper, lower, fallback, limb.bend.at(t).max(0.0));
                let distal = ball * hinge;
                body[mid] = src[root] + ball * upper;
                body[end] = body[mid] + distal * lower;
                if let Some(foot) = foot {
                    body[foot] = body[end] + distal * (src[foot] - src[end]);
                }
                if let Some(h) = hand {
                    out.hand_axis[f][h] = distal * track.hand_axis[f][h];
                    out.palm_normal[f][h] = distal * track.palm_normal[f][h];
                }
            }
        }
        out
    }
}

/// The turn of a hinge's lower bone that bends it `extra_deg` further, about the plane of
/// the two bones (or, when they are nearly straight, about `fallback`: the body's left for a
/// knee, its right for an elbow, so that a straight leg bends backwards, an arm forwards);
/// capped at [`LimbJitter::MAX_HINGE_DEG`] between the bones.
fn hinge_turn(upper: Joint, lower: Joint, fallback: Joint, extra_deg: f64) -> Rotation3<f64> {
    let (nu, nl) = (upper.norm(), lower.norm());
    if nu < 1e-9 || nl < 1e-9 || extra_deg <= 0.0 {
        return Rotation3::identity();
    }
    let plane = upper.cross(&lower) / (nu * nl);
    // The fallback, without its component along the upper bone, weighs in where the bones
    // are straight: the axis turns smoothly as a limb straightens.
    let side = fallback - upper * (fallback.dot(&upper) / (nu * nu));
    let Some(axis) = (plane + side * 0.25).try_normalize(1e-9) else {
        return Rotation3::identity();
    };
    let bent = upper.angle(&lower).to_degrees();
    let extra = extra_deg
        .min(LimbJitter::MAX_BEND_DEG)
        .min((LimbJitter::MAX_HINGE_DEG - bent).max(0.0));
    Rotation3::from_axis_angle(&Unit::new_unchecked(axis), extra.to_radians())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::cmu_walk;
    use rand::SeedableRng;

    fn draw(seed: u64) -> LimbJitter {
        LimbJitter::sample(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
    }

    #[test]
    fn jitter_keeps_bone_lengths_torso_and_head_and_changes_the_limbs() {
        let track = cmu_walk();
        let out = draw(3).apply(&track);
        assert_eq!(out.body.len(), track.body.len());
        let mut moved = 0.0f64;
        for (a, b) in track.body.iter().zip(&out.body) {
            for &(p, c) in &[
                (1, 2),
                (2, 3),
                (4, 5),
                (5, 6),
                (7, 8),
                (8, 9),
                (9, 10),
                (11, 12),
                (12, 13),
                (13, 14),
            ] {
                let (la, lb) = ((a[c] - a[p]).norm(), (b[c] - b[p]).norm());
                assert!((la - lb).abs() < 1e-9, "bone {p}-{c}: {la} vs {lb}");
            }
            // Neck, shoulders and hips stay.
            for j in [0, 1, 4, 7, 11] {
                assert_eq!(a[j], b[j]);
            }
            for j in [3, 6, 9, 13] {
                moved = moved.max((a[j] - b[j]).norm());
            }
        }
        assert_eq!(out.head, track.head);
        assert_eq!(out.head_forward, track.head_forward);
        assert!(moved > 0.05, "the limbs hardly moved: {moved} m");
        // Hands turn with the forearms: the hand axis keeps its angle to the forearm.
        for f in (0..track.body.len()).step_by(50) {
            for (h, (e, w)) in [(0, (5, 6)), (1, (2, 3))] {
                let before = (track.body[f][w] - track.body[f][e]).angle(&track.hand_axis[f][h]);
                let after = (out.body[f][w] - out.body[f][e]).angle(&out.hand_axis[f][h]);
                assert!((before - after).abs() < 1e-9, "frame {f} hand {h}");
            }
        }
    }

    #[test]
    fn hinges_bend_further_within_their_limit_and_straight_limbs_bend_the_right_way() {
        // A straight leg pointing down, the body facing +z (left = +x): the knee bends the
        // shin backwards (−z).
        let r = hinge_turn(-Joint::y(), -Joint::y(), Joint::x(), 30.0);
        let shin = r * -Joint::y();
        assert!(shin.z < -0.4 && (shin.angle(&-Joint::y()).to_degrees() - 30.0).abs() < 1e-9);
        // A straight arm hanging down, the body's right (−x) as the fallback: the forearm
        // comes forwards (+z).
        let forearm = hinge_turn(-Joint::y(), -Joint::y(), -Joint::x(), 30.0) * -Joint::y();
        assert!(forearm.z > 0.4, "{forearm:?}");
        // A bent limb bends further in its own plane.
        let upper = -Joint::y();
        let lower = Joint::new(0.0, -0.5, 0.5).normalize();
        let r = hinge_turn(upper, lower, Joint::x(), 20.0);
        let turned = r * lower;
        assert!((upper.angle(&turned) - upper.angle(&lower) - 20f64.to_radians()).abs() < 1e-2);
        // Never beyond the hinge limit: 140° bent plus 40° stops at 150°; a limb folded
        // beyond it stays as it is; no bend for no extra angle.
        let near = Joint::new(0.0, 40f64.to_radians().cos(), 40f64.to_radians().sin());
        let a = (hinge_turn(upper, near, Joint::x(), 40.0) * near)
            .angle(&upper)
            .to_degrees();
        assert!(a > 140.0 && a <= LimbJitter::MAX_HINGE_DEG + 1e-6, "{a}");
        let folded = Joint::new(0.0, 0.9, 0.3).normalize();
        assert_eq!(
            hinge_turn(upper, folded, Joint::x(), 40.0),
            Rotation3::identity()
        );
        assert_eq!(
            hinge_turn(upper, lower, Joint::x(), 0.0),
            Rotation3::identity()
        );
    }

    #[test]
    fn limb_jitter_repeats_with_the_seed() {
        assert_eq!(draw(8), draw(8));
        assert_ne!(draw(8), draw(9));
        let track = cmu_walk();
        assert_eq!(draw(8).apply(&track).body, draw(8).apply(&track).body);
    }
}
