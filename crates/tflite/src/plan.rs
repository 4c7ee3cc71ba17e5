//! The layer sequence of a TFLite graph as this crate runs it, serialisable so an exported
//! network loads without the `.tflite` file.
//!
//! Values are named by their TFLite tensor index, so an intermediate can be compared with the
//! reference interpreter's tensor of the same index. Feature maps are NCHW (burn's layout)
//! inside the network; [`Step::FullyConnected`] flattens in TFLite's NHWC order, and outputs
//! come out in it.

use serde::{Deserialize, Serialize};

use crate::model::Activation;

/// The format tag written in every exported configuration.
pub const PLAN_FORMAT: &str = "egomocap-tflite-plan/1";

/// A convolution layer (burn `Conv2d`, weights `[out, in / groups, kh, kw]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConvSpec {
    pub in_channels: usize,
    pub out_channels: usize,
    /// `[h, w]`.
    pub kernel: [usize; 2],
    /// `[h, w]`.
    pub stride: [usize; 2],
    /// `[h, w]`.
    pub dilation: [usize; 2],
    /// 1 for CONV_2D, the input channels for DEPTHWISE_CONV_2D.
    pub groups: usize,
    /// Zero padding `[top, left, bottom, right]`: TFLite's SAME padding resolved for the
    /// graph's input size, which puts the odd pixel at the bottom and right.
    pub padding: [usize; 4],
    pub activation: Activation,
}

/// A fully connected layer (burn `Linear`, weights `[in, out]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearSpec {
    pub in_features: usize,
    pub out_features: usize,
    pub activation: Activation,
}

/// One operation; `input`, `output`, `a`, `b` are TFLite tensor indices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Step {
    /// `convs[layer]` (CONV_2D or DEPTHWISE_CONV_2D).
    Conv {
        layer: usize,
        input: usize,
        output: usize,
    },
    /// `linears[layer]` on the input flattened in NHWC order.
    FullyConnected {
        layer: usize,
        input: usize,
        output: usize,
    },
    /// Element-wise sum of two values of one shape.
    Add {
        a: usize,
        b: usize,
        output: usize,
        activation: Activation,
    },
    /// The mean over height and width (TFLite MEAN over NHWC axes 1 and 2).
    SpatialMean {
        input: usize,
        output: usize,
        keep_dims: bool,
    },
    /// The logistic sigmoid.
    Logistic { input: usize, output: usize },
}

/// A named graph value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NamedValue {
    /// TFLite tensor index.
    pub tensor: usize,
    /// TFLite tensor name.
    pub name: String,
}

/// The whole network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// [`PLAN_FORMAT`].
    pub format: String,
    /// Where the graph came from (file name and sha256, as the exporter wrote them).
    pub source: String,
    /// The image input.
    pub input: NamedValue,
    /// `[channels, height, width]` of the input (the batch is free).
    pub input_chw: [usize; 3],
    /// Number of tensors of the TFLite subgraph (value indices are below it).
    pub tensors: usize,
    pub convs: Vec<ConvSpec>,
    pub linears: Vec<LinearSpec>,
    pub steps: Vec<Step>,
    /// The outputs, in the subgraph's order.
    pub outputs: Vec<NamedValue>,
}

/// The shape of a value without its batch dimension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValueShape {
    /// A feature map `[c, h, w]`.
    Map([usize; 3]),
    /// A feature vector.
    Flat(usize),
}

impl ValueShape {
    /// Number of elements per batch item.
    pub fn features(&self) -> usize {
        match *self {
            ValueShape::Map([c, h, w]) => c * h * w,
            ValueShape::Flat(f) => f,
        }
    }
}

// Bounds that no sensible network exceeds; they keep a hostile configuration from asking for
// huge weight tensors (a layer is allocated before its weights are read).
const MAX_CHANNELS: usize = 1 << 16;
const MAX_KERNEL: usize = 64;
const MAX_SIDE: usize = 1 << 14;
const MAX_FEATURES: usize = 1 << 24;
const MAX_WEIGHTS: usize = 1 << 28;

impl ConvSpec {
    /// Output `[h, w]` for an input of `[h, w]`, `None` when the kernel does not fit.
    pub fn output_hw(&self, h: usize, w: usize) -> Option<[usize; 2]> {
        let one = |size: usize, k: usize, s: usize, d: usize, before: usize, after: usize| {
            let span = (k - 1).checked_mul(d)? + 1;
            let padded = size + before + after;
            (padded >= span).then(|| (padded - span) / s + 1)
        };
        let [t, l, b, r] = self.padding;
        Some([
            one(h, self.kernel[0], self.stride[0], self.dilation[0], t, b)?,
            one(w, self.kernel[1], self.stride[1], self.dilation[1], l, r)?,
        ])
    }

    fn check(&self) -> Result<(), String> {
        let positive = self.kernel.iter().chain(&self.stride).chain(&self.dilation);
        if positive.clone().any(|&v| v == 0) || self.groups == 0 {
            return Err(format!(
                "{self:?}: a zero kernel, stride, dilation or group count"
            ));
        }
        if self.kernel.iter().any(|&k| k > MAX_KERNEL)
            || self
                .stride
                .iter()
                .chain(&self.dilation)
                .any(|&v| v > MAX_SIDE)
            || self.padding.iter().any(|&p| p > MAX_SIDE)
        {
            return Err(format!(
                "{self:?}: kernel, stride, dilation or padding too large"
            ));
        }
        let c = [self.in_channels, self.out_channels];
        if c.iter().any(|&c| c == 0 || c > MAX_CHANNELS)
            || self.in_channels % self.groups != 0
            || self.out_channels % self.groups != 0
        {
            return Err(format!("{self:?}: channels do not split into the groups"));
        }
        let weights = self.out_channels * (self.in_channels / self.groups) * self.kernel[0];
        if weights.saturating_mul(self.kernel[1]) > MAX_WEIGHTS {
            return Err(format!("{self:?}: too many weights"));
        }
        Ok(())
    }
}

impl Plan {
    /// Checks that every layer is sensible, every step reads values produced before it with
    /// the shapes it needs, and every output exists; returns the shape of each tensor index
    /// (`None` for those the plan never produces). A plan that passes runs without panicking
    /// on an input of shape `[N, input_chw]`.
    pub fn shapes(&self) -> Result<Vec<Option<ValueShape>>, String> {
        if self.format != PLAN_FORMAT {
            return Err(format!(
                "format {:?}, expected {PLAN_FORMAT:?}",
                self.format
            ));
        }
        if self.tensors > MAX_FEATURES {
            return Err(format!("{} tensors", self.tensors));
        }
        let [c, h, w] = self.input_chw;
        if c == 0 || h == 0 || w == 0 || c > MAX_CHANNELS || h > MAX_SIDE || w > MAX_SIDE {
            return Err(format!("input of [c, h, w] = {:?}", self.input_chw));
        }
        for (i, l) in self.linears.iter().enumerate() {
            if l.in_features == 0
                || l.out_features == 0
                || l.in_features > MAX_FEATURES
                || l.out_features > MAX_FEATURES
                || l.in_features.saturating_mul(l.out_features) > MAX_WEIGHTS
            {
                return Err(format!("linear {i}: {l:?}"));
            }
        }
        for (i, conv) in self.convs.iter().enumerate() {
            conv.check().map_err(|e| format!("conv {i}: {e}"))?;
        }
        let mut shapes: Vec<Option<ValueShape>> = vec![None; self.tensors];
        let slot = |t: usize| -> Result<usize, String> {
            (t < self.tensors)
                .then_some(t)
                .ok_or_else(|| format!("tensor {t} of {}", self.tensors))
        };
        shapes[slot(self.input.tensor)?] = Some(ValueShape::Map(self.input_chw));
        for (n, step) in self.steps.iter().enumerate() {
            let at = |e: String| format!("step {n} ({step:?}): {e}");
            let get = |shapes: &[Option<ValueShape>], t: usize| {
                slot(t)
                    .and_then(|t| {
                        shapes[t].ok_or_else(|| format!("tensor {t} is not computed yet"))
                    })
                    .map_err(at)
            };
            let (output, shape) = match *step {
                Step::Conv {
                    layer,
                    input,
                    output,
                } => {
                    let spec = self
                        .convs
                        .get(layer)
                        .ok_or_else(|| at(format!("no conv layer {layer}")))?;
                    let ValueShape::Map([c, h, w]) = get(&shapes, input)? else {
                        return Err(at("input is not a feature map".into()));
                    };
                    if c != spec.in_channels {
                        return Err(at(format!("{c} channels into {}", spec.in_channels)));
                    }
                    let [oh, ow] = spec
                        .output_hw(h, w)
                        .ok_or_else(|| at(format!("kernel larger than the {h}x{w} input")))?;
                    (output, ValueShape::Map([spec.out_channels, oh, ow]))
                }
                Step::FullyConnected {
                    layer,
                    input,
                    output,
                } => {
                    let spec = self
                        .linears
                        .get(layer)
                        .ok_or_else(|| at(format!("no linear layer {layer}")))?;
                    let f = get(&shapes, input)?.features();
                    if f != spec.in_features {
                        return Err(at(format!("{f} features into {}", spec.in_features)));
                    }
                    (output, ValueShape::Flat(spec.out_features))
                }
                Step::Add { a, b, output, .. } => {
                    let (sa, sb) = (get(&shapes, a)?, get(&shapes, b)?);
                    if sa != sb {
                        return Err(at(format!("adds {sa:?} and {sb:?}")));
                    }
                    (output, sa)
                }
                Step::SpatialMean {
                    input,
                    output,
                    keep_dims,
                } => {
                    let ValueShape::Map([c, ..]) = get(&shapes, input)? else {
                        return Err(at("input is not a feature map".into()));
                    };
                    let shape = if keep_dims {
                        ValueShape::Map([c, 1, 1])
                    } else {
                        ValueShape::Flat(c)
                    };
                    (output, shape)
                }
                Step::Logistic { input, output } => (output, get(&shapes, input)?),
            };
            let output = slot(output).map_err(at)?;
            if shapes[output].is_some() {
                return Err(at(format!("tensor {output} is written twice")));
            }
            shapes[output] = Some(shape);
        }
        for o in &self.outputs {
            if slot(o.tensor).ok().and_then(|t| shapes[t]).is_none() {
                return Err(format!(
                    "output {} (tensor {}) is never computed",
                    o.name, o.tensor
                ));
            }
        }
        Ok(shapes)
    }
}
