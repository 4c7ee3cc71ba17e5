//! `egomocap.Poses`: the pose file (`poses.npz`, docs/pose-file.md) as a Python object whose
//! attributes are the file's arrays under the file's names. A `Poses` is always valid: every
//! assignment is checked with the pose file's own checks (shapes, frame counts, finite joints,
//! uncertainties in [0, 1]) before it is kept, so a bad one raises with the array and index.

use std::path::PathBuf;

use egomocap_nets::posefile::Poses;
use ndarray::{Array, Array2, Dimension};
use pyo3::exceptions::PyAttributeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::arrays::{f32_array, read_only};
use crate::error;

/// The names of the pose file's arrays, in the order `to_dict` and `repr` list them.
pub const FIELDS: [&str; 16] = [
    "body",
    "body_uncertainty",
    "frames",
    "body_uv",
    "body_hm",
    "left_hand",
    "right_hand",
    "left_hand_uncertainty",
    "right_hand_uncertainty",
    "left_hand_in_view",
    "right_hand_in_view",
    "left_hand_uv",
    "right_hand_uv",
    "body_input",
    "fps",
    "frame_valid",
];

#[pyclass(module = "egomocap", name = "Poses")]
pub struct PyPoses {
    pub inner: Poses,
}

impl PyPoses {
    /// `p` after the pose file's checks.
    pub fn checked(p: Poses) -> PyResult<Self> {
        // `concat` of one part is the only public entry to the checks `write` runs
        // (`Poses::check`); it returns the same poses.
        let inner = Poses::concat(std::slice::from_ref(&p)).map_err(error)?;
        Ok(PyPoses { inner })
    }
}

/// Frame names `000000`, `000001`, …: what the pose file reader gives a file without `frames`.
pub fn default_names(frames: usize) -> Vec<String> {
    (0..frames).map(|i| format!("{i:06}")).collect()
}

#[pymethods]
impl PyPoses {
    /// Poses from arrays: `body` (F, 15, 3) metres, camera frame; `body_uncertainty` (F, 15)
    /// in [0, 1] (default 0, trust fully); `frames` F names (default `000000`, …); any other
    /// array of the pose file by keyword.
    #[new]
    #[pyo3(signature = (body, body_uncertainty=None, frames=None, **arrays))]
    fn new(
        body: &Bound<'_, PyAny>,
        body_uncertainty: Option<&Bound<'_, PyAny>>,
        frames: Option<Vec<String>>,
        arrays: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let body = f32_array(body, "body", "(F, 15, 3)")?;
        let f = body.shape()[0];
        let unc = match body_uncertainty {
            Some(u) => f32_array(u, "body_uncertainty", "(F, 15)")?,
            None => Array2::zeros((f, 15)),
        };
        let names = frames.unwrap_or_else(|| default_names(f));
        let mut p = Poses::body_only(body, unc, names);
        for (name, value) in arrays.into_iter().flatten() {
            set(&mut p, &name.extract::<String>()?, &value)?;
        }
        Self::checked(p)
    }

    /// Reads a pose file (`.npz`), checking every array; errors name the file, the array and
    /// the index.
    #[staticmethod]
    fn read(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let p = py.detach(|| Poses::read(&path)).map_err(error)?;
        Ok(PyPoses { inner: p })
    }

    /// Writes the pose file atomically (a temporary file renamed into place), float32 arrays.
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.inner.write(&path)).map_err(error)
    }

    /// Every array the poses hold, by name (as `dict(np.load("poses.npz"))` gives them,
    /// `frames` as a list of str and `fps` as a float).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for name in FIELDS {
            let value = get(py, &self.inner, name)?;
            if !value.is_none() {
                d.set_item(name, value)?;
            }
        }
        Ok(d)
    }

    /// Consecutive runs of frames of one sequence (names sharing their folder part), as
    /// `(start, stop)` frame ranges: what `egomocap refine` refines one at a time.
    fn sequences(&self) -> Vec<(usize, usize)> {
        self.inner
            .sequences()
            .into_iter()
            .map(|r| (r.start, r.end))
            .collect()
    }

    fn __len__(&self) -> usize {
        self.inner.frames()
    }

    fn __getattr__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        if !FIELDS.contains(&name) {
            return Err(PyAttributeError::new_err(format!(
                "Poses has no attribute `{name}`; the pose file's arrays are {}",
                FIELDS.join(", ")
            )));
        }
        get(py, &self.inner, name)
    }

    /// Sets one array (None removes an optional one), checked with the rest before it is kept.
    fn __setattr__(&mut self, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut p = self.inner.clone();
        set(&mut p, name, value)?;
        *self = Self::checked(p)?;
        Ok(())
    }

    /// Removes an optional array (`del poses.left_hand`).
    fn __delattr__(&mut self, py: Python<'_>, name: &str) -> PyResult<()> {
        self.__setattr__(name, &py.None().into_bound(py))
    }

    fn __dir__(&self) -> Vec<&'static str> {
        let mut names = FIELDS.to_vec();
        names.extend(["read", "write", "to_dict", "sequences"]);
        names
    }

    fn __repr__(&self) -> String {
        let held: Vec<&str> = FIELDS
            .into_iter()
            .filter(|n| match *n {
                "frames" => false,
                "fps" => self.inner.fps.is_some(),
                n => self.inner.arrays().iter().any(|(a, _)| *a == n),
            })
            .collect();
        let fps = self
            .inner
            .fps
            .map_or(String::new(), |f| format!(", {f} frames/s"));
        format!(
            "Poses({} frames: {}{fps})",
            self.inner.frames(),
            held.join(", ")
        )
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }

    /// Pickling: the arrays by keyword.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let d = slf.borrow().to_dict(py)?;
        let rebuild = py.import("egomocap")?.getattr("_poses_from_dict")?;
        PyTuple::new(py, [rebuild, PyTuple::new(py, [d])?.into_any()])
    }
}

/// The array (or list, float, None) `name` of `p`.
fn get<'py>(py: Python<'py>, p: &Poses, name: &str) -> PyResult<Bound<'py, PyAny>> {
    fn opt<'py, D: Dimension>(
        py: Python<'py>,
        a: &Option<Array<f32, D>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        match a {
            Some(a) => read_only(py, a.clone()),
            None => Ok(py.None().into_bound(py)),
        }
    }
    match name {
        "body" => read_only(py, p.body.clone()),
        "body_uncertainty" => read_only(py, p.body_uncertainty.clone()),
        "frames" => Ok(p.frames.clone().into_pyobject(py)?.into_any()),
        "fps" => Ok(p.fps.into_pyobject(py)?.into_any()),
        "body_uv" => opt(py, &p.body_uv),
        "body_hm" => opt(py, &p.body_hm),
        "left_hand" => opt(py, &p.left_hand),
        "right_hand" => opt(py, &p.right_hand),
        "left_hand_uncertainty" => opt(py, &p.left_hand_uncertainty),
        "right_hand_uncertainty" => opt(py, &p.right_hand_uncertainty),
        "left_hand_in_view" => opt(py, &p.left_hand_in_view),
        "right_hand_in_view" => opt(py, &p.right_hand_in_view),
        "left_hand_uv" => opt(py, &p.left_hand_uv),
        "right_hand_uv" => opt(py, &p.right_hand_uv),
        "body_input" => opt(py, &p.body_input),
        "frame_valid" => opt(py, &p.frame_valid),
        _ => Err(PyAttributeError::new_err(format!(
            "Poses has no attribute `{name}`"
        ))),
    }
}

/// Sets `name` of `p` to `value` (None: removes an optional array), unchecked.
fn set(p: &mut Poses, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
    fn opt<D: Dimension>(
        value: &Bound<'_, PyAny>,
        name: &str,
        want: &str,
    ) -> PyResult<Option<Array<f32, D>>> {
        if value.is_none() {
            return Ok(None);
        }
        f32_array(value, name, want).map(Some)
    }
    let required = |what: &str| error(format!("`{what}` is required; it cannot be None"));
    match name {
        "body" if value.is_none() => return Err(required(name)),
        "body" => p.body = f32_array(value, name, "(F, 15, 3)")?,
        "body_uncertainty" if value.is_none() => return Err(required(name)),
        "body_uncertainty" => p.body_uncertainty = f32_array(value, name, "(F, 15)")?,
        "frames" if value.is_none() => return Err(required(name)),
        "frames" => {
            p.frames = value
                .extract()
                .map_err(|_| error("`frames` must be a list of str, one per frame"))?
        }
        "fps" => {
            p.fps = value
                .extract::<Option<f32>>()
                .map_err(|_| error("`fps` must be a number of frames per second, or None"))?
        }
        "body_uv" => p.body_uv = opt(value, name, "(F, 15, 2)")?,
        "body_hm" => p.body_hm = opt(value, name, "(F, 15)")?,
        "left_hand" => p.left_hand = opt(value, name, "(F, 21, 3)")?,
        "right_hand" => p.right_hand = opt(value, name, "(F, 21, 3)")?,
        "left_hand_uncertainty" => p.left_hand_uncertainty = opt(value, name, "(F, 21)")?,
        "right_hand_uncertainty" => p.right_hand_uncertainty = opt(value, name, "(F, 21)")?,
        "left_hand_in_view" => p.left_hand_in_view = opt(value, name, "(F,)")?,
        "right_hand_in_view" => p.right_hand_in_view = opt(value, name, "(F,)")?,
        "left_hand_uv" => p.left_hand_uv = opt(value, name, "(F, 21, 2)")?,
        "right_hand_uv" => p.right_hand_uv = opt(value, name, "(F, 21, 2)")?,
        "body_input" => p.body_input = opt(value, name, "(F, 15, 3)")?,
        "frame_valid" => p.frame_valid = opt(value, name, "(F,)")?,
        _ => {
            return Err(PyAttributeError::new_err(format!(
                "Poses has no attribute `{name}`; the pose file's arrays are {}",
                FIELDS.join(", ")
            )))
        }
    }
    Ok(())
}
