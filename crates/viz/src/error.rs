//! Why a picture could not be drawn.

/// An error of the pictures.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// The input is unusable; the message names the file, field, frame or setting.
    #[error("{0}")]
    Input(String),
    /// The pipeline's (frames, cameras, labels).
    #[error(transparent)]
    Pipeline(#[from] egomocap_pipeline::PipelineError),
    /// Anything else that is not the input's fault (a training log that cannot be read).
    #[error("{0}")]
    Failed(String),
}

impl VizError {
    /// Whether the input caused it.
    pub fn is_bad_input(&self) -> bool {
        match self {
            VizError::Input(_) => true,
            VizError::Pipeline(e) => e.is_bad_input(),
            VizError::Failed(_) => false,
        }
    }
}

/// `VizError::Input` with a formatted message.
macro_rules! bad_input {
    ($($arg:tt)*) => {
        $crate::error::VizError::Input(format!($($arg)*))
    };
}
pub(crate) use bad_input;

/// `Result` with [`VizError`].
pub type Result<T> = std::result::Result<T, VizError>;
