//! Shared by the integration tests: the fixture folder, `expected.json`, and the encoding of a
//! read value in the JSON form `scripts/make-pickle-fixtures.py` writes its expectations in.
//! The expectations themselves all come from Python; this only puts the Rust side into the
//! same shape to compare.

#![allow(dead_code)] // Each test binary uses a part of it.

use std::path::PathBuf;

use egomocap_pickle::{Data, Tensor, Value};
use serde_json::{json, Value as Json};

/// Arrays with more elements are described by a summary; the script's `FULL_DATA_LIMIT`.
const FULL_DATA_LIMIT: usize = 256;

pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

pub fn expected() -> Json {
    let text = std::fs::read_to_string(fixture("expected.json"))
        .expect("expected.json (run scripts/make-pickle-fixtures.py)");
    serde_json::from_str(&text).expect("expected.json parses")
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Elements as JSON numbers of the kind Python's json module writes for them (ints for integer
/// dtypes, floats for float dtypes, bools for bool).
fn elements(data: &Data) -> Vec<Json> {
    match data {
        Data::Bool(v) => v.iter().map(|&x| json!(x)).collect(),
        Data::U8(v) => v.iter().map(|&x| json!(x)).collect(),
        Data::I8(v) => v.iter().map(|&x| json!(x)).collect(),
        Data::I16(v) => v.iter().map(|&x| json!(x)).collect(),
        Data::U16(v) => v.iter().map(|&x| json!(x)).collect(),
        Data::I32(v) => v.iter().map(|&x| json!(x)).collect(),
        Data::U32(v) => v.iter().map(|&x| json!(x)).collect(),
        Data::I64(v) => v.iter().map(|&x| json!(x)).collect(),
        Data::U64(v) => v.iter().map(|&x| json!(x)).collect(),
        other => other.to_f64().into_iter().map(|x| json!(x)).collect(),
    }
}

pub fn enc_tensor(t: &Tensor) -> Json {
    let values = elements(&t.data);
    let mut out = json!({"t": "array", "dtype": t.dtype().name(), "shape": t.shape});
    if values.len() <= FULL_DATA_LIMIT {
        out["data"] = Json::Array(values);
    } else {
        out["sum"] = json!(t.data.to_f64().iter().sum::<f64>());
        out["head"] = Json::Array(values[..16].to_vec());
        out["tail"] = Json::Array(values[values.len() - 16..].to_vec());
    }
    out
}

fn items(kind: &str, values: &[Value]) -> Json {
    json!({"t": kind, "items": values.iter().map(enc).collect::<Vec<_>>()})
}

/// A read value in the script's encoding.
pub fn enc(value: &Value) -> Json {
    match value {
        Value::None => json!({"t": "none"}),
        Value::Bool(b) => json!({"t": "bool", "v": b}),
        Value::Int(i) => json!({"t": "int", "v": i.to_string()}),
        Value::BigInt(le) => json!({"t": "bigint", "le": hex(le)}),
        Value::Float(f) => json!({"t": "float", "bits": format!("{:016x}", f.to_bits())}),
        Value::Str(s) => json!({"t": "str", "v": s}),
        Value::Bytes(b) => json!({"t": "bytes", "hex": hex(b)}),
        Value::List(v) => items("list", v),
        Value::Tuple(v) => items("tuple", v),
        Value::Set(v) => items("set", v),
        Value::FrozenSet(v) => items("frozenset", v),
        Value::Dict(pairs) => {
            json!({"t": "dict", "items": pairs.iter().map(|(k, v)| json!([enc(k), enc(v)])).collect::<Vec<_>>()})
        }
        Value::Array(t) => enc_tensor(t),
        Value::Dtype(d) => {
            json!({"t": "dtype", "dtype": d.dtype.name(), "big_endian": d.big_endian})
        }
        Value::Object(o) => {
            let (module, name) = o
                .class()
                .expect("fixture objects are called through a global");
            json!({
                "t": "object",
                "module": module,
                "name": name,
                "args": items("tuple", &o.args),
                "state": o.state.as_ref().map(enc),
            })
        }
        other => json!({"t": format!("unexpected {}", other.kind())}),
    }
}

/// The first place where `actual` differs from `expected`, as a path and both sides. Sums of
/// summarised arrays may differ by rounding (Python and Rust add in the same order, so they
/// should not; the tolerance only keeps the test about reading, not about addition).
pub fn first_difference(expected: &Json, actual: &Json, path: &str) -> Option<String> {
    match (expected, actual) {
        (Json::Object(e), Json::Object(a)) => {
            let mut keys: Vec<_> = e.keys().chain(a.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let (ev, av) = (
                    e.get(k).unwrap_or(&Json::Null),
                    a.get(k).unwrap_or(&Json::Null),
                );
                if k == "sum" {
                    let (x, y) = (ev.as_f64(), av.as_f64());
                    match (x, y) {
                        (Some(x), Some(y)) if (x - y).abs() <= 1e-9 * x.abs().max(1.0) => continue,
                        _ => return Some(format!("{path}.sum: expected {ev}, read {av}")),
                    }
                }
                if let Some(d) = first_difference(ev, av, &format!("{path}.{k}")) {
                    return Some(d);
                }
            }
            None
        }
        (Json::Array(e), Json::Array(a)) => {
            if e.len() != a.len() {
                return Some(format!(
                    "{path}: expected {} items, read {}",
                    e.len(),
                    a.len()
                ));
            }
            e.iter()
                .zip(a)
                .enumerate()
                .find_map(|(i, (x, y))| first_difference(x, y, &format!("{path}[{i}]")))
        }
        (Json::Number(x), Json::Number(y)) if x.is_f64() || y.is_f64() => {
            // -0.0 == 0.0 as numbers; bit-exactness of floats in trees is checked via "bits".
            (x.as_f64() != y.as_f64()).then(|| format!("{path}: expected {x}, read {y}"))
        }
        (e, a) => (e != a).then(|| format!("{path}: expected {e}, read {a}")),
    }
}
