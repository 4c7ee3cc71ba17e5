use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

/// Why a camera function could not produce a value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// An input coordinate was NaN or infinite.
    #[error("input contains NaN or infinity")]
    NonFinite,
    /// The point is the optical centre, which has no direction.
    #[error("the point is the optical centre (0, 0, 0) and has no direction")]
    ZeroVector,
    /// The point lies on the backward optical axis (x = y = 0, z < 0): its image direction is undefined.
    #[error("the point lies on the backward optical axis; its image direction is undefined")]
    BackwardAxis,
    /// A distance to the optical centre must not be negative.
    #[error("distance {0} m is negative")]
    NegativeDistance(f64),
    /// The direction is outside the calibrated field of view.
    #[error("{angle_deg:.2}° from the optical axis is outside the calibrated field of view ({max_deg:.2}°)")]
    OutsideFieldOfView { angle_deg: f64, max_deg: f64 },
    /// A tangent frame needs two distinct pixels whose rays lie less than 90° apart.
    #[error("cannot build a tangent plane: {0}")]
    DegenerateTangent(&'static str),
    /// An image transform with a zero, negative or non-finite size or origin.
    #[error("invalid image transform: {0}")]
    InvalidTransform(String),
    /// The lens polynomial overflowed f64 for this input (only with absurd calibrations or points).
    #[error("the lens model overflows for this input")]
    Overflow,
    /// The inverse lens polynomial has no solution at this radius.
    #[error(
        "image radius {radius_px:.3} px has no ray in this lens model (beyond {max_px:.3} px)"
    )]
    OutsideLensRange { radius_px: f64, max_px: f64 },
}

/// Why a calibration file could not be read; names the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("reading calibration {path:?}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}field {field}: {message}", origin(.path))]
    Field {
        path: Option<PathBuf>,
        field: String,
        message: String,
    },
    #[error("{}{message}", origin(.path))]
    Syntax {
        path: Option<PathBuf>,
        message: String,
    },
    #[error("{}not a known calibration format: expected an OCamCalib JSON file (fields polynomialC2W, polynomialW2C, intrinsic), {{\"model\": \"kannala-brandt\", ...}}, or the OCamCalib toolbox's calib_results.txt", origin(.path))]
    UnknownFormat { path: Option<PathBuf> },
}

fn origin(path: &Option<PathBuf>) -> String {
    match path {
        Some(p) => format!("calibration {p:?}: "),
        None => "calibration: ".to_string(),
    }
}

impl CalibrationError {
    pub(crate) fn field(field: impl Into<String>, message: impl Into<String>) -> Self {
        CalibrationError::Field {
            path: None,
            field: field.into(),
            message: message.into(),
        }
    }

    /// Attaches the file path to an error produced while parsing that file's text.
    pub fn with_path(self, file: impl Into<PathBuf>) -> Self {
        let file = Some(file.into());
        match self {
            CalibrationError::Field { field, message, .. } => CalibrationError::Field {
                path: file,
                field,
                message,
            },
            CalibrationError::Syntax { message, .. } => CalibrationError::Syntax {
                path: file,
                message,
            },
            CalibrationError::UnknownFormat { .. } => {
                CalibrationError::UnknownFormat { path: file }
            }
            io @ CalibrationError::Io { .. } => io,
        }
    }

    /// Converts a serde_json error that came with a field path.
    pub(crate) fn from_serde(err: serde_path_to_error::Error<serde_json::Error>) -> Self {
        let field = err.path().to_string();
        let inner = err.into_inner();
        if field.is_empty() || field == "." || inner.is_syntax() || inner.is_eof() {
            CalibrationError::Syntax {
                path: None,
                message: format!("invalid JSON: {inner}"),
            }
        } else {
            CalibrationError::Field {
                path: None,
                field,
                message: inner.to_string(),
            }
        }
    }
}

/// Reads a calibration file's text; the error names the file.
pub(crate) fn read_text(path: &Path) -> Result<String, CalibrationError> {
    std::fs::read_to_string(path).map_err(|source| CalibrationError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Deserialises JSON text, naming the field of the first error.
pub(crate) fn parse_str<T: DeserializeOwned>(text: &str) -> Result<T, CalibrationError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(CalibrationError::from_serde)
}

/// Deserialises an already parsed JSON value, naming the field of the first error.
pub(crate) fn parse_value<T: DeserializeOwned>(
    value: serde_json::Value,
) -> Result<T, CalibrationError> {
    serde_path_to_error::deserialize(value).map_err(|e: serde_path_to_error::Error<_>| {
        CalibrationError::field(e.path().to_string(), e.into_inner().to_string())
    })
}
