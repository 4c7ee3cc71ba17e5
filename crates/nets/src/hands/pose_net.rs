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
//!
//! A second head, the pixel-aligned one ([`AlignedHead`], presets `small-aligned`,
//! `tiny-aligned`), uses that the crop's pixels do have a fixed meaning — directions on the
//! tangent plane — and predicts where each joint appears, its depth and the hand's scale
//! instead (docs/hands.md, "The pixel-aligned head").
//!
//! Either head can carry a presence head (`"presence": true`, `train hand-pose --presence`):
//! logits, from the MLP's hidden layer, for whether the crop shows the hand in view and each
//! joint visible — evidence for the in-view flag from the hand's own pixels, where the
//! detector sees the whole image (docs/hands.md, "The presence head").

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::activation::{relu, softmax};
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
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
    /// The pixel-aligned head instead of the metric 1D heatmaps (presets `small-aligned`,
    /// `tiny-aligned`); absent = metric heatmaps (`small`, the shipped network).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aligned: Option<AlignedHead>,
    /// A presence head on the MLP's hidden layer: whether the crop shows the hand in view
    /// (≥ 7 of its 21 joints visible, `egomocap_synth::hand_crops::in_view`) and whether each
    /// joint is visible, as logits — the crop's own evidence for the detector's in-view flag.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub presence: bool,
    /// Residual blocks per stage (absent = 1, the shipped network). `--init` from a network
    /// with fewer starts the blocks it lacks as identities ([`HandPoseNet::with_weights_from`]).
    #[serde(default = "one_block", skip_serializing_if = "is_one_block")]
    pub blocks: usize,
    /// The outputs of the blocks beyond the first of each stage are multiplied by this (absent
    /// = 1). Grown blocks start with γ = 0, and Adam moves γ by about the learning rate a step;
    /// a gain g makes their output scale grow g times faster at the same learning rate, for
    /// the growth within a fine-tuning schedule.
    #[serde(default = "unit_gain", skip_serializing_if = "is_unit_gain")]
    pub block_gain: f64,
}

fn unit_gain() -> f64 {
    1.0
}

fn is_unit_gain(g: &f64) -> bool {
    *g == 1.0
}

fn one_block() -> usize {
    1
}

fn is_one_block(n: &usize) -> bool {
    *n == 1
}

/// The pixel-aligned head: where each joint appears in the crop, from 2D heatmaps on the
/// finest stage's map, plus how far it is, from the MLP — the body network's (u, v, distance)
/// idea on the crop's tangent plane.
///
/// The MLP gives, as 1D heatmaps, each non-wrist joint's depth relative to the wrist along the
/// crop's ray (`bins` bins over ±`range_m`) and the crop's metric half-width at the wrist's
/// depth, `m = z₀ · h` (`bins` bins over [`extent_min_m`, `extent_max_m`]). `m` is what the crop
/// shows — how many metres its half-width spans where the hand is — so the network reads it
/// from the hand's apparent size alone, while the crop's half-extent h, known from its box,
/// turns it back into the wrist's depth `z₀ = m / h`. A joint at crop coordinates s ∈ [−1, 1]²
/// with depth `z = z₀ + dz` sits at `z · (h s, 1)`, so relative to the wrist
/// `x = (m + h dz) s_x − m s₀ₓ`, likewise y, and `z = dz`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlignedHead {
    /// Channels of the feature-pyramid head (the detector's: 1×1 laterals, nearest upsampling
    /// to the first stage's side, a 3×3 convolution, a 1×1 to 21 heatmaps).
    pub channels: usize,
    /// Range of the crop's metric half-width at the wrist, metres.
    pub extent_min_m: f64,
    pub extent_max_m: f64,
}

impl HandPoseConfig {
    /// A named preset (`small`, `paper`; `tiny` for tests and smoke runs).
    pub fn preset(name: &str) -> Option<Self> {
        let text = match name {
            "small" => include_str!("../../presets/hand-pose-small.json"),
            "paper" => include_str!("../../presets/hand-pose-paper.json"),
            "tiny" => include_str!("../../presets/hand-pose-tiny.json"),
            "small-aligned" => include_str!("../../presets/hand-pose-small-aligned.json"),
            "tiny-aligned" => include_str!("../../presets/hand-pose-tiny-aligned.json"),
            _ => return None,
        };
        Some(serde_json::from_str(text).expect("valid preset"))
    }

    /// A preset name or a JSON file; the error says which presets exist.
    pub fn load(name_or_path: &str) -> Result<Self, String> {
        crate::config::preset_or_file(
            name_or_path,
            "small, small-aligned, paper, tiny, tiny-aligned",
            Self::preset,
            Self::check,
        )
    }

    /// Side of the 2D heatmaps of the pixel-aligned head: the first stage's output.
    pub fn heatmap_side(&self) -> usize {
        self.crop >> 2
    }

    /// Joint spread of an untrained network, whose softmaxes are flat: the scale against
    /// which the pipeline reads a spread as an uncertainty in [0, 1]. Metric heatmaps: three
    /// axes of `bins` centres over ±`range_m`, each with the variance of a uniform
    /// distribution on those centres. Pixel-aligned: the crop coordinates' variance over the
    /// heatmap's cell centres, at the middle of the half-width range, plus the depth axis'.
    pub fn flat_spread(&self) -> f64 {
        let n = self.bins as f64;
        let axis = self.range_m * ((n + 1.0) / (3.0 * (n - 1.0))).sqrt();
        match &self.aligned {
            None => axis * 3f64.sqrt(),
            Some(a) => {
                let side = self.heatmap_side() as f64;
                // `side` cell centres a = 2k/(crop − 1) apart (k = crop / side, see
                // `soft_argmax_crop`): variance a²(side² − 1)/12 per axis, then scaled by the
                // crop's metric half-width.
                let gap = 2.0 * (self.crop as f64 / side) / (self.crop as f64 - 1.0);
                let var_s = gap * gap * (side * side - 1.0) / 12.0;
                let m = 0.5 * (a.extent_min_m + a.extent_max_m);
                (2.0 * var_s * m * m + axis * axis).sqrt()
            }
        }
    }

    /// Roughly how many numbers the weights hold, from below: the 3×3 kernels of the stem and
    /// of `blocks` pairs per stage, the 1×1 reduction, the fully connected layer from the final
    /// feature map and the per-axis logits after it (biases, norms and the presence head left
    /// out).
    pub fn estimated_parameters(&self) -> f64 {
        let k = |a: usize, b: usize| 9.0 * a as f64 * b as f64;
        let mut prev = self.stem;
        let mut sum = k(3, self.stem);
        for &s in &self.stages {
            sum += k(prev, s) + (2 * self.blocks) as f64 * k(s, s) / 2.0;
            prev = s;
        }
        let side = self.final_side() as f64;
        let logits = (HAND_JOINTS * 3 * self.bins) as f64;
        sum + prev as f64 * self.reduce as f64
            + self.reduce as f64 * side * side * self.hidden as f64
            + self.hidden as f64 * logits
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
        if !(self.block_gain.is_finite() && self.block_gain > 0.0) {
            return Err(format!("block_gain {} must be positive", self.block_gain));
        }
        if [self.stem, self.reduce, self.hidden, self.blocks].contains(&0)
            || self.stages.contains(&0)
        {
            return Err("every width and blocks must be ≥ 1".into());
        }
        crate::config::check_size(
            self.estimated_parameters(),
            "stem, stages, reduce and hidden",
        )?;
        if let Some(a) = &self.aligned {
            if a.channels == 0 {
                return Err("aligned.channels must be ≥ 1".into());
            }
            if !(a.extent_min_m > 0.0
                && a.extent_max_m > a.extent_min_m
                && a.extent_max_m.is_finite())
            {
                return Err(format!(
                    "aligned.extent_min_m {} and extent_max_m {} must be 0 < min < max",
                    a.extent_min_m, a.extent_max_m
                ));
            }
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

/// A downsampling convolution and one residual block, then `more` residual blocks
/// (`HandPoseConfig::blocks` − 1; the first block keeps its own fields so that the weights of
/// one-block networks keep their names).
#[derive(Module, Debug)]
pub(crate) struct Stage {
    down: ConvBn,
    a: ConvBn,
    b: ConvBn,
    more: Vec<Residual>,
}

impl Stage {
    /// `cin` channels at side s → `cout` channels at side s / 2, one residual block.
    pub(crate) fn new(cin: usize, cout: usize, device: &Device) -> Self {
        Self::with_blocks(cin, cout, 1, 1.0, device)
    }

    /// As [`Stage::new`] with `blocks` ≥ 1 residual blocks, the added ones' outputs × `gain`.
    pub(crate) fn with_blocks(
        cin: usize,
        cout: usize,
        blocks: usize,
        gain: f64,
        device: &Device,
    ) -> Self {
        Stage {
            down: ConvBn::new(cin, cout, 2, device),
            a: ConvBn::new(cout, cout, 1, device),
            b: ConvBn::new(cout, cout, 1, device),
            more: (1..blocks)
                .map(|_| Residual::new(cout, gain, device))
                .collect(),
        }
    }

    pub(crate) fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = relu(self.down.forward(x));
        let x = residual(&self.a, &self.b, 1.0, x);
        self.more
            .iter()
            .fold(x, |x, block| residual(&block.a, &block.b, block.gain, x))
    }
}

/// `relu(gain · b(relu(a(x))) + x)`: a stage's residual blocks.
fn residual(a: &ConvBn, b: &ConvBn, gain: f64, x: Tensor<4>) -> Tensor<4> {
    let y = b.forward(relu(a.forward(x.clone())));
    // The shipped one-block networks take no extra multiplication.
    let y = if gain == 1.0 { y } else { y.mul_scalar(gain) };
    relu(y + x)
}

/// A stage's added residual block of two 3×3 convolutions ([`residual`]).
#[derive(Module, Debug)]
pub(crate) struct Residual {
    a: ConvBn,
    b: ConvBn,
    gain: f64,
}

impl Residual {
    fn new(channels: usize, gain: f64, device: &Device) -> Self {
        Residual {
            a: ConvBn::new(channels, channels, 1, device),
            b: ConvBn::new(channels, channels, 1, device),
            gain,
        }
    }

    /// The block made an identity: its last BatchNorm's γ and β zero, so it adds nothing and
    /// its input — a ReLU's output, never negative — passes the final ReLU unchanged. The
    /// gradients of γ are not zero, so the block learns from the first step.
    fn into_identity(mut self) -> Self {
        let norm = &mut self.b.norm;
        norm.gamma = burn::module::Param::from_tensor(norm.gamma.val().zeros_like());
        norm.beta = burn::module::Param::from_tensor(norm.beta.val().zeros_like());
        self
    }
}

/// The pixel-aligned head's convolutions.
#[derive(Module, Debug)]
pub struct AlignedMaps {
    /// 1×1 projections of the stages, coarsest first.
    lateral: Vec<Conv2d>,
    smooth: ConvBn,
    heatmaps: Conv2d,
    extent_min_m: f64,
    extent_max_m: f64,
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
    aligned: Option<AlignedMaps>,
    /// Hidden layer → [`PRESENCE_LOGITS`] logits (see [`HandPoseOut::presence`]).
    presence: Option<Linear>,
}

/// Logits of the presence head: the hand in view, then each of the 21 joints visible.
pub const PRESENCE_LOGITS: usize = 1 + HAND_JOINTS;

/// Every module of the network: what `--init` reads.
const ALL_MODULES: [&str; 7] = [
    "stem", "stages", "reduce", "fc", "out", "aligned", "presence",
];

/// A forward pass's results for B crops.
#[derive(Debug, Clone)]
pub struct HandPoseOut {
    /// Joints relative to the wrist in the crop frame, metres, `(B, 21, 3)`; joint 0 is 0.
    pub joints: Tensor<3>,
    /// `sqrt(var x + var y + var z)` of each joint's three softmaxes, metres, `(B, 21)`;
    /// 0 for the wrist. (Pixel-aligned head: the 2D heatmap's variance scaled by the crop's
    /// metric half-width, plus the depth softmax's.)
    pub spread: Tensor<2>,
    /// Pixel-aligned head only: where each joint appears in the crop, `(B, 21, 2)`, crop
    /// coordinates in [−1, 1] (edge pixel centre to edge pixel centre; x right, y down).
    pub crop_xy: Option<Tensor<3>>,
    /// Presence head only: `(B, 22)` logits — column 0 the hand in view (≥ 7 visible joints),
    /// column 1 + j joint j visible (in the image circle and not hidden by the body).
    pub presence: Option<Tensor<2>>,
}

impl HandPoseNet {
    /// Fresh weights for `config` on `device`.
    pub fn new(config: &HandPoseConfig, device: &Device) -> Self {
        let mut cin = config.stem;
        let stages = config
            .stages
            .iter()
            .map(|&c| {
                let s = Stage::with_blocks(cin, c, config.blocks, config.block_gain, device);
                cin = c;
                s
            })
            .collect();
        let side = config.final_side();
        let aligned = config.aligned.as_ref().map(|a| AlignedMaps {
            lateral: config
                .stages
                .iter()
                .rev()
                .map(|&c| Conv2dConfig::new([c, a.channels], [1, 1]).init(device))
                .collect(),
            smooth: ConvBn::new(a.channels, a.channels, 1, device),
            heatmaps: Conv2dConfig::new([a.channels, HAND_JOINTS], [1, 1]).init(device),
            extent_min_m: a.extent_min_m,
            extent_max_m: a.extent_max_m,
        });
        let outputs = if aligned.is_some() {
            (HAND_JOINTS - 1) * config.bins + config.bins
        } else {
            (HAND_JOINTS - 1) * 3 * config.bins
        };
        HandPoseNet {
            stem: ConvBn::new(3, config.stem, 2, device),
            stages,
            reduce: Conv2dConfig::new([cin, config.reduce], [1, 1]).init(device),
            fc: LinearConfig::new(config.reduce * side * side, config.hidden).init(device),
            out: LinearConfig::new(config.hidden, outputs).init(device),
            bins: config.bins,
            range_m: config.range_m,
            aligned,
            presence: config
                .presence
                .then(|| LinearConfig::new(config.hidden, PRESENCE_LOGITS).init(device)),
        }
    }

    /// Crops `(B, 3, S, S)` (ImageNet-normalised, see `crops::normalise`) and their
    /// half-extents h `(B)` (tangent plane at unit distance; read by the pixel-aligned head
    /// only) → joints.
    pub fn forward(&self, x: Tensor<4>, half_extent: Tensor<1>) -> HandPoseOut {
        let [b, _, crop, _] = x.dims();
        let mut x = relu(self.stem.forward(x));
        let mut feats = Vec::with_capacity(self.stages.len());
        for s in &self.stages {
            x = s.forward(x);
            feats.push(x.clone());
        }
        let x = relu(self.reduce.forward(x));
        let [_, c, h, w] = x.dims();
        let flat: Tensor<2> = x.reshape([b, c * h * w]);
        let hidden = relu(self.fc.forward(flat));
        let n = self.bins;
        let device = hidden.device();
        let presence = self.presence.as_ref().map(|p| p.forward(hidden.clone()));
        let out = self.out.forward(hidden);
        let Some(maps) = &self.aligned else {
            let logits: Tensor<4> = out.reshape([b, HAND_JOINTS - 1, 3, n]);
            let (mean, var) = soft_argmax_1d(logits, self.bin_centres(-self.range_m, self.range_m));
            let spread: Tensor<2> = var
                .sum_dim(2)
                .reshape([b, HAND_JOINTS - 1])
                .add_scalar(1e-12)
                .sqrt();
            let rest: Tensor<3> = mean.reshape([b, HAND_JOINTS - 1, 3]);
            let joints = Tensor::cat(vec![Tensor::zeros([b, 1, 3], &device), rest], 1);
            let spread = Tensor::cat(vec![Tensor::zeros([b, 1], &device), spread], 1);
            return HandPoseOut {
                joints,
                spread,
                crop_xy: None,
                presence,
            };
        };
        // Depths relative to the wrist, and the crop's metric half-width at the wrist.
        let depth_logits: Tensor<4> =
            out.clone()
                .narrow(1, 0, (HAND_JOINTS - 1) * n)
                .reshape([b, HAND_JOINTS - 1, 1, n]);
        let (dz, dz_var) =
            soft_argmax_1d(depth_logits, self.bin_centres(-self.range_m, self.range_m));
        let extent_logits: Tensor<4> = out
            .narrow(1, (HAND_JOINTS - 1) * n, n)
            .reshape([b, 1, 1, n]);
        let (m, _) = soft_argmax_1d(
            extent_logits,
            self.bin_centres(maps.extent_min_m, maps.extent_max_m),
        );
        let dz: Tensor<2> = Tensor::cat(
            vec![
                Tensor::zeros([b, 1], &device),
                dz.reshape([b, HAND_JOINTS - 1]),
            ],
            1,
        );
        let dz_var: Tensor<2> = Tensor::cat(
            vec![
                Tensor::zeros([b, 1], &device),
                dz_var.reshape([b, HAND_JOINTS - 1]),
            ],
            1,
        );
        let m: Tensor<2> = m.reshape([b, 1]);
        // Where the joints appear: a feature pyramid down to the first stage's side.
        let y = relu(maps.smooth.forward(relu(top_down(&feats, &maps.lateral))));
        let logits = maps.heatmaps.forward(y);
        let (xy, xy_var) = soft_argmax_crop(logits, crop);
        let joints = aligned_joints(xy.clone(), dz, m.clone(), half_extent.reshape([b, 1]));
        let lateral_var: Tensor<2> = xy_var * m.clone() * m;
        let spread = (lateral_var + dz_var).add_scalar(1e-12).sqrt();
        let mask = Tensor::cat(
            vec![
                Tensor::zeros([1, 1], &device),
                Tensor::ones([1, HAND_JOINTS - 1], &device),
            ],
            1,
        );
        HandPoseOut {
            joints,
            spread: spread * mask,
            crop_xy: Some(xy),
            presence,
        }
    }

    /// This network with its backbone — stem, stages, reduction and MLP hidden layer — read
    /// from a hand-pose network's safetensors `weights` (either head); the output layer and
    /// the pixel-aligned head stay as they are. Fails when a backbone tensor is missing or
    /// has another shape.
    pub fn with_backbone_from(self, weights: &std::path::Path) -> Result<Self, String> {
        let (net, loaded) = self.load_modules(weights, &BACKBONE)?;
        let missing = loaded.missing_under(&BACKBONE);
        if !missing.is_empty() || loaded.applied.is_empty() {
            return Err(format!(
                "lacks the backbone tensors [{}] (another backbone, or not a hand-pose network?)",
                missing.join(", ")
            ));
        }
        Ok(net)
    }

    /// This network with every tensor read from `weights`, a network of the same
    /// configuration — except that a presence head the file lacks stays as it is (a presence
    /// head trained on top of a network without one), and that residual blocks the file lacks
    /// (a network with fewer [`HandPoseConfig::blocks`]) start as identities, so that the
    /// grown network predicts what the file's did. Returns it with the count of those blocks.
    /// Fails when any other tensor is missing or has another shape, or when a block is only
    /// partly in the file.
    pub fn with_weights_from(self, weights: &std::path::Path) -> Result<(Self, usize), String> {
        let (mut net, loaded) = self.load_modules(weights, &ALL_MODULES)?;
        let required: Vec<&str> = ALL_MODULES
            .iter()
            .copied()
            .filter(|m| *m != "presence")
            .collect();
        let missing: Vec<&str> = loaded
            .missing_under(&required)
            .into_iter()
            .filter(|p| extra_block(p).is_none())
            .collect();
        if !missing.is_empty() || loaded.applied.is_empty() {
            return Err(format!(
                "lacks the tensors [{}] (another configuration?)",
                missing.join(", ")
            ));
        }
        let grown: std::collections::BTreeSet<(usize, usize)> = loaded
            .missing
            .iter()
            .filter_map(|p| extra_block(p))
            .collect();
        if let Some(p) = loaded
            .applied
            .iter()
            .find(|p| extra_block(p).is_some_and(|b| grown.contains(&b)))
        {
            return Err(format!("has {p} but not the rest of its residual block"));
        }
        for &(s, k) in &grown {
            let block = net.stages[s].more.remove(k);
            net.stages[s].more.insert(k, block.into_identity());
        }
        Ok((net, grown.len()))
    }

    /// Reads the tensors of the top-level `modules` from `weights`, leaving the others as
    /// they are; says which of the network's tensors were read and which the file lacks.
    fn load_modules(
        mut self,
        weights: &std::path::Path,
        modules: &[&str],
    ) -> Result<(Self, Loaded), String> {
        let mut store = SafetensorsStore::from_file(weights)
            .with_regex(format!(r"^({})\.", modules.join("|")))
            .allow_partial(true);
        let result = self.load_from(&mut store).map_err(|e| e.to_string())?;
        if let Some(e) = result.errors.first() {
            return Err(format!("{e:?}"));
        }
        let loaded = Loaded {
            applied: result.applied,
            missing: result.missing.into_iter().map(|(p, _)| p).collect(),
        };
        Ok((self, loaded))
    }

    /// `bins` centres from `lo` to `hi` inclusive, `(1, 1, 1, bins)`.
    fn bin_centres(&self, lo: f64, hi: f64) -> Tensor<4> {
        let n = self.bins;
        let centres: Vec<f32> = (0..n)
            .map(|i| (lo + (hi - lo) * i as f64 / (n - 1) as f64) as f32)
            .collect();
        let device = self.out.weight.val().device();
        Tensor::<1>::from_data(TensorData::new(centres, [n]), &device).reshape([1, 1, 1, n])
    }
}

/// What [`HandPoseNet::load_modules`] read: tensor paths read, and those the file lacked.
struct Loaded {
    applied: Vec<String>,
    missing: Vec<String>,
}

impl Loaded {
    /// The missing tensors under any of the top-level `modules`.
    fn missing_under(&self, modules: &[&str]) -> Vec<&str> {
        self.missing
            .iter()
            .map(String::as_str)
            .filter(|p| {
                modules
                    .iter()
                    .any(|m| p.strip_prefix(m).is_some_and(|r| r.starts_with('.')))
            })
            .collect()
    }
}

/// `(stage, k)` when `path` is a tensor of the k-th extra residual block of a stage
/// (`stages.S.more.K.…`).
fn extra_block(path: &str) -> Option<(usize, usize)> {
    let rest = path.strip_prefix("stages.")?;
    let mut parts = rest.split('.');
    let stage = parts.next()?.parse().ok()?;
    (parts.next()? == "more").then_some(())?;
    Some((stage, parts.next()?.parse().ok()?))
}

/// The backbone's top-level modules: what `--init-backbone` takes from another network.
const BACKBONE: [&str; 4] = ["stem", "stages", "reduce", "fc"];

/// The top-down path of a feature pyramid over the stages' outputs `feats` (finest first): the
/// coarsest map through `lateral[0]`, then for each further lateral upsampled (nearest) to
/// the next finer stage and added to that stage through its lateral. Ends at the side of
/// stage `feats.len() − lateral.len()`.
pub(crate) fn top_down(feats: &[Tensor<4>], lateral: &[Conv2d]) -> Tensor<4> {
    let last = feats.len() - 1;
    let mut y = lateral[0].forward(feats[last].clone());
    for (k, conv) in lateral.iter().enumerate().skip(1) {
        let f = feats[last - k].clone();
        let [_, _, h, w] = f.dims();
        let up = interpolate(
            y,
            InterpolateOptions::new(InterpolateMode::Nearest).with_output_size([h, w]),
        );
        y = up + conv.forward(f);
    }
    y
}

/// Expectation and variance of the softmax over the last axis of `logits` `(B, J, A, n)`
/// against the bin centres `grid` `(1, 1, 1, n)`: each `(B, J, A, 1)`.
fn soft_argmax_1d(logits: Tensor<4>, grid: Tensor<4>) -> (Tensor<4>, Tensor<4>) {
    let p = softmax(logits, 3);
    let mean: Tensor<4> = (p.clone() * grid.clone()).sum_dim(3);
    let second: Tensor<4> = (p * grid.clone() * grid).sum_dim(3);
    let var = (second - mean.clone() * mean.clone()).clamp_min(0.0);
    (mean, var)
}

/// Soft-argmax of square heatmaps `(B, J, side, side)` over a `crop`-pixel crop, in crop
/// coordinates: cell i covers crop pixels `[k·i, k·i + k)` (k = crop / side), so its centre
/// is pixel `k·i + (k − 1)/2`, which the crop's linspace layout (pixel 0 at −1, pixel
/// crop − 1 at +1) puts at `2·pixel/(crop − 1) − 1`. Returns the expected `(x, y)` `(B, J, 2)`
/// and the summed variance of both `(B, J)`.
pub fn soft_argmax_crop(logits: Tensor<4>, crop: usize) -> (Tensor<3>, Tensor<2>) {
    let side = logits.dims()[2];
    let device = logits.device();
    let k = (crop / side) as f64;
    let centre =
        |i: usize| (2.0 * (k * i as f64 + (k - 1.0) / 2.0) / (crop as f64 - 1.0) - 1.0) as f32;
    let n = side * side;
    let grid =
        |v: Vec<f32>| Tensor::<1>::from_data(TensorData::new(v, [n]), &device).reshape([1, 1, n]);
    let gx = grid((0..n).map(|c| centre(c % side)).collect());
    let gy = grid((0..n).map(|c| centre(c / side)).collect());
    expect_on_grid(logits, gx, gy)
}

/// The softmax over each heatmap of `logits` `(B, K, H, W)` and its expectation of the cell
/// positions `gx`, `gy` (each `(1, 1, H·W)`, row-major): the expected `(x, y)` `(B, K, 2)` and
/// the variance of x plus that of y `(B, K)`.
pub fn expect_on_grid(logits: Tensor<4>, gx: Tensor<3>, gy: Tensor<3>) -> (Tensor<3>, Tensor<2>) {
    let [b, k, h, w] = logits.dims();
    let p = softmax(logits.reshape([b, k, h * w]), 2);
    let mx: Tensor<3> = (p.clone() * gx.clone()).sum_dim(2);
    let my: Tensor<3> = (p.clone() * gy.clone()).sum_dim(2);
    let sx: Tensor<3> = (p.clone() * gx.clone() * gx).sum_dim(2);
    let sy: Tensor<3> = (p * gy.clone() * gy).sum_dim(2);
    let var = (sx - mx.clone() * mx.clone()).clamp_min(0.0)
        + (sy - my.clone() * my.clone()).clamp_min(0.0);
    (Tensor::cat(vec![mx, my], 2), var.reshape([b, k]))
}

/// The pixel-aligned head's geometry: joints at crop coordinates `xy` `(B, 21, 2)` with depths
/// `dz` `(B, 21)` relative to the wrist (0 for joint 0), the crop's metric half-width at the
/// wrist `m` `(B, 1)` and its half-extent `h` `(B, 1)` → joints relative to the wrist in the
/// crop frame `(B, 21, 3)`: `x = (m + h dz) s_x − m s₀ₓ`, likewise y, `z = dz`.
pub fn aligned_joints(xy: Tensor<3>, dz: Tensor<2>, m: Tensor<2>, h: Tensor<2>) -> Tensor<3> {
    let [b, j, _] = xy.dims();
    let scale: Tensor<3> = (m.clone() + h * dz.clone()).reshape([b, j, 1]);
    let wrist: Tensor<3> = xy.clone().narrow(1, 0, 1) * m.reshape([b, 1, 1]);
    let lateral = xy * scale - wrist;
    Tensor::cat(vec![lateral, dz.reshape([b, j, 1])], 2)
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
        let blocks = std::iter::repeat_n([(c, c), (c, c)], config.blocks).flatten();
        for (a, b) in std::iter::once((cin, c)).chain(blocks) {
            let (p, m) = conv(a, b, 3, side);
            params += p;
            macs += m;
        }
        cin = c;
    }
    let (p, m) = conv(cin, config.reduce, 1, side);
    params += p;
    macs += m;
    let outputs = match &config.aligned {
        None => (HAND_JOINTS - 1) * 3 * config.bins,
        Some(a) => {
            // Laterals at each stage's side, the 3×3 and the 1×1 to heatmaps at the first's.
            let first = config.heatmap_side();
            for (k, &c) in config.stages.iter().enumerate() {
                let (p, m) = conv(c, a.channels, 1, first >> k);
                params += p;
                macs += m;
            }
            for (cin, cout, k) in [(a.channels, a.channels, 3), (a.channels, HAND_JOINTS, 1)] {
                let (p, m) = conv(cin, cout, k, first);
                params += p;
                macs += m;
            }
            HAND_JOINTS * config.bins
        }
    };
    let fc = config.reduce * side * side * config.hidden + config.hidden * outputs;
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
            // The size check's estimate is a lower bound on what burn builds.
            let (estimate, built) = (c.estimated_parameters(), net.num_params() as f64);
            assert!(
                estimate <= built && estimate > 0.5 * built,
                "{name}: {estimate} vs {built}"
            );
            let x =
                Tensor::<4>::random([1, 3, c.crop, c.crop], Distribution::Normal(0.0, 1.0), &dev);
            let h = Tensor::<1>::from_data(TensorData::new(vec![0.3f32], [1]), &dev);
            let out = net.forward(x, h);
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
    fn aligned_presets_build_and_give_finite_wrist_relative_joints() {
        for name in ["small-aligned", "tiny-aligned"] {
            let c = HandPoseConfig::preset(name).unwrap();
            c.check().unwrap();
            let dev = Device::flex();
            let net = HandPoseNet::new(&c, &dev);
            let x =
                Tensor::<4>::random([2, 3, c.crop, c.crop], Distribution::Normal(0.0, 1.0), &dev);
            let h = Tensor::<1>::from_data(TensorData::new(vec![0.3f32, 0.2], [2]), &dev);
            let out = net.forward(x, h);
            assert_eq!(out.joints.dims(), [2, 21, 3]);
            let j = out.joints.into_data().try_to_vec::<f32>().unwrap();
            for b in 0..2 {
                assert!(
                    j[b * 63..b * 63 + 3].iter().all(|v| *v == 0.0),
                    "wrist at origin"
                );
            }
            // |x| ≤ (m + h·dz)·1 + m with m ≤ extent_max, |dz| ≤ range.
            let a = c.aligned.as_ref().unwrap();
            let bound = 2.0 * a.extent_max_m + 0.3 * c.range_m;
            assert!(j
                .iter()
                .all(|v| v.is_finite() && f64::from(v.abs()) <= bound));
            let xy = out
                .crop_xy
                .unwrap()
                .into_data()
                .try_to_vec::<f32>()
                .unwrap();
            assert!(xy.iter().all(|v| v.abs() <= 1.0));
            let s = out.spread.into_data().try_to_vec::<f32>().unwrap();
            let flat = c.flat_spread();
            for b in 0..2 {
                assert_eq!(s[b * 21], 0.0, "the wrist's spread");
                for v in &s[b * 21 + 1..(b + 1) * 21] {
                    assert!(
                        (f64::from(*v) - flat).abs() < 0.3 * flat,
                        "{name}: spread {v} vs flat {flat}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_aligned_size_formula_counts_the_modules_weights() {
        let c = HandPoseConfig::preset("small-aligned").unwrap();
        let net = HandPoseNet::new(&c, &Device::flex());
        let a = c.aligned.as_ref().unwrap();
        let (weights, _) = size(&c);
        let bn: usize = 4 * (c.stem + 3 * c.stages.iter().sum::<usize>() + a.channels);
        let biases =
            c.reduce + c.hidden + HAND_JOINTS * c.bins + a.channels * c.stages.len() + HAND_JOINTS;
        assert_eq!(net.num_params(), weights + bn + biases);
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
    fn the_flat_spread_is_that_of_uniform_grids() {
        // Metric heatmaps, 3 bins at −r, 0, r: variance 2r²/3 per axis, three axes.
        let mut c = HandPoseConfig::preset("tiny").unwrap();
        c.bins = 3;
        let r = c.range_m;
        assert!((c.flat_spread() - (3.0 * 2.0 * r * r / 3.0f64).sqrt()).abs() < 1e-12);
        // Pixel-aligned on an 8-pixel crop: 2×2 heatmap cells of 4 pixels, centred on pixels
        // 1.5 and 5.5, i.e. crop coordinates ±(1 − 2·1.5/7) = ±4/7: variance 16/49 per axis,
        // two axes at the middle half-width m, plus one depth axis of 3 bins.
        c.crop = 8;
        c.aligned = Some(AlignedHead {
            channels: 2,
            extent_min_m: 0.1,
            extent_max_m: 0.3,
        });
        let m = 0.2;
        let want = (2.0 * 16.0 / 49.0 * m * m + 2.0 * r * r / 3.0f64).sqrt();
        assert!(
            (c.flat_spread() - want).abs() < 1e-12,
            "{} vs {want}",
            c.flat_spread()
        );
    }

    #[test]
    fn aligned_joints_recover_a_hand_from_its_projections_and_depths() {
        // A hand placed in the crop frame, projected independently: crop coordinates
        // (q_x, q_y)/(q_z h), depths relative to the wrist, m = z₀ h. The head's geometry
        // must give back q − q₀.
        let dev = Device::flex();
        let h = 0.31f64;
        let q: Vec<[f64; 3]> = vec![
            [0.02, -0.01, 0.42],
            [0.07, 0.03, 0.45],
            [-0.05, 0.08, 0.38],
            [0.11, -0.06, 0.51],
        ];
        let j = q.len();
        let xy: Vec<f32> = q
            .iter()
            .flat_map(|p| [(p[0] / p[2] / h) as f32, (p[1] / p[2] / h) as f32])
            .collect();
        let dz: Vec<f32> = q.iter().map(|p| (p[2] - q[0][2]) as f32).collect();
        let m = (q[0][2] * h) as f32;
        let out = aligned_joints(
            Tensor::<1>::from_data(TensorData::new(xy, [j * 2]), &dev).reshape([1, j, 2]),
            Tensor::<1>::from_data(TensorData::new(dz, [j]), &dev).reshape([1, j]),
            Tensor::<1>::from_data(TensorData::new(vec![m], [1]), &dev).reshape([1, 1]),
            Tensor::<1>::from_data(TensorData::new(vec![h as f32], [1]), &dev).reshape([1, 1]),
        );
        let got = out.into_data().try_to_vec::<f32>().unwrap();
        for (n, p) in q.iter().enumerate() {
            for k in 0..3 {
                let want = p[k] - q[0][k];
                let v = f64::from(got[n * 3 + k]);
                assert!((v - want).abs() < 1e-6, "joint {n} axis {k}: {v} vs {want}");
            }
        }
    }

    #[test]
    fn aligned_heatmap_peaks_land_on_their_crop_coordinates() {
        // A heatmap that is one sharp peak at cell (i, j) must give that cell's centre pixel
        // k·i + (k − 1)/2 in crop coordinates 2·pixel/(crop − 1) − 1.
        let dev = Device::flex();
        let (crop, side) = (64, 16);
        let mut logits = vec![0f32; 2 * side * side];
        logits[3 * side + 5] = 60.0; // joint 0: row 3, column 5
        logits[side * side + 15 * side] = 60.0; // joint 1: row 15, column 0
        let t = Tensor::<1>::from_data(TensorData::new(logits, [2 * side * side]), &dev)
            .reshape([1, 2, side, side]);
        let (xy, var) = soft_argmax_crop(t, crop);
        let xy = xy.into_data().try_to_vec::<f32>().unwrap();
        let at = |cell: f64| 2.0 * (4.0 * cell + 1.5) / 63.0 - 1.0;
        let want = [at(5.0), at(3.0), at(0.0), at(15.0)];
        for (g, w) in xy.iter().zip(want) {
            assert!((f64::from(*g) - w).abs() < 1e-5, "{xy:?} vs {want:?}");
        }
        assert!(var
            .into_data()
            .try_to_vec::<f32>()
            .unwrap()
            .iter()
            .all(|v| *v < 1e-6));
    }

    #[test]
    fn an_aligned_network_takes_a_metric_networks_backbone_and_keeps_its_own_head() {
        let dev = Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let metric = HandPoseNet::new(&HandPoseConfig::preset("tiny").unwrap(), &dev);
        let w = dir.path().join("metric.safetensors");
        crate::train::save_weights(&metric, &w).unwrap();
        let aligned_config = HandPoseConfig::preset("tiny-aligned").unwrap();
        let fresh = HandPoseNet::new(&aligned_config, &dev);
        let heatmaps = |n: &HandPoseNet| {
            let maps = n.aligned.as_ref().unwrap();
            maps.heatmaps.weight.val().into_data()
        };
        let out_before = fresh.out.weight.val().into_data();
        let heat_before = heatmaps(&fresh);
        let loaded = fresh.with_backbone_from(&w).unwrap();
        assert_eq!(
            loaded.stem.conv.weight.val().into_data(),
            metric.stem.conv.weight.val().into_data()
        );
        assert_eq!(
            loaded.fc.weight.val().into_data(),
            metric.fc.weight.val().into_data()
        );
        assert_eq!(loaded.out.weight.val().into_data(), out_before);
        assert_eq!(heatmaps(&loaded), heat_before);
        // Another backbone (wider stages): refused.
        let mut other = HandPoseConfig::preset("tiny").unwrap();
        other.stages = vec![16];
        let w2 = dir.path().join("other.safetensors");
        crate::train::save_weights(&HandPoseNet::new(&other, &dev), &w2).unwrap();
        assert!(HandPoseNet::new(&aligned_config, &dev)
            .with_backbone_from(&w2)
            .is_err());
    }

    #[test]
    fn a_presence_head_starts_afresh_on_a_network_without_one() {
        let dev = Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let plain_config = HandPoseConfig::preset("tiny").unwrap();
        let plain = HandPoseNet::new(&plain_config, &dev);
        let w = dir.path().join("plain.safetensors");
        crate::train::save_weights(&plain, &w).unwrap();
        let mut config = plain_config.clone();
        config.presence = true;
        let fresh = HandPoseNet::new(&config, &dev);
        let head = |n: &HandPoseNet| n.presence.as_ref().unwrap().weight.val().into_data();
        let head_before = head(&fresh);
        let (loaded, grown) = fresh.with_weights_from(&w).unwrap();
        assert_eq!(grown, 0);
        assert_eq!(head(&loaded), head_before);
        for (a, b) in [
            (&loaded.out.weight, &plain.out.weight),
            (&loaded.fc.weight, &plain.fc.weight),
        ] {
            assert_eq!(a.val().into_data(), b.val().into_data());
        }
        // Same joints as the file's network; the presence logits come on top.
        let x = Tensor::<4>::ones([1, 3, 32, 32], &dev);
        let h = Tensor::<1>::ones([1], &dev).mul_scalar(0.3);
        let (a, b) = (loaded.forward(x.clone(), h.clone()), plain.forward(x, h));
        assert_eq!(a.joints.into_data(), b.joints.into_data());
        assert_eq!(a.presence.unwrap().dims(), [1, PRESENCE_LOGITS]);
        assert!(b.presence.is_none());
        // A file of another configuration is refused, naming what it lacks.
        let aligned = HandPoseNet::new(&HandPoseConfig::preset("tiny-aligned").unwrap(), &dev);
        let e = aligned.with_weights_from(&w).expect_err("refused");
        assert!(e.contains("out") || e.contains("aligned"), "{e}");
    }

    #[test]
    fn a_deeper_network_grown_from_a_shallow_one_predicts_what_it_did() {
        let dev = Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let mut shallow_config = HandPoseConfig::preset("tiny").unwrap();
        shallow_config.presence = true;
        let shallow = HandPoseNet::new(&shallow_config, &dev);
        let w = dir.path().join("shallow.safetensors");
        crate::train::save_weights(&shallow, &w).unwrap();
        let mut deep_config = shallow_config.clone();
        deep_config.blocks = 3;
        let text = serde_json::to_string(&deep_config).unwrap();
        assert!(text.contains("\"blocks\":3"), "{text}");
        assert!(!serde_json::to_string(&shallow_config)
            .unwrap()
            .contains("blocks"));
        let x = Tensor::<4>::from_data(
            TensorData::new(
                (0..3 * 32 * 32)
                    .map(|i| ((i * 37 % 101) as f32 / 101.0 - 0.5) * 2.0)
                    .collect::<Vec<f32>>(),
                [1, 3, 32, 32],
            ),
            &dev,
        );
        let h = Tensor::<1>::ones([1], &dev).mul_scalar(0.3);
        let outputs = |n: &HandPoseNet| {
            let o = n.forward(x.clone(), h.clone());
            let mut v = o.joints.into_data().try_to_vec::<f32>().unwrap();
            v.extend(o.presence.unwrap().into_data().try_to_vec::<f32>().unwrap());
            v
        };
        let want = outputs(&shallow);
        let largest = |v: &[f32]| {
            v.iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max)
        };
        // Left at their random start the new blocks change the stages' features (not always
        // the outputs: a random network's fully connected ReLU can be dead for this input) …
        let features = |n: &HandPoseNet| {
            let mut f = relu(n.stem.forward(x.clone()));
            for st in &n.stages {
                f = st.forward(f);
            }
            f.into_data().try_to_vec::<f32>().unwrap()
        };
        let feature_change = |n: &HandPoseNet| {
            features(n)
                .iter()
                .zip(&features(&shallow))
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max)
        };
        let fresh = HandPoseNet::new(&deep_config, &dev);
        assert_eq!(fresh.stages[0].more.len(), 2);
        let (random, _) = HandPoseNet::new(&deep_config, &dev)
            .load_modules(&w, &ALL_MODULES)
            .unwrap();
        let moved = feature_change(&random);
        assert!(moved > 1e-3, "{moved}");
        // … as identities they do not: two per stage.
        let (grown, n) = fresh.with_weights_from(&w).unwrap();
        assert_eq!(n, 2 * deep_config.stages.len());
        assert!(feature_change(&grown) < 1e-6);
        assert!(
            largest(&outputs(&grown)) < 1e-6,
            "{}",
            largest(&outputs(&grown))
        );
        // With a gain on the new blocks, too.
        let mut gained_config = deep_config.clone();
        gained_config.block_gain = 10.0;
        let (gained, _) = HandPoseNet::new(&gained_config, &dev)
            .with_weights_from(&w)
            .unwrap();
        assert!(largest(&outputs(&gained)) < 1e-6);
        gained_config.block_gain = -1.0;
        assert!(gained_config.check().unwrap_err().contains("block_gain"));
        // The size formula counts the extra blocks' convolutions.
        let extra: usize = deep_config.stages.iter().map(|c| 2 * 2 * c * c * 9).sum();
        assert_eq!(size(&deep_config).0, size(&shallow_config).0 + extra);
    }

    #[test]
    fn bad_sizes_are_refused() {
        let mut c = HandPoseConfig::preset("small").unwrap();
        c.crop = 70;
        assert!(c.check().unwrap_err().contains("multiple of 16"));
    }
}
