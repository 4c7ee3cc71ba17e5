//! `egomocap camera project|unproject|info|export`: the camera model as a JSON filter, and
//! written out as the OCamCalib toolbox's file.

use std::io::Read;

use anyhow::{Context, Result};
use egomocap_geometry::{AnyCamera, FisheyeCamera, Pixel, Point3};
use serde_json::json;

use crate::args::CameraCommand;
use crate::bad_input;
use crate::io::{self, Camera};

pub fn run(cmd: CameraCommand) -> Result<()> {
    match cmd {
        CameraCommand::Project { calib, checked } => {
            let cam = io::camera(&calib)?;
            let points: Vec<[f64; 3]> = read_stdin("[[x, y, z], ...]")?;
            let out = project_all(&cam, &points, checked)?;
            print_json(&out)
        }
        CameraCommand::Unproject { calib, checked } => {
            let cam = io::camera(&calib)?;
            let pixels: Vec<[f64; 3]> = read_stdin("[[u, v, d], ...]")?;
            let out = unproject_all(&cam, &pixels, checked)?;
            print_json(&out)
        }
        CameraCommand::Info { calib } => {
            let cam = io::camera(&calib)?;
            print_json(&info(&cam))
        }
        CameraCommand::Export { calib, out } => {
            let cam = io::camera(&calib)?;
            let text = export(&cam)?;
            io::write_atomic(&out, |tmp| Ok(std::fs::write(tmp, &text)?))?;
            let (w, h) = cam.image_size();
            println!("wrote {} ({w}×{h} OCamCalib camera)", out.display());
            Ok(())
        }
    }
}

/// The camera as a calib_results.txt: the calibrated OCamCalib model, turned into the derived
/// image's own model when there is a crop or resize.
fn export(cam: &Camera) -> Result<String> {
    let AnyCamera::Ocam(ocam) = &cam.camera else {
        return Err(bad_input!(
            "--calib: a Kannala–Brandt calibration cannot be written as an OCamCalib \
             calib_results.txt"
        ));
    };
    let model = ocam
        .transformed(&cam.transform)
        .map_err(|e| bad_input!("{e}"))?;
    Ok(model.to_ocam_txt())
}

fn read_stdin<T: serde::de::DeserializeOwned>(shape: &str) -> Result<T> {
    let mut text = String::new();
    std::io::stdin()
        .read_to_string(&mut text)
        .context("reading stdin")?;
    serde_json::from_str(&text).map_err(|e| bad_input!("stdin: expected a JSON array {shape}: {e}"))
}

fn print_json<T: serde::Serialize>(value: &T) -> Result<()> {
    println!("{}", serde_json::to_string(value)?);
    Ok(())
}

/// Projects every point; the first failure names its index.
pub fn project_all(cam: &Camera, points: &[[f64; 3]], checked: bool) -> Result<Vec<[f64; 2]>> {
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let point = Point3::from(*p);
            let px = if checked {
                cam.project_checked(point)
            } else {
                cam.project(point)
            };
            px.map(|px| [px.x, px.y])
                .map_err(|e| bad_input!("point {i} {p:?}: {e}"))
        })
        .collect()
}

/// Unprojects every `(u, v, distance)`; the first failure names its index.
pub fn unproject_all(cam: &Camera, pixels: &[[f64; 3]], checked: bool) -> Result<Vec<[f64; 3]>> {
    pixels
        .iter()
        .enumerate()
        .map(|(i, &[u, v, d])| {
            let px = Pixel::new(u, v);
            let p = if checked {
                cam.unproject_checked(px, d)
            } else {
                cam.unproject(px, d)
            };
            p.map(|p| [p.x, p.y, p.z])
                .map_err(|e| bad_input!("pixel {i} [{u}, {v}, {d}]: {e}"))
        })
        .collect()
}

fn info(cam: &Camera) -> serde_json::Value {
    let model = match &cam.camera {
        AnyCamera::Ocam(_) => "ocamcalib",
        AnyCamera::KannalaBrandt(_) => "kannala-brandt",
    };
    let (w, h) = cam.image_size();
    let c = cam.principal_point();
    let mut v = json!({
        "model": model,
        "name": cam.camera.name(),
        "image_size": [w, h],
        "principal_point": [c.x, c.y],
        "max_angle_deg": cam.max_angle().to_degrees(),
        "field_of_view_deg": 2.0 * cam.max_angle().to_degrees(),
    });
    if let AnyCamera::Ocam(o) = &cam.camera {
        v["calibrated_radius_px"] = json!(o.valid_radius());
        // OCamCalib's (c, d, e); (1, 0, 0) for the EgoWholeMocap JSON, whose stretch is
        // ignored as in the original.
        v["affine_cde"] = json!(o.stretch());
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::args::CalibArgs;

    fn builtin() -> Camera {
        io::camera(&CalibArgs {
            calib: None,
            crop: None,
            resize: None,
        })
        .unwrap()
    }

    #[test]
    fn filters_reproduce_reference_values() {
        let cam = builtin();
        let px = project_all(&cam, &[[0.2, 0.3, 1.0]], false).unwrap();
        assert!((px[0][0] - 670.836977).abs() < 1e-4 && (px[0][1] - 611.731155).abs() < 1e-4);
        let p = unproject_all(&cam, &[[300.0, 800.0, 0.5]], false).unwrap();
        assert!((p[0][0] + 0.376936).abs() < 1e-6 && (p[0][2] - 0.036751).abs() < 1e-6);
    }

    #[test]
    fn failures_name_the_point() {
        let cam = builtin();
        let err = project_all(&cam, &[[0.2, 0.3, 1.0], [0.0, 0.0, 0.0]], false).unwrap_err();
        assert!(err.to_string().starts_with("point 1"), "{err}");
        let err = project_all(&cam, &[[0.0, 1.0, -1.0]], true).unwrap_err();
        assert!(err.to_string().contains("field of view"), "{err}");
        let err = unproject_all(&cam, &[[1.0, 2.0, -3.0]], false).unwrap_err();
        assert!(err.to_string().contains("negative"), "{err}");
        assert!(crate::error::is_bad_input(&err));
    }

    #[test]
    fn export_writes_the_derived_images_camera() {
        let half = io::camera(&CalibArgs {
            calib: None,
            crop: None,
            resize: Some([640, 512]),
        })
        .unwrap();
        let text = export(&half).unwrap();
        let model = egomocap_geometry::OcamCalib::from_ocam_txt_str(&text, "half").unwrap();
        assert_eq!(model.image_size(), (640, 512));
        // §1.4's projection of (0.2, 0.3, 1) at 1280×1024, (670.836977, 611.731155), with pixel
        // centres halved: (p + 0.5)/2 − 0.5.
        let px = model.project(Point3::new(0.2, 0.3, 1.0)).unwrap();
        assert!(
            (px - Pixel::new(335.1684885, 305.6155775)).abs().max() < 1e-4,
            "{px:?}"
        );
    }

    #[test]
    fn export_refuses_a_kannala_brandt_camera() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("kb.json");
        std::fs::write(
            &path,
            r#"{"model": "kannala-brandt", "size": [1280, 1024], "fx": 310.5, "fy": 310.2,
                "cx": 640.1, "cy": 511.7, "k": [0.02, -0.01, 0.003, -0.0004]}"#,
        )
        .unwrap();
        let cam = io::camera(&CalibArgs {
            calib: Some(path),
            crop: None,
            resize: None,
        })
        .unwrap();
        let e = export(&cam).unwrap_err();
        assert!(e.to_string().contains("Kannala–Brandt"), "{e}");
        assert!(crate::error::is_bad_input(&e));
    }
}
