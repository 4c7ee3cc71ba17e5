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
    /// TOML map from the body-15 joints to this skeleton's joint names, for a naming
    /// egomocap does not recognise (docs/mocap-formats.md).
    #[arg(long, value_name = "FILE.toml")]
    pub joint_map: Option<PathBuf>,
}

/// `mocap corpus`: all of a user's motion files as one corpus.
#[derive(Debug, Subcommand)]
pub enum CorpusCommand {
    /// Reads every motion file (*.bvh, *.fbx, *.amc, DeepMimic humanoid3d_*.txt) under the
    /// folders, checks it, resamples it to 30 frames/s, collapses copies of one take and splits
    /// the clips into train / validation / test by subject (docs/motion-corpus.md).
    Build {
        /// Folders searched recursively (e.g. ../shared/data/mocap).
        #[arg(long, required = true, num_args = 1..)]
        from: Vec<PathBuf>,
        /// The corpus folder written (manifest.json, tracks.npz).
        #[arg(long, value_name = "CORPUS")]
        out: PathBuf,
        /// Seed of the subject split.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Share of the minutes for the test split.
        #[arg(long, default_value_t = 0.12)]
        test_share: f64,
        /// Share of the minutes for the validation split.
        #[arg(long, default_value_t = 0.1)]
        validation_share: f64,
        /// Subjects that go to the test split whatever the draw (e.g. CMU-07).
        #[arg(long, value_delimiter = ',')]
        test_subjects: Vec<String>,
        /// Subjects that go to the validation split whatever the draw.
        #[arg(long, value_delimiter = ',')]
        validation_subjects: Vec<String>,
        /// TOML joint map for skeletons egomocap does not recognise.
        #[arg(long, value_name = "FILE.toml")]
        joint_map: Option<PathBuf>,
    },
    /// Prints minutes per source, kind of motion, naming family and split, and draws the
    /// pose-space coverage (the poses' two principal components, coloured by split).
    Stats {
        /// The corpus folder.
        corpus: PathBuf,
        /// Picture of the pose-space coverage.
        #[arg(long, value_name = "MAP.png")]
        plot: Option<PathBuf>,
        /// Print JSON instead of tables.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Subcommand)]
pub enum MocapCommand {
    /// Builds or describes a motion corpus.
    Corpus {
        #[command(subcommand)]
        cmd: CorpusCommand,
    },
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
