//! Platt scaling of the detector's in-view logits: `p = σ(scale · z + bias)` per hand, fitted
//! after training on frames the detector has not seen.
//!
//! Why: the in-view head is trained on one set of subjects and rooms and overfits them (90 %
//! right on training frames, 83 % on validation): on new frames its logits lean towards "in
//! view" — most errors are hidden hands flagged in view — so σ(z) is neither a calibrated
//! probability nor is 0.5 the best decision point. A logistic fit of the labels on the logit,
//! on held-out frames, moves the decision point and rescales the confidence, so that the pose
//! file's `*_in_view` values and the hand uncertainties built from them mean what they say.
//! It cannot reorder hands: the ranking (and so the best achievable accuracy) stays the
//! network's.

use serde::{Deserialize, Serialize};

/// The fitted map from in-view logits to probabilities, per hand (0 = left, 1 = right).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InViewCalibration {
    /// Multiplies the logit (left, right).
    pub scale: [f64; 2],
    /// Added after scaling (left, right).
    pub bias: [f64; 2],
    /// Where it was fitted (dataset folders, frames, hands): for the model card's reader.
    #[serde(default)]
    pub fitted_on: String,
}

impl InViewCalibration {
    /// `σ(z)` unchanged.
    pub fn identity() -> Self {
        InViewCalibration {
            scale: [1.0; 2],
            bias: [0.0; 2],
            fitted_on: String::new(),
        }
    }

    /// The probability that `hand` (0 = left, 1 = right) is in view, from its raw logit.
    pub fn probability(&self, hand: usize, logit: f32) -> f32 {
        sigmoid(self.scale[hand] * f64::from(logit) + self.bias[hand]) as f32
    }

    /// The raw logit at which `hand` is flagged in view (calibrated probability ½).
    pub fn decision_logit(&self, hand: usize) -> f64 {
        -self.bias[hand] / self.scale[hand]
    }

    /// The share of `samples` (raw logit, label) of `hand` whose flag (probability > ½) matches
    /// the label, and their Brier score (mean squared probability − label).
    pub fn score(&self, hand: usize, samples: &[(f32, bool)]) -> (f64, f64) {
        let (mut right, mut brier) = (0usize, 0.0f64);
        for &(z, label) in samples {
            let p = f64::from(self.probability(hand, z));
            right += usize::from((p > 0.5) == label);
            brier += (p - f64::from(u8::from(label))).powi(2);
        }
        let n = samples.len().max(1) as f64;
        (right as f64 / n, brier / n)
    }

    /// Fits each hand's map to `(raw logit, label in view)` pairs: `samples[0]` left hands,
    /// `samples[1]` right hands. An error names the hand without both kinds of label.
    pub fn fit(samples: [&[(f32, bool)]; 2], fitted_on: String) -> Result<Self, String> {
        let mut scale = [1.0; 2];
        let mut bias = [0.0; 2];
        for (h, s) in samples.iter().enumerate() {
            let (a, b) = fit_platt(s).map_err(|e| format!("{} hand: {e}", ["left", "right"][h]))?;
            scale[h] = a;
            bias[h] = b;
        }
        Ok(InViewCalibration {
            scale,
            bias,
            fitted_on,
        })
    }
}

/// The logistic function, without overflow for large |x|.
pub fn sigmoid(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// The mean log-loss of `σ(a z + b)` against `targets` (numerically stable form).
fn log_loss(samples: &[(f32, bool)], targets: (f64, f64), a: f64, b: f64) -> f64 {
    let (pos, neg) = targets;
    samples
        .iter()
        .map(|&(z, label)| {
            let x = a * f64::from(z) + b;
            let t = if label { pos } else { neg };
            // −[t ln σ(x) + (1 − t) ln(1 − σ(x))] = softplus(x) − t x
            let softplus = x.max(0.0) + (-x.abs()).exp().ln_1p();
            softplus - t * x
        })
        .sum::<f64>()
        / samples.len() as f64
}

/// Logistic regression of the labels on one logit: `(a, b)` minimising the log-loss of
/// `σ(a z + b)`, by Newton's method with a backtracking line search. The targets are Platt's
/// smoothed ones, `(n₊ + 1)/(n₊ + 2)` and `1/(n₋ + 2)`, so that perfectly separated labels
/// still give finite parameters. Needs at least one label of each kind.
pub fn fit_platt(samples: &[(f32, bool)]) -> Result<(f64, f64), String> {
    if let Some(&(z, _)) = samples.iter().find(|(z, _)| !z.is_finite()) {
        return Err(format!("a logit is not finite ({z})"));
    }
    let n_pos = samples.iter().filter(|s| s.1).count();
    let n_neg = samples.len() - n_pos;
    if n_pos == 0 || n_neg == 0 {
        return Err(format!(
            "{n_pos} hands in view and {n_neg} out of view: both kinds are needed to calibrate"
        ));
    }
    let targets = (
        (n_pos as f64 + 1.0) / (n_pos as f64 + 2.0),
        1.0 / (n_neg as f64 + 2.0),
    );
    let (mut a, mut b) = (1.0f64, 0.0f64);
    let mut loss = log_loss(samples, targets, a, b);
    for _ in 0..100 {
        let (mut ga, mut gb, mut haa, mut hab, mut hbb) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(z, label) in samples {
            let z = f64::from(z);
            let p = sigmoid(a * z + b);
            let r = p - if label { targets.0 } else { targets.1 };
            let w = p * (1.0 - p);
            ga += r * z;
            gb += r;
            haa += w * z * z;
            hab += w * z;
            hbb += w;
        }
        // A tiny ridge keeps the 2×2 system solvable when the weights vanish.
        let (haa, hbb) = (haa + 1e-9, hbb + 1e-9);
        let det = haa * hbb - hab * hab;
        let (da, db) = ((hbb * ga - hab * gb) / det, (haa * gb - hab * ga) / det);
        let mut step = 1.0;
        let mut accepted = false;
        while step > 1e-6 {
            let (na, nb) = (a - step * da, b - step * db);
            let l = log_loss(samples, targets, na, nb);
            if l <= loss {
                a = na;
                b = nb;
                loss = l;
                accepted = true;
                break;
            }
            step /= 2.0;
        }
        if !accepted || (da.abs() + db.abs()) * step < 1e-10 {
            break;
        }
    }
    Ok((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic stream of uniform numbers in [0, 1) (SplitMix64).
    fn uniforms(seed: u64) -> impl Iterator<Item = f64> {
        let mut s = seed;
        std::iter::repeat_with(move || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        })
    }

    #[test]
    fn recovers_the_parameters_that_generated_the_labels() {
        // Labels drawn from p = σ(2 z − 1), z uniform in [−4, 4]: the fit must find a ≈ 2,
        // b ≈ −1 (the smoothed targets move it by O(1/n)).
        let mut u = uniforms(7);
        let samples: Vec<(f32, bool)> = (0..40_000)
            .map(|_| {
                let z = 8.0 * u.next().unwrap() - 4.0;
                let label = u.next().unwrap() < sigmoid(2.0 * z - 1.0);
                (z as f32, label)
            })
            .collect();
        let (a, b) = fit_platt(&samples).unwrap();
        assert!((a - 2.0).abs() < 0.06, "a = {a}");
        assert!((b + 1.0).abs() < 0.05, "b = {b}");
    }

    #[test]
    fn the_fit_minimises_the_loss_against_its_neighbours() {
        let samples = [
            (-2.0, false),
            (-0.5, true),
            (0.3, false),
            (1.0, true),
            (2.5, true),
        ];
        let (a, b) = fit_platt(&samples).unwrap();
        let targets = (4.0 / 5.0, 1.0 / 4.0);
        let best = log_loss(&samples, targets, a, b);
        for (da, db) in [(1e-3, 0.0), (-1e-3, 0.0), (0.0, 1e-3), (0.0, -1e-3)] {
            assert!(log_loss(&samples, targets, a + da, b + db) > best);
        }
    }

    #[test]
    fn separated_labels_give_finite_parameters_on_the_right_side() {
        let samples = [(-3.0, false), (-1.0, false), (1.0, true), (2.0, true)];
        let (a, b) = fit_platt(&samples).unwrap();
        assert!(a.is_finite() && b.is_finite() && a > 0.0, "{a} {b}");
        let c = InViewCalibration {
            scale: [a, a],
            bias: [b, b],
            fitted_on: String::new(),
        };
        assert!(c.probability(0, 1.0) > 0.5 && c.probability(1, -1.0) < 0.5);
    }

    #[test]
    fn a_shifted_decision_point_is_found() {
        // Everything below logit 1.5 is hidden, above in view: the decision logit lands
        // between the two groups' nearest members.
        let samples: Vec<(f32, bool)> = (0..200)
            .map(|i| {
                let z = -2.0 + i as f32 * 0.03;
                (z, z > 1.5)
            })
            .collect();
        let c = InViewCalibration::fit([&samples, &samples], "test".into()).unwrap();
        for h in 0..2 {
            let d = c.decision_logit(h);
            assert!((1.2..=1.8).contains(&d), "hand {h}: decision at {d}");
        }
    }

    #[test]
    fn the_score_counts_matching_flags_and_the_brier_score() {
        // σ(2) ≈ 0.8808 for a hand in view (right), σ(−2) ≈ 0.1192 for one in view (wrong).
        let (acc, brier) = InViewCalibration::identity().score(0, &[(2.0, true), (-2.0, true)]);
        let s = 1.0 / (1.0 + (-2.0f64).exp());
        assert!((acc - 0.5).abs() < 1e-12, "{acc}");
        let want = ((s - 1.0).powi(2) + (1.0 - s - 1.0).powi(2)) / 2.0;
        assert!((brier - want).abs() < 1e-6, "{brier} vs {want}");
    }

    #[test]
    fn identity_is_the_plain_sigmoid() {
        let c = InViewCalibration::identity();
        for z in [-5.0f32, -0.3, 0.0, 2.0] {
            let want = 1.0 / (1.0 + (-z).exp());
            assert!((c.probability(1, z) - want).abs() < 1e-6);
        }
    }

    #[test]
    fn one_kind_of_label_or_a_non_finite_logit_is_refused_by_name() {
        let e = InViewCalibration::fit([&[(0.0, true)], &[(0.0, true), (1.0, false)]], "x".into())
            .unwrap_err();
        assert!(e.contains("left hand") && e.contains("both kinds"), "{e}");
        let e = fit_platt(&[(f32::NAN, true), (0.0, false)]).unwrap_err();
        assert!(e.contains("not finite"), "{e}");
    }
}
