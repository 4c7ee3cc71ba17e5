//! Subjects: body proportions, girths and hand size, sampled from a seed.
//!
//! Segment lengths are fractions of the standing height H after Drillis & Contini's
//! anthropometric table (upper arm 0.186 H, forearm 0.146 H, thigh 0.245 H, shin 0.246 H,
//! shoulder width 0.259 H, hand 0.108 H), each jittered by a few per cent per subject.

use egomocap_skeleton::Joint;
use rand::Rng;

/// Height of the ball of the foot above the sole, as a fraction of the standing height.
pub const BALL_HEIGHT: f64 = 0.012;

/// One synthetic person's skeleton and shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Subject {
    /// Standing height, metres (1.5–1.95).
    pub height: f64,
    /// Neck base → shoulder joint, metres.
    pub clavicle: f64,
    /// Shoulder → elbow, metres.
    pub upper_arm: f64,
    /// Elbow → wrist, metres.
    pub forearm: f64,
    /// Pelvis centre → each hip joint, metres.
    pub half_hip: f64,
    /// Pelvis centre → neck base, metres.
    pub torso: f64,
    /// Hip → knee, metres.
    pub thigh: f64,
    /// Knee → ankle, metres.
    pub shin: f64,
    /// Ankle → ball of the foot, metres.
    pub foot: f64,
    /// Ankle height above the sole, metres.
    pub ankle_height: f64,
    /// Height of the ball of the foot above the sole, metres.
    pub ball_height: f64,
    /// Neck base → skull base (the head joint the camera hangs from), metres.
    pub neck: f64,
    /// Wrist → tip of the middle finger, metres.
    pub hand_length: f64,
    /// Girth multiplier of every limb and torso radius (0.85–1.3).
    pub girth: f64,
}

impl Subject {
    /// A subject with exactly the table's proportions.
    pub fn average(height: f64) -> Self {
        Subject {
            height,
            clavicle: 0.1295 * height,
            upper_arm: 0.186 * height,
            forearm: 0.146 * height,
            half_hip: 0.05 * height,
            torso: 0.288 * height,
            thigh: 0.245 * height,
            shin: 0.246 * height,
            foot: 0.11 * height,
            ankle_height: 0.039 * height,
            ball_height: BALL_HEIGHT * height,
            neck: 0.07 * height,
            hand_length: 0.108 * height,
            girth: 1.0,
        }
    }

    /// A random subject: height uniform in 1.5–1.95 m, every length jittered by up to ±6 %
    /// (±10 % for the hand), girth in 0.85–1.3.
    pub fn sample<R: Rng>(rng: &mut R) -> Self {
        let mut s = Subject::average(rng.gen_range(1.5..=1.95));
        let mut jitter = |v: &mut f64, amount: f64| *v *= 1.0 + rng.gen_range(-amount..=amount);
        for v in [
            &mut s.clavicle,
            &mut s.upper_arm,
            &mut s.forearm,
            &mut s.half_hip,
            &mut s.torso,
            &mut s.thigh,
            &mut s.shin,
            &mut s.foot,
            &mut s.neck,
        ] {
            jitter(v, 0.06);
        }
        jitter(&mut s.hand_length, 0.10);
        s.girth = rng.gen_range(0.85..=1.3);
        s
    }

    /// The subject whose bones are those of a body model's rest skeleton, so that the
    /// retargeted skeleton has the model's own proportions: `rest` are the model's body-15 and
    /// hand-21 label points standing at rest (world frame: metres, +Y up, soles at y = 0),
    /// `skull_base` its head joint there (the camera hangs from it) and `height` its standing
    /// height (metres). Left and right lengths are averaged (the retarget gives both sides one
    /// length); the girth, which only the capsule body and the visibility tolerance use, is 1.
    pub fn from_rest_labels(
        body: &[Joint; 15],
        right_hand: &[Joint; 21],
        left_hand: &[Joint; 21],
        skull_base: Joint,
        height: f64,
    ) -> Self {
        let d = |a: usize, b: usize| (body[a] - body[b]).norm();
        let pelvis = (body[7] + body[11]) / 2.0;
        let hand = |h: &[Joint; 21]| (h[12] - h[0]).norm();
        Subject {
            height,
            clavicle: (d(1, 0) + d(4, 0)) / 2.0,
            upper_arm: (d(2, 1) + d(5, 4)) / 2.0,
            forearm: (d(3, 2) + d(6, 5)) / 2.0,
            half_hip: d(7, 11) / 2.0,
            torso: (body[0] - pelvis).norm(),
            thigh: (d(8, 7) + d(12, 11)) / 2.0,
            shin: (d(9, 8) + d(13, 12)) / 2.0,
            foot: (d(10, 9) + d(14, 13)) / 2.0,
            ankle_height: (body[9].y + body[13].y) / 2.0,
            ball_height: (body[10].y + body[14].y) / 2.0,
            neck: (skull_base - body[0]).norm(),
            hand_length: (hand(right_hand) + hand(left_hand)) / 2.0,
            girth: 1.0,
        }
    }

    /// Leg length from hip joint to sole, metres.
    pub fn leg(&self) -> f64 {
        self.thigh + self.shin + self.ankle_height
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn average_proportions_add_up_to_a_person() {
        let s = Subject::average(1.75);
        // Sole → hip → neck base → skull base, plus ~0.11 H of skull above it, is the height.
        let stature = s.leg() + s.torso + s.neck + 0.11 * s.height;
        assert!((stature - 1.75).abs() < 0.05, "{stature}");
        // Shoulder width 0.259 H.
        assert!((2.0 * s.clavicle - 0.259 * 1.75).abs() < 1e-12);
    }

    /// A skeleton laid out by hand with known lengths gives them back.
    #[test]
    fn a_subject_from_rest_labels_has_their_lengths() {
        let j = |x: f64, y: f64, z: f64| Joint::new(x, y, z);
        let body = [
            j(0.0, 1.45, 0.0),
            j(-0.18, 1.38, 0.0),
            j(-0.2, 1.08, 0.0),
            j(-0.2, 0.83, 0.0),
            j(0.18, 1.38, 0.0),
            j(0.2, 1.08, 0.0),
            j(0.2, 0.83, 0.0),
            j(-0.09, 0.9, 0.0),
            j(-0.09, 0.48, 0.0),
            j(-0.09, 0.08, 0.0),
            j(-0.09, 0.03, 0.15),
            j(0.09, 0.9, 0.0),
            j(0.09, 0.48, 0.0),
            j(0.09, 0.08, 0.0),
            j(0.09, 0.03, 0.15),
        ];
        let mut hand = [j(-0.2, 0.83, 0.0); 21];
        hand[12] = j(-0.2, 0.64, 0.0);
        let mut left = [j(0.2, 0.83, 0.0); 21];
        left[12] = j(0.2, 0.66, 0.0);
        let s = Subject::from_rest_labels(&body, &hand, &left, j(0.0, 1.55, 0.02), 1.7);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(s.upper_arm, 0.3f64.hypot(0.02)));
        assert!(close(s.forearm, 0.25));
        assert!(close(s.thigh, 0.42) && close(s.shin, 0.40));
        assert!(close(s.half_hip, 0.09) && close(s.torso, 0.55));
        assert!(close(s.foot, 0.05f64.hypot(0.15)));
        assert!(close(s.ankle_height, 0.08) && close(s.ball_height, 0.03));
        assert!(close(s.neck, 0.1f64.hypot(0.02)) && close(s.hand_length, 0.18));
        assert!(close(s.clavicle, 0.18f64.hypot(0.07)));
    }

    #[test]
    fn sampled_subjects_vary_within_their_ranges_and_repeat_per_seed() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let subjects: Vec<Subject> = (0..200).map(|_| Subject::sample(&mut rng)).collect();
        assert!(subjects
            .iter()
            .all(|s| (1.5..=1.95).contains(&s.height) && (0.85..=1.3).contains(&s.girth)));
        let (lo, hi) = subjects.iter().fold((9.0f64, 0.0f64), |(lo, hi), s| {
            (lo.min(s.height), hi.max(s.height))
        });
        assert!(lo < 1.55 && hi > 1.9, "{lo}..{hi}");
        let mut again = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        assert_eq!(Subject::sample(&mut again), subjects[0]);
    }
}
