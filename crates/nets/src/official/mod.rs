//! Importers of the official EgoWholeMocap checkpoints (mmcv `torch.save` archives, read
//! without Python by `egomocap-pickle`) into egomocap's networks: `fisheyevit.pth` into the
//! body network ([`body`]), `diffusion_denoiser.pth` into the motion prior's denoiser
//! ([`denoiser`]). docs/official-checkpoints.md says what each checkpoint holds and
//! how every key maps.
//!
//! Every key the network needs is checked against the shape the checkpoint's own sizes imply
//! (widths, depth and channels are read from the checkpoint, so reduced-width files import
//! too); an error names the file, the key and the expected and actual shapes. Keys the
//! official forward pass never uses are skipped by name, and any other key is reported as
//! unknown.

pub mod body;
mod convert;
pub mod denoiser;
mod state_dict;

pub use state_dict::StateDict;

use std::path::PathBuf;

/// Why an official checkpoint could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum OfficialError {
    #[error("{0}")]
    Read(#[from] egomocap_pickle::Error),
    #[error("{file}: no key {key} (expected shape {expected:?})")]
    Missing {
        file: PathBuf,
        key: String,
        expected: Vec<usize>,
    },
    #[error("{file}: {key} has shape {actual:?}, expected {expected:?}")]
    Shape {
        file: PathBuf,
        key: String,
        expected: Vec<usize>,
        actual: Vec<usize>,
    },
    #[error("{file}: {key} is {actual}, expected float32")]
    Dtype {
        file: PathBuf,
        key: String,
        actual: String,
    },
    #[error("{file}: {message}")]
    Invalid { file: PathBuf, message: String },
}

/// What an import used and what it left aside.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImportReport {
    /// Tensors read into the network.
    pub used: usize,
    /// Keys present and deliberately not used, with the reason (unused by the official
    /// forward pass, bookkeeping).
    pub skipped: Vec<(String, &'static str)>,
    /// Keys this importer does not know, in file order: nothing reads them.
    pub unknown: Vec<String>,
}
