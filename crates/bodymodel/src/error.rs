//! Errors of the body-model loaders: every one names the file, and the line where there is one.

use std::path::{Path, PathBuf};

/// A body-model error. Loaders never panic on bad input; they return one of these.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be opened or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A line (1-based) of a text file, or a JSON position, that does not parse.
    #[error("{}:{line}: {msg}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What was wrong.
        msg: String,
    },
    /// The file parses but its content is inconsistent (a field names an unknown bone, an
    /// index is out of range, ...). The message names the field.
    #[error("{}: {msg}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What was wrong, naming the field.
        msg: String,
    },
    /// A shape parameter outside what the shipped targets support.
    #[error("shape: {0}")]
    Shape(String),
    /// A bone that a label or a caller needs is not in the rig.
    #[error("the rig has no bone `{bone}` (needed for {what})")]
    MissingBone {
        /// The bone's name.
        bone: String,
        /// What needed it.
        what: String,
    },
    /// Geometry that gives no rest frame (a zero-length bone, a degenerate roll plane).
    #[error("bone `{bone}`: {msg}")]
    Degenerate {
        /// The bone's name.
        bone: String,
        /// What was degenerate.
        msg: String,
    },
}

/// Result with the body-model [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn io(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

pub(crate) fn parse(path: &Path, line: usize, msg: impl Into<String>) -> Error {
    Error::Parse {
        path: path.to_path_buf(),
        line,
        msg: msg.into(),
    }
}

pub(crate) fn invalid(path: &Path, msg: impl Into<String>) -> Error {
    Error::Invalid {
        path: path.to_path_buf(),
        msg: msg.into(),
    }
}

/// A serde_json error as a [`Error::Parse`] at the line serde_json reports.
pub(crate) fn json(path: &Path, e: serde_json::Error) -> Error {
    parse(path, e.line(), e.to_string())
}

/// Reads a whole file, naming it on failure.
pub(crate) fn read_to_string(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| io(path, e))
}
