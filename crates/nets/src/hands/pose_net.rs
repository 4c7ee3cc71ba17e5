//! The 3D hand-pose network, MANO-free: an undistorted hand crop → 21 joints relative to the
//! wrist in the crop's tangent frame (x right, y down, z along the crop's central ray),
//! metres, with a per-joint uncertainty.
//!
//! A small residual CNN, then an MLP that gives each of the 20 non-wrist joints three 1D
//! heatmaps, one per axis, over `bins` bins spanning ±`range_m` around the wrist; soft-argmax
//! (the expectation over each softmax) gives the coordinates, the spread of the three softmaxes
//! the uncertainty. Why 1D marginals rather than the original's pixel-aligned 8×8×8 volume
//! (§4.4 PositionNet): the original gets its metric 3D from MANO's rotations, not from that
//! volume. Without MANO the network must output metres, and the crop is scaled to the hand's
//! box, so a crop pixel has no fixed metric size (a fist and an open hand fill the same crop);
//! a volume in metres is therefore not aligned with the feature map anyway, and its
//! marginals are cheaper (3·bins instead of bins³ logits per joint) at the same precision.
//!
//! Right hands only: a left crop is mirrored (columns reversed) and the x of its output
//! negated, as the original (§4.5). The synthetic finger model is mirror-symmetric, so one
//! network sees both hands' data.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::activation::{relu, softmax};
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// Joints per hand (MANO order, §4.4).
pub const HAND_JOINTS: usize = 21;

/// Architecture of the hand-pose network (presets `crates/nets/presets/hand-pose-*.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandPoseConfig {
    /// Crop side in pixels: the input is `3 × crop × crop` (the original: 256).
    pub crop: usize,
    /// Channels of the stem, a stride-2 3×3 convolution.
    pub stem: usize,
    /// Output channels per stage; a stage halves the resolution (stride-2 3×3 convolution) and
    /// adds one residual block of two 3×3 convolutions.
    pub stages: Vec<usize>,
    /// Channels of the 1×1 reduction before the final map is flattened.
    pub reduce: usize,
    /// Hidden width of the MLP.
    pub hidden: usize,
    /// Bins per axis of each joint's 1D heatmaps.
    pub bins: usize,
    /// Each axis spans ±`range_m` metres around the wrist.
    pub range_m: f64,
}

impl HandPoseConfig {
    /// A named preset (`small`, `paper`; `tiny` for tests and smoke runs).
    pub fn preset(name: &str) -> Option<Self> {
        let text = match name {
            "small" => include_str!("../../presets/hand-pose-small.json"),
            "paper" => include_str!("../../presets/hand-pose-paper.json"),
            "tiny" => include_str!("../../presets/hand-pose-tiny.json"),
            _ => return None,
        };
        Some(serde_json::from_str(text).expect("valid preset"))
    }

    /// A preset name or a JSON file; the error says which presets exist.
    pub fn load(name_or_path: &str) -> Result<Self, String> {
        crate::config::preset_or_file(
            name_or_path,
            "small, paper, tiny",
            Self::preset,
            Self::check,
        )
    }

    /// Side of the final feature map.
    pub fn final_side(&self) -> usize {
        self.crop >> (self.stages.len() + 1)
    }

    /// Whether the sizes fit together.
    pub fn check(&self) -> Result<(), String> {
        let div = 1usize << (self.stages.len() + 1);
        if self.crop == 0 || self.crop % div != 0 {
            return Err(format!(
                "crop {} must be a positive multiple of {div} (2^(stages + 1))",
                self.crop
            ));
        }
        if self.bins < 2 || !(self.range_m.is_finite() && self.range_m > 0.0) {
            return Err("bins must be ≥ 2 and range_m positive".into());
        }
        if [self.stem, self.reduce, self.hidden].contains(&0) || self.stages.contains(&0) {
            return Err("every width must be ≥ 1".into());
        }
        Ok(())
    }
}

/// 3×3 convolution (padding 1) + BatchNorm.
#[derive(Module, Debug)]
pub(crate) struct ConvBn {
    conv: Conv2d,
    norm: BatchNorm,
}

impl ConvBn {
    pub(crate) fn new(cin: usize, cout: usize, stride: usize, device: &Device) -> Self {
        ConvBn {
            conv: Conv2dConfig::new([cin, cout], [3, 3])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .with_bias(false)
                .init(device),
            norm: BatchNormConfig::new(cout).init(device),
        }
    }

    pub(crate) fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.norm.forward(self.conv.forward(x))
    }
}

/// A downsampling convolution and one residual block.
#[derive(Module, Debug)]
pub(crate) struct Stage {
    down: ConvBn,
    a: ConvBn,
    b: ConvBn,
}

impl Stage {
    /// `cin` channels at side s → `cout` channels at side s / 2.
    pub(crate) fn new(cin: usize, cout: usize, device: &Device) -> Self {
        Stage {
            down: ConvBn::new(cin, cout, 2, device),
            a: ConvBn::new(cout, cout, 1, device),
            b: ConvBn::new(cout, cout, 1, device),
        }
    }

    pub(crate) fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = relu(self.down.forward(x));
        let y = self.b.forward(relu(self.a.forward(x.clone())));
        relu(y + x)
    }
}

/// The network's weights.
#[derive(Module, Debug)]
pub struct HandPoseNet {
    stem: ConvBn,
    stages: Vec<Stage>,
    reduce: Conv2d,
    fc: Linear,
    out: Linear,
    bins: usize,
    range_m: f64,
}

/// A forward pass's results for B crops.
#[derive(Debug, Clone)]
pub struct HandPoseOut {
    /// Joints relative to the wrist in the crop frame, metres, `(B, 21, 3)`; joint 0 is 0.
    pub joints: Tensor<3>,
    /// `sqrt(var x + var y + var z)` of each joint's three softmaxes, metres, `(B, 21)`;
    /// 0 for the wrist.
    pub spread: Tensor<2>,
}

impl HandPoseNet {
    /// Fresh weights for `config` on `device`.
    pub fn new(config: &HandPoseConfig, device: &Device) -> Self {
        let mut cin = config.stem;
        let stages = config
            .stages
            .iter()
            .map(|&c| {
                let s = Stage::new(cin, c, device);
                cin = c;
                s
            })
            .collect();
        let side = config.final_side();
        HandPoseNet {
            stem: ConvBn::new(3, config.stem, 2, device),
            stages,
            reduce: Conv2dConfig::new([cin, config.reduce], [1, 1]).init(device),
            fc: LinearConfig::new(config.reduce * side * side, config.hidden).init(device),
            out: LinearConfig::new(config.hidden, (HAND_JOINTS - 1) * 3 * config.bins).init(device),
            bins: config.bins,
            range_m: config.range_m,
        }
    }

    /// Crops `(B, 3, S, S)` (ImageNet-normalised, see `crops::normalise`) → joints.
    pub fn forward(&self, x: Tensor<4>) -> HandPoseOut {
        let b = x.dims()[0];
        let mut x = relu(self.stem.forward(x));
        for s in &self.stages {
            x = s.forward(x);
        }
        let x = relu(self.reduce.forward(x));
        let [_, c, h, w] = x.dims();
        let flat: Tensor<2> = x.reshape([b, c * h * w]);
        let hidden = relu(self.fc.forward(flat));
        let n = self.bins;
        let logits: Tensor<4> = self.out.forward(hidden).reshape([b, HAND_JOINTS - 1, 3, n]);
        let p = softmax(logits, 3);
        let device = p.device();
        let centres: Vec<f32> = (0..n)
            .map(|i| (self.range_m * (2.0 * i as f64 / (n - 1) as f64 - 1.0)) as f32)
            .collect();
        let grid: Tensor<4> =
            Tensor::<1>::from_data(TensorData::new(centres, [n]), &device).reshape([1, 1, 1, n]);
        let mean: Tensor<4> = (p.clone() * grid.clone()).sum_dim(3);
        let second: Tensor<4> = (p * grid.clone() * grid).sum_dim(3);
        let var = (second - mean.clone() * mean.clone()).clamp_min(0.0);
        let spread: Tensor<2> = var
            .sum_dim(2)
            .reshape([b, HAND_JOINTS - 1])
            .add_scalar(1e-12)
            .sqrt();
        let rest: Tensor<3> = mean.reshape([b, HAND_JOINTS - 1, 3]);
        let joints = Tensor::cat(vec![Tensor::zeros([b, 1, 3], &device), rest], 1);
        let spread = Tensor::cat(vec![Tensor::zeros([b, 1], &device), spread], 1);
        HandPoseOut { joints, spread }
    }
}

/// Parameters and multiply-adds per crop of a configuration.
pub fn size(config: &HandPoseConfig) -> (usize, f64) {
    let mut params = 0usize;
    let mut macs = 0f64;
    let mut side = config.crop / 2;
    let mut cin = config.stem;
    let conv = |cin: usize, cout: usize, k: usize, side: usize| {
        (
            cin * cout * k * k,
            (cin * cout * k * k * side * side) as f64,
        )
    };
    let (p, m) = conv(3, config.stem, 3, side);
    params += p;
    macs += m;
    for &c in &config.stages {
        side /= 2;
        for (a, b) in [(cin, c), (c, c), (c, c)] {
            let (p, m) = conv(a, b, 3, side);
            params += p;
            macs += m;
        }
        cin = c;
    }
    let (p, m) = conv(cin, config.reduce, 1, side);
    params += p;
    macs += m;
    let fc = config.reduce * side * side * config.hidden
        + config.hidden * (HAND_JOINTS - 1) * 3 * config.bins;
    (params + fc, macs + fc as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn presets_build_and_give_wrist_relative_joints_in_range() {
        for name in ["small", "paper", "tiny"] {
            let c = HandPoseConfig::preset(name).unwrap();
            c.check().unwrap();
            let dev = Device::flex();
            let net = HandPoseNet::new(&c, &dev);
            let x =
                Tensor::<4>::random([1, 3, c.crop, c.crop], Distribution::Normal(0.0, 1.0), &dev);
            let out = net.forward(x);
            assert_eq!(out.joints.dims(), [1, 21, 3]);
            assert_eq!(out.spread.dims(), [1, 21]);
            let j = out.joints.into_data().try_to_vec::<f32>().unwrap();
            assert!(j[..3].iter().all(|v| *v == 0.0), "the wrist is the origin");
            assert!(j
                .iter()
                .all(|v| v.is_finite() && f64::from(v.abs()) <= c.range_m + 1e-6));
            let s = out.spread.into_data().try_to_vec::<f32>().unwrap();
            // An untrained network's softmaxes are nearly flat: each axis' spread is close to
            // that of a uniform distribution on the bin centres, range·sqrt((n+1)/(3(n−1))).
            let n = c.bins as f64;
            let flat = c.range_m * ((n + 1.0) / (3.0 * (n - 1.0))).sqrt() * 3f64.sqrt();
            for v in &s[1..] {
                assert!(
                    (f64::from(*v) - flat).abs() < 0.2 * flat,
                    "{name}: spread {v} vs {flat}"
                );
            }
        }
    }

    #[test]
    fn the_size_formula_counts_the_modules_weights() {
        let c = HandPoseConfig::preset("small").unwrap();
        let net = HandPoseNet::new(&c, &Device::flex());
        let (weights, _) = size(&c);
        // The formula counts convolution and linear weights; the module adds linear and 1×1
        // biases and BatchNorm's γ, β and running mean and variance (burn counts all four).
        let bn: usize = 4 * (c.stem + 3 * c.stages.iter().sum::<usize>());
        let biases = c.reduce + c.hidden + (HAND_JOINTS - 1) * 3 * c.bins;
        assert_eq!(net.num_params(), weights + bn + biases);
        assert_eq!(weights, 4_983_648);
    }

    #[test]
    fn bad_sizes_are_refused() {
        let mut c = HandPoseConfig::preset("small").unwrap();
        c.crop = 70;
        assert!(c.check().unwrap_err().contains("multiple of 16"));
    }
}
