//! The part of the TFLite schema (`schema.fbs`, schema version 3) this crate reads: the model,
//! its subgraphs, tensors, operators with the options of the operators it runs, operator codes
//! and buffers.
//!
//! Field numbers are those of `schema.fbs` (a union takes two: its type, then its value). The
//! buffers stay in the file's bytes; [`Model::tensor_f32`] decodes a constant tensor on demand.

use std::ops::Range;
use std::path::Path;

use half::f16;

use crate::error::TfliteError;
use crate::flat::{FlatError, FlatResult, Table};

/// The file identifier TFLite writes at bytes 4..8.
pub const FILE_IDENTIFIER: &[u8; 4] = b"TFL3";

/// Element type of a tensor (`TensorType` in the schema).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TensorType {
    Float32,
    Float16,
    Int32,
    UInt8,
    Int64,
    String,
    Bool,
    Int16,
    Int8,
    Float64,
    /// Any other code (complex, resource, 4-bit, …), kept so the graph can still be listed.
    Other(i8),
}

impl TensorType {
    fn from_code(code: i8) -> Self {
        match code {
            0 => TensorType::Float32,
            1 => TensorType::Float16,
            2 => TensorType::Int32,
            3 => TensorType::UInt8,
            4 => TensorType::Int64,
            5 => TensorType::String,
            6 => TensorType::Bool,
            7 => TensorType::Int16,
            9 => TensorType::Int8,
            10 => TensorType::Float64,
            c => TensorType::Other(c),
        }
    }

    /// The schema's name (`FLOAT32`, …).
    pub fn name(&self) -> String {
        match self {
            TensorType::Float32 => "FLOAT32".into(),
            TensorType::Float16 => "FLOAT16".into(),
            TensorType::Int32 => "INT32".into(),
            TensorType::UInt8 => "UINT8".into(),
            TensorType::Int64 => "INT64".into(),
            TensorType::String => "STRING".into(),
            TensorType::Bool => "BOOL".into(),
            TensorType::Int16 => "INT16".into(),
            TensorType::Int8 => "INT8".into(),
            TensorType::Float64 => "FLOAT64".into(),
            TensorType::Other(c) => format!("type {c}"),
        }
    }
}

/// Affine quantization of a tensor: `real = scale · (q − zero_point)`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Quantization {
    pub scale: Vec<f32>,
    pub zero_point: Vec<i64>,
    /// The axis the per-channel scales run along.
    pub quantized_dimension: i32,
    /// A `QuantizationDetails` union (custom or blockwise) is present; not supported.
    pub has_details: bool,
}

/// One tensor of a subgraph.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorInfo {
    /// NHWC for images, `[out, in]` for fully connected weights, `[O, H, W, I]` for
    /// convolution kernels.
    pub shape: Vec<i32>,
    pub dtype: TensorType,
    /// Index into [`Model::buffers`]; buffer 0 is the empty sentinel.
    pub buffer: u32,
    pub name: String,
    pub quantization: Option<Quantization>,
    /// The tensor is stored sparse (`SparsityParameters`); not supported for constants.
    pub sparse: bool,
}

impl TensorInfo {
    /// Number of elements, `None` when a dimension is negative (unknown) or the product
    /// overflows.
    pub fn elements(&self) -> Option<usize> {
        self.shape.iter().try_fold(1usize, |n, &d| {
            usize::try_from(d).ok().and_then(|d| n.checked_mul(d))
        })
    }
}

/// A builtin operator's code (`BuiltinOperator`); the ones this crate names have constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BuiltinOp(pub i32);

impl BuiltinOp {
    pub const ADD: BuiltinOp = BuiltinOp(0);
    pub const AVERAGE_POOL_2D: BuiltinOp = BuiltinOp(1);
    pub const CONCATENATION: BuiltinOp = BuiltinOp(2);
    pub const CONV_2D: BuiltinOp = BuiltinOp(3);
    pub const DEPTHWISE_CONV_2D: BuiltinOp = BuiltinOp(4);
    pub const DEQUANTIZE: BuiltinOp = BuiltinOp(6);
    pub const FULLY_CONNECTED: BuiltinOp = BuiltinOp(9);
    pub const LOGISTIC: BuiltinOp = BuiltinOp(14);
    pub const MAX_POOL_2D: BuiltinOp = BuiltinOp(17);
    pub const MUL: BuiltinOp = BuiltinOp(18);
    pub const RELU: BuiltinOp = BuiltinOp(19);
    pub const RELU6: BuiltinOp = BuiltinOp(21);
    pub const RESHAPE: BuiltinOp = BuiltinOp(22);
    pub const RESIZE_BILINEAR: BuiltinOp = BuiltinOp(23);
    pub const CUSTOM: BuiltinOp = BuiltinOp(32);
    pub const PAD: BuiltinOp = BuiltinOp(34);
    pub const MEAN: BuiltinOp = BuiltinOp(40);

    /// The schema's name, or `BUILTIN_<code>` for codes this crate does not name.
    pub fn name(&self) -> String {
        let known = [
            (Self::ADD, "ADD"),
            (Self::AVERAGE_POOL_2D, "AVERAGE_POOL_2D"),
            (Self::CONCATENATION, "CONCATENATION"),
            (Self::CONV_2D, "CONV_2D"),
            (Self::DEPTHWISE_CONV_2D, "DEPTHWISE_CONV_2D"),
            (Self::DEQUANTIZE, "DEQUANTIZE"),
            (Self::FULLY_CONNECTED, "FULLY_CONNECTED"),
            (Self::LOGISTIC, "LOGISTIC"),
            (Self::MAX_POOL_2D, "MAX_POOL_2D"),
            (Self::MUL, "MUL"),
            (Self::RELU, "RELU"),
            (Self::RELU6, "RELU6"),
            (Self::RESHAPE, "RESHAPE"),
            (Self::RESIZE_BILINEAR, "RESIZE_BILINEAR"),
            (Self::CUSTOM, "CUSTOM"),
            (Self::PAD, "PAD"),
            (Self::MEAN, "MEAN"),
        ];
        known
            .iter()
            .find(|(op, _)| op == self)
            .map_or_else(|| format!("BUILTIN_{}", self.0), |(_, n)| (*n).to_string())
    }
}

/// An entry of the model's operator-code table.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatorCode {
    /// The effective code. Files before schema 3a carry it only in the `i8`
    /// `deprecated_builtin_code`; newer ones write both, with codes past 127 only in the `i32`
    /// `builtin_code` (and 127, the placeholder, in the old field). TFLite's own reader takes
    /// the larger of the two, and so does this one.
    pub builtin: BuiltinOp,
    pub deprecated_builtin_code: i8,
    pub builtin_code: i32,
    pub custom_code: Option<String>,
    pub version: i32,
}

/// `Padding` of the schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Padding {
    Same,
    Valid,
}

/// `ActivationFunctionType` of the schema: the activation fused into an operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    None,
    Relu,
    ReluN1To1,
    Relu6,
    Tanh,
    SignBit,
}

impl Activation {
    fn from_code(code: i8, at: usize) -> FlatResult<Self> {
        Ok(match code {
            0 => Activation::None,
            1 => Activation::Relu,
            2 => Activation::ReluN1To1,
            3 => Activation::Relu6,
            4 => Activation::Tanh,
            5 => Activation::SignBit,
            c => {
                return Err(FlatError {
                    offset: at,
                    what: format!("fused activation code {c} is not in the schema"),
                })
            }
        })
    }
}

/// `Conv2DOptions`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Conv2DOptions {
    pub padding: Padding,
    /// `[h, w]`.
    pub stride: [i32; 2],
    /// `[h, w]`.
    pub dilation: [i32; 2],
    pub activation: Activation,
}

/// `DepthwiseConv2DOptions`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DepthwiseConv2DOptions {
    pub padding: Padding,
    /// `[h, w]`.
    pub stride: [i32; 2],
    /// `[h, w]`.
    pub dilation: [i32; 2],
    /// Output channels per input channel (recent converters write it, TFLite derives it from
    /// the kernel's shape; both are checked to agree).
    pub depth_multiplier: i32,
    pub activation: Activation,
}

/// `FullyConnectedOptions`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FullyConnectedOptions {
    pub activation: Activation,
    /// 0 `DEFAULT`; 1 is a shuffled int8 layout.
    pub weights_format: i8,
    pub keep_num_dims: bool,
}

/// The builtin options of an operator, for the operators this crate runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Options {
    None,
    Conv2D(Conv2DOptions),
    DepthwiseConv2D(DepthwiseConv2DOptions),
    FullyConnected(FullyConnectedOptions),
    /// `AddOptions`: the fused activation.
    Add(Activation),
    /// `ReducerOptions`: `keep_dims`.
    Reducer(bool),
    /// Another `BuiltinOptions` union member, by its union type code.
    Other(u8),
}

/// One operator of a subgraph.
#[derive(Debug, Clone, PartialEq)]
pub struct Operator {
    pub opcode_index: u32,
    /// The operator's code, from the operator-code table.
    pub builtin: BuiltinOp,
    /// Tensor indices; −1 marks an omitted optional input.
    pub inputs: Vec<i32>,
    pub outputs: Vec<i32>,
    pub options: Options,
    /// Byte offset of the operator's table in the file, for error messages.
    pub offset: usize,
}

/// A subgraph: tensors, the operators in execution order, inputs and outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Subgraph {
    pub tensors: Vec<TensorInfo>,
    pub inputs: Vec<i32>,
    pub outputs: Vec<i32>,
    pub operators: Vec<Operator>,
    pub name: Option<String>,
}

/// A parsed TFLite model; it keeps the file's bytes, which its buffers point into.
#[derive(Debug, Clone)]
pub struct Model {
    /// Name of the source in error messages (the path, usually).
    pub source: String,
    pub version: u32,
    pub description: Option<String>,
    pub operator_codes: Vec<OperatorCode>,
    pub subgraphs: Vec<Subgraph>,
    /// Byte range of each buffer's data in [`Model::bytes`] (empty for buffers without data).
    pub buffers: Vec<Range<usize>>,
    bytes: Vec<u8>,
}

// Field numbers of the tables read, from schema.fbs.
mod field {
    pub mod model {
        pub const VERSION: u16 = 0;
        pub const OPERATOR_CODES: u16 = 1;
        pub const SUBGRAPHS: u16 = 2;
        pub const DESCRIPTION: u16 = 3;
        pub const BUFFERS: u16 = 4;
    }
    pub mod opcode {
        pub const DEPRECATED_BUILTIN_CODE: u16 = 0;
        pub const CUSTOM_CODE: u16 = 1;
        pub const VERSION: u16 = 2;
        pub const BUILTIN_CODE: u16 = 3;
    }
    pub mod subgraph {
        pub const TENSORS: u16 = 0;
        pub const INPUTS: u16 = 1;
        pub const OUTPUTS: u16 = 2;
        pub const OPERATORS: u16 = 3;
        pub const NAME: u16 = 4;
    }
    pub mod tensor {
        pub const SHAPE: u16 = 0;
        pub const TYPE: u16 = 1;
        pub const BUFFER: u16 = 2;
        pub const NAME: u16 = 3;
        pub const QUANTIZATION: u16 = 4;
        pub const SPARSITY: u16 = 6;
    }
    pub mod quantization {
        pub const SCALE: u16 = 2;
        pub const ZERO_POINT: u16 = 3;
        pub const DETAILS_TYPE: u16 = 4;
        pub const QUANTIZED_DIMENSION: u16 = 6;
    }
    pub mod operator {
        pub const OPCODE_INDEX: u16 = 0;
        pub const INPUTS: u16 = 1;
        pub const OUTPUTS: u16 = 2;
        pub const BUILTIN_OPTIONS_TYPE: u16 = 3;
        pub const BUILTIN_OPTIONS: u16 = 4;
    }
    pub mod buffer {
        pub const DATA: u16 = 0;
        pub const OFFSET: u16 = 1;
        pub const SIZE: u16 = 2;
    }
}

/// `BuiltinOptions` union type codes of the option tables read.
mod union {
    pub const CONV_2D: u8 = 1;
    pub const DEPTHWISE_CONV_2D: u8 = 2;
    pub const FULLY_CONNECTED: u8 = 8;
    pub const ADD: u8 = 11;
    pub const REDUCER: u8 = 27;
}

fn padding(code: i8, at: usize) -> FlatResult<Padding> {
    match code {
        0 => Ok(Padding::Same),
        1 => Ok(Padding::Valid),
        c => Err(FlatError {
            offset: at,
            what: format!("padding code {c} is not SAME (0) or VALID (1)"),
        }),
    }
}

fn options(kind: u8, table: Option<Table<'_>>) -> FlatResult<Options> {
    let Some(t) = table else {
        return Ok(if kind == 0 {
            Options::None
        } else {
            Options::Other(kind)
        });
    };
    let act = |id: u16| -> FlatResult<Activation> {
        Activation::from_code(t.scalar::<i8>(id, "fused_activation_function", 0)?, t.pos())
    };
    Ok(match kind {
        union::CONV_2D => Options::Conv2D(Conv2DOptions {
            padding: padding(t.scalar::<i8>(0, "padding", 0)?, t.pos())?,
            stride: [t.scalar(2, "stride_h", 0)?, t.scalar(1, "stride_w", 0)?],
            activation: act(3)?,
            dilation: [
                t.scalar(5, "dilation_h_factor", 1)?,
                t.scalar(4, "dilation_w_factor", 1)?,
            ],
        }),
        union::DEPTHWISE_CONV_2D => Options::DepthwiseConv2D(DepthwiseConv2DOptions {
            padding: padding(t.scalar::<i8>(0, "padding", 0)?, t.pos())?,
            stride: [t.scalar(2, "stride_h", 0)?, t.scalar(1, "stride_w", 0)?],
            depth_multiplier: t.scalar(3, "depth_multiplier", 0)?,
            activation: act(4)?,
            dilation: [
                t.scalar(6, "dilation_h_factor", 1)?,
                t.scalar(5, "dilation_w_factor", 1)?,
            ],
        }),
        union::FULLY_CONNECTED => Options::FullyConnected(FullyConnectedOptions {
            activation: act(0)?,
            weights_format: t.scalar(1, "weights_format", 0)?,
            keep_num_dims: t.scalar::<u8>(2, "keep_num_dims", 0)? != 0,
        }),
        union::ADD => Options::Add(act(0)?),
        union::REDUCER => Options::Reducer(t.scalar::<u8>(0, "keep_dims", 0)? != 0),
        other => Options::Other(other),
    })
}

fn tensor(t: Table<'_>) -> FlatResult<TensorInfo> {
    use field::tensor as f;
    let quantization = match t.table(f::QUANTIZATION, "quantization")? {
        Some(q) => {
            use field::quantization as fq;
            Some(Quantization {
                scale: q.scalars(fq::SCALE, "scale")?,
                zero_point: q.scalars(fq::ZERO_POINT, "zero_point")?,
                quantized_dimension: q.scalar(fq::QUANTIZED_DIMENSION, "quantized_dimension", 0)?,
                has_details: q.scalar::<u8>(fq::DETAILS_TYPE, "details_type", 0)? != 0,
            })
        }
        None => None,
    };
    Ok(TensorInfo {
        shape: t.scalars(f::SHAPE, "shape")?,
        dtype: TensorType::from_code(t.scalar(f::TYPE, "type", 0)?),
        buffer: t.scalar(f::BUFFER, "buffer", 0)?,
        name: t.string(f::NAME, "name")?.unwrap_or_default(),
        quantization,
        sparse: t.table(f::SPARSITY, "sparsity")?.is_some(),
    })
}

/// Checks a tensor index list against the subgraph's tensor count.
fn check_indices(list: &[i32], tensors: usize, at: usize, what: &str) -> FlatResult<()> {
    match list
        .iter()
        .find(|&&i| i < -1 || usize::try_from(i).is_ok_and(|i| i >= tensors))
    {
        Some(bad) => Err(FlatError {
            offset: at,
            what: format!("{what} names tensor {bad} of {tensors}"),
        }),
        None => Ok(()),
    }
}

fn subgraph(t: Table<'_>, codes: &[OperatorCode]) -> FlatResult<Subgraph> {
    use field::subgraph as f;
    let tensors = t
        .tables(f::TENSORS, "tensors")?
        .into_iter()
        .map(tensor)
        .collect::<FlatResult<Vec<_>>>()?;
    let n = tensors.len();
    let inputs: Vec<i32> = t.scalars(f::INPUTS, "inputs")?;
    let outputs: Vec<i32> = t.scalars(f::OUTPUTS, "outputs")?;
    check_indices(&inputs, n, t.pos(), "subgraph input")?;
    check_indices(&outputs, n, t.pos(), "subgraph output")?;
    let mut operators = Vec::new();
    for o in t.tables(f::OPERATORS, "operators")? {
        use field::operator as fo;
        let opcode_index: u32 = o.scalar(fo::OPCODE_INDEX, "opcode_index", 0)?;
        let builtin = codes
            .get(opcode_index as usize)
            .ok_or_else(|| FlatError {
                offset: o.pos(),
                what: format!(
                    "operator code index {opcode_index} of {} codes",
                    codes.len()
                ),
            })?
            .builtin;
        let op_inputs = o.scalars(fo::INPUTS, "inputs")?;
        let op_outputs = o.scalars(fo::OUTPUTS, "outputs")?;
        check_indices(&op_inputs, n, o.pos(), "operator input")?;
        check_indices(&op_outputs, n, o.pos(), "operator output")?;
        let kind: u8 = o.scalar(fo::BUILTIN_OPTIONS_TYPE, "builtin_options_type", 0)?;
        let table = o.table(fo::BUILTIN_OPTIONS, "builtin_options")?;
        operators.push(Operator {
            opcode_index,
            builtin,
            inputs: op_inputs,
            outputs: op_outputs,
            options: options(kind, table)?,
            offset: o.pos(),
        });
    }
    Ok(Subgraph {
        tensors,
        inputs,
        outputs,
        operators,
        name: t.string(f::NAME, "name")?,
    })
}

fn operator_code(t: Table<'_>) -> FlatResult<OperatorCode> {
    use field::opcode as f;
    let deprecated_builtin_code: i8 = t.scalar(f::DEPRECATED_BUILTIN_CODE, "deprecated", 0)?;
    let builtin_code: i32 = t.scalar(f::BUILTIN_CODE, "builtin_code", 0)?;
    Ok(OperatorCode {
        builtin: BuiltinOp(builtin_code.max(i32::from(deprecated_builtin_code))),
        deprecated_builtin_code,
        builtin_code,
        custom_code: t.string(f::CUSTOM_CODE, "custom_code")?,
        version: t.scalar(f::VERSION, "version", 1)?,
    })
}

fn buffer(t: Table<'_>, len: usize) -> FlatResult<Range<usize>> {
    use field::buffer as f;
    // Models over 2 GB keep buffers after the flatbuffer and point at them with offset and
    // size (the schema counts an offset of 0 or 1 as "not used").
    let offset: u64 = t.scalar(f::OFFSET, "offset", 0)?;
    if offset > 1 {
        let size: u64 = t.scalar(f::SIZE, "size", 0)?;
        let end = offset.checked_add(size).filter(|&e| e <= len as u64);
        return match end {
            Some(end) => Ok(offset as usize..end as usize),
            None => Err(FlatError {
                offset: t.pos(),
                what: format!("buffer at offset {offset} of {size} bytes leaves the {len} bytes"),
            }),
        };
    }
    Ok(t.bytes(f::DATA, "data")?.unwrap_or(0..0))
}

impl Model {
    /// Parses a TFLite file held in `bytes`; `source` names it in errors.
    pub fn from_bytes(bytes: Vec<u8>, source: impl Into<String>) -> Result<Model, TfliteError> {
        let source = source.into();
        let parsed = Self::parse(&bytes);
        match parsed {
            Ok((version, description, operator_codes, subgraphs, buffers)) => Ok(Model {
                source,
                version,
                description,
                operator_codes,
                subgraphs,
                buffers,
                bytes,
            }),
            Err(e) => Err(TfliteError::Malformed {
                file: source,
                offset: e.offset,
                what: e.what,
            }),
        }
    }

    /// Reads and parses a TFLite file.
    pub fn open(path: &Path) -> Result<Model, TfliteError> {
        let bytes = std::fs::read(path).map_err(|source| TfliteError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(bytes, path.display().to_string())
    }

    #[allow(clippy::type_complexity)]
    fn parse(
        buf: &[u8],
    ) -> FlatResult<(
        u32,
        Option<String>,
        Vec<OperatorCode>,
        Vec<Subgraph>,
        Vec<Range<usize>>,
    )> {
        if buf.len() < 8 || &buf[4..8] != FILE_IDENTIFIER {
            return Err(FlatError {
                offset: 4.min(buf.len()),
                what: "no TFL3 file identifier at bytes 4..8: not a TFLite model".into(),
            });
        }
        use field::model as f;
        let root = Table::root(buf, "model")?;
        let version: u32 = root.scalar(f::VERSION, "version", 0)?;
        if version != 3 {
            return Err(FlatError {
                offset: root.pos(),
                what: format!("schema version {version}; this reader knows version 3"),
            });
        }
        let codes = root
            .tables(f::OPERATOR_CODES, "operator_codes")?
            .into_iter()
            .map(operator_code)
            .collect::<FlatResult<Vec<_>>>()?;
        let subgraphs = root
            .tables(f::SUBGRAPHS, "subgraphs")?
            .into_iter()
            .map(|t| subgraph(t, &codes))
            .collect::<FlatResult<Vec<_>>>()?;
        let buffers = root
            .tables(f::BUFFERS, "buffers")?
            .into_iter()
            .map(|t| buffer(t, buf.len()))
            .collect::<FlatResult<Vec<_>>>()?;
        for (s, sub) in subgraphs.iter().enumerate() {
            if let Some((i, t)) = sub
                .tensors
                .iter()
                .enumerate()
                .find(|(_, t)| t.buffer as usize >= buffers.len())
            {
                return Err(FlatError {
                    offset: root.pos(),
                    what: format!(
                        "subgraph {s} tensor {i} ({}) names buffer {} of {}",
                        t.name,
                        t.buffer,
                        buffers.len()
                    ),
                });
            }
        }
        Ok((
            version,
            root.string(f::DESCRIPTION, "description")?,
            codes,
            subgraphs,
            buffers,
        ))
    }

    /// The file's bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// The main subgraph (the schema's subgraph 0).
    pub fn main(&self) -> Result<&Subgraph, TfliteError> {
        self.subgraphs
            .first()
            .ok_or_else(|| self.unsupported("no subgraph"))
    }

    pub(crate) fn unsupported(&self, what: impl Into<String>) -> TfliteError {
        TfliteError::Unsupported {
            file: self.source.clone(),
            what: what.into(),
        }
    }

    /// The raw bytes of a tensor's buffer (empty when it has none).
    pub fn tensor_bytes(&self, tensor: &TensorInfo) -> &[u8] {
        // Indices and ranges were checked when parsing.
        &self.bytes[self.buffers[tensor.buffer as usize].clone()]
    }

    /// The values of a constant FLOAT32 or FLOAT16 tensor as f32, checked to hold exactly
    /// the elements its shape says. f16 widens to f32 exactly, as TFLite's DEQUANTIZE does.
    pub fn tensor_f32(&self, tensor: &TensorInfo) -> Result<Vec<f32>, TfliteError> {
        let raw = self.tensor_bytes(tensor);
        let range = &self.buffers[tensor.buffer as usize];
        let size = match tensor.dtype {
            TensorType::Float32 => 4,
            TensorType::Float16 => 2,
            other => {
                return Err(self.unsupported(format!(
                    "tensor {} is {}; only FLOAT32 and FLOAT16 constants are read",
                    tensor.name,
                    other.name()
                )))
            }
        };
        if tensor.sparse {
            return Err(self.unsupported(format!("tensor {} is sparse", tensor.name)));
        }
        let elements = tensor.elements();
        if elements.and_then(|n| n.checked_mul(size)) != Some(raw.len()) {
            return Err(TfliteError::Malformed {
                file: self.source.clone(),
                offset: range.start,
                what: format!(
                    "tensor {} of shape {:?} has {} bytes of {}",
                    tensor.name,
                    tensor.shape,
                    raw.len(),
                    tensor.dtype.name()
                ),
            });
        }
        Ok(match size {
            4 => raw
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
            _ => raw
                .chunks_exact(2)
                .map(|b| f16::from_le_bytes([b[0], b[1]]).to_f32())
                .collect(),
        })
    }

    /// The values of a constant INT32 tensor (MEAN's axes, RESHAPE's shape).
    pub fn tensor_i32(&self, tensor: &TensorInfo) -> Result<Vec<i32>, TfliteError> {
        let raw = self.tensor_bytes(tensor);
        if tensor.dtype != TensorType::Int32
            || tensor.elements().and_then(|n| n.checked_mul(4)) != Some(raw.len())
        {
            return Err(self.unsupported(format!(
                "tensor {} ({} of shape {:?}, {} bytes) is not a constant INT32 tensor",
                tensor.name,
                tensor.dtype.name(),
                tensor.shape,
                raw.len()
            )));
        }
        Ok(raw
            .chunks_exact(4)
            .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect())
    }
}
