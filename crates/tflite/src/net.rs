//! A TFLite graph of convolutions, depthwise convolutions, additions, spatial means, fully
//! connected layers and sigmoids, rebuilt as a burn module with the file's weights.
//!
//! TFLite is NHWC with `[O, H, W, I]` convolution kernels, `[1, H, W, C·M]` depthwise kernels
//! and `[out, in]` fully connected weights; burn is NCHW with `[O, I / groups, H, W]` kernels
//! and `[in, out]` linear weights, so the weights are transposed once, here. A depthwise
//! convolution becomes a grouped convolution with one group per input channel: TFLite's
//! output channel `c·M + m` reads input channel `c`, as burn's group `c` of `M` outputs does.
//! DEQUANTIZE of a float16 constant is done at load time: f16 → f32 is exact, so the weights
//! are those TFLite's kernels multiply with.

use std::collections::HashMap;
use std::path::Path;

use burn::module::{Module, Param};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Initializer, Linear, LinearConfig, PaddingConfig2d};
use burn::store::{HalfPrecisionAdapter, ModuleSnapshot, SafetensorsStore};
use burn::tensor::activation::{relu, sigmoid, tanh};
use burn::tensor::{Device, Tensor, TensorData};

use crate::error::TfliteError;
use crate::model::{Activation, BuiltinOp, Model, Options, Padding, TensorInfo, TensorType};
use crate::plan::{ConvSpec, LinearSpec, NamedValue, Plan, Step, PLAN_FORMAT};

/// The network: its layers, and the plan that wires them.
#[derive(Module, Debug)]
pub struct GraphNet {
    convs: Vec<Conv2d>,
    linears: Vec<Linear>,
    #[module(skip)]
    plan: Plan,
    /// For each step, the values whose last reader it is (freed after it, so a batch does
    /// not keep every feature map of the network alive).
    #[module(skip)]
    frees: Vec<Vec<usize>>,
}

/// A value flowing through the graph.
#[derive(Clone)]
enum Value {
    /// `[N, C, H, W]`.
    Map(Tensor<4>),
    /// `[N, F]`.
    Flat(Tensor<2>),
}

impl Value {
    /// `[N, F]` in TFLite's element order (NHWC for a map).
    fn flat_nhwc(self) -> Tensor<2> {
        match self {
            Value::Flat(t) => t,
            Value::Map(t) => {
                let [n, c, h, w] = t.dims();
                t.permute([0, 2, 3, 1]).reshape([n, h * w * c])
            }
        }
    }
}

fn activate<const D: usize>(x: Tensor<D>, act: Activation) -> Tensor<D> {
    match act {
        Activation::None => x,
        Activation::Relu => relu(x),
        Activation::Relu6 => x.clamp(0.0, 6.0),
        Activation::ReluN1To1 => x.clamp(-1.0, 1.0),
        Activation::Tanh => tanh(x),
        // Refused when the plan is built or loaded.
        Activation::SignBit => x,
    }
}

/// TFLite's padding for one spatial dimension (`ComputePaddingHeightWidth` in TFLite's
/// kernels): SAME keeps `ceil(in / stride)` outputs and pads `total / 2` before, the rest
/// after — so an odd total, as a stride-2 3×3 convolution on an even side has, pads one more
/// at the bottom or right. Returns `(before, after, output size)`.
fn tflite_padding(
    padding: Padding,
    size: usize,
    kernel: usize,
    stride: usize,
    dilation: usize,
) -> (usize, usize, usize) {
    let span = (kernel - 1) * dilation + 1;
    match padding {
        Padding::Same => {
            let out = size.div_ceil(stride);
            let total = ((out - 1) * stride + span).saturating_sub(size);
            (total / 2, total - total / 2, out)
        }
        Padding::Valid => (0, 0, (size + stride).saturating_sub(span) / stride),
    }
}

/// Collects the plan and the weights while walking the TFLite graph.
struct Builder<'m> {
    model: &'m Model,
    tensors: &'m [TensorInfo],
    /// Outputs of DEQUANTIZE: constant f32 values.
    constants: HashMap<usize, Vec<f32>>,
    convs: Vec<(ConvSpec, Vec<f32>, Vec<f32>)>,
    linears: Vec<(LinearSpec, Vec<f32>, Vec<f32>)>,
    steps: Vec<Step>,
}

impl<'m> Builder<'m> {
    fn err(&self, op: usize, what: impl std::fmt::Display) -> TfliteError {
        let o = &self.model.main().map(|s| &s.operators[op]);
        let (name, at) = o
            .as_ref()
            .map_or((String::new(), 0), |o| (o.builtin.name(), o.offset));
        self.model.unsupported(format!(
            "operator {op} ({name}, table at byte {at}): {what}"
        ))
    }

    /// The shape of tensor `t` as `usize`s.
    fn dims(&self, op: usize, t: usize) -> Result<Vec<usize>, TfliteError> {
        let info = &self.tensors[t];
        info.shape
            .iter()
            .map(|&d| usize::try_from(d).ok().filter(|&d| d > 0))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| {
                self.err(
                    op,
                    format!("tensor {} has shape {:?}", info.name, info.shape),
                )
            })
    }

    /// An NHWC feature map's `[n, h, w, c]`.
    fn nhwc(&self, op: usize, t: usize) -> Result<[usize; 4], TfliteError> {
        let d = self.dims(op, t)?;
        <[usize; 4]>::try_from(d.as_slice())
            .map_err(|_| self.err(op, format!("tensor {t} is not 4-D: {d:?}")))
    }

    /// The f32 values of a constant tensor: a DEQUANTIZE output or a FLOAT32 buffer.
    fn constant(&self, op: usize, t: usize) -> Result<Vec<f32>, TfliteError> {
        if let Some(v) = self.constants.get(&t) {
            return Ok(v.clone());
        }
        let info = &self.tensors[t];
        if self.model.tensor_bytes(info).is_empty() {
            return Err(self.err(op, format!("tensor {} is not a constant", info.name)));
        }
        if info.dtype != TensorType::Float32 {
            return Err(self.err(
                op,
                format!(
                    "constant {} is {} without DEQUANTIZE",
                    info.name,
                    info.dtype.name()
                ),
            ));
        }
        self.model.tensor_f32(info)
    }

    /// A feature value: computed by the graph, not a constant.
    fn is_constant(&self, t: usize) -> bool {
        self.constants.contains_key(&t) || !self.model.tensor_bytes(&self.tensors[t]).is_empty()
    }

    fn index(&self, op: usize, list: &[i32], k: usize) -> Result<Option<usize>, TfliteError> {
        match list.get(k) {
            Some(&i) if i >= 0 => Ok(Some(i as usize)),
            Some(_) => Ok(None),
            None => Err(self.err(
                op,
                format!("has {} tensors where {} is read", list.len(), k + 1),
            )),
        }
    }

    fn required(&self, op: usize, list: &[i32], k: usize) -> Result<usize, TfliteError> {
        self.index(op, list, k)?
            .ok_or_else(|| self.err(op, format!("tensor {k} is omitted")))
    }

    fn activation(&self, op: usize, a: Activation) -> Result<Activation, TfliteError> {
        if a == Activation::SignBit {
            return Err(self.err(op, "SIGN_BIT activation"));
        }
        Ok(a)
    }

    fn feature(&self, op: usize, t: usize) -> Result<usize, TfliteError> {
        if self.is_constant(t) {
            return Err(self.err(op, format!("constant input {}", self.tensors[t].name)));
        }
        Ok(t)
    }

    fn conv(&mut self, op: usize, depthwise: bool) -> Result<(), TfliteError> {
        let o = &self.model.main()?.operators[op];
        let (x, wt) = (
            self.required(op, &o.inputs, 0)?,
            self.required(op, &o.inputs, 1)?,
        );
        let bias = self.index(op, &o.inputs, 2)?;
        let y = self.required(op, &o.outputs, 0)?;
        let (padding, stride, dilation, activation, multiplier) = match o.options {
            Options::Conv2D(c) => (c.padding, c.stride, c.dilation, c.activation, None),
            Options::DepthwiseConv2D(c) if depthwise => (
                c.padding,
                c.stride,
                c.dilation,
                c.activation,
                Some(c.depth_multiplier),
            ),
            other => return Err(self.err(op, format!("options {other:?}"))),
        };
        let pos = |v: [i32; 2]| v.map(|v| usize::try_from(v).ok().filter(|&v| v > 0));
        let (Some(sh), Some(sw)) = (pos(stride)[0], pos(stride)[1]) else {
            return Err(self.err(op, format!("stride {stride:?}")));
        };
        let (Some(dh), Some(dw)) = (pos(dilation)[0], pos(dilation)[1]) else {
            return Err(self.err(op, format!("dilation {dilation:?}")));
        };
        let [n, h, w, cin] = self.nhwc(op, self.feature(op, x)?)?;
        let [on, oh, ow, cout] = self.nhwc(op, y)?;
        let kshape = self.nhwc(op, wt)?;
        let (kh, kw) = (kshape[1], kshape[2]);
        let weights = self.constant(op, wt)?;
        // burn's layout [out, in / groups, kh, kw], from OHWI or depthwise 1HW(C·M).
        let (groups, oihw) = if depthwise {
            let m = cout / cin;
            let declared = multiplier.unwrap_or(0);
            if kshape[0] != 1 || kshape[3] != cout || m * cin != cout {
                return Err(self.err(
                    op,
                    format!("depthwise kernel {kshape:?} for {cin} → {cout}"),
                ));
            }
            // TFLite ignores the option in favour of the kernel's shape; a file where they
            // disagree was not written by a converter this crate was checked against.
            if declared != 0 && declared as usize != m {
                return Err(self.err(op, format!("depth_multiplier {declared}, kernel says {m}")));
            }
            let mut out = vec![0.0; weights.len()];
            for i in 0..kh * kw {
                for c in 0..cout {
                    out[c * kh * kw + i] = weights[i * cout + c];
                }
            }
            (cin, out)
        } else {
            let ci = kshape[3];
            if kshape[0] != cout || ci == 0 || cin % ci != 0 || cout % (cin / ci) != 0 {
                return Err(self.err(op, format!("kernel {kshape:?} for {cin} → {cout}")));
            }
            let mut out = vec![0.0; weights.len()];
            for oc in 0..cout {
                for i in 0..kh * kw {
                    for c in 0..ci {
                        out[(oc * ci + c) * kh * kw + i] = weights[(oc * kh * kw + i) * ci + c];
                    }
                }
            }
            (cin / ci, out)
        };
        let bias = match bias {
            Some(b) => self.constant(op, b)?,
            None => vec![0.0; cout],
        };
        if bias.len() != cout {
            return Err(self.err(op, format!("{} biases for {cout} outputs", bias.len())));
        }
        let (top, bottom, ph) = tflite_padding(padding, h, kh, sh, dh);
        let (left, right, pw) = tflite_padding(padding, w, kw, sw, dw);
        if [on, ph, pw] != [n, oh, ow] {
            return Err(self.err(op, format!("output {oh}x{ow}, padding gives {ph}x{pw}")));
        }
        let spec = ConvSpec {
            in_channels: cin,
            out_channels: cout,
            kernel: [kh, kw],
            stride: [sh, sw],
            dilation: [dh, dw],
            groups,
            padding: [top, left, bottom, right],
            activation: self.activation(op, activation)?,
        };
        self.steps.push(Step::Conv {
            layer: self.convs.len(),
            input: x,
            output: y,
        });
        self.convs.push((spec, oihw, bias));
        Ok(())
    }

    fn fully_connected(&mut self, op: usize) -> Result<(), TfliteError> {
        let o = &self.model.main()?.operators[op];
        let Options::FullyConnected(opt) = o.options else {
            return Err(self.err(op, format!("options {:?}", o.options)));
        };
        if opt.weights_format != 0 {
            return Err(self.err(op, format!("weights format {}", opt.weights_format)));
        }
        let x = self.feature(op, self.required(op, &o.inputs, 0)?)?;
        let wt = self.required(op, &o.inputs, 1)?;
        let y = self.required(op, &o.outputs, 0)?;
        let wd = self.dims(op, wt)?;
        let [out, inp] = <[usize; 2]>::try_from(wd.as_slice())
            .map_err(|_| self.err(op, format!("weights of shape {wd:?}")))?;
        let xd = self.dims(op, x)?;
        let yd = self.dims(op, y)?;
        // The batch must stay the first dimension for the layer to run on any batch: the
        // input has it first and one row of `inp` features per batch item.
        if xd.iter().skip(1).product::<usize>() != inp || yd != [xd[0], out] {
            return Err(self.err(
                op,
                format!("input {xd:?} and output {yd:?} for {inp} → {out}"),
            ));
        }
        let weights = self.constant(op, wt)?;
        let bias = match self.index(op, &o.inputs, 2)? {
            Some(b) => self.constant(op, b)?,
            None => vec![0.0; out],
        };
        if bias.len() != out {
            return Err(self.err(op, format!("{} biases for {out} outputs", bias.len())));
        }
        let mut io = vec![0.0; weights.len()];
        for r in 0..out {
            for c in 0..inp {
                io[c * out + r] = weights[r * inp + c];
            }
        }
        let spec = LinearSpec {
            in_features: inp,
            out_features: out,
            activation: self.activation(op, opt.activation)?,
        };
        self.steps.push(Step::FullyConnected {
            layer: self.linears.len(),
            input: x,
            output: y,
        });
        self.linears.push((spec, io, bias));
        Ok(())
    }

    fn operator(&mut self, op: usize) -> Result<(), TfliteError> {
        let o = &self.model.main()?.operators[op];
        match o.builtin {
            BuiltinOp::DEQUANTIZE => {
                let x = self.required(op, &o.inputs, 0)?;
                let y = self.required(op, &o.outputs, 0)?;
                let info = &self.tensors[x];
                if info.dtype != TensorType::Float16 || self.model.tensor_bytes(info).is_empty() {
                    return Err(
                        self.err(op, format!("input {} is not a FLOAT16 constant", info.name))
                    );
                }
                let values = self.model.tensor_f32(info)?;
                if self.tensors[y].dtype != TensorType::Float32
                    || self.tensors[y].elements() != Some(values.len())
                {
                    return Err(self.err(op, "output is not FLOAT32 of the input's shape"));
                }
                self.constants.insert(y, values);
            }
            BuiltinOp::CONV_2D => self.conv(op, false)?,
            BuiltinOp::DEPTHWISE_CONV_2D => self.conv(op, true)?,
            BuiltinOp::FULLY_CONNECTED => self.fully_connected(op)?,
            BuiltinOp::ADD => {
                let Options::Add(activation) = o.options else {
                    return Err(self.err(op, format!("options {:?}", o.options)));
                };
                let a = self.feature(op, self.required(op, &o.inputs, 0)?)?;
                let b = self.feature(op, self.required(op, &o.inputs, 1)?)?;
                let y = self.required(op, &o.outputs, 0)?;
                let (da, db, dy) = (self.dims(op, a)?, self.dims(op, b)?, self.dims(op, y)?);
                if da != db || da != dy || da.len() != 4 {
                    return Err(self.err(op, format!("broadcast {da:?} + {db:?} → {dy:?}")));
                }
                self.steps.push(Step::Add {
                    a,
                    b,
                    output: y,
                    activation: self.activation(op, activation)?,
                });
            }
            BuiltinOp::MEAN => {
                let Options::Reducer(keep_dims) = o.options else {
                    return Err(self.err(op, format!("options {:?}", o.options)));
                };
                let x = self.feature(op, self.required(op, &o.inputs, 0)?)?;
                let axes_t = self.required(op, &o.inputs, 1)?;
                let y = self.required(op, &o.outputs, 0)?;
                let [n, _, _, c] = self.nhwc(op, x)?;
                let mut axes: Vec<i32> = self
                    .model
                    .tensor_i32(&self.tensors[axes_t])?
                    .into_iter()
                    .map(|a| if a < 0 { a + 4 } else { a })
                    .collect();
                axes.sort_unstable();
                let want = if keep_dims {
                    vec![n, 1, 1, c]
                } else {
                    vec![n, c]
                };
                if axes != [1, 2] || self.dims(op, y)? != want {
                    return Err(self.err(op, format!("mean over axes {axes:?}")));
                }
                self.steps.push(Step::SpatialMean {
                    input: x,
                    output: y,
                    keep_dims,
                });
            }
            BuiltinOp::LOGISTIC => {
                let x = self.feature(op, self.required(op, &o.inputs, 0)?)?;
                let y = self.required(op, &o.outputs, 0)?;
                if self.dims(op, x)? != self.dims(op, y)? {
                    return Err(self.err(op, "output shape differs from the input's"));
                }
                self.steps.push(Step::Logistic {
                    input: x,
                    output: y,
                });
            }
            other => return Err(self.err(op, format!("{} is not supported", other.name()))),
        }
        Ok(())
    }
}

impl GraphNet {
    /// Rebuilds the main subgraph of `model` on `device`, with its weights.
    pub fn from_tflite(model: &Model, device: &Device) -> Result<GraphNet, TfliteError> {
        let sub = model.main()?;
        let mut b = Builder {
            model,
            tensors: &sub.tensors,
            constants: HashMap::new(),
            convs: Vec::new(),
            linears: Vec::new(),
            steps: Vec::new(),
        };
        let [input] = sub.inputs.as_slice() else {
            return Err(model.unsupported(format!(
                "{} inputs; one image input is run",
                sub.inputs.len()
            )));
        };
        let input = *input as usize;
        let in_info = &sub.tensors[input];
        let in_dims = in_info
            .shape
            .iter()
            .map(|&d| usize::try_from(d).ok().filter(|&d| d > 0))
            .collect::<Option<Vec<_>>>();
        let Some([_, h, w, c]) = in_dims
            .as_deref()
            .and_then(|d| <[usize; 4]>::try_from(d).ok())
        else {
            return Err(model.unsupported(format!(
                "input {} of shape {:?}; an NHWC image is run",
                in_info.name, in_info.shape
            )));
        };
        if in_info.dtype != TensorType::Float32 {
            return Err(model.unsupported(format!("input is {}", in_info.dtype.name())));
        }
        for op in 0..sub.operators.len() {
            b.operator(op)?;
        }
        let named = |t: usize| NamedValue {
            tensor: t,
            name: sub.tensors[t].name.clone(),
        };
        let plan = Plan {
            format: PLAN_FORMAT.into(),
            source: model.source.clone(),
            input: named(input),
            input_chw: [c, h, w],
            tensors: sub.tensors.len(),
            convs: b.convs.iter().map(|(s, ..)| s.clone()).collect(),
            linears: b.linears.iter().map(|(s, ..)| s.clone()).collect(),
            steps: b.steps,
            outputs: sub.outputs.iter().map(|&t| named(t as usize)).collect(),
        };
        let mut net = GraphNet::new(plan, device)
            .map_err(|e| model.unsupported(format!("the rebuilt graph: {e}")))?;
        for (layer, (_, w, bias)) in net.convs.iter_mut().zip(b.convs) {
            let dims = layer.weight.val().dims();
            let c = [dims[0]];
            layer.weight = Param::from_tensor(Tensor::from_data(TensorData::new(w, dims), device));
            layer.bias = Some(Param::from_tensor(Tensor::from_data(
                TensorData::new(bias, c),
                device,
            )));
        }
        for (layer, (_, w, bias)) in net.linears.iter_mut().zip(b.linears) {
            let dims = layer.weight.val().dims();
            let o = [dims[1]];
            layer.weight = Param::from_tensor(Tensor::from_data(TensorData::new(w, dims), device));
            layer.bias = Some(Param::from_tensor(Tensor::from_data(
                TensorData::new(bias, o),
                device,
            )));
        }
        Ok(net)
    }

    /// Layers for `plan` with zero weights (to be loaded), after checking the plan.
    pub fn new(plan: Plan, device: &Device) -> Result<GraphNet, String> {
        plan.shapes()?;
        let activations = plan
            .convs
            .iter()
            .map(|c| c.activation)
            .chain(plan.linears.iter().map(|l| l.activation))
            .chain(plan.steps.iter().filter_map(|s| match s {
                Step::Add { activation, .. } => Some(*activation),
                _ => None,
            }));
        if activations.into_iter().any(|a| a == Activation::SignBit) {
            return Err("SIGN_BIT activation".into());
        }
        let convs = plan
            .convs
            .iter()
            .map(|s| {
                let [top, left, bottom, right] = s.padding;
                Conv2dConfig::new([s.in_channels, s.out_channels], s.kernel)
                    .with_stride(s.stride)
                    .with_dilation(s.dilation)
                    .with_groups(s.groups)
                    .with_padding(PaddingConfig2d::Explicit(top, left, bottom, right))
                    .with_initializer(Initializer::Zeros)
                    .init(device)
            })
            .collect();
        let linears = plan
            .linears
            .iter()
            .map(|s| {
                LinearConfig::new(s.in_features, s.out_features)
                    .with_initializer(Initializer::Zeros)
                    .init(device)
            })
            .collect();
        let mut last = vec![None; plan.tensors];
        for (n, step) in plan.steps.iter().enumerate() {
            for t in reads(step) {
                last[t] = Some(n);
            }
        }
        let mut frees = vec![Vec::new(); plan.steps.len()];
        for (t, l) in last.iter().enumerate() {
            if let Some(n) = *l {
                if !plan.outputs.iter().any(|o| o.tensor == t) {
                    frees[n].push(t);
                }
            }
        }
        Ok(GraphNet {
            convs,
            linears,
            plan,
            frees,
        })
    }

    /// The plan the network runs.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Runs the graph on `input` `[N, C, H, W]` (the TFLite input, NHWC there, as NCHW).
    /// Returns each output as `[N, F]` in TFLite's element order.
    pub fn forward(&self, input: Tensor<4>) -> Result<Vec<Tensor<2>>, TfliteError> {
        Ok(self.forward_traced(input, &[])?.0)
    }

    /// [`GraphNet::forward`], also returning the values of tensors `keep` (TFLite indices;
    /// `[N, F]` in TFLite's NHWC order, `None` for an index the plan does not compute).
    #[allow(clippy::type_complexity)]
    pub fn forward_traced(
        &self,
        input: Tensor<4>,
        keep: &[usize],
    ) -> Result<(Vec<Tensor<2>>, Vec<Option<Tensor<2>>>), TfliteError> {
        let [n, c, h, w] = input.dims();
        let [ec, eh, ew] = self.plan.input_chw;
        if n == 0 || [c, h, w] != self.plan.input_chw {
            return Err(TfliteError::InputShape {
                expected: [n.max(1), ec, eh, ew],
                got: [n, c, h, w],
            });
        }
        let mut values: Vec<Option<Value>> = vec![None; self.plan.tensors];
        let mut kept: Vec<Option<Tensor<2>>> = vec![None; keep.len()];
        values[self.plan.input.tensor] = Some(Value::Map(input));
        let take = |values: &Vec<Option<Value>>, t: usize| {
            // The plan was checked: every value is computed before it is read.
            values[t].clone().expect("checked plan")
        };
        for (k, step) in self.plan.steps.iter().enumerate() {
            let (output, value) = match *step {
                Step::Conv {
                    layer,
                    input,
                    output,
                } => {
                    let Value::Map(x) = take(&values, input) else {
                        unreachable!("checked plan: conv input is a map")
                    };
                    let spec = &self.plan.convs[layer];
                    let y = self.convs[layer].forward(x);
                    (output, Value::Map(activate(y, spec.activation)))
                }
                Step::FullyConnected {
                    layer,
                    input,
                    output,
                } => {
                    let x = take(&values, input).flat_nhwc();
                    let y = self.linears[layer].forward(x);
                    let act = self.plan.linears[layer].activation;
                    (output, Value::Flat(activate(y, act)))
                }
                Step::Add {
                    a,
                    b,
                    output,
                    activation,
                } => {
                    let v = match (take(&values, a), take(&values, b)) {
                        (Value::Map(a), Value::Map(b)) => Value::Map(activate(a + b, activation)),
                        (a, b) => Value::Flat(activate(a.flat_nhwc() + b.flat_nhwc(), activation)),
                    };
                    (output, v)
                }
                Step::SpatialMean {
                    input,
                    output,
                    keep_dims,
                } => {
                    let Value::Map(x) = take(&values, input) else {
                        unreachable!("checked plan: mean input is a map")
                    };
                    let [n, c, h, w] = x.dims();
                    // One reduction over h·w, as TFLite's MEAN sums the window then divides.
                    let m = x.reshape([n, c, h * w]).mean_dim(2).reshape([n, c]);
                    let v = if keep_dims {
                        Value::Map(m.reshape([n, c, 1, 1]))
                    } else {
                        Value::Flat(m)
                    };
                    (output, v)
                }
                Step::Logistic { input, output } => {
                    let v = match take(&values, input) {
                        Value::Map(x) => Value::Map(sigmoid(x)),
                        Value::Flat(x) => Value::Flat(sigmoid(x)),
                    };
                    (output, v)
                }
            };
            for (slot, &t) in kept.iter_mut().zip(keep) {
                if t == output {
                    *slot = Some(value.clone().flat_nhwc());
                }
            }
            values[output] = Some(value);
            for &t in &self.frees[k] {
                values[t] = None;
            }
        }
        let outputs = self
            .plan
            .outputs
            .iter()
            .map(|o| take(&values, o.tensor).flat_nhwc())
            .collect();
        Ok((outputs, kept))
    }

    /// Writes the network: the plan as JSON to `config`, the weights as float32 safetensors
    /// to `weights` (tensor names are the module's: `convs.3.weight`, `linears.0.bias`, …).
    pub fn save(&self, config: &Path, weights: &Path) -> Result<(), TfliteError> {
        self.save_as(config, weights, WeightStorage::F32)
    }

    /// [`GraphNet::save`] with the weights stored as `storage`. [`WeightStorage::F16`] is
    /// refused (naming the tensor) unless every weight is exactly a float16 number, as those
    /// of a graph whose weights TFLite DEQUANTIZEs from float16 are: then loading gives back
    /// the very float32 weights, and the file is half the size.
    pub fn save_as(
        &self,
        config: &Path,
        weights: &Path,
        storage: WeightStorage,
    ) -> Result<(), TfliteError> {
        let fail = |path: &Path, e: &dyn std::fmt::Display| TfliteError::Export {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        if storage == WeightStorage::F16 {
            if let Some(name) = self.first_weight_not_f16() {
                return Err(fail(
                    weights,
                    &format!("{name} has values that float16 cannot hold exactly"),
                ));
            }
        }
        let text = serde_json::to_string_pretty(&self.plan).map_err(|e| fail(config, &e))?;
        write_atomic(config, (text + "\n").as_bytes())?;
        let bytes = self.weight_bytes(storage).map_err(|e| fail(weights, &e))?;
        write_atomic(weights, &bytes)
    }

    /// The safetensors bytes of the weights, stored as `storage` (unchecked).
    fn weight_bytes(&self, storage: WeightStorage) -> Result<Vec<u8>, String> {
        let mut store = SafetensorsStore::from_bytes(None)
            .clear_metadata()
            .metadata("producer", "egomocap-tflite (burn 0.22.1)")
            .metadata("plan_format", PLAN_FORMAT);
        if storage == WeightStorage::F16 {
            store = store.with_to_adapter(HalfPrecisionAdapter::new());
        }
        self.save_into(&mut store).map_err(|e| e.to_string())?;
        store.get_bytes().map_err(|e| e.to_string())
    }

    /// The name of the first weight tensor with a value float16 does not hold exactly.
    fn first_weight_not_f16(&self) -> Option<String> {
        let exact = |t: Tensor<1>| {
            let v = t.into_data().try_to_vec::<f32>().unwrap_or_default();
            v.iter().all(|&x| half::f16::from_f32(x).to_f32() == x)
        };
        let flat = |p: &Param<Tensor<2>>| p.val().flatten::<1>(0, 1);
        for (n, c) in self.convs.iter().enumerate() {
            if !exact(c.weight.val().flatten(0, 3)) {
                return Some(format!("convs.{n}.weight"));
            }
            if c.bias.as_ref().is_some_and(|b| !exact(b.val())) {
                return Some(format!("convs.{n}.bias"));
            }
        }
        for (n, l) in self.linears.iter().enumerate() {
            if !exact(flat(&l.weight)) {
                return Some(format!("linears.{n}.weight"));
            }
            if l.bias.as_ref().is_some_and(|b| !exact(b.val())) {
                return Some(format!("linears.{n}.bias"));
            }
        }
        None
    }

    /// Reads a network written by [`GraphNet::save`] or [`GraphNet::save_as`]; every tensor
    /// must be in the weights file with the shape the plan gives it.
    pub fn load(config: &Path, weights: &Path, device: &Device) -> Result<GraphNet, TfliteError> {
        let text = std::fs::read_to_string(config).map_err(|source| TfliteError::Io {
            path: config.to_path_buf(),
            source,
        })?;
        let bytes = std::fs::read(weights).map_err(|source| TfliteError::Io {
            path: weights.to_path_buf(),
            source,
        })?;
        GraphNet::from_export_bytes(&text, bytes, config, weights, device)
    }

    /// [`GraphNet::load`] of an export held in memory (e.g. embedded in a binary); `config`
    /// and `weights` name the two parts in errors.
    pub fn from_export_bytes(
        plan_json: &str,
        weight_bytes: Vec<u8>,
        config: &Path,
        weights: &Path,
        device: &Device,
    ) -> Result<GraphNet, TfliteError> {
        let fail = |path: &Path, message: String| TfliteError::Export {
            path: path.to_path_buf(),
            message,
        };
        let plan: Plan =
            serde_json::from_str(plan_json).map_err(|e| fail(config, e.to_string()))?;
        let mut net = GraphNet::new(plan, device).map_err(|m| fail(config, m))?;
        let storage = stored_as(&weight_bytes).map_err(|m| fail(weights, m))?;
        let mut store = SafetensorsStore::from_bytes(Some(weight_bytes));
        if storage == WeightStorage::F16 {
            store = store.with_from_adapter(HalfPrecisionAdapter::new());
        }
        net.load_from(&mut store)
            .map_err(|e| fail(weights, e.to_string()))?;
        Ok(net)
    }
}

/// How an export stores its weights ([`GraphNet::save_as`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeightStorage {
    /// float32, whatever the weights.
    F32,
    /// float16: only for weights that float16 holds exactly (checked when saving).
    F16,
}

/// The storage of a safetensors file's tensors, from its header: all F32 or all F16 (a mix,
/// or another type, is refused: this crate writes neither).
fn stored_as(bytes: &[u8]) -> Result<WeightStorage, String> {
    let short = || "not a safetensors file (shorter than its header)".to_string();
    let len = bytes.get(..8).ok_or_else(short)?;
    let len = u64::from_le_bytes(len.try_into().expect("8 bytes"));
    let end = usize::try_from(len)
        .ok()
        .and_then(|l| l.checked_add(8))
        .filter(|&e| e <= bytes.len())
        .ok_or_else(short)?;
    let header: serde_json::Map<String, serde_json::Value> = serde_json::from_slice(&bytes[8..end])
        .map_err(|e| format!("safetensors header (bytes 8..{end}): {e}"))?;
    let mut kinds = header
        .iter()
        .filter(|(k, _)| k.as_str() != "__metadata__")
        .map(|(k, v)| (k, v.get("dtype").and_then(|d| d.as_str()).unwrap_or("?")));
    let Some((first, dtype)) = kinds.next() else {
        return Ok(WeightStorage::F32);
    };
    let storage = match dtype {
        "F32" => WeightStorage::F32,
        "F16" => WeightStorage::F16,
        other => return Err(format!("tensor {first} is {other}, not F32 or F16")),
    };
    if let Some((k, d)) = kinds.find(|(_, d)| *d != dtype) {
        return Err(format!("tensor {k} is {d} where {first} is {dtype}"));
    }
    Ok(storage)
}

/// Writes `bytes` to `path` through a temporary file beside it and a rename, so a reader
/// never sees half a file.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TfliteError> {
    let io = |source| TfliteError::Io {
        path: path.to_path_buf(),
        source,
    };
    let name = path
        .file_name()
        .map_or_else(Default::default, |n| n.to_os_string());
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(&name);
    tmp_name.push(format!(".{}.tmp", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}

/// The values a step reads.
fn reads(step: &Step) -> Vec<usize> {
    match *step {
        Step::Conv { input, .. }
        | Step::FullyConnected { input, .. }
        | Step::SpatialMean { input, .. }
        | Step::Logistic { input, .. } => vec![input],
        Step::Add { a, b, .. } => vec![a, b],
    }
}
