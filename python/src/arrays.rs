//! NumPy ↔ ndarray conversions shared by the bindings: float arrays read from any array-like
//! (lists, float64, float16, ints) with errors that name the argument and the shape wanted,
//! read-only arrays handed back, and RGB images from uint8 arrays.

use ndarray::{Array, ArrayD, Dimension};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn, PyReadonlyArrayDyn, PyUntypedArray};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

use crate::error;

/// `value` (any array-like) as a float32 array with `D`'s number of dimensions; the error names
/// `what` and the shape wanted (`want`, e.g. "(F, 15, 3)"). NumPy does the conversion, so a
/// float64 beyond float32's range becomes an infinity, which the pose file's checks refuse.
pub fn f32_array<D: Dimension>(
    value: &Bound<'_, PyAny>,
    what: &str,
    want: &str,
) -> PyResult<Array<f32, D>> {
    let a = any_array::<f32>(value, what)?;
    let shape = a.shape().to_vec();
    a.into_dimensionality::<D>()
        .map_err(|_| error(format!("`{what}` has shape {shape:?}, want {want}")))
}

/// `value` (any array-like) as an array of `T` of any shape.
pub fn any_array<'py, T>(value: &Bound<'py, PyAny>, what: &str) -> PyResult<ArrayD<T>>
where
    T: numpy::Element + Clone + 'py,
    Vec<T>: for<'a> FromPyObject<'a, 'py>,
{
    let a: PyArrayLikeDyn<'_, T, AllowTypeChange> = value.extract().map_err(|e: PyErr| {
        PyTypeError::new_err(format!("`{what}` is not an array of numbers: {e}"))
    })?;
    Ok(a.as_array().to_owned())
}

/// Points or pixels: an array whose last axis has `last` values, of any leading shape
/// (`(3,)`, `(N, 3)`, `(F, J, 3)`, …). Returns the array and its leading shape.
pub fn vectors(
    value: &Bound<'_, PyAny>,
    what: &str,
    last: usize,
) -> PyResult<(ArrayD<f64>, Vec<usize>)> {
    let a = any_array::<f64>(value, what)?;
    match a.shape().split_last() {
        Some((&n, lead)) if n == last => {
            let lead = lead.to_vec();
            Ok((a, lead))
        }
        _ => Err(error(format!(
            "`{what}` has shape {:?}; its last axis must hold {last} values",
            a.shape()
        ))),
    }
}

/// Row `i` (in C order) of an array of leading shape `lead`, as NumPy writes an index
/// (`[1, 4]`): errors name the element the way the caller would look it up.
pub fn index_of(mut i: usize, lead: &[usize]) -> String {
    let mut index = vec![0; lead.len()];
    for (k, &n) in lead.iter().enumerate().rev() {
        index[k] = i % n.max(1);
        i /= n.max(1);
    }
    format!("{index:?}")
}

/// `a` as a NumPy array that cannot be written to: the getters hand out copies, and a
/// read-only copy makes `poses.body[0] = …` fail loudly instead of changing nothing.
pub fn read_only<'py, T: numpy::Element, D: Dimension>(
    py: Python<'py>,
    a: Array<T, D>,
) -> PyResult<Bound<'py, PyAny>> {
    let array = a.into_pyarray(py).into_any();
    array.getattr("flags")?.setattr("writeable", false)?;
    Ok(array)
}

/// RGB images from one (H, W, 3) uint8 array, an (N, H, W, 3) one, or a list of (H, W, 3) ones.
pub fn rgb_images(images: &Bound<'_, PyAny>) -> PyResult<Vec<image::RgbImage>> {
    if images.cast::<PyUntypedArray>().is_ok() {
        let a = uint8(images, "images")?;
        let a = a.as_array();
        return match a.ndim() {
            3 => Ok(vec![rgb(a.view(), "images")?]),
            4 => a
                .outer_iter()
                .enumerate()
                .map(|(i, frame)| rgb(frame, &format!("images[{i}]")))
                .collect(),
            _ => Err(error(format!(
                "`images` has shape {:?}; want one (H, W, 3) image or (N, H, W, 3) images",
                a.shape()
            ))),
        };
    }
    let list = images.try_iter().map_err(|_| {
        PyTypeError::new_err(
            "`images` must be a uint8 array (H, W, 3) or (N, H, W, 3), or a list of (H, W, 3) arrays",
        )
    })?;
    list.enumerate()
        .map(|(i, item)| {
            let what = format!("images[{i}]");
            let a = uint8(&item?, &what)?;
            rgb(a.as_array(), &what)
        })
        .collect()
}

/// `value` as a uint8 array; anything else is a TypeError that says what to do.
fn uint8<'py>(value: &Bound<'py, PyAny>, what: &str) -> PyResult<PyReadonlyArrayDyn<'py, u8>> {
    value.extract().map_err(|_| {
        let dtype = value
            .getattr("dtype")
            .map_or_else(|_| value.get_type().to_string(), |d| d.to_string());
        PyTypeError::new_err(format!(
            "`{what}` must be a uint8 RGB array, got {dtype} (for floats in [0, 1]: \
             (img * 255).round().astype(np.uint8))"
        ))
    })
}

/// One (H, W, 3) array as an image.
fn rgb(a: ndarray::ArrayViewD<'_, u8>, what: &str) -> PyResult<image::RgbImage> {
    let &[h, w, c] = a.shape() else {
        return Err(error(format!(
            "`{what}` has shape {:?}; an image is (H, W, 3)",
            a.shape()
        )));
    };
    if c != 3 {
        return Err(error(format!(
            "`{what}` has {c} channels; an image is RGB (H, W, 3){}",
            if c == 4 {
                " — drop the alpha: img[..., :3]"
            } else {
                ""
            }
        )));
    }
    let too_big = |n: usize| u32::try_from(n).map_err(|_| error(format!("`{what}` is too large")));
    // `iter` walks the logical (C) order whatever the strides, which is the image's row order.
    image::RgbImage::from_raw(too_big(w)?, too_big(h)?, a.iter().copied().collect())
        .ok_or_else(|| error(format!("`{what}`: {w}×{h} pixels do not fit its data")))
}
