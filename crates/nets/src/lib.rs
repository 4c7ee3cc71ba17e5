//! burn networks of egomocap (burn 0.22, Flex on the CPU; `wgpu` / `cuda` features for GPUs):
//! FisheyeViT with the pixel-aligned 3D heatmap head (reference-method §2–3), its ablations,
//! per-joint uncertainty, training and evaluation.

pub mod checkpoint;
pub mod config;
pub mod data;
pub mod heatmap;
pub mod model;
pub mod posefile;
pub mod predict;
pub mod prior;
pub mod train;
pub mod uncertainty;
pub mod vit;

pub use config::{BodyNetConfig, HeadConfig, InputConfig};
pub use model::{BodyNet, BodyOut};

/// A silent training progress that can ask to stop after a given step (tests).
#[cfg(test)]
pub(crate) mod test_progress {
    use std::cell::Cell;

    pub struct Quiet {
        pub stop_at: Option<u64>,
        pub at: Cell<u64>,
    }

    impl crate::train::Progress for Quiet {
        fn step(&self, step: u64, _: u64, _: f64) {
            self.at.set(step);
        }
        fn message(&self, _: &str) {}
        fn should_stop(&self) -> bool {
            self.stop_at == Some(self.at.get())
        }
    }
}
