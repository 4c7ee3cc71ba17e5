//! Every parameter of an [`OcamCalib`] camera as one serde value, for files that carry a camera
//! inside them (a synthetic dataset's `meta.json`, a trained network's `config.json`).
//!
//! Neither calibration format serves there: the EgoWholeMocap JSON has no field for the affine
//! stretch (its `c, d, e` are read past, as the original does), and the toolbox's
//! `calib_results.txt` has none for the calibrated radius. The record keeps both, and numbers
//! are written so that reading them back gives the same camera exactly.

use serde::{Deserialize, Serialize};

use super::{CalibrationError, FisheyeCamera, OcamCalib};
use crate::Pixel;

/// The serde form of an [`OcamCalib`] (module docs). Field names say their units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OcamRecord {
    /// The calibration's name.
    pub name: String,
    /// Image `[width, height]`, pixels.
    pub size_px: [u32; 2],
    /// Principal point `[cx, cy]`, pixels.
    pub principal_point_px: [f64; 2],
    /// Image→ray polynomial, ascending powers of ρ (`polynomialC2W`, the toolbox's `ss`).
    pub polynomial_c2w: Vec<f64>,
    /// Ray→image polynomial, ascending powers of θ (`polynomialW2C`, the toolbox's `invpol`).
    pub polynomial_w2c: Vec<f64>,
    /// Radius from the principal point inside which the calibration is trusted, pixels.
    pub calibrated_radius_px: f64,
    /// OCamCalib's affine stretch `[c, d, e]` in this crate's (column, row) order
    /// ([`OcamCalib::with_stretch`]); `[1, 0, 0]` = none.
    pub affine_cde: [f64; 3],
}

impl From<&OcamCalib> for OcamRecord {
    fn from(camera: &OcamCalib) -> Self {
        let c = camera.principal_point();
        let (w, h) = camera.image_size();
        OcamRecord {
            name: camera.name().to_string(),
            size_px: [w, h],
            principal_point_px: [c.x, c.y],
            polynomial_c2w: camera.c2w().to_vec(),
            polynomial_w2c: camera.w2c().to_vec(),
            calibrated_radius_px: camera.valid_radius(),
            affine_cde: camera.stretch(),
        }
    }
}

impl From<OcamCalib> for OcamRecord {
    fn from(camera: OcamCalib) -> Self {
        OcamRecord::from(&camera)
    }
}

impl TryFrom<OcamRecord> for OcamCalib {
    type Error = CalibrationError;

    /// The camera of a record, checked as a calibration file is (errors name the field).
    fn try_from(r: OcamRecord) -> Result<Self, CalibrationError> {
        if r.size_px[0] == 0 || r.size_px[1] == 0 {
            return Err(CalibrationError::field(
                "size_px",
                "width and height must be positive",
            ));
        }
        OcamCalib::new(
            r.name,
            (r.size_px[0], r.size_px[1]),
            Pixel::new(r.principal_point_px[0], r.principal_point_px[1]),
            r.polynomial_c2w,
            r.polynomial_w2c,
            Some(r.calibrated_radius_px),
        )
        .and_then(|c| c.with_stretch(r.affine_cde))
        .map_err(record_field)
    }
}

/// The error with the record's name for the field that [`OcamCalib::new`] names as the JSON
/// calibration file does.
fn record_field(e: CalibrationError) -> CalibrationError {
    const NAMES: [(&str, &str); 5] = [
        ("polynomialC2W", "polynomial_c2w"),
        ("polynomialW2C", "polynomial_w2c"),
        ("imageCircleRadius", "calibrated_radius_px"),
        ("intrinsic", "principal_point_px"),
        ("affine", "affine_cde"),
    ];
    match e {
        CalibrationError::Field { field, message, .. } => {
            let field = NAMES
                .iter()
                .find_map(|(file, record)| {
                    field
                        .strip_prefix(file)
                        .map(|rest| format!("{record}{rest}"))
                })
                .unwrap_or(field);
            CalibrationError::field(field, message)
        }
        other => other,
    }
}

impl Serialize for OcamCalib {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        OcamRecord::from(self).serialize(s)
    }
}

impl<'de> Deserialize<'de> for OcamCalib {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let record = OcamRecord::deserialize(d)?;
        OcamCalib::try_from(record).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::test_support::cam_01_12;
    use crate::{ImageTransform, Point3};

    fn round_trip(camera: &OcamCalib) -> OcamCalib {
        let text = serde_json::to_string_pretty(camera).unwrap();
        serde_json::from_str(&text).unwrap()
    }

    #[test]
    fn a_camera_survives_json_exactly() {
        let shared = cam_01_12();
        assert_eq!(round_trip(&shared), shared);
        let stretched = OcamCalib::builtin_01_12()
            .with_stretch([1.0012, -0.0007, 0.0004])
            .unwrap();
        assert_eq!(round_trip(&stretched), stretched);
        // A derived camera: polynomials scaled by a factor with no short decimal form.
        let small = shared
            .transformed(&ImageTransform::crop((128, 0), (1024, 1024)).then_resize((333, 333)))
            .unwrap();
        let back = round_trip(&small);
        assert_eq!(back, small);
        let p = Point3::new(0.21, 0.35, 0.4);
        assert_eq!(back.project(p).unwrap(), small.project(p).unwrap());
    }

    #[test]
    fn the_record_says_what_the_file_says() {
        let v = serde_json::to_value(cam_01_12()).unwrap();
        assert_eq!(v["size_px"], serde_json::json!([1280, 1024]));
        assert_eq!(
            v["principal_point_px"],
            serde_json::json!([614.668874, 527.479001])
        );
        assert_eq!(v["polynomial_c2w"][0], -291.630265369031);
        assert_eq!(v["polynomial_w2c"][14], 0.203421);
        assert_eq!(v["calibrated_radius_px"], 512.0);
        assert_eq!(v["affine_cde"], serde_json::json!([1.0, 0.0, 0.0]));
    }

    #[test]
    fn a_bad_record_is_refused_naming_the_field() {
        let mut v = serde_json::to_value(OcamCalib::builtin_01_12()).unwrap();
        v["affine_cde"] = serde_json::json!([0.0, 1.0, 1.0]);
        let e = serde_json::from_value::<OcamCalib>(v.clone())
            .unwrap_err()
            .to_string();
        assert!(e.contains("affine_cde") && e.contains("mirror"), "{e}");
        v["affine_cde"] = serde_json::json!([1.0, 0.0, 0.0]);
        v["calibrated_radius_px"] = serde_json::json!(-3.0);
        let e = serde_json::from_value::<OcamCalib>(v.clone())
            .unwrap_err()
            .to_string();
        assert!(e.contains("calibrated_radius_px"), "{e}");
        v["calibrated_radius_px"] = serde_json::json!(512.0);
        v["polynomial_c2w"][0] = serde_json::json!(5.0);
        let e = serde_json::from_value::<OcamCalib>(v.clone())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("polynomial_c2w") && e.contains("negative"),
            "{e}"
        );
        v["polynomial_c2w"][0] = serde_json::json!(-291.6);
        v["size_px"] = serde_json::json!([0, 1024]);
        let e = serde_json::from_value::<OcamCalib>(v.clone())
            .unwrap_err()
            .to_string();
        assert!(e.contains("size_px"), "{e}");
        v["size_px"] = serde_json::json!([1280, 1024]);
        v["lens"] = serde_json::json!("extra");
        let e = serde_json::from_value::<OcamCalib>(v)
            .unwrap_err()
            .to_string();
        assert!(e.contains("lens"), "{e}");
    }

    #[test]
    fn a_record_or_a_file_that_carries_one_is_a_calibration() {
        use crate::camera::AnyCamera;
        let lens = OcamCalib::builtin_01_12()
            .with_stretch([1.002, 0.001, -0.0004])
            .unwrap();
        let record = serde_json::to_value(&lens).unwrap();
        let meta = serde_json::json!({
            "format_version": 1,
            "calibration": "x (in settings.camera)",
            "settings": { "sequences": 2, "camera": record },
        });
        let config = serde_json::json!({ "name": "small", "input": {}, "camera": record });
        for v in [&record, &meta, &config] {
            match AnyCamera::from_json_str(&v.to_string()).unwrap() {
                AnyCamera::Ocam(c) => assert_eq!(c, lens),
                other => panic!("{other:?}"),
            }
        }
        // A dataset of the built-in camera carries none, and says so.
        let plain = serde_json::json!({ "format_version": 1, "settings": { "sequences": 2 } });
        let e = AnyCamera::from_json_str(&plain.to_string())
            .unwrap_err()
            .to_string();
        assert!(e.contains("carries no camera"), "{e}");
        let mut bad = config;
        bad["camera"]["affine_cde"] = serde_json::json!([1.0, 2.0]);
        let e = AnyCamera::from_json_str(&bad.to_string())
            .unwrap_err()
            .to_string();
        assert!(e.contains("affine_cde"), "{e}");
    }
}
