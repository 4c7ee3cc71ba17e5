//! PyTorch checkpoints in `torch.save`'s zip format (the default since torch 1.6).
//!
//! The archive holds one folder, `<archive>/` (the file's stem, or `archive`):
//! - `data.pkl`: the saved object, pickled with persistent ids for its storages,
//!   `('storage', torch.FloatStorage, '<key>', 'cpu', numel)`;
//! - `data/<key>`: each storage's raw bytes, `numel` elements;
//! - `byteorder` (torch 1.10 and later): `little` or `big`, the storages' byte order.
//!
//! A tensor is `torch._utils._rebuild_tensor_v2(storage, offset, size, stride, requires_grad,
//! backward_hooks[, metadata])`, a parameter `_rebuild_parameter(tensor, requires_grad,
//! backward_hooks)`, a state dict a `collections.OrderedDict`. Tensors are read as views of
//! their storage ([`TorchTensor`]), checked against it, and copied out in C order by
//! [`flatten_tensors`] or [`TorchTensor::to_tensor`].
//!
//! The legacy format (a bare pickle stream with the storages appended) is refused with an
//! error saying so; TorchScript archives read, but their objects stay [`Value::Object`]s.

use std::collections::{HashMap, HashSet};
use std::io::{Cursor, Read, Seek};
use std::path::Path;
use std::sync::Arc;

use zip::result::ZipError;
use zip::{CompressionMethod, ZipArchive};

use crate::error::{Error, ErrorKind};
use crate::numpy;
use crate::value::{Dtype, Object, Storage, Tensor, TorchTensor, Value};
use crate::vm::{self, Hooks};

/// Deflate turns one byte into at most about 1,032: a record that claims to inflate beyond
/// this many times its compressed size (plus a little for tiny records) is not real.
const MAX_INFLATION: u64 = 1100;

/// A view may cover more bytes than its storage only by repeating elements (stride 0, as
/// `expand` makes); such a view is refused past this many bytes, so a tiny storage cannot
/// ask for terabytes.
const MAX_EXPANDED_BYTES: u64 = 256 << 20;

/// [`flatten_tensors`] copies at most this many bytes plus four times the bytes of the
/// distinct storages it reads: a checkpoint's tensors share storages (a model saved under two
/// names), but not a thousand times over.
const FLATTEN_FLOOR_BYTES: u64 = 256 << 20;

/// Reads the checkpoint at `path` into a value tree (tensors as [`Value::Tensor`]).
pub fn load(path: &Path) -> Result<Value, Error> {
    let file = std::fs::File::open(path)
        .map_err(|e| Error::plain(ErrorKind::Io(e.to_string())).in_file(path))?;
    let len = file
        .metadata()
        .map_err(|e| Error::plain(ErrorKind::Io(e.to_string())).in_file(path))?
        .len();
    read(std::io::BufReader::new(file), len).map_err(|e| e.in_file(path))
}

/// Reads a checkpoint held in memory.
pub fn from_slice(bytes: &[u8]) -> Result<Value, Error> {
    read(Cursor::new(bytes), bytes.len() as u64)
}

/// The tensors of the checkpoint at `path`, flattened (see [`flatten_tensors`]).
pub fn load_state_dict(path: &Path) -> Result<Vec<(String, Tensor)>, Error> {
    flatten_tensors(&load(path)?).map_err(|e| e.in_file(path))
}

fn read<R: Read + Seek>(mut reader: R, len: u64) -> Result<Value, Error> {
    // `take` + `read_to_end` rather than one `read`, which may return fewer bytes than exist.
    let mut magic = Vec::with_capacity(4);
    (&mut reader)
        .take(4)
        .read_to_end(&mut magic)
        .map_err(|e| Error::plain(ErrorKind::Io(e.to_string())))?;
    if magic.first() == Some(&0x80) {
        // A pickle PROTO opcode first: torch's legacy format begins with a pickled magic number.
        return Err(Error::plain(ErrorKind::LegacyTorch));
    }
    if magic != b"PK\x03\x04" {
        return Err(Error::plain(ErrorKind::NotACheckpoint(
            "neither a zip archive (torch.save's format) nor a pickle".into(),
        )));
    }
    reader
        .rewind()
        .map_err(|e| Error::plain(ErrorKind::Io(e.to_string())))?;
    let mut archive = ZipArchive::new(reader).map_err(zip_error)?;

    // The one `<prefix>/data.pkl` at the top of the archive's folder.
    let mut pickles = archive
        .file_names()
        .filter(|n| {
            n.strip_suffix("/data.pkl")
                .is_some_and(|p| !p.is_empty() && !p.contains('/'))
        })
        .map(str::to_owned)
        .collect::<Vec<_>>();
    pickles.sort();
    let data_pkl =
        match pickles.as_slice() {
            [one] => one.clone(),
            [] => return Err(Error::plain(ErrorKind::NotACheckpoint(
                "the zip archive has no <archive>/data.pkl, so it is not a torch.save checkpoint"
                    .into(),
            ))),
            many => {
                return Err(Error::plain(ErrorKind::NotACheckpoint(format!(
                    "the zip archive has {} data.pkl records ({}), a checkpoint has one",
                    many.len(),
                    many.join(", ")
                ))))
            }
        };
    let prefix = data_pkl.trim_end_matches("data.pkl").to_owned();

    let byteorder_name = format!("{prefix}byteorder");
    let big_endian = match read_record(&mut archive, &byteorder_name, len) {
        // Archives from before torch 1.10 have no record: they were little-endian.
        Err(ErrorKind::MissingRecord(_)) => false,
        Err(kind) => return Err(Error::plain(kind).in_entry(&byteorder_name)),
        Ok(bytes) => match bytes.as_slice() {
            b"little" => false,
            b"big" => true,
            other => {
                return Err(Error::plain(ErrorKind::NotACheckpoint(format!(
                    "byteorder record says {:?}, neither little nor big",
                    String::from_utf8_lossy(other)
                )))
                .in_entry(&byteorder_name))
            }
        },
    };

    let pickle = read_record(&mut archive, &data_pkl, len)
        .map_err(|k| Error::plain(k).in_entry(&data_pkl))?;
    let mut hooks = TorchHooks {
        archive: &mut archive,
        prefix,
        big_endian,
        archive_len: len,
        records: HashMap::new(),
    };
    vm::unpickle(&pickle, &mut hooks).map_err(|e| e.in_entry(&data_pkl))
}

fn zip_error(e: ZipError) -> Error {
    Error::plain(ErrorKind::Zip(e.to_string()))
}

/// The bytes of one archive record, checked against what the archive can really hold before
/// anything is allocated for it.
fn read_record<R: Read + Seek>(
    archive: &mut ZipArchive<R>,
    name: &str,
    archive_len: u64,
) -> Result<Vec<u8>, ErrorKind> {
    let entry = match archive.by_name(name) {
        Ok(entry) => entry,
        Err(ZipError::FileNotFound) => return Err(ErrorKind::MissingRecord(name.to_owned())),
        Err(e) => return Err(ErrorKind::Zip(e.to_string())),
    };
    let compressed = entry.compressed_size();
    if compressed > archive_len {
        return Err(ErrorKind::Zip(format!(
            "record `{name}` claims {compressed} compressed bytes in an archive of {archive_len}"
        )));
    }
    let limit = match entry.compression() {
        CompressionMethod::Stored => compressed,
        _ => compressed
            .saturating_mul(MAX_INFLATION)
            .saturating_add(4096),
    };
    let size = entry.size();
    if size > limit {
        return Err(ErrorKind::Zip(format!(
            "record `{name}` claims {size} bytes from {compressed} compressed ones"
        )));
    }
    // The capacity is the checked size, capped so that even a size within the limit is only
    // allocated as the bytes really arrive.
    let mut bytes = Vec::with_capacity(size.min(64 << 20) as usize);
    entry
        .take(size.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| ErrorKind::Zip(format!("record `{name}`: {e}")))?;
    if bytes.len() as u64 != size {
        return Err(ErrorKind::Zip(format!(
            "record `{name}` holds {} bytes, its header says {size}",
            bytes.len()
        )));
    }
    Ok(bytes)
}

/// The element type of a `torch.<Name>Storage` class.
fn storage_dtype(name: &str) -> Option<Dtype> {
    Some(match name {
        "FloatStorage" => Dtype::F32,
        "DoubleStorage" => Dtype::F64,
        "HalfStorage" => Dtype::F16,
        "BFloat16Storage" => Dtype::BF16,
        "LongStorage" => Dtype::I64,
        "IntStorage" => Dtype::I32,
        "ShortStorage" => Dtype::I16,
        "CharStorage" => Dtype::I8,
        "ByteStorage" => Dtype::U8,
        "BoolStorage" => Dtype::Bool,
        _ => return None,
    })
}

struct TorchHooks<'a, R> {
    archive: &'a mut ZipArchive<R>,
    /// `<archive>/`.
    prefix: String,
    big_endian: bool,
    archive_len: u64,
    /// Storage records read so far, by key: tensors sharing a storage share its bytes.
    records: HashMap<String, Arc<[u8]>>,
}

impl<R: Read + Seek> Hooks for TorchHooks<'_, R> {
    fn persistent_load(&mut self, pid: Value) -> Result<Value, ErrorKind> {
        let storage = match pid.as_seq() {
            Some(
                [Value::Str(tag), Value::Global { module, name }, Value::Str(key), Value::Str(location), Value::Int(numel)],
            ) if tag == "storage" && module == "torch" => {
                storage_dtype(name).map(|dtype| (dtype, key.clone(), location.clone(), *numel))
            }
            _ => None,
        };
        // Another kind of id, or a storage type not read here (complex, quantised): unresolved.
        let Some((dtype, key, location, numel)) = storage else {
            return Ok(Value::PersistentId(Box::new(pid)));
        };
        let numel = usize::try_from(numel)
            .map_err(|_| ErrorKind::BadTensor(format!("storage `{key}` has {numel} elements")))?;
        let bytes = match self.records.get(&key) {
            Some(bytes) => bytes.clone(),
            None => {
                let name = format!("{}data/{key}", self.prefix);
                let bytes: Arc<[u8]> = read_record(self.archive, &name, self.archive_len)?.into();
                self.records.insert(key.clone(), bytes.clone());
                bytes
            }
        };
        let needed = (numel as u64).saturating_mul(dtype.size() as u64);
        if needed > bytes.len() as u64 {
            return Err(ErrorKind::StorageTooShort {
                key,
                needed,
                actual: bytes.len() as u64,
            });
        }
        Ok(Value::Storage(Storage {
            dtype,
            key,
            location,
            numel,
            bytes,
            big_endian: self.big_endian,
        }))
    }

    fn call(&mut self, object: Object) -> Result<Value, ErrorKind> {
        match object.class() {
            Some(("torch._utils", "_rebuild_tensor_v2" | "_rebuild_tensor")) => {
                rebuild_tensor(object)
            }
            Some(("torch._utils", "_rebuild_parameter" | "_rebuild_parameter_with_state")) => {
                Ok(rebuild_parameter(object))
            }
            Some(("torch", "Size")) => Ok(match object.args.as_slice() {
                [Value::Tuple(sizes)] => Value::Tuple(sizes.clone()),
                _ => numpy::keep(object),
            }),
            _ => numpy::convert(object),
        }
    }
}

fn sizes(value: &Value, what: &str) -> Result<Vec<usize>, ErrorKind> {
    let bad = || ErrorKind::BadTensor(format!("{what} {value:?} is not a tuple of sizes"));
    value
        .as_seq()
        .ok_or_else(bad)?
        .iter()
        .map(|v| match v {
            Value::Int(n) => usize::try_from(*n).map_err(|_| bad()),
            _ => Err(bad()),
        })
        .collect()
}

/// `_rebuild_tensor_v2(storage, storage_offset, size, stride, requires_grad, backward_hooks
/// [, metadata])` (and the older `_rebuild_tensor` without the last three): a checked view.
fn rebuild_tensor(object: Object) -> Result<Value, ErrorKind> {
    let (storage, offset, size, stride, rest) = match object.args.as_slice() {
        [Value::Storage(storage), Value::Int(offset), size, stride, rest @ ..] => {
            (storage, *offset, size, stride, rest)
        }
        // A storage this reader left unresolved, or another layout: kept.
        _ => return Ok(numpy::keep(object)),
    };
    let shape = sizes(size, "size")?;
    let stride = sizes(stride, "stride")?;
    if shape.len() != stride.len() {
        return Err(ErrorKind::BadTensor(format!(
            "size has {} axes, stride {}",
            shape.len(),
            stride.len()
        )));
    }
    let offset = usize::try_from(offset)
        .map_err(|_| ErrorKind::BadTensor(format!("storage offset {offset} is negative")))?;
    let overflow =
        || ErrorKind::BadTensor(format!("size {shape:?} and stride {stride:?} overflow"));
    let numel = shape
        .iter()
        .try_fold(1usize, |acc, &n| acc.checked_mul(n))
        .ok_or_else(overflow)?;
    if numel > 0 {
        // The view's last element must be inside the storage; Σ size·stride must also fit,
        // as copying the view out steps one stride past each axis's end.
        let last = shape
            .iter()
            .zip(&stride)
            .try_fold(offset, |acc, (&n, &s)| {
                acc.checked_add((n - 1).checked_mul(s)?)
            })
            .ok_or_else(overflow)?;
        shape
            .iter()
            .zip(&stride)
            .try_fold(offset, |acc, (&n, &s)| acc.checked_add(n.checked_mul(s)?))
            .ok_or_else(overflow)?;
        if last >= storage.numel {
            return Err(ErrorKind::TensorOutOfBounds {
                view: format!("size {shape:?}, stride {stride:?}, offset {offset}"),
                needed: last as u64,
                numel: storage.numel as u64,
            });
        }
        let size = storage.dtype.size() as u64;
        let view_bytes = (numel as u64).saturating_mul(size);
        if view_bytes > (storage.numel as u64 * size).max(MAX_EXPANDED_BYTES) {
            return Err(ErrorKind::TooLarge {
                what: "a tensor view repeating its storage's elements",
                limit: MAX_EXPANDED_BYTES,
            });
        }
    }
    let requires_grad = matches!(rest.first(), Some(Value::Bool(true)));
    Ok(Value::Tensor(TorchTensor {
        storage: storage.clone(),
        offset,
        shape,
        stride,
        requires_grad,
        parameter: false,
    }))
}

/// `_rebuild_parameter(tensor, requires_grad, backward_hooks)`: the tensor, marked.
fn rebuild_parameter(object: Object) -> Value {
    let requires_grad = matches!(object.args.get(1), Some(Value::Bool(true)));
    match object.args.first() {
        Some(Value::Tensor(t)) => {
            let mut t = t.clone();
            t.parameter = true;
            t.requires_grad = requires_grad;
            Value::Tensor(t)
        }
        _ => numpy::keep(object),
    }
}

/// How a dict key reads in a dotted path.
fn key_text(key: &Value) -> String {
    match key {
        Value::Str(s) => s.clone(),
        Value::Int(i) => i.to_string(),
        Value::Bool(b) => if *b { "True" } else { "False" }.to_owned(),
        other => format!("<{}>", other.kind()),
    }
}

fn collect<'v>(
    value: &'v Value,
    path: String,
    out: &mut Vec<(String, &'v TorchTensor)>,
) -> Result<(), Error> {
    let join = |key: String| {
        if path.is_empty() {
            key
        } else {
            format!("{path}.{key}")
        }
    };
    match value {
        Value::Tensor(t) => out.push((path, t)),
        Value::Dict(items) => {
            for (k, v) in items {
                collect(v, join(key_text(k)), out)?;
            }
        }
        Value::List(items) | Value::Tuple(items) => {
            for (i, v) in items.iter().enumerate() {
                collect(v, join(i.to_string()), out)?;
            }
        }
        Value::Object(o) => {
            if let Some((module, name)) = o.class() {
                if module.starts_with("torch") && name.starts_with("_rebuild") {
                    return Err(Error::at(
                        o.offset,
                        ErrorKind::UnsupportedTensor {
                            key: path,
                            class: format!("{module}.{name}"),
                        },
                    ));
                }
            }
        }
        _ => {}
    }
    Ok(())
}

/// Every tensor in a (nested) checkpoint, under its dotted path, copied out in C order.
///
/// Dicts contribute their keys (`state_dict.backbone.blocks.0.attn.qkv.weight`), lists and
/// tuples their indices; other values (epochs, config strings, numpy arrays) are skipped. A
/// tensor the reader could not build (an unsupported storage type) is an error naming its key.
pub fn flatten_tensors(value: &Value) -> Result<Vec<(String, Tensor)>, Error> {
    let mut views = Vec::new();
    collect(value, String::new(), &mut views)?;
    let mut seen = HashSet::new();
    let storage_bytes: u64 = views
        .iter()
        .filter(|(_, t)| seen.insert(t.storage.key.as_str()))
        .map(|(_, t)| t.storage.bytes().len() as u64)
        .sum();
    let limit = FLATTEN_FLOOR_BYTES.saturating_add(storage_bytes.saturating_mul(4));
    let total = views
        .iter()
        .map(|(_, t)| (t.numel() as u64).saturating_mul(t.storage.dtype.size() as u64))
        .fold(0u64, u64::saturating_add);
    if total > limit {
        return Err(Error::plain(ErrorKind::TooLarge {
            what: "the checkpoint's tensors, copied out",
            limit,
        }));
    }
    Ok(views.into_iter().map(|(k, t)| (k, t.to_tensor())).collect())
}
