//! The EDGE-style motion denoiser (reference-method §5.4), unconditional as the original runs
//! it: a transformer decoder over the frames of a window, each layer self-attending over the
//! frames and cross-attending to a learned null condition (one token per frame) plus two time
//! tokens, with FiLM time conditioning after every sub-block and rotary positions applied to
//! the full query and key inputs before their projections. It predicts x̂₀.

use burn::module::{Module, Param};
use burn::nn::{
    Dropout, DropoutConfig, Initializer, LayerNorm, LayerNormConfig, Linear, LinearConfig,
};
use burn::tensor::activation::{gelu, mish, softmax};
use burn::tensor::{Device, Distribution, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use super::features::Representation;

/// Sizes of the denoiser and its diffusion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PriorConfig {
    pub representation: Representation,
    /// Frames per window.
    pub window: usize,
    /// Frame rate the prior was trained at, frames/s.
    pub fps: f64,
    pub width: usize,
    pub layers: usize,
    pub heads: usize,
    /// Hidden size of the feed-forward blocks.
    pub ff: usize,
    pub dropout: f64,
    /// Diffusion steps T.
    pub diffusion_steps: usize,
    /// Weight of the body dimensions in the training loss (the original: 3, applied there to
    /// 15 of the 45 body dimensions by mistake; here to all of them).
    pub body_loss_weight: f64,
    /// What the network outputs (the original: x̂₀).
    #[serde(default)]
    pub prediction: Prediction,
    /// Share of training samples whose step is drawn from `0..focus_steps` (the steps the
    /// refinement uses) instead of `0..T`; 0 = uniform, as the original.
    #[serde(default)]
    pub focus_share: f64,
    #[serde(default)]
    pub focus_steps: usize,
    /// Whether the denoiser also reads the observation (per frame: normalised features and
    /// per-joint uncertainty), egomocap's observation-conditioned prior.
    #[serde(default)]
    pub conditioned: bool,
    /// Conditioned v-predicting priors only: the output is read relative to the observed
    /// features `o` (zeros under the null condition), x̂₀ = √ᾱ x_t + (1 − ᾱ) o − √(1 − ᾱ) v̂,
    /// so that a silent network returns the posterior mean of x₀ under a unit Gaussian
    /// centred on the observation: the observation itself at t = T, x_t at t = 0
    /// ([`Prediction::x0_anchored`]). Trained on v' = √ᾱ ε − √(1 − ᾱ)(x₀ − o).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub anchored: bool,
}

/// The network's output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Prediction {
    /// x̂₀ itself (the original).
    #[default]
    X0,
    /// v = √ᾱ ε − √(1 − ᾱ) x₀, so x̂₀ = √ᾱ x_t − √(1 − ᾱ) v̂: at small t the output is
    /// mostly the input, which a small network cannot otherwise reproduce to the millimetre.
    V,
}

impl Prediction {
    /// x̂₀ from the network's output `out` for inputs `x_t` at the steps whose ᾱ are
    /// `alpha_bar` (one per window).
    pub fn x0(self, out: Tensor<3>, x_t: Tensor<3>, alpha_bar: &[f32]) -> Tensor<3> {
        match self {
            Prediction::X0 => out,
            Prediction::V => {
                let device = out.device();
                x_t * per_window(alpha_bar, |a| a.sqrt(), &device)
                    - out * per_window(alpha_bar, |a| (1.0 - a).sqrt(), &device)
            }
        }
    }

    /// x̂₀ of an anchored prior ([`PriorConfig::anchored`], v-prediction): [`Prediction::x0`]
    /// of `out − √(1 − ᾱ) anchor`, i.e. √ᾱ x_t + (1 − ᾱ) anchor − √(1 − ᾱ) out.
    pub fn x0_anchored(
        self,
        out: Tensor<3>,
        x_t: Tensor<3>,
        alpha_bar: &[f32],
        anchor: Tensor<3>,
    ) -> Tensor<3> {
        let sd = per_window(alpha_bar, |a| (1.0 - a).sqrt(), &out.device());
        self.x0(out - anchor * sd, x_t, alpha_bar)
    }

    /// The training target for one number of a window: clean value `x0`, noise `noise`,
    /// √ᾱ = `a`, √(1 − ᾱ) = `b`, and the anchor (0 unless the prior is anchored and the
    /// window observed).
    pub fn target(self, x0: f32, noise: f32, a: f32, b: f32, anchor: f32) -> f32 {
        match self {
            Prediction::X0 => x0,
            Prediction::V => a * noise - b * (x0 - anchor),
        }
    }
}

/// `f(ᾱ)` of each window as a `(B, 1, 1)` tensor, to scale `(B, L, F)` ones.
fn per_window(alpha_bar: &[f32], f: impl Fn(f32) -> f32, device: &Device) -> Tensor<3> {
    let v: Vec<f32> = alpha_bar.iter().map(|&a| f(a)).collect();
    Tensor::from_data(TensorData::new(v, [alpha_bar.len(), 1, 1]), device)
}

impl PriorConfig {
    /// A named preset (`paper`, `small`, `small-conditioned`, `tiny`).
    pub fn preset(name: &str) -> Option<Self> {
        let text = match name {
            "paper" => include_str!("../../presets/prior-paper.json"),
            "small" => include_str!("../../presets/prior-small.json"),
            "small-conditioned" => include_str!("../../presets/prior-small-conditioned.json"),
            "tiny" => include_str!("../../presets/prior-tiny.json"),
            _ => return None,
        };
        Some(serde_json::from_str(text).expect("valid preset"))
    }

    /// A preset name or a JSON file.
    pub fn load(name_or_path: &str) -> Result<Self, String> {
        crate::config::preset_or_file(
            name_or_path,
            "paper, small, small-conditioned, tiny",
            Self::preset,
            Self::check,
        )
    }

    /// The settings in which `other` builds a different network than `self`: representation,
    /// window, frame rate, sizes, diffusion steps, output and conditioning. The training-only
    /// settings (dropout, body loss weight, step focus) do not count, so a prior can go on
    /// training under other ones.
    pub fn network_differences(&self, other: &PriorConfig) -> Vec<&'static str> {
        let mut out = Vec::new();
        let mut differ = |different: bool, name: &'static str| {
            if different {
                out.push(name);
            }
        };
        differ(
            self.representation != other.representation,
            "representation",
        );
        differ(self.window != other.window, "window");
        differ(self.fps != other.fps, "fps");
        differ(self.width != other.width, "width");
        differ(self.layers != other.layers, "layers");
        differ(self.heads != other.heads, "heads");
        differ(self.ff != other.ff, "ff");
        differ(
            self.diffusion_steps != other.diffusion_steps,
            "diffusion_steps",
        );
        differ(self.prediction != other.prediction, "prediction");
        differ(self.conditioned != other.conditioned, "conditioned");
        differ(self.anchored != other.anchored, "anchored");
        out
    }

    /// Sizes that fit together.
    pub fn check(&self) -> Result<(), String> {
        if self.window == 0 || self.layers == 0 || self.diffusion_steps < 2 {
            return Err("window, layers and diffusion_steps must be positive".into());
        }
        if self.heads == 0 || self.width % self.heads != 0 || self.width % 2 != 0 {
            return Err(format!(
                "width {} must be even and divisible by heads {}",
                self.width, self.heads
            ));
        }
        if self.anchored && (!self.conditioned || self.prediction != Prediction::V) {
            return Err("anchored needs a conditioned prior with \"prediction\": \"v\"".into());
        }
        crate::config::check_size(self.estimated_parameters(), "width, ff and layers")
    }

    /// Roughly how many numbers the weights hold, from below: per layer the self- and
    /// cross-attention projections and the feed-forward matrices, and the input and output
    /// projections (biases, norms and FiLM left out).
    pub fn estimated_parameters(&self) -> f64 {
        let (d, f) = (self.width as f64, self.ff as f64);
        let io = 2.0 * d * self.representation.dims() as f64;
        io + self.layers as f64 * (8.0 * d * d + 2.0 * d * f)
    }

    /// Numbers per frame of the observation a conditioned denoiser reads: the normalised
    /// features, the uncertainty in [0, 1] of each of the 57 joints, and 1 (present; the null
    /// condition is all zeros).
    pub fn condition_dims(&self) -> usize {
        self.representation.dims() + super::features::WHOLE + 1
    }

    /// Multiply-accumulates of one denoiser pass over a window, ×2 (FLOP).
    pub fn flops(&self) -> f64 {
        let (l, d, f, m) = (
            self.window as f64,
            self.width as f64,
            self.ff as f64,
            self.window as f64 + 2.0,
        );
        let io = 2.0 * l * d * self.representation.dims() as f64;
        let per_layer = l * (4.0 * d * d)          // self-attention projections
            + 2.0 * l * l * d                       // self-attention scores and mix
            + 2.0 * l * d * d + 2.0 * m * d * d     // cross-attention projections
            + 2.0 * l * m * d                       // cross-attention scores and mix
            + 2.0 * l * d * f; // feed-forward
        2.0 * (io + self.layers as f64 * per_layer)
    }
}

fn linear(d_in: usize, d_out: usize, device: &Device) -> Linear {
    LinearConfig::new(d_in, d_out).init(device)
}

fn norm(d: usize, device: &Device) -> LayerNorm {
    LayerNormConfig::new(d).with_epsilon(1e-5).init(device)
}

/// Attention with separate query, key and value inputs (projected here).
#[derive(Module, Debug)]
pub(crate) struct Attention {
    pub(crate) q: Linear,
    pub(crate) k: Linear,
    pub(crate) v: Linear,
    pub(crate) out: Linear,
    heads: usize,
}

impl Attention {
    fn new(d: usize, heads: usize, device: &Device) -> Self {
        Attention {
            q: linear(d, d, device),
            k: linear(d, d, device),
            v: linear(d, d, device),
            out: linear(d, d, device),
            heads,
        }
    }

    fn forward(&self, q: Tensor<3>, k: Tensor<3>, v: Tensor<3>) -> Tensor<3> {
        let [b, lq, d] = q.dims();
        let lk = k.dims()[1];
        let (h, dh) = (self.heads, d / self.heads);
        let split = |x: Tensor<3>, l: usize| x.reshape([b, l, h, dh]).swap_dims(1, 2);
        let q = split(self.q.forward(q), lq);
        let k = split(self.k.forward(k), lk);
        let v = split(self.v.forward(v), lk);
        let scores = q
            .matmul(k.swap_dims(2, 3))
            .mul_scalar((dh as f64).powf(-0.5));
        let mixed = softmax(scores, 3).matmul(v);
        self.out.forward(mixed.swap_dims(1, 2).reshape([b, lq, d]))
    }
}

/// FiLM: (1 + scale)·y + shift, (scale, shift) from Mish(t).
#[derive(Module, Debug)]
pub(crate) struct Film {
    pub(crate) proj: Linear,
}

impl Film {
    fn forward(&self, y: Tensor<3>, t: Tensor<2>) -> Tensor<3> {
        let d = y.dims()[2];
        let ss = self.proj.forward(mish(t)).unsqueeze_dim::<3>(1);
        let scale = ss.clone().narrow(2, 0, d);
        let shift = ss.narrow(2, d, d);
        y * scale.add_scalar(1.0) + shift
    }
}

#[derive(Module, Debug)]
pub(crate) struct DecoderLayer {
    pub(crate) norm1: LayerNorm,
    pub(crate) self_attn: Attention,
    pub(crate) film1: Film,
    pub(crate) norm2: LayerNorm,
    pub(crate) cross_attn: Attention,
    pub(crate) film2: Film,
    pub(crate) norm3: LayerNorm,
    pub(crate) ff1: Linear,
    pub(crate) ff2: Linear,
    pub(crate) film3: Film,
    dropout: Dropout,
}

impl DecoderLayer {
    fn new(c: &PriorConfig, device: &Device) -> Self {
        let d = c.width;
        let film = || Film {
            proj: linear(d, 2 * d, device),
        };
        DecoderLayer {
            norm1: norm(d, device),
            self_attn: Attention::new(d, c.heads, device),
            film1: film(),
            norm2: norm(d, device),
            cross_attn: Attention::new(d, c.heads, device),
            film2: film(),
            norm3: norm(d, device),
            ff1: linear(d, c.ff, device),
            ff2: linear(c.ff, d, device),
            film3: film(),
            dropout: DropoutConfig::new(c.dropout).init(),
        }
    }

    fn forward(&self, x: Tensor<3>, mem: Tensor<3>, t: Tensor<2>, rot: &Rotary) -> Tensor<3> {
        let h = self.norm1.forward(x.clone());
        let hr = rot.apply(h.clone());
        let sa = self.self_attn.forward(hr.clone(), hr, h);
        let x = x + self.film1.forward(self.dropout.forward(sa), t.clone());
        let h = self.norm2.forward(x.clone());
        let ca = self
            .cross_attn
            .forward(rot.apply(h), rot.apply(mem.clone()), mem);
        let x = x + self.film2.forward(self.dropout.forward(ca), t.clone());
        let h = self.norm3.forward(x.clone());
        let ff = self
            .ff2
            .forward(self.dropout.forward(gelu(self.ff1.forward(h))));
        x + self.film3.forward(self.dropout.forward(ff), t)
    }
}

/// Rotary tables for positions `0..len` of `d`-wide vectors: the pair (2i, 2i+1) turns by
/// pos·10000^(−2i/d).
struct Rotary {
    cos: Tensor<3>,
    sin: Tensor<3>,
}

impl Rotary {
    fn new(len: usize, d: usize, device: &Device) -> Self {
        let mut c = Vec::with_capacity(len * d);
        let mut s = Vec::with_capacity(len * d);
        for pos in 0..len {
            for i in 0..d {
                let f = 10000f64.powf(-2.0 * (i / 2) as f64 / d as f64);
                let a = pos as f64 * f;
                c.push(a.cos() as f32);
                s.push(a.sin() as f32);
            }
        }
        Rotary {
            cos: Tensor::from_data(TensorData::new(c, [1, len, d]), device),
            sin: Tensor::from_data(TensorData::new(s, [1, len, d]), device),
        }
    }

    /// Rotates `(B, L, d)` by positions 0..L (L ≤ the table's length).
    fn apply(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, l, d] = x.dims();
        let pairs = x.clone().reshape([b, l, d / 2, 2]);
        let even = pairs.clone().narrow(3, 0, 1);
        let odd = pairs.narrow(3, 1, 1);
        let turned = Tensor::cat(vec![odd.neg(), even], 3).reshape([b, l, d]);
        x * self.cos.clone().narrow(1, 0, l) + turned * self.sin.clone().narrow(1, 0, l)
    }
}

/// Sinusoidal embedding of diffusion steps: [sin(t·f), cos(t·f)], f_i = e^(−i ln 10⁴/(d/2 − 1)).
fn step_embedding(t: &[usize], d: usize, device: &Device) -> Tensor<2> {
    let half = d / 2;
    let mut v = Vec::with_capacity(t.len() * d);
    for &s in t {
        let f = |i: usize| (-(i as f64) * 10000f64.ln() / (half.max(2) - 1) as f64).exp();
        v.extend((0..half).map(|i| (s as f64 * f(i)).sin() as f32));
        v.extend((0..half).map(|i| (s as f64 * f(i)).cos() as f32));
    }
    Tensor::from_data(TensorData::new(v, [t.len(), d]), device)
}

/// The denoiser: `(B, L, F)` noisy normalised features and steps `t` → x̂₀ `(B, L, F)`.
#[derive(Module, Debug)]
pub struct Denoiser {
    pub(crate) input: Linear,
    pub(crate) time_hidden: Linear,
    pub(crate) time_vector: Linear,
    pub(crate) time_tokens: Linear,
    pub(crate) null_cond_tokens: Param<Tensor<3>>,
    pub(crate) null_cond_hidden: Param<Tensor<2>>,
    pub(crate) memory_norm: LayerNorm,
    pub(crate) layers: Vec<DecoderLayer>,
    pub(crate) output: Linear,
    /// The observation's projection into the input embedding (conditioned denoisers only; no
    /// bias, so that the all-zero null condition adds nothing).
    observation: Option<Linear>,
    width: usize,
}

impl Denoiser {
    pub fn new(c: &PriorConfig, device: &Device) -> Self {
        let (d, f) = (c.width, c.representation.dims());
        Denoiser {
            input: linear(f, d, device),
            time_hidden: linear(d, 4 * d, device),
            time_vector: linear(4 * d, d, device),
            time_tokens: linear(4 * d, 2 * d, device),
            null_cond_tokens: Param::from_tensor(Tensor::random(
                [1, c.window, d],
                Distribution::Normal(0.0, 1.0),
                device,
            )),
            null_cond_hidden: Param::from_tensor(Tensor::random(
                [1, d],
                Distribution::Normal(0.0, 1.0),
                device,
            )),
            memory_norm: norm(d, device),
            layers: (0..c.layers)
                .map(|_| DecoderLayer::new(c, device))
                .collect(),
            output: linear(d, f, device),
            observation: c.conditioned.then(|| {
                LinearConfig::new(c.condition_dims(), d)
                    .with_bias(false)
                    .with_initializer(Initializer::Zeros)
                    .init(device)
            }),
            width: d,
        }
    }

    /// Whether this denoiser reads observations.
    pub fn is_conditioned(&self) -> bool {
        self.observation.is_some()
    }

    /// The network's output for `x` `(B, L, F)` at diffusion steps `t` (one per window; L =
    /// the window), unconditioned.
    pub fn forward(&self, x: Tensor<3>, t: &[usize]) -> Tensor<3> {
        self.forward_observed(x, t, None)
    }

    /// The network's output given an observation `(B, L, condition_dims)` of each window
    /// (ignored by an unconditional denoiser; `None`: the unconditional prior).
    pub fn forward_observed(
        &self,
        x: Tensor<3>,
        t: &[usize],
        observation: Option<Tensor<3>>,
    ) -> Tensor<3> {
        let [b, l, _] = x.dims();
        let d = self.width;
        let device = x.device();
        let hidden = mish(self.time_hidden.forward(step_embedding(t, d, &device)));
        let tvec = self.time_vector.forward(hidden.clone()) + self.null_cond_hidden.val();
        let ttok = self.time_tokens.forward(hidden).reshape([b, 2, d]);
        let cond = self.null_cond_tokens.val().expand([b, l, d]);
        let mem = self.memory_norm.forward(Tensor::cat(vec![cond, ttok], 1));
        let rot = Rotary::new(l + 2, d, &device);
        let mut h = self.input.forward(x);
        if let (Some(proj), Some(o)) = (&self.observation, observation) {
            h = h + proj.forward(o);
        }
        for layer in &self.layers {
            h = layer.forward(h, mem.clone(), tvec.clone(), &rot);
        }
        self.output.forward(h)
    }

    pub fn parameters(&self) -> usize {
        self.num_params()
    }
}

/// Appends a conditioned denoiser's input for one frame to `rows`: the observed pose's
/// normalised features, each joint's uncertainty in [0, 1], and 1 (an observation is
/// present; the null condition is all zeros, which the bias-free projection maps to nothing).
pub fn push_observation_row(
    rows: &mut Vec<f32>,
    normalised: &[f32],
    uncertainty: &[f32; super::features::WHOLE],
) {
    rows.extend_from_slice(normalised);
    rows.extend(uncertainty.iter().map(|u| u.clamp(0.0, 1.0)));
    rows.push(1.0);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_build_and_shapes_flow() {
        for name in ["paper", "small", "tiny"] {
            let c = PriorConfig::preset(name).unwrap();
            c.check().unwrap();
            assert_eq!(c.diffusion_steps, 1000);
        }
        for name in ["small", "tiny"] {
            let c = PriorConfig::preset(name).unwrap();
            let built = Denoiser::new(&c, &Device::flex()).num_params() as f64;
            let estimate = c.estimated_parameters();
            assert!(
                estimate <= built && estimate > 0.5 * built,
                "{name}: {estimate} vs {built}"
            );
        }
        // A width typed a thousand times too large is refused, naming the sizes to check.
        let mut wide = PriorConfig::preset("small").unwrap();
        wide.width *= 1000;
        let e = wide.check().unwrap_err();
        assert!(e.contains("parameters") && e.contains("width"), "{e}");
        let c = PriorConfig::preset("tiny").unwrap();
        let device = Device::flex();
        let net = Denoiser::new(&c, &device);
        let f = c.representation.dims();
        let x = Tensor::<3>::random([2, c.window, f], Distribution::Normal(0.0, 1.0), &device);
        let y = net.forward(x, &[3, 700]);
        assert_eq!(y.dims(), [2, c.window, f]);
        let v = y.into_data().try_to_vec::<f32>().unwrap();
        assert!(v.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn network_differences_name_what_shapes_the_network_only() {
        let a = PriorConfig::preset("small").unwrap();
        let training_only = PriorConfig {
            dropout: 0.3,
            body_loss_weight: 1.0,
            focus_share: 0.0,
            focus_steps: 10,
            ..a.clone()
        };
        assert!(a.network_differences(&training_only).is_empty());
        let other = PriorConfig {
            window: 32,
            heads: 8,
            conditioned: true,
            ..training_only
        };
        assert_eq!(
            a.network_differences(&other),
            ["window", "heads", "conditioned"]
        );
        assert_eq!(other.network_differences(&a).len(), 3);
    }

    /// The anchored read-out, against its closed forms: a silent network gives the posterior
    /// mean of x₀ under N(anchor, I) given x_t = √ᾱ x₀ + √(1 − ᾱ) ε, namely
    /// anchor + √ᾱ (x_t − √ᾱ anchor) / (ᾱ + 1 − ᾱ); and the training target recovers x₀ exactly.
    #[test]
    fn anchored_read_out_is_the_posterior_mean_and_inverts_its_target() {
        let device = Device::flex();
        let t = |v: Vec<f32>| Tensor::<3>::from_data(TensorData::new(v, [2, 1, 2]), &device);
        let ab = [0.3f32, 0.9];
        let (x0, noise, anchor) = (
            [0.5f32, -1.0, 2.0, 0.25],
            [0.3f32, -0.7, 1.1, 0.0],
            [0.4f32, -0.8, 1.5, 1.0],
        );
        let mut xt = Vec::new();
        let mut target = Vec::new();
        for i in 0..4 {
            let (a, b) = (ab[i / 2].sqrt(), (1.0 - ab[i / 2]).sqrt());
            xt.push(a * x0[i] + b * noise[i]);
            target.push(Prediction::V.target(x0[i], noise[i], a, b, anchor[i]));
        }
        let silent = Prediction::V
            .x0_anchored(t(vec![0.0; 4]), t(xt.clone()), &ab, t(anchor.to_vec()))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for i in 0..4 {
            let a = ab[i / 2];
            let posterior = anchor[i] + a.sqrt() * (xt[i] - a.sqrt() * anchor[i]);
            assert!((silent[i] - posterior).abs() < 1e-6, "{i}: {silent:?}");
        }
        let back = Prediction::V
            .x0_anchored(t(target), t(xt), &ab, t(anchor.to_vec()))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for i in 0..4 {
            assert!((back[i] - x0[i]).abs() < 1e-6, "{i}: {back:?}");
        }
        // With a zero anchor the target is plain v.
        let (a, b) = (0.3f32.sqrt(), 0.7f32.sqrt());
        assert_eq!(Prediction::V.target(0.5, 0.3, a, b, 0.0), a * 0.3 - b * 0.5);
        // Anchoring needs a conditioned v-predicting prior.
        let small = PriorConfig::preset("small").unwrap();
        let anchored = |conditioned| PriorConfig {
            anchored: true,
            conditioned,
            ..small.clone()
        };
        assert!(anchored(false).check().is_err());
        assert!(anchored(true).check().is_ok());
        assert!(PriorConfig {
            prediction: Prediction::X0,
            ..anchored(true)
        }
        .check()
        .is_err());
    }

    #[test]
    fn the_paper_preset_has_the_originals_size() {
        let c = PriorConfig::preset("paper").unwrap();
        assert_eq!(
            (c.width, c.layers, c.heads, c.ff, c.window),
            (512, 8, 8, 1024, 196)
        );
        assert_eq!(c.representation.dims(), 171);
    }

    /// Rotary positions: position 0 is unchanged, pair (0, 1) at position p turns by p rad,
    /// and dot products depend on the position difference only.
    #[test]
    fn rotary_turns_pairs_by_their_position() {
        let device = Device::flex();
        let rot = Rotary::new(4, 4, &device);
        let x = Tensor::<3>::from_data(
            TensorData::new([1.0f32, 0.0, 1.0, 0.0].repeat(4), [1, 4, 4]),
            &device,
        );
        let y = rot.apply(x).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(&y[0..4], &[1.0, 0.0, 1.0, 0.0]);
        let p = 3.0f32;
        assert!((y[12] - p.cos()).abs() < 1e-6 && (y[13] - p.sin()).abs() < 1e-6);
        // Pair (2, 3): frequency 10000^(−2/4) = 0.01.
        assert!((y[14] - (0.03f32).cos()).abs() < 1e-6);
        let dot = |a: usize, b: usize| (0..4).map(|i| y[4 * a + i] * y[4 * b + i]).sum::<f32>();
        assert!((dot(0, 2) - dot(1, 3)).abs() < 1e-5);
    }

    /// x̂₀ from a v output: with the exact v the clean sample comes back.
    #[test]
    fn v_prediction_recovers_x0() {
        let device = Device::flex();
        let (x0, eps, ab) = ([0.7f32, -1.2], [0.3f32, 0.9], [0.9f32, 0.2]);
        let xt: Vec<f32> = (0..2)
            .map(|i| ab[i].sqrt() * x0[i] + (1.0 - ab[i]).sqrt() * eps[i])
            .collect();
        let v: Vec<f32> = (0..2)
            .map(|i| ab[i].sqrt() * eps[i] - (1.0 - ab[i]).sqrt() * x0[i])
            .collect();
        let t = |d: Vec<f32>| Tensor::<3>::from_data(TensorData::new(d, [2, 1, 1]), &device);
        let got = Prediction::V
            .x0(t(v), t(xt.clone()), &ab)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert!(
            (got[0] - 0.7).abs() < 1e-6 && (got[1] + 1.2).abs() < 1e-6,
            "{got:?}"
        );
        let same = Prediction::X0.x0(t(vec![1.0, 2.0]), t(xt), &ab);
        assert_eq!(
            same.into_data().try_to_vec::<f32>().unwrap(),
            vec![1.0, 2.0]
        );
    }

    #[test]
    fn step_embedding_is_sin_then_cos() {
        let e = step_embedding(&[2], 8, &Device::flex())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        // f_i = exp(−i·ln(10⁴)/3): f_0 = 1, f_3 = 1e-4.
        assert!((e[0] - 2f32.sin()).abs() < 1e-6);
        assert!((e[3] - (2e-4f32).sin()).abs() < 1e-7);
        assert!((e[4] - 2f32.cos()).abs() < 1e-6);
    }
}
