//! Camera effects applied to rendered frames: exposure, white balance, lens/defocus blur and
//! sensor noise. One random setting per sequence (a camera keeps its settings), fresh noise per
//! frame; pixels outside the image circle stay black.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::render::raycast::{srgb_byte, srgb_lookup, srgb_table};

/// One camera's effect settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraEffects {
    /// Exposure gain on linear intensities (1 = as rendered).
    pub exposure: f32,
    /// Per-channel gains (R, G, B) on linear intensities, mean 1.
    pub white_balance: [f32; 3],
    /// Gaussian blur standard deviation in pixels (0 = sharp).
    pub blur_px: f32,
    /// Standard deviation of the additive sensor noise, in 8-bit levels.
    pub noise_levels: f32,
}

impl CameraEffects {
    /// No effect at all.
    pub fn none() -> Self {
        CameraEffects {
            exposure: 1.0,
            white_balance: [1.0; 3],
            blur_px: 0.0,
            noise_levels: 0.0,
        }
    }

    /// Random settings: exposure ×0.6–1.5 (log-uniform), white balance ±12 % per channel,
    /// blur σ 0.3–1.1 px in 35 % of sequences, noise σ 0.5–5 levels.
    pub fn sample<R: Rng>(rng: &mut R) -> Self {
        let exposure = rng.gen_range(0.6f32.ln()..1.5f32.ln()).exp();
        let mut wb = [0.0f32; 3].map(|_| rng.gen_range(0.88..1.12));
        let mean = wb.iter().sum::<f32>() / 3.0;
        wb = wb.map(|g| g / mean);
        let blur_px = if rng.gen_bool(0.35) {
            rng.gen_range(0.3..1.1)
        } else {
            0.0
        };
        CameraEffects {
            exposure,
            white_balance: wb,
            blur_px,
            noise_levels: rng.gen_range(0.5..5.0),
        }
    }

    /// Applies the effects to an RGB8 image of `width` (row-major) in place; `inside(p)` tells
    /// which pixels are in the image circle; `rng` draws this frame's noise.
    pub fn apply<R: Rng>(
        &self,
        rgb: &mut [u8],
        width: usize,
        inside: impl Fn(usize) -> bool,
        rng: &mut R,
    ) {
        if *self == CameraEffects::none() {
            return;
        }
        let n = rgb.len() / 3;
        let height = n / width.max(1);
        let linear = linear_table();
        let gains = self.white_balance.map(|g| g * self.exposure);
        let noise = |rng: &mut R| -> [f32; 2] {
            // Two near-Gaussian values per 64 random bits: each the sum of four uniform bytes
            // (Irwin–Hall, σ = 147.8 levels of a byte), scaled to the wanted σ. Drawing normal
            // variates one by one took a quarter of the generator's time.
            let bits: u64 = rng.gen();
            let [low, high] = byte_sums(bits);
            let k = self.noise_levels / IRWIN_HALL_4_SD;
            [(low as f32 - 510.0) * k, (high as f32 - 510.0) * k]
        };
        let mut pending: Option<f32> = None;
        let mut next_noise = |rng: &mut R| match pending.take() {
            Some(v) => v,
            None => {
                let [a, b] = noise(rng);
                pending = Some(b);
                a
            }
        };
        if self.blur_px > 0.0 {
            let img: Vec<f32> = rgb
                .iter()
                .enumerate()
                .map(|(i, &v)| linear[usize::from(v)] * gains[i % 3])
                .collect();
            let img = blur(&img, width, height, self.blur_px);
            let srgb = srgb_table();
            for p in 0..n {
                if !inside(p) {
                    rgb[3 * p..3 * p + 3].fill(0);
                    continue;
                }
                for c in 0..3 {
                    let v = f32::from(srgb_lookup(srgb, img[3 * p + c])) + next_noise(rng);
                    rgb[3 * p + c] = round_byte(v);
                }
            }
        } else {
            // Without blur the exposure and white balance are a lookup per channel and level.
            let tables: [[u8; 256]; 3] =
                std::array::from_fn(|c| std::array::from_fn(|v| srgb_byte(linear[v] * gains[c])));
            for p in 0..n {
                if !inside(p) {
                    rgb[3 * p..3 * p + 3].fill(0);
                    continue;
                }
                for c in 0..3 {
                    let v = f32::from(tables[c][usize::from(rgb[3 * p + c])]) + next_noise(rng);
                    rgb[3 * p + c] = round_byte(v);
                }
            }
        }
    }
}

/// The lens and sensor of the real head-mounted camera beyond [`CameraEffects`]: the soft
/// dark ring where the fisheye's image circle ends (real frames fall to near black over the
/// outer few degrees of the field, not at a sharp edge) and the JPEG quality of the camera's
/// stream. One setting per sequence, as a camera keeps its lens and encoder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LensEffects {
    /// Where the ring begins, as a share (0–1) of the field's half-angle (the widest ray angle
    /// from the optical axis the calibration sees, [`crate::render::raycast::RayTable::widest_angle`]).
    pub ring_start: f32,
    /// Linear-light gain left at the field's edge (0 = black, 1 = no ring).
    pub ring_floor: f32,
    /// JPEG quality (1–100) the sequence's frames are encoded with.
    pub jpeg_quality: u8,
}

impl LensEffects {
    /// Random settings: the ring from 78–95 % of the half-angle, falling to 0–30 % of the
    /// light at the edge; JPEG quality 60–95.
    pub fn sample<R: Rng>(rng: &mut R) -> Self {
        LensEffects {
            ring_start: rng.gen_range(0.78..0.95),
            ring_floor: rng.gen_range(0.0..0.3),
            jpeg_quality: rng.gen_range(60..=95),
        }
    }

    /// The ring's gain (linear light) for a unit camera-frame `ray` (z forward) in a field
    /// whose half-angle is `field` radians: 1 up to [`LensEffects::ring_start`], then a
    /// smoothstep down to [`LensEffects::ring_floor`] at the field's edge (and beyond).
    pub fn ring_gain(&self, ray: &egomocap_skeleton::Joint, field: f64) -> f32 {
        let share = ray.z.clamp(-1.0, 1.0).acos() / field.max(1e-9);
        let start = f64::from(self.ring_start);
        if share <= start {
            return 1.0;
        }
        let t = ((share - start) / (1.0 - start).max(1e-9)).min(1.0);
        let s = t * t * (3.0 - 2.0 * t);
        (1.0 - (1.0 - f64::from(self.ring_floor)) * s) as f32
    }

    /// Darkens an RGB8 image (row-major, sRGB) in place by `gain(p)` (linear light) per pixel
    /// `p`; pixels with gain 1 are left as they are, byte for byte.
    pub fn darken(rgb: &mut [u8], gain: impl Fn(usize) -> f32) {
        let linear = linear_table();
        for (p, px) in rgb.chunks_exact_mut(3).enumerate() {
            let g = gain(p);
            if g < 1.0 {
                for v in px {
                    *v = srgb_byte(linear[usize::from(*v)] * g);
                }
            }
        }
    }
}

/// Rounds to the nearest level, clamped to 0..=255: after the clamp, adding ½ and truncating
/// is `round` (halves up) without its libm call (1 % of the generator's time); it differs
/// only for values within one float step below a half, which the sum rounds up.
fn round_byte(v: f32) -> u8 {
    (v.clamp(0.0, 255.0) + 0.5) as u8
}

/// The sums of the four low and the four high bytes of `bits`, added in parallel lanes of one
/// word (each lane's sum stays below its lane's limit: 2 × 255 in 16 bits, 4 × 255 in 32), the
/// same integers as adding the bytes one by one in a third of the instructions.
fn byte_sums(bits: u64) -> [u32; 2] {
    const BYTES: u64 = 0x00ff_00ff_00ff_00ff;
    const PAIRS: u64 = 0x0000_ffff_0000_ffff;
    let pairs = (bits & BYTES) + ((bits >> 8) & BYTES);
    let quads = (pairs & PAIRS) + ((pairs >> 16) & PAIRS);
    [quads as u32, (quads >> 32) as u32]
}

/// Standard deviation of the sum of four independent uniform bytes: √(4 (256² − 1) / 12).
const IRWIN_HALL_4_SD: f32 = 147.800_54;

/// 8-bit sRGB → linear.
fn linear_table() -> &'static [f32; 256] {
    static TABLE: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|i| {
            let v = i as f32 / 255.0;
            if v <= 0.040_45 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        })
    })
}

/// Gaussian blur of an interleaved RGB float image (imageproc's separable filter, kernel
/// radius 2σ, edges continued).
fn blur(img: &[f32], w: usize, h: usize, sigma: f32) -> Vec<f32> {
    let buf: image::Rgb32FImage =
        image::ImageBuffer::from_raw(w as u32, h as u32, img.to_vec()).expect("sized by w × h");
    imageproc::filter::gaussian_blur_f32(&buf, sigma).into_raw()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn grey(w: usize, h: usize, v: u8) -> Vec<u8> {
        vec![v; 3 * w * h]
    }

    #[test]
    fn the_ring_starts_where_set_and_reaches_its_floor_at_the_fields_edge() {
        let lens = LensEffects {
            ring_start: 0.8,
            ring_floor: 0.2,
            jpeg_quality: 80,
        };
        let field = 100f64.to_radians();
        let ray = |deg: f64| {
            let a = deg.to_radians();
            egomocap_skeleton::Joint::new(a.sin(), 0.0, a.cos())
        };
        // Inside 80 % of 100°: untouched.
        for deg in [0.0, 40.0, 79.9] {
            assert_eq!(lens.ring_gain(&ray(deg), field), 1.0, "{deg}°");
        }
        // Halfway through the ring, smoothstep(0.5) = 0.5: 1 − 0.8 · 0.5 = 0.6.
        assert!((lens.ring_gain(&ray(90.0), field) - 0.6).abs() < 1e-6);
        // A quarter through: smoothstep(0.25) = 0.15625, 1 − 0.8 · 0.15625 = 0.875.
        assert!((lens.ring_gain(&ray(85.0), field) - 0.875).abs() < 1e-6);
        assert!((lens.ring_gain(&ray(100.0), field) - 0.2).abs() < 1e-6);
        assert!((lens.ring_gain(&ray(110.0), field) - 0.2).abs() < 1e-6);
        // Falling all the way through.
        let g: Vec<f32> = (80..=100)
            .map(|d| lens.ring_gain(&ray(d as f64), field))
            .collect();
        assert!(g.windows(2).all(|w| w[1] <= w[0]), "{g:?}");
    }

    #[test]
    fn darkening_works_in_linear_light_and_leaves_gain_one_alone() {
        // sRGB 188 is linear 0.5029; half of it is linear 0.2514, sRGB 137 (by the sRGB curve:
        // 1.055 · 0.2514^(1/2.4) − 0.055 = 0.5385, · 255 = 137.3).
        let mut img = vec![188u8; 3 * 4];
        LensEffects::darken(&mut img, |p| if p < 2 { 1.0 } else { 0.5 });
        assert_eq!(&img[..6], &[188; 6]);
        assert_eq!(&img[6..], &[137; 6]);
        let mut black = vec![255u8; 3];
        LensEffects::darken(&mut black, |_| 0.0);
        assert_eq!(black, vec![0; 3]);
    }

    #[test]
    fn byte_sums_add_each_half_of_the_word_byte_by_byte() {
        let by_bytes = |b: u64| -> u32 { (0..4).map(|k| ((b >> (8 * k)) & 0xff) as u32).sum() };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut words: Vec<u64> = (0..10_000).map(|_| rng.gen()).collect();
        words.extend([
            0,
            u64::MAX,
            0xff00_ff00_ff00_ff00,
            0x00ff_00ff_00ff_00ff,
            0x8000_0001,
        ]);
        for b in words {
            assert_eq!(byte_sums(b), [by_bytes(b), by_bytes(b >> 32)], "{b:#018x}");
        }
    }

    #[test]
    fn no_effect_leaves_the_image_alone_and_exposure_brightens_in_linear_light() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut img = grey(8, 8, 100);
        CameraEffects::none().apply(&mut img, 8, |_| true, &mut rng);
        assert!(img.iter().all(|&v| v == 100));
        let fx = CameraEffects {
            exposure: 2.0,
            ..CameraEffects::none()
        };
        // Doubling linear light: sRGB 100 (linear 0.12744) → linear 0.25489 → sRGB 138.18.
        fx.apply(&mut img, 8, |_| true, &mut rng);
        assert!(img.iter().all(|&v| v == 138), "{:?}", &img[..3]);
    }

    #[test]
    fn white_balance_tints_noise_has_its_spread_and_the_border_stays_black() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let (w, h) = (64, 64);
        let mut img = grey(w, h, 128);
        let fx = CameraEffects {
            exposure: 1.0,
            white_balance: [1.1, 1.0, 0.9],
            blur_px: 0.0,
            noise_levels: 3.0,
        };
        fx.apply(&mut img, w, |p| p % w < 32, &mut rng);
        let mean = |c: usize| {
            let v: Vec<f64> = (0..w * h)
                .filter(|p| p % w < 32)
                .map(|p| f64::from(img[3 * p + c]))
                .collect();
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
            (m, sd)
        };
        let (r, g, b) = (mean(0), mean(1), mean(2));
        assert!(r.0 > g.0 + 4.0 && g.0 > b.0 + 4.0, "{r:?} {g:?} {b:?}");
        for (_, sd) in [r, g, b] {
            assert!((sd - 3.0).abs() < 0.4, "noise σ {sd}");
        }
        assert!((0..w * h)
            .filter(|p| p % w >= 32)
            .all(|p| img[3 * p..3 * p + 3] == [0, 0, 0]));
    }

    #[test]
    fn rounding_to_a_byte_matches_round_and_clamps() {
        // Every quarter level from below 0 to above 255, and values next to the halves.
        for k in -40..=1100 {
            let v = k as f32 / 4.0;
            assert_eq!(round_byte(v), v.round().clamp(0.0, 255.0) as u8, "{v}");
        }
        for h in [0.5f32, 17.5, 127.5, 254.5] {
            assert_eq!(round_byte(h + 1e-3), h.ceil() as u8);
            assert_eq!(round_byte(h - 1e-3), h.floor() as u8);
        }
        assert_eq!(round_byte(f32::NAN), 0);
        assert_eq!(round_byte(1e9), 255);
    }

    #[test]
    fn blur_spreads_an_edge_and_keeps_the_mean() {
        let (w, h) = (32, 4);
        let img: Vec<f32> = (0..w * h)
            .flat_map(|p| [if p % w < 16 { 0.0 } else { 1.0 }; 3])
            .collect();
        let out = blur(&img, w, h, 1.0);
        let row: Vec<f32> = (0..w).map(|x| out[3 * x]).collect();
        assert!(
            row[15] > 0.1 && row[15] < 0.5 && row[16] > 0.5 && row[16] < 0.9,
            "{row:?}"
        );
        assert!(row[0] == 0.0 && (row[31] - 1.0).abs() < 1e-6);
        let (a, b): (f32, f32) = (img.iter().sum(), out.iter().sum());
        assert!((a - b).abs() < 1e-3 * a);
    }
}
