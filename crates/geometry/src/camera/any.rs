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
    /// Parses any JSON form, told apart by its fields: `"model": "kannala-brandt"`, the
    /// OCamCalib `polynomialC2W` / `polynomialW2C` pair, an [`super::OcamRecord`]
    /// (`polynomial_c2w`), or a file that carries a record — a synthetic dataset's `meta.json`
    /// (`settings.camera`) or a body network's `config.json` (`camera`).
    pub fn from_json_str(text: &str) -> Result<Self, CalibrationError> {
        let value: serde_json::Value = super::error::parse_str(text)?;
        let Some(object) = value.as_object() else {
            return Err(CalibrationError::Syntax {
                path: None,
                message: "expected a JSON object".into(),
            });
        };
        let carried = object
            .get("camera")
            .or_else(|| object.get("settings").and_then(|s| s.get("camera")));
        if object.contains_key("model") {
            KannalaBrandt::from_json_value(value).map(AnyCamera::KannalaBrandt)
        } else if object.contains_key("polynomialC2W") || object.contains_key("polynomialW2C") {
            OcamCalib::from_json_value(value).map(AnyCamera::Ocam)
        } else if object.contains_key("polynomial_c2w") {
            record(value)
        } else if let Some(camera) = carried {
            record(camera.clone())
        } else if object.contains_key("settings") || object.contains_key("input") {
            Err(CalibrationError::Syntax {
                path: None,
                message: "carries no camera: its dataset or network is of the built-in 01_12 \
                          camera, which needs no calibration file"
                    .into(),
            })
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

/// The camera of an [`super::OcamRecord`] value; errors name the record's field.
fn record(value: serde_json::Value) -> Result<AnyCamera, CalibrationError> {
    let record: super::OcamRecord = super::error::parse_value(value)?;
    OcamCalib::try_from(record).map(AnyCamera::Ocam)
}

impl AnyCamera {
    /// Parses a calibration file's text: JSON of either format ([`AnyCamera::from_json_str`]),
    /// or, when it does not start with `{`, the OCamCalib toolbox's `calib_results.txt`, whose
    /// camera is then called `name`.
    pub fn from_text(text: &str, name: &str) -> Result<Self, CalibrationError> {
        if super::ocam_txt::looks_like_ocam_txt(text) {
            OcamCalib::from_ocam_txt_str(text, name).map(AnyCamera::Ocam)
        } else {
            Self::from_json_str(text)
        }
    }
}

/// Reads a calibration file of any supported format (the EgoWholeMocap JSON, the OCamCalib
/// toolbox's `calib_results.txt`, the Kannala–Brandt JSON, an [`super::OcamRecord`] or a file
/// that carries one: [`AnyCamera::from_json_str`]); errors name the file and the field or line.
pub fn load_camera(path: impl AsRef<Path>) -> Result<AnyCamera, CalibrationError> {
    let path = path.as_ref();
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    AnyCamera::from_text(&super::error::read_text(path)?, &name).map_err(|e| e.with_path(path))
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
