//! The single-frame body network: tokens → ViT → heatmap head (or the MLP ablation) → 15
//! camera-frame joints.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};
use egomocap_geometry::OcamCalib;

use crate::config::{BodyNetConfig, HeadConfig, INPUT_SIDE, JOINTS};
use crate::heatmap::{HeatmapHead, HeatmapOut, OcamRays};
use crate::vit::Vit;

/// The paper's MLP ablation head: the feature map average-pooled 2×2 (to keep the first layer
/// small enough to ship), flattened, Linear → ReLU → Linear → 15×3 metres.
#[derive(Module, Debug)]
pub struct MlpHead {
    fc1: Linear,
    fc2: Linear,
}

impl MlpHead {
    fn new(tokens: usize, width: usize, hidden: usize, device: &Device) -> Self {
        MlpHead {
            fc1: LinearConfig::new(tokens / 4 * width, hidden).init(device),
            fc2: LinearConfig::new(hidden, JOINTS * 3).init(device),
        }
    }

    fn forward(&self, features: Tensor<3>) -> Tensor<3> {
        let [b, t, c] = features.dims();
        let n = (t as f64).sqrt().round() as usize;
        let map: Tensor<4> = features.swap_dims(1, 2).reshape([b, c, n, n]);
        let mut opts = burn::tensor::ops::AvgPoolOptions::new([2, 2]);
        opts.stride = [2, 2];
        let pooled = burn::tensor::module::avg_pool2d(map, opts);
        let flat: Tensor<2> = pooled.reshape([b, c * (n / 2) * (n / 2)]);
        self.fc2
            .forward(relu(self.fc1.forward(flat)))
            .reshape([b, JOINTS, 3])
    }
}

/// The network's weights.
#[derive(Module, Debug)]
pub struct BodyNet {
    pub(crate) vit: Vit,
    pub(crate) heatmap: Option<HeatmapHead>,
    pub(crate) mlp: Option<MlpHead>,
}

/// A forward pass's results.
#[derive(Debug, Clone)]
pub struct BodyOut {
    /// Camera-frame joints, metres, `(B, 15, 3)`.
    pub joints: Tensor<3>,
    /// The heatmap head's details (`None` for the MLP head).
    pub heatmap: Option<HeatmapOut>,
}

impl BodyNet {
    /// Fresh weights for `config` on `device`.
    pub fn new(config: &BodyNetConfig, device: &Device) -> Self {
        let n = config.input.patches();
        let tokens = n * n;
        let vit = Vit::new(
            tokens,
            config.input.token_len(INPUT_SIDE),
            config.width,
            config.depth,
            config.heads,
            config.mlp,
            config.drop_path,
            device,
        );
        let (heatmap, mlp) = match &config.head {
            HeadConfig::Heatmap {
                deconv_channels,
                depth_bins,
                max_depth_m,
                ..
            } => (
                Some(HeatmapHead::new(
                    config.width,
                    deconv_channels,
                    *depth_bins,
                    *max_depth_m,
                    device,
                )),
                None,
            ),
            HeadConfig::Mlp { hidden } => (
                None,
                Some(MlpHead::new(tokens, config.width, *hidden, device)),
            ),
        };
        BodyNet { vit, heatmap, mlp }
    }

    /// Tokens `(B, N², 3·M²)` → joints.
    /// Number of transformer blocks of the backbone.
    pub fn depth(&self) -> usize {
        self.vit.depth()
    }

    /// This network with backbone blocks `from..` made identities (see
    /// [`Vit::with_identity_blocks_from`]): how a trained network is grown deeper.
    pub fn with_identity_blocks_from(self, from: usize) -> Self {
        BodyNet {
            vit: self.vit.with_identity_blocks_from(from),
            ..self
        }
    }

    pub fn forward(&self, tokens: Tensor<3>, rays: &OcamRays) -> BodyOut {
        let features = self.vit.forward(tokens);
        match (&self.heatmap, &self.mlp) {
            (Some(h), _) => {
                let out = h.forward(features, rays);
                BodyOut {
                    joints: out.joints.clone(),
                    heatmap: Some(out),
                }
            }
            (None, Some(m)) => BodyOut {
                joints: m.forward(features),
                heatmap: None,
            },
            (None, None) => unreachable!("a BodyNet always has a head"),
        }
    }
}

/// The camera rays the heatmap head unprojects with (the built-in 01_12 calibration unless a
/// dataset says otherwise).
pub fn default_rays() -> OcamRays {
    OcamRays::new(&OcamCalib::builtin_01_12())
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn the_paper_preset_builds_and_runs_a_forward_pass() {
        let device = Device::flex();
        let config = BodyNetConfig::preset("paper").unwrap();
        let net = BodyNet::new(&config, &device);
        let x = Tensor::<3>::random([1, 256, 768], Distribution::Normal(0.0, 1.0), &device);
        let out = net.forward(x, &default_rays());
        assert_eq!(out.joints.dims(), [1, 15, 3]);
        let h = out.heatmap.unwrap();
        assert_eq!(h.logits.dims(), [1, 15, 64, 64, 64]);
        let j = out.joints.into_data().try_to_vec::<f32>().unwrap();
        assert!(j.iter().all(|v| v.is_finite()));
        // Depths stay within the 2 m heatmap range.
        let d = h.depth.into_data().try_to_vec::<f32>().unwrap();
        assert!(d.iter().all(|v| (0.0..=2.0).contains(v)));
    }

    #[test]
    fn every_preset_maps_its_tokens_to_fifteen_joints() {
        let device = Device::flex();
        for name in ["tiny", "small", "small-deep", "plain-vit", "mlp-head"] {
            let config = BodyNetConfig::preset(name).unwrap();
            let net = BodyNet::new(&config, &device);
            // The size check's estimate leaves out biases, norms and position embeddings: a
            // lower bound within 5 % of the network burn builds (0.95 for tiny, 0.98 for small).
            let (estimate, built) = (config.estimated_parameters(), net.num_params() as f64);
            let ratio = estimate / built;
            assert!(
                ratio <= 1.0 && ratio > 0.95,
                "{name}: {estimate} vs {built}"
            );
            let t = config.input.patches().pow(2);
            let k = config.input.token_len(INPUT_SIDE);
            let x = Tensor::<3>::random([2, t, k], Distribution::Normal(0.0, 1.0), &device);
            assert_eq!(
                net.forward(x, &default_rays()).joints.dims(),
                [2, 15, 3],
                "{name}"
            );
        }
    }
}
