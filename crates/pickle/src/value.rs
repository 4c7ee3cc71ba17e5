//! The value tree a pickle is read into, and the arrays and tensors in it.

use std::sync::Arc;

use half::{bf16, f16};

/// One value of an unpickled stream.
///
/// Containers keep the order the stream gave (a dict's items are a `Vec` of pairs, so keys
/// of any kind, and duplicates, survive). Values the memo shares are copied into every place
/// they appear. Known numpy and torch constructions are reconstructed ([`Value::Array`],
/// [`Value::Dtype`], [`Value::Storage`], [`Value::Tensor`]); any other call the stream asks
/// for is kept, not run, as an [`Object`].
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    None,
    Bool(bool),
    /// An integer that fits in 64 bits.
    Int(i64),
    /// A larger integer: its little-endian two's-complement bytes, as LONG1/LONG4 hold them.
    BigInt(Vec<u8>),
    Float(f64),
    Str(String),
    /// `bytes`, `bytearray`, and Python 2 `str` (BINSTRING), which has no encoding to decode.
    Bytes(Vec<u8>),
    List(Vec<Value>),
    Tuple(Vec<Value>),
    /// A dict (or `collections.OrderedDict`): its items in stream order.
    Dict(Vec<(Value, Value)>),
    Set(Vec<Value>),
    FrozenSet(Vec<Value>),
    /// A reference to a class or function (GLOBAL, STACK_GLOBAL): only its name.
    Global {
        module: String,
        name: String,
    },
    /// A call the stream asks for (REDUCE, NEWOBJ, ...) that this reader does not know.
    Object(Box<Object>),
    /// A persistent id no loader resolved (plain pickles, or a storage kind torch's loader here
    /// does not know).
    PersistentId(Box<Value>),
    /// A `numpy.dtype` object of a supported kind.
    Dtype(NumpyDtype),
    /// A numpy array or numpy scalar (0-d), in C order.
    Array(Tensor),
    /// A torch storage: a record of a `.pth` archive (only in [`crate::torch`] loads).
    Storage(Storage),
    /// A torch tensor: a view of a storage (only in [`crate::torch`] loads).
    Tensor(TorchTensor),
}

/// An object the stream constructs by a call this reader does not perform.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// What is called, usually a [`Value::Global`] (the class or function).
    pub callable: Value,
    /// Its positional arguments.
    pub args: Vec<Value>,
    /// Keyword arguments (NEWOBJ_EX only).
    pub kwargs: Vec<(Value, Value)>,
    /// What BUILD hands the object (`__setstate__` or its `__dict__`).
    pub state: Option<Value>,
    /// Items APPENDed to it (list subclasses).
    pub list_items: Vec<Value>,
    /// Items SETITEMed on it (dict subclasses).
    pub dict_items: Vec<(Value, Value)>,
    /// Where in the stream the call is (the REDUCE, NEWOBJ, INST or OBJ opcode).
    pub offset: u64,
}

impl Object {
    /// The module and name of the callable, when it is a plain global.
    pub fn class(&self) -> Option<(&str, &str)> {
        match &self.callable {
            Value::Global { module, name } => Some((module, name)),
            _ => None,
        }
    }
}

impl Value {
    /// A short name of the value's kind, for messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Value::None => "None",
            Value::Bool(_) => "bool",
            Value::Int(_) | Value::BigInt(_) => "int",
            Value::Float(_) => "float",
            Value::Str(_) => "str",
            Value::Bytes(_) => "bytes",
            Value::List(_) => "list",
            Value::Tuple(_) => "tuple",
            Value::Dict(_) => "dict",
            Value::Set(_) => "set",
            Value::FrozenSet(_) => "frozenset",
            Value::Global { .. } => "global",
            Value::Object(_) => "object",
            Value::PersistentId(_) => "persistent id",
            Value::Dtype(_) => "numpy dtype",
            Value::Array(_) => "numpy array",
            Value::Storage(_) => "torch storage",
            Value::Tensor(_) => "torch tensor",
        }
    }

    /// The value of `key` in a dict with string keys.
    pub fn get(&self, key: &str) -> Option<&Value> {
        match self {
            Value::Dict(items) => items
                .iter()
                .find(|(k, _)| matches!(k, Value::Str(s) if s == key))
                .map(|(_, v)| v),
            _ => None,
        }
    }

    /// The integer, also from a 0-d integer or bool numpy array (numpy scalars) and a bool.
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            Value::Int(i) => Some(*i),
            Value::Bool(b) => Some(i64::from(*b)),
            Value::Array(t) if t.shape.is_empty() => t.data.integer(0),
            _ => None,
        }
    }

    /// The number, also from an int or a 0-d numpy array (numpy scalars).
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Float(f) => Some(*f),
            // Precision loss above 2^53 is what Python's float(i) does too.
            Value::Int(i) => Some(*i as f64),
            Value::Array(t) if t.shape.is_empty() => t.data.to_f64().first().copied(),
            _ => None,
        }
    }

    /// The string of a `Str`.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The items of a list or tuple.
    pub fn as_seq(&self) -> Option<&[Value]> {
        match self {
            Value::List(v) | Value::Tuple(v) => Some(v),
            _ => None,
        }
    }
}

/// An element type of numpy arrays and torch tensors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dtype {
    Bool,
    U8,
    I8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F16,
    BF16,
    F32,
    F64,
}

impl Dtype {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Dtype::Bool | Dtype::U8 | Dtype::I8 => 1,
            Dtype::I16 | Dtype::U16 | Dtype::F16 | Dtype::BF16 => 2,
            Dtype::I32 | Dtype::U32 | Dtype::F32 => 4,
            Dtype::I64 | Dtype::U64 | Dtype::F64 => 8,
        }
    }

    /// numpy's (and torch's) name for it.
    pub fn name(self) -> &'static str {
        match self {
            Dtype::Bool => "bool",
            Dtype::U8 => "uint8",
            Dtype::I8 => "int8",
            Dtype::I16 => "int16",
            Dtype::U16 => "uint16",
            Dtype::I32 => "int32",
            Dtype::U32 => "uint32",
            Dtype::I64 => "int64",
            Dtype::U64 => "uint64",
            Dtype::F16 => "float16",
            Dtype::BF16 => "bfloat16",
            Dtype::F32 => "float32",
            Dtype::F64 => "float64",
        }
    }
}

/// A `numpy.dtype` of a supported element type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NumpyDtype {
    pub dtype: Dtype,
    /// Whether arrays of it hold big-endian bytes (`>`).
    pub big_endian: bool,
}

/// The elements of an array, in C (row-major) order, as native numbers.
#[derive(Debug, Clone, PartialEq)]
pub enum Data {
    Bool(Vec<bool>),
    U8(Vec<u8>),
    I8(Vec<i8>),
    I16(Vec<i16>),
    U16(Vec<u16>),
    I32(Vec<i32>),
    U32(Vec<u32>),
    I64(Vec<i64>),
    U64(Vec<u64>),
    F16(Vec<f16>),
    BF16(Vec<bf16>),
    F32(Vec<f32>),
    F64(Vec<f64>),
}

/// Runs `$body` with `$v` bound to the `Vec` inside whichever variant `$data` is.
macro_rules! each_variant {
    ($data:expr, $v:ident => $body:expr) => {
        match $data {
            Data::Bool($v) => $body,
            Data::U8($v) => $body,
            Data::I8($v) => $body,
            Data::I16($v) => $body,
            Data::U16($v) => $body,
            Data::I32($v) => $body,
            Data::U32($v) => $body,
            Data::I64($v) => $body,
            Data::U64($v) => $body,
            Data::F16($v) => $body,
            Data::BF16($v) => $body,
            Data::F32($v) => $body,
            Data::F64($v) => $body,
        }
    };
}

/// Like [`each_variant`], rebuilding the same variant from `$body`'s `Vec`.
macro_rules! map_variant {
    ($data:expr, $v:ident => $body:expr) => {
        match $data {
            Data::Bool($v) => Data::Bool($body),
            Data::U8($v) => Data::U8($body),
            Data::I8($v) => Data::I8($body),
            Data::I16($v) => Data::I16($body),
            Data::U16($v) => Data::U16($body),
            Data::I32($v) => Data::I32($body),
            Data::U32($v) => Data::U32($body),
            Data::I64($v) => Data::I64($body),
            Data::U64($v) => Data::U64($body),
            Data::F16($v) => Data::F16($body),
            Data::BF16($v) => Data::BF16($body),
            Data::F32($v) => Data::F32($body),
            Data::F64($v) => Data::F64($body),
        }
    };
}

/// Decodes fixed-size elements with `from_le_bytes` or `from_be_bytes`.
macro_rules! decode_as {
    ($bytes:expr, $big:expr, $t:ty, $n:literal) => {
        $bytes
            .chunks_exact($n)
            .map(|c| {
                let mut a = [0u8; $n];
                a.copy_from_slice(c);
                if $big {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }
            })
            .collect()
    };
}

impl Data {
    /// The element type.
    pub fn dtype(&self) -> Dtype {
        match self {
            Data::Bool(_) => Dtype::Bool,
            Data::U8(_) => Dtype::U8,
            Data::I8(_) => Dtype::I8,
            Data::I16(_) => Dtype::I16,
            Data::U16(_) => Dtype::U16,
            Data::I32(_) => Dtype::I32,
            Data::U32(_) => Dtype::U32,
            Data::I64(_) => Dtype::I64,
            Data::U64(_) => Dtype::U64,
            Data::F16(_) => Dtype::F16,
            Data::BF16(_) => Dtype::BF16,
            Data::F32(_) => Dtype::F32,
            Data::F64(_) => Dtype::F64,
        }
    }

    /// The number of elements.
    pub fn len(&self) -> usize {
        each_variant!(self, v => v.len())
    }

    /// Whether there are no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Decodes `bytes` (whole elements only: a trailing partial element is dropped, so callers
    /// check the length first) as elements of `dtype` in the given byte order.
    pub(crate) fn decode(dtype: Dtype, bytes: &[u8], big_endian: bool) -> Data {
        match dtype {
            // numpy and torch write bools as 0 or 1; any other byte is taken as true, as
            // numpy's own `astype(bool)` of the raw byte would.
            Dtype::Bool => Data::Bool(bytes.iter().map(|&b| b != 0).collect()),
            Dtype::U8 => Data::U8(bytes.to_vec()),
            Dtype::I8 => Data::I8(bytes.iter().map(|&b| b as i8).collect()),
            Dtype::I16 => Data::I16(decode_as!(bytes, big_endian, i16, 2)),
            Dtype::U16 => Data::U16(decode_as!(bytes, big_endian, u16, 2)),
            Dtype::I32 => Data::I32(decode_as!(bytes, big_endian, i32, 4)),
            Dtype::U32 => Data::U32(decode_as!(bytes, big_endian, u32, 4)),
            Dtype::I64 => Data::I64(decode_as!(bytes, big_endian, i64, 8)),
            Dtype::U64 => Data::U64(decode_as!(bytes, big_endian, u64, 8)),
            Dtype::F16 => Data::F16(decode_as!(bytes, big_endian, f16, 2)),
            Dtype::BF16 => Data::BF16(decode_as!(bytes, big_endian, bf16, 2)),
            Dtype::F32 => Data::F32(decode_as!(bytes, big_endian, f32, 4)),
            Dtype::F64 => Data::F64(decode_as!(bytes, big_endian, f64, 8)),
        }
    }

    /// The elements of the strided view (`shape`, element `strides`, element `offset`) in C
    /// order. The caller has checked that every index of the view lies inside `self`.
    pub(crate) fn gather(&self, shape: &[usize], strides: &[usize], offset: usize) -> Data {
        map_variant!(self, v => gather(v, shape, strides, offset))
    }

    /// Every element as `f32` (integers and bools converted; 64-bit values rounded).
    pub fn to_f32(&self) -> Vec<f32> {
        match self {
            Data::F32(v) => v.clone(),
            Data::F16(v) => v.iter().map(|x| x.to_f32()).collect(),
            Data::BF16(v) => v.iter().map(|x| x.to_f32()).collect(),
            other => other.to_f64().into_iter().map(|x| x as f32).collect(),
        }
    }

    /// Every element as `f64` (integers beyond 2^53 rounded).
    pub fn to_f64(&self) -> Vec<f64> {
        match self {
            Data::Bool(v) => v.iter().map(|&x| f64::from(u8::from(x))).collect(),
            Data::U8(v) => v.iter().map(|&x| f64::from(x)).collect(),
            Data::I8(v) => v.iter().map(|&x| f64::from(x)).collect(),
            Data::I16(v) => v.iter().map(|&x| f64::from(x)).collect(),
            Data::U16(v) => v.iter().map(|&x| f64::from(x)).collect(),
            Data::I32(v) => v.iter().map(|&x| f64::from(x)).collect(),
            Data::U32(v) => v.iter().map(|&x| f64::from(x)).collect(),
            Data::I64(v) => v.iter().map(|&x| x as f64).collect(),
            Data::U64(v) => v.iter().map(|&x| x as f64).collect(),
            Data::F16(v) => v.iter().map(|x| x.to_f64()).collect(),
            Data::BF16(v) => v.iter().map(|x| x.to_f64()).collect(),
            Data::F32(v) => v.iter().map(|&x| f64::from(x)).collect(),
            Data::F64(v) => v.clone(),
        }
    }

    /// Element `i` as an integer, for integer and bool data.
    pub fn integer(&self, i: usize) -> Option<i64> {
        match self {
            Data::Bool(v) => v.get(i).map(|&x| i64::from(x)),
            Data::U8(v) => v.get(i).map(|&x| i64::from(x)),
            Data::I8(v) => v.get(i).map(|&x| i64::from(x)),
            Data::I16(v) => v.get(i).map(|&x| i64::from(x)),
            Data::U16(v) => v.get(i).map(|&x| i64::from(x)),
            Data::I32(v) => v.get(i).map(|&x| i64::from(x)),
            Data::U32(v) => v.get(i).map(|&x| i64::from(x)),
            Data::I64(v) => v.get(i).copied(),
            Data::U64(v) => v.get(i).and_then(|&x| i64::try_from(x).ok()),
            _ => None,
        }
    }
}

/// Copies the strided view out of `src` in C order, walking the index like an odometer.
fn gather<T: Copy>(src: &[T], shape: &[usize], strides: &[usize], offset: usize) -> Vec<T> {
    let numel: usize = shape.iter().product();
    let mut out = Vec::with_capacity(numel);
    if numel == 0 {
        return out;
    }
    let mut index = vec![0usize; shape.len()];
    let mut at = offset;
    for _ in 0..numel {
        out.push(src[at]);
        // Advance the last axis; on overflow reset it and carry into the one before.
        for axis in (0..shape.len()).rev() {
            index[axis] += 1;
            at += strides[axis];
            if index[axis] < shape[axis] {
                break;
            }
            at -= strides[axis] * shape[axis];
            index[axis] = 0;
        }
    }
    out
}

/// A dense array: a numpy array or a materialised torch tensor, in C order.
#[derive(Debug, Clone, PartialEq)]
pub struct Tensor {
    /// The size of each axis; empty for a 0-d array (a numpy scalar).
    pub shape: Vec<usize>,
    /// The elements, `shape.iter().product()` of them, row-major.
    pub data: Data,
}

impl Tensor {
    /// The element type.
    pub fn dtype(&self) -> Dtype {
        self.data.dtype()
    }

    /// The number of elements.
    pub fn numel(&self) -> usize {
        self.data.len()
    }

    /// The elements as `f32`, the type the networks use.
    pub fn to_f32(&self) -> Vec<f32> {
        self.data.to_f32()
    }
}

/// A torch storage: the raw bytes of one `data/<key>` record of a `.pth` archive.
#[derive(Debug, Clone, PartialEq)]
pub struct Storage {
    /// The element type its `torch.*Storage` class names.
    pub dtype: Dtype,
    /// The record's key (`<archive>/data/<key>`).
    pub key: String,
    /// Where it lived when saved (`cpu`, `cuda:0`).
    pub location: String,
    /// Its element count, as the persistent id declares it.
    pub numel: usize,
    /// The record's bytes (shared by every tensor viewing the storage).
    pub(crate) bytes: Arc<[u8]>,
    /// Whether the archive's `byteorder` record says `big`.
    pub(crate) big_endian: bool,
}

impl Storage {
    /// The raw bytes, `numel * dtype.size()` of them, in the archive's byte order.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes[..self.numel * self.dtype.size()]
    }
}

/// A torch tensor as `_rebuild_tensor_v2` describes it: a strided view of a storage.
///
/// Its size, stride and offset were checked against the storage when it was read, so
/// [`TorchTensor::to_tensor`] cannot fail.
#[derive(Debug, Clone, PartialEq)]
pub struct TorchTensor {
    pub storage: Storage,
    /// Offset of the first element in the storage, in elements.
    pub offset: usize,
    pub shape: Vec<usize>,
    /// Per-axis strides in elements.
    pub stride: Vec<usize>,
    pub requires_grad: bool,
    /// Whether it was saved as an `nn.Parameter` (`_rebuild_parameter`).
    pub parameter: bool,
}

impl TorchTensor {
    /// The number of elements of the view.
    pub fn numel(&self) -> usize {
        self.shape.iter().product()
    }

    /// The view's elements copied out in C order (non-contiguous and expanded views included).
    pub fn to_tensor(&self) -> Tensor {
        let numel = self.numel();
        let data = if numel == 0 {
            Data::decode(self.storage.dtype, &[], false)
        } else {
            // Decode only the span the view touches, from its first to its last element.
            let last = self.offset
                + self
                    .shape
                    .iter()
                    .zip(&self.stride)
                    .map(|(&n, &s)| (n - 1) * s)
                    .sum::<usize>();
            let size = self.storage.dtype.size();
            let span = &self.storage.bytes()[self.offset * size..(last + 1) * size];
            Data::decode(self.storage.dtype, span, self.storage.big_endian).gather(
                &self.shape,
                &self.stride,
                0,
            )
        };
        Tensor {
            shape: self.shape.clone(),
            data,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gather_reads_a_transposed_view_in_c_order() {
        // A 2x3 row-major matrix [[0,1,2],[3,4,5]] viewed as its 3x2 transpose.
        let src = [0, 1, 2, 3, 4, 5];
        assert_eq!(gather(&src, &[3, 2], &[1, 3], 0), vec![0, 3, 1, 4, 2, 5]);
    }

    #[test]
    fn gather_handles_offsets_zero_strides_and_empty_views() {
        let src = [10, 11, 12, 13, 14, 15, 16, 17];
        assert_eq!(gather(&src, &[2, 2], &[4, 2], 1), vec![11, 13, 15, 17]);
        assert_eq!(
            gather(&src, &[2, 3], &[1, 0], 5),
            vec![15, 15, 15, 16, 16, 16]
        );
        assert_eq!(gather(&src, &[0, 3], &[3, 1], 0), Vec::<i32>::new());
        assert_eq!(gather(&src, &[], &[], 6), vec![16]);
    }

    #[test]
    fn decode_honours_byte_order() {
        let bytes = [0x3f, 0x80, 0, 0, 0, 0, 0x80, 0x3f];
        assert_eq!(
            Data::decode(Dtype::F32, &bytes, true),
            Data::F32(vec![1.0, f32::from_bits(0x0000_803f)])
        );
        assert_eq!(
            Data::decode(Dtype::F32, &bytes, false),
            Data::F32(vec![f32::from_bits(0x0000_803f), 1.0])
        );
        assert_eq!(
            Data::decode(Dtype::I16, &[1, 2], true),
            Data::I16(vec![0x0102])
        );
        assert_eq!(
            Data::decode(Dtype::BF16, &[0x80, 0x3f], false),
            Data::BF16(vec![bf16::from_f32(1.0)])
        );
    }
}
