//! The tensors of an mmcv checkpoint's `state_dict`, taken one key at a time with its shape
//! checked, remembering which keys were taken.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use egomocap_pickle::{Dtype, Tensor, Value};

use super::OfficialError;

/// A checkpoint's state dict: its tensors in file order, and its `meta` entry.
pub struct StateDict {
    file: PathBuf,
    keys: Vec<String>,
    tensors: HashMap<String, Tensor>,
    taken: std::collections::HashSet<String>,
    /// The checkpoint's `meta` dict (mmcv's bookkeeping), if it has one.
    pub meta: Option<Value>,
}

impl StateDict {
    /// Reads the `.pth` at `path`: the tensors under `state_dict` (mmcv's layout), or those
    /// of the whole file when it is a bare state dict. Other top-level entries (`optimizer`)
    /// are not read.
    pub fn load(path: &Path) -> Result<Self, OfficialError> {
        let value = egomocap_pickle::torch::load(path)?;
        let (dict, meta) = match value.get("state_dict") {
            Some(sd) => (sd, value.get("meta").cloned()),
            None => (&value, None),
        };
        let flat =
            egomocap_pickle::torch::flatten_tensors(dict).map_err(|e| OfficialError::Invalid {
                file: path.to_path_buf(),
                message: e.to_string(),
            })?;
        if flat.is_empty() {
            return Err(OfficialError::Invalid {
                file: path.to_path_buf(),
                message: "no tensors under state_dict: not a network checkpoint".into(),
            });
        }
        let keys = flat.iter().map(|(k, _)| k.clone()).collect();
        Ok(StateDict {
            file: path.to_path_buf(),
            keys,
            tensors: flat.into_iter().collect(),
            taken: Default::default(),
            meta,
        })
    }

    /// The file it was read from.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// Whether the state dict has `key`.
    pub fn has(&self, key: &str) -> bool {
        self.tensors.contains_key(key)
    }

    /// Every key, in file order.
    pub fn keys(&self) -> &[String] {
        &self.keys
    }

    /// The shape of `key`; the error names the key and what it should have been
    /// (`expected`, for the message only).
    pub fn shape(&self, key: &str, expected: &str) -> Result<&[usize], OfficialError> {
        self.tensors
            .get(key)
            .map(|t| t.shape.as_slice())
            .ok_or_else(|| OfficialError::Invalid {
                file: self.file.clone(),
                message: format!("no key {key} ({expected})"),
            })
    }

    /// The float32 elements of `key` (row-major), which must have shape `expected`; marks it
    /// taken.
    pub fn take(&mut self, key: &str, expected: &[usize]) -> Result<Vec<f32>, OfficialError> {
        let t = self
            .tensors
            .get(key)
            .ok_or_else(|| OfficialError::Missing {
                file: self.file.clone(),
                key: key.into(),
                expected: expected.to_vec(),
            })?;
        if t.shape != expected {
            return Err(OfficialError::Shape {
                file: self.file.clone(),
                key: key.into(),
                expected: expected.to_vec(),
                actual: t.shape.clone(),
            });
        }
        if t.dtype() != Dtype::F32 {
            return Err(OfficialError::Dtype {
                file: self.file.clone(),
                key: key.into(),
                actual: t.dtype().name().into(),
            });
        }
        self.taken.insert(key.to_string());
        Ok(t.to_f32())
    }

    /// Marks `key` as seen but not used (if present); returns whether it was present.
    pub fn skip(&mut self, key: &str) -> bool {
        let present = self.has(key);
        if present {
            self.taken.insert(key.to_string());
        }
        present
    }

    /// Whether `key` was taken or skipped.
    pub fn is_taken(&self, key: &str) -> bool {
        self.taken.contains(key)
    }

    /// The keys neither taken nor skipped, in file order.
    pub fn untaken(&self) -> Vec<String> {
        self.keys
            .iter()
            .filter(|k| !self.taken.contains(*k))
            .cloned()
            .collect()
    }

    /// Sets `key` to `tensor` (a new key goes last): for tests that break a checkpoint.
    #[cfg(test)]
    pub(crate) fn replace(&mut self, key: &str, tensor: Tensor) {
        if self.tensors.insert(key.to_string(), tensor).is_none() {
            self.keys.push(key.to_string());
        }
    }

    /// Removes `key`: for tests that break a checkpoint.
    #[cfg(test)]
    pub(crate) fn remove(&mut self, key: &str) {
        self.tensors.remove(key);
        self.keys.retain(|k| k != key);
    }

    /// An [`OfficialError::Invalid`] about this file.
    pub fn invalid(&self, message: impl Into<String>) -> OfficialError {
        OfficialError::Invalid {
            file: self.file.clone(),
            message: message.into(),
        }
    }
}
