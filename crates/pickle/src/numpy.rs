//! The calls of numpy and of Python itself that a data pickle makes, recognised by name and
//! rebuilt from their arguments: numpy arrays, dtypes and scalars; sets, bytes and
//! `collections.OrderedDict` as older protocols write them.
//!
//! numpy writes an array one of two ways:
//! - `numpy.core.multiarray._reconstruct(numpy.ndarray, (0,), b'b')`, then BUILD with
//!   `(version, shape, dtype, is_fortran, raw_bytes)`: the raw bytes are in Fortran order when
//!   `is_fortran` is true, else in C order. Protocols 2-4, and 5 for non-contiguous arrays.
//! - `numpy.core.numeric._frombuffer(buffer, dtype, shape, order)`: protocol 5 for contiguous
//!   arrays; `order` `'F'` means the buffer holds a Fortran-contiguous array's memory.
//!
//! A dtype is `numpy.dtype('f8', False, True)` with BUILD state `(3, '<', ...)` whose second
//! item is the byte order; a numpy scalar is `numpy.core.multiarray.scalar(dtype, raw_bytes)`.
//! numpy 2 writes `numpy._core` where numpy 1 wrote `numpy.core`; both are accepted.

use crate::error::ErrorKind;
use crate::value::{Data, Dtype, NumpyDtype, Object, Tensor, Value};
use crate::vm::Hooks;

/// The hooks of a plain pickle: persistent ids stay unresolved, known calls are rebuilt.
pub(crate) struct Plain;

impl Hooks for Plain {
    fn persistent_load(&mut self, pid: Value) -> Result<Value, ErrorKind> {
        Ok(Value::PersistentId(Box::new(pid)))
    }

    fn call(&mut self, object: Object) -> Result<Value, ErrorKind> {
        convert(object)
    }
}

/// The object as it is, for calls this reader does not rebuild.
pub(crate) fn keep(object: Object) -> Value {
    Value::Object(Box::new(object))
}

/// Rebuilds a call numpy or Python's pickle writes; any other object is kept.
pub(crate) fn convert(object: Object) -> Result<Value, ErrorKind> {
    let Some((module, name)) = object.class() else {
        return Ok(keep(object));
    };
    match (module, name) {
        ("numpy.core.multiarray" | "numpy._core.multiarray", "_reconstruct") => reconstruct(object),
        ("numpy.core.numeric" | "numpy._core.numeric", "_frombuffer") => frombuffer(object),
        ("numpy.core.multiarray" | "numpy._core.multiarray", "scalar") => scalar(object),
        ("numpy", "dtype") => dtype(object),
        // Protocols 2 and 3 have no set opcodes: `set([items])`.
        ("builtins", "set") => Ok(collection(object, Value::Set)),
        ("builtins", "frozenset") => Ok(collection(object, Value::FrozenSet)),
        // Before protocol 5, `bytearray(bytes)`; protocol 2 writes empty bytes as `bytes()`.
        ("builtins", "bytearray" | "bytes") => Ok(bytes_call(object)),
        // Protocol 2 has no bytes opcodes: `_codecs.encode(text, 'latin1')`.
        ("_codecs", "encode") => codecs_encode(object),
        ("collections", "OrderedDict") => Ok(ordered_dict(object)),
        _ => Ok(keep(object)),
    }
}

/// The element type of a numpy type string such as `f8`, `<i4` or `|b1`.
fn parse_typestr(spec: &str) -> Option<Dtype> {
    let spec = spec.trim_start_matches(['<', '>', '|', '=']);
    Some(match spec {
        "b1" | "?" => Dtype::Bool,
        "u1" => Dtype::U8,
        "i1" => Dtype::I8,
        "i2" => Dtype::I16,
        "u2" => Dtype::U16,
        "i4" => Dtype::I32,
        "u4" => Dtype::U32,
        "i8" => Dtype::I64,
        "u8" => Dtype::U64,
        "f2" => Dtype::F16,
        "f4" => Dtype::F32,
        "f8" => Dtype::F64,
        _ => return None,
    })
}

/// `numpy.dtype(typestr, align, copy)` with BUILD state `(version, byteorder, subarray, names,
/// fields, elsize, alignment, flags[, metadata])`.
fn dtype(object: Object) -> Result<Value, ErrorKind> {
    let Some(Value::Str(spec)) = object.args.first() else {
        return Ok(keep(object));
    };
    let Some(dtype) = parse_typestr(spec) else {
        // Strings, objects, dates, structured dtypes...: the caller sees the object.
        return Ok(keep(object));
    };
    let order = match &object.state {
        None => spec
            .chars()
            .next()
            .filter(|c| "<>|=".contains(*c))
            .map(String::from)
            .unwrap_or_else(|| "<".into()),
        Some(Value::Tuple(items)) => {
            // A subarray (item 2) or fields (item 3) make it a structured dtype.
            let plain = |i: usize| items.get(i).is_none_or(|v| *v == Value::None);
            match items.get(1) {
                Some(Value::Str(order)) if plain(2) && plain(3) => order.clone(),
                _ => return Ok(keep(object)),
            }
        }
        Some(_) => return Ok(keep(object)),
    };
    let big_endian = match order.as_str() {
        ">" => true,
        // '=' is "native" on the writer's machine: numpy itself writes '<' or '>' there, so
        // this is only ever met in hand-made pickles, taken here as little-endian.
        "<" | "|" | "=" => false,
        other => {
            return Err(ErrorKind::BadArray(format!(
                "dtype byte order {other:?} is none of < > | ="
            )))
        }
    };
    Ok(Value::Dtype(NumpyDtype { dtype, big_endian }))
}

/// The sizes of a numpy shape tuple.
fn shape_of(shape: &Value) -> Result<Vec<usize>, ErrorKind> {
    let bad = || ErrorKind::BadArray(format!("shape {shape:?} is not a tuple of sizes"));
    let items = shape.as_seq().ok_or_else(bad)?;
    items
        .iter()
        .map(|v| match v {
            Value::Int(n) => usize::try_from(*n).map_err(|_| bad()),
            _ => Err(bad()),
        })
        .collect()
}

/// An array of `shape` and `dtype` from its raw bytes, which must be exactly the array's size
/// (nothing is allocated before that is checked, so a lying shape costs nothing).
fn array(
    shape: &Value,
    dtype: NumpyDtype,
    bytes: &[u8],
    fortran: bool,
) -> Result<Tensor, ErrorKind> {
    let shape = shape_of(shape)?;
    let size = dtype.dtype.size() as u64;
    // In checked steps: a shape whose byte count overflows u64 cannot match any real buffer,
    // so it is reported as needing u64::MAX bytes.
    let expected = shape
        .iter()
        .try_fold(size, |acc, &n| acc.checked_mul(n as u64))
        .unwrap_or(u64::MAX);
    if expected != bytes.len() as u64 {
        return Err(ErrorKind::ArrayBytes {
            shape: shape.iter().map(|&n| n as u64).collect(),
            dtype: dtype.dtype.name(),
            expected,
            actual: bytes.len() as u64,
        });
    }
    let mut data = Data::decode(dtype.dtype, bytes, dtype.big_endian);
    if fortran && shape.len() > 1 {
        // Fortran order: the first axis varies fastest.
        let mut strides = Vec::with_capacity(shape.len());
        let mut step = 1;
        for &n in &shape {
            strides.push(step);
            step *= n;
        }
        data = data.gather(&shape, &strides, 0);
    }
    Ok(Tensor { shape, data })
}

fn is_fortran(flag: &Value) -> Result<bool, ErrorKind> {
    match flag {
        Value::Bool(b) => Ok(*b),
        Value::Int(0) => Ok(false),
        Value::Int(1) => Ok(true),
        other => Err(ErrorKind::BadArray(format!(
            "is_fortran flag is a {}",
            other.kind()
        ))),
    }
}

/// `_reconstruct(numpy.ndarray, (0,), b'b')` with BUILD state `(version, shape, dtype,
/// is_fortran, raw_bytes)` (or the same without the version, as numpy also accepts).
fn reconstruct(object: Object) -> Result<Value, ErrorKind> {
    let plain_ndarray = matches!(object.args.first(), Some(Value::Global { module, name }) if module == "numpy" && name == "ndarray");
    let state = match &object.state {
        Some(Value::Tuple(items)) if plain_ndarray => items.as_slice(),
        // A subclass (masked arrays, matrices) or no state: kept for the caller to judge.
        _ => return Ok(keep(object)),
    };
    let (shape, dtype, fortran, raw) = match state {
        [_, shape, dtype, fortran, raw] | [shape, dtype, fortran, raw] => {
            (shape, dtype, fortran, raw)
        }
        _ => return Ok(keep(object)),
    };
    match (dtype, raw) {
        (Value::Dtype(dtype), Value::Bytes(raw)) => Ok(Value::Array(array(
            shape,
            *dtype,
            raw,
            is_fortran(fortran)?,
        )?)),
        // An unsupported dtype, or an object array (its data is a list of values).
        _ => Ok(keep(object)),
    }
}

/// `_frombuffer(buffer, dtype, shape, order[, axis_order])`, protocol 5's in-band form of an
/// array whose memory is contiguous: `'C'` or `'F'`, or (numpy 2) `'K'` with a permutation,
/// meaning a C-contiguous array of `shape` transposed by `axis_order`.
fn frombuffer(object: Object) -> Result<Value, ErrorKind> {
    let (raw, dtype, shape, order, axes) = match object.args.as_slice() {
        [Value::Bytes(raw), Value::Dtype(dtype), shape, Value::Str(order)] => {
            (raw, dtype, shape, order, None)
        }
        [Value::Bytes(raw), Value::Dtype(dtype), shape, Value::Str(order), axes] => (
            raw,
            dtype,
            shape,
            order,
            Some(axes).filter(|a| **a != Value::None),
        ),
        _ => return Ok(keep(object)),
    };
    match (order.as_str(), axes) {
        ("C", None) => Ok(Value::Array(array(shape, *dtype, raw, false)?)),
        ("F", None) => Ok(Value::Array(array(shape, *dtype, raw, true)?)),
        ("K", Some(axes)) => {
            let base = array(shape, *dtype, raw, false)?;
            let axes = shape_of(axes)?;
            let ndim = base.shape.len();
            let mut seen = vec![false; ndim];
            if axes.len() != ndim
                || !axes
                    .iter()
                    .all(|&a| a < ndim && !std::mem::replace(&mut seen[a], true))
            {
                return Err(ErrorKind::BadArray(format!(
                    "_frombuffer axis order {axes:?} is not a permutation of {ndim} axes"
                )));
            }
            // C strides of the base array, then permuted like its axes.
            let mut c_strides = vec![1usize; ndim];
            for k in (0..ndim.saturating_sub(1)).rev() {
                c_strides[k] = c_strides[k + 1] * base.shape[k + 1];
            }
            let shape: Vec<usize> = axes.iter().map(|&a| base.shape[a]).collect();
            let strides: Vec<usize> = axes.iter().map(|&a| c_strides[a]).collect();
            let data = base.data.gather(&shape, &strides, 0);
            Ok(Value::Array(Tensor { shape, data }))
        }
        (other, _) => Err(ErrorKind::BadArray(format!(
            "_frombuffer order {other:?} (with axis order {}) is not one numpy writes",
            if axes.is_some() { "given" } else { "none" }
        ))),
    }
}

/// `scalar(dtype, raw_bytes)`: a numpy scalar, read as a 0-d array.
fn scalar(object: Object) -> Result<Value, ErrorKind> {
    match object.args.as_slice() {
        [Value::Dtype(dtype), Value::Bytes(raw)] => Ok(Value::Array(array(
            &Value::Tuple(Vec::new()),
            *dtype,
            raw,
            false,
        )?)),
        _ => Ok(keep(object)),
    }
}

/// `set(items)` / `frozenset(items)` with one iterable argument, or none.
fn collection(mut object: Object, make: fn(Vec<Value>) -> Value) -> Value {
    match object.args.as_mut_slice() {
        [] => make(Vec::new()),
        [Value::List(items) | Value::Tuple(items) | Value::Set(items) | Value::FrozenSet(items)] => {
            make(std::mem::take(items))
        }
        _ => keep(object),
    }
}

/// `bytearray(bytes)` / `bytes()`.
fn bytes_call(mut object: Object) -> Value {
    match object.args.as_mut_slice() {
        [] => Value::Bytes(Vec::new()),
        [Value::Bytes(b)] => Value::Bytes(std::mem::take(b)),
        _ => keep(object),
    }
}

/// `_codecs.encode(text, 'latin1')`: how protocol 2 writes bytes (each byte a code point).
fn codecs_encode(object: Object) -> Result<Value, ErrorKind> {
    match object.args.as_slice() {
        [Value::Str(text), Value::Str(encoding)]
            if matches!(encoding.as_str(), "latin1" | "latin-1" | "iso-8859-1") =>
        {
            text.chars()
                .map(|c| u8::try_from(u32::from(c)))
                .collect::<Result<Vec<u8>, _>>()
                .map(Value::Bytes)
                .map_err(|_| {
                    ErrorKind::Malformed(
                        "_codecs.encode(..., 'latin1') of a character beyond U+00FF".into(),
                    )
                })
        }
        [Value::Str(text), Value::Str(encoding)]
            if matches!(encoding.as_str(), "utf-8" | "utf8") =>
        {
            Ok(Value::Bytes(text.clone().into_bytes()))
        }
        _ => Ok(keep(object)),
    }
}

/// `collections.OrderedDict()` (or with a list of pairs) filled by SETITEMS: a plain ordered
/// dict. Its attributes (BUILD state; torch keeps its `_metadata` versions there) are dropped.
fn ordered_dict(mut object: Object) -> Value {
    if !object.list_items.is_empty() || !object.kwargs.is_empty() {
        return keep(object);
    }
    let mut pairs = Vec::new();
    match object.args.as_mut_slice() {
        [] => {}
        [Value::List(items) | Value::Tuple(items)]
            if items
                .iter()
                .all(|p| p.as_seq().is_some_and(|p| p.len() == 2)) =>
        {
            for item in std::mem::take(items) {
                if let Value::List(mut p) | Value::Tuple(mut p) = item {
                    let v = p.pop().expect("a pair");
                    let k = p.pop().expect("a pair");
                    pairs.push((k, v));
                }
            }
        }
        _ => return keep(object),
    }
    pairs.append(&mut object.dict_items);
    Value::Dict(pairs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn global(module: &str, name: &str) -> Value {
        Value::Global {
            module: module.into(),
            name: name.into(),
        }
    }

    fn call(callable: Value, args: Vec<Value>, state: Option<Value>) -> Object {
        Object {
            callable,
            args,
            kwargs: Vec::new(),
            state,
            list_items: Vec::new(),
            dict_items: Vec::new(),
            offset: 0,
        }
    }

    fn f8(big_endian: bool) -> Value {
        Value::Dtype(NumpyDtype {
            dtype: Dtype::F64,
            big_endian,
        })
    }

    #[test]
    fn dtype_takes_its_byte_order_from_the_state() {
        let state = |order: &str| {
            Some(Value::Tuple(vec![
                Value::Int(3),
                Value::Str(order.into()),
                Value::None,
                Value::None,
                Value::None,
                Value::Int(-1),
                Value::Int(-1),
                Value::Int(0),
            ]))
        };
        let make = |spec: &str, order| {
            call(
                global("numpy", "dtype"),
                vec![
                    Value::Str(spec.into()),
                    Value::Bool(false),
                    Value::Bool(true),
                ],
                state(order),
            )
        };
        assert_eq!(convert(make("f8", ">")).unwrap(), f8(true));
        assert_eq!(convert(make("f8", "<")).unwrap(), f8(false));
        assert!(matches!(
            convert(make("U5", "<")).unwrap(),
            Value::Object(_)
        ));
        assert!(matches!(
            convert(make("f8", "?")),
            Err(ErrorKind::BadArray(_))
        ));
    }

    #[test]
    fn a_structured_dtype_is_kept_as_an_object() {
        let state = Value::Tuple(vec![
            Value::Int(3),
            Value::Str("|".into()),
            Value::None,
            Value::Tuple(vec![Value::Str("x".into())]),
        ]);
        let object = call(
            global("numpy", "dtype"),
            vec![Value::Str("f8".into())],
            Some(state),
        );
        assert!(matches!(convert(object).unwrap(), Value::Object(_)));
    }

    #[test]
    fn reconstruct_refuses_bytes_that_do_not_match_the_shape() {
        let args = vec![
            global("numpy", "ndarray"),
            Value::Tuple(vec![Value::Int(0)]),
            Value::Bytes(b"b".to_vec()),
        ];
        let state = |raw: Vec<u8>| {
            Some(Value::Tuple(vec![
                Value::Int(1),
                Value::Tuple(vec![Value::Int(2), Value::Int(2)]),
                f8(false),
                Value::Bool(false),
                Value::Bytes(raw),
            ]))
        };
        let make = |raw| {
            call(
                global("numpy._core.multiarray", "_reconstruct"),
                args.clone(),
                state(raw),
            )
        };
        assert_eq!(
            convert(make(vec![0; 31])),
            Err(ErrorKind::ArrayBytes {
                shape: vec![2, 2],
                dtype: "float64",
                expected: 32,
                actual: 31
            })
        );
        let ok = convert(make(vec![0; 32])).unwrap();
        assert_eq!(
            ok,
            Value::Array(Tensor {
                shape: vec![2, 2],
                data: Data::F64(vec![0.0; 4])
            })
        );
    }

    #[test]
    fn a_shape_beyond_u64_is_refused_without_allocating() {
        let huge = Value::Int(i64::MAX);
        let shape = Value::Tuple(vec![huge.clone(), huge.clone(), huge]);
        let err = array(
            &shape,
            NumpyDtype {
                dtype: Dtype::F32,
                big_endian: false,
            },
            &[0; 8],
            false,
        )
        .unwrap_err();
        assert!(
            matches!(
                err,
                ErrorKind::ArrayBytes {
                    expected: u64::MAX,
                    actual: 8,
                    ..
                }
            ),
            "{err:?}"
        );
    }

    #[test]
    fn fortran_bytes_are_reordered_into_c_order() {
        // The 2x3 matrix [[0,1,2],[3,4,5]] in Fortran order is 0,3,1,4,2,5.
        let raw: Vec<u8> = [0u8, 3, 1, 4, 2, 5].to_vec();
        let shape = Value::Tuple(vec![Value::Int(2), Value::Int(3)]);
        let t = array(
            &shape,
            NumpyDtype {
                dtype: Dtype::U8,
                big_endian: false,
            },
            &raw,
            true,
        )
        .unwrap();
        assert_eq!(t.data, Data::U8(vec![0, 1, 2, 3, 4, 5]));
    }

    #[test]
    fn latin1_encoding_turns_code_points_into_bytes() {
        let object = |text: &str| {
            call(
                global("_codecs", "encode"),
                vec![Value::Str(text.into()), Value::Str("latin1".into())],
                None,
            )
        };
        assert_eq!(
            convert(object("\u{0}a\u{ff}")).unwrap(),
            Value::Bytes(vec![0, b'a', 0xff])
        );
        assert!(matches!(
            convert(object("\u{100}")),
            Err(ErrorKind::Malformed(_))
        ));
    }

    #[test]
    fn an_unknown_class_is_kept_with_its_arguments() {
        let object = call(
            global("my.module", "Thing"),
            vec![Value::Int(1)],
            Some(Value::Str("s".into())),
        );
        assert_eq!(
            convert(object.clone()).unwrap(),
            Value::Object(Box::new(object))
        );
    }
}
