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

/// Reads a `.npy` file of floats — float32, or float64 (NumPy's default) or float16, either
/// byte order — as float32; see [`Npz::array_f32`] for `finite` and the range check.
pub fn read_npy_f32<D: Dimension>(path: &Path, finite: Finite) -> Result<Array<f32, D>, NpyError> {
    let err = |message: String| NpyError {
        path: path.to_path_buf(),
        array: None,
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
    parse_f32(&bytes, finite).map_err(err)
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
        let bytes = self.entry(name)?;
        parse(bytes).map_err(|m| self.error(name, m))
    }

    /// The bytes of entry `name`, or an error naming the file and the array.
    fn entry(&self, name: &str) -> Result<&[u8], NpyError> {
        self.entries
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b.as_slice())
            .ok_or_else(|| self.error(name, "no such array in the file".into()))
    }

    fn error(&self, name: &str, message: String) -> NpyError {
        NpyError {
            path: self.path.clone(),
            array: Some(name.to_string()),
            message,
        }
    }

    /// Array `name` of floats as float32, whatever float type NumPy stored it as: `<f4`, `<f8`
    /// (NumPy's default, so what `np.savez` writes for a plain Python list) or `<f2` (and their
    /// big-endian `>` forms), C or Fortran order. A float64 beyond float32's range (±3.4e38)
    /// is an error, never an infinity; with [`Finite::Required`] so is any NaN or infinity in
    /// the file. Errors name the file, the array and the element's index (`[frame, joint,
    /// axis]` for a pose array).
    pub fn array_f32<D: Dimension>(
        &self,
        name: &str,
        finite: Finite,
    ) -> Result<Array<f32, D>, NpyError> {
        let bytes = self.entry(name)?;
        parse_f32(bytes, finite).map_err(|m| self.error(name, m))
    }
}

/// Whether a float array may hold NaN or infinities ([`Npz::array_f32`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finite {
    /// Every value must be finite: a NaN or an infinity is an error naming its index.
    Required,
    /// NaN and infinities are read as they are (an array where NaN means "none", such as a
    /// pose file's `body_uv` for a network without heatmaps).
    Allowed,
}

/// A little- or big-endian float type of an npy `descr`: its size in bytes and whether it is
/// big-endian. `None` for anything else.
fn float_descr(descr: &str) -> Option<(usize, bool)> {
    let (big, body) = match descr.as_bytes().first()? {
        b'<' | b'=' => (false, &descr[1..]),
        b'>' => (true, &descr[1..]),
        _ => return None,
    };
    match body {
        "f2" => Some((2, big)),
        "f4" => Some((4, big)),
        "f8" => Some((8, big)),
        _ => None,
    }
}

/// IEEE 754 half precision (binary16) bits as the float32 of the same value (exact: every
/// half is a float32).
pub fn f16_to_f32(h: u16) -> f32 {
    let negative = h & 0x8000 != 0;
    let exp = u32::from((h >> 10) & 0x1f);
    let frac = u32::from(h & 0x03ff);
    let magnitude = match exp {
        // Zero and subnormals: frac × 2⁻²⁴ (exact in float32).
        0 => frac as f32 * (1.0 / 16_777_216.0),
        // Infinity, NaN (its payload kept in the high bits).
        31 => f32::from_bits(0x7f80_0000 | (frac << 13)),
        _ => f32::from_bits(((exp + 127 - 15) << 23) | (frac << 13)),
    };
    if negative {
        -magnitude
    } else {
        magnitude
    }
}

/// `[i, j, k]` for error messages.
fn index_text(i: &[usize]) -> String {
    let parts: Vec<String> = i.iter().map(|v| v.to_string()).collect();
    format!("[{}]", parts.join(", "))
}

/// A checked npy file of floats as float64, whatever float type it holds (C or Fortran
/// order), with `finite` checked: the values and the header's shape.
fn parse_floats(
    bytes: &[u8],
    finite: Finite,
) -> Result<(ndarray::ArrayD<f64>, Vec<usize>), String> {
    let header = check_size(bytes)?;
    let (size, big) = float_descr(&header.descr).ok_or_else(|| {
        format!(
            "dtype {:?} is not a float array (this reads float16, float32 and float64: \
             `<f2`, `<f4`, `<f8`)",
            header.descr
        )
    })?;
    let data = &bytes[header.data_start..];
    // check_size has matched the data's length to the shape, so the chunks are whole.
    let values: Vec<f64> = data
        .chunks_exact(size)
        .map(|c| match (size, big) {
            (2, false) => f64::from(f16_to_f32(u16::from_le_bytes([c[0], c[1]]))),
            (2, true) => f64::from(f16_to_f32(u16::from_be_bytes([c[0], c[1]]))),
            (4, false) => f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
            (4, true) => f64::from(f32::from_be_bytes([c[0], c[1], c[2], c[3]])),
            (_, false) => f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]),
            (_, true) => f64::from_be_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]),
        })
        .collect();
    use ndarray::ShapeBuilder;
    let shape = ndarray::IxDyn(&header.shape);
    let array = if header.fortran_order {
        ndarray::ArrayD::from_shape_vec(shape.f(), values)
    } else {
        ndarray::ArrayD::from_shape_vec(shape, values)
    }
    .map_err(|e| format!("shape {:?}: {e}", header.shape))?;
    if finite == Finite::Required {
        if let Some((i, v)) = array.indexed_iter().find(|(_, v)| !v.is_finite()) {
            return Err(format!(
                "{v} at index {}: the values must be finite numbers",
                index_text(i.slice())
            ));
        }
    }
    Ok((array, header.shape))
}

/// `array` as dimension `D`, or an error saying how many dimensions it has.
fn with_dim<A, D: Dimension>(
    array: ndarray::ArrayD<A>,
    shape: &[usize],
) -> Result<Array<A, D>, String> {
    let ndim = array.ndim();
    array.into_dimensionality::<D>().map_err(|_| {
        format!(
            "{ndim} dimensions (shape {shape:?}), want {}",
            D::NDIM.map_or("another number".to_string(), |n| n.to_string())
        )
    })
}

/// A checked npy file of floats as float32 ([`Npz::array_f32`]).
fn parse_f32<D: Dimension>(bytes: &[u8], finite: Finite) -> Result<Array<f32, D>, String> {
    let (array, shape) = parse_floats(bytes, finite)?;
    if let Some((i, v)) = array
        .indexed_iter()
        .find(|(_, v)| v.is_finite() && !(**v as f32).is_finite())
    {
        return Err(format!(
            "{v} at index {} is beyond float32's range (±3.4e38)",
            index_text(i.slice())
        ));
    }
    with_dim(array.mapv(|v| v as f32), &shape)
}

/// Reads a `.npy` file of floats — float64, float32 or float16, either byte order — as
/// float64 (exact: every float16 and float32 is a float64); with [`Finite::Required`] a NaN or
/// infinity is an error naming its index.
pub fn read_npy_f64<D: Dimension>(path: &Path, finite: Finite) -> Result<Array<f64, D>, NpyError> {
    let err = |message: String| NpyError {
        path: path.to_path_buf(),
        array: None,
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
    let (array, shape) = parse_floats(&bytes, finite).map_err(err)?;
    with_dim(array, &shape).map_err(err)
}

/// Checks an npy file's header against its length, then reads it.
fn parse<A: ReadableElement, D: Dimension>(bytes: &[u8]) -> Result<Array<A, D>, String> {
    check_size(bytes)?;
    Array::<A, D>::read_npy(bytes).map_err(|e| e.to_string())
}

/// What an npy header says, once checked against the bytes after it.
#[derive(Debug, Clone, PartialEq)]
struct Header {
    descr: String,
    shape: Vec<usize>,
    fortran_order: bool,
    /// Where the data starts in the file.
    data_start: usize,
}

/// The npy header's `descr` and `shape`, and whether the data after it has exactly the bytes
/// they call for.
fn check_size(bytes: &[u8]) -> Result<Header, String> {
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
    let fortran_order = matches!(get("fortran_order"), Some(PyValue::Boolean(true)));
    Ok(Header {
        descr,
        shape,
        fortran_order,
        data_start: end,
    })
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

    /// An npy file as NumPy 1.x writes one (format 1.0: magic, version, little-endian header
    /// length, the header dictionary padded with spaces to a multiple of 64 bytes with a final
    /// newline), written out here byte for byte rather than by the code under test.
    fn numpy_npy(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
        let order = if fortran { "True" } else { "False" };
        let mut header =
            format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': {shape}, }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(data);
        out
    }

    #[test]
    fn float64_and_float16_arrays_read_as_float32() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.npy");
        // float64 (2, 3): 0.1 … 0.6, as np.save writes np.array([[.1, .2, .3], [.4, .5, .6]]).
        let want = [0.1f64, 0.2, 0.3, 0.4, 0.5, 0.6];
        let le: Vec<u8> = want.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(&path, numpy_npy("<f8", false, "(2, 3)", &le)).unwrap();
        let a = read_npy_f32::<Ix2>(&path, Finite::Required).unwrap();
        assert_eq!(a.shape(), [2, 3]);
        assert_eq!(a[[1, 2]], 0.6f32);
        assert_eq!(a[[0, 0]], 0.1f32);
        // Big-endian, and Fortran order (column after column): the same array.
        let be: Vec<u8> = want.iter().flat_map(|v| v.to_be_bytes()).collect();
        std::fs::write(&path, numpy_npy(">f8", false, "(2, 3)", &be)).unwrap();
        assert_eq!(read_npy_f32::<Ix2>(&path, Finite::Required).unwrap(), a);
        let columns: Vec<u8> = [0, 3, 1, 4, 2, 5]
            .iter()
            .flat_map(|&i| want[i].to_le_bytes())
            .collect();
        std::fs::write(&path, numpy_npy("<f8", true, "(2, 3)", &columns)).unwrap();
        assert_eq!(read_npy_f32::<Ix2>(&path, Finite::Required).unwrap(), a);
        // float16: 1.0 = 0x3c00, -2.0 = 0xc000, 0.5 = 0x3800, 65504 (the largest) = 0x7bff,
        // the smallest subnormal 2^-24 = 0x0001, -0.0 = 0x8000.
        let halves: [u16; 6] = [0x3c00, 0xc000, 0x3800, 0x7bff, 0x0001, 0x8000];
        let bytes: Vec<u8> = halves.iter().flat_map(|h| h.to_le_bytes()).collect();
        std::fs::write(&path, numpy_npy("<f2", false, "(6,)", &bytes)).unwrap();
        let h = read_npy_f32::<ndarray::Ix1>(&path, Finite::Required).unwrap();
        assert_eq!(h.to_vec(), [1.0, -2.0, 0.5, 65504.0, 2f32.powi(-24), -0.0]);
        assert!(h[5].is_sign_negative());
        // float32 still reads, through the same call.
        let f4: Vec<u8> = [1.5f32, -3.25]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        std::fs::write(&path, numpy_npy("<f4", false, "(2,)", &f4)).unwrap();
        assert_eq!(
            read_npy_f32::<ndarray::Ix1>(&path, Finite::Required)
                .unwrap()
                .to_vec(),
            [1.5, -3.25]
        );
    }

    #[test]
    fn float16_and_float32_read_exactly_as_float64() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("h.npy");
        let halves: [u16; 3] = [0x3555, 0xbc00, 0x0001]; // 0.333251953125, -1, 2^-24
        let bytes: Vec<u8> = halves.iter().flat_map(|h| h.to_le_bytes()).collect();
        std::fs::write(&path, numpy_npy("<f2", false, "(1, 3)", &bytes)).unwrap();
        let a = read_npy_f64::<Ix2>(&path, Finite::Required).unwrap();
        assert_eq!(a.row(0).to_vec(), [0.333251953125, -1.0, 2f64.powi(-24)]);
        let big = 1e300f64.to_le_bytes();
        std::fs::write(&path, numpy_npy("<f8", false, "(1,)", &big)).unwrap();
        // Beyond float32 but a float64: fine here.
        assert_eq!(
            read_npy_f64::<ndarray::Ix1>(&path, Finite::Required).unwrap()[0],
            1e300
        );
        let nan = f64::NAN.to_le_bytes();
        std::fs::write(&path, numpy_npy("<f8", false, "(1,)", &nan)).unwrap();
        let e = read_npy_f64::<ndarray::Ix1>(&path, Finite::Required)
            .unwrap_err()
            .to_string();
        assert!(e.contains("h.npy: NaN at index [0]"), "{e}");
    }

    #[test]
    fn non_finite_and_out_of_range_floats_are_named_by_index() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.npy");
        let mut v = vec![0.0f64; 2 * 15 * 3];
        v[15 * 3 + 4 * 3 + 2] = f64::NAN; // frame 1, joint 4, z
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        std::fs::write(&path, numpy_npy("<f8", false, "(2, 15, 3)", &bytes)).unwrap();
        let e = read_npy_f32::<Ix3>(&path, Finite::Required)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bad.npy") && e.contains("NaN at index [1, 4, 2]"),
            "{e}"
        );
        // Allowed: the NaN is read as NaN (an array where NaN means "none").
        let a = read_npy_f32::<Ix3>(&path, Finite::Allowed).unwrap();
        assert!(a[[1, 4, 2]].is_nan() && a[[1, 4, 1]] == 0.0);
        // A float64 beyond float32's range is refused even where NaN is allowed: it would
        // silently become an infinity.
        v[15 * 3 + 4 * 3 + 2] = 1e300;
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        std::fs::write(&path, numpy_npy("<f8", false, "(2, 15, 3)", &bytes)).unwrap();
        let e = read_npy_f32::<Ix3>(&path, Finite::Allowed)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("at index [1, 4, 2] is beyond float32's range"),
            "{e}"
        );
        // A float16 infinity (0x7c00) at index [3].
        let halves: [u16; 4] = [0x3c00, 0x3c00, 0x3c00, 0x7c00];
        let bytes: Vec<u8> = halves.iter().flat_map(|h| h.to_le_bytes()).collect();
        std::fs::write(&path, numpy_npy("<f2", false, "(4,)", &bytes)).unwrap();
        let e = read_npy_f32::<ndarray::Ix1>(&path, Finite::Required)
            .unwrap_err()
            .to_string();
        assert!(e.contains("inf at index [3]"), "{e}");
        // Integers are not floats; the wrong number of dimensions is said.
        std::fs::write(&path, numpy_npy("<i8", false, "(1,)", &[0; 8])).unwrap();
        let e = read_npy_f32::<ndarray::Ix1>(&path, Finite::Required)
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"<i8\" is not a float array"), "{e}");
        std::fs::write(&path, numpy_npy("<f8", false, "(1,)", &[0; 8])).unwrap();
        let e = read_npy_f32::<Ix2>(&path, Finite::Required)
            .unwrap_err()
            .to_string();
        assert!(e.contains("1 dimensions (shape [1]), want 2"), "{e}");
    }

    #[test]
    fn npz_entries_of_any_float_type_read_as_float32() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("poses.npz");
        let body: Vec<u8> = (0..45)
            .flat_map(|i| (i as f64 * 0.01).to_le_bytes())
            .collect();
        let unc: Vec<u8> = (0..15).flat_map(|_| 0x3400u16.to_le_bytes()).collect(); // 0.25
                                                                                    // np.savez: a zip of stored `NAME.npy` entries.
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
        let stored = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        for (name, bytes) in [
            ("body.npy", numpy_npy("<f8", false, "(1, 15, 3)", &body)),
            (
                "body_uncertainty.npy",
                numpy_npy("<f2", false, "(1, 15)", &unc),
            ),
        ] {
            zip.start_file(name, stored).unwrap();
            std::io::Write::write_all(&mut zip, &bytes).unwrap();
        }
        zip.finish().unwrap();
        let z = Npz::open(&path).unwrap();
        let b = z.array_f32::<Ix3>("body", Finite::Required).unwrap();
        assert_eq!(b.shape(), [1, 15, 3]);
        assert_eq!(b[[0, 14, 2]], 0.44f32);
        let u = z
            .array_f32::<Ix2>("body_uncertainty", Finite::Required)
            .unwrap();
        assert!(u.iter().all(|&v| v == 0.25));
        let e = z
            .array_f32::<Ix2>("left_hand", Finite::Required)
            .unwrap_err()
            .to_string();
        assert!(e.contains("poses.npz: `left_hand`: no such array"), "{e}");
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
