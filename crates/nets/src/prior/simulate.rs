//! The refinement test bench: single-frame estimation errors simulated on true whole-body
//! motion, and the scores of a refined sequence.
//!
//! The simulated estimator's error per joint is Gaussian noise whose size grows with the
//! joint's distance from the camera, larger for the limb ends and the hands, part white and
//! part slowly drifting (real per-frame networks are biased for a while, not only jittery);
//! joints hidden behind the torso or far outside the lens' view make occasional gross errors
//! lasting several frames; and an uncertainty in [0, 1] that rises with the actual error
//! (noisily, as a real network's would). Hands are placed at the estimated wrists, so their
//! absolute error includes the wrist's.

use egomocap_skeleton::metrics::pa_joint_errors;
use egomocap_skeleton::Joint;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::features::{WholeBody, LEFT, RIGHT, WHOLE};
use super::refine::Observation;

/// Sizes of the simulated estimator's errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorModel {
    /// Per body joint, the noise's standard deviation per axis at 0.5 m from the camera,
    /// metres; it grows linearly with distance (× (0.5 + d) / 1 m).
    pub body_sigma: [f64; 15],
    /// Hand joints relative to the wrist, metres at 0.5 m.
    pub hand_sigma: f64,
    /// Share of the noise variance that drifts (AR(1), per-frame correlation `drift_rho`).
    pub drift_share: f64,
    pub drift_rho: f64,
    /// Chance that an occluded stretch of a joint goes grossly wrong.
    pub gross_chance: f64,
    /// Size range of a gross error, metres.
    pub gross_size: [f64; 2],
    /// Random occlusions besides the torso's: events per joint per frame and their length.
    pub occlusion_rate: f64,
    pub occlusion_frames: [usize; 2],
    /// Noise on the uncertainty signal (standard deviation).
    pub uncertainty_noise: f64,
}

impl Default for ErrorModel {
    fn default() -> Self {
        ErrorModel {
            // neck, r shoulder/elbow/wrist, l shoulder/elbow/wrist, r hip/knee/ankle/foot, l …
            body_sigma: [
                0.008, 0.012, 0.02, 0.028, 0.012, 0.02, 0.028, 0.018, 0.025, 0.032, 0.035, 0.018,
                0.025, 0.032, 0.035,
            ],
            hand_sigma: 0.012,
            drift_share: 0.75,
            drift_rho: 0.95,
            gross_chance: 0.4,
            gross_size: [0.1, 0.3],
            occlusion_rate: 1.0 / 200.0,
            occlusion_frames: [5, 30],
            uncertainty_noise: 0.1,
        }
    }
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn v(p: [f32; 3]) -> [f64; 3] {
    [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]
}

fn norm3(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Whether joint `p` is hidden from the camera (at the origin) by the torso, a capsule of
/// radius 0.13 m from the neck to the mid-hip, or lies more than 100° off the optical axis.
pub fn hidden(pose: &WholeBody, p: [f32; 3]) -> bool {
    let p = v(p);
    let d = norm3(p);
    if d < 1e-6 {
        return false;
    }
    if p[2] / d < (100f64).to_radians().cos() {
        return true;
    }
    let a = v(pose[0]);
    let h = v([
        0.5 * (pose[7][0] + pose[11][0]),
        0.5 * (pose[7][1] + pose[11][1]),
        0.5 * (pose[7][2] + pose[11][2]),
    ]);
    // Closest approach between the ray s·p/d (0 < s < d) and the segment a–h, sampled.
    let dir = [p[0] / d, p[1] / d, p[2] / d];
    (0..=16).any(|k| {
        let t = k as f64 / 16.0;
        let q = [
            a[0] + t * (h[0] - a[0]),
            a[1] + t * (h[1] - a[1]),
            a[2] + t * (h[2] - a[2]),
        ];
        let s = q[0] * dir[0] + q[1] * dir[1] + q[2] * dir[2];
        if s <= 0.0 || s >= d - 0.05 {
            return false;
        }
        let r = [q[0] - s * dir[0], q[1] - s * dir[1], q[2] - s * dir[2]];
        norm3(r) < 0.13
    })
}

/// Simulated estimates of one sequence.
pub fn simulate(truth: &[WholeBody], m: &ErrorModel, seed: u64, stream: u64) -> Observation {
    let n = truth.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    // Per joint: drift state, occlusion countdown, gross offset.
    let mut drift = vec![[0f64; 3]; WHOLE];
    let mut occluded_left = [0usize; WHOLE];
    let mut gross: Vec<Option<[f64; 3]>> = vec![None; WHOLE];
    let mut was_hidden = [false; WHOLE];
    let (ws, ds) = ((1.0 - m.drift_share).sqrt(), m.drift_share.sqrt());
    let innov = (1.0 - m.drift_rho * m.drift_rho).sqrt();
    let mut poses = Vec::with_capacity(n);
    let mut uncertainty = Vec::with_capacity(n);
    for p in truth {
        let mut est = *p;
        let mut unc = [0f32; WHOLE];
        let mut err = [[0f64; 3]; WHOLE];
        for j in 0..WHOLE {
            let is_wrist_copy = j == LEFT || j == RIGHT;
            if is_wrist_copy {
                continue;
            }
            let d = norm3(v(p[j]));
            let base = if j < LEFT {
                m.body_sigma[j]
            } else {
                m.hand_sigma
            };
            let sigma = base * (0.5 + d);
            if occluded_left[j] == 0 && rng.gen_bool(m.occlusion_rate.clamp(0.0, 1.0)) {
                occluded_left[j] = rng.gen_range(m.occlusion_frames[0]..=m.occlusion_frames[1]);
            }
            let hide = hidden(p, p[j]) || occluded_left[j] > 0;
            occluded_left[j] = occluded_left[j].saturating_sub(1);
            if hide && !was_hidden[j] {
                gross[j] = rng.gen_bool(m.gross_chance).then(|| {
                    let size = rng.gen_range(m.gross_size[0]..m.gross_size[1]);
                    let dir = [gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)];
                    let l = norm3(dir).max(1e-9);
                    [size * dir[0] / l, size * dir[1] / l, size * dir[2] / l]
                });
            }
            if !hide {
                gross[j] = None;
            }
            was_hidden[j] = hide;
            for c in 0..3 {
                drift[j][c] = m.drift_rho * drift[j][c] + innov * gauss(&mut rng);
                err[j][c] = sigma * (ws * gauss(&mut rng) + ds * drift[j][c])
                    + gross[j].map_or(0.0, |g| g[c]);
            }
            let e = norm3(err[j]);
            let signal = 0.1
                + 0.6 * (e / (2.5 * sigma.max(1e-3) + 0.05)).tanh()
                + if hide { 0.2 } else { 0.0 }
                + m.uncertainty_noise * gauss(&mut rng);
            unc[j] = signal.clamp(0.0, 1.0) as f32;
        }
        for j in 0..LEFT {
            for c in 0..3 {
                est[j][c] = (f64::from(p[j][c]) + err[j][c]) as f32;
            }
        }
        // Hands hang at the estimated wrists with their own relative errors.
        for (first, wrist) in [(LEFT, 6), (RIGHT, 3)] {
            est[first] = est[wrist];
            unc[first] = unc[wrist];
            for k in 1..21 {
                for c in 0..3 {
                    let rel = f64::from(p[first + k][c]) - f64::from(p[first][c]);
                    est[first + k][c] = (f64::from(est[wrist][c]) + rel + err[first + k][c]) as f32;
                }
            }
        }
        poses.push(est);
        uncertainty.push(unc);
    }
    Observation {
        poses,
        uncertainty,
        hands_missing: false,
    }
}

/// Scores of estimated sequences against the truth, millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotionScores {
    /// Body-15 MPJPE, camera frame.
    pub body_mpjpe: f64,
    /// Body-15 after a per-frame similarity alignment.
    pub body_pa_mpjpe: f64,
    /// Both hands' joints, absolute in the camera frame.
    pub hand_mpjpe: f64,
    /// Body acceleration error: ‖Δ²pred − Δ²true‖ per joint and frame, mm/frame².
    pub body_accel: f64,
    /// Hands' acceleration error, mm/frame².
    pub hand_accel: f64,
}

fn joints(p: &WholeBody, r: std::ops::Range<usize>) -> Vec<Joint> {
    p[r].iter()
        .map(|q| Joint::new(q[0].into(), q[1].into(), q[2].into()))
        .collect()
}

/// Scores `pred` against `truth` (sequences of equal lengths).
pub fn score(pred: &[Vec<WholeBody>], truth: &[Vec<WholeBody>]) -> MotionScores {
    let (mut b, mut pa, mut h, mut nb, mut nh) = (0.0, 0.0, 0.0, 0usize, 0usize);
    let (mut ab, mut ah, mut nab, mut nah) = (0.0, 0.0, 0usize, 0usize);
    let hand_joints: Vec<usize> = (LEFT + 1..RIGHT).chain(RIGHT + 1..WHOLE).collect();
    for (ps, ts) in pred.iter().zip(truth) {
        for (p, t) in ps.iter().zip(ts) {
            for j in 0..LEFT {
                b += norm3(sub(v(p[j]), v(t[j])));
                nb += 1;
            }
            pa += pa_joint_errors(&joints(p, 0..LEFT), &joints(t, 0..LEFT))
                .iter()
                .sum::<f64>();
            for &j in &hand_joints {
                h += norm3(sub(v(p[j]), v(t[j])));
                nh += 1;
            }
        }
        for i in 1..ps.len().saturating_sub(1) {
            let acc = |s: &[WholeBody], j: usize| {
                let (a, b, c) = (v(s[i - 1][j]), v(s[i][j]), v(s[i + 1][j]));
                [
                    a[0] - 2.0 * b[0] + c[0],
                    a[1] - 2.0 * b[1] + c[1],
                    a[2] - 2.0 * b[2] + c[2],
                ]
            };
            for j in 0..LEFT {
                ab += norm3(sub(acc(ps, j), acc(ts, j)));
                nab += 1;
            }
            for &j in &hand_joints {
                ah += norm3(sub(acc(ps, j), acc(ts, j)));
                nah += 1;
            }
        }
    }
    let mm = |s: f64, n: usize| 1000.0 * s / n.max(1) as f64;
    MotionScores {
        body_mpjpe: mm(b, nb),
        body_pa_mpjpe: mm(pa, nb),
        hand_mpjpe: mm(h, nh),
        body_accel: mm(ab, nab),
        hand_accel: mm(ah, nah),
    }
}

/// Lag-1 autocorrelation of the estimation error, pooled over sequences, body joints and
/// axes: 0 for white noise, near 1 for errors that drift slowly (tells how much temporal
/// smoothing can remove).
pub fn error_autocorrelation(pred: &[Vec<WholeBody>], truth: &[Vec<WholeBody>]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (ps, ts) in pred.iter().zip(truth) {
        for j in 0..LEFT {
            for c in 0..3 {
                let e: Vec<f64> = ps
                    .iter()
                    .zip(ts)
                    .map(|(p, t)| f64::from(p[j][c]) - f64::from(t[j][c]))
                    .collect();
                if e.len() < 2 {
                    continue;
                }
                let m = e.iter().sum::<f64>() / e.len() as f64;
                num += e.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>();
                den += e.iter().map(|v| (v - m) * (v - m)).sum::<f64>();
            }
        }
    }
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}

/// The body MPJPE, metres, that estimates would keep if a temporal filter removed exactly the
/// part of their error faster than a Gaussian of `sigma` frames and nothing else: the mean
/// body-joint norm of the error low-passed per sequence (edges renormalised, as
/// [`gaussian_smooth`]). `None`: the error's mean over each sequence, its constant part. An
/// oracle (it reads the truth): it says how much of an input's error is slow enough that
/// smoothing over time cannot reach it, not what a prior that knows poses can win.
///
/// [`gaussian_smooth`]: super::refine::gaussian_smooth
pub fn slow_error(pred: &[Vec<WholeBody>], truth: &[Vec<WholeBody>], sigma: Option<f64>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for (ps, ts) in pred.iter().zip(truth) {
        let error: Vec<WholeBody> = ps
            .iter()
            .zip(ts)
            .map(|(p, t)| {
                let mut e = [[0f32; 3]; WHOLE];
                for ((e, p), t) in e.iter_mut().zip(p).zip(t) {
                    for c in 0..3 {
                        e[c] = p[c] - t[c];
                    }
                }
                e
            })
            .collect();
        if error.is_empty() {
            continue;
        }
        let slow = match sigma {
            Some(sigma) => super::refine::gaussian_smooth(&error, sigma),
            None => {
                let mut mean = [[0f64; 3]; WHOLE];
                for e in &error {
                    for (m, e) in mean.iter_mut().zip(e) {
                        for c in 0..3 {
                            m[c] += f64::from(e[c]) / error.len() as f64;
                        }
                    }
                }
                vec![mean.map(|m| m.map(|v| v as f32)); error.len()]
            }
        };
        for e in &slow {
            for j in &e[..LEFT] {
                sum += j.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>().sqrt();
                n += 1;
            }
        }
    }
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prior::data::{Corpus, CorpusSettings};

    fn truth() -> Vec<Vec<WholeBody>> {
        Corpus::draw(
            &CorpusSettings {
                sequences: 3,
                frames: 90,
                fps: 30.0,
                procedural: 1.0,
                seed: 3,
            },
            &[],
            &[],
        )
        .sequences
    }

    #[test]
    fn simulated_errors_have_the_intended_sizes_and_signal() {
        let truth = truth();
        let m = ErrorModel::default();
        let obs: Vec<Observation> = truth
            .iter()
            .enumerate()
            .map(|(i, t)| simulate(t, &m, 5, i as u64))
            .collect();
        let pred: Vec<Vec<WholeBody>> = obs.iter().map(|o| o.poses.clone()).collect();
        let s = score(&pred, &truth);
        // Noise of a few centimetres plus occasional gross errors.
        assert!(s.body_mpjpe > 25.0 && s.body_mpjpe < 120.0, "{s:?}");
        assert!(s.hand_mpjpe > s.body_mpjpe * 0.5, "{s:?}");
        assert!(s.body_accel > 10.0, "{s:?}");
        let rho = error_autocorrelation(&pred, &truth);
        assert!(rho > 0.05 && rho < 0.95, "{rho}");
        // The uncertainty ranks the errors (Spearman > 0.3).
        let mut e = Vec::new();
        let mut u = Vec::new();
        for (o, t) in obs.iter().zip(&truth) {
            for (f, p) in o.poses.iter().enumerate() {
                for j in 0..LEFT {
                    e.push(norm3(sub(v(p[j]), v(t[f][j]))));
                    u.push(f64::from(o.uncertainty[f][j]));
                }
            }
        }
        let rho = crate::uncertainty::spearman(&e, &u).unwrap();
        assert!(rho > 0.3, "{rho}");
        // Seeded.
        assert_eq!(simulate(&truth[0], &m, 5, 0), obs[0]);
        assert_ne!(simulate(&truth[0], &m, 6, 0), obs[0]);
    }

    #[test]
    fn scores_of_the_truth_are_zero_and_of_a_shift_its_size() {
        let truth = truth();
        let s = score(&truth, &truth);
        assert_eq!(s.body_mpjpe, 0.0);
        assert_eq!(s.body_accel, 0.0);
        let shifted: Vec<Vec<WholeBody>> = truth
            .iter()
            .map(|seq| {
                seq.iter()
                    .map(|p| {
                        let mut q = *p;
                        q.iter_mut().for_each(|j| j[0] += 0.01);
                        q
                    })
                    .collect()
            })
            .collect();
        let s = score(&shifted, &truth);
        assert!((s.body_mpjpe - 10.0).abs() < 1e-3 && (s.hand_mpjpe - 10.0).abs() < 1e-3);
        // A constant shift has no acceleration and PA removes it.
        assert!(s.body_accel < 1e-3 && s.body_pa_mpjpe < 1e-2, "{s:?}");
    }

    #[test]
    fn autocorrelation_tells_white_from_drifting_errors() {
        let truth = vec![vec![[[0f32; 3]; WHOLE]; 400]];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let white: Vec<Vec<WholeBody>> = vec![truth[0]
            .iter()
            .map(|p| {
                let mut q = *p;
                q.iter_mut().for_each(|j| j[0] = gauss(&mut rng) as f32);
                q
            })
            .collect()];
        assert!(error_autocorrelation(&white, &truth).abs() < 0.1);
        let slow: Vec<Vec<WholeBody>> = vec![truth[0]
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mut q = *p;
                q.iter_mut().for_each(|j| j[0] = (i as f32 * 0.02).sin());
                q
            })
            .collect()];
        assert!(error_autocorrelation(&slow, &truth) > 0.95);
    }

    #[test]
    fn slow_error_keeps_a_constant_error_and_drops_an_alternating_one() {
        let truth = vec![vec![[[0.1f32, 0.2, 1.0]; WHOLE]; 40]];
        // Every body joint 3 cm off along x and 4 cm along z on every frame: 5 cm.
        let shifted: Vec<Vec<WholeBody>> = vec![truth[0]
            .iter()
            .map(|p| p.map(|j| [j[0] + 0.03, j[1], j[2] + 0.04]))
            .collect()];
        for sigma in [None, Some(1.0), Some(8.0)] {
            assert!((slow_error(&shifted, &truth, sigma) - 0.05).abs() < 1e-6);
        }
        // ±2 cm flipping every frame: no constant part, and a low-pass of σ = 4 frames leaves
        // almost nothing (the kernel's sums of e^{-d²/32} over even and odd d differ by
        // ~1e-6 of their total away from the edges; the edges keep a little more).
        let flipping: Vec<Vec<WholeBody>> = vec![truth[0]
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let s = if i % 2 == 0 { 0.02 } else { -0.02 };
                p.map(|j| [j[0] + s, j[1], j[2]])
            })
            .collect()];
        assert!(slow_error(&flipping, &truth, None) < 1e-7);
        let low = slow_error(&flipping, &truth, Some(4.0));
        assert!(low < 0.002, "{low}");
        // No smoothing: the MPJPE itself.
        let raw = slow_error(&flipping, &truth, Some(0.0));
        assert!((raw - 0.02).abs() < 1e-6, "{raw}");
        // Hand joints do not count.
        let hands_off: Vec<Vec<WholeBody>> = vec![truth[0]
            .iter()
            .map(|p| {
                let mut q = *p;
                q[LEFT..].iter_mut().for_each(|j| j[0] += 1.0);
                q
            })
            .collect()];
        assert!(slow_error(&hands_off, &truth, None) < 1e-7);
    }

    #[test]
    fn the_torso_hides_what_is_straight_behind_it() {
        let mut p = [[0f32; 3]; WHOLE];
        p[0] = [0.0, 0.3, 0.15];
        p[7] = [0.1, 0.3, 0.7];
        p[11] = [-0.1, 0.3, 0.7];
        // Behind the mid-torso along the same ray, farther away.
        assert!(hidden(&p, [0.0, 0.6, 0.9]));
        // Off to the side.
        assert!(!hidden(&p, [0.6, 0.1, 0.9]));
        // Behind the camera.
        assert!(hidden(&p, [0.0, 0.0, -0.5]));
    }
}
