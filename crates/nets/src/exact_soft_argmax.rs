//! The heatmap head's soft-argmax (§3.3) evaluated in float64 from the float32 logits, for
//! networks whose configuration asks for it (`exact_soft_argmax`, the imported official
//! checkpoints). A float32 softmax over the 64³ voxels of a joint normalises with a relative
//! error of about 2e-4, which moves the expectation by 7.5e-3 voxel (0.4 mm at 1 m); summing the
//! exponentials and the three first moments in float64 leaves an error far below 1e-6 voxel.
//! Inference only: training keeps the differentiable tensor version in `heatmap`.

/// One joint's soft-argmax: the softmax of `logits` (`d × h × w`, voxel `(z, y, x)` at
/// `(z·h + y)·w + x`) over all voxels, then the expectation of the voxel index along each
/// axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftArgmax {
    /// `(x̂ column, ŷ row, ẑ depth bin)`, voxels.
    pub voxel: [f64; 3],
    /// `sqrt(var x + var y + var z)` of the softmax about its mean, voxels.
    pub spread: f64,
}

/// [`SoftArgmax`] of one joint's `d × h × w` logits, accumulated in float64. `dims` is
/// `[d, h, w]`; `logits.len()` must be their product (a programming error otherwise).
pub fn soft_argmax_f64(logits: &[f32], dims: [usize; 3]) -> SoftArgmax {
    let [d, h, w] = dims;
    assert_eq!(logits.len(), d * h * w, "logits do not match dims");
    // The largest logit is subtracted first, as a softmax does, so no exponential overflows.
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
    let (mut px, mut py, mut pz) = (vec![0.0f64; w], vec![0.0f64; h], vec![0.0f64; d]);
    for z in 0..d {
        for y in 0..h {
            let row = &logits[(z * h + y) * w..(z * h + y + 1) * w];
            let mut along = 0.0f64;
            for (x, &l) in row.iter().enumerate() {
                let e = (l as f64 - max).exp();
                px[x] += e;
                along += e;
            }
            py[y] += along;
            pz[z] += along;
        }
    }
    let total: f64 = pz.iter().sum();
    let moments = |marginal: &[f64]| {
        let mean = marginal
            .iter()
            .enumerate()
            .map(|(i, p)| i as f64 * p)
            .sum::<f64>()
            / total;
        let var = marginal
            .iter()
            .enumerate()
            .map(|(i, p)| (i as f64 - mean).powi(2) * p)
            .sum::<f64>()
            / total;
        (mean, var)
    };
    let ((mx, vx), (my, vy), (mz, vz)) = (moments(&px), moments(&py), moments(&pz));
    SoftArgmax {
        voxel: [mx, my, mz],
        spread: (vx + vy + vz).max(0.0).sqrt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, Tensor, TensorData};

    #[test]
    fn a_geometric_profile_has_the_closed_form_mean() {
        // Logits a·x along W only: p(x) ∝ rˣ with r = eᵃ, whose mean over 0..n is
        // r/(1 − r) − n·rⁿ/(1 − rⁿ); y and z are uniform, mean (n − 1)/2.
        let (d, h, w) = (8, 6, 64);
        // −3/8: every a·x is exact in float32, so the logits are the closed form's.
        let a = -0.375f32;
        let logits: Vec<f32> = (0..d * h * w).map(|i| a * (i % w) as f32).collect();
        let got = soft_argmax_f64(&logits, [d, h, w]);
        let r = f64::from(a).exp();
        let n = w as f64;
        let want = r / (1.0 - r) - n * r.powf(n) / (1.0 - r.powf(n));
        assert!((got.voxel[0] - want).abs() < 1e-12, "{got:?} vs {want}");
        assert!((got.voxel[1] - 2.5).abs() < 1e-12);
        assert!((got.voxel[2] - 3.5).abs() < 1e-12);
        // Uniform in y and z: variances (n² − 1)/12.
        let var_x = r / (1.0 - r).powi(2) - n * n * r.powf(n) / (1.0 - r.powf(n)).powi(2);
        let spread = (var_x + 35.0 / 12.0 + 63.0 / 12.0).sqrt();
        assert!(
            (got.spread - spread).abs() < 1e-9,
            "{} vs {spread}",
            got.spread
        );
    }

    #[test]
    fn it_agrees_with_the_tensor_soft_argmax_to_float32_precision() {
        let (d, h, w) = (5, 7, 9);
        let logits: Vec<f32> = (0..d * h * w)
            .map(|i| ((i * 37 % 23) as f32 - 11.0) * 0.3)
            .collect();
        let exact = soft_argmax_f64(&logits, [d, h, w]);
        let t = Tensor::<5>::from_data(
            TensorData::new(logits.clone(), [1, 1, d, h, w]),
            &Device::flex(),
        );
        let (voxel, spread) = crate::heatmap::soft_argmax(t);
        let v = voxel.into_data().try_to_vec::<f32>().unwrap();
        for k in 0..3 {
            assert!(
                (f64::from(v[k]) - exact.voxel[k]).abs() < 1e-5,
                "{v:?} {exact:?}"
            );
        }
        let s = spread.into_data().try_to_vec::<f32>().unwrap()[0];
        assert!((f64::from(s) - exact.spread).abs() < 1e-5);
    }
}
