//! NumPy `.npy` and `.npz` arrays from files users hand the binary (pose files, joint arrays,
//! dataset labels), read without trusting their headers.
//!
//! `ndarray-npy` allocates an array of the size an npy header claims before it reads a byte of
//! the data, so a damaged or hostile header — `'shape': (1000000000000, 15, 3)` on 180 bytes —
//! aborts the process for want of memory instead of failing. Here each array's header is
//! parsed and its claimed size compared with the bytes the file really holds first; only an
//! array that fits is handed to `ndarray-npy`. An `.npz` entry is also never inflated past
//! what deflate can make of its compressed size (a zip bomb stops there).

use std::io::Read;
use std::path::{Path, PathBuf};

use ndarray::{Array, Dimension};
use ndarray_npy::{ReadNpyExt, ReadableElement};
use py_literal::Value as PyValue;

/// Why an array could not be read: the file, the array (in an `.npz`) and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}: {}{message}", path.display(), array.as_ref().map(|a| format!("`{a}`: ")).unwrap_or_default())]
pub struct NpyError {
    pub path: PathBuf,
    /// The array's name inside an `.npz`.
    pub array: Option<String>,
    pub message: String,
}

/// Deflate turns one byte into at most about 1,032: an entry that inflates beyond this many
/// times its compressed size (plus a little for tiny entries) is not a real `.npz`.
const MAX_INFLATION: u64 = 1100;

/// Reads a `.npy` file as an array of element `A` and dimension `D`.
pub fn read_npy<A: ReadableElement, D: Dimension>(path: &Path) -> Result<Array<A, D>, NpyError> {
    let bytes = std::fs::read(path).map_err(|e| NpyError {
        path: path.to_path_buf(),
        array: None,
        message: e.to_string(),
    })?;
    parse(&bytes).map_err(|message| NpyError {
        path: path.to_path_buf(),
        array: None,
        message,
    })
}

/// The bytes of the `.npy` file at `path`, once its header is checked against them: for
/// callers that parse them with `ndarray-npy` themselves, for its typed errors.
pub fn read_checked(path: &Path) -> Result<Vec<u8>, NpyError> {
    let err = |message: String| NpyError {
        path: path.to_path_buf(),
        array: None,
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
    check_size(&bytes).map_err(err)?;
    Ok(bytes)
}

/// An `.npz` archive read into memory: its arrays by name (without the `.npy` suffix).
#[derive(Debug, Clone)]
pub struct Npz {
    path: PathBuf,
    entries: Vec<(String, Vec<u8>)>,
}

impl Npz {
    /// Reads every entry of the archive at `path`.
    pub fn open(path: &Path) -> Result<Self, NpyError> {
        let err = |message: String| NpyError {
            path: path.to_path_buf(),
            array: None,
            message,
        };
        let file = std::fs::File::open(path).map_err(|e| err(e.to_string()))?;
        let mut zip = zip::ZipArchive::new(std::io::BufReader::new(file))
            .map_err(|e| err(format!("not an npz file: {e}")))?;
        let mut entries = Vec::with_capacity(zip.len());
        for i in 0..zip.len() {
            let mut entry = zip
                .by_index(i)
                .map_err(|e| err(format!("entry {i}: {e}")))?;
            let name = entry
                .name()
                .strip_suffix(".npy")
                .unwrap_or(entry.name())
                .to_string();
            let limit = entry
                .compressed_size()
                .saturating_mul(MAX_INFLATION)
                .saturating_add(1 << 20);
            let mut bytes = Vec::new();
            (&mut entry)
                .take(limit.saturating_add(1))
                .read_to_end(&mut bytes)
                .map_err(|e| NpyError {
                    path: path.to_path_buf(),
                    array: Some(name.clone()),
                    message: e.to_string(),
                })?;
            if bytes.len() as u64 > limit {
                return Err(NpyError {
                    path: path.to_path_buf(),
                    array: Some(name),
                    message: "inflates past what deflate can make of it: not a real npz entry"
                        .into(),
                });
            }
            entries.push((name, bytes));
        }
        Ok(Npz {
            path: path.to_path_buf(),
            entries,
        })
    }

    /// The arrays' names, in the archive's order.
    pub fn names(&self) -> Vec<&str> {
        self.entries.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// Whether the archive has an array called `name`.
    pub fn has(&self, name: &str) -> bool {
        self.entries.iter().any(|(n, _)| n == name)
    }

    /// Array `name` as element `A` and dimension `D`; an error names the file and the array.
    pub fn array<A: ReadableElement, D: Dimension>(
        &self,
        name: &str,
    ) -> Result<Array<A, D>, NpyError> {
        let err = |message: String| NpyError {
            path: self.path.clone(),
            array: Some(name.to_string()),
            message,
        };
        let (_, bytes) = self
            .entries
            .iter()
            .find(|(n, _)| n == name)
            .ok_or_else(|| err("no such array in the file".into()))?;
        parse(bytes).map_err(err)
    }
}

/// Checks an npy file's header against its length, then reads it.
fn parse<A: ReadableElement, D: Dimension>(bytes: &[u8]) -> Result<Array<A, D>, String> {
    check_size(bytes)?;
    Array::<A, D>::read_npy(bytes).map_err(|e| e.to_string())
}

/// The npy header's `descr` and `shape`, and whether the data after it has exactly the bytes
/// they call for.
fn check_size(bytes: &[u8]) -> Result<(), String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not an npy array (no \\x93NUMPY magic)".into());
    }
    let (header_len, start) = match bytes[6] {
        1 => (
            usize::from(u16::from_le_bytes([bytes[8], bytes[9]])),
            10usize,
        ),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(format!("npy format version {v} is not one this reads")),
    };
    let end = start
        .checked_add(header_len)
        .filter(|&e| e <= bytes.len())
        .ok_or("the header runs past the end of the file")?;
    let text = std::str::from_utf8(&bytes[start..end]).map_err(|_| "the header is not text")?;
    let header: PyValue = text
        .trim()
        .parse()
        .map_err(|e| format!("the header is not a Python literal: {e}"))?;
    let PyValue::Dict(items) = header else {
        return Err("the header is not a dictionary".into());
    };
    let get = |key: &str| {
        items
            .iter()
            .find(|(k, _)| matches!(k, PyValue::String(s) if s == key))
            .map(|(_, v)| v)
    };
    let descr = match get("descr") {
        Some(PyValue::String(s)) => s.clone(),
        Some(other) => return Err(format!("dtype {other} is not one this reads")),
        None => return Err("the header has no descr".into()),
    };
    let item = item_size(&descr).ok_or_else(|| format!("dtype {descr:?} is not one this reads"))?;
    let shape: Vec<usize> = match get("shape") {
        Some(PyValue::Tuple(dims)) => dims
            .iter()
            .map(|d| match d {
                PyValue::Integer(n) => usize::try_from(n.clone()).ok(),
                _ => None,
            })
            .collect::<Option<_>>()
            .ok_or("the shape is not a tuple of sizes")?,
        _ => return Err("the header has no shape".into()),
    };
    let need = shape
        .iter()
        .try_fold(item, |n, &d| n.checked_mul(d))
        .ok_or_else(|| format!("shape {shape:?} of {descr} is too large to be real"))?;
    let have = bytes.len() - end;
    if need != have {
        return Err(format!(
            "its header says shape {shape:?} of {descr} ({need} bytes) but the file holds {have} bytes of data"
        ));
    }
    Ok(())
}

/// Bytes per element of an npy `descr` such as `<f4`, `|u1` or `<U128`.
fn item_size(descr: &str) -> Option<usize> {
    let body = descr.strip_prefix(['<', '>', '|', '=']).unwrap_or(descr);
    let (kind, n) = body.split_at(1);
    let n: usize = n.parse().ok()?;
    match kind {
        "f" | "i" | "u" | "b" | "c" => Some(n),
        "U" => n.checked_mul(4),
        "S" => Some(n),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array2, Array3, Ix2, Ix3};
    use ndarray_npy::{NpzWriter, WriteNpyExt};

    /// An npy file of `shape` holding `values` float32 numbers, whatever the shape says.
    fn npy_claiming(shape: &str, values: usize) -> Vec<u8> {
        let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        for i in 0..values {
            out.extend_from_slice(&(i as f32).to_le_bytes());
        }
        out
    }

    #[test]
    fn arrays_written_by_ndarray_npy_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let a = Array3::<f32>::from_shape_fn((2, 15, 3), |(i, j, k)| (i * 45 + j * 3 + k) as f32);
        let npy = dir.path().join("a.npy");
        a.write_npy(std::fs::File::create(&npy).unwrap()).unwrap();
        assert_eq!(read_npy::<f32, Ix3>(&npy).unwrap(), a);
        let b = Array2::<f64>::from_elem((3, 4), 0.5);
        for compressed in [false, true] {
            let npz = dir.path().join("a.npz");
            let file = std::fs::File::create(&npz).unwrap();
            let mut w = if compressed {
                NpzWriter::new_compressed(file)
            } else {
                NpzWriter::new(file)
            };
            w.add_array("body", &a).unwrap();
            w.add_array("other", &b).unwrap();
            w.finish().unwrap();
            let z = Npz::open(&npz).unwrap();
            assert_eq!(z.names(), ["body", "other"]);
            assert!(z.has("other") && !z.has("left_hand"));
            assert_eq!(z.array::<f32, Ix3>("body").unwrap(), a);
            assert_eq!(z.array::<f64, Ix2>("other").unwrap(), b);
            let e = z.array::<f32, Ix3>("left_hand").unwrap_err().to_string();
            assert!(e.contains("a.npz: `left_hand`: no such array"), "{e}");
            // The wrong dimension is ndarray-npy's error, named likewise.
            let e = z.array::<f32, Ix2>("body").unwrap_err().to_string();
            assert!(e.contains("`body`"), "{e}");
        }
    }

    #[test]
    fn a_header_claiming_more_than_the_file_holds_is_refused_before_allocating() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("huge.npy");
        // 180 terabytes claimed (ndarray-npy alone would abort here), then an overflowing
        // shape, then one number short and one too many.
        for (shape, values, says) in [
            ("(1000000000000, 15, 3)", 45, "180000000000000 bytes"),
            (
                "(4611686018427387904, 4611686018427387904, 3)",
                45,
                "too large to be real",
            ),
            ("(2, 15, 3)", 89, "356 bytes"),
            ("(2, 15, 3)", 91, "but the file holds 364 bytes"),
        ] {
            std::fs::write(&path, npy_claiming(shape, values)).unwrap();
            let e = read_npy::<f32, Ix3>(&path).unwrap_err().to_string();
            assert!(e.contains("huge.npy") && e.contains(says), "{shape}: {e}");
        }
        std::fs::write(&path, npy_claiming("(2, 15, 3)", 90)).unwrap();
        assert_eq!(read_npy::<f32, Ix3>(&path).unwrap().shape(), [2, 15, 3]);
        assert_eq!(read_checked(&path).unwrap(), std::fs::read(&path).unwrap());
        std::fs::write(&path, npy_claiming("(1000000000000, 15, 3)", 45)).unwrap();
        assert!(read_checked(&path)
            .unwrap_err()
            .to_string()
            .contains("180000000000000 bytes"));
    }

    #[test]
    fn item_sizes_follow_the_descr() {
        for (d, n) in [
            ("<f4", 4),
            ("<f8", 8),
            ("|u1", 1),
            ("|b1", 1),
            ("<U128", 512),
            ("<i8", 8),
        ] {
            assert_eq!(item_size(d), Some(n), "{d}");
        }
        assert_eq!(item_size("<x9"), None);
        assert_eq!(item_size("<f"), None);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(400))]

        /// Any bytes changed in a small file, or the file cut short: an error that names the
        /// file, or an array — never a panic or an abort.
        #[test]
        fn damaged_files_fail_cleanly(
            changes in proptest::collection::vec((0.0f64..1.0, proptest::prelude::any::<u8>()), 1..6),
            cut in 0.0f64..=1.0,
        ) {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("d.npy");
            let mut bytes = npy_claiming("(2, 15, 3)", 90);
            for (at, b) in changes {
                let i = ((bytes.len() - 1) as f64 * at) as usize;
                bytes[i] = b;
            }
            bytes.truncate((bytes.len() as f64 * cut) as usize);
            std::fs::write(&path, &bytes).unwrap();
            if let Err(e) = read_npy::<f32, Ix3>(&path) {
                proptest::prop_assert!(e.to_string().contains("d.npy"), "{e}");
            }
        }
    }
}
