//! Finger jitter: new finger poses from the procedural grips. Six named grips and the blends
//! between them are all the procedural hands show, and the hand-pose network then meets
//! finger poses it has not seen (held-out Leap takes). A jittered hand curls each finger
//! further or less (its three joints together, as real fingers couple), bends each joint a
//! little on its own and spreads the finger sideways, by angles that wander slowly over
//! time; the grip sequence and its timing stay.
//!
//! Works on [`HandPose`] angles, so bone lengths stay exact and the hand stays a hand: flexion
//! is kept within [`FingerJitter::FLEX_DEG`], abduction within ±[`FingerJitter::SPREAD_DEG`].

use rand::Rng;

use crate::hand::HandPose;
use crate::limb_jitter::Wander;

/// Share of a finger's curl offset each joint takes (MCP, PIP, DIP; the thumb's CMC, MCP, IP).
const CURL_SHARE: [f64; 3] = [1.0, 1.1, 0.7];

/// One finger's jitter, degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FingerWander {
    /// Curl of the whole finger, shared by its joints as [`CURL_SHARE`].
    curl: Wander,
    /// Each joint's own bend.
    joints: [Wander; 3],
    /// Sideways spread.
    spread: Wander,
}

/// Per-hand finger jitter of the five fingers (thumb first).
#[derive(Debug, Clone, PartialEq)]
pub struct FingerJitter {
    fingers: [FingerWander; 5],
}

impl FingerJitter {
    /// Flexion of any finger joint stays within this range, degrees (a little
    /// hyper-extension, and no joint bent beyond 110°).
    pub const FLEX_DEG: (f64, f64) = (-10.0, 110.0);
    /// Largest sideways spread, degrees either way.
    pub const SPREAD_DEG: f64 = 30.0;

    /// Random jitter: per finger a curl of −25°–35° offset plus up to 25° of wander, each
    /// joint ±8° plus up to 8°, the spread ±8° plus up to 6° (periods 1.5–5 s).
    pub fn sample<R: Rng>(rng: &mut R) -> Self {
        let fingers = std::array::from_fn(|_| FingerWander {
            curl: Wander::sample(rng, -25.0..=35.0, 25.0),
            joints: std::array::from_fn(|_| Wander::sample(rng, -8.0..=8.0, 8.0)),
            spread: Wander::sample(rng, -8.0..=8.0, 6.0),
        });
        FingerJitter { fingers }
    }

    /// The poses with jittered fingers (`fps` of the poses: the wander runs in seconds).
    pub fn apply(&self, poses: &[HandPose], fps: f64) -> Vec<HandPose> {
        let (lo, hi) = (Self::FLEX_DEG.0.to_radians(), Self::FLEX_DEG.1.to_radians());
        let spread = Self::SPREAD_DEG.to_radians();
        poses
            .iter()
            .enumerate()
            .map(|(f, pose)| {
                let t = f as f64 / fps.max(1e-9);
                let mut out = *pose;
                for (finger, w) in out.fingers.iter_mut().zip(&self.fingers) {
                    let curl = w.curl.at(t);
                    for (k, flex) in finger.flex.iter_mut().enumerate() {
                        let extra = (curl * CURL_SHARE[k] + w.joints[k].at(t)).to_radians();
                        *flex = (*flex + extra).clamp(lo, hi);
                    }
                    finger.abduction =
                        (finger.abduction + w.spread.at(t).to_radians()).clamp(-spread, spread);
                }
                out
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::procedural_motion;
    use rand::SeedableRng;

    fn grips() -> Vec<HandPose> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        procedural_motion(&mut rng, 300, 30.0)
    }

    #[test]
    fn jittered_fingers_stay_in_range_move_smoothly_and_leave_new_poses() {
        let poses = grips();
        let (lo, hi) = (
            FingerJitter::FLEX_DEG.0.to_radians() - 1e-12,
            FingerJitter::FLEX_DEG.1.to_radians() + 1e-12,
        );
        let mut largest_change = 0.0f64;
        for seed in 0..20 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let out = FingerJitter::sample(&mut rng).apply(&poses, 30.0);
            assert_eq!(out.len(), poses.len());
            for (f, (a, b)) in poses.iter().zip(&out).enumerate() {
                for (fa, fb) in a.fingers.iter().zip(&b.fingers) {
                    for k in 0..3 {
                        assert!((lo..=hi).contains(&fb.flex[k]), "frame {f}: {}", fb.flex[k]);
                        largest_change = largest_change.max((fa.flex[k] - fb.flex[k]).abs());
                    }
                    assert!(fb.abduction.abs() <= FingerJitter::SPREAD_DEG.to_radians() + 1e-12);
                }
                // The wander adds at most (25° · 1.1 · ω + 8° · ω) per second to the grips'
                // own motion, ω ≤ 2π / 1.5 s: under 5° per frame at 30 frames/s.
                if f > 0 {
                    for (i, (p, q)) in out[f - 1].fingers.iter().zip(&b.fingers).enumerate() {
                        let own = (0..3)
                            .map(|k| (poses[f - 1].fingers[i].flex[k] - a.fingers[i].flex[k]).abs())
                            .fold(0.0, f64::max);
                        for k in 0..3 {
                            assert!(
                                (p.flex[k] - q.flex[k]).abs() <= own + 5f64.to_radians(),
                                "seed {seed} frame {f} finger {i}: a jump"
                            );
                        }
                    }
                }
            }
        }
        // The jitter is not a no-op: fingers move by tens of degrees somewhere.
        assert!(largest_change > 30f64.to_radians(), "{largest_change} rad");
    }

    #[test]
    fn finger_jitter_repeats_with_the_seed() {
        let poses = grips();
        let make = |seed| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            FingerJitter::sample(&mut rng).apply(&poses, 30.0)
        };
        assert_eq!(make(5), make(5));
        assert_ne!(make(5), make(6));
    }
}
