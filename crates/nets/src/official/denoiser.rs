//! `diffusion_denoiser.pth` (the demo's `RefineEdgeDiffusionHandsUncertainty`: the EDGE-style
//! `MotionCondDenoiser` and its diffusion's schedule buffers) into egomocap's motion-prior
//! [`Denoiser`], and one step of the official refinement (§5.3, §5.5–5.6).
//!
//! The denoiser is read from `diffusion_model.model.*`, the copy the demo runs (§5.4).
//! `model.*` is the same module saved again and `diffusion_model.master_model.*` a copy the EMA
//! never updates: both are skipped, as are the condition branch's weights (`cond_encoder`,
//! `cond_projection`, `non_attn_cond_projection`), which the demo's guidance weight of 0
//! multiplies away. The rotary frequencies are checked against the ones egomocap computes.
//! Sizes come from the checkpoint, except the number of heads (as for the body network: the
//! caller's, else `num_heads` in `meta.config`, else width / 64).
//!
//! The feature normalisation (`ego_mean_std.pkl`, §5.1) is not in the checkpoint, so this
//! gives the network and the step, not a prior model folder.

use burn::module::Param;
use burn::tensor::Device;

use super::convert::{meta_num_heads, set_layer_norm, set_linear, tensor, transpose};
use super::{ImportReport, OfficialError, StateDict};
use crate::prior::denoiser::{Attention, Prediction};
use crate::prior::{Denoiser, PriorConfig, Representation};

const PREFIX: &str = "diffusion_model.model.";

/// The schedule buffers one refinement step reads (§5.5), one value per diffusion step.
#[derive(Debug, Clone, PartialEq)]
pub struct OfficialSchedule {
    pub posterior_mean_coef1: Vec<f32>,
    pub posterior_mean_coef2: Vec<f32>,
    pub posterior_log_variance_clipped: Vec<f32>,
}

/// One step of the official refinement, element-wise over the window's features.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// w = 1/(1 + exp(−k(t − T(1 − c)))).
    pub weight: Vec<f64>,
    /// x̂₀ + (observation − x̂₀)·w.
    pub blended: Vec<f64>,
    /// coef1[t]·blended + coef2[t]·x_t.
    pub mean: Vec<f64>,
    /// mean + (t > 0)·exp(½ logvar[t])·noise.
    pub next: Vec<f64>,
}

impl OfficialSchedule {
    /// Diffusion steps T.
    pub fn steps(&self) -> usize {
        self.posterior_mean_coef1.len()
    }

    /// The step at `t` from the network's x̂₀, the input `x_t`, the normalised observation,
    /// its per-element confidence `conf` and the injected `noise` (all the same length), with
    /// the blend's slope `k` (the demo's 0.1), in float64. Panics on unequal lengths or
    /// `t ≥ T` (programming errors).
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &self,
        x0: &[f32],
        x_t: &[f32],
        observation: &[f32],
        conf: &[f32],
        noise: &[f32],
        t: usize,
        k: f64,
    ) -> Step {
        let n = x0.len();
        assert!(
            [x_t.len(), observation.len(), conf.len(), noise.len()]
                .iter()
                .all(|&l| l == n),
            "unequal lengths"
        );
        let big_t = self.steps() as f64;
        let (c1, c2) = (
            f64::from(self.posterior_mean_coef1[t]),
            f64::from(self.posterior_mean_coef2[t]),
        );
        let sigma = if t > 0 {
            (0.5 * f64::from(self.posterior_log_variance_clipped[t])).exp()
        } else {
            0.0
        };
        let mut s = Step {
            weight: Vec::with_capacity(n),
            blended: Vec::with_capacity(n),
            mean: Vec::with_capacity(n),
            next: Vec::with_capacity(n),
        };
        for i in 0..n {
            let w = 1.0 / (1.0 + (-k * (t as f64 - big_t * (1.0 - f64::from(conf[i])))).exp());
            let x0 = f64::from(x0[i]);
            let blended = x0 + (f64::from(observation[i]) - x0) * w;
            let mean = c1 * blended + c2 * f64::from(x_t[i]);
            s.weight.push(w);
            s.blended.push(blended);
            s.mean.push(mean);
            s.next.push(mean + sigma * f64::from(noise[i]));
        }
        s
    }
}

/// An imported denoiser.
pub struct OfficialDenoiser {
    /// Its configuration: the ego-camera representation, x̂₀ prediction, unconditioned.
    pub config: PriorConfig,
    pub net: Denoiser,
    pub schedule: OfficialSchedule,
    /// Where the number of heads came from.
    pub heads_from: &'static str,
    pub report: ImportReport,
}

/// Reads `diffusion_denoiser.pth` at `path` onto `device`; `heads` overrides the number of
/// attention heads.
pub fn import(
    path: &std::path::Path,
    heads: Option<usize>,
    device: &Device,
) -> Result<OfficialDenoiser, OfficialError> {
    from_state_dict(StateDict::load(path)?, heads, device)
}

/// [`import`] of a state dict already read.
pub fn from_state_dict(
    mut sd: StateDict,
    heads: Option<usize>,
    device: &Device,
) -> Result<OfficialDenoiser, OfficialError> {
    let key = |k: &str| format!("{PREFIX}{k}");
    let ip = sd
        .shape(
            &key("input_projection.weight"),
            "the denoiser's input projection (d, 171)",
        )?
        .to_vec();
    let f = Representation::EgoCamera.dims();
    let [d, f_in] = ip[..] else {
        return Err(sd.invalid(format!(
            "{} has shape {ip:?}, expected (d, {f})",
            key("input_projection.weight")
        )));
    };
    if f_in != f || d == 0 || d % 2 != 0 {
        return Err(sd.invalid(format!(
            "{} has shape {ip:?}, expected (d, {f}) with d even: the ego-camera features (§5.1)",
            key("input_projection.weight")
        )));
    }
    let nc = sd
        .shape(&key("null_cond_embed"), "the null condition (1, L, d)")?
        .to_vec();
    let window = match nc[..] {
        [1, l, dd] if dd == d && l > 0 => l,
        _ => {
            return Err(OfficialError::Shape {
                file: sd.file().to_path_buf(),
                key: key("null_cond_embed"),
                expected: vec![1, nc.get(1).copied().unwrap_or(0), d],
                actual: nc,
            })
        }
    };
    let layers = (0..)
        .take_while(|i| sd.has(&key(&format!("seqTransDecoder.stack.{i}.norm1.weight"))))
        .count();
    if layers == 0 {
        return Err(sd.invalid(format!(
            "no key {}: not the official denoiser",
            key("seqTransDecoder.stack.0.norm1.weight")
        )));
    }
    let l1 = sd
        .shape(
            &key("seqTransDecoder.stack.0.linear1.weight"),
            "the feed-forward block (ff, d)",
        )?
        .to_vec();
    let ff = match l1[..] {
        [h, dd] if dd == d && h > 0 => h,
        _ => {
            return Err(OfficialError::Shape {
                file: sd.file().to_path_buf(),
                key: key("seqTransDecoder.stack.0.linear1.weight"),
                expected: vec![0, d],
                actual: l1,
            })
        }
    };
    let coef1 = "diffusion_model.posterior_mean_coef1";
    let steps = match sd.shape(coef1, "the schedule's posterior mean coefficients (T)")?[..] {
        [t] if t > 0 => t,
        ref s => return Err(sd.invalid(format!("{coef1} has shape {s:?}, expected (T)"))),
    };
    let (heads, heads_from) = match heads {
        Some(h) => (h, "given"),
        None => match meta_num_heads(&sd) {
            Some(h) => (h, "the checkpoint's meta.config"),
            None if d % 64 == 0 => (d / 64, "width / 64"),
            None => {
                return Err(sd.invalid(format!(
                    "width {d} is not a multiple of 64 and the checkpoint's meta names no \
                     num_heads: give the number of attention heads"
                )))
            }
        },
    };
    let config = PriorConfig {
        representation: Representation::EgoCamera,
        window,
        fps: 30.0,
        width: d,
        layers,
        heads,
        ff,
        dropout: 0.1,
        diffusion_steps: steps,
        body_loss_weight: 3.0,
        prediction: Prediction::X0,
        focus_share: 0.0,
        focus_steps: 0,
        conditioned: false,
        anchored: false,
    };
    config
        .check()
        .map_err(|e| sd.invalid(format!("the sizes it holds: {e}")))?;

    let mut net = Denoiser::new(&config, device);
    set_linear(
        &mut net.input,
        &mut sd,
        &key("input_projection"),
        f,
        d,
        device,
    )?;
    set_linear(
        &mut net.time_hidden,
        &mut sd,
        &key("time_mlp.1"),
        d,
        4 * d,
        device,
    )?;
    set_linear(
        &mut net.time_vector,
        &mut sd,
        &key("to_time_cond.0"),
        4 * d,
        d,
        device,
    )?;
    set_linear(
        &mut net.time_tokens,
        &mut sd,
        &key("to_time_tokens.0"),
        4 * d,
        2 * d,
        device,
    )?;
    net.null_cond_tokens = Param::from_tensor(tensor(
        sd.take(&key("null_cond_embed"), &[1, window, d])?,
        [1, window, d],
        device,
    ));
    net.null_cond_hidden = Param::from_tensor(tensor(
        sd.take(&key("null_cond_hidden"), &[1, d])?,
        [1, d],
        device,
    ));
    set_layer_norm(&mut net.memory_norm, &mut sd, &key("norm_cond"), d, device)?;
    for (i, layer) in net.layers.iter_mut().enumerate() {
        let p = key(&format!("seqTransDecoder.stack.{i}"));
        set_layer_norm(&mut layer.norm1, &mut sd, &format!("{p}.norm1"), d, device)?;
        set_layer_norm(&mut layer.norm2, &mut sd, &format!("{p}.norm2"), d, device)?;
        set_layer_norm(&mut layer.norm3, &mut sd, &format!("{p}.norm3"), d, device)?;
        set_attention(
            &mut layer.self_attn,
            &mut sd,
            &format!("{p}.self_attn"),
            d,
            device,
        )?;
        set_attention(
            &mut layer.cross_attn,
            &mut sd,
            &format!("{p}.multihead_attn"),
            d,
            device,
        )?;
        set_linear(
            &mut layer.ff1,
            &mut sd,
            &format!("{p}.linear1"),
            d,
            ff,
            device,
        )?;
        set_linear(
            &mut layer.ff2,
            &mut sd,
            &format!("{p}.linear2"),
            ff,
            d,
            device,
        )?;
        for (film, n) in [
            (&mut layer.film1, 1),
            (&mut layer.film2, 2),
            (&mut layer.film3, 3),
        ] {
            set_linear(
                &mut film.proj,
                &mut sd,
                &format!("{p}.film{n}.block.1"),
                d,
                2 * d,
                device,
            )?;
        }
    }
    set_linear(&mut net.output, &mut sd, &key("final_layer"), d, f, device)?;

    let schedule = OfficialSchedule {
        posterior_mean_coef1: sd.take(coef1, &[steps])?,
        posterior_mean_coef2: sd.take("diffusion_model.posterior_mean_coef2", &[steps])?,
        posterior_log_variance_clipped: sd
            .take("diffusion_model.posterior_log_variance_clipped", &[steps])?,
    };

    let mut skipped = Vec::new();
    // The rotary frequencies egomocap computes, 10000^(−2i/d) for pair i, against the
    // checkpoint's (one module saved under every holder).
    let freqs: Vec<f64> = (0..d / 2)
        .map(|i| 10000f64.powf(-2.0 * i as f64 / d as f64))
        .collect();
    for k in sd.keys().to_vec() {
        if sd.is_taken(&k) {
            continue;
        }
        let why = if k.starts_with(PREFIX) && k.ends_with("rotary.freqs") {
            let got = sd.take(&k, &[d / 2])?;
            if let Some(i) =
                (0..d / 2).find(|&i| (f64::from(got[i]) - freqs[i]).abs() > 1e-6 * freqs[i])
            {
                return Err(sd.invalid(format!(
                    "{k}[{i}] is {}, not the rotary frequency 10000^(−2·{i}/{d}) = {} that \
                     egomocap uses",
                    got[i], freqs[i]
                )));
            }
            "rotary frequencies: equal to the ones egomocap computes"
        } else if [
            "cond_encoder.",
            "cond_projection.",
            "non_attn_cond_projection.",
        ]
        .iter()
        .any(|c| k.starts_with(&key(c)))
        {
            "the condition branch, multiplied by the demo's guidance weight 0"
        } else if k.starts_with("model.") {
            "the same module as diffusion_model.model.*, saved again"
        } else if k.starts_with("diffusion_model.master_model.") {
            "the EMA copy, which the EMA never updates (§5.4)"
        } else if k
            .strip_prefix("diffusion_model.")
            .is_some_and(|rest| !rest.contains('.'))
        {
            "a schedule buffer one step does not read"
        } else {
            continue;
        };
        sd.skip(&k);
        skipped.push((k, why));
    }
    let unknown = sd.untaken();
    let used = sd.keys().len() - unknown.len() - skipped.len();
    Ok(OfficialDenoiser {
        config,
        net,
        schedule,
        heads_from,
        report: ImportReport {
            used,
            skipped,
            unknown,
        },
    })
}

/// `nn.MultiheadAttention`'s `in_proj_weight` (3d, d) rows [q; k; v], `in_proj_bias` and
/// `out_proj` into egomocap's separate projections.
fn set_attention(
    a: &mut Attention,
    sd: &mut StateDict,
    prefix: &str,
    d: usize,
    device: &Device,
) -> Result<(), OfficialError> {
    let w = sd.take(&format!("{prefix}.in_proj_weight"), &[3 * d, d])?;
    let b = sd.take(&format!("{prefix}.in_proj_bias"), &[3 * d])?;
    for (slot, lin) in [&mut a.q, &mut a.k, &mut a.v].into_iter().enumerate() {
        let rows = &w[slot * d * d..(slot + 1) * d * d];
        lin.weight = Param::from_tensor(tensor(transpose(rows, d, d), [d, d], device));
        lin.bias = Some(Param::from_tensor(tensor(
            b[slot * d..(slot + 1) * d].to_vec(),
            [d],
            device,
        )));
    }
    set_linear(&mut a.out, sd, &format!("{prefix}.out_proj"), d, d, device)
}
