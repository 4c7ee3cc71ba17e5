//! Random grips: finger poses drawn finger by finger instead of from the six named grips.
//!
//! Why: the hand-pose network trained on the named grips (and their jittered variants) meets
//! held-out recorded hands with poses no grip has — a gun (thumb and index out, the rest
//! curled), a flapping open hand — and scores 40–58 mm on them against 24 mm on procedural
//! hands (`eval hands --part stage`, docs/hands.md). A random grip curls each finger on its
//! own, so any combination of extended, half-bent and curled fingers occurs, with hooked
//! (knuckle straight, the rest bent) and flat (knuckle bent, the rest straight) fingers, a
//! spread from closed to splayed, and the thumb anywhere in its range. The grips chain with the
//! timing of [`crate::hand::procedural_motion`].
//!
//! Angles stay within [`FingerJitter::FLEX_DEG`] and ±[`FingerJitter::SPREAD_DEG`], so the
//! hand stays a hand (bone lengths are exact by construction of [`crate::hand::joints`]).

use rand::Rng;

use crate::finger_jitter::FingerJitter;
use crate::hand::{grip_chain, FingerAngles, HandPose};

/// Flexion of a fully curled finger's MCP, PIP and DIP, degrees (the fist's, rounded).
const CURL_DEG: [f64; 3] = [90.0, 100.0, 65.0];
/// Sideways spread of each finger of an open hand, degrees (thumb first; the grips' table).
const SPREAD_DEG: [f64; 5] = [0.0, 8.0, 0.0, -7.0, -15.0];

/// A curl in [−0.08, 1]: extended, half-bent or curled with probabilities 0.35, 0.3, 0.35.
fn curl<R: Rng>(rng: &mut R) -> f64 {
    match rng.gen_range(0.0..1.0) {
        x if x < 0.35 => rng.gen_range(-0.08..0.15),
        x if x < 0.65 => rng.gen_range(0.15..0.7),
        _ => rng.gen_range(0.7..1.0),
    }
}

/// One random finger pose (see the module documentation).
pub fn random_grip<R: Rng>(rng: &mut R) -> HandPose {
    let (lo, hi) = FingerJitter::FLEX_DEG;
    let flex = |d: f64| d.clamp(lo, hi).to_radians();
    let abduction = |d: f64| {
        d.clamp(-FingerJitter::SPREAD_DEG, FingerJitter::SPREAD_DEG)
            .to_radians()
    };
    // Fingers often move together: half of them follow the hand's own curl.
    let hand_curl = curl(rng);
    let spread = rng.gen_range(-0.3..1.8);
    let mut fingers = [FingerAngles::default(); 5];
    fingers[0] = FingerAngles {
        flex: [
            flex(rng.gen_range(-10.0..60.0)),
            flex(rng.gen_range(-10.0..70.0)),
            flex(rng.gen_range(-10.0..80.0)),
        ],
        abduction: abduction(rng.gen_range(-20.0..35.0)),
    };
    for (i, finger) in fingers.iter_mut().enumerate().skip(1) {
        let c = if rng.gen_bool(0.5) {
            (hand_curl + rng.gen_range(-0.1..0.1)).clamp(-0.08, 1.0)
        } else {
            curl(rng)
        };
        // Shares of the curl at MCP, PIP, DIP: plain, hooked or flat.
        let share = match rng.gen_range(0.0..1.0) {
            x if x < 0.7 => [1.0, 1.0, 1.0],
            x if x < 0.85 => [0.3, 1.1, 1.1],
            _ => [1.1, 0.3, 0.3],
        };
        *finger = FingerAngles {
            flex: std::array::from_fn(|k| {
                flex(CURL_DEG[k] * c * share[k] + rng.gen_range(-8.0..8.0))
            }),
            abduction: abduction(SPREAD_DEG[i] * spread * (1.0 - c) + rng.gen_range(-5.0..5.0)),
        };
    }
    HandPose { fingers }
}

/// Finger motion of random grips: held 0.5–2.5 s, staggered smoothstep transitions, as
/// [`crate::hand::procedural_motion`].
pub fn random_grip_motion<R: Rng>(rng: &mut R, frames: usize, fps: f64) -> Vec<HandPose> {
    grip_chain(rng, frames, fps, random_grip)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::{Grip, GRIPS};
    use rand::SeedableRng;

    fn draws(n: usize) -> Vec<HandPose> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        (0..n).map(|_| random_grip(&mut rng)).collect()
    }

    #[test]
    fn random_grips_stay_within_the_hands_range() {
        let (lo, hi) = (
            FingerJitter::FLEX_DEG.0.to_radians() - 1e-12,
            FingerJitter::FLEX_DEG.1.to_radians() + 1e-12,
        );
        for (n, pose) in draws(2000).iter().enumerate() {
            for f in &pose.fingers {
                assert!(
                    f.flex.iter().all(|x| (lo..=hi).contains(x)),
                    "draw {n}: {f:?}"
                );
                assert!(f.abduction.abs() <= FingerJitter::SPREAD_DEG.to_radians() + 1e-12);
            }
        }
    }

    /// Whether a finger (1–4) is extended (every joint under 25°) or curled (the MCP and PIP
    /// both over 60°).
    fn state(f: &FingerAngles) -> Option<bool> {
        let d = f.flex.map(f64::to_degrees);
        if d.iter().all(|&x| x < 25.0) {
            Some(true)
        } else if d[0] > 60.0 && d[1] > 60.0 {
            Some(false)
        } else {
            None
        }
    }

    #[test]
    fn every_combination_of_extended_and_curled_fingers_occurs() {
        // 16 patterns of the four fingers, each extended or curled; the named grips show 3
        // (open, point, fist).
        let pattern = |p: &HandPose| -> Option<usize> {
            (1..5).try_fold(0, |acc, i| {
                state(&p.fingers[i]).map(|e| acc * 2 + usize::from(e))
            })
        };
        let mut seen = [0usize; 16];
        for p in draws(20_000) {
            if let Some(k) = pattern(&p) {
                seen[k] += 1;
            }
        }
        assert!(seen.iter().all(|&n| n >= 5), "{seen:?}");
        let named: std::collections::BTreeSet<usize> =
            GRIPS.iter().filter_map(|g| pattern(&g.pose())).collect();
        assert!(named.len() <= 3, "{named:?}");
        // A gun: index out, middle to pinky curled, the thumb stretched away from the palm.
        let gun = draws(20_000).into_iter().any(|p| {
            pattern(&p) == Some(0b1000)
                && p.fingers[0].flex.iter().all(|x| x.to_degrees() < 15.0)
                && p.fingers[0].abduction.to_degrees() > 15.0
        });
        assert!(gun);
        assert_eq!(pattern(&Grip::Fist.pose()), Some(0));
    }

    #[test]
    fn random_grip_motion_is_smooth_and_seeded() {
        let make = |seed| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            random_grip_motion(&mut rng, 600, 30.0)
        };
        let m = make(3);
        assert_eq!(m.len(), 600);
        for w in m.windows(2) {
            for f in 0..5 {
                for k in 0..3 {
                    let step = (w[1].fingers[f].flex[k] - w[0].fingers[f].flex[k]).abs();
                    assert!(step < 0.45, "a {step} rad jump in one frame");
                }
            }
        }
        assert_eq!(make(3), m);
        assert_ne!(make(4), m);
    }
}
