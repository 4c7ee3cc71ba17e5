//! The hand detector: 2D keypoints of both hands (21 + 21, MANO order) and whether each hand
//! is in view, from the same normalised 256² fisheye input as the body network (§4.1).
//!
//! A small residual CNN (the stages of the hand-pose network) with a feature-pyramid head: the
//! coarsest map is upsampled (nearest) and added to 1×1 projections of the finer stages until
//! the heatmap side, then a 3×3 convolution and a 1×1 to 42 heatmaps. One softmax per heatmap
//! and its expectation give the keypoint (integral regression, trained on the pixel error
//! directly, where the original trains HRNet-W32 on Gaussian target heatmaps); the softmax's
//! spread is the keypoint's uncertainty. Unlike the original, a second head — global average
//! pool of the coarsest map → linear → 2 logits — says whether each hand is in view (inside the
//! image circle and at least 7 of its 21 joints unoccluded), so that a hidden hand is flagged
//! instead of cropped.
//!
//! Keypoints come out in input pixels (pixel-index coordinates of the 256² input: pixel `x`
//! spans `[x − ½, x + ½]`); `Preprocess::input_transform().inverse` maps them to the
//! calibrated image. A heatmap cell of stride s covers input pixels `[s·i, s·i + s)`, so its
//! centre is `s·i + (s − 1)/2` — exact, where the original's `u = 16·x̂ + 128` sits (s − 1)/2
//! input pixels off (docs/differences-from-reference.md).

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::activation::{relu, sigmoid, softmax};
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use super::in_view_calibration::InViewCalibration;
pub use super::pose_net::expect_on_grid;
use super::pose_net::{top_down, ConvBn, Stage, HAND_JOINTS};
use crate::config::INPUT_SIDE;

fn default_stem_stride() -> usize {
    2
}

/// Heatmaps of the detector: left hand's 21 joints, then the right hand's.
pub const DETECTOR_KEYPOINTS: usize = 2 * HAND_JOINTS;

/// Architecture of the hand detector (presets `crates/nets/presets/hand-detector-*.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandDetectorConfig {
    /// Channels of the stem.
    pub stem: usize,
    /// Stride of the stem: 2 = a 3×3 convolution (256² → 128²), 4 = a 4×4 "patchify"
    /// convolution (256² → 64²), which spares the network its two most expensive resolutions.
    #[serde(default = "default_stem_stride")]
    pub stem_stride: usize,
    /// Output channels per stage; each halves the resolution and adds one residual block.
    pub stages: Vec<usize>,
    /// Channels of the pyramid head.
    pub head: usize,
    /// Side of the heatmaps: the side of one of the stages' outputs (the original: 64).
    pub heatmap_side: usize,
    /// What the in-view head looks at.
    #[serde(default)]
    pub in_view_head: InViewHead,
    /// The in-view logits' calibration, fitted on held-out frames after training
    /// (`egomocap train calibrate-detector`); absent = the plain sigmoid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub in_view_calibration: Option<InViewCalibration>,
    /// Side of a hand's crop box over the larger side of these weights' keypoints' bounding
    /// box, chosen on held-out frames after training (docs/hands.md: a detector's keypoints
    /// huddle together where it sees a hand poorly, so its boxes come out small); absent = the
    /// original's 1.3 (`egomocap_geometry::HAND_BOX_ENLARGE`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub box_enlarge: Option<f64>,
}

/// The in-view head's input.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InViewHead {
    /// The coarsest feature map, average-pooled over the whole image.
    #[default]
    Global,
    /// Also each hand's own features: the pyramid head's map pooled with the hand's mean
    /// keypoint softmax as weights (held fixed: the flag does not move the keypoints), so the
    /// flag looks where the hand is.
    HandPooled,
    /// Per joint: a visibility map (a 1×1 convolution of the pyramid head's map, one channel
    /// per keypoint) read at the joint's own softmax (held fixed), trained on the 42 per-joint
    /// visibility labels; a hand's flag is then the soft count of its visible joints against
    /// the label's threshold: logit = Σⱼ σ(vⱼ) − (7 − ½).
    JointMaps,
}

/// The soft visible-joint count at which a hand's in-view logit is 0 (the label counts a hand
/// in view from `egomocap_synth::hand_crops::MIN_VISIBLE_JOINTS` = 7 joints on).
pub const IN_VIEW_SOFT_COUNT: f64 = 6.5;

impl HandDetectorConfig {
    /// A named preset (`small`, `paper`; `tiny` for tests and smoke runs).
    pub fn preset(name: &str) -> Option<Self> {
        let text = match name {
            "small" => include_str!("../../presets/hand-detector-small.json"),
            "paper" => include_str!("../../presets/hand-detector-paper.json"),
            "tiny" => include_str!("../../presets/hand-detector-tiny.json"),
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

    /// Sides of the stages' outputs, finest first.
    pub fn stage_sides(&self) -> Vec<usize> {
        let first = INPUT_SIDE / self.stem_stride.max(1) / 2;
        (0..self.stages.len()).map(|i| first >> i).collect()
    }

    /// How many stages the head climbs back (0 = heatmaps at the coarsest stage's side).
    fn levels(&self) -> usize {
        let sides = self.stage_sides();
        sides
            .iter()
            .rev()
            .position(|&s| s == self.heatmap_side)
            .expect("checked")
    }

    /// Probabilities that each hand is in view from the raw in-view logits `(B, 2)` (row
    /// major: left, right per image), through the calibration when there is one.
    pub fn in_view_probabilities(&self, logits: &[f32]) -> Vec<f32> {
        let identity = InViewCalibration::identity();
        let c = self.in_view_calibration.as_ref().unwrap_or(&identity);
        logits
            .iter()
            .enumerate()
            .map(|(k, &z)| c.probability(k % 2, z))
            .collect()
    }

    /// Whether the sizes fit together.
    pub fn check(&self) -> Result<(), String> {
        if self.stages.is_empty() || self.stages.len() > 6 {
            return Err("the detector needs 1 to 6 stages".into());
        }
        if ![2, 4].contains(&self.stem_stride) {
            return Err(format!("stem_stride {} must be 2 or 4", self.stem_stride));
        }
        if [self.stem, self.head].contains(&0) || self.stages.contains(&0) {
            return Err("every width must be ≥ 1".into());
        }
        if let Some(c) = &self.in_view_calibration {
            let ok = |v: &[f64; 2]| v.iter().all(|x| x.is_finite());
            if !ok(&c.scale) || !ok(&c.bias) || c.scale.contains(&0.0) {
                return Err(format!(
                    "in_view_calibration: scale {:?} and bias {:?} must be finite, scale non-zero",
                    c.scale, c.bias
                ));
            }
        }
        if let Some(e) = self.box_enlarge {
            if !(e.is_finite() && e > 0.0) {
                return Err(format!("box_enlarge {e} must be a positive number"));
            }
        }
        let sides = self.stage_sides();
        if !sides.contains(&self.heatmap_side) {
            return Err(format!(
                "heatmap_side {} must be the side of a stage's output: one of {sides:?}",
                self.heatmap_side
            ));
        }
        crate::config::check_size(self.estimated_parameters(), "stem, stages and head")
    }

    /// Roughly how many numbers the weights hold, from below: the 3×3 kernels of the stem and
    /// of two convolutions per stage, and the head's (biases and norms left out).
    pub fn estimated_parameters(&self) -> f64 {
        let k = |a: usize, b: usize| 9.0 * a as f64 * b as f64;
        let mut prev = self.stem;
        let mut sum = k(3, self.stem);
        for &s in &self.stages {
            sum += k(prev, s) + k(s, s);
            prev = s;
        }
        sum + k(prev, self.head)
    }
}

/// The network's weights.
#[derive(Module, Debug)]
pub struct HandDetectorNet {
    stem: Stem,
    stages: Vec<Stage>,
    /// 1×1 projections of the stages the head uses, coarsest first.
    lateral: Vec<Conv2d>,
    smooth: ConvBn,
    heatmaps: Conv2d,
    in_view: Linear,
    /// `InViewHead::HandPooled`.
    hand_pooled: bool,
    /// `InViewHead::JointMaps`: the per-keypoint visibility maps.
    visibility: Option<Conv2d>,
}

/// The first layer: a 3×3 stride-2 convolution or a 4×4 stride-4 one, then BatchNorm.
#[derive(Module, Debug)]
struct Stem {
    conv: Conv2d,
    norm: BatchNorm,
}

impl Stem {
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.norm.forward(self.conv.forward(x))
    }
}

/// A forward pass's results for B images.
#[derive(Debug, Clone)]
pub struct HandDetectorOut {
    /// Keypoints in input pixels `(x, y)`, `(B, 42, 2)`: left hand 0–20, right hand 21–41.
    pub keypoints: Tensor<3>,
    /// `sqrt(var x + var y)` of each heatmap's softmax, input pixels, `(B, 42)`.
    pub spread: Tensor<2>,
    /// Logits of "this hand is in view", `(B, 2)`: left, right.
    pub in_view_logits: Tensor<2>,
    /// Logits of "this joint is visible", `(B, 42)` (`InViewHead::JointMaps` only).
    pub joint_visible_logits: Option<Tensor<2>>,
    /// The heatmap logits, `(B, 42, H, W)`.
    pub heatmaps: Tensor<4>,
}

impl HandDetectorOut {
    /// Probabilities that each hand is in view, `(B, 2)`, uncalibrated (the plain sigmoid of
    /// the logits; `HandDetectorConfig::in_view_probabilities` applies the calibration).
    pub fn in_view(&self) -> Tensor<2> {
        sigmoid(self.in_view_logits.clone())
    }
}

impl HandDetectorNet {
    /// Fresh weights for `config` on `device`.
    pub fn new(config: &HandDetectorConfig, device: &Device) -> Self {
        let mut cin = config.stem;
        let stages: Vec<Stage> = config
            .stages
            .iter()
            .map(|&c| {
                let s = Stage::new(cin, c, device);
                cin = c;
                s
            })
            .collect();
        let lateral = (0..=config.levels())
            .map(|k| {
                let c = config.stages[config.stages.len() - 1 - k];
                Conv2dConfig::new([c, config.head], [1, 1]).init(device)
            })
            .collect();
        let (k, pad) = if config.stem_stride == 4 {
            (4, 0)
        } else {
            (3, 1)
        };
        let stem = Stem {
            conv: Conv2dConfig::new([3, config.stem], [k, k])
                .with_stride([config.stem_stride; 2])
                .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
                .with_bias(false)
                .init(device),
            norm: BatchNormConfig::new(config.stem).init(device),
        };
        HandDetectorNet {
            stem,
            stages,
            lateral,
            smooth: ConvBn::new(config.head, config.head, 1, device),
            heatmaps: Conv2dConfig::new([config.head, DETECTOR_KEYPOINTS], [1, 1]).init(device),
            in_view: LinearConfig::new(
                match config.in_view_head {
                    InViewHead::Global | InViewHead::JointMaps => cin,
                    InViewHead::HandPooled => cin + 2 * config.head,
                },
                2,
            )
            .init(device),
            hand_pooled: config.in_view_head == InViewHead::HandPooled,
            visibility: (config.in_view_head == InViewHead::JointMaps)
                .then(|| Conv2dConfig::new([config.head, DETECTOR_KEYPOINTS], [1, 1]).init(device)),
        }
    }

    /// Normalised inputs `(B, 3, 256, 256)` (as the body network's, before tokenisation) →
    /// keypoints and in-view logits.
    pub fn forward(&self, x: Tensor<4>) -> HandDetectorOut {
        let mut x = relu(self.stem.forward(x));
        let mut feats = Vec::with_capacity(self.stages.len());
        for s in &self.stages {
            x = s.forward(x);
            feats.push(x.clone());
        }
        let [b, c, _, _] = x.dims();
        let pooled: Tensor<2> = x.mean_dim(2).mean_dim(3).reshape([b, c]);
        let y = relu(self.smooth.forward(relu(top_down(&feats, &self.lateral))));
        let logits = self.heatmaps.forward(y.clone());
        let (keypoints, spread) = soft_argmax_2d(logits.clone());
        let [_, ch, h, w] = y.dims();
        // Each keypoint's softmax, held fixed: the in-view heads look where the keypoints are
        // without moving them.
        let fixed = || {
            softmax(
                logits
                    .clone()
                    .detach()
                    .reshape([b, DETECTOR_KEYPOINTS, h * w]),
                2,
            )
        };
        let (in_view_logits, joint_visible_logits) = if let Some(vis) = &self.visibility {
            let maps: Tensor<3> = vis.forward(y).reshape([b, DETECTOR_KEYPOINTS, h * w]);
            let joints: Tensor<2> = (maps * fixed()).sum_dim(2).reshape([b, DETECTOR_KEYPOINTS]);
            let count = |first: usize| -> Tensor<2> {
                sigmoid(joints.clone().narrow(1, first, HAND_JOINTS))
                    .sum_dim(1)
                    .sub_scalar(IN_VIEW_SOFT_COUNT)
            };
            (
                Tensor::cat(vec![count(0), count(HAND_JOINTS)], 1),
                Some(joints),
            )
        } else if self.hand_pooled {
            let p = fixed();
            let flat: Tensor<3> = y.reshape([b, ch, h * w]);
            let hand = |first: usize| -> Tensor<2> {
                let weights: Tensor<3> = p.clone().narrow(1, first, HAND_JOINTS).mean_dim(1);
                (flat.clone() * weights).sum_dim(2).reshape([b, ch])
            };
            let x = Tensor::cat(vec![pooled, hand(0), hand(HAND_JOINTS)], 1);
            (self.in_view.forward(x), None)
        } else {
            (self.in_view.forward(pooled), None)
        };
        HandDetectorOut {
            keypoints,
            spread,
            in_view_logits,
            joint_visible_logits,
            heatmaps: logits,
        }
    }
}

/// One softmax per heatmap of `logits` `(B, K, H, W)` and its expectation, in input pixels
/// (stride `256 / W`): keypoints `(B, K, 2)` as `(x, y)` and spreads `(B, K)`.
pub fn soft_argmax_2d(logits: Tensor<4>) -> (Tensor<3>, Tensor<2>) {
    let [b, k, h, w] = logits.dims();
    debug_assert_eq!(h, w, "square heatmaps");
    let (gx, gy) = cell_centres(w, &logits.device());
    let (mean, var) = expect_on_grid(logits, gx, gy);
    (mean, var.reshape([b, k]).add_scalar(1e-12).sqrt())
}

/// Input-pixel positions `(x, y)` of the cell centres of a `side × side` heatmap, each `(1, 1,
/// side²)` in row-major cell order.
pub fn cell_centres(side: usize, device: &Device) -> (Tensor<3>, Tensor<3>) {
    let stride = INPUT_SIDE as f64 / side as f64;
    let offset = (stride - 1.0) / 2.0;
    let n = side * side;
    let xs: Vec<f32> = (0..n)
        .map(|i| ((i % side) as f64 * stride + offset) as f32)
        .collect();
    let ys: Vec<f32> = (0..n)
        .map(|i| ((i / side) as f64 * stride + offset) as f32)
        .collect();
    let t =
        |v: Vec<f32>| Tensor::<1>::from_data(TensorData::new(v, [n]), device).reshape([1, 1, n]);
    (t(xs), t(ys))
}

/// Parameters (convolution and linear weights) and multiply-adds per image of a configuration.
pub fn size(config: &HandDetectorConfig) -> (usize, f64) {
    let conv = |cin: usize, cout: usize, k: usize, side: usize| {
        (
            cin * cout * k * k,
            (cin * cout * k * k * side * side) as f64,
        )
    };
    let k = if config.stem_stride == 4 { 4 } else { 3 };
    let mut total = conv(3, config.stem, k, INPUT_SIDE / config.stem_stride);
    let mut add = |(p, m): (usize, f64)| {
        total.0 += p;
        total.1 += m;
    };
    let sides = config.stage_sides();
    let mut cin = config.stem;
    for (&c, &side) in config.stages.iter().zip(&sides) {
        add(conv(cin, c, 3, side));
        add(conv(c, c, 3, side));
        add(conv(c, c, 3, side));
        cin = c;
    }
    let n = config.stages.len();
    for k in 0..=config.levels() {
        add(conv(
            config.stages[n - 1 - k],
            config.head,
            1,
            sides[n - 1 - k],
        ));
    }
    let hs = config.heatmap_side;
    add(conv(config.head, config.head, 3, hs));
    add(conv(config.head, DETECTOR_KEYPOINTS, 1, hs));
    let in_view_inputs = match config.in_view_head {
        InViewHead::Global | InViewHead::JointMaps => cin,
        InViewHead::HandPooled => cin + 2 * config.head,
    };
    add((in_view_inputs * 2, (in_view_inputs * 2) as f64));
    if config.in_view_head == InViewHead::JointMaps {
        add(conv(config.head, DETECTOR_KEYPOINTS, 1, hs));
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn presets_build_and_put_keypoints_inside_the_input() {
        for name in ["small", "paper", "tiny"] {
            let c = HandDetectorConfig::preset(name).unwrap();
            c.check().unwrap();
            let dev = Device::flex();
            let net = HandDetectorNet::new(&c, &dev);
            let (estimate, built) = (c.estimated_parameters(), net.num_params() as f64);
            assert!(
                estimate <= built && estimate > 0.5 * built,
                "{name}: {estimate} vs {built}"
            );
            let x = Tensor::<4>::random([1, 3, 256, 256], Distribution::Normal(0.0, 1.0), &dev);
            let out = net.forward(x);
            assert_eq!(out.keypoints.dims(), [1, 42, 2], "{name}");
            assert_eq!(out.in_view_logits.dims(), [1, 2]);
            let k = out.keypoints.into_data().try_to_vec::<f32>().unwrap();
            assert!(k
                .iter()
                .all(|v| v.is_finite() && (-0.5..=255.5).contains(v)));
            let p = out.in_view_logits.into_data().try_to_vec::<f32>().unwrap();
            assert!(p.iter().all(|v| v.is_finite()));
        }
    }

    /// The `tiny` preset with another in-view head, and its output for two random images.
    fn tiny_with(head: InViewHead) -> (HandDetectorConfig, HandDetectorNet, HandDetectorOut) {
        let mut c = HandDetectorConfig::preset("tiny").unwrap();
        c.in_view_head = head;
        let dev = Device::flex();
        let net = HandDetectorNet::new(&c, &dev);
        let x = Tensor::<4>::random([2, 3, 256, 256], Distribution::Normal(0.0, 1.0), &dev);
        let out = net.forward(x);
        (c, net, out)
    }

    /// [`size`]'s weights plus BatchNorm's four vectors per layer and the biases of the
    /// lateral convolutions, the in-view linear and `keypoint_convs` 42-channel convolutions.
    fn expected_params(c: &HandDetectorConfig, keypoint_convs: usize) -> usize {
        let bn = 4 * (c.stem + 3 * c.stages.iter().sum::<usize>() + c.head);
        let biases = (c.levels() + 1) * c.head + keypoint_convs * DETECTOR_KEYPOINTS + 2;
        size(c).0 + bn + biases
    }

    #[test]
    fn the_joint_maps_head_counts_visible_joints_into_the_hand_flag() {
        let (c, net, out) = tiny_with(InViewHead::JointMaps);
        let joints = out.joint_visible_logits.unwrap();
        assert_eq!(joints.dims(), [2, 42]);
        let v = joints.into_data().try_to_vec::<f32>().unwrap();
        let flags = out.in_view_logits.into_data().try_to_vec::<f32>().unwrap();
        for i in 0..2 {
            for h in 0..2 {
                let count: f64 = (0..21)
                    .map(|j| 1.0 / (1.0 + (-f64::from(v[i * 42 + h * 21 + j])).exp()))
                    .sum();
                let got = f64::from(flags[i * 2 + h]);
                assert!((got - (count - 6.5)).abs() < 1e-4, "{got} vs {count}");
            }
        }
        assert_eq!(net.num_params(), expected_params(&c, 2));
        let text = serde_json::to_string(&c).unwrap();
        assert!(text.contains("\"joint-maps\""), "{text}");
    }

    #[test]
    fn the_hand_pooled_in_view_head_runs_and_counts_its_weights() {
        let (c, net, out) = tiny_with(InViewHead::HandPooled);
        assert_eq!(out.in_view_logits.dims(), [2, 2]);
        assert_eq!(net.num_params(), expected_params(&c, 1));
        // Existing configuration files without the field keep the global head.
        let old: HandDetectorConfig =
            serde_json::from_str(r#"{"stem":4,"stages":[8,8],"head":8,"heatmap_side":32}"#)
                .unwrap();
        assert_eq!(old.in_view_head, InViewHead::Global);
        assert_eq!(old.in_view_calibration, None);
        assert_eq!(old.box_enlarge, None);
    }

    #[test]
    fn a_box_enlargement_in_the_configuration_is_checked_and_round_trips() {
        let mut c = HandDetectorConfig::preset("tiny").unwrap();
        c.box_enlarge = Some(1.7);
        c.check().unwrap();
        let text = serde_json::to_string(&c).unwrap();
        assert!(text.contains("\"box_enlarge\":1.7"), "{text}");
        assert_eq!(
            serde_json::from_str::<HandDetectorConfig>(&text).unwrap(),
            c
        );
        for bad in [0.0, -1.3, f64::INFINITY] {
            c.box_enlarge = Some(bad);
            assert!(c.check().unwrap_err().contains("box_enlarge"), "{bad}");
        }
    }

    #[test]
    fn a_calibration_in_the_configuration_maps_each_hands_logits_and_round_trips() {
        let mut c = HandDetectorConfig::preset("tiny").unwrap();
        // Without one: the plain sigmoid.
        let p = c.in_view_probabilities(&[0.0, 2.0]);
        assert!(
            (p[0] - 0.5).abs() < 1e-6 && (p[1] - 0.880_797).abs() < 1e-5,
            "{p:?}"
        );
        c.in_view_calibration = Some(InViewCalibration {
            scale: [2.0, 0.5],
            bias: [-1.0, 0.5],
            fitted_on: "test".into(),
        });
        // Left σ(2·1 − 1) = σ(1), right σ(0.5·1 + 0.5) = σ(1); the second image likewise.
        let p = c.in_view_probabilities(&[1.0, 1.0, 0.5, -1.0]);
        let s1 = 1.0 / (1.0 + (-1.0f32).exp());
        for (got, want) in p.iter().zip([s1, s1, 0.5, 0.5]) {
            assert!((got - want).abs() < 1e-6, "{p:?}");
        }
        let text = serde_json::to_string(&c).unwrap();
        let back: HandDetectorConfig = serde_json::from_str(&text).unwrap();
        assert_eq!(back, c);
        c.in_view_calibration.as_mut().unwrap().scale[1] = 0.0;
        assert!(c.check().unwrap_err().contains("in_view_calibration"));
    }

    #[test]
    fn soft_argmax_finds_the_cell_centres_of_a_peak() {
        // A sharp peak in cell (row 3, column 5) of an 8×8 map: stride 32, centre 32·5 + 15.5.
        let mut v = vec![0f32; 2 * 64];
        v[3 * 8 + 5] = 60.0;
        // Second map flat: expectation at the map centre, spread of a uniform grid.
        let logits = Tensor::<1>::from_data(TensorData::new(v, [128]), &Device::flex())
            .reshape([1, 2, 8, 8]);
        let (k, s) = soft_argmax_2d(logits);
        let k = k.into_data().try_to_vec::<f32>().unwrap();
        let s = s.into_data().try_to_vec::<f32>().unwrap();
        assert!(
            (k[0] - 175.5).abs() < 1e-3 && (k[1] - 111.5).abs() < 1e-3,
            "{k:?}"
        );
        assert!(s[0] < 1e-2);
        assert!((k[2] - 127.5).abs() < 1e-3 && (k[3] - 127.5).abs() < 1e-3);
        // Uniform over 8 centres spaced 32 apart: variance 32²·(8² − 1)/12 per axis.
        let want = (2.0 * 32f32.powi(2) * 63.0 / 12.0).sqrt();
        assert!((s[1] - want).abs() < 1e-2 * want, "{} vs {want}", s[1]);
    }

    #[test]
    fn the_size_formula_counts_the_modules_weights() {
        let c = HandDetectorConfig::preset("small").unwrap();
        let net = HandDetectorNet::new(&c, &Device::flex());
        let (weights, _) = size(&c);
        // Plus BatchNorm's four vectors per ConvBn and the biases of the 1×1s and the linear.
        let bn = 4 * (c.stem + 3 * c.stages.iter().sum::<usize>() + c.head);
        let levels = c.levels() + 1;
        let biases = levels * c.head + DETECTOR_KEYPOINTS + 2;
        assert_eq!(net.num_params(), weights + bn + biases);
    }

    #[test]
    fn a_heatmap_side_between_stages_is_refused() {
        let mut c = HandDetectorConfig::preset("small").unwrap();
        c.heatmap_side = 48;
        assert!(c.check().unwrap_err().contains("heatmap_side 48"));
    }
}
