//! `egomocap eval benchmark`: the paper's evaluation sets as researchers hold them.

use std::path::PathBuf;

use clap::Args;

use super::{BodyWeightsArgs, DetectorWeightsArgs, HandWeightsArgs};

#[derive(Debug, Args)]
pub struct EvalBenchmarkArgs {
    /// The set: sceneego (SceneEgo test, body; paper Table 1), sceneego-hands (SceneEgo test,
    /// hands; Table 2), globalego (GlobalEgoMocap test; Table 1) or egowholebody-test
    /// (EgoWholeBody's synthetic test set). Layouts: docs/benchmarks.md.
    #[arg(value_name = "SET", value_parser = |s: &str| s.parse::<egomocap_data::benchmark::BenchmarkKind>())]
    pub set: egomocap_data::benchmark::BenchmarkKind,
    /// The set's folder (e.g. SceneEgo/test, holding jian1, jian2, diogo1, diogo2).
    #[arg(long, value_name = "DIR")]
    pub root: PathBuf,
    /// A JSON layout naming each sequence's files instead of the standard one
    /// ({"sequences": [{"name", "labels", "images", "sync", "frames": [start, end]}]}; relative
    /// paths under --root; docs/benchmarks.md).
    #[arg(long, value_name = "layout.json")]
    pub layout: Option<PathBuf>,
    /// Score these predictions instead of running the networks: a pose file (docs/pose-file.md;
    /// a refined one, from `egomocap refine`, gives both rows: its `body_input` single-frame,
    /// its `body` refined) or a .npy of the body (F, 15, 3), metres, camera frame, mo2cap2
    /// order; row i is the set's frame i (a pose file's frame names must be the images' paths
    /// under --root, as --write-predictions writes them).
    #[arg(long, value_name = "poses.npz|B.npy")]
    pub predictions: Option<PathBuf>,
    /// With --predictions as .npy: the hands (F, 2, 21, 3), left then right, MANO order,
    /// metres (absolute or wrist-relative).
    #[arg(long, value_name = "H.npy", requires = "predictions")]
    pub hand_predictions: Option<PathBuf>,
    /// Also refine each sequence with the motion prior and score the refined poses ("Ours-
    /// Refined"): the diffusion method with the prior's recommended settings.
    #[arg(long, conflicts_with = "predictions")]
    pub refine: bool,
    /// The prior for --refine: a run or model folder, or its model.safetensors; default: the
    /// prior shipped in the binary.
    #[arg(long, value_name = "DIR|W.safetensors", requires = "refine")]
    pub prior_weights: Option<PathBuf>,
    /// Samples averaged per window by --refine (the paper averages 5 runs).
    #[arg(long, value_name = "N", requires = "refine", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub prior_samples: Option<usize>,
    /// Seed of --refine's sampling.
    #[arg(long, default_value_t = 0, requires = "refine")]
    pub prior_seed: u64,
    /// Frame rate of the set's frames for --refine, frames/s (default: the prior's rate).
    #[arg(long, requires = "refine")]
    pub fps: Option<f64>,
    /// The calibration of the set's camera (OCamCalib); default: the body model's training
    /// camera.
    #[arg(long, value_name = "calib.json")]
    pub calib: Option<PathBuf>,
    #[command(flatten)]
    pub model: BodyWeightsArgs,
    #[command(flatten)]
    pub hands: HandWeightsArgs,
    #[command(flatten)]
    pub detector: DetectorWeightsArgs,
    /// Write the networks' predictions as a pose file (refined, with the single-frame ones as
    /// its body_input, when --refine), frames named by their image paths under --root.
    #[arg(long, value_name = "poses.npz", conflicts_with = "predictions")]
    pub write_predictions: Option<PathBuf>,
    /// Also write the report as JSON ({"benchmark", "frames", "skipped": [...],
    /// "single_frame", "refined", "paper"}; tables in mm).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}
