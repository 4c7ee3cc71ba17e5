//! The synthetic dataset on disk (format version 1; see docs/synthetic-data.md):
//!
//! ```text
//! DIR/meta.json                 format version, calibration, generator settings, seed
//! DIR/seq_00000/images/000000.jpg ...   one image per frame, sorted names
//! DIR/seq_00000/labels.npz      float32 arrays, F = frames
//! DIR/seq_00000/info.json       subject, motion source, mount
//! ```
//!
//! Sequences are written into a hidden temporary folder and renamed into place when complete,
//! so an interrupted run leaves no half-written sequence and a rerun resumes after the last
//! finished one. Each sequence's randomness comes from `(seed, sequence index)` alone, so the
//! output does not depend on the thread count.
//!
//! The parts, in the order a sequence passes through them: [`settings`](SynthSettings) (what
//! `meta.json` stores), `motion_draw` (the clip or procedural action a sequence plays),
//! `generate` (the options applied, the room, the renders), `labels` (`labels.npz`) and
//! `folder` (the dataset's folder written atomically and checked on resume).

mod corpus_draw;
mod folder;
mod generate;
mod labels;
mod motion_draw;
mod settings;
mod shards;
#[cfg(test)]
mod test_settings;

use std::path::{Path, PathBuf};

pub use corpus_draw::{corpus_clips, corpus_sources, EmptySplit, CORPUS_SLOTS};
pub use egomocap_skeleton::mocap::leap::LeapWrist;
pub use folder::{
    read_meta, sequence_done, sequence_name, write_or_check_meta, write_sequence, JPEG_QUALITY,
};
pub use generate::{generate_sequence, ray_table, FrameImages};
pub use labels::{CropLabels, SequenceLabels};
pub use motion_draw::{
    mirror, nearest_hand_joint, resample, sample_motion, MotionSource, SampledMotion,
    LENS_CLEARANCE,
};
pub use settings::{
    BodyKind, Meta, MotionMix, RenderSize, SynthSettings, BUILTIN_CALIBRATION, FORMAT_VERSION,
};
pub use shards::{finished_sequences, label_stats, merge_shards};

/// Why generation failed.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    /// Settings that cannot be rendered ([`SynthSettings::check`]).
    #[error("generator settings: {0}")]
    Settings(String),
    /// Shards that do not make one dataset ([`merge_shards`]).
    #[error("{0}")]
    Shards(String),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    }
}
