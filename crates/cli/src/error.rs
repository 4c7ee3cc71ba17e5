//! Tells bad input (exit code 2) from other failures (exit code 1).

use std::fmt;

/// Marks an error as caused by the user's input: a file, field, value or argument.
#[derive(Debug)]
pub struct BadInput(pub String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// `Err(BadInput)` with a formatted message.
#[macro_export]
macro_rules! bad_input {
    ($($arg:tt)*) => {
        anyhow::Error::new($crate::error::BadInput(format!($($arg)*)))
    };
}

/// Whether any error in the chain is bad input: a [`BadInput`] or a library error that only bad
/// input produces (an unreadable or invalid calibration file, an image of the wrong shape).
/// Failures to write outputs are not bad input.
pub fn is_bad_input(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.is::<BadInput>()
            || e.is::<egomocap_geometry::CalibrationError>()
            || e.is::<egomocap_geometry::preprocess::PreprocessError>()
            || e.is::<egomocap_skeleton::mocap::MocapError>()
            || e.is::<egomocap_synth::dataset::DatasetError>()
            || e.is::<egomocap_skeleton::mocap::body15::UnknownSkeleton>()
    })
}
