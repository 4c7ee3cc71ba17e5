//! The whole-body pipeline as `egomocap predict whole-body` runs it: the shipped body network,
//! then the shipped hands stage (detector, undistorted crops, hand pose) at the body's wrists,
//! with the command line's defaults. Kept in this one module, apart from the rest of the
//! bindings, so that it can be rewired to egomocap-pipeline's `Pipeline` once the domain logic
//! of the command line moves there (issue 49, item 1); until then it repeats the few calls of
//! crates/cli/src/commands/body.rs (`whole_body_poses`, `add_hands`).

use std::path::PathBuf;

use egomocap_geometry::OcamCalib;
use egomocap_nets::data::{network_frame, read_rgb, NetworkFrame};
use egomocap_nets::hands::model::{HandDetectorModel, HandPoseModel};
use egomocap_nets::posefile::Poses;
use egomocap_nets::predict::{to_poses, BodyModel};
use egomocap_pipeline::hands::{HandPrediction, HandStage, DEFAULT_HAND_RECROP, WRISTS};
use ndarray::{Array1, Array2, Array3};
use pyo3::prelude::*;

use crate::arrays::rgb_images;
use crate::camera::camera_arg;
use crate::error;
use crate::models::{frame_names, network_frames};
use crate::poses::PyPoses;

/// The loaded networks, for frames of one camera.
struct Stages {
    body: BodyModel,
    hands: Option<HandStage>,
}

impl Stages {
    /// The shipped networks for frames of `camera` (default: the body network's own lens),
    /// with the hands stage set as the command line sets it by default (a second pass on
    /// recropped hands, crops cut from the 256² input).
    fn shipped(camera: Option<OcamCalib>, hands: bool) -> Result<Self, String> {
        let body = BodyModel::shipped().map_err(|e| e.to_string())?;
        let camera = camera.unwrap_or_else(|| body.camera().clone());
        let body = body.with_camera(&camera).map_err(|e| e.to_string())?;
        let hands = match hands {
            false => None,
            true => Some(
                HandStage::new(
                    HandDetectorModel::shipped().map_err(|e| e.to_string())?,
                    HandPoseModel::shipped().map_err(|e| e.to_string())?,
                )
                .with_recrop(Some(DEFAULT_HAND_RECROP))?
                .with_crops_from_input(true)
                .with_camera(camera)?,
            ),
        };
        Ok(Stages { body, hands })
    }

    /// One batch: the body, then the hands at its wrists.
    fn run(&self, frames: Vec<NetworkFrame>, names: Vec<String>) -> Result<Poses, String> {
        let calibrated: Option<Vec<image::RgbImage>> =
            frames.iter().map(|f| f.calibrated.clone()).collect();
        let inputs: Vec<image::RgbImage> = frames.into_iter().map(|f| f.input).collect();
        let body = self.body.predict_images(&inputs);
        let mut poses = to_poses(&body, names);
        if let Some(stage) = &self.hands {
            let wrists: Vec<_> = body.iter().map(|p| WRISTS.map(|w| p.joints[w])).collect();
            let source = stage.crop_source(calibrated.as_deref());
            let hands = stage
                .run(&inputs, source, &wrists)
                .map_err(|e| e.to_string())?;
            add_hands(&mut poses, &hands);
        }
        Ok(poses)
    }
}

/// The hands stage's results as the pose file's hand arrays.
fn add_hands(poses: &mut Poses, hands: &[[HandPrediction; 2]]) {
    type HandArrays = (
        Option<Array3<f32>>,
        Option<Array2<f32>>,
        Option<Array1<f32>>,
        Option<Array3<f32>>,
    );
    let f = hands.len();
    // Joints, uncertainties, in-view probabilities and 2D keypoints of one side.
    let side = |s: usize| -> HandArrays {
        let h = |i: usize| &hands[i][s];
        (
            Some(Array3::from_shape_fn((f, 21, 3), |(i, j, c)| {
                h(i).joints[j][c] as f32
            })),
            Some(Array2::from_shape_fn((f, 21), |(i, j)| h(i).uncertainty[j])),
            Some(Array1::from_shape_fn(f, |i| h(i).in_view)),
            Some(Array3::from_shape_fn((f, 21, 2), |(i, j, c)| {
                h(i).keypoints[j][c] as f32
            })),
        )
    };
    (
        poses.left_hand,
        poses.left_hand_uncertainty,
        poses.left_hand_in_view,
        poses.left_hand_uv,
    ) = side(0);
    (
        poses.right_hand,
        poses.right_hand_uncertainty,
        poses.right_hand_in_view,
        poses.right_hand_uv,
    ) = side(1);
}

fn check_batch(batch: usize) -> PyResult<()> {
    match batch {
        0 => Err(error("batch must be at least 1")),
        _ => Ok(()),
    }
}

/// The body and both hands of each image (`images` as `BodyModel.predict` takes them), by the
/// shipped networks, for frames of `camera` (an `OcamCamera` or a calibration file; default
/// the built-in 01_12 lens). Returns `Poses` with the body arrays and, with `hands`,
/// `left_hand` / `right_hand` (N, 21, 3) metres in the camera frame attached at the body's
/// wrists, their uncertainties, in-view probabilities and 2D keypoints.
#[pyfunction]
#[pyo3(signature = (images, camera=None, names=None, batch=16, hands=true))]
pub fn predict_whole_body(
    py: Python<'_>,
    images: &Bound<'_, PyAny>,
    camera: Option<&Bound<'_, PyAny>>,
    names: Option<Vec<String>>,
    batch: usize,
    hands: bool,
) -> PyResult<PyPoses> {
    check_batch(batch)?;
    let camera = camera.map(camera_arg).transpose()?;
    let mut frames = network_frames(rgb_images(images)?)?;
    let mut names = frame_names(names, frames.len())?;
    let poses = py
        .detach(|| {
            let stages = Stages::shipped(camera, hands)?;
            let mut parts = Vec::new();
            while !frames.is_empty() {
                let n = batch.min(frames.len());
                let rest = (frames.split_off(n), names.split_off(n));
                parts.push(stages.run(frames, names)?);
                (frames, names) = rest;
            }
            concat(parts)
        })
        .map_err(error)?;
    PyPoses::checked(poses)
}

/// [`predict_whole_body`] on every JPEG and PNG of `folder`, in name order with numbers
/// compared as numbers, read `batch` at a time; frames named by their file names. An
/// unreadable image (missing, truncated, not an image) raises, naming the file.
#[pyfunction]
#[pyo3(signature = (folder, camera=None, batch=16, hands=true))]
pub fn predict_folder(
    py: Python<'_>,
    folder: PathBuf,
    camera: Option<&Bound<'_, PyAny>>,
    batch: usize,
    hands: bool,
) -> PyResult<PyPoses> {
    check_batch(batch)?;
    let camera = camera.map(camera_arg).transpose()?;
    let poses = py
        .detach(|| {
            let files =
                egomocap_pipeline::frames::image_files(&folder).map_err(|e| e.to_string())?;
            if files.is_empty() {
                return Err(format!(
                    "{}: no .jpg, .jpeg or .png files",
                    folder.display()
                ));
            }
            let stages = Stages::shipped(camera, hands)?;
            let mut parts = Vec::new();
            for chunk in files.chunks(batch) {
                let mut frames = Vec::with_capacity(chunk.len());
                let mut names = Vec::with_capacity(chunk.len());
                for path in chunk {
                    let rgb = read_rgb(path).map_err(|e| e.to_string())?;
                    frames
                        .push(network_frame(rgb).map_err(|e| format!("{}: {e}", path.display()))?);
                    names.push(
                        path.file_name()
                            .unwrap_or_default()
                            .to_string_lossy()
                            .into_owned(),
                    );
                }
                parts.push(stages.run(frames, names)?);
            }
            concat(parts)
        })
        .map_err(error)?;
    PyPoses::checked(poses)
}

/// The batches' poses one after another (no batch at all: no frames).
fn concat(parts: Vec<Poses>) -> Result<Poses, String> {
    match parts.len() {
        0 => Ok(to_poses(&[], Vec::new())),
        _ => Poses::concat(&parts),
    }
}
