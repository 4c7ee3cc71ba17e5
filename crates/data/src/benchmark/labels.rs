//! Typed reads of the pickled label trees, each failure naming the file, the entry and the field.

use std::path::Path;

use egomocap_pickle::{Data, Value};
use egomocap_skeleton::Joint;

use super::BenchmarkError;

/// Where in a label file a value sits, for messages: the file and e.g. "entry 3, field
/// `ego_pose_gt`".
#[derive(Clone, Copy)]
pub(super) struct At<'a> {
    pub path: &'a Path,
    pub entry: Option<usize>,
    pub field: Option<&'a str>,
}

impl<'a> At<'a> {
    pub fn file(path: &'a Path) -> Self {
        At {
            path,
            entry: None,
            field: None,
        }
    }

    pub fn entry(self, entry: usize) -> Self {
        At {
            entry: Some(entry),
            ..self
        }
    }

    pub fn field(self, field: &'a str) -> Self {
        At {
            field: Some(field),
            ..self
        }
    }

    /// An error at this place.
    pub fn error(&self, problem: impl Into<String>) -> BenchmarkError {
        let mut at = Vec::new();
        if let Some(e) = self.entry {
            at.push(format!("entry {e}"));
        }
        if let Some(f) = self.field {
            at.push(format!("field `{f}`"));
        }
        BenchmarkError::Label {
            path: self.path.to_path_buf(),
            at: if at.is_empty() {
                "top level".to_owned()
            } else {
                at.join(", ")
            },
            problem: problem.into(),
        }
    }
}

/// The value of `key` in the dict `value` (an error if `value` is no dict or lacks it).
pub(super) fn field<'v>(value: &'v Value, key: &str, at: At) -> Result<&'v Value, BenchmarkError> {
    if !matches!(value, Value::Dict(_)) {
        return Err(at.error(format!(
            "expected a dict with `{key}`, found a {}",
            value.kind()
        )));
    }
    value
        .get(key)
        .ok_or_else(|| at.field(key).error("missing: the dict has no such key"))
}

/// The items of a list or tuple.
pub(super) fn seq<'v>(value: &'v Value, at: At) -> Result<&'v [Value], BenchmarkError> {
    value
        .as_seq()
        .ok_or_else(|| at.error(format!("expected a list, found a {}", value.kind())))
}

/// An integer: a Python int, a bool, or a 0-d integer numpy array (a numpy scalar).
pub(super) fn int(value: &Value, at: At) -> Result<i64, BenchmarkError> {
    value
        .as_i64()
        .ok_or_else(|| at.error(format!("expected an integer, found a {}", value.kind())))
}

/// A string.
pub(super) fn string<'v>(value: &'v Value, at: At) -> Result<&'v str, BenchmarkError> {
    value
        .as_str()
        .ok_or_else(|| at.error(format!("expected a string, found a {}", value.kind())))
}

/// A `(rows, 3)` array of points, in the file's units: a numpy array of any integer or float
/// dtype, or a list of `[x, y, z]` lists of numbers.
pub(super) fn points(value: &Value, rows: usize, at: At) -> Result<Vec<Joint>, BenchmarkError> {
    let flat: Vec<f64> = match value {
        Value::Array(t) => {
            if t.shape != [rows, 3] {
                return Err(at.error(format!(
                    "expected a ({rows}, 3) array, found shape {:?}",
                    t.shape
                )));
            }
            if matches!(t.data, Data::Bool(_)) {
                return Err(at.error("expected numbers, found a bool array"));
            }
            t.data.to_f64()
        }
        Value::List(items) | Value::Tuple(items) => {
            if items.len() != rows {
                return Err(at.error(format!(
                    "expected {rows} points, found a list of {}",
                    items.len()
                )));
            }
            let mut flat = Vec::with_capacity(rows * 3);
            for (i, p) in items.iter().enumerate() {
                let xyz = p.as_seq().filter(|s| s.len() == 3).ok_or_else(|| {
                    at.error(format!("point {i} is a {}, not 3 numbers", p.kind()))
                })?;
                for c in xyz {
                    flat.push(c.as_f64().ok_or_else(|| {
                        at.error(format!("point {i} holds a {}, not a number", c.kind()))
                    })?);
                }
            }
            flat
        }
        other => {
            return Err(at.error(format!(
                "expected a ({rows}, 3) array, found a {}",
                other.kind()
            )))
        }
    };
    Ok(flat
        .chunks_exact(3)
        .map(|c| Joint::new(c[0], c[1], c[2]))
        .collect())
}

/// `points[indices]`.
pub(super) fn pick(points: &[Joint], indices: &[usize]) -> Vec<Joint> {
    indices.iter().map(|&i| points[i]).collect()
}
