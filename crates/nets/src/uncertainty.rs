//! Per-joint uncertainty from the heatmap, two ways:
//!
//! - **Reference** (§3.7): the raw ReLU logits blurred by a 3D Gaussian (scipy `gaussian_filter`
//!   semantics: mode `reflect` = half-sample symmetric, truncate 4σ, passes along D, H, W) and
//!   sampled trilinearly at the soft-argmax point with `grid_sample(align_corners=False)`'s
//!   half-voxel shift and zero padding. Large = confident ("HM").
//! - **Spread**: `sqrt(var x + var y + var z)` of the joint's softmax about its mean, in voxels,
//!   divided by the spread of a flat volume so it lies in [0, 1]. Large = uncertain.
//!
//! `egomocap eval body` measures which one ranks the actual errors better (Spearman).

/// Gaussian weights of scipy's `gaussian_filter1d` for `sigma`: radius `⌊4σ + 0.5⌋`.
fn kernel(sigma: f64) -> Vec<f32> {
    let r = (4.0 * sigma + 0.5) as i64;
    let w: Vec<f64> = (-r..=r)
        .map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = w.iter().sum();
    w.iter().map(|v| (v / sum) as f32).collect()
}

/// Index `i` reflected into `0..n` the way scipy's `reflect` mode does (d c b a | a b c d | d c).
fn reflect(i: i64, n: i64) -> usize {
    let period = 2 * n;
    let mut m = i.rem_euclid(period);
    if m >= n {
        m = period - 1 - m;
    }
    m as usize
}

/// The blurred volume's value at voxel `(z, y, x)`: the three 1D passes (along D, then H,
/// then W, each reflecting at the borders) evaluated at that voxel alone, in the order and
/// with the f32 sums of blurring the whole volume, so the value is the same to the bit.
/// The reference blurs all `d × h × w` voxels to read the eight around one point; this
/// reads (2r + 1)³ logits per voxel instead, a hundredth of the work at σ = 1.5.
fn blurred_at(v: &[f32], dims: [usize; 3], k: &[f32], z: usize, y: usize, x: usize) -> f32 {
    let [d, h, w] = dims;
    let r = (k.len() / 2) as i64;
    let taps = |c: usize, n: usize| {
        k.iter()
            .enumerate()
            .map(move |(t, kv)| (*kv, reflect(c as i64 + t as i64 - r, n as i64)))
    };
    let along_d = |y: usize, x: usize| {
        taps(z, d).fold(0.0f32, |acc, (kv, zz)| acc + kv * v[(zz * h + y) * w + x])
    };
    let along_h = |x: usize| taps(y, h).fold(0.0f32, |acc, (kv, yy)| acc + kv * along_d(yy, x));
    taps(x, w).fold(0.0f32, |acc, (kv, xx)| acc + kv * along_h(xx))
}

/// The reference's uncertainty value "HM" of one joint: its logits `d × h × w` blurred with σ
/// voxels, sampled at the soft-argmax point `(x̂, ŷ, ẑ)`.
pub fn reference_hm(logits: &[f32], dims: [usize; 3], voxel: [f32; 3], sigma: f64) -> f32 {
    let [_, h, w] = dims;
    let p = [voxel[0] - 0.5, voxel[1] - 0.5, voxel[2] - 0.5];
    if sigma > 0.0 {
        let k = kernel(sigma);
        trilinear(dims, p, |z, y, x| blurred_at(logits, dims, &k, z, y, x))
    } else {
        trilinear(dims, p, |z, y, x| logits[(z * h + y) * w + x])
    }
}

/// Trilinear sample at `(x, y, z)` voxel indices (x along W) of the volume whose voxel
/// `(z, y, x)` is `value(z, y, x)`; zero outside.
fn trilinear(dims: [usize; 3], p: [f32; 3], value: impl Fn(usize, usize, usize) -> f32) -> f32 {
    let [d, h, w] = dims;
    let (x0, y0, z0) = (p[0].floor(), p[1].floor(), p[2].floor());
    let (fx, fy, fz) = (p[0] - x0, p[1] - y0, p[2] - z0);
    let at = |x: i64, y: i64, z: i64| -> f32 {
        if x < 0 || y < 0 || z < 0 || x >= w as i64 || y >= h as i64 || z >= d as i64 {
            0.0
        } else {
            value(z as usize, y as usize, x as usize)
        }
    };
    let (x0, y0, z0) = (x0 as i64, y0 as i64, z0 as i64);
    let mut acc = 0.0;
    for (dz, wz) in [(0, 1.0 - fz), (1, fz)] {
        for (dy, wy) in [(0, 1.0 - fy), (1, fy)] {
            for (dx, wx) in [(0, 1.0 - fx), (1, fx)] {
                acc += wx * wy * wz * at(x0 + dx, y0 + dy, z0 + dz);
            }
        }
    }
    acc
}

/// The spread of a flat `d × h × w` volume, voxels: the largest a softmax can have.
pub fn flat_spread(dims: [usize; 3]) -> f32 {
    dims.iter()
        .map(|&n| (n * n - 1) as f32 / 12.0)
        .sum::<f32>()
        .sqrt()
}

/// The median of a sample (the mean of the two middle values for an even count); NaN when it is
/// empty.
pub fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => v[n / 2],
        _ => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

/// Spearman's rank correlation of two equally long samples (ties get their mean rank);
/// `None` for fewer than 3 values or a constant sample.
pub fn spearman(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.len() < 3 {
        return None;
    }
    let ranks = |v: &[f64]| {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
        let mut r = vec![0.0; v.len()];
        let mut i = 0;
        while i < idx.len() {
            let mut j = i;
            while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
                j += 1;
            }
            let mean = (i + j) as f64 / 2.0 + 1.0;
            for &k in &idx[i..=j] {
                r[k] = mean;
            }
            i = j + 1;
        }
        r
    };
    let (ra, rb) = (ranks(a), ranks(b));
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = ra.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = rb.iter().map(|y| (y - mb).powi(2)).sum();
    (va > 0.0 && vb > 0.0).then(|| cov / (va * vb).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_takes_the_middle_of_the_sorted_sample() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn the_kernel_is_scipys() {
        // scipy.ndimage.gaussian_filter1d, σ = 3: 25 taps, centre weight 1/Σexp(−k²/18).
        let k = kernel(3.0);
        assert_eq!(k.len(), 25);
        let sum: f64 = (-12..=12)
            .map(|i: i32| (-(i * i) as f64 / 18.0).exp())
            .sum();
        assert!((f64::from(k[12]) - 1.0 / sum).abs() < 1e-7);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        // Reflect mode: −1 → 0, −2 → 1, n → n − 1.
        assert_eq!(
            (reflect(-1, 5), reflect(-2, 5), reflect(5, 5), reflect(7, 5)),
            (0, 1, 4, 2)
        );
    }

    #[test]
    fn blurring_keeps_a_constant_volume_and_sampling_has_the_half_voxel_shift() {
        let dims = [4, 5, 6];
        let flat = vec![2.0f32; 120];
        // Reflection keeps a constant constant; inside the volume the sample is the constant.
        let hm = reference_hm(&flat, dims, [2.5, 2.5, 1.5], 1.0);
        assert!((hm - 2.0).abs() < 1e-5, "{hm}");
        // Without blur, a single hot voxel at (x 3, y 2, z 1) is read fully at x̂ = 3.5 etc.
        let mut v = vec![0.0f32; 120];
        v[(5 + 2) * 6 + 3] = 1.0;
        assert!((reference_hm(&v, dims, [3.5, 2.5, 1.5], 0.0) - 1.0).abs() < 1e-6);
        assert!((reference_hm(&v, dims, [3.0, 2.5, 1.5], 0.0) - 0.5).abs() < 1e-6);
        // Zero padding: at the corner −0.5 only one of eight taps is inside.
        let hm = reference_hm(&flat, dims, [0.0, 0.0, 0.0], 0.0);
        assert!((hm - 2.0 / 8.0).abs() < 1e-6, "{hm}");
    }

    /// One 1D pass of scipy's blur along `axis` (0 = D, 1 = H, 2 = W) of the whole volume:
    /// the straightforward computation the point-wise one must equal.
    fn blur_axis(v: &[f32], dims: [usize; 3], axis: usize, k: &[f32]) -> Vec<f32> {
        let [d, h, w] = dims;
        let r = (k.len() / 2) as i64;
        let n = dims[axis] as i64;
        let stride = [h * w, w, 1][axis];
        let mut out = vec![0.0f32; v.len()];
        for z in 0..d {
            for y in 0..h {
                for x in 0..w {
                    let at = (z * h + y) * w + x;
                    let pos = [z, y, x][axis] as i64;
                    let base = at - pos as usize * stride;
                    let mut acc = 0.0f32;
                    for (t, kv) in k.iter().enumerate() {
                        let j = reflect(pos + t as i64 - r, n);
                        acc += kv * v[base + j * stride];
                    }
                    out[at] = acc;
                }
            }
        }
        out
    }

    #[test]
    fn the_point_wise_blur_equals_blurring_the_whole_volume_to_the_bit() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let dims = [7, 9, 11];
        let v: Vec<f32> = (0..7 * 9 * 11).map(|_| rng.gen_range(0.0..3.0)).collect();
        for sigma in [0.7, 1.5, 3.0] {
            let k = kernel(sigma);
            let whole = blur_axis(
                &blur_axis(&blur_axis(&v, dims, 0, &k), dims, 1, &k),
                dims,
                2,
                &k,
            );
            for (z, y, x) in [(0, 0, 0), (3, 4, 5), (6, 8, 10), (1, 7, 2)] {
                let at = (z * 9 + y) * 11 + x;
                assert_eq!(
                    blurred_at(&v, dims, &k, z, y, x),
                    whole[at],
                    "σ {sigma} at {z} {y} {x}"
                );
            }
            // And the sampled value: trilinear over the whole blurred volume, zero outside.
            let p = [4.3f32, 2.9, 0.2];
            let full = trilinear(dims, [p[0] - 0.5, p[1] - 0.5, p[2] - 0.5], |z, y, x| {
                whole[(z * 9 + y) * 11 + x]
            });
            assert_eq!(reference_hm(&v, dims, p, sigma), full);
        }
    }

    #[test]
    fn spearman_of_monotone_reversed_and_tied_samples() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert!((spearman(&a, &[10.0, 20.0, 25.0, 90.0, 100.0]).unwrap() - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &[5.0, 4.0, 3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
        // With ties: ranks (1, 2.5, 2.5, 4) vs (1, 2, 3, 4) → ρ = 4.5 / √(4.5 · 5) = 0.9487.
        let r = spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((r - 4.5 / (4.5f64 * 5.0).sqrt()).abs() < 1e-12, "{r}");
        assert!(spearman(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]).is_none());
        assert!((flat_spread([1, 1, 4]) - (15.0f32 / 12.0).sqrt()).abs() < 1e-6);
    }
}
