//! Undistorted hand crops (reference-method §4.3): a tangent-plane patch around a detected hand.

use image::RgbImage;

use crate::camera::{CameraError, FisheyeCamera, ImageTransform};
use crate::sampling::BilinearPlan;
use crate::tangent::TangentFrame;
use crate::Pixel;

/// The enlargement of the keypoint box used by the reference (`enlarge_scale`).
pub const HAND_BOX_ENLARGE: f64 = 1.3;

/// A square hand box in full-resolution pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandBox {
    /// Box centre `(u, v)`, pixels.
    pub centre: Pixel,
    /// Side length, pixels.
    pub size: f64,
}

impl HandBox {
    /// The box of a set of 2D keypoints: centre = midpoint of their bounding box, side =
    /// `enlarge · max(width, height)`. `None` if there are no finite keypoints.
    pub fn from_keypoints(keypoints: &[Pixel], enlarge: f64) -> Option<Self> {
        let finite: Vec<&Pixel> = keypoints
            .iter()
            .filter(|p| p.iter().all(|c| c.is_finite()))
            .collect();
        if finite.is_empty() {
            return None;
        }
        let (mut lo, mut hi) = (*finite[0], *finite[0]);
        for p in &finite[1..] {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let extent = hi - lo;
        Some(HandBox {
            centre: (lo + hi) / 2.0,
            size: enlarge * extent.x.max(extent.y),
        })
    }
}

/// A tangent-plane crop: its frame, half-extent and the full-resolution pixel of every crop pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct HandCrop {
    /// `R = [right | down | ray]`: rotates crop-frame vectors into the camera frame.
    pub frame: TangentFrame,
    /// Half-extent h on the tangent plane (unit sphere units): the ray to the top edge of the box.
    pub half_extent: f64,
    /// Output side in pixels.
    pub size: usize,
    /// `size²` pixels, row-major: index `r·size + k`.
    pub pixels: Vec<Pixel>,
}

impl HandCrop {
    /// The crop of `hand_box` with `size × size` output pixels (256 in the reference).
    pub fn new<C: FisheyeCamera + ?Sized>(
        camera: &C,
        hand_box: &HandBox,
        size: usize,
    ) -> Result<Self, CameraError> {
        if size == 0 {
            return Err(CameraError::DegenerateTangent("the crop size must be ≥ 1"));
        }
        if !(hand_box.size.is_finite() && hand_box.size > 0.0) {
            return Err(CameraError::DegenerateTangent("the hand box has zero size"));
        }
        let up = hand_box.centre - Pixel::new(0.0, hand_box.size / 2.0);
        let (frame, half_extent) = TangentFrame::from_centre_and_up(camera, hand_box.centre, up)?;
        let pixels = frame.grid(camera, half_extent, size, size)?;
        Ok(HandCrop {
            frame,
            half_extent,
            size,
            pixels,
        })
    }
}

impl HandCrop {
    /// The same crop with its tangent frame turned by `angle` radians about its central ray
    /// (right towards down; same extent and size): what a camera rolled about that ray sees.
    /// Errors where a turned crop pixel does not project.
    pub fn turned<C: FisheyeCamera + ?Sized>(
        &self,
        camera: &C,
        angle: f64,
    ) -> Result<HandCrop, CameraError> {
        let (sin, cos) = angle.sin_cos();
        let f = &self.frame;
        let frame = TangentFrame {
            right: f.right * cos + f.down * sin,
            down: f.down * cos - f.right * sin,
            ray: f.ray,
        };
        let pixels = frame.grid(camera, self.half_extent, self.size, self.size)?;
        Ok(HandCrop {
            frame,
            pixels,
            ..self.clone()
        })
    }

    /// The crop's RGB8 pixels (`size² · 3`, row-major), sampled bilinearly from `image`: the
    /// calibrated image itself (`derived = None`), or an image derived from it by a crop and
    /// resize (`Some(transform)`, e.g. the 256² network input of
    /// `Preprocess::input_transform`). Pixels outside the image are black.
    pub fn sample(&self, image: &RgbImage, derived: Option<&ImageTransform>) -> Vec<u8> {
        let points: Vec<Pixel> = match derived {
            Some(t) => self.pixels.iter().map(|p| t.forward(*p)).collect(),
            None => self.pixels.clone(),
        };
        BilinearPlan::new(&points, image.width() as usize, image.height() as usize)
            .sample_rgb(image)
            .into_iter()
            .flat_map(|c| c.map(|v| v.round().clamp(0.0, 255.0) as u8))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::test_support::cam_01_12;

    #[test]
    fn crop_matches_reference_section_4_3() {
        let cam = cam_01_12();
        let hand_box = HandBox {
            centre: Pixel::new(400.0, 700.0),
            size: 100.0,
        };
        let crop = HandCrop::new(&cam, &hand_box, 256).unwrap();
        assert!(
            (crop.half_extent - 0.159312).abs() < 5e-7,
            "h = {}",
            crop.half_extent
        );
        let want = nalgebra::Matrix3::new(
            0.757939, 0.165943, -0.630865, 0.240799, 0.827626, 0.507002, 0.606254, -0.536188,
            0.587332,
        );
        let r = crop.frame.rotation();
        assert!((r - want).abs().max() < 5e-7, "R = {r}");
        // Pixels are printed to 3 decimals in the reference: agreement to half a unit of that.
        for ((row, col), (u, v)) in [
            ((0, 0), (353.958, 640.331)),
            ((0, 255), (446.992, 656.705)),
            ((128, 128), (400.198, 700.226)),
        ] {
            let p = crop.pixels[row * 256 + col];
            assert!(
                (p.x - u).abs() <= 5e-4 && (p.y - v).abs() <= 5e-4,
                "[{row},{col}] = {p:?}"
            );
        }
    }

    #[test]
    fn box_from_keypoints_is_enlarged_square() {
        let kps = [
            Pixel::new(10.0, 20.0),
            Pixel::new(30.0, 25.0),
            Pixel::new(f64::NAN, 0.0),
            Pixel::new(20.0, 60.0),
        ];
        let b = HandBox::from_keypoints(&kps, HAND_BOX_ENLARGE).unwrap();
        assert_eq!(b.centre, Pixel::new(20.0, 40.0));
        assert!((b.size - 1.3 * 40.0).abs() < 1e-12);
        assert!(HandBox::from_keypoints(&[Pixel::new(f64::NAN, 1.0)], 1.3).is_none());
    }

    #[test]
    fn degenerate_boxes_are_errors() {
        let cam = cam_01_12();
        let b = HandBox {
            centre: Pixel::new(400.0, 700.0),
            size: 0.0,
        };
        assert!(HandCrop::new(&cam, &b, 256).is_err());
        let b = HandBox {
            centre: Pixel::new(400.0, 700.0),
            size: 100.0,
        };
        assert!(HandCrop::new(&cam, &b, 0).is_err());
        // A box so tall that its top edge looks more than 90° away from its centre.
        let b = HandBox {
            centre: Pixel::new(640.0, 1000.0),
            size: 1900.0,
        };
        assert!(HandCrop::new(&cam, &b, 16).is_err());
    }

    #[test]
    fn a_turned_crop_is_the_plain_one_rolled_about_its_ray() {
        let cam = cam_01_12();
        let hand_box = HandBox {
            centre: Pixel::new(500.0, 700.0),
            size: 180.0,
        };
        let n = 9;
        let plain = HandCrop::new(&cam, &hand_box, n).unwrap();
        let t = plain.turned(&cam, 90f64.to_radians()).unwrap();
        let r = t.frame.rotation();
        assert!(
            (r.transpose() * r - nalgebra::Matrix3::identity())
                .abs()
                .max()
                < 1e-12
        );
        assert!((r.determinant() - plain.frame.rotation().determinant()).abs() < 1e-12);
        assert_eq!(t.frame.ray, plain.frame.ray);
        // Rolled by 90°, right' = down and down' = −right: the turned crop's row r, column k
        // is the plain crop's row k, column n − 1 − r (the offsets are symmetric).
        for row in 0..n {
            for k in 0..n {
                let a = t.pixels[row * n + k];
                let b = plain.pixels[k * n + (n - 1 - row)];
                assert!((a - b).norm() < 1e-6, "({row}, {k}): {a:?} vs {b:?}");
            }
        }
        // A small turn keeps the centre pixel and moves the corners by about angle × radius.
        let small = plain.turned(&cam, 5f64.to_radians()).unwrap();
        let c = n * n / 2;
        assert!((small.pixels[c] - plain.pixels[c]).norm() < 1e-9);
        let moved = (small.pixels[0] - plain.pixels[0]).norm();
        let radius = (plain.pixels[0] - plain.pixels[c]).norm();
        let want = 5f64.to_radians() * radius;
        assert!((moved / want - 1.0).abs() < 0.15, "{moved} vs {want}");
    }
}
