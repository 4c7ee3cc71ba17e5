use std::path::Path;

use super::{CalibrationError, CameraError, FisheyeCamera, KannalaBrandt, OcamCalib};
use crate::{Pixel, Point3};

/// A camera read from a calibration file of either supported format.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyCamera {
    /// OCamCalib / Scaramuzza polynomial model (the EgoWholeMocap files).
    Ocam(OcamCalib),
    /// OpenCV fisheye (Kannala–Brandt).
    KannalaBrandt(KannalaBrandt),
}

impl AnyCamera {
    /// Parses either format, told apart by its fields: `"model": "kannala-brandt"` or the
    /// OCamCalib `polynomialC2W` / `polynomialW2C` pair.
    pub fn from_json_str(text: &str) -> Result<Self, CalibrationError> {
        let value: serde_json::Value = super::error::parse_str(text)?;
        let Some(object) = value.as_object() else {
            return Err(CalibrationError::Syntax {
                path: None,
                message: "expected a JSON object".into(),
            });
        };
        if object.contains_key("model") {
            KannalaBrandt::from_json_value(value).map(AnyCamera::KannalaBrandt)
        } else if object.contains_key("polynomialC2W") || object.contains_key("polynomialW2C") {
            OcamCalib::from_json_value(value).map(AnyCamera::Ocam)
        } else {
            Err(CalibrationError::UnknownFormat { path: None })
        }
    }

    fn inner(&self) -> &dyn FisheyeCamera {
        match self {
            AnyCamera::Ocam(c) => c,
            AnyCamera::KannalaBrandt(c) => c,
        }
    }

    /// The calibration's name (may be empty).
    pub fn name(&self) -> &str {
        match self {
            AnyCamera::Ocam(c) => c.name(),
            AnyCamera::KannalaBrandt(c) => c.name(),
        }
    }
}

/// Reads a calibration file of either supported format; errors name the file and the field.
pub fn load_camera(path: impl AsRef<Path>) -> Result<AnyCamera, CalibrationError> {
    let path = path.as_ref();
    AnyCamera::from_json_str(&super::error::read_text(path)?).map_err(|e| e.with_path(path))
}

impl FisheyeCamera for AnyCamera {
    fn image_size(&self) -> (u32, u32) {
        self.inner().image_size()
    }
    fn principal_point(&self) -> Pixel {
        self.inner().principal_point()
    }
    fn project(&self, point: Point3) -> Result<Pixel, CameraError> {
        self.inner().project(point)
    }
    fn pixel_to_ray(&self, pixel: Pixel) -> Result<Point3, CameraError> {
        self.inner().pixel_to_ray(pixel)
    }
    fn max_angle(&self) -> f64 {
        self.inner().max_angle()
    }
}
