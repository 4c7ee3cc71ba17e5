//! `egomocap.OcamCamera`: an OCamCalib (Scaramuzza) fisheye calibration (egomocap-geometry's
//! `OcamCalib`, reference-method §1) projecting and unprojecting NumPy arrays of points.
//! Camera frame: x right, y down, z forward (the optical axis), metres; pixels `(u, v)` of the
//! full-resolution calibrated image, integers at pixel centres.

use std::path::PathBuf;

use egomocap_geometry::{load_camera, AnyCamera, FisheyeCamera, OcamCalib, Pixel, Point3};
use ndarray::{ArrayD, IxDyn};
use pyo3::prelude::*;

use crate::arrays::{any_array, index_of, read_only, vectors};
use crate::error;

#[pyclass(module = "egomocap", name = "OcamCamera", frozen)]
pub struct PyCamera {
    pub inner: OcamCalib,
}

impl PyCamera {
    /// `f` on every row of `input` (leading shape `lead`, `k` values a row), giving `out`
    /// values a row; the first error names the row.
    fn map_rows<const K: usize, const OUT: usize>(
        input: &ArrayD<f64>,
        lead: &[usize],
        what: &str,
        f: impl Fn(usize, [f64; K]) -> Result<[f64; OUT], String>,
    ) -> PyResult<ArrayD<f64>> {
        let flat = input
            .as_standard_layout()
            .into_owned()
            .into_shape_with_order((lead.iter().product(), K))
            .map_err(error)?;
        let mut out = Vec::with_capacity(flat.nrows() * OUT);
        for (i, row) in flat.outer_iter().enumerate() {
            let v: [f64; K] = std::array::from_fn(|k| row[k]);
            let r =
                f(i, v).map_err(|e| error(format!("{what} {} {v:?}: {e}", index_of(i, lead))))?;
            out.extend_from_slice(&r);
        }
        let mut shape = lead.to_vec();
        shape.push(OUT);
        ArrayD::from_shape_vec(IxDyn(&shape), out).map_err(error)
    }
}

#[pymethods]
impl PyCamera {
    /// The EgoWholeMocap head-mounted camera (`fisheye.calibration_01_12.json`, 1280×1024),
    /// built in: the one the shipped networks were trained with.
    #[staticmethod]
    fn builtin_01_12() -> Self {
        PyCamera {
            inner: OcamCalib::builtin_01_12(),
        }
    }

    /// Reads a calibration file: the EgoWholeMocap JSON or the OCamCalib toolbox's
    /// `calib_results.txt` (whose affine stretch is applied). A Kannala–Brandt file is refused:
    /// the networks unproject through the OCamCalib model. Errors name the file and the field.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        match load_camera(&path).map_err(error)? {
            AnyCamera::Ocam(c) => Ok(PyCamera { inner: c }),
            AnyCamera::KannalaBrandt(_) => Err(error(format!(
                "{}: a Kannala–Brandt calibration; egomocap's networks unproject through the \
                 OCamCalib model — pass an OCamCalib file",
                path.display()
            ))),
        }
    }

    /// A calibration from the text of an EgoWholeMocap JSON file.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        OcamCalib::from_json_str(text)
            .map(|c| PyCamera { inner: c })
            .map_err(error)
    }

    /// The calibration's name (may be empty).
    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }

    /// `(width, height)` of the calibrated image, pixels.
    #[getter]
    fn image_size(&self) -> (u32, u32) {
        self.inner.image_size()
    }

    /// `(cx, cy)`: where the optical axis meets the image, pixels.
    #[getter]
    fn principal_point(&self) -> (f64, f64) {
        let c = FisheyeCamera::principal_point(&self.inner);
        (c.x, c.y)
    }

    /// Image→ray polynomial, ascending powers of the radius ρ (pixels): the ray of a pixel at
    /// offset (x, y) from the principal point is (x, y, −Σ c2w[i]·ρ^i).
    #[getter]
    fn c2w<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        read_only(py, ndarray::Array1::from(self.inner.c2w().to_vec()))
    }

    /// Ray→image polynomial, ascending powers of θ, the ray's elevation below the image plane
    /// (−π/2 on the optical axis): the image radius ρ(θ) = Σ w2c[i]·θ^i, pixels.
    #[getter]
    fn w2c<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        read_only(py, ndarray::Array1::from(self.inner.w2c().to_vec()))
    }

    /// OCamCalib's affine stretch `(c, d, e)`: `(1, 0, 0)` is none (every EgoWholeMocap JSON).
    #[getter]
    fn stretch(&self) -> (f64, f64, f64) {
        let [c, d, e] = self.inner.stretch();
        (c, d, e)
    }

    /// Radius (pixels from the principal point) inside which the calibration is trusted.
    #[getter]
    fn valid_radius(&self) -> f64 {
        self.inner.valid_radius()
    }

    /// The largest angle from the optical axis inside the calibrated field of view, radians.
    #[getter]
    fn max_angle(&self) -> f64 {
        self.inner.max_angle()
    }

    /// Camera-frame points (…, 3), metres, to pixels (…, 2). Extrapolates beyond the
    /// calibrated field of view (use `sees` to tell); a point at the optical centre or on the
    /// backward axis has no pixel and raises, naming its index.
    fn project<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (p, lead) = vectors(points, "points", 3)?;
        let out = py.detach(|| {
            Self::map_rows::<3, 2>(&p, &lead, "point", |_, [x, y, z]| {
                let px = self
                    .inner
                    .project(Point3::new(x, y, z))
                    .map_err(|e| e.to_string())?;
                Ok([px.x, px.y])
            })
        })?;
        read_only(py, out)
    }

    /// Pixels (…, 2) to unit rays (…, 3) in the camera frame; a ray may point behind the image
    /// plane (z < 0): the lens sees more than 180°.
    fn pixel_to_ray<'py>(
        &self,
        py: Python<'py>,
        pixels: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (p, lead) = vectors(pixels, "pixels", 2)?;
        let out = py.detach(|| {
            Self::map_rows::<2, 3>(&p, &lead, "pixel", |_, [u, v]| {
                let r = self
                    .inner
                    .pixel_to_ray(Pixel::new(u, v))
                    .map_err(|e| e.to_string())?;
                Ok([r.x, r.y, r.z])
            })
        })?;
        read_only(py, out)
    }

    /// Pixels (…, 2) and their distances to the optical centre (…) — metres along the ray, not
    /// the z coordinate; one number for all — to camera-frame points (…, 3).
    fn unproject<'py>(
        &self,
        py: Python<'py>,
        pixels: &Bound<'py, PyAny>,
        distance: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (p, lead) = vectors(pixels, "pixels", 2)?;
        let d = any_array::<f64>(distance, "distance")?;
        let d = if d.ndim() == 0 {
            ArrayD::from_elem(IxDyn(&lead), d.iter().copied().next().unwrap_or(f64::NAN))
        } else if d.shape() == lead.as_slice() {
            d
        } else {
            return Err(error(format!(
                "`distance` has shape {:?}; want one number or the pixels' leading shape {lead:?}",
                d.shape()
            )));
        };
        let d: Vec<f64> = d.as_standard_layout().iter().copied().collect();
        let out = py.detach(|| {
            Self::map_rows::<2, 3>(&p, &lead, "pixel", |i, [u, v]| {
                let q = self
                    .inner
                    .unproject(Pixel::new(u, v), d[i])
                    .map_err(|e| e.to_string())?;
                Ok([q.x, q.y, q.z])
            })
        })?;
        read_only(py, out)
    }

    /// Whether each point's direction (…, 3) lies inside the calibrated field of view (…).
    fn sees<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (p, lead) = vectors(points, "points", 3)?;
        let seen = Self::map_rows::<3, 1>(&p, &lead, "point", |_, [x, y, z]| {
            Ok([f64::from(u8::from(
                self.inner.sees_direction(Point3::new(x, y, z)),
            ))])
        })?;
        let flags = seen
            .into_shape_with_order(IxDyn(&lead))
            .map_err(error)?
            .mapv(|v| v > 0.5);
        read_only(py, flags)
    }

    fn __repr__(&self) -> String {
        let (w, h) = self.inner.image_size();
        let c = FisheyeCamera::principal_point(&self.inner);
        format!(
            "OcamCamera({:?}, {w}×{h}, principal point ({:.3}, {:.3}), {:.1}° field of view)",
            self.inner.name(),
            c.x,
            c.y,
            2.0 * self.inner.max_angle().to_degrees()
        )
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }
}

/// A `camera` argument: an `OcamCamera`, or the path of a calibration file (read as
/// [`PyCamera::load`] reads it).
pub fn camera_arg(value: &Bound<'_, PyAny>) -> PyResult<OcamCalib> {
    if let Ok(c) = value.cast::<PyCamera>() {
        return Ok(c.get().inner.clone());
    }
    let path: PathBuf = value.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(
            "`camera` must be an OcamCamera or the path of a calibration file",
        )
    })?;
    PyCamera::load(path).map(|c| c.inner)
}
