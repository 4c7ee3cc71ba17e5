//! The pose file every stage after the body network reads and writes (`poses.npz`, see
//! docs/pose-file.md): `body` (F, 15, 3) float32 metres in the camera frame, `body_uncertainty`
//! (F, 15) in [0, 1] (0 = trust fully), `frames` (F) image names (NumPy unicode); the body
//! network adds `body_uv` (F, 15, 2) full-resolution pixels and the reference uncertainty value
//! `body_hm` (F, 15); hands add `left_hand` / `right_hand` (F, 21, 3), their uncertainties
//! (F, 21), the detector's `left_hand_in_view` / `right_hand_in_view` (F) in [0, 1] and 2D
//! keypoints `left_hand_uv` / `right_hand_uv` (F, 21, 2); the refiner adds `body_input`
//! (F, 15, 3), the unrefined body; `fps` (a scalar) is the frame rate, when known;
//! `frame_valid` (F) is 1 for a frame whose image was read and 0 for one that was unreadable
//! (skipped, its poses placeholders), written when some frame was.
//!
//! Floats are read as NumPy saved them — float32, float64 (NumPy's default) or float16 — and
//! held as float32; a NaN or infinity is refused, naming the array and its index, except in
//! the arrays where NaN means "none" (`body_uv`, `body_hm`, the hands' `_uv`).

use std::path::{Path, PathBuf};

use egomocap_npy::Finite;
use ndarray::{Array, Array0, Array1, Array2, Array3, ArrayViewD, Ix0, Ix1, Ix2, Ix3};
use ndarray_npy::{ReadDataError, ReadableElement, WritableElement, WriteDataError};
use py_literal::Value as PyValue;

/// Width of the `frames` strings written (NumPy `<U128`) when every name fits. Longer names
/// are written `<U1024`, or `<U8192` (the most a pose file holds), never cut: a cut name would
/// no longer name its image.
pub const NAME_CHARS: usize = 128;
const NAME_CHARS_LONG: usize = 1024;
const NAME_CHARS_MAX: usize = 8192;

/// A fixed-width NumPy unicode string (UTF-32, padded with NULs), written `W` characters wide
/// and read at any width.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyName<const W: usize = NAME_CHARS>(pub String);

impl<const W: usize> WritableElement for NpyName<W> {
    fn type_descriptor() -> PyValue {
        PyValue::String(format!("<U{W}"))
    }

    fn write<W2: std::io::Write>(&self, mut writer: W2) -> Result<(), WriteDataError> {
        let n = self.0.chars().count();
        if n > W {
            return Err(WriteDataError::Io(std::io::Error::other(format!(
                "a frame name of {n} characters in strings of {W}"
            ))));
        }
        let mut buf = Vec::with_capacity(4 * W);
        for c in self.0.chars() {
            buf.extend_from_slice(&(c as u32).to_le_bytes());
        }
        buf.resize(4 * W, 0);
        writer.write_all(&buf).map_err(WriteDataError::from)
    }

    fn write_slice<W2: std::io::Write>(
        slice: &[Self],
        mut writer: W2,
    ) -> Result<(), WriteDataError> {
        for s in slice {
            s.write(&mut writer)?;
        }
        Ok(())
    }
}

impl ReadableElement for NpyName {
    /// Any little-endian NumPy unicode width (`<U1` … `<Un`).
    fn read_to_end_exact_vec<R: std::io::Read>(
        mut reader: R,
        type_desc: &PyValue,
        len: usize,
    ) -> Result<Vec<Self>, ReadDataError> {
        let width = match type_desc {
            PyValue::String(s) => s
                .strip_prefix("<U")
                .and_then(|n| n.parse::<usize>().ok())
                .ok_or_else(|| ReadDataError::WrongDescriptor(type_desc.clone()))?,
            _ => return Err(ReadDataError::WrongDescriptor(type_desc.clone())),
        };
        let mut bytes = Vec::new();
        reader.read_to_end(&mut bytes)?;
        let need = len * width * 4;
        if bytes.len() < need {
            return Err(ReadDataError::MissingData);
        }
        if bytes.len() > need {
            return Err(ReadDataError::ExtraBytes(bytes.len() - need));
        }
        bytes
            .chunks_exact(width * 4)
            .map(|item| {
                item.chunks_exact(4)
                    .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .take_while(|&c| c != 0)
                    .map(|c| {
                        char::from_u32(c).ok_or_else(|| {
                            ReadDataError::ParseData(format!("{c:#x} is not a character").into())
                        })
                    })
                    .collect::<Result<String, _>>()
                    .map(NpyName)
            })
            .collect()
    }
}

/// Poses of a sequence of frames (one pose file).
#[derive(Debug, Clone, PartialEq)]
pub struct Poses {
    /// (F, 15, 3) metres, camera frame.
    pub body: Array3<f32>,
    /// (F, 15) in [0, 1], 0 = trust fully.
    pub body_uncertainty: Array2<f32>,
    pub frames: Vec<String>,
    /// (F, 15, 2) full-resolution pixels.
    pub body_uv: Option<Array3<f32>>,
    /// (F, 15) the reference's "HM" value.
    pub body_hm: Option<Array2<f32>>,
    /// (F, 21, 3) metres, camera frame, MANO order (joint 0 = the wrist).
    pub left_hand: Option<Array3<f32>>,
    pub right_hand: Option<Array3<f32>>,
    /// (F, 21) in [0, 1].
    pub left_hand_uncertainty: Option<Array2<f32>>,
    pub right_hand_uncertainty: Option<Array2<f32>>,
    /// (F) probability in [0, 1] that the hand is in view (the hand detector's flag).
    pub left_hand_in_view: Option<Array1<f32>>,
    pub right_hand_in_view: Option<Array1<f32>>,
    /// (F, 21, 2) the hand detector's 2D keypoints, full-resolution pixels.
    pub left_hand_uv: Option<Array3<f32>>,
    pub right_hand_uv: Option<Array3<f32>>,
    /// (F, 15, 3) the body before refinement.
    pub body_input: Option<Array3<f32>>,
    /// Frames per second, when known (`predict`: a synthetic dataset's rate, or `--fps`);
    /// `refine` refines at the prior's rate and resamples a file at another one.
    pub fps: Option<f32>,
    /// (F) 1 = the frame's image was read, 0 = it was unreadable (truncated or corrupt, named
    /// on stderr by `predict --skip-bad`): its poses are placeholders, the nearest read
    /// frame's with every uncertainty 1 and the hands out of view. `None`: every frame read.
    pub frame_valid: Option<Array1<f32>>,
}

/// Why a pose file could not be read or written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct PoseFileError {
    pub path: PathBuf,
    pub message: String,
}

impl Poses {
    /// Body poses only.
    pub fn body_only(
        body: Array3<f32>,
        body_uncertainty: Array2<f32>,
        frames: Vec<String>,
    ) -> Self {
        Poses {
            body,
            body_uncertainty,
            frames,
            body_uv: None,
            body_hm: None,
            left_hand: None,
            right_hand: None,
            left_hand_uncertainty: None,
            right_hand_uncertainty: None,
            left_hand_in_view: None,
            right_hand_in_view: None,
            left_hand_uv: None,
            right_hand_uv: None,
            body_input: None,
            fps: None,
            frame_valid: None,
        }
    }

    /// Whether frame `i` was read (not a placeholder for an unreadable image).
    pub fn is_valid(&self, i: usize) -> bool {
        self.frame_valid.as_ref().is_none_or(|v| v[i] >= 0.5)
    }

    /// These poses — of the readable frames of `all`, in order — with a placeholder frame
    /// inserted for every name of `all` they lack (an image that could not be read): the
    /// nearest read frame's poses (the one before, else the one after) with every uncertainty
    /// 1 (least trustworthy, so that `refine` fills it from the motion prior), the hands'
    /// in-view probability 0 and `frame_valid` 0. The timeline keeps every frame, so the frame
    /// rate stays true. Errors when `self.frames` is not a subsequence of `all` in order, or
    /// when no frame was read.
    pub fn with_unreadable(&self, all: &[String]) -> Result<Poses, String> {
        if self.frames() == 0 {
            return Err(format!(
                "none of the {} frames could be read: no poses to place",
                all.len()
            ));
        }
        // For each name of `all`: the row it takes and whether it is a real one.
        let mut rows: Vec<(usize, bool)> = Vec::with_capacity(all.len());
        let mut next = 0;
        for name in all {
            if next < self.frames.len() && self.frames[next] == *name {
                rows.push((next, true));
                next += 1;
            } else {
                rows.push((next.saturating_sub(1), false));
            }
        }
        if next != self.frames.len() {
            return Err(format!(
                "frame {:?} is not among the input frames in their order",
                self.frames[next]
            ));
        }
        let idx: Vec<usize> = rows.iter().map(|r| r.0).collect();
        fn pick<D: ndarray::RemoveAxis>(a: &Array<f32, D>, idx: &[usize]) -> Array<f32, D> {
            a.select(ndarray::Axis(0), idx)
        }
        fn opt<D: ndarray::RemoveAxis>(
            a: &Option<Array<f32, D>>,
            idx: &[usize],
        ) -> Option<Array<f32, D>> {
            a.as_ref().map(|a| pick(a, idx))
        }
        let valid: Array1<f32> = rows.iter().map(|r| f32::from(u8::from(r.1))).collect();
        let mut p = Poses {
            body: pick(&self.body, &idx),
            body_uncertainty: pick(&self.body_uncertainty, &idx),
            frames: all.to_vec(),
            body_uv: opt(&self.body_uv, &idx),
            body_hm: opt(&self.body_hm, &idx),
            left_hand: opt(&self.left_hand, &idx),
            right_hand: opt(&self.right_hand, &idx),
            left_hand_uncertainty: opt(&self.left_hand_uncertainty, &idx),
            right_hand_uncertainty: opt(&self.right_hand_uncertainty, &idx),
            left_hand_in_view: opt(&self.left_hand_in_view, &idx),
            right_hand_in_view: opt(&self.right_hand_in_view, &idx),
            left_hand_uv: opt(&self.left_hand_uv, &idx),
            right_hand_uv: opt(&self.right_hand_uv, &idx),
            body_input: opt(&self.body_input, &idx),
            fps: self.fps,
            frame_valid: None,
        };
        // An earlier placeholder stays one.
        let valid = match &self.frame_valid {
            Some(v) => valid * pick(v, &idx),
            None => valid,
        };
        for (i, _) in rows.iter().enumerate().filter(|(i, _)| valid[*i] < 0.5) {
            p.body_uncertainty.row_mut(i).fill(1.0);
            for u in [&mut p.left_hand_uncertainty, &mut p.right_hand_uncertainty]
                .into_iter()
                .flatten()
            {
                u.row_mut(i).fill(1.0);
            }
            for v in [&mut p.left_hand_in_view, &mut p.right_hand_in_view]
                .into_iter()
                .flatten()
            {
                v[i] = 0.0;
            }
        }
        p.frame_valid = valid.iter().any(|&v| v < 0.5).then_some(valid);
        p.check()?;
        Ok(p)
    }

    pub fn frames(&self) -> usize {
        self.body.shape()[0]
    }

    /// Writes the npz atomically (a temporary file renamed into place).
    pub fn write(&self, path: &Path) -> Result<(), PoseFileError> {
        let err = |m: String| PoseFileError {
            path: path.to_path_buf(),
            message: m,
        };
        self.check().map_err(err)?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
        }
        let tmp = path.with_extension("npz.tmp");
        let file = std::fs::File::create(&tmp).map_err(|e| err(e.to_string()))?;
        let mut npz = ndarray_npy::NpzWriter::new_compressed(file);
        let e = |x: ndarray_npy::WriteNpzError| err(x.to_string());
        for (name, a) in self.arrays() {
            npz.add_array(name, &a).map_err(e)?;
        }
        if let Some(fps) = self.fps {
            npz.add_array("fps", &ndarray::arr0(fps)).map_err(e)?;
        }
        fn names<const W: usize>(frames: &[String]) -> Array1<NpyName<W>> {
            frames.iter().cloned().map(NpyName::<W>).collect()
        }
        // check() has refused names longer than the widest.
        let longest = self.frames.iter().map(|n| n.chars().count()).max();
        match longest.unwrap_or(0) {
            n if n <= NAME_CHARS => npz.add_array("frames", &names::<NAME_CHARS>(&self.frames)),
            n if n <= NAME_CHARS_LONG => {
                npz.add_array("frames", &names::<NAME_CHARS_LONG>(&self.frames))
            }
            _ => npz.add_array("frames", &names::<NAME_CHARS_MAX>(&self.frames)),
        }
        .map_err(e)?;
        npz.finish().map_err(e)?;
        std::fs::rename(&tmp, path).map_err(|x| err(x.to_string()))
    }

    /// Every float array the file holds, by its name in the file, in the order written (the
    /// scalar `fps` apart).
    pub fn arrays(&self) -> Vec<(&'static str, ArrayViewD<'_, f32>)> {
        fn d<D: ndarray::Dimension>(a: &Option<Array<f32, D>>) -> Option<ArrayViewD<'_, f32>> {
            a.as_ref().map(|a| a.view().into_dyn())
        }
        [
            ("body", Some(self.body.view().into_dyn())),
            (
                "body_uncertainty",
                Some(self.body_uncertainty.view().into_dyn()),
            ),
            ("body_uv", d(&self.body_uv)),
            ("left_hand", d(&self.left_hand)),
            ("right_hand", d(&self.right_hand)),
            ("body_input", d(&self.body_input)),
            ("left_hand_uv", d(&self.left_hand_uv)),
            ("right_hand_uv", d(&self.right_hand_uv)),
            ("body_hm", d(&self.body_hm)),
            ("left_hand_uncertainty", d(&self.left_hand_uncertainty)),
            ("right_hand_uncertainty", d(&self.right_hand_uncertainty)),
            ("left_hand_in_view", d(&self.left_hand_in_view)),
            ("right_hand_in_view", d(&self.right_hand_in_view)),
            ("frame_valid", d(&self.frame_valid)),
        ]
        .into_iter()
        .filter_map(|(n, a)| a.map(|a| (n, a)))
        .collect()
    }

    /// The pose file as one JSON object: the same names and nesting as the npz (`body` is
    /// F lists of 15 `[x, y, z]`, `frames` F strings); NaN (`body_uv` of the MLP head) is null.
    pub fn to_json(&self) -> serde_json::Value {
        fn nested(a: ArrayViewD<'_, f32>) -> serde_json::Value {
            if a.ndim() == 0 {
                let v = a.first().copied().unwrap_or(f32::NAN);
                return serde_json::Number::from_f64(v as f64)
                    .map_or(serde_json::Value::Null, serde_json::Value::Number);
            }
            serde_json::Value::Array(a.outer_iter().map(nested).collect())
        }
        let mut m = serde_json::Map::new();
        m.insert("frames".into(), serde_json::json!(self.frames));
        for (name, a) in self.arrays() {
            m.insert(name.into(), nested(a));
        }
        if let Some(fps) = self.fps {
            m.insert("fps".into(), serde_json::json!(fps));
        }
        serde_json::Value::Object(m)
    }

    /// Frames `r` of these poses (every array cut alike).
    pub fn slice(&self, r: std::ops::Range<usize>) -> Poses {
        fn cut<D: ndarray::RemoveAxis>(
            a: &Array<f32, D>,
            r: &std::ops::Range<usize>,
        ) -> Array<f32, D> {
            a.slice_axis(ndarray::Axis(0), ndarray::Slice::from(r.clone()))
                .to_owned()
        }
        fn opt<D: ndarray::RemoveAxis>(
            a: &Option<Array<f32, D>>,
            r: &std::ops::Range<usize>,
        ) -> Option<Array<f32, D>> {
            a.as_ref().map(|a| cut(a, r))
        }
        Poses {
            body: cut(&self.body, &r),
            body_uncertainty: cut(&self.body_uncertainty, &r),
            frames: self.frames[r.clone()].to_vec(),
            body_uv: opt(&self.body_uv, &r),
            body_hm: opt(&self.body_hm, &r),
            left_hand: opt(&self.left_hand, &r),
            right_hand: opt(&self.right_hand, &r),
            left_hand_uncertainty: opt(&self.left_hand_uncertainty, &r),
            right_hand_uncertainty: opt(&self.right_hand_uncertainty, &r),
            left_hand_in_view: opt(&self.left_hand_in_view, &r),
            right_hand_in_view: opt(&self.right_hand_in_view, &r),
            left_hand_uv: opt(&self.left_hand_uv, &r),
            right_hand_uv: opt(&self.right_hand_uv, &r),
            body_input: opt(&self.body_input, &r),
            fps: self.fps,
            frame_valid: opt(&self.frame_valid, &r),
        }
    }

    /// The frames of `parts` one after another (e.g. the batches of an interrupted run). An
    /// optional array must be in every part or in none, and the parts share one frame rate.
    pub fn concat(parts: &[Poses]) -> Result<Poses, String> {
        fn join<A: Clone, D: ndarray::RemoveAxis>(
            name: &str,
            arrays: Vec<Option<&Array<A, D>>>,
        ) -> Result<Option<Array<A, D>>, String> {
            if arrays.iter().all(|a| a.is_none()) {
                return Ok(None);
            }
            let views: Vec<_> = arrays
                .iter()
                .map(|a| a.map(|a| a.view()))
                .collect::<Option<_>>()
                .ok_or_else(|| format!("`{name}` is in some parts only"))?;
            ndarray::concatenate(ndarray::Axis(0), &views)
                .map(Some)
                .map_err(|e| format!("`{name}`: {e}"))
        }
        let all3 = |name: &str, get: fn(&Poses) -> Option<&Array3<f32>>| {
            join(name, parts.iter().map(get).collect())
        };
        let all2 = |name: &str, get: fn(&Poses) -> Option<&Array2<f32>>| {
            join(name, parts.iter().map(get).collect())
        };
        let all1 = |name: &str, get: fn(&Poses) -> Option<&Array1<f32>>| {
            join(name, parts.iter().map(get).collect())
        };
        let p = Poses {
            body: all3("body", |p| Some(&p.body))?.ok_or("no parts")?,
            body_uncertainty: all2("body_uncertainty", |p| Some(&p.body_uncertainty))?
                .ok_or("no parts")?,
            frames: parts
                .iter()
                .flat_map(|p| p.frames.iter().cloned())
                .collect(),
            body_uv: all3("body_uv", |p| p.body_uv.as_ref())?,
            body_hm: all2("body_hm", |p| p.body_hm.as_ref())?,
            left_hand: all3("left_hand", |p| p.left_hand.as_ref())?,
            right_hand: all3("right_hand", |p| p.right_hand.as_ref())?,
            left_hand_uncertainty: all2("left_hand_uncertainty", |p| {
                p.left_hand_uncertainty.as_ref()
            })?,
            right_hand_uncertainty: all2("right_hand_uncertainty", |p| {
                p.right_hand_uncertainty.as_ref()
            })?,
            left_hand_in_view: all1("left_hand_in_view", |p| p.left_hand_in_view.as_ref())?,
            right_hand_in_view: all1("right_hand_in_view", |p| p.right_hand_in_view.as_ref())?,
            left_hand_uv: all3("left_hand_uv", |p| p.left_hand_uv.as_ref())?,
            right_hand_uv: all3("right_hand_uv", |p| p.right_hand_uv.as_ref())?,
            body_input: all3("body_input", |p| p.body_input.as_ref())?,
            fps: parts.first().and_then(|p| p.fps),
            frame_valid: all1("frame_valid", |p| p.frame_valid.as_ref())?,
        };
        if parts.iter().any(|q| q.fps != p.fps) {
            return Err("the parts have different frame rates (`fps`)".into());
        }
        p.check()?;
        Ok(p)
    }

    /// Reads a pose file; every array is checked for its shape and for non-finite joints.
    pub fn read(path: &Path) -> Result<Self, PoseFileError> {
        let err = |m: String| PoseFileError {
            path: path.to_path_buf(),
            message: m,
        };
        // Headers are checked against the bytes there before anything is allocated.
        let npz = egomocap_npy::Npz::open(path).map_err(|e| err(e.message))?;
        let has = |n: &str| npz.has(n);
        let get = |n: &str, want: &'static str| {
            let n = n.to_string();
            move |e: egomocap_npy::NpyError| err(format!("`{n}`: {} (want {want})", e.message))
        };
        // NaN means "none" in these (the MLP head's pixels and HM value); elsewhere it is an
        // error naming the array and the index.
        let finite = |n: &str| {
            if matches!(n, "body_uv" | "body_hm" | "left_hand_uv" | "right_hand_uv") {
                Finite::Allowed
            } else {
                Finite::Required
            }
        };
        let a3 = |n: &str| -> Result<Option<Array3<f32>>, PoseFileError> {
            if !has(n) {
                return Ok(None);
            }
            npz.array_f32::<Ix3>(n, finite(n))
                .map(Some)
                .map_err(get(n, "floats of 3 dimensions"))
        };
        let body = a3("body")?.ok_or_else(|| err("no `body` array".into()))?;
        let body_uv = a3("body_uv")?;
        let left_hand = a3("left_hand")?;
        let right_hand = a3("right_hand")?;
        let body_input = a3("body_input")?;
        let left_hand_uv = a3("left_hand_uv")?;
        let right_hand_uv = a3("right_hand_uv")?;
        let a2 = |n: &str| -> Result<Option<Array2<f32>>, PoseFileError> {
            if !has(n) {
                return Ok(None);
            }
            npz.array_f32::<Ix2>(n, finite(n))
                .map(Some)
                .map_err(get(n, "floats of 2 dimensions"))
        };
        let f = body.shape()[0];
        let body_uncertainty = a2("body_uncertainty")?.unwrap_or_else(|| Array2::zeros((f, 15)));
        let body_hm = a2("body_hm")?;
        let left_hand_uncertainty = a2("left_hand_uncertainty")?;
        let right_hand_uncertainty = a2("right_hand_uncertainty")?;
        let a1 = |n: &str| -> Result<Option<Array1<f32>>, PoseFileError> {
            if !has(n) {
                return Ok(None);
            }
            npz.array_f32::<Ix1>(n, finite(n))
                .map(Some)
                .map_err(get(n, "floats of 1 dimension"))
        };
        let left_hand_in_view = a1("left_hand_in_view")?;
        let right_hand_in_view = a1("right_hand_in_view")?;
        let frame_valid = a1("frame_valid")?;
        let fps = if has("fps") {
            let a: Array0<f32> = npz
                .array_f32::<Ix0>("fps", Finite::Required)
                .map_err(get("fps", "a float scalar"))?;
            Some(a.into_scalar())
        } else {
            None
        };
        let frames = if has("frames") {
            npz.array::<NpyName, Ix1>("frames")
                .map_err(get("frames", "NumPy unicode strings"))?
                .into_iter()
                .map(|n| n.0)
                .collect()
        } else {
            (0..f).map(|i| format!("{i:06}")).collect()
        };
        let p = Poses {
            body,
            body_uncertainty,
            frames,
            body_uv,
            body_hm,
            left_hand,
            right_hand,
            left_hand_uncertainty,
            right_hand_uncertainty,
            left_hand_in_view,
            right_hand_in_view,
            left_hand_uv,
            right_hand_uv,
            body_input,
            fps,
            frame_valid,
        };
        p.check().map_err(err)?;
        Ok(p)
    }

    /// Shapes agree, joints are finite, uncertainties lie in [0, 1].
    fn check(&self) -> Result<(), String> {
        let f = self.frames();
        let want3 = |name: &str, a: &Array3<f32>, j: usize, c: usize| -> Result<(), String> {
            if a.shape() != [f, j, c] {
                return Err(format!(
                    "`{name}` has shape {:?}, want ({f}, {j}, {c})",
                    a.shape()
                ));
            }
            if c == 3 {
                if let Some(((i, k, _), v)) = a.indexed_iter().find(|(_, v)| !v.is_finite()) {
                    return Err(format!("`{name}` is {v} at frame {i}, joint {k}"));
                }
            }
            Ok(())
        };
        let want2 = |name: &str, a: &Array2<f32>, j: usize, unit: bool| -> Result<(), String> {
            if a.shape() != [f, j] {
                return Err(format!(
                    "`{name}` has shape {:?}, want ({f}, {j})",
                    a.shape()
                ));
            }
            if unit {
                if let Some(((i, k), v)) = a.indexed_iter().find(|(_, v)| !(0.0..=1.0).contains(*v))
                {
                    return Err(format!(
                        "`{name}` is {v} at frame {i}, joint {k}; uncertainties lie in [0, 1]"
                    ));
                }
            }
            Ok(())
        };
        want3("body", &self.body, 15, 3)?;
        want2("body_uncertainty", &self.body_uncertainty, 15, true)?;
        if let Some(fps) = self.fps.filter(|f| !(f.is_finite() && *f > 0.0)) {
            return Err(format!("`fps` is {fps}; a frame rate is positive"));
        }
        if self.frames.len() != f {
            return Err(format!("{} frame names for {f} poses", self.frames.len()));
        }
        if let Some((i, n)) = self
            .frames
            .iter()
            .enumerate()
            .find(|(_, n)| n.chars().count() > NAME_CHARS_MAX)
        {
            return Err(format!(
                "frame {i}'s name is {} characters long; a pose file holds names of up to {NAME_CHARS_MAX}",
                n.chars().count()
            ));
        }
        if let Some(a) = &self.body_uv {
            want3("body_uv", a, 15, 2)?;
        }
        if let Some(a) = &self.body_input {
            want3("body_input", a, 15, 3)?;
        }
        if let Some(a) = &self.body_hm {
            want2("body_hm", a, 15, false)?;
        }
        for (name, h, u) in [
            ("left_hand", &self.left_hand, &self.left_hand_uncertainty),
            ("right_hand", &self.right_hand, &self.right_hand_uncertainty),
        ] {
            match (h, u) {
                (Some(h), u) => {
                    want3(name, h, 21, 3)?;
                    if let Some(u) = u {
                        want2(&format!("{name}_uncertainty"), u, 21, true)?;
                    }
                }
                (None, Some(_)) => return Err(format!("`{name}_uncertainty` without `{name}`")),
                (None, None) => {}
            }
        }
        for (name, a) in [
            ("left_hand_uv", &self.left_hand_uv),
            ("right_hand_uv", &self.right_hand_uv),
        ] {
            if let Some(a) = a {
                want3(name, a, 21, 2)?;
            }
        }
        if let Some(v) = &self.frame_valid {
            if v.len() != f {
                return Err(format!(
                    "`frame_valid` has {} values for {f} frames",
                    v.len()
                ));
            }
            if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| **x != 0.0 && **x != 1.0) {
                return Err(format!(
                    "`frame_valid` is {x} at frame {i}; it is 1 (read) or 0 (unreadable)"
                ));
            }
        }
        for (name, a) in [
            ("left_hand_in_view", &self.left_hand_in_view),
            ("right_hand_in_view", &self.right_hand_in_view),
        ] {
            if let Some(a) = a {
                if a.len() != f {
                    return Err(format!("`{name}` has {} values for {f} frames", a.len()));
                }
                if let Some((i, v)) = a
                    .iter()
                    .enumerate()
                    .find(|(_, v)| !(0.0..=1.0).contains(*v))
                {
                    return Err(format!(
                        "`{name}` is {v} at frame {i}; it is a probability in [0, 1]"
                    ));
                }
            }
        }
        Ok(())
    }

    /// Consecutive runs of frames from one sequence: frames whose names share the folder part
    /// (`seq_00003/images/000012.jpg` → `seq_00003/images`). Frames without a folder form one
    /// sequence.
    pub fn sequences(&self) -> Vec<std::ops::Range<usize>> {
        let folder = |s: &str| s.rsplit_once('/').map(|(a, _)| a.to_string());
        let mut out = Vec::new();
        let mut start = 0;
        for i in 1..=self.frames.len() {
            if i == self.frames.len() || folder(&self.frames[i]) != folder(&self.frames[start]) {
                out.push(start..i);
                start = i;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Poses {
        let f = 3;
        let mut p = Poses::body_only(
            Array3::from_shape_fn((f, 15, 3), |(i, j, c)| (i * 100 + j * 3 + c) as f32 * 0.01),
            Array2::from_elem((f, 15), 0.25),
            vec![
                "seq_00000/images/000000.jpg".into(),
                "seq_00000/images/000001.jpg".into(),
                "seq_00001/images/000000.jpg".into(),
            ],
        );
        p.left_hand = Some(Array3::from_elem((f, 21, 3), 0.5));
        p.left_hand_uncertainty = Some(Array2::from_elem((f, 21), 1.0));
        p.left_hand_in_view = Some(Array1::from_elem(f, 0.75));
        p.left_hand_uv = Some(Array3::from_elem((f, 21, 2), 300.0));
        p
    }

    #[test]
    fn round_trips_and_finds_sequences() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.npz");
        let p = sample();
        p.write(&path).unwrap();
        assert!(!dir.path().join("p.npz.tmp").exists());
        let q = Poses::read(&path).unwrap();
        assert_eq!(p, q);
        assert_eq!(q.sequences(), vec![0..2, 2..3]);
        assert_eq!(q.fps, None);
        // The frame rate, a scalar, when known; as NumPy stores one (shape ()).
        let p = Poses {
            fps: Some(59.94),
            ..sample()
        };
        p.write(&path).unwrap();
        assert_eq!(Poses::read(&path).unwrap().fps, Some(59.94));
        let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&path).unwrap()).unwrap();
        let fps: ndarray::Array0<f32> = npz.by_name("fps.npy").unwrap();
        assert_eq!(fps.into_scalar(), 59.94);
    }

    #[test]
    fn json_mirrors_the_file_names_and_nesting() {
        let mut p = sample();
        p.body_uv = Some(Array3::from_elem((p.frames(), 15, 2), f32::NAN));
        let v = p.to_json();
        let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
        keys.sort_unstable();
        assert_eq!(
            keys,
            [
                "body",
                "body_uncertainty",
                "body_uv",
                "frames",
                "left_hand",
                "left_hand_in_view",
                "left_hand_uncertainty",
                "left_hand_uv"
            ]
        );
        assert_eq!(v["frames"][2], "seq_00001/images/000000.jpg");
        assert_eq!(v["body"].as_array().unwrap().len(), 3);
        assert_eq!(v["body"][1].as_array().unwrap().len(), 15);
        assert_eq!(v["body"][1][4][2], p.body[[1, 4, 2]] as f64);
        assert_eq!(v["body_uncertainty"][2][14], 0.25);
        assert_eq!(v["left_hand_in_view"][1], 0.75);
        assert_eq!(v["left_hand_uv"][0][20][1], 300.0);
        assert!(v["body_uv"][0][0][0].is_null());
        p.fps = Some(60.0);
        assert_eq!(p.to_json()["fps"], 60.0);
    }

    #[test]
    fn parts_concatenate_frame_by_frame_and_must_hold_the_same_arrays() {
        let p = sample();
        let cut = |r: std::ops::Range<usize>| p.slice(r);
        // A slice holds its frames' rows of every array.
        let one = cut(1..2);
        assert_eq!(one.frames, ["seq_00000/images/000001.jpg"]);
        assert_eq!(one.body[[0, 4, 2]], p.body[[1, 4, 2]]);
        assert_eq!(one.left_hand_uv.as_ref().unwrap().shape(), &[1, 21, 2]);
        assert!(one.right_hand.is_none());
        assert_eq!(Poses::concat(&[cut(0..1), cut(1..3)]).unwrap(), p);
        assert_eq!(Poses::concat(&[cut(0..3)]).unwrap(), p);
        let mut bare = cut(1..3);
        bare.left_hand = None;
        let e = Poses::concat(&[cut(0..1), bare]).unwrap_err();
        assert!(e.contains("`left_hand` is in some parts only"), "{e}");
        let mut faster = cut(1..3);
        faster.fps = Some(60.0);
        let e = Poses::concat(&[cut(0..1), faster]).unwrap_err();
        assert!(e.contains("different frame rates"), "{e}");
        assert!(Poses::concat(&[]).is_err());
    }

    #[test]
    fn unreadable_frames_become_flagged_placeholders_of_the_nearest_read_frame() {
        let p = sample(); // frames seq_00000/…000000, …000001, seq_00001/…000000
        let all: Vec<String> = [
            "seq_00000/images/bad_first.jpg",
            p.frames[0].as_str(),
            "seq_00000/images/bad_a.jpg",
            "seq_00000/images/bad_b.jpg",
            p.frames[1].as_str(),
            p.frames[2].as_str(),
        ]
        .map(String::from)
        .to_vec();
        let q = p.with_unreadable(&all).unwrap();
        assert_eq!(q.frames, all);
        let valid = q.frame_valid.clone().unwrap();
        assert_eq!(valid.to_vec(), [0.0, 1.0, 0.0, 0.0, 1.0, 1.0]);
        // Before the first read frame: the one after; elsewhere: the one before.
        let row = |a: &Array3<f32>, i: usize| a.index_axis(ndarray::Axis(0), i).to_owned();
        assert_eq!(row(&q.body, 0), row(&p.body, 0));
        assert_eq!(row(&q.body, 2), row(&p.body, 0));
        assert_eq!(row(&q.body, 3), row(&p.body, 0));
        assert_eq!(row(&q.body, 4), row(&p.body, 1));
        assert!(q.body_uncertainty.row(3).iter().all(|&u| u == 1.0));
        assert_eq!(q.body_uncertainty.row(4), p.body_uncertainty.row(1));
        let lu = q.left_hand_uncertainty.as_ref().unwrap();
        let lv = q.left_hand_in_view.as_ref().unwrap();
        assert!(lu.row(2).iter().all(|&u| u == 1.0));
        assert_eq!((lv[2], lv[4]), (0.0, 0.75));
        assert!(q.is_valid(1) && !q.is_valid(3));
        // Written and read back with the flag; a slice keeps its part of it.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.npz");
        q.write(&path).unwrap();
        let r = Poses::read(&path).unwrap();
        assert_eq!(r, q);
        assert_eq!(r.slice(2..5).frame_valid.unwrap().to_vec(), [0.0, 0.0, 1.0]);
        // Nothing unreadable: no flag. Frames out of order, or none read: errors.
        assert!(p.with_unreadable(&p.frames).unwrap().frame_valid.is_none());
        let swapped = [
            p.frames[1].clone(),
            p.frames[0].clone(),
            p.frames[2].clone(),
        ];
        assert!(p
            .with_unreadable(&swapped)
            .unwrap_err()
            .contains("not among"));
        let none = p.slice(0..0);
        assert!(none
            .with_unreadable(&all)
            .unwrap_err()
            .contains("none of the 6"));
        // A flag that is neither 0 nor 1 is refused.
        let mut bad = q.clone();
        bad.frame_valid.as_mut().unwrap()[1] = 0.5;
        let e = bad.write(&path).unwrap_err().to_string();
        assert!(e.contains("`frame_valid` is 0.5 at frame 1"), "{e}");
    }

    #[test]
    fn long_frame_names_are_kept_whole() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.npz");
        let mut p = sample();
        // 129 characters (one past the narrow width, with a character outside ASCII) and 2,000.
        p.frames[0] = format!("{}/é.png", "d".repeat(123));
        p.frames[2] = format!("{}.png", "x/".repeat(998));
        assert_eq!(p.frames[0].chars().count(), 129);
        p.write(&path).unwrap();
        assert_eq!(Poses::read(&path).unwrap().frames, p.frames);
        p.frames[1] = "n".repeat(NAME_CHARS_MAX + 1);
        let e = p.write(&path).unwrap_err().to_string();
        assert!(e.contains("frame 1's name is 8193 characters long"), "{e}");
    }

    #[test]
    fn bad_files_say_what_is_wrong() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.npz");
        let mut p = sample();
        p.body[[1, 4, 2]] = f32::NAN;
        let e = p.write(&path).unwrap_err().to_string();
        assert!(e.contains("`body` is NaN at frame 1, joint 4"), "{e}");
        let mut p = sample();
        p.body_uncertainty[[2, 3]] = 1.5;
        let e = p.write(&path).unwrap_err().to_string();
        assert!(e.contains("frame 2, joint 3"), "{e}");
        let mut p = sample();
        p.right_hand_in_view = Some(Array1::from_elem(p.frames(), 0.5));
        p.right_hand_in_view.as_mut().unwrap()[2] = -0.1;
        let e = p.write(&path).unwrap_err().to_string();
        assert!(e.contains("`right_hand_in_view` is -0.1 at frame 2"), "{e}");
        let mut p = sample();
        p.left_hand_uv = Some(Array3::zeros((p.frames(), 20, 2)));
        let e = p.write(&path).unwrap_err().to_string();
        assert!(e.contains("`left_hand_uv` has shape"), "{e}");
        let p = Poses {
            fps: Some(0.0),
            ..sample()
        };
        let e = p.write(&path).unwrap_err().to_string();
        assert!(e.contains("`fps` is 0; a frame rate is positive"), "{e}");
        std::fs::write(&path, b"not a zip").unwrap();
        let e = Poses::read(&path).unwrap_err().to_string();
        assert!(e.contains("p.npz") && e.contains("not an npz"), "{e}");
    }

    /// The body of [`sample`] written uncompressed, so that a changed byte lands in an npy
    /// header or its numbers rather than in a deflate stream whose checksum catches it.
    fn uncompressed_sample() -> Vec<u8> {
        let p = sample();
        let mut bytes = Vec::new();
        let mut npz = ndarray_npy::NpzWriter::new(std::io::Cursor::new(&mut bytes));
        npz.add_array("body", &p.body).unwrap();
        npz.add_array("body_uncertainty", &p.body_uncertainty)
            .unwrap();
        npz.add_array("left_hand", p.left_hand.as_ref().unwrap())
            .unwrap();
        npz.finish().unwrap();
        bytes
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]

        /// A damaged file (bytes changed, or cut short) is read or refused with a message,
        /// never a panic: the pose file is what users hand the binary.
        #[test]
        fn a_damaged_file_is_refused_not_a_panic(
            changes in proptest::collection::vec((0.0f64..1.0, proptest::prelude::any::<u8>()), 1..6),
            cut in 0.0f64..1.0,
            truncate in proptest::prelude::any::<bool>(),
            compressed in proptest::prelude::any::<bool>(),
        ) {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("p.npz");
            let mut bytes = if compressed {
                sample().write(&path).unwrap();
                std::fs::read(&path).unwrap()
            } else {
                uncompressed_sample()
            };
            for (at, b) in changes {
                let i = ((bytes.len() - 1) as f64 * at) as usize;
                bytes[i] = b;
            }
            if truncate {
                bytes.truncate((bytes.len() as f64 * cut) as usize);
            }
            std::fs::write(&path, &bytes).unwrap();
            if let Err(e) = Poses::read(&path) {
                proptest::prop_assert!(e.to_string().contains("p.npz"), "{e}");
            }
        }
    }
}
