//! The one error type of the crate: where (file, archive entry, byte offset) and what.

use std::fmt;
use std::path::PathBuf;

/// Why a pickle or checkpoint could not be read.
///
/// `Display` names the file, the entry inside a `.pth` archive and the byte offset in the
/// pickle stream where each is known, then the problem, e.g.
/// `model.pth: `archive/data.pkl`: byte 2210: memo index 7 was never stored`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct Error {
    /// The file read, when the error came from a file.
    pub path: Option<PathBuf>,
    /// The record inside a `.pth` zip archive, e.g. `archive/data.pkl`.
    pub entry: Option<String>,
    /// The offset in the pickle stream of the opcode that failed.
    pub offset: Option<u64>,
    /// What is wrong.
    pub kind: ErrorKind,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(path) = &self.path {
            write!(f, "{}: ", path.display())?;
        }
        if let Some(entry) = &self.entry {
            write!(f, "`{entry}`: ")?;
        }
        if let Some(offset) = self.offset {
            write!(f, "byte {offset}: ")?;
        }
        write!(f, "{}", self.kind)
    }
}

impl Error {
    /// An error at `offset` of a pickle stream.
    pub(crate) fn at(offset: u64, kind: ErrorKind) -> Self {
        Error {
            path: None,
            entry: None,
            offset: Some(offset),
            kind,
        }
    }

    /// An error with no position (a file or archive problem).
    pub(crate) fn plain(kind: ErrorKind) -> Self {
        Error {
            path: None,
            entry: None,
            offset: None,
            kind,
        }
    }

    /// The same error, said of the file at `path` (kept if one is already named).
    pub(crate) fn in_file(mut self, path: impl Into<PathBuf>) -> Self {
        self.path.get_or_insert_with(|| path.into());
        self
    }

    /// The same error, said of the archive record `entry` (kept if one is already named).
    pub(crate) fn in_entry(mut self, entry: &str) -> Self {
        self.entry.get_or_insert_with(|| entry.to_owned());
        self
    }
}

/// What went wrong, without the position (see [`Error`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ErrorKind {
    /// An opcode's argument or payload runs past the end of the stream.
    #[error("{what} needs {needed} bytes but only {available} remain")]
    Truncated {
        what: &'static str,
        needed: u64,
        available: u64,
    },
    /// The stream ends before its STOP opcode.
    #[error("the stream ends without a STOP opcode")]
    NoStop,
    /// A byte that is no pickle opcode.
    #[error("unknown opcode 0x{0:02x}")]
    UnknownOpcode(u8),
    /// A real opcode this reader does not implement.
    #[error("opcode {opcode} is not supported: {why}")]
    UnsupportedOpcode {
        opcode: &'static str,
        why: &'static str,
    },
    /// PROTO names a protocol newer than 5.
    #[error("pickle protocol {0} is newer than the 5 this reader knows")]
    UnsupportedProtocol(u8),
    /// An opcode needs more values than the stack holds above its last MARK.
    #[error("{opcode} needs more values than the stack holds (stack underflow)")]
    StackUnderflow { opcode: &'static str },
    /// An opcode that collects up to a MARK found none.
    #[error("{opcode} has no MARK to collect up to")]
    NoMark { opcode: &'static str },
    /// A GET of a memo slot no PUT or MEMOIZE filled.
    #[error("memo index {0} was never stored")]
    MemoMissing(u64),
    /// An operand of the wrong kind, e.g. APPEND to a tuple.
    #[error("{opcode} expects {expected}, found {found}")]
    WrongType {
        opcode: &'static str,
        expected: &'static str,
        found: &'static str,
    },
    /// Anything else malformed in the stream itself.
    #[error("{0}")]
    Malformed(String),
    /// An object that (through the memo) contains itself.
    #[error("the object created at byte {0} contains itself; cyclic pickles are not supported")]
    Cyclic(u64),
    /// Containers nested deeper than the reader follows.
    #[error("values are nested deeper than {0} levels")]
    TooDeep(usize),
    /// The values, with every memo reference copied out, would pass the reader's memory bound.
    #[error("{what} would take more than {limit} bytes")]
    TooLarge { what: &'static str, limit: u64 },
    /// A numpy array whose raw bytes do not match its shape and dtype.
    #[error("array of shape {shape:?} and dtype {dtype} needs {expected} bytes, the pickle holds {actual}")]
    ArrayBytes {
        shape: Vec<u64>,
        dtype: &'static str,
        expected: u64,
        actual: u64,
    },
    /// A numpy array or scalar whose description is inconsistent.
    #[error("numpy {0}")]
    BadArray(String),
    /// The file could not be read.
    #[error("{0}")]
    Io(String),
    /// The `.pth` file is not a valid zip archive.
    #[error("not a valid zip archive: {0}")]
    Zip(String),
    /// A `.pth` file in torch's pre-1.6 serialisation.
    #[error(
        "a bare pickle stream, as torch's legacy (pre-1.6, non-zip) checkpoint format is, which \
         is not supported; load it in Python and save it again with torch.save (the zip format \
         is the default)"
    )]
    LegacyTorch,
    /// A `.pth` archive without exactly one `<archive>/data.pkl`.
    #[error("{0}")]
    NotACheckpoint(String),
    /// A storage named in `data.pkl` that the archive lacks.
    #[error("storage record `{0}` is missing from the archive")]
    MissingRecord(String),
    /// A storage record with fewer bytes than its declared element count needs.
    #[error("storage `{key}` declares {needed} bytes, its record holds {actual}")]
    StorageTooShort {
        key: String,
        needed: u64,
        actual: u64,
    },
    /// A tensor whose size, stride and offset reach outside its storage. `view` describes
    /// them (`size [3, 2], stride [2, 1], offset 0`); text rather than vectors keeps every
    /// `Result` of the crate small.
    #[error("tensor of {view} reaches element {needed} of a storage of {numel}")]
    TensorOutOfBounds {
        view: String,
        needed: u64,
        numel: u64,
    },
    /// A malformed argument of a tensor rebuild call.
    #[error("torch tensor: {0}")]
    BadTensor(String),
    /// A state-dict entry that is a torch object this reader cannot turn into a tensor.
    #[error("`{key}` is a {class} object, not a tensor this reader can build")]
    UnsupportedTensor { key: String, class: String },
}
