//! Network presets (JSON): the paper's ViT-B FisheyeViT with a 15×64×64×64 heatmap, a `small`
//! one that trains on a 2-core CPU, the two ablations of the paper (`plain-vit`, `mlp-head`) and
//! a `tiny` one for tests. Every preset is a [`BodyNetConfig`]; a user may write their own.

use egomocap_geometry::OcamCalib;
use serde::{Deserialize, Serialize};

/// How the image becomes tokens.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum InputConfig {
    /// FisheyeViT: N×N undistorted tangent-plane patches of M×M samples with half-extent l
    /// (reference-method §2.2–2.4).
    Fisheye {
        patches: usize,
        patch_size: usize,
        half_extent: f64,
    },
    /// The `plain-vit` ablation: N×N regular square patches of the distorted 256² input.
    Plain { patches: usize },
}

impl InputConfig {
    /// Patches per side (N).
    pub fn patches(&self) -> usize {
        match *self {
            InputConfig::Fisheye { patches, .. } | InputConfig::Plain { patches } => patches,
        }
    }

    /// Samples per patch side (M): for plain patches the 256² input split N ways.
    pub fn patch_size(&self, input_side: usize) -> usize {
        match *self {
            InputConfig::Fisheye { patch_size, .. } => patch_size,
            InputConfig::Plain { patches } => input_side / patches,
        }
    }

    /// Numbers per token: 3·M².
    pub fn token_len(&self, input_side: usize) -> usize {
        3 * self.patch_size(input_side).pow(2)
    }
}

/// The head on top of the backbone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum HeadConfig {
    /// Pixel-aligned 3D heatmap (§3): ConvTranspose2d(k4, s2, p1, no bias) + BatchNorm + ReLU
    /// per entry of `deconv_channels` (the last must be 15 × `depth_bins`), soft-argmax over
    /// (depth, row, column), fisheye unprojection.
    Heatmap {
        deconv_channels: Vec<usize>,
        depth_bins: usize,
        /// Depth of the last bin's edge: bin z ↦ z · max_depth_m / depth_bins metres.
        max_depth_m: f64,
        /// σ of the reference uncertainty's Gaussian blur, voxels (§3.7 uses 3 on 64³).
        blur_sigma_voxels: f64,
    },
    /// The paper's ablation: flattened features → Linear → ReLU → Linear → 15×3 metres.
    Mlp { hidden: usize },
}

/// A whole body network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyNetConfig {
    pub name: String,
    pub input: InputConfig,
    /// Token width (ViT embedding size).
    pub width: usize,
    /// Transformer blocks.
    pub depth: usize,
    pub heads: usize,
    /// Hidden width of each block's MLP.
    pub mlp: usize,
    /// Drop-path rate of the last block (linear from 0 over the blocks; training only).
    pub drop_path: f64,
    pub head: HeadConfig,
    /// The camera the network was trained with, every parameter kept
    /// ([`egomocap_geometry::OcamRecord`]): that of its training data when it is not the
    /// built-in 01_12 one, which `None` (and a file without the key) stands for. Prediction
    /// uses it for frames whose camera is not given otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<egomocap_geometry::OcamCalib>,
    /// Where FisheyeViT's sampling grid comes from: `None` (every preset) computes it from the
    /// camera (§2.2–2.3); a file name, relative to the folder of the configuration file, reads
    /// the grid an official checkpoint carries (`backbone.fisheye2sphere.patches_2d`, §2.1):
    /// a float32 `.npy` of shape `(N², M, M, 2)` holding grid values `g` (`g_x` then `g_y`),
    /// sampled at 256² input index `(g + 1)/2·255`. Only for the frames of the trained camera;
    /// another camera, and the flip and roll views, get grids computed from the calibration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling_grid: Option<String>,
    /// At inference, accumulate the soft-argmax's normaliser and moments in float64 (and
    /// unproject in float64), as the official network's float64 value: a float32 softmax over
    /// 64³ voxels normalises with a relative error near 2e-4, 0.4 mm at 1 m
    /// (docs/official-checkpoints.md). Off in every preset, whose numbers stay as trained.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub exact_soft_argmax: bool,
}

/// Side of the square network input, pixels (§1.5).
pub const INPUT_SIDE: usize = 256;

/// Body joints predicted.
pub const JOINTS: usize = 15;

/// Why a preset or configuration is unusable.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("unknown preset {0:?}; presets: paper, small, small-deep, plain-vit, mlp-head, tiny (or a path to a JSON file)")]
    UnknownPreset(String),
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

impl BodyNetConfig {
    /// A built-in preset by name.
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        let text = match name {
            "paper" => include_str!("../presets/paper.json"),
            "small" => include_str!("../presets/small.json"),
            "small-deep" => include_str!("../presets/small-deep.json"),
            "plain-vit" => include_str!("../presets/plain-vit.json"),
            "mlp-head" => include_str!("../presets/mlp-head.json"),
            "tiny" => include_str!("../presets/tiny.json"),
            _ => return Err(ConfigError::UnknownPreset(name.into())),
        };
        Self::from_json(text, name)
    }

    /// A preset by name, or a JSON file by path.
    pub fn load(name_or_path: &str) -> Result<Self, ConfigError> {
        match Self::preset(name_or_path) {
            Ok(c) => Ok(c),
            Err(ConfigError::UnknownPreset(_)) if std::path::Path::new(name_or_path).exists() => {
                let text =
                    std::fs::read_to_string(name_or_path).map_err(|e| ConfigError::Invalid {
                        path: name_or_path.into(),
                        message: e.to_string(),
                    })?;
                Self::from_json(&text, name_or_path)
            }
            Err(e) => Err(e),
        }
    }

    /// The camera the network was trained with ([`BodyNetConfig::camera`], else the built-in
    /// 01_12 calibration).
    pub fn trained_camera(&self) -> egomocap_geometry::OcamCalib {
        self.camera
            .clone()
            .unwrap_or_else(egomocap_geometry::OcamCalib::builtin_01_12)
    }

    /// Parses and checks a configuration; `origin` names it in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let c: BodyNetConfig = serde_json::from_str(text).map_err(|e| ConfigError::Invalid {
            path: origin.into(),
            message: e.to_string(),
        })?;
        c.check().map_err(|message| ConfigError::Invalid {
            path: origin.into(),
            message,
        })?;
        Ok(c)
    }

    fn check(&self) -> Result<(), String> {
        if self.width == 0 || self.depth == 0 || self.heads == 0 || self.mlp == 0 {
            return Err("width, depth, heads and mlp must be positive".into());
        }
        if self.width % self.heads != 0 {
            return Err(format!(
                "width {} is not a multiple of heads {}",
                self.width, self.heads
            ));
        }
        if !(0.0..1.0).contains(&self.drop_path) {
            return Err(format!("drop_path {} must be in [0, 1)", self.drop_path));
        }
        let n = self.input.patches();
        if n == 0 || INPUT_SIDE % n != 0 {
            return Err(format!("patches {n} must divide the {INPUT_SIDE}² input"));
        }
        if let InputConfig::Fisheye {
            patch_size,
            half_extent,
            ..
        } = self.input
        {
            if patch_size < 2 || !(half_extent > 0.0 && half_extent.is_finite()) {
                return Err("fisheye patches need patch_size ≥ 2 and half_extent > 0".into());
            }
        }
        if let HeadConfig::Heatmap {
            deconv_channels,
            depth_bins,
            max_depth_m,
            blur_sigma_voxels,
        } = &self.head
        {
            if deconv_channels.last() != Some(&(JOINTS * depth_bins)) {
                return Err(format!(
                    "the last deconvolution must have {JOINTS} × depth_bins = {} channels",
                    JOINTS * depth_bins
                ));
            }
            if !(*max_depth_m > 0.0 && blur_sigma_voxels.is_finite() && *blur_sigma_voxels >= 0.0) {
                return Err("max_depth_m must be positive, blur_sigma_voxels ≥ 0".into());
            }
        }
        check_size(
            self.estimated_parameters(),
            "width, mlp and deconv_channels (the paper preset has 0.09e9)",
        )?;
        if let Some(side) = self.heatmap_side() {
            let voxels = (side as f64).powi(2) * (JOINTS * self.depth_bins_or_1()) as f64;
            if voxels > MAX_HEATMAP_VOXELS {
                return Err(format!(
                    "a {side}² heatmap of {voxels:.3e} voxels per image is more than the \
                     {MAX_HEATMAP_VOXELS:.0e} egomocap builds: fewer deconvolutions"
                ));
            }
        }
        Ok(())
    }

    fn depth_bins_or_1(&self) -> usize {
        match &self.head {
            HeadConfig::Heatmap { depth_bins, .. } => *depth_bins,
            HeadConfig::Mlp { .. } => 1,
        }
    }

    /// Roughly how many numbers the network's weights hold, from below: the patch embedding,
    /// the blocks' attention and MLP matrices and the head's kernels (biases, norms and position
    /// embeddings left out).
    pub fn estimated_parameters(&self) -> f64 {
        let k = self.input.token_len(INPUT_SIDE) as f64;
        let (c, m) = (self.width as f64, self.mlp as f64);
        let blocks = self.depth as f64 * (4.0 * c * c + 2.0 * c * m);
        let head = match &self.head {
            HeadConfig::Heatmap {
                deconv_channels, ..
            } => {
                let mut cin = c;
                let mut sum = 0.0;
                for &cout in deconv_channels {
                    sum += cin * cout as f64 * 16.0;
                    cin = cout as f64;
                }
                sum
            }
            HeadConfig::Mlp { hidden } => {
                let t = self.input.patches().pow(2) as f64;
                t / 4.0 * c * *hidden as f64 + *hidden as f64 * (JOINTS * 3) as f64
            }
        };
        k * c + blocks + head
    }

    /// Forward-pass cost of one image in GFLOP (2 × multiply-adds of the matrix products,
    /// attention and deconvolutions; normalisations, softmax and activations are left out).
    pub fn gflops(&self) -> f64 {
        let t = self.input.patches().pow(2) as f64;
        let k = self.input.token_len(INPUT_SIDE) as f64;
        let (c, m) = (self.width as f64, self.mlp as f64);
        let block = t * c * 3.0 * c + 2.0 * t * t * c + t * c * c + 2.0 * t * c * m;
        let mut macs = t * k * c + self.depth as f64 * block;
        match &self.head {
            HeadConfig::Heatmap {
                deconv_channels, ..
            } => {
                let (mut side, mut cin) = (self.input.patches() as f64, c);
                for &cout in deconv_channels {
                    // Each input pixel scatters a 4×4 kernel to every output channel.
                    macs += side * side * cin * cout as f64 * 16.0;
                    side *= 2.0;
                    cin = cout as f64;
                }
            }
            HeadConfig::Mlp { hidden } => {
                macs += t / 4.0 * c * *hidden as f64 + *hidden as f64 * (JOINTS * 3) as f64;
            }
        }
        2.0 * macs / 1e9
    }

    /// Heatmap side (H = W) for a heatmap head: N doubled per deconvolution.
    pub fn heatmap_side(&self) -> Option<usize> {
        match &self.head {
            HeadConfig::Heatmap {
                deconv_channels, ..
            } => Some(self.input.patches() << deconv_channels.len()),
            HeadConfig::Mlp { .. } => None,
        }
    }
}

/// The most parameters a configuration may ask for: 10⁹ float32 numbers are 4 GB, eleven times
/// the paper preset.
pub const MAX_PARAMETERS: f64 = 1e9;

/// Refuses a configuration of about `parameters` weights beyond [`MAX_PARAMETERS`], naming the
/// sizes to check: a size typed wrong would otherwise fail inside the allocator, which aborts
/// the process instead of saying what is wrong.
pub fn check_size(parameters: f64, fields: &str) -> Result<(), String> {
    if parameters > MAX_PARAMETERS {
        return Err(format!(
            "about {parameters:.3e} parameters, more than the {MAX_PARAMETERS:.0e} egomocap builds: \
             check {fields}"
        ));
    }
    Ok(())
}
/// The most voxels a heatmap head may have per image (15 joints × bins × side²).
const MAX_HEATMAP_VOXELS: f64 = 1e8;

/// A configuration given as a preset name (`preset` knows the names listed in `names`) or as a
/// JSON file, checked with `check`; errors name the file and, for an unknown name, the presets.
pub fn preset_or_file<T: serde::de::DeserializeOwned>(
    name_or_path: &str,
    names: &str,
    preset: impl Fn(&str) -> Option<T>,
    check: impl Fn(&T) -> Result<(), String>,
) -> Result<T, String> {
    if let Some(c) = preset(name_or_path) {
        return Ok(c);
    }
    let text = std::fs::read_to_string(name_or_path)
        .map_err(|e| format!("{name_or_path}: not a preset ({names}) nor a readable file: {e}"))?;
    let c: T = serde_json::from_str(&text).map_err(|e| format!("{name_or_path}: {e}"))?;
    check(&c).map_err(|e| format!("{name_or_path}: {e}"))?;
    Ok(c)
}

/// Whether the networks can run for `camera`: its calibrated image must be 1280×1024, the size
/// that the preprocessing (§1.5) and the heatmap's pixel mapping (§3.4) are defined for. The
/// error names the size and what to do.
pub fn check_network_camera(camera: &OcamCalib) -> Result<(), String> {
    use egomocap_geometry::FisheyeCamera;
    match camera.image_size() {
        (1280, 1024) => Ok(()),
        (w, h) => Err(format!(
            "calibration \"{}\" is for {w}×{h} images; the networks take cameras calibrated at \
             1280×1024 (the EgoWholeMocap rigs) — write its camera for frames cropped and \
             resized to 1280×1024 with `egomocap camera export --resize 1280,1024` (docs/cli.md) \
             and resize the frames alike",
            camera.name()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_no_machine_could_build_are_refused_by_name() {
        let text = |f: &dyn Fn(&mut serde_json::Value)| {
            let mut v = serde_json::to_value(BodyNetConfig::preset("small").unwrap()).unwrap();
            f(&mut v);
            v.to_string()
        };
        let wide = text(&|v| v["width"] = 1_000_000_000u64.into());
        let e = BodyNetConfig::from_json(&wide, "wide.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("wide.json") && e.contains("parameters"), "{e}");
        let deep_head = text(&|v| {
            v["head"]["deconv_channels"] = serde_json::json!([480, 480, 480, 480, 480, 480])
        });
        let e = BodyNetConfig::from_json(&deep_head, "head.json")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("heatmap") && e.contains("fewer deconvolutions"),
            "{e}"
        );
        // Every preset, the paper's included, is well inside both limits.
        for name in [
            "tiny",
            "small",
            "small-deep",
            "plain-vit",
            "mlp-head",
            "paper",
        ] {
            let c = BodyNetConfig::preset(name).unwrap();
            assert!(c.estimated_parameters() < MAX_PARAMETERS / 5.0, "{name}");
        }
    }

    #[test]
    fn presets_load_and_have_the_papers_shapes() {
        let p = BodyNetConfig::preset("paper").unwrap();
        assert_eq!((p.width, p.depth, p.heads, p.mlp), (768, 12, 12, 3072));
        assert_eq!(p.heatmap_side(), Some(64));
        assert_eq!(p.input.token_len(INPUT_SIDE), 768);
        // Written out independently: embedding + 12 blocks of (qkv + proj = 4·T·C², scores and
        // weighted sum = 2·T²·C, MLP = 2·T·C·4C) for ViT-B on 256 tokens = 46.2 GFLOP; the two
        // deconvolutions 16²·768·1024·16 + 32²·1024·960·16 multiply-adds = 38.7 GFLOP.
        let backbone = 2.0
            * (256.0 * 768.0 * 768.0
                + 12.0
                    * (4.0 * 256.0 * 768.0f64.powi(2)
                        + 2.0 * 256.0f64.powi(2) * 768.0
                        + 2.0 * 256.0 * 768.0 * 3072.0));
        let head = 2.0 * (256.0 * 768.0 * 1024.0 * 16.0 + 1024.0 * 1024.0 * 960.0 * 16.0);
        assert!((p.gflops() - (backbone + head) / 1e9).abs() < 1e-9);
        assert!((p.gflops() - 84.86).abs() < 0.01, "{}", p.gflops());
        for name in ["small", "small-deep", "plain-vit", "mlp-head", "tiny"] {
            BodyNetConfig::preset(name).unwrap();
        }
        // `small-deep` is `small` with ten blocks: what `--init-deeper` grows a `small` into.
        let (small, deep) = (
            BodyNetConfig::preset("small").unwrap(),
            BodyNetConfig::preset("small-deep").unwrap(),
        );
        assert_eq!((small.depth, deep.depth), (6, 10));
        assert_eq!(
            BodyNetConfig {
                name: small.name.clone(),
                depth: small.depth,
                ..deep.clone()
            },
            small
        );
        assert_eq!(
            BodyNetConfig::preset("plain-vit")
                .unwrap()
                .input
                .patch_size(INPUT_SIDE),
            16
        );
        assert!(matches!(
            BodyNetConfig::preset("huge"),
            Err(ConfigError::UnknownPreset(_))
        ));
    }

    #[test]
    fn bad_configurations_are_refused_with_the_reason() {
        let good = include_str!("../presets/small.json");
        let bad = good.replace("\"heads\": 4", "\"heads\": 5");
        let e = BodyNetConfig::from_json(&bad, "mine.json").unwrap_err();
        assert!(e.to_string().contains("mine.json") && e.to_string().contains("multiple"));
        let bad = good.replace("[480]", "[400]");
        assert!(BodyNetConfig::from_json(&bad, "x")
            .unwrap_err()
            .to_string()
            .contains("480"));
    }
}
