//! One of the paper's evaluation sets (`egomocap_data::benchmark`) and what is scored on it:
//! the rows of a predictions file — a pose file, or `.npy` arrays in the set's frame order —
//! or of a pose file the pipeline wrote over the set's frames. Positions are metres, camera
//! frame.

use std::path::Path;

use egomocap_data::benchmark::{Benchmark, BenchmarkKind};
use egomocap_nets::posefile::Poses;
use ndarray::{Array3, Array4, ArrayD, Axis};

use crate::error::{bad_input, PipelineError};
use crate::frames::InputFrame;

/// What one row is scored on: the body `(F, 15, 3)` and the hands `(F, 2, 21, 3)`, metres.
pub struct Scored {
    pub body: Option<Array3<f64>>,
    pub hands: Option<Array4<f64>>,
}

/// The single-frame row and the refined row of a set (either may be missing).
pub type Rows = (Option<Scored>, Option<Scored>);

/// The set's frames in order as the pipeline reads them, named by their path under `root`.
pub fn frames_of(bench: &Benchmark, root: &Path) -> Vec<InputFrame> {
    bench
        .frames
        .iter()
        .map(|f| InputFrame {
            path: f.image.clone(),
            name: frame_name(root, &f.image),
        })
        .collect()
}

/// Whether the set is scored on the hands (and the hand networks run on it).
pub fn has_hands(kind: BenchmarkKind) -> bool {
    matches!(
        kind,
        BenchmarkKind::SceneEgoHands | BenchmarkKind::EgoWholeBodyTest
    )
}

/// A frame's name in a pose file: its image's path under the root.
pub fn frame_name(root: &Path, image: &Path) -> String {
    image
        .strip_prefix(root)
        .unwrap_or(image)
        .to_string_lossy()
        .replace('\\', "/")
}

/// The single-frame and refined rows of a predictions file `path` of the set under `root`: a
/// pose file ([`rows_of`]), or a `.npy` body `(F, 15, 3)` with `hand_predictions`' hands
/// `(F, 2, 21, 3)`, metres, one row per frame of the set.
pub fn rows_from_file(
    bench: &Benchmark,
    root: &Path,
    path: &Path,
    hand_predictions: Option<&Path>,
) -> Result<Rows, PipelineError> {
    let n = bench.frames.len();
    let is_npy = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    if !is_npy {
        if hand_predictions.is_some() {
            return Err(bad_input!(
                "--hand-predictions goes with a .npy body; a pose file carries its own hands"
            ));
        }
        let poses = Poses::read(path).map_err(|e| bad_input!("{e}"))?;
        check_names(bench, root, &poses, path)?;
        return Ok(rows_of(bench.kind, &poses));
    }
    let body = read_array(path)?;
    let body = body
        .into_dimensionality::<ndarray::Ix3>()
        .ok()
        .filter(|b| b.shape() == [n, 15, 3])
        .ok_or_else(|| {
            bad_input!(
                "{}: the body must be ({n}, 15, 3): one pose per frame of {}",
                path.display(),
                bench.kind
            )
        })?;
    let hands = match hand_predictions {
        None => None,
        Some(h) => Some(
            read_array(h)?
                .into_dimensionality::<ndarray::Ix4>()
                .ok()
                .filter(|a| a.shape() == [n, 2, 21, 3])
                .ok_or_else(|| {
                    bad_input!(
                        "{}: the hands must be ({n}, 2, 21, 3): left and right per frame of {}",
                        h.display(),
                        bench.kind
                    )
                })?,
        ),
    };
    Ok((
        Some(Scored {
            body: Some(body),
            hands,
        }),
        None,
    ))
}

/// A .npy array of floats (float64, float32 or float16), as float64; errors name the file.
/// NaN is read as it is: the scoring refuses one in predictions as bad input.
fn read_array(path: &Path) -> Result<ArrayD<f64>, PipelineError> {
    egomocap_npy::read_npy_f64(path, egomocap_npy::Finite::Allowed).map_err(|e| bad_input!("{e}"))
}

/// The pose file's frames are the set's, in order: each name is the image's path under the
/// root, or its end (a file name, as `predict` names the frames of a folder).
fn check_names(
    bench: &Benchmark,
    root: &Path,
    poses: &Poses,
    path: &Path,
) -> Result<(), PipelineError> {
    if poses.frames() != bench.frames.len() {
        return Err(bad_input!(
            "{}: {} frames, but {} has {} (frames: {})",
            path.display(),
            poses.frames(),
            bench.kind,
            bench.frames.len(),
            skipped_note(bench)
        ));
    }
    for (i, (name, f)) in poses.frames.iter().zip(&bench.frames).enumerate() {
        let want = frame_name(root, &f.image);
        if *name != want && !want.ends_with(&format!("/{name}")) {
            return Err(bad_input!(
                "{}: frame {i} is {name:?}, but the set's frame {i} is {want:?} ({} frame {})",
                path.display(),
                f.sequence,
                f.frame_id
            ));
        }
    }
    Ok(())
}

fn skipped_note(bench: &Benchmark) -> String {
    format!("the labels left out, {}, have no row", bench.skipped.len())
}

fn f64_array(a: &Array3<f32>) -> Array3<f64> {
    a.mapv(f64::from)
}

/// Both hands of a pose file as `(F, 2, 21, 3)`, where it has both.
fn hands_of(p: &Poses) -> Option<Array4<f64>> {
    let (l, r) = (p.left_hand.as_ref()?, p.right_hand.as_ref()?);
    ndarray::stack(Axis(1), &[l.view(), r.view()])
        .ok()
        .map(|h| h.mapv(f64::from))
}

/// A pose file's rows: a refined file (with `body_input`) gives the single-frame row from its
/// input and the refined one from its poses; any other file the single-frame row. A refined
/// file keeps no single-frame hands, so the hand set has no single-frame row from it.
pub fn rows_of(kind: BenchmarkKind, p: &Poses) -> Rows {
    let hands = hands_of(p).filter(|_| has_hands(kind));
    let this = Scored {
        body: Some(f64_array(&p.body)),
        hands,
    };
    match &p.body_input {
        None => (Some(this), None),
        Some(input) => {
            let single = (kind != BenchmarkKind::SceneEgoHands).then(|| Scored {
                body: Some(f64_array(input)),
                hands: None,
            });
            (single, Some(this))
        }
    }
}
