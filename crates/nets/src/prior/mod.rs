//! The whole-body motion diffusion prior and the uncertainty-aware refinement
//! (reference-method §5; the paper's Sec. 3.2): features, data, denoiser, schedule, training,
//! refinement and its baselines, and the simulated test bench.

pub mod data;
pub mod denoiser;
pub mod features;
pub mod model;
pub mod refine;
pub mod resample;
pub mod schedule;
pub mod simulate;
pub mod train;

pub use denoiser::{Denoiser, PriorConfig};
pub use features::{Representation, WholeBody};
pub use model::{PriorError, PriorMeta, PriorModel};
pub use refine::{Init, Mapping, Observation, RefineSettings, Sampler};
