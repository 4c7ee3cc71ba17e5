//! The ViT backbone of FisheyeViT (reference-method §2.5): a linear embedding of each patch's
//! 3·M² numbers, a learned positional embedding, pre-norm blocks (LayerNorm ε 1e-6, exact-erf
//! GELU, drop-path), a final LayerNorm. No class token. Tokens are `(B, N², C)` in patch order
//! `n = row·N + column`.

use burn::module::{Module, Param};
use burn::nn::{Initializer, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::{gelu, softmax};
use burn::tensor::{Device, Distribution, Tensor};

/// Weight initialisation of the reference (`init_weights(None)`): N(0, 0.02) weights (the
/// reference truncates at ±2σ), zero biases.
fn linear(d_in: usize, d_out: usize, device: &Device) -> Linear {
    let mut l = LinearConfig::new(d_in, d_out)
        .with_initializer(Initializer::Normal {
            mean: 0.0,
            std: 0.02,
        })
        .init(device);
    l.bias = l
        .bias
        .map(|b| Param::from_tensor(Tensor::zeros(b.val().shape(), device)));
    l
}

fn layer_norm(d: usize, device: &Device) -> LayerNorm {
    LayerNormConfig::new(d).with_epsilon(1e-6).init(device)
}

/// One pre-norm transformer block.
#[derive(Module, Debug)]
pub struct Block {
    pub(crate) norm1: LayerNorm,
    pub(crate) qkv: Linear,
    pub(crate) proj: Linear,
    pub(crate) norm2: LayerNorm,
    pub(crate) fc1: Linear,
    pub(crate) fc2: Linear,
    heads: usize,
    /// Probability of dropping this block's residual branches per sample (training only).
    drop_path: f64,
}

impl Block {
    fn new(width: usize, heads: usize, mlp: usize, drop_path: f64, device: &Device) -> Self {
        Block {
            norm1: layer_norm(width, device),
            qkv: linear(width, 3 * width, device),
            proj: linear(width, width, device),
            norm2: layer_norm(width, device),
            fc1: linear(width, mlp, device),
            fc2: linear(mlp, width, device),
            heads,
            drop_path,
        }
    }

    fn attention(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, t, c] = x.dims();
        let (h, dh) = (self.heads, c / self.heads);
        let qkv = self.qkv.forward(x);
        let split = |k: usize| {
            qkv.clone()
                .narrow(2, k * c, c)
                .reshape([b, t, h, dh])
                .swap_dims(1, 2)
        };
        let (q, k, v) = (split(0), split(1), split(2));
        let scores = q
            .matmul(k.swap_dims(2, 3))
            .mul_scalar((dh as f64).powf(-0.5));
        let out = softmax(scores, 3).matmul(v);
        self.proj.forward(out.swap_dims(1, 2).reshape([b, t, c]))
    }

    /// Stochastic depth: zero a residual branch for whole samples, scaling the kept ones.
    fn drop(&self, branch: Tensor<3>) -> Tensor<3> {
        if self.drop_path == 0.0 || !branch.device().is_autodiff() {
            return branch;
        }
        let [b, _, _] = branch.dims();
        let keep = 1.0 - self.drop_path;
        let mask = Tensor::<3>::random([b, 1, 1], Distribution::Bernoulli(keep), &branch.device());
        branch * mask.div_scalar(keep)
    }

    /// This block with both residual branches' output projections (attention `proj`, MLP
    /// `fc2`) set to zero, weights and biases: it maps every input to itself, while the
    /// gradients of those projections are not zero, so training can grow it into a real block.
    fn into_identity(mut self) -> Self {
        let zero = |l: Linear| {
            let w = l.weight.val();
            let device = w.device();
            Linear {
                weight: Param::from_tensor(Tensor::zeros(w.shape(), &device)),
                bias: l
                    .bias
                    .map(|b| Param::from_tensor(Tensor::zeros(b.val().shape(), &device))),
            }
        };
        self.proj = zero(self.proj);
        self.fc2 = zero(self.fc2);
        self
    }

    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let x = x.clone() + self.drop(self.attention(self.norm1.forward(x)));
        let m = self
            .fc2
            .forward(gelu(self.fc1.forward(self.norm2.forward(x.clone()))));
        x + self.drop(m)
    }
}

/// The backbone: tokens of 3·M² numbers in, `(B, N², C)` features out.
#[derive(Module, Debug)]
pub struct Vit {
    pub(crate) embed: Linear,
    pub(crate) pos: Param<Tensor<3>>,
    pub(crate) blocks: Vec<Block>,
    pub(crate) norm: LayerNorm,
}

impl Vit {
    /// A freshly initialised backbone for `tokens` tokens of `token_len` numbers.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        tokens: usize,
        token_len: usize,
        width: usize,
        depth: usize,
        heads: usize,
        mlp: usize,
        drop_path: f64,
        device: &Device,
    ) -> Self {
        let rates: Vec<f64> = (0..depth)
            .map(|i| {
                if depth > 1 {
                    drop_path * i as f64 / (depth - 1) as f64
                } else {
                    0.0
                }
            })
            .collect();
        Vit {
            embed: linear(token_len, width, device),
            pos: Param::from_tensor(Tensor::random(
                [1, tokens, width],
                Distribution::Normal(0.0, 0.02),
                device,
            )),
            blocks: rates
                .into_iter()
                .map(|r| Block::new(width, heads, mlp, r, device))
                .collect(),
            norm: layer_norm(width, device),
        }
    }

    /// Number of transformer blocks.
    pub fn depth(&self) -> usize {
        self.blocks.len()
    }

    /// This backbone with blocks `from..` turned into identities ([`Block::into_identity`]):
    /// a backbone of `from` trained blocks made deeper computes exactly what it did before.
    pub fn with_identity_blocks_from(mut self, from: usize) -> Self {
        self.blocks = self
            .blocks
            .into_iter()
            .enumerate()
            .map(|(i, b)| if i >= from { b.into_identity() } else { b })
            .collect();
        self
    }

    /// `(B, T, 3·M²)` → `(B, T, C)`.
    pub fn forward(&self, tokens: Tensor<3>) -> Tensor<3> {
        let mut x = self.embed.forward(tokens) + self.pos.val();
        for b in &self.blocks {
            x = b.forward(x);
        }
        self.norm.forward(x)
    }
}
