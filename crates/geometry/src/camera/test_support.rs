//! Shared helpers for tests that read the real calibration files in `../shared/data`.

use std::path::PathBuf;

use super::OcamCalib;

/// `<project root>/../shared/data/calibration/<name>`.
pub fn calibration_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/calibration")
        .join(name)
}

/// Loads a calibration from `../shared/data/calibration`, with a message saying where it was looked for.
pub fn load(name: &str) -> OcamCalib {
    let path = calibration_path(name);
    OcamCalib::from_path(&path).unwrap_or_else(|e| {
        panic!("this test needs the shared calibration data at {path:?} (see ../shared/data/DATA.md): {e}")
    })
}

/// The camera of every reference configuration.
pub fn cam_01_12() -> OcamCalib {
    load("fisheye.calibration_01_12.json")
}
