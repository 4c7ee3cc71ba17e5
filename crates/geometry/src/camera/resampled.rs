use super::{CameraError, FisheyeCamera};
use crate::{Pixel, Point3};

/// How a derived image was made from the calibrated one: a crop (origin and size in calibrated
/// pixels) followed by a resize to `output` pixels.
///
/// Pixel centres map as in OpenCV's `resize`: `new = (old − origin + 0.5)·s − 0.5` with
/// `s = output / crop size` per axis. So a 4× reduction of the columns 128..1151 maps the
/// 256² input pixel `x` to `u = 4x + 1.5 + 128`, as reference-method §1.5 states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageTransform {
    /// Top-left corner of the crop in calibrated pixels (column, row).
    pub crop_origin: (f64, f64),
    /// Crop size `(width, height)` in calibrated pixels.
    pub crop_size: (f64, f64),
    /// Size `(width, height)` of the derived image in pixels.
    pub output: (u32, u32),
}

impl ImageTransform {
    /// The whole image resized to `output` pixels.
    pub fn resize(calibrated: (u32, u32), output: (u32, u32)) -> Self {
        ImageTransform {
            crop_origin: (0.0, 0.0),
            crop_size: (f64::from(calibrated.0), f64::from(calibrated.1)),
            output,
        }
    }

    /// A crop of `size` pixels starting at `origin`, not resized.
    pub fn crop(origin: (u32, u32), size: (u32, u32)) -> Self {
        ImageTransform {
            crop_origin: (f64::from(origin.0), f64::from(origin.1)),
            crop_size: (f64::from(size.0), f64::from(size.1)),
            output: size,
        }
    }

    /// This crop, then resized to `output` pixels.
    pub fn then_resize(self, output: (u32, u32)) -> Self {
        ImageTransform { output, ..self }
    }

    /// Whether the transform can be applied: a finite origin, positive finite crop sizes and a
    /// non-empty output. The error shows the transform.
    pub fn check(&self) -> Result<(), CameraError> {
        let ok = [self.crop_origin.0, self.crop_origin.1]
            .iter()
            .all(|v| v.is_finite())
            && [self.crop_size.0, self.crop_size.1]
                .iter()
                .all(|v| v.is_finite() && *v > 0.0)
            && self.output.0 > 0
            && self.output.1 > 0;
        if ok {
            Ok(())
        } else {
            Err(CameraError::InvalidTransform(format!("{self:?}")))
        }
    }

    /// The resize factors `(columns, rows)`: output pixels per crop pixel.
    pub(crate) fn scale(&self) -> (f64, f64) {
        (
            f64::from(self.output.0) / self.crop_size.0,
            f64::from(self.output.1) / self.crop_size.1,
        )
    }

    /// Calibrated-image pixel → derived-image pixel.
    pub fn forward(&self, pixel: Pixel) -> Pixel {
        let (sx, sy) = self.scale();
        Pixel::new(
            (pixel.x - self.crop_origin.0 + 0.5) * sx - 0.5,
            (pixel.y - self.crop_origin.1 + 0.5) * sy - 0.5,
        )
    }

    /// Derived-image pixel → calibrated-image pixel.
    pub fn inverse(&self, pixel: Pixel) -> Pixel {
        let (sx, sy) = self.scale();
        Pixel::new(
            (pixel.x + 0.5) / sx - 0.5 + self.crop_origin.0,
            (pixel.y + 0.5) / sy - 0.5 + self.crop_origin.1,
        )
    }
}

/// A calibrated camera seen through an [`ImageTransform`]: the same rays, pixels of the derived image.
#[derive(Debug, Clone, PartialEq)]
pub struct Resampled<C> {
    /// The camera as calibrated.
    pub camera: C,
    /// How the derived image was made from the calibrated one.
    pub transform: ImageTransform,
}

impl<C: FisheyeCamera> Resampled<C> {
    /// Wraps `camera` for images made with `transform`. Errors if the transform is degenerate.
    pub fn new(camera: C, transform: ImageTransform) -> Result<Self, CameraError> {
        transform.check()?;
        Ok(Resampled { camera, transform })
    }
}

impl<C: FisheyeCamera> FisheyeCamera for Resampled<C> {
    fn image_size(&self) -> (u32, u32) {
        self.transform.output
    }

    fn principal_point(&self) -> Pixel {
        self.transform.forward(self.camera.principal_point())
    }

    fn project(&self, point: Point3) -> Result<Pixel, CameraError> {
        self.camera
            .project(point)
            .map(|p| self.transform.forward(p))
    }

    fn pixel_to_ray(&self, pixel: Pixel) -> Result<Point3, CameraError> {
        self.camera.pixel_to_ray(self.transform.inverse(pixel))
    }

    fn max_angle(&self) -> f64 {
        self.camera.max_angle()
    }
}
