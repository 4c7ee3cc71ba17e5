//! The metrics, computed by the crates that define them: `metrics` is egomocap-skeleton's
//! `SequenceMetrics` (MPJPE, PA-MPJPE, BA-MPJPE per frame and joint, reference-method §6) on
//! any two arrays of poses; `score` and `score_dataset` are egomocap-pipeline's `score` (what
//! `egomocap eval poses` prints) on a `Poses` against labels. Millimetres throughout.

use std::path::PathBuf;

use egomocap_nets::hands::HAND_JOINTS;
use egomocap_nets::posefile::Poses;
use egomocap_pipeline::score::{labelled_frames, score as score_poses, LabelledFrame};
use egomocap_skeleton::metrics::{SequenceMetrics, SkeletonKind};
use egomocap_skeleton::Joint;
use egomocap_synth::reader::Dataset;
use ndarray::{Array1, Array2, Array3, ArrayD, Axis};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{any_array, f32_array, read_only};
use crate::error;
use crate::poses::PyPoses;

const BODY: usize = 15;

/// Frames of joints `(F, J, 3)` — or one frame `(J, 3)` — as egomocap-skeleton's poses.
fn frames_of(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Vec<Joint>>> {
    let a = any_array::<f64>(value, what)?;
    let a = match a.ndim() {
        2 => a.insert_axis(Axis(0)),
        _ => a,
    };
    let &[_, _, 3] = a.shape() else {
        return Err(error(format!(
            "`{what}` has shape {:?}; want (F, J, 3) or (J, 3) joints",
            a.shape()
        )));
    };
    Ok(a.outer_iter()
        .map(|f| {
            f.outer_iter()
                .map(|j| Joint::new(j[0], j[1], j[2]))
                .collect()
        })
        .collect())
}

/// MPJPE, PA-MPJPE (Procrustes with scale, per frame) and, for bodies, BA-MPJPE (standard bone
/// lengths, then PA) of `pred` against `truth`, both `(F, J, 3)` (or `(J, 3)`) in metres; for
/// hands (`kind="hand"`, 21 joints) MPJPE is after subtracting each wrist (joint 0), the
/// reference's hand MPJPE. Returns millimetres: the means and the per-joint means over frames.
#[pyfunction]
#[pyo3(signature = (pred, truth, kind = "body"))]
pub fn metrics<'py>(
    py: Python<'py>,
    pred: &Bound<'py, PyAny>,
    truth: &Bound<'py, PyAny>,
    kind: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = match kind {
        "body" => SkeletonKind::Body,
        "hand" => SkeletonKind::Hand,
        _ => return Err(error(format!("kind is \"body\" or \"hand\", not {kind:?}"))),
    };
    let (p, t) = (frames_of(pred, "pred")?, frames_of(truth, "truth")?);
    let m = py
        .detach(|| SequenceMetrics::evaluate(&p, &t, kind))
        .map_err(error)?;
    let mm = |v: &[f64]| Array1::from_iter(v.iter().map(|e| e * 1000.0));
    let d = PyDict::new(py);
    d.set_item("frames", m.frames)?;
    d.set_item("mpjpe_mm", m.mpjpe * 1000.0)?;
    d.set_item("pa_mpjpe_mm", m.pa_mpjpe * 1000.0)?;
    d.set_item("ba_mpjpe_mm", m.ba_mpjpe.map(|v| v * 1000.0))?;
    d.set_item("per_joint_mpjpe_mm", read_only(py, mm(&m.per_joint_mpjpe))?)?;
    d.set_item(
        "per_joint_pa_mpjpe_mm",
        read_only(py, mm(&m.per_joint_pa_mpjpe))?,
    )?;
    let ba = match &m.per_joint_ba_mpjpe {
        Some(v) => read_only(py, mm(v))?,
        None => py.None().into_bound(py),
    };
    d.set_item("per_joint_ba_mpjpe_mm", ba)?;
    Ok(d)
}

/// Per-frame flags `(F, J)` (anything > 0.5 is visible), all visible when absent.
fn flags(
    value: Option<&Bound<'_, PyAny>>,
    what: &str,
    f: usize,
    j: usize,
) -> PyResult<Array2<bool>> {
    match value {
        None => Ok(Array2::from_elem((f, j), true)),
        Some(v) => {
            let a: Array2<f32> = f32_array(v, what, &format!("({f}, {j})"))?;
            if a.dim() != (f, j) {
                return Err(error(format!(
                    "`{what}` has shape {:?}, want ({f}, {j})",
                    a.shape()
                )));
            }
            Ok(a.mapv(|x| x > 0.5))
        }
    }
}

/// Joints `(F, J, 3)` in metres, of exactly `f` frames and `j` joints, finite.
fn joints(value: &Bound<'_, PyAny>, what: &str, f: usize, j: usize) -> PyResult<Array3<f64>> {
    let a = any_array::<f64>(value, what)?;
    if a.shape() != [f, j, 3] {
        return Err(error(format!(
            "`{what}` has shape {:?}, want ({f}, {j}, 3)",
            a.shape()
        )));
    }
    if let Some((i, _)) = a.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(error(format!(
            "`{what}` is not finite at frame {}, joint {}",
            i[0], i[1]
        )));
    }
    a.into_dimensionality().map_err(error)
}

fn joint(a: &Array3<f64>, f: usize, j: usize) -> Joint {
    Joint::new(a[[f, j, 0]], a[[f, j, 1]], a[[f, j, 2]])
}

/// Integers per frame (`sequence`, `frame`), `default(i)` when absent.
fn per_frame(
    value: Option<&Bound<'_, PyAny>>,
    what: &str,
    f: usize,
    default: impl Fn(usize) -> usize,
) -> PyResult<Vec<usize>> {
    let Some(v) = value else {
        return Ok((0..f).map(default).collect());
    };
    let a: ArrayD<i64> = any_array(v, what)?;
    if a.shape() != [f] || a.iter().any(|&x| x < 0) {
        return Err(error(format!(
            "`{what}` must hold {f} non-negative integers, one per frame; got shape {:?}",
            a.shape()
        )));
    }
    Ok(a.iter().map(|&x| x as usize).collect())
}

/// egomocap-pipeline's score of `poses` against true joints given as arrays (metres, camera
/// frame): `body` (F, 15, 3); the hands `left_hand` / `right_hand` (F, 21, 3), scored where
/// at least 7 of their joints are visible (`*_visible` (F, 21), default all); `body_visible`
/// (F, 15) splits the body's error by visibility (default all visible); `sequence` and `frame`
/// (F integers: each frame's sequence and its index there, default one sequence 0, 1, …) say
/// which frames follow each other for the acceleration error; `motion` (F names) groups
/// `by_motion`. Without true hands, the poses' hands are not scored. Millimetres.
#[pyfunction]
#[pyo3(signature = (poses, body, *, left_hand=None, right_hand=None, left_hand_visible=None,
    right_hand_visible=None, body_visible=None, sequence=None, frame=None, motion=None))]
#[allow(clippy::too_many_arguments)]
pub fn score<'py>(
    py: Python<'py>,
    poses: &PyPoses,
    body: &Bound<'py, PyAny>,
    left_hand: Option<&Bound<'py, PyAny>>,
    right_hand: Option<&Bound<'py, PyAny>>,
    left_hand_visible: Option<&Bound<'py, PyAny>>,
    right_hand_visible: Option<&Bound<'py, PyAny>>,
    body_visible: Option<&Bound<'py, PyAny>>,
    sequence: Option<&Bound<'py, PyAny>>,
    frame: Option<&Bound<'py, PyAny>>,
    motion: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyAny>> {
    let f = poses.inner.frames();
    let body = joints(body, "body", f, BODY)?;
    let hands = match (left_hand, right_hand) {
        (Some(l), Some(r)) => Some([
            joints(l, "left_hand", f, HAND_JOINTS)?,
            joints(r, "right_hand", f, HAND_JOINTS)?,
        ]),
        (None, None) => None,
        _ => return Err(error("give both `left_hand` and `right_hand`, or neither")),
    };
    let visible = [
        flags(left_hand_visible, "left_hand_visible", f, HAND_JOINTS)?,
        flags(right_hand_visible, "right_hand_visible", f, HAND_JOINTS)?,
    ];
    let body_visible = flags(body_visible, "body_visible", f, BODY)?;
    let sequence = per_frame(sequence, "sequence", f, |_| 0)?;
    let frame = per_frame(frame, "frame", f, |i| i)?;
    let motion = motion.unwrap_or_else(|| vec!["unknown".into(); f]);
    if motion.len() != f {
        return Err(error(format!(
            "`motion` has {} names for {f} frames",
            motion.len()
        )));
    }
    let truth: Vec<LabelledFrame> = (0..f)
        .map(|i| LabelledFrame {
            sequence: sequence[i],
            frame: frame[i],
            body: std::array::from_fn(|j| joint(&body, i, j)),
            hands: std::array::from_fn(|side| {
                std::array::from_fn(|j| {
                    hands
                        .as_ref()
                        .map_or(Joint::zeros(), |h| joint(&h[side], i, j))
                })
            }),
            visible: std::array::from_fn(|side| {
                visible[side].row(i).iter().filter(|&&v| v).count()
            }),
            body_visible: std::array::from_fn(|j| body_visible[[i, j]]),
            motion: motion[i].clone(),
        })
        .collect();
    let mut scored = poses.inner.clone();
    if hands.is_none() {
        // No labels to score the hands against: scored as the body alone.
        drop_hands(&mut scored);
    }
    let scores = py.detach(|| score_poses(&scored, &truth)).map_err(error)?;
    to_python(py, &serde_json::to_value(scores).map_err(error)?)
}

fn drop_hands(p: &mut Poses) {
    p.left_hand = None;
    p.right_hand = None;
    p.left_hand_uncertainty = None;
    p.right_hand_uncertainty = None;
    p.left_hand_in_view = None;
    p.right_hand_in_view = None;
}

/// `egomocap eval poses`: `poses` scored against the labels of the synthetic dataset at
/// `dataset` (`egomocap synth`), frames matched by name (`seq_00000/images/000012.jpg`, as
/// `predict` names a dataset's frames). Millimetres.
#[pyfunction]
pub fn score_dataset<'py>(
    py: Python<'py>,
    poses: &PyPoses,
    dataset: PathBuf,
) -> PyResult<Bound<'py, PyAny>> {
    let scores = py
        .detach(|| -> Result<_, String> {
            let ds = Dataset::open(&dataset).map_err(|e| e.to_string())?;
            let truth = labelled_frames(&poses.inner, &ds, &dataset).map_err(|e| e.to_string())?;
            score_poses(&poses.inner, &truth).map_err(|e| e.to_string())
        })
        .map_err(error)?;
    to_python(py, &serde_json::to_value(scores).map_err(error)?)
}

/// A JSON value (the scores' serde form) as Python dicts, lists, floats, ints, str, None.
fn to_python<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match n.as_u64() {
            Some(u) => u.into_pyobject(py)?.into_any(),
            None => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| to_python(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, to_python(py, x)?)?;
            }
            d.into_any()
        }
    })
}
