//! Command-line arguments. The subcommands and flags here are a stable interface for scripts.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use egomocap_nets::compute::{ComputeDevice, ComputeError};

mod benchmark;
mod body;
mod camera;
mod eval;
mod export;
mod hands;
mod import;
mod import_mediapipe;
mod import_official;
mod mocap;
mod prior;
mod synth;
mod train;

pub use benchmark::*;
pub use body::*;
pub use camera::*;
pub use eval::*;
pub use export::*;
pub use hands::*;
pub use import::*;
pub use import_mediapipe::*;
pub use import_official::*;
pub use mocap::*;
pub use prior::*;
pub use synth::*;
pub use train::*;

#[derive(Debug, Parser)]
#[command(
    name = "egomocap",
    version,
    about = "Egocentric whole-body motion capture from one head-mounted fisheye camera"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// Where the networks run: cpu (burn's Flex backend, the default), cuda (GPU 0), cuda:N or
    /// wgpu. The GPU ones need a build with the cargo feature of that name (README, "GPUs");
    /// the shipped models' numbers all come from the CPU.
    #[arg(long, global = true, env = "EGOMOCAP_DEVICE", default_value = "cpu", value_parser = parse_device)]
    pub device: ComputeDevice,
}

/// A count of at least 1 (`--every 0` or `--frames 0` would otherwise mean nothing, or be
/// quietly read as 1).
pub(crate) fn at_least_one(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// A `--device` this build can run on (a GPU it was built without is refused here, naming the
/// feature to build with).
fn parse_device(text: &str) -> Result<ComputeDevice, String> {
    let device: ComputeDevice = text.parse().map_err(|e: ComputeError| e.to_string())?;
    device.burn_device().map_err(|e| e.to_string())?;
    Ok(device)
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The whole pipeline on a fresh machine, shipped models only: what FisheyeViT sees of a
    /// checkered room, then a short synthetic sequence through the body network, the hands and
    /// the motion prior, with overlay pictures and the metrics against the true joints.
    Demo(DemoArgs),
    /// Calibrated cameras: projects and unprojects points (JSON on stdin and stdout), reports a
    /// calibration's field of view, and writes the camera of cropped or resized frames.
    #[command(subcommand)]
    Camera(CameraCommand),
    /// Writes FisheyeViT's tangent-plane sampling grid as a NumPy array.
    PatchGrid(PatchGridArgs),
    /// Writes the mosaic of undistorted FisheyeViT patches of a fisheye image.
    Undistort(UndistortArgs),
    /// Scores poses against the truth in millimetres: two joint arrays (MPJPE, PA-MPJPE,
    /// BA-MPJPE), or a network or the refinement on a synthetic dataset (`eval body`, `eval
    /// hands`, `eval prior`).
    Eval(EvalArgs),
    /// Generates a synthetic egocentric dataset (or previews / summarises one).
    Synth(SynthArgs),
    /// Motion-capture files: what is in them, how they look from the head-mounted camera, and all
    /// of them as one corpus (`mocap corpus build | stats`).
    #[command(subcommand)]
    Mocap(MocapCommand),
    /// Trains a network (resumes a run folder that has a checkpoint).
    #[command(subcommand)]
    Train(TrainCommand),
    /// Runs the shipped (or given) networks on frames or a synthetic dataset and writes a pose
    /// file: the body alone, or the body with both hands.
    #[command(subcommand)]
    Predict(PredictCommand),
    /// Refines a pose file over time with the motion prior (or a baseline).
    Refine(RefineArgs),
    /// Draws a pose file over the frames it was predicted from: a contact sheet of evenly
    /// spaced frames, and with --each one picture per frame (e.g. for a video).
    View(ViewArgs),
    /// Frames to refined whole-body poses in one command: `predict whole-body`, then `refine`
    /// (the poses before refinement kept beside the output), then with --sheet a contact sheet
    /// with side views (`view`). Each stage uses its defaults; run them one by one for their
    /// options.
    Capture(CaptureArgs),
    /// Converts networks trained elsewhere into egomocap's model folders (`import official`:
    /// the EgoWholeMocap checkpoints; `import mediapipe-hands`: MediaPipe's hand landmark
    /// network).
    #[command(subcommand)]
    Import(ImportCommand),
    /// Writes a pose file as BVH (a skeleton with rotations, for animation tools), CSV (a row
    /// per frame) or JSON (docs/export.md); the BVH's fit error per joint is printed.
    Export(ExportArgs),
    /// Lists the models built into this binary (what each does, its size, its card's title),
    /// or prints one model's card.
    Models(ModelsArgs),
}

#[derive(Debug, Args)]
pub struct CaptureArgs {
    /// A folder of frames (1280×1024 images from the head-mounted camera, or 256² network
    /// inputs), or a synthetic dataset.
    #[arg(long, value_name = "DIR")]
    pub input: PathBuf,
    /// The refined pose file (docs/pose-file.md); the poses before refinement are written
    /// beside it as `<name>.unrefined.npz`, and kept: a second run with the same frames,
    /// calibration and device skips the networks.
    #[arg(long, value_name = "poses.npz")]
    pub out: PathBuf,
    /// OCamCalib calibration of the camera (the EgoWholeMocap JSON or the toolbox's
    /// calib_results.txt); default: the dataset's, else the built-in 01_12 camera.
    #[arg(long, value_name = "CALIB")]
    pub calib: Option<PathBuf>,
    /// Also draw a contact sheet of the refined poses over their frames, each beside its side
    /// view.
    #[arg(long, value_name = "sheet.png")]
    pub sheet: Option<PathBuf>,
    /// Skip unreadable images (truncated or corrupt JPEG/PNG included) instead of stopping at
    /// the first: each is named and kept as a placeholder flagged 0 in `frame_valid`, which
    /// the refinement fills from the motion prior (uncertainty 1).
    #[arg(long)]
    pub skip_bad: bool,
    /// Frame rate of the frames, frames/s: recorded in both pose files, and the refinement
    /// runs at the prior's rate, resampling to it (`refine --fps`); default: a synthetic
    /// dataset's own, else the prior's rate (the shipped one: 30).
    #[arg(long)]
    pub fps: Option<f64>,
}

#[derive(Debug, Args)]
pub struct ModelsArgs {
    /// Print this model's card (MODEL_CARD.md: its training, data and validation numbers).
    #[arg(long, value_name = "MODEL", value_parser = ["body", "hand-detector", "hand-pose", "prior"])]
    pub card: Option<String>,
    /// The list as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ViewArgs {
    /// The pose file (docs/pose-file.md): what `predict` or `refine` wrote.
    #[arg(long, value_name = "poses.npz")]
    pub pred: PathBuf,
    /// The folder it was predicted from (`predict --input`): a synthetic dataset or a folder
    /// of images; each of the file's `frames` names an image below it.
    #[arg(long, value_name = "DIR")]
    pub input: PathBuf,
    /// The contact sheet to write (PNG).
    #[arg(long, value_name = "sheet.png")]
    pub out: PathBuf,
    /// Frames on the sheet, evenly spaced over the file.
    #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u64).range(1..))]
    pub tiles: u64,
    /// Also write every frame's picture into this folder, named after the frame
    /// (`seq_00003_images_000012.png`).
    #[arg(long, value_name = "DIR")]
    pub each: Option<PathBuf>,
    /// OCamCalib calibration of the camera the frames come from (the EgoWholeMocap JSON or the
    /// toolbox's calib_results.txt); default: the dataset's meta.json calibration, else the
    /// built-in 01_12 camera (as `predict`).
    #[arg(long, value_name = "CALIB")]
    pub calib: Option<PathBuf>,
    /// Also draw the true skeletons (green) when --input is a synthetic dataset.
    #[arg(long)]
    pub truth: bool,
    /// Beside each frame, the skeletons seen from the side (upright, the wearer's forward to
    /// the right, a half-metre grid around the camera): how far along its ray each joint is,
    /// which the overlay on the image cannot show.
    #[arg(long)]
    pub side: bool,
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Folder for the demo's pictures.
    #[arg(long, default_value = "demo_out")]
    pub out: PathBuf,
    #[command(flatten)]
    pub calib: CalibArgs,
    /// Rays per pixel along each axis when rendering (anti-aliasing).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub samples: u32,
}

#[cfg(test)]
mod tests {
    use super::at_least_one;

    #[test]
    fn counts_start_at_one() {
        assert_eq!(at_least_one("1"), Ok(1));
        assert_eq!(at_least_one("12"), Ok(12));
        assert_eq!(at_least_one("0"), Err("must be at least 1".into()));
        assert!(at_least_one("-3").is_err());
        assert!(at_least_one("two").is_err());
    }
}
