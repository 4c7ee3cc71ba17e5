//! Why a pipeline call failed: the input (a file, a field, a frame, a setting — named in the
//! message), or something else (a file that could not be written, a folder that could not be
//! listed). Callers that answer bad input differently (the command line's exit code 2) ask
//! [`PipelineError::is_bad_input`].

use std::path::PathBuf;

/// An error of the pipeline.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The input is unusable; the message names the file, field, frame or setting.
    #[error("{0}")]
    Input(String),
    /// A frame's image could not be read or decoded (missing, not an image, truncated); the
    /// message names the file.
    #[error("{0}")]
    Unreadable(String),
    /// A file or folder could not be read, created or removed (`what` says which of these, the
    /// cause follows as the source).
    #[error("{what} {}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A pose file could not be written.
    #[error(transparent)]
    Write(egomocap_nets::posefile::PoseFileError),
    /// Anything else that is not the input's fault.
    #[error("{0}")]
    Failed(String),
}

impl PipelineError {
    /// Whether the input caused it (as opposed to a failure to write or to list a folder).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, PipelineError::Input(_) | PipelineError::Unreadable(_))
    }

    /// A reading error of `path` (`reading PATH: cause`).
    pub(crate) fn reading(path: &std::path::Path, source: std::io::Error) -> Self {
        PipelineError::Io {
            what: "reading",
            path: path.to_path_buf(),
            source,
        }
    }
}

/// `Err(PipelineError::Input)` with a formatted message.
macro_rules! bad_input {
    ($($arg:tt)*) => {
        $crate::error::PipelineError::Input(format!($($arg)*))
    };
}
pub(crate) use bad_input;
