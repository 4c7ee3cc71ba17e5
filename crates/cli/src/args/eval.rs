//! `egomocap eval`: joint arrays, pose files, and the `eval body | hands | prior` subcommands.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};

use super::{EvalBenchmarkArgs, EvalBodyArgs, EvalHandsArgs, EvalPriorArgs};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct EvalArgs {
    #[command(subcommand)]
    pub what: Option<EvalCommand>,
    /// Predicted joints, .npy (F, J, 3) float32 or float64, metres.
    #[arg(long, value_name = "P.npy", required = true)]
    pub pred: Option<PathBuf>,
    /// Ground-truth joints, same shape.
    #[arg(long, value_name = "G.npy", required = true)]
    pub gt: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = SkeletonArg::Body)]
    pub skeleton: SkeletonArg,
    /// Print JSON {"mpjpe_mm", "pa_mpjpe_mm", "ba_mpjpe_mm", ...} instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SkeletonArg {
    /// 15 body joints (mo2cap2 order): MPJPE, PA-MPJPE, BA-MPJPE.
    Body,
    /// 21 hand joints (MANO order): wrist-aligned MPJPE, PA-MPJPE.
    Hand,
}

#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// Runs the body network on a synthetic dataset and scores it: MPJPE, PA-MPJPE, BA-MPJPE,
    /// per-joint errors, and how well each uncertainty ranks the errors.
    Body(EvalBodyArgs),
    /// Scores every refinement method on held-out motions with simulated single-frame errors,
    /// or on the body network's predictions of a synthetic dataset (--predictions, --data).
    Prior(Box<EvalPriorArgs>),
    /// Scores the hands on a synthetic dataset (hands in view): the hand-pose network on the
    /// rendered crops, the detector (keypoint pixels, in-view accuracy), and the whole stage
    /// (detected crops, hand pose, body wrists): root-aligned, PA and absolute MPJPE per hand.
    Hands(EvalHandsArgs),
    /// Scores a pose file (what `predict` or `refine` wrote for a synthetic dataset) against
    /// the dataset's labels: body MPJPE, PA-MPJPE, BA-MPJPE and acceleration error (before
    /// and after refinement for a refined file), the hands labelled in view (root-aligned, PA,
    /// absolute) and the in-view flags.
    Poses(EvalPosesArgs),
    /// The paper's evaluation sets as they are on disk (SceneEgo body and hands, GlobalEgoMocap,
    /// EgoWholeBody's test set): runs the networks (or scores given predictions), single-frame
    /// and refined, with the paper's protocols, beside the paper's table (docs/benchmarks.md).
    Benchmark(Box<EvalBenchmarkArgs>),
}

#[derive(Debug, Args)]
pub struct EvalPosesArgs {
    /// The pose file (docs/pose-file.md), its frames named as `predict` names a dataset's.
    #[arg(long, value_name = "P.npz")]
    pub pred: PathBuf,
    /// The synthetic dataset it was predicted from.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Print JSON {"frames", "sequences", "body": {"mpjpe_mm", ...}, "body_input", "hands"}.
    #[arg(long)]
    pub json: bool,
}
