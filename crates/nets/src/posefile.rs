//! The pose file every stage after the body network reads and writes (`poses.npz`, see
//! docs/pose-file.md): `body` (F, 15, 3) float32 metres in the camera frame, `body_uv` (F, 15, 2)
//! full-resolution pixels, `body_uncertainty` (F, 15) in [0, 1] (0 = trust fully), `frames` (F)
//! image names (NumPy unicode), and the reference uncertainty value `body_hm` (F, 15).

use std::path::{Path, PathBuf};

use ndarray::{Array1, Array2, Array3};
use ndarray_npy::{WritableElement, WriteDataError};
use py_literal::Value as PyValue;

/// Width of the `frames` strings (NumPy `<U128`).
pub const NAME_CHARS: usize = 128;

/// A fixed-width NumPy unicode string (UTF-32, padded with NULs).
#[derive(Debug, Clone, PartialEq)]
pub struct NpyName(pub String);

impl WritableElement for NpyName {
    fn type_descriptor() -> PyValue {
        PyValue::String(format!("<U{NAME_CHARS}"))
    }

    fn write<W: std::io::Write>(&self, mut writer: W) -> Result<(), WriteDataError> {
        let mut buf = Vec::with_capacity(4 * NAME_CHARS);
        let mut n = 0;
        for c in self.0.chars().take(NAME_CHARS) {
            buf.extend_from_slice(&(c as u32).to_le_bytes());
            n += 1;
        }
        buf.resize(buf.len() + 4 * (NAME_CHARS - n), 0);
        writer.write_all(&buf).map_err(WriteDataError::from)
    }

    fn write_slice<W: std::io::Write>(slice: &[Self], mut writer: W) -> Result<(), WriteDataError> {
        for s in slice {
            s.write(&mut writer)?;
        }
        Ok(())
    }
}

/// Body poses of a sequence of frames.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyPoses {
    pub body: Array3<f32>,
    pub body_uv: Array3<f32>,
    pub body_uncertainty: Array2<f32>,
    pub body_hm: Array2<f32>,
    pub frames: Vec<String>,
}

/// Why a pose file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct PoseFileError {
    pub path: PathBuf,
    pub message: String,
}

impl BodyPoses {
    /// Writes the npz atomically (a temporary file renamed into place).
    pub fn write(&self, path: &Path) -> Result<(), PoseFileError> {
        let err = |m: String| PoseFileError {
            path: path.to_path_buf(),
            message: m,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
        }
        let tmp = path.with_extension("npz.tmp");
        let file = std::fs::File::create(&tmp).map_err(|e| err(e.to_string()))?;
        let mut npz = ndarray_npy::NpzWriter::new_compressed(file);
        let e = |x: ndarray_npy::WriteNpzError| err(x.to_string());
        npz.add_array("body", &self.body).map_err(e)?;
        npz.add_array("body_uv", &self.body_uv).map_err(e)?;
        npz.add_array("body_uncertainty", &self.body_uncertainty)
            .map_err(e)?;
        npz.add_array("body_hm", &self.body_hm).map_err(e)?;
        let names: Array1<NpyName> = self.frames.iter().cloned().map(NpyName).collect();
        npz.add_array("frames", &names).map_err(e)?;
        npz.finish().map_err(e)?;
        std::fs::rename(&tmp, path).map_err(|x| err(x.to_string()))
    }
}
