//! `egomocap mocap`: motion-capture files.

use std::path::PathBuf;

use clap::{Args, Subcommand};

/// Which motion file and how to read it.
#[derive(Debug, Clone, Args)]
pub struct MotionArgs {
    /// A .bvh, .amc (its .asf beside it or --asf) or DeepMimic .txt clip (--character or beside it).
    pub file: PathBuf,
    /// The ASF skeleton of an AMC file.
    #[arg(long, value_name = "FILE.asf")]
    pub asf: Option<PathBuf>,
    /// The DeepMimic character file of a clip.
    #[arg(long, value_name = "char.txt")]
    pub character: Option<PathBuf>,
    /// Metres per BVH unit (default: guessed from the skeleton's height).
    #[arg(long)]
    pub bvh_scale: Option<f64>,
}

#[derive(Debug, Subcommand)]
pub enum MocapCommand {
    /// Prints a motion's format, skeleton, frames, frame rate and recognised body profile as JSON.
    Info {
        #[command(flatten)]
        motion: MotionArgs,
    },
    /// Retargets a motion onto a synthetic subject and draws its body-15 and hands as the
    /// head-mounted fisheye camera sees them: a contact sheet of evenly spaced frames.
    View {
        #[command(flatten)]
        motion: MotionArgs,
        /// Output PNG.
        #[arg(long, value_name = "SHEET.png")]
        out: PathBuf,
        /// Frames on the sheet.
        #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u32).range(1..=64))]
        frames: u32,
        /// Seed of the subject, camera mount and finger motion.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Ray-trace the subject in a random room instead of drawing the skeleton.
        #[arg(long)]
        render: bool,
        /// See it through this OCamCalib camera (JSON, calib_results.txt, or a file that
        /// carries one) instead of the built-in 01_12 one.
        #[arg(long, value_name = "FILE")]
        calib: Option<PathBuf>,
    },
}
