//! `fisheyevit.pth` (the official `Egocentric3DPoseEstimator`: `UndistortViT` +
//! `Heatmap3DNet`) into egomocap's body network, as the official network computes it:
//!
//! - the sampling grid is the checkpoint's `backbone.fisheye2sphere.patches_2d` (§2.1), not one
//!   recomputed from the calibration ([`crate::config::BodyNetConfig::sampling_grid`]);
//! - the class slot of `pos_embed` is added to every token (§2.5), folded into egomocap's
//!   position embedding at import;
//! - `keypoint_head.final_conv` is skipped: the official forward never applies it (§3.1, §9.2);
//! - the soft-argmax sums in float64 ([`crate::config::BodyNetConfig::exact_soft_argmax`]) and
//!   the logit scale egomocap's head has is 1 (the official head has none);
//! - the uncertainty is the reference HM (§3.7) with σ = 3 voxels.
//!
//! Every size comes from the checkpoint (width, blocks, MLP width, deconvolution channels, grid
//! and patch sizes), except the number of attention heads, which no tensor shape holds: it is
//! the caller's, else the `num_heads` that the checkpoint's `meta.config` names, else
//! width / 64 (ViT-B's 64-wide heads, as the official 768-wide network has).

use burn::module::Param;
use burn::tensor::Device;

use super::convert::{
    meta_num_heads, set_batch_norm, set_layer_norm, set_linear, tensor, transpose,
};
use super::{ImportReport, OfficialError, StateDict};
use crate::config::{BodyNetConfig, HeadConfig, InputConfig, JOINTS};
use crate::model::BodyNet;

/// The file name, beside `config.json`, that an imported run keeps the checkpoint's sampling
/// grid in.
pub const GRID_FILE: &str = "patches_2d.npy";

/// Depth range of the official heatmap: `voxel_size[2]` = 2 m over the depth bins (§3.4).
const MAX_DEPTH_M: f64 = 2.0;

/// σ of the official uncertainty's blur, voxels (`test_cfg.sigma`, §3.7).
const BLUR_SIGMA_VOXELS: f64 = 3.0;

/// The demo's tangent-plane half-extent (§2.1). The imported grid is used as it is; this only
/// matters where a grid is computed instead (another camera, the flip and roll views).
const HALF_EXTENT: f64 = 0.2;

/// An imported body network.
pub struct OfficialBody {
    /// Its configuration: sizes from the checkpoint, [`GRID_FILE`] as the sampling grid, the
    /// float64 soft-argmax.
    pub config: BodyNetConfig,
    pub net: BodyNet,
    /// `backbone.fisheye2sphere.patches_2d` as stored, `(N², M, M, 2)` row-major.
    pub grid: Vec<f32>,
    /// The grid's shape.
    pub grid_shape: [usize; 4],
    /// Where the number of heads came from (the option, the checkpoint's meta, or the
    /// default), for the model card.
    pub heads_from: &'static str,
    /// The network's parameter count as burn's `Module::num_params` gives it.
    pub parameters: usize,
    pub report: ImportReport,
}

/// Reads `fisheyevit.pth` at `path` onto `device`; `heads` overrides the number of attention
/// heads (see the module's documentation).
pub fn import(
    path: &std::path::Path,
    heads: Option<usize>,
    device: &Device,
) -> Result<OfficialBody, OfficialError> {
    from_state_dict(StateDict::load(path)?, heads, device)
}

/// [`import`] of a state dict already read.
pub fn from_state_dict(
    mut sd: StateDict,
    heads: Option<usize>,
    device: &Device,
) -> Result<OfficialBody, OfficialError> {
    // Sizes, each from the tensor that holds it.
    let pe = sd
        .shape(
            "backbone.patch_embed.proj.weight",
            "the Conv2d patch embedding (E, 3, P, P)",
        )?
        .to_vec();
    let [width, 3, p, p2] = pe[..] else {
        return Err(sd.invalid(format!(
            "backbone.patch_embed.proj.weight has shape {pe:?}, expected (E, 3, P, P)"
        )));
    };
    if p != p2 || width == 0 || p == 0 {
        return Err(sd.invalid(format!(
            "backbone.patch_embed.proj.weight has shape {pe:?}, expected a square kernel"
        )));
    }
    let gs = sd
        .shape(
            "backbone.fisheye2sphere.patches_2d",
            "the sampling grid (N², M, M, 2)",
        )?
        .to_vec();
    let [tokens, m, m2, 2] = gs[..] else {
        return Err(sd.invalid(format!(
            "backbone.fisheye2sphere.patches_2d has shape {gs:?}, expected (N², M, M, 2)"
        )));
    };
    let n = (tokens as f64).sqrt().round() as usize;
    if n * n != tokens || m != m2 || m != p {
        return Err(sd.invalid(format!(
            "backbone.fisheye2sphere.patches_2d has shape {gs:?}: expected (N², M, M, 2) with \
             M = the patch embedding's kernel {p}"
        )));
    }
    let depth = (0..)
        .take_while(|i| sd.has(&format!("backbone.blocks.{i}.norm1.weight")))
        .count();
    if depth == 0 {
        return Err(sd.invalid(
            "no key backbone.blocks.0.norm1.weight: not a FisheyeViT checkpoint (fisheyevit.pth)",
        ));
    }
    let fc1 = sd
        .shape(
            "backbone.blocks.0.mlp.fc1.weight",
            "the first block's MLP (hidden, E)",
        )?
        .to_vec();
    let mlp = match fc1[..] {
        [h, e] if e == width => h,
        _ => {
            return Err(OfficialError::Shape {
                file: sd.file().to_path_buf(),
                key: "backbone.blocks.0.mlp.fc1.weight".into(),
                expected: vec![0, width],
                actual: fc1,
            })
        }
    };
    let (heads, heads_from) = match heads {
        Some(h) => (h, "given"),
        None => match meta_num_heads(&sd) {
            Some(h) => (h, "the checkpoint's meta.config"),
            None if width % 64 == 0 => (width / 64, "width / 64"),
            None => {
                return Err(sd.invalid(format!(
                    "width {width} is not a multiple of 64 and the checkpoint's meta names no \
                     num_heads: give the number of attention heads (--heads)"
                )))
            }
        },
    };
    if heads == 0 || width % heads != 0 {
        return Err(sd.invalid(format!(
            "{heads} attention heads ({heads_from}) do not divide the width {width}"
        )));
    }
    let mut channels = Vec::new();
    let mut cin = width;
    while sd.has(&format!(
        "keypoint_head.deconv.{}.weight",
        3 * channels.len()
    )) {
        let key = format!("keypoint_head.deconv.{}.weight", 3 * channels.len());
        let s = sd.shape(&key, "")?.to_vec();
        match s[..] {
            [i, o, 4, 4] if i == cin => {
                channels.push(o);
                cin = o;
            }
            _ => {
                return Err(OfficialError::Shape {
                    file: sd.file().to_path_buf(),
                    key,
                    expected: vec![cin, s.get(1).copied().unwrap_or(0), 4, 4],
                    actual: s,
                })
            }
        }
    }
    let last = *channels.last().ok_or_else(|| {
        sd.invalid("no key keypoint_head.deconv.0.weight: the checkpoint has no heatmap head")
    })?;
    let side = n << channels.len();
    if last % JOINTS != 0 || last / JOINTS != side {
        // The official maps voxels with heatmap_shape's axes in the order (D, H, W) where it
        // means (W, H, D) (docs/official-checkpoints.md); the two agree only for a cube.
        return Err(sd.invalid(format!(
            "the last deconvolution has {last} channels: expected {JOINTS} joints × {side} depth \
             bins, a {side}³ heatmap as the official head's"
        )));
    }
    let config = BodyNetConfig {
        name: "official-fisheyevit".into(),
        input: InputConfig::Fisheye {
            patches: n,
            patch_size: m,
            half_extent: HALF_EXTENT,
        },
        width,
        depth,
        heads,
        mlp,
        drop_path: 0.3,
        head: HeadConfig::Heatmap {
            deconv_channels: channels.clone(),
            depth_bins: side,
            max_depth_m: MAX_DEPTH_M,
            blur_sigma_voxels: BLUR_SIGMA_VOXELS,
        },
        camera: None,
        sampling_grid: Some(GRID_FILE.into()),
        exact_soft_argmax: true,
    };
    // The same checks as a configuration file gets (sizes a machine can build).
    let config = BodyNetConfig::from_json(
        &serde_json::to_string(&config).expect("serialisable"),
        &sd.file().display().to_string(),
    )
    .map_err(|e| sd.invalid(e.to_string()))?;

    let grid = sd.take("backbone.fisheye2sphere.patches_2d", &gs)?;
    let mut net = BodyNet::new(&config, device);

    // Backbone.
    let k = 3 * p * p;
    let w = sd.take("backbone.patch_embed.proj.weight", &[width, 3, p, p])?;
    // (E, 3, P, P) is (E, K) in (channel, row, column) order, the order the tokens are in.
    net.vit.embed.weight = Param::from_tensor(tensor(transpose(&w, width, k), [k, width], device));
    net.vit.embed.bias = Some(Param::from_tensor(tensor(
        sd.take("backbone.patch_embed.proj.bias", &[width])?,
        [width],
        device,
    )));
    let pos = sd.take("backbone.pos_embed", &[1, tokens + 1, width])?;
    let folded: Vec<f32> = (0..tokens * width)
        .map(|i| pos[width + i] + pos[i % width])
        .collect();
    net.vit.pos = Param::from_tensor(tensor(folded, [1, tokens, width], device));
    for (i, block) in net.vit.blocks.iter_mut().enumerate() {
        let b = format!("backbone.blocks.{i}");
        set_layer_norm(
            &mut block.norm1,
            &mut sd,
            &format!("{b}.norm1"),
            width,
            device,
        )?;
        set_linear(
            &mut block.qkv,
            &mut sd,
            &format!("{b}.attn.qkv"),
            width,
            3 * width,
            device,
        )?;
        set_linear(
            &mut block.proj,
            &mut sd,
            &format!("{b}.attn.proj"),
            width,
            width,
            device,
        )?;
        set_layer_norm(
            &mut block.norm2,
            &mut sd,
            &format!("{b}.norm2"),
            width,
            device,
        )?;
        set_linear(
            &mut block.fc1,
            &mut sd,
            &format!("{b}.mlp.fc1"),
            width,
            mlp,
            device,
        )?;
        set_linear(
            &mut block.fc2,
            &mut sd,
            &format!("{b}.mlp.fc2"),
            mlp,
            width,
            device,
        )?;
    }
    set_layer_norm(
        &mut net.vit.norm,
        &mut sd,
        "backbone.last_norm",
        width,
        device,
    )?;

    // Head.
    let head = net.heatmap.as_mut().expect("a heatmap configuration");
    let mut cin = width;
    for (s, stage) in head.stages.iter_mut().enumerate() {
        let cout = channels[s];
        let conv = format!("keypoint_head.deconv.{}", 3 * s);
        if sd.has(&format!("{conv}.bias")) {
            return Err(sd.invalid(format!(
                "{conv}.bias: the official deconvolutions have no bias (bias=False)"
            )));
        }
        stage.deconv.weight = Param::from_tensor(tensor(
            sd.take(&format!("{conv}.weight"), &[cin, cout, 4, 4])?,
            [cin, cout, 4, 4],
            device,
        ));
        set_batch_norm(
            &mut stage.norm,
            &mut sd,
            &format!("keypoint_head.deconv.{}", 3 * s + 1),
            cout,
            device,
        )?;
        cin = cout;
    }

    let mut skipped = Vec::new();
    for key in [
        "keypoint_head.final_conv.weight",
        "keypoint_head.final_conv.bias",
    ] {
        if sd.skip(key) {
            skipped.push((
                key.to_string(),
                "never applied by the official forward (§3.1)",
            ));
        }
    }
    for key in sd.keys().to_vec() {
        if key.ends_with(".num_batches_tracked") && !sd.is_taken(&key) {
            sd.skip(&key);
            skipped.push((key, "BatchNorm bookkeeping"));
        }
    }
    if let Some(at) = grid.iter().position(|v| !v.is_finite()) {
        return Err(sd.invalid(format!(
            "backbone.fisheye2sphere.patches_2d holds a non-finite value at element {at}"
        )));
    }
    let unknown = sd.untaken();
    let used = sd.keys().len() - unknown.len() - skipped.len();
    let parameters = burn::module::Module::num_params(&net);
    Ok(OfficialBody {
        parameters,
        config,
        net,
        grid,
        grid_shape: [tokens, m, m, 2],
        heads_from,
        report: ImportReport {
            used,
            skipped,
            unknown,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use egomocap_pickle::{Data, Tensor as PyTensor};

    fn fixture() -> StateDict {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/official/fisheyevit.pth");
        StateDict::load(&path).unwrap()
    }

    fn zeros(shape: &[usize]) -> PyTensor {
        PyTensor {
            shape: shape.to_vec(),
            data: Data::F32(vec![0.0; shape.iter().product()]),
        }
    }

    fn error(sd: StateDict, heads: Option<usize>) -> String {
        match from_state_dict(sd, heads, &Device::flex()) {
            Ok(_) => panic!("imported a broken checkpoint"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn the_sizes_come_from_the_checkpoint_and_every_key_is_accounted_for() {
        let body = from_state_dict(fixture(), None, &Device::flex()).unwrap();
        let c = &body.config;
        // The fixture's reduced widths (manifest.json `reduced_config`), full depth.
        assert_eq!((c.width, c.depth, c.heads, c.mlp), (12, 12, 2, 48));
        assert_eq!(body.heads_from, "the checkpoint's meta.config");
        assert_eq!(
            c.head,
            HeadConfig::Heatmap {
                deconv_channels: vec![2, 960],
                depth_bins: 64,
                max_depth_m: 2.0,
                blur_sigma_voxels: 3.0
            }
        );
        assert_eq!(body.grid_shape, [256, 16, 16, 2]);
        // 164 keys: 2 of final_conv and 2 num_batches_tracked skipped, the rest used.
        assert_eq!(body.report.used, 160);
        assert_eq!(body.report.skipped.len(), 4);
        assert!(body.report.unknown.is_empty(), "{:?}", body.report.unknown);
    }

    #[test]
    fn a_wrong_shape_names_the_key_and_both_shapes() {
        let mut sd = fixture();
        sd.replace("backbone.blocks.7.attn.proj.weight", zeros(&[12, 13]));
        let e = error(sd, None);
        assert!(
            e.contains("fisheyevit.pth")
                && e.contains("backbone.blocks.7.attn.proj.weight")
                && e.contains("[12, 13]")
                && e.contains("expected [12, 12]"),
            "{e}"
        );
        let mut sd = fixture();
        sd.remove("keypoint_head.deconv.4.running_var");
        let e = error(sd, None);
        assert!(
            e.contains("no key keypoint_head.deconv.4.running_var") && e.contains("[960]"),
            "{e}"
        );
    }

    #[test]
    fn heads_that_do_not_divide_the_width_and_stray_keys_are_reported() {
        let e = error(fixture(), Some(5));
        assert!(
            e.contains("5 attention heads") && e.contains("width 12"),
            "{e}"
        );
        let mut sd = fixture();
        sd.replace("backbone.cls_token", zeros(&[1, 1, 12]));
        let body = from_state_dict(sd, None, &Device::flex()).unwrap();
        assert_eq!(body.report.unknown, ["backbone.cls_token"]);
        let mut sd = fixture();
        sd.replace("keypoint_head.deconv.0.bias", zeros(&[2]));
        assert!(error(sd, None).contains("no bias"));
        let mut sd = fixture();
        sd.replace("keypoint_head.deconv.3.weight", zeros(&[2, 900, 4, 4]));
        assert!(error(sd, None).contains("900 channels"));
    }

    #[test]
    fn other_checkpoints_are_refused_by_what_they_lack() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/official/hand_detection.pth");
        let e = import(&path, None, &Device::flex())
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("hand_detection.pth") && e.contains("backbone.patch_embed.proj.weight"),
            "{e}"
        );
    }

    #[test]
    fn the_heads_are_read_from_mmcv_and_json_configs() {
        let mut sd = fixture();
        let text = |t: &str| {
            Some(egomocap_pickle::Value::Dict(vec![(
                egomocap_pickle::Value::Str("config".into()),
                egomocap_pickle::Value::Str(t.into()),
            )]))
        };
        sd.meta = text("model = dict(backbone=dict(type='UndistortViT', num_heads=12, depth=12))");
        assert_eq!(meta_num_heads(&sd), Some(12));
        sd.meta = text("{\"body\": {\"num_heads\": 3}}");
        assert_eq!(meta_num_heads(&sd), Some(3));
        sd.meta = text("no heads here");
        assert_eq!(meta_num_heads(&sd), None);
    }
}
