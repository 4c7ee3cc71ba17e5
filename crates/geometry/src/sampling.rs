//! Bilinear sampling with a precomputed grid, with the semantics of PyTorch's
//! `grid_sample(mode='bilinear', padding_mode='zeros', align_corners=True)` expressed in pixel
//! indices: integer positions are pixel centres and every neighbour outside the image contributes 0.
//!
//! A [`BilinearPlan`] does the index and weight arithmetic once, so applying a fixed grid (the
//! FisheyeViT patches) to each frame is a gather plus three multiply-adds per sample.

use image::RgbImage;

use crate::Pixel;

/// Precomputed neighbours and weights of a list of sampling points on a `width × height` image.
#[derive(Debug, Clone, PartialEq)]
pub struct BilinearPlan {
    width: usize,
    height: usize,
    /// Per point: four (flat pixel index, weight) pairs; weight 0 for neighbours outside the image.
    taps: Vec<[(u32, f32); 4]>,
}

impl BilinearPlan {
    /// Plans sampling at `points`, given as `(column, row)` pixel indices of a `width × height`
    /// image. Non-finite points sample zero.
    pub fn new(points: &[Pixel], width: usize, height: usize) -> Self {
        let taps = points
            .iter()
            .map(|p| bilinear_taps(p.x, p.y, width, height))
            .collect();
        BilinearPlan {
            width,
            height,
            taps,
        }
    }

    /// Number of sampling points.
    pub fn len(&self) -> usize {
        self.taps.len()
    }

    /// Whether the plan has no points.
    pub fn is_empty(&self) -> bool {
        self.taps.is_empty()
    }

    /// Image size `(width, height)` this plan was made for.
    pub fn image_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Samples a planar (channel-major, `C × H × W`) float image. Points are split into groups of
    /// `group_len` (one patch each); the output is `groups × C × group_len`, i.e. each patch in
    /// CHW order, as FisheyeViT's `(N², 3, M, M)` tensor.
    ///
    /// Panics if `planar.len()` is not a multiple of the plan's `width·height` or
    /// `group_len` does not divide the number of points: both are programming errors.
    pub fn sample_planar_grouped(&self, planar: &[f32], group_len: usize) -> Vec<f32> {
        let plane = self.width * self.height;
        assert!(
            plane > 0 && planar.len() % plane == 0,
            "image size does not match the plan"
        );
        assert!(
            group_len > 0 && self.taps.len() % group_len == 0,
            "group_len must divide the points"
        );
        let channels = planar.len() / plane;
        let mut out = Vec::with_capacity(self.taps.len() * channels);
        for group in self.taps.chunks(group_len) {
            for c in 0..channels {
                let img = &planar[c * plane..(c + 1) * plane];
                out.extend(group.iter().map(|taps| {
                    taps.iter()
                        .map(|&(idx, w)| w * img[idx as usize])
                        .sum::<f32>()
                }));
            }
        }
        out
    }

    /// Samples an 8-bit RGB image; returns one RGB triple (0..255 floats) per point.
    ///
    /// Panics if the image size differs from the plan's (a programming error).
    pub fn sample_rgb(&self, image: &RgbImage) -> Vec<[f32; 3]> {
        assert_eq!(
            (image.width() as usize, image.height() as usize),
            (self.width, self.height),
            "image size does not match the plan"
        );
        let raw = image.as_raw();
        self.taps
            .iter()
            .map(|taps| {
                let mut acc = [0.0f32; 3];
                for &(idx, w) in taps {
                    let base = idx as usize * 3;
                    for (a, &v) in acc.iter_mut().zip(&raw[base..base + 3]) {
                        *a += w * f32::from(v);
                    }
                }
                acc
            })
            .collect()
    }
}

fn bilinear_taps(x: f64, y: f64, width: usize, height: usize) -> [(u32, f32); 4] {
    let none = [(0u32, 0.0f32); 4];
    if !(x.is_finite() && y.is_finite()) || width == 0 || height == 0 {
        return none;
    }
    let x0 = x.floor();
    let y0 = y.floor();
    let fx = x - x0;
    let fy = y - y0;
    let corners = [
        (x0, y0, (1.0 - fx) * (1.0 - fy)),
        (x0 + 1.0, y0, fx * (1.0 - fy)),
        (x0, y0 + 1.0, (1.0 - fx) * fy),
        (x0 + 1.0, y0 + 1.0, fx * fy),
    ];
    let mut taps = none;
    for (tap, (cx, cy, w)) in taps.iter_mut().zip(corners) {
        let inside = cx >= 0.0 && cy >= 0.0 && cx < width as f64 && cy < height as f64;
        if inside && w != 0.0 {
            *tap = ((cy as usize * width + cx as usize) as u32, w as f32);
        }
    }
    taps
}

/// Converts sampled RGB triples (0..255) to an image, rounding and clamping.
pub fn rgb_samples_to_image(samples: &[[f32; 3]], width: u32, height: u32) -> RgbImage {
    assert_eq!(
        samples.len(),
        (width * height) as usize,
        "sample count does not match the size"
    );
    let mut raw = Vec::with_capacity(samples.len() * 3);
    for s in samples {
        raw.extend(s.iter().map(|v| v.round().clamp(0.0, 255.0) as u8));
    }
    RgbImage::from_raw(width, height, raw).expect("buffer length checked above")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4×3 planar 2-channel image with distinct values: channel c, row y, column x → 100c + 10y + x.
    fn planar() -> Vec<f32> {
        (0..2)
            .flat_map(|c| {
                (0..3).flat_map(move |y| (0..4).map(move |x| (100 * c + 10 * y + x) as f32))
            })
            .collect()
    }

    /// `grid_sample(align_corners=True, padding_mode='zeros')` written out for one point.
    fn reference_sample(img: &[f32], w: usize, h: usize, x: f64, y: f64) -> f32 {
        let (x0, y0) = (x.floor() as i64, y.floor() as i64);
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let at = |xx: i64, yy: i64| {
            if xx < 0 || yy < 0 || xx >= w as i64 || yy >= h as i64 {
                0.0
            } else {
                f64::from(img[yy as usize * w + xx as usize])
            }
        };
        (at(x0, y0) * (1.0 - fx) * (1.0 - fy)
            + at(x0 + 1, y0) * fx * (1.0 - fy)
            + at(x0, y0 + 1) * (1.0 - fx) * fy
            + at(x0 + 1, y0 + 1) * fx * fy) as f32
    }

    #[test]
    fn integer_points_read_pixels_and_fractions_blend() {
        let img = planar();
        let pts = [
            Pixel::new(2.0, 1.0),
            Pixel::new(0.5, 0.0),
            Pixel::new(1.25, 1.5),
        ];
        let out = BilinearPlan::new(&pts, 4, 3).sample_planar_grouped(&img, 3);
        assert_eq!(out.len(), 6);
        assert_eq!(&out[..3], &[12.0, 0.5, 16.25]);
        assert_eq!(&out[3..], &[112.0, 100.5, 116.25]);
    }

    #[test]
    fn outside_neighbours_are_zero_padded() {
        let img = planar();
        let pts = [
            Pixel::new(-0.5, 1.0),
            Pixel::new(3.5, 2.5),
            Pixel::new(-1.0, 0.0),
            Pixel::new(10.0, 10.0),
            Pixel::new(f64::NAN, 1.0),
            Pixel::new(-0.25, -0.75),
        ];
        let out = BilinearPlan::new(&pts, 4, 3).sample_planar_grouped(&img, 6);
        for (i, p) in pts.iter().enumerate() {
            let want = if p.x.is_nan() {
                0.0
            } else {
                reference_sample(&img[..12], 4, 3, p.x, p.y)
            };
            assert!(
                (out[i] - want).abs() < 1e-5,
                "point {p:?}: {} vs {want}",
                out[i]
            );
        }
        assert_eq!(out[0], 5.0, "half of pixel (0, 1) = 10");
        assert_eq!(out[2], 0.0);
    }

    #[test]
    fn grouped_layout_is_patch_then_channel_then_sample() {
        let img = planar();
        let pts = [
            Pixel::new(0.0, 0.0),
            Pixel::new(1.0, 0.0),
            Pixel::new(0.0, 2.0),
            Pixel::new(3.0, 2.0),
        ];
        let out = BilinearPlan::new(&pts, 4, 3).sample_planar_grouped(&img, 2);
        assert_eq!(out, vec![0.0, 1.0, 100.0, 101.0, 20.0, 23.0, 120.0, 123.0]);
    }

    #[test]
    fn rgb_sampling_matches_planar_sampling() {
        let mut rgb = RgbImage::new(5, 4);
        for (x, y, p) in rgb.enumerate_pixels_mut() {
            p.0 = [(x * 40) as u8, (y * 60) as u8, ((x + y) * 20) as u8];
        }
        let planar: Vec<f32> = (0..3)
            .flat_map(|c| {
                rgb.pixels()
                    .map(move |p| f32::from(p.0[c]))
                    .collect::<Vec<_>>()
            })
            .collect();
        let pts: Vec<Pixel> = (0..20)
            .map(|i| Pixel::new(i as f64 * 0.27 - 0.6, i as f64 * 0.19 - 0.3))
            .collect();
        let plan = BilinearPlan::new(&pts, 5, 4);
        let a = plan.sample_rgb(&rgb);
        let b = plan.sample_planar_grouped(&planar, 20);
        for (i, s) in a.iter().enumerate() {
            for c in 0..3 {
                assert!((s[c] - b[c * 20 + i]).abs() < 1e-4);
            }
        }
    }
}
