//! Which camera the frames of an input folder come from: a calibration file when one is
//! given, else the one a synthetic dataset's `meta.json` carries or names, else the body
//! network's training camera (the built-in 01_12 camera for the shipped one). The networks
//! unproject through the OCamCalib model they were trained with, so that is the model asked
//! for.

use std::path::Path;

use egomocap_geometry::{load_camera, AnyCamera, OcamCalib};
use egomocap_nets::predict::BodyModel;

use crate::error::{bad_input, PipelineError};

/// An OCamCalib calibration file (EgoWholeMocap JSON or the toolbox's `calib_results.txt`);
/// a Kannala–Brandt one is refused, as the networks unproject through the OCamCalib model
/// they were trained with.
pub fn load_ocam(path: &Path) -> Result<OcamCalib, PipelineError> {
    match load_camera(path).map_err(|e| bad_input!("{e}"))? {
        AnyCamera::Ocam(c) => Ok(c),
        AnyCamera::KannalaBrandt(_) => Err(bad_input!(
            "{}: a Kannala–Brandt calibration; the networks unproject through the OCamCalib \
             model they were trained with — pass an OCamCalib file",
            path.display()
        )),
    }
}

/// The camera the frames of `input` come from, and how it was chosen (for messages): `calib`,
/// else the camera a synthetic dataset's `meta.json` carries (`settings.camera`) or names
/// (`calibration`), else the built-in 01_12 camera.
pub fn frames_camera(
    calib: Option<&Path>,
    input: &Path,
) -> Result<(OcamCalib, String), PipelineError> {
    frames_camera_or(calib, input, None)
}

/// [`frames_camera`], with `model`'s training camera ([`BodyModel::camera`] before
/// [`BodyModel::with_camera`]) instead of the built-in one where neither `calib` nor the
/// frames' `meta.json` says.
pub fn frames_camera_for(
    calib: Option<&Path>,
    input: &Path,
    model: &BodyModel,
) -> Result<(OcamCalib, String), PipelineError> {
    let own = model.camera();
    let fallback = (*own != OcamCalib::builtin_01_12()).then(|| {
        (
            own.clone(),
            format!(
                "\"{}\", which model {} was trained with",
                own.name(),
                model.config.name
            ),
        )
    });
    frames_camera_or(calib, input, fallback)
}

/// When the frames' camera is not the one `model` was trained with, a note saying so: it
/// runs through theirs, and scores somewhat worse than on its own lens.
pub fn other_lens_note(model: &BodyModel, frames: &OcamCalib) -> Option<String> {
    let own = model.camera();
    let named = |c: &OcamCalib| match *c == OcamCalib::builtin_01_12() {
        true => "the built-in 01_12 camera".to_string(),
        false => format!("camera \"{}\"", c.name()),
    };
    (own != frames).then(|| {
        format!(
            "model {} was trained on frames of {} and runs through {} here; expect \
             somewhat larger errors than on its own lens (docs/geometry.md, \"How far the \
             shipped networks carry to another lens\")",
            model.config.name,
            named(own),
            named(frames)
        )
    })
}

fn frames_camera_or(
    calib: Option<&Path>,
    input: &Path,
    fallback: Option<(OcamCalib, String)>,
) -> Result<(OcamCalib, String), PipelineError> {
    if let Some(path) = calib {
        return Ok((load_ocam(path)?, path.display().to_string()));
    }
    let meta = input.join("meta.json");
    if meta.exists() {
        let text = std::fs::read_to_string(&meta).map_err(|e| PipelineError::reading(&meta, e))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| bad_input!("{}: {e}", meta.display()))?;
        if let Some(camera) = value.get("settings").and_then(|s| s.get("camera")) {
            let camera: OcamCalib = serde_json::from_value(camera.clone())
                .map_err(|e| bad_input!("{}: field settings.camera: {e}", meta.display()))?;
            let name = format!("{} (from {})", camera.name(), meta.display());
            return Ok((camera, name));
        }
        match value.get("calibration").and_then(|c| c.as_str()) {
            None => {}
            Some(name) if name.ends_with("(built in)") => {}
            Some(name) => {
                let path = Path::new(name);
                let path = if path.is_absolute() {
                    path.to_path_buf()
                } else {
                    input.join(path)
                };
                if !path.exists() {
                    return Err(bad_input!(
                        "{}: field calibration names \"{name}\", which is not at {}; pass --calib",
                        meta.display(),
                        path.display()
                    ));
                }
                return Ok((
                    load_ocam(&path)?,
                    format!("{} (from {})", path.display(), meta.display()),
                ));
            }
        }
    }
    Ok(fallback.unwrap_or_else(|| {
        (
            OcamCalib::builtin_01_12(),
            "built-in fisheye.calibration_01_12.json".into(),
        )
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dataset_names_its_camera_and_a_missing_one_is_refused_naming_the_field() {
        let dir = tempfile::tempdir().unwrap();
        // No meta.json: the built-in camera.
        let (cam, name) = frames_camera(None, dir.path()).unwrap();
        assert_eq!(cam, OcamCalib::builtin_01_12());
        assert!(name.contains("built-in"), "{name}");
        // A built-in name is the built-in camera too.
        let meta = dir.path().join("meta.json");
        std::fs::write(&meta, r#"{"calibration": "01_12 (built in)"}"#).unwrap();
        assert_eq!(frames_camera(None, dir.path()).unwrap().0, cam);
        std::fs::write(&meta, r#"{"calibration": "elsewhere.json"}"#).unwrap();
        let e = frames_camera(None, dir.path()).unwrap_err();
        assert!(e.is_bad_input(), "{e}");
        assert!(
            e.to_string()
                .contains("field calibration names \"elsewhere.json\""),
            "{e}"
        );
        std::fs::write(&meta, r#"{"settings": {"camera": 3}}"#).unwrap();
        let e = frames_camera(None, dir.path()).unwrap_err();
        assert!(e.to_string().contains("field settings.camera"), "{e}");
    }
}
