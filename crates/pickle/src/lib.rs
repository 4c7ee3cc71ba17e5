//! Python pickles and PyTorch checkpoints read into plain Rust values.
//!
//! The datasets the reference method trains and evaluates on keep their labels in pickles
//! (EgoWholeBody's `renderpeople_mixamo_labels*.pkl`, SceneEgo's `local_pose_gt*.pkl`,
//! GlobalEgoMocap's ground truth), and its networks ship as `torch.save` checkpoints. This
//! crate reads both without Python:
//! - [`from_slice`] / [`load`]: a pickle of protocol 2 to 5 (and the protocol 0/1 opcodes
//!   that are simple to read) into a [`Value`] tree, numpy arrays of the common dtypes
//!   reconstructed as [`Value::Array`];
//! - [`torch::load`]: a `.pth` zip archive into the same tree, tensors as [`Value::Tensor`],
//!   and [`torch::flatten_tensors`] / [`torch::load_state_dict`] to get
//!   `(dotted.key, Tensor)` pairs.
//!
//! Nothing is executed: GLOBAL is only a module and a name, REDUCE only records its callable
//! and arguments. Calls this reader knows (numpy's array and dtype constructors, torch's tensor
//! rebuilds, `set`, `OrderedDict`, ...) are rebuilt from their arguments; any other call is
//! returned as a [`Value::Object`] for the caller to report or interpret. Only a malformed
//! stream is an error, and its [`Error`] names the byte offset (and the file and archive record).
//!
//! A hand-written reader rather than `serde-pickle`: that crate resolves a fixed list of
//! globals and turns every other one into an error or `None`, drops BUILD state and has no
//! persistent ids, which are exactly what numpy arrays and torch checkpoints consist of.

mod error;
mod numpy;
pub mod torch;
mod value;
mod vm;

use std::path::Path;

pub use error::{Error, ErrorKind};
pub use value::{Data, Dtype, NumpyDtype, Object, Storage, Tensor, TorchTensor, Value};

/// Reads one pickle from `bytes` (what follows its STOP opcode is ignored, as Python does).
pub fn from_slice(bytes: &[u8]) -> Result<Value, Error> {
    vm::unpickle(bytes, &mut numpy::Plain)
}

/// Reads the pickle file at `path`.
pub fn load(path: &Path) -> Result<Value, Error> {
    let bytes = std::fs::read(path)
        .map_err(|e| Error::plain(ErrorKind::Io(e.to_string())).in_file(path))?;
    from_slice(&bytes).map_err(|e| e.in_file(path))
}
