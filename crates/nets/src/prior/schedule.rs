//! The DDPM noise schedule of the motion prior (reference-method §5.5): cosine, s = 0.008,
//! computed in f64, stored in f32 with the cumulative product taken in f32, as the original.

/// Schedule constants for steps `0..T`.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    pub beta: Vec<f32>,
    /// ᾱ_t = Π_{s ≤ t} (1 − β_s).
    pub alpha_bar: Vec<f32>,
    /// ᾱ_{t−1} (1 at t = 0).
    pub alpha_bar_prev: Vec<f32>,
    /// Posterior mean coefficients: mean = coef1·x̂₀ + coef2·x_t.
    pub coef1: Vec<f32>,
    pub coef2: Vec<f32>,
    /// Posterior standard deviation exp(½ log max(var, 1e-20)).
    pub sigma: Vec<f32>,
}

impl Schedule {
    /// The cosine schedule with `steps` steps (the original: 1000).
    pub fn cosine(steps: usize) -> Self {
        let s = 0.008f64;
        let f = |t: f64| {
            let x = ((t / steps as f64) + s) / (1.0 + s) * std::f64::consts::FRAC_PI_2;
            x.cos().powi(2)
        };
        let beta: Vec<f32> = (0..steps)
            .map(|i| (1.0 - f(i as f64 + 1.0) / f(i as f64)).clamp(0.0, 0.999) as f32)
            .collect();
        let mut alpha_bar = Vec::with_capacity(steps);
        let mut acc = 1f32;
        for b in &beta {
            acc *= 1.0 - b;
            alpha_bar.push(acc);
        }
        let alpha_bar_prev: Vec<f32> = std::iter::once(1.0)
            .chain(alpha_bar[..steps - 1].iter().copied())
            .collect();
        let mut coef1 = Vec::with_capacity(steps);
        let mut coef2 = Vec::with_capacity(steps);
        let mut sigma = Vec::with_capacity(steps);
        for t in 0..steps {
            let (b, ab, abp) = (beta[t], alpha_bar[t], alpha_bar_prev[t]);
            coef1.push(b * abp.sqrt() / (1.0 - ab));
            coef2.push((1.0 - abp) * (1.0 - b).sqrt() / (1.0 - ab));
            let var = b * (1.0 - abp) / (1.0 - ab);
            sigma.push((0.5 * var.max(1e-20).ln()).exp());
        }
        Schedule {
            beta,
            alpha_bar,
            alpha_bar_prev,
            coef1,
            coef2,
            sigma,
        }
    }

    pub fn steps(&self) -> usize {
        self.beta.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f32, b: f64, rel: f64) {
        assert!(
            (f64::from(a) - b).abs() <= rel * b.abs().max(1e-12),
            "{a} vs {b}"
        );
    }

    /// The values listed in reference-method §5.5 (the original's f32 buffers).
    #[test]
    fn matches_the_reference_table() {
        let s = Schedule::cosine(1000);
        close(s.beta[0], 4.1284e-5, 1e-3);
        close(s.alpha_bar[0], 0.999959, 1e-6);
        close(s.coef1[0], 0.999472, 2e-5);
        assert_eq!(s.coef2[0], 0.0);
        // The sampler adds no noise at t = 0 whatever this is (log-variance floor 1e-20).
        assert!(s.sigma[0] < 1e-9);
        close(s.beta[1], 4.6142e-5, 1e-3);
        close(s.alpha_bar[1], 0.999913, 1e-6);
        close(s.coef1[1], 0.527685, 2e-4);
        close(s.coef2[1], 0.472382, 2e-4);
        close(s.sigma[1], 0.004669, 1e-3);
        close(s.beta[99], 5.2690e-4, 1e-3);
        close(s.alpha_bar[99], 0.972093, 1e-5);
        close(s.coef1[99], 0.018620, 1e-3);
        close(s.coef2[99], 0.981378, 1e-5);
        close(s.sigma[99], 0.022743, 1e-3);
        // The last steps are clipped at 0.999.
        assert_eq!(s.beta[999], 0.999);
    }
}
