//! `egomocap train`: one subcommand per network.

use std::path::PathBuf;

use clap::Subcommand;

use super::{
    CalibrateDetectorArgs, TrainBodyArgs, TrainHandDetectorArgs, TrainHandPoseArgs, TrainPriorArgs,
};

#[derive(Debug, Subcommand)]
pub enum TrainCommand {
    /// The single-frame body network (FisheyeViT + pixel-aligned 3D heatmap).
    Body(TrainBodyArgs),
    /// The whole-body motion diffusion prior (EDGE-style denoiser).
    Prior(TrainPriorArgs),
    /// The 3D hand-pose network on undistorted hand crops (data: `egomocap synth --hand-crops`).
    HandPose(TrainHandPoseArgs),
    /// The hand detector: 2D keypoints of both hands and their in-view flags from the 256²
    /// fisheye input.
    HandDetector(TrainHandDetectorArgs),
    /// Fits the hand detector's in-view calibration (a logistic map of each hand's in-view
    /// logit, Platt scaling) on frames it was not trained on, and writes the detector's
    /// configuration with it; put that beside the weights as config.json.
    CalibrateDetector(CalibrateDetectorArgs),
    /// Writes a run's latest checkpoint as safetensors weights (a run stopped early); for a
    /// prior run, `--out` is a model folder (prior.json + model.safetensors).
    Export {
        /// The run folder.
        run: PathBuf,
        #[arg(long, value_name = "W.safetensors")]
        out: PathBuf,
    },
    /// Averages weights element-wise (safetensors of one network, e.g. checkpoints a run kept
    /// with `--keep-checkpoints`): stochastic weight averaging of a run's last steps.
    Average {
        /// The weights files (two or more, same tensor names and shapes, float32).
        #[arg(required = true, num_args = 2..)]
        weights: Vec<PathBuf>,
        #[arg(long, value_name = "W.safetensors")]
        out: PathBuf,
    },
    /// Draws the loss curve of any run (body, hand-pose, hand-detector, prior), or of a model
    /// trained in stages: each run's log continues the previous one's steps (a run started
    /// with `--init` from the one before).
    Curve {
        /// The run folders, in training order (with --compare: the runs to compare).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        #[arg(long, value_name = "loss.png")]
        out: PathBuf,
        /// Draw each run as its own curve, for an ablation: the running mean of its training
        /// loss as a line and its validation values as dots, one colour per run, named by
        /// its folder; the runs must be of one network. A run trained in stages is given as
        /// `NAME=STAGE,STAGE,…` (each a run folder or a log file such as a model card's
        /// `logs/stage3.jsonl`): one curve, its stages' steps following one another.
        #[arg(long)]
        compare: bool,
    },
}
