//! Camera, patch-grid and undistort arguments, and the calibration flags other commands share.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};

/// Which calibration to use and how the image was derived from the calibrated one.
#[derive(Debug, Clone, Args)]
pub struct CalibArgs {
    /// Calibration file: OCamCalib JSON like ../shared/data/calibration, the OCamCalib toolbox's
    /// calib_results.txt, or {"model": "kannala-brandt", ...};
    /// default: the built-in EgoWholeMocap head-mounted camera (fisheye.calibration_01_12.json).
    #[arg(long, value_name = "FILE")]
    pub calib: Option<PathBuf>,
    /// The image was cropped from the calibrated one: X,Y,W,H in calibrated pixels.
    #[arg(long, value_name = "X,Y,W,H", value_parser = parse_u32s::<4>)]
    pub crop: Option<[u32; 4]>,
    /// The (cropped) image was resized to W,H pixels.
    #[arg(long, value_name = "W,H", value_parser = parse_u32s::<2>)]
    pub resize: Option<[u32; 2]>,
}

fn parse_u32s<const N: usize>(text: &str) -> Result<[u32; N], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!(
            "expected {N} comma-separated whole numbers, got {text:?}"
        ));
    }
    let mut out = [0u32; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse()
            .map_err(|_| format!("{p:?} is not a whole number"))?;
    }
    Ok(out)
}

#[derive(Debug, Subcommand)]
pub enum CameraCommand {
    /// stdin `[[x, y, z], ...]` (metres, camera frame) → stdout `[[u, v], ...]` (pixels).
    Project {
        #[command(flatten)]
        calib: CalibArgs,
        /// Refuse points outside the calibrated field of view instead of extrapolating the lens.
        #[arg(long)]
        checked: bool,
    },
    /// stdin `[[u, v, d], ...]` (pixels, distance to the optical centre in metres) → stdout `[[x, y, z], ...]`.
    Unproject {
        #[command(flatten)]
        calib: CalibArgs,
        /// Refuse pixels outside the calibrated field of view instead of extrapolating the lens.
        #[arg(long)]
        checked: bool,
    },
    /// Prints the camera's model, image size, principal point and field of view as JSON.
    Info {
        #[command(flatten)]
        calib: CalibArgs,
    },
    /// Writes an OCamCalib camera — with --crop / --resize, the camera of the derived image —
    /// as the OCamCalib toolbox's calib_results.txt, e.g. a 2560×2048 calibration reduced to the
    /// 1280×1024 the networks take (`--resize 1280,1024`); frames are then cropped the same way
    /// (5:4 frames of any size need no resizing: `predict` reduces them).
    Export {
        #[command(flatten)]
        calib: CalibArgs,
        /// The calib_results.txt to write.
        #[arg(long, value_name = "calib_results.txt")]
        out: std::path::PathBuf,
    },
}

#[derive(Debug, Clone, Args)]
pub struct GridArgs {
    /// N: patches per side.
    #[arg(long, default_value_t = 16)]
    pub patches: usize,
    /// M: samples per patch side.
    #[arg(long, default_value_t = 16)]
    pub patch_size: usize,
    /// l: half-extent of a patch on the unit sphere's tangent plane (0.2 ⇒ ±11.3°).
    #[arg(long, default_value_t = 0.2)]
    pub half_extent: f64,
}

#[derive(Debug, Args)]
pub struct PatchGridArgs {
    #[command(flatten)]
    pub calib: CalibArgs,
    #[command(flatten)]
    pub grid: GridArgs,
    /// Output .npy: float64 (N·N, M, M, 2) of (u, v) full-resolution pixels; patch n = j·N + i.
    #[arg(long, value_name = "G.npy")]
    pub out: PathBuf,
    /// Also write each patch's tangent frame: float64 (N·N, 3, 3), columns right, down, ray
    /// (camera frame), i.e. the rotation from patch to camera coordinates.
    #[arg(long, value_name = "F.npy")]
    pub frames: Option<PathBuf>,
    /// Write the reference's normalised values g = (p − image centre)/(side/2) instead of pixels
    /// (what EgoWholeMocap checkpoints store as `patches_2d`).
    #[arg(long)]
    pub normalised: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PatchSource {
    /// Sample the 256×256 network input exactly as the reference does (what the network sees).
    Network,
    /// Sample the full-resolution masked image (sharper, for inspection).
    Full,
}

#[derive(Debug, Args)]
pub struct UndistortArgs {
    #[command(flatten)]
    pub calib: CalibArgs,
    #[command(flatten)]
    pub grid: GridArgs,
    /// Fisheye image (PNG or JPEG) with the calibration's aspect ratio.
    #[arg(long, value_name = "IMG")]
    pub image: PathBuf,
    /// Output PNG: the N×N mosaic of undistorted M×M patches.
    #[arg(long, value_name = "OUT.png")]
    pub out: PathBuf,
    /// Also write the fisheye image with the patch grid drawn on it; without a path, next to
    /// --out as `<name>_overlay.png`.
    #[arg(long, value_name = "OVERLAY.png")]
    pub overlay: Option<Option<PathBuf>>,
    /// Which image the patches are sampled from.
    #[arg(long, value_enum, default_value_t = PatchSource::Network)]
    pub source: PatchSource,
    /// Enlarge the mosaic by this integer factor (nearest neighbour) so patches are visible.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=16))]
    pub zoom: u32,
}
