//! Image preprocessing of the reference body network, hand detector and demo
//! (reference-method §1.5): resize to the calibrated size if needed, disc mask, crop to a square,
//! resize to the network input, ImageNet normalisation.

use image::RgbImage;

use crate::camera::ImageTransform;
use crate::image_ops::resize_bilinear;

/// ImageNet channel means (R, G, B) on the 0..1 scale.
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet channel standard deviations (R, G, B) on the 0..1 scale.
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// Why an image cannot be preprocessed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PreprocessError {
    #[error(
        "image is {got_w}×{got_h} but the camera needs {want_w}×{want_h} or the same aspect ratio"
    )]
    AspectRatio {
        got_w: u32,
        got_h: u32,
        want_w: u32,
        want_h: u32,
    },
}

/// The parameters of the preprocessing; [`Default`] is the reference's (1280×1024 camera).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preprocess {
    /// Size `(width, height)` images are brought to first: the calibrated image size.
    pub full_size: (u32, u32),
    /// Centre of the disc mask, pixels. The reference uses the image centre, not the principal point.
    pub mask_centre: (i64, i64),
    /// Radius of the disc mask, pixels: `int(360/1024·1024·√2) = 509` in the reference.
    pub mask_radius: i64,
    /// First column of the square crop.
    pub crop_left: u32,
    /// Side of the square crop, pixels.
    pub crop_side: u32,
    /// Side of the network input, pixels.
    pub input_side: u32,
}

impl Default for Preprocess {
    fn default() -> Self {
        Preprocess {
            full_size: (1280, 1024),
            mask_centre: (640, 512),
            mask_radius: 509,
            crop_left: 128,
            crop_side: 1024,
            input_side: 256,
        }
    }
}

/// The outputs of [`Preprocess::run`].
#[derive(Debug, Clone, PartialEq)]
pub struct Preprocessed {
    /// The disc-masked image at the calibrated size (the reference's `img_original`, used for hand crops).
    pub masked: RgbImage,
    /// The square network input before normalisation, `input_side²` RGB.
    pub input_rgb: RgbImage,
    /// The normalised network input, planar `3 × input_side × input_side`, RGB order.
    pub input: Vec<f32>,
}

impl Preprocess {
    /// The reference steps generalised to another calibrated size `(w, h)` with `w ≥ h`: the disc
    /// is centred on the image with radius `⌊360/1024·h·√2⌋`, the crop is the central `h × h`
    /// square, the input 256². For 1280×1024 this is [`Preprocess::default`]. `None` if `w < h`.
    pub fn for_image_size(size: (u32, u32)) -> Option<Self> {
        let (w, h) = size;
        if w < h || h == 0 {
            return None;
        }
        Some(Preprocess {
            full_size: size,
            mask_centre: (i64::from(w / 2), i64::from(h / 2)),
            mask_radius: (360.0 / 1024.0 * f64::from(h) * std::f64::consts::SQRT_2) as i64,
            crop_left: (w - h) / 2,
            crop_side: h,
            input_side: 256,
        })
    }

    /// Step 2 of §1.5: brings the image to `full_size` (bilinear, only if the aspect ratio
    /// matches within a relative 1e-5) and zeroes every pixel outside the disc
    /// `(u − cu)² + (v − cv)² ≤ r²`.
    pub fn crop_circle(&self, image: &RgbImage) -> Result<RgbImage, PreprocessError> {
        let (w, h) = self.full_size;
        let mut img = if image.dimensions() == (w, h) {
            image.clone()
        } else {
            let want = f64::from(w) / f64::from(h);
            let got = f64::from(image.width()) / f64::from(image.height().max(1));
            if image.width() == 0 || image.height() == 0 || ((got - want) / want).abs() > 1e-5 {
                return Err(PreprocessError::AspectRatio {
                    got_w: image.width(),
                    got_h: image.height(),
                    want_w: w,
                    want_h: h,
                });
            }
            resize_bilinear(image, w, h)
        };
        let (cu, cv) = self.mask_centre;
        let r2 = self.mask_radius * self.mask_radius;
        for (u, v, px) in img.enumerate_pixels_mut() {
            let (du, dv) = (i64::from(u) - cu, i64::from(v) - cv);
            if du * du + dv * dv > r2 {
                px.0 = [0, 0, 0];
            }
        }
        Ok(img)
    }

    /// Steps 4–5: the square crop, resized to the network input.
    pub fn crop_and_resize(&self, masked: &RgbImage) -> RgbImage {
        let crop = image::imageops::crop_imm(
            masked,
            self.crop_left,
            0,
            self.crop_side,
            self.crop_side.min(masked.height()),
        )
        .to_image();
        resize_bilinear(&crop, self.input_side, self.input_side)
    }

    /// Step 6: `(x/255 − mean)/std` per channel, planar CHW, RGB.
    pub fn normalise(&self, input: &RgbImage) -> Vec<f32> {
        let plane = (input.width() * input.height()) as usize;
        let mut out = vec![0.0f32; 3 * plane];
        for (i, px) in input.pixels().enumerate() {
            for c in 0..3 {
                out[c * plane + i] =
                    (f32::from(px.0[c]) / 255.0 - IMAGENET_MEAN[c]) / IMAGENET_STD[c];
            }
        }
        out
    }

    /// All steps.
    pub fn run(&self, image: &RgbImage) -> Result<Preprocessed, PreprocessError> {
        let masked = self.crop_circle(image)?;
        let input_rgb = self.crop_and_resize(&masked);
        let input = self.normalise(&input_rgb);
        Ok(Preprocessed {
            masked,
            input_rgb,
            input,
        })
    }

    /// The geometric relation between the calibrated image and the network input, for
    /// [`crate::Resampled`]: input pixel `x` ↔ `u = 4x + 1.5 + 128` for the reference.
    pub fn input_transform(&self) -> ImageTransform {
        ImageTransform::crop((self.crop_left, 0), (self.crop_side, self.crop_side))
            .then_resize((self.input_side, self.input_side))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random image (xorshift), so that every pixel differs from its neighbours.
    fn noise_image(w: u32, h: u32, seed: u64) -> RgbImage {
        let mut s = seed;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 24) as u8
        };
        let mut img = RgbImage::new(w, h);
        for p in img.pixels_mut() {
            p.0 = [next(), next(), next()];
        }
        img
    }

    #[test]
    fn reduction_to_256_is_bit_exact_to_the_reference_formula() {
        let src = noise_image(1024, 1024, 0x9E37_79B9_7F4A_7C15);
        let out = crate::image_ops::resize_bilinear(&src, 256, 256);
        for y in 0..256u32 {
            for x in 0..256u32 {
                for c in 0..3 {
                    let p = |yy: u32, xx: u32| u32::from(src.get_pixel(xx, yy).0[c]);
                    let want = (p(4 * y + 1, 4 * x + 1)
                        + p(4 * y + 1, 4 * x + 2)
                        + p(4 * y + 2, 4 * x + 1)
                        + p(4 * y + 2, 4 * x + 2)
                        + 2)
                        >> 2;
                    assert_eq!(
                        u32::from(out.get_pixel(x, y).0[c]),
                        want,
                        "({x}, {y}) channel {c}"
                    );
                }
            }
        }
        // The general f64 path gives the same bytes at 4× (every weight is ½ and it rounds half up).
        assert_eq!(crate::image_ops::resize_bilinear_float(&src, 256, 256), out);
    }

    #[test]
    fn disc_mask_keeps_exactly_the_radius_509_disc_around_640_512() {
        let pre = Preprocess::default();
        let white = RgbImage::from_pixel(1280, 1024, image::Rgb([255, 255, 255]));
        let masked = pre.crop_circle(&white).unwrap();
        assert_eq!(masked.get_pixel(640 + 509, 512).0, [255; 3]);
        assert_eq!(masked.get_pixel(640 + 510, 512).0, [0; 3]);
        assert_eq!(masked.get_pixel(640, 3).0, [255; 3]);
        assert_eq!(masked.get_pixel(640, 2).0, [0; 3]);
        // 360² + 360² = 259200 > 509² = 259081: outside; 359² + 360² = 258481: inside.
        assert_eq!(masked.get_pixel(640 + 360, 512 + 360).0, [0; 3]);
        assert_eq!(masked.get_pixel(640 + 359, 512 + 360).0, [255; 3]);
        let kept = masked.pixels().filter(|p| p.0[0] == 255).count();
        let want = (0..1024i64)
            .flat_map(|v| (0..1280i64).map(move |u| (u, v)))
            .filter(|(u, v)| (u - 640).pow(2) + (v - 512).pow(2) <= 509 * 509)
            .count();
        assert_eq!(kept, want);
    }

    #[test]
    fn images_of_the_same_aspect_are_resized_and_others_refused() {
        let pre = Preprocess::default();
        let half = RgbImage::from_pixel(640, 512, image::Rgb([10, 20, 30]));
        let out = pre.run(&half).unwrap();
        assert_eq!(out.masked.dimensions(), (1280, 1024));
        assert_eq!(out.masked.get_pixel(640, 512).0, [10, 20, 30]);
        assert_eq!(out.input_rgb.dimensions(), (256, 256));
        let err = pre.run(&RgbImage::new(1000, 1000)).unwrap_err();
        assert!(err.to_string().contains("1000×1000"), "{err}");
        assert!(pre.run(&RgbImage::new(0, 0)).is_err());
    }

    #[test]
    fn normalisation_is_imagenet_rgb_planar() {
        let pre = Preprocess::default();
        let mut img = RgbImage::new(2, 1);
        img.put_pixel(0, 0, image::Rgb([255, 0, 0]));
        img.put_pixel(1, 0, image::Rgb([0, 128, 255]));
        let t = pre.normalise(&img);
        let want = [
            (1.0 - 0.485) / 0.229,
            (0.0 - 0.485) / 0.229,
            (0.0 - 0.456) / 0.224,
            (128.0 / 255.0 - 0.456) / 0.224,
            (0.0 - 0.406) / 0.225,
            (1.0 - 0.406) / 0.225,
        ];
        for (a, b) in t.iter().zip(want) {
            assert!((f64::from(*a) - b).abs() < 1e-5, "{a} vs {b}");
        }
    }

    #[test]
    fn generalised_parameters_reduce_to_the_reference() {
        assert_eq!(
            Preprocess::for_image_size((1280, 1024)),
            Some(Preprocess::default())
        );
        assert_eq!(Preprocess::for_image_size((512, 640)), None);
    }

    #[test]
    fn input_transform_is_the_reference_mapping() {
        let t = Preprocess::default().input_transform();
        let p = t.inverse(crate::Pixel::new(0.0, 0.0));
        assert_eq!(p, crate::Pixel::new(129.5, 1.5));
    }
}
