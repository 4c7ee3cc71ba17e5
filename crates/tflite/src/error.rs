//! Errors of reading a TFLite file and of rebuilding its graph.

use std::path::PathBuf;

/// Why a TFLite file (or an exported network) could not be read or run.
#[derive(Debug, thiserror::Error)]
pub enum TfliteError {
    /// The bytes are not a well-formed flatbuffer of the TFLite schema.
    #[error("{file}: byte {offset}: {what}")]
    Malformed {
        /// The file (or the name the caller gave the bytes).
        file: String,
        /// Where in the file the reader stopped.
        offset: usize,
        /// What was expected there.
        what: String,
    },
    /// A well-formed graph that uses something this crate does not run.
    #[error("{file}: {what}")]
    Unsupported {
        /// The file (or the name the caller gave the bytes).
        file: String,
        /// What is not supported, naming the operator or tensor.
        what: String,
    },
    /// A network's input does not have the shape its graph was built for.
    #[error("input of shape {got:?} where the graph takes {expected:?} (N any)")]
    InputShape {
        /// `[N, C, H, W]` the graph expects.
        expected: [usize; 4],
        /// What was passed.
        got: [usize; 4],
    },
    /// An exported configuration or weights file that does not fit.
    #[error("{path}: {message}")]
    Export {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}
