//! The demo's and `capture`'s poses pinned across issue 49's move of the pipeline out of the
//! binary into `egomocap-pipeline` ("a test pins the demo's and capture's poses, equal to
//! 1e-6, across the change"). Every reference value, in `pinned/`, was recorded by running
//! these same commands with the binary built from commit 28f67f9, before anything moved.
//! Re-record them only for a change that is meant to change the poses, and say so.

use std::path::Path;

use egomocap_nets::posefile::Poses;
use serde_json::Value;

use crate::*;

/// The reference files recorded at 28f67f9.
fn pinned(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/cli/pinned")
        .join(name)
}

/// Whether `a` equals the pinned `b` to 1e-6: absolutely for values up to 1 (metres,
/// uncertainties, probabilities), relatively above (pixels, millimetres).
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * b.abs().max(1.0)
}

/// Every number of `got` equals the pinned one at the same place in `want`; the shapes (keys,
/// lengths, strings) are the same. `at` names the place in failures.
fn same_numbers(got: &Value, want: &Value, at: &str) {
    match (got, want) {
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            assert!(close(a, b), "{at}: {a} now, {b} pinned");
        }
        (Value::Object(a), Value::Object(b)) => {
            let keys = |o: &serde_json::Map<String, Value>| o.keys().cloned().collect::<Vec<_>>();
            assert_eq!(keys(a), keys(b), "{at}: the keys");
            for (k, v) in b {
                same_numbers(&a[k], v, &format!("{at}.{k}"));
            }
        }
        (Value::Array(a), Value::Array(b)) => {
            assert_eq!(a.len(), b.len(), "{at}: the length");
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                same_numbers(x, y, &format!("{at}[{i}]"));
            }
        }
        _ => assert_eq!(got, want, "{at}"),
    }
}

/// The pose file `got` holds the frames, rate and arrays of the pinned `want`, every value
/// equal to 1e-6.
fn same_poses(got: &Path, want: &Path) {
    let (a, b) = (Poses::read(got).unwrap(), Poses::read(want).unwrap());
    assert_eq!(a.frames, b.frames, "{}: frames", got.display());
    assert_eq!(a.fps, b.fps, "{}: fps", got.display());
    let names = |p: &Poses| p.arrays().iter().map(|(n, _)| *n).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b), "{}: the arrays", got.display());
    for ((name, x), (_, y)) in a.arrays().iter().zip(b.arrays().iter()) {
        assert_eq!(x.shape(), y.shape(), "{}: {name}", got.display());
        for ((i, u), v) in x.indexed_iter().zip(y.iter()) {
            let (u, v) = (f64::from(*u), f64::from(*v));
            // NaN where the pinned file has NaN (the MLP head's pixels, say).
            let both_nan = u.is_nan() && v.is_nan();
            assert!(
                both_nan || close(u, v),
                "{}: {name}{i:?} is {u}, pinned {v}",
                got.display()
            );
        }
    }
}

#[test]
fn the_demo_scores_the_poses_it_scored_before_the_pipeline_moved() {
    let dir = tempfile::tempdir().unwrap();
    let demo = dir.path().join("demo");
    let o = egomocap(&["demo", "--out", p(&demo), "--samples", "1"], "");
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "fisheye.png",
        "patches_network.png",
        "patches_full.png",
        "patches_detail.png",
        "patch_grid_overlay.png",
        "body_prediction.png",
        "body_side_view.png",
        "hands_prediction.png",
        "refinement.png",
    ] {
        assert!(demo.join(f).exists(), "demo wrote no {f}");
    }
    // The demo writes no poses, but these scores of its body, hands and refined poses against
    // the true ones move with any pose by far less than 1e-6 m.
    for metrics in [
        "body_metrics.json",
        "hands_metrics.json",
        "refinement_metrics.json",
    ] {
        let read = |p: &Path| -> Value {
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
        };
        same_numbers(
            &read(&demo.join(metrics)),
            &read(&pinned(&format!("demo-{metrics}"))),
            metrics,
        );
    }
}

#[test]
fn capture_writes_the_poses_it_wrote_before_the_pipeline_moved() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("ds");
    jog_dataset(&data, 5, 9);
    let out = dir.path().join("poses.npz");
    let o = egomocap(&["capture", "--input", p(&data), "--out", p(&out)], "");
    assert!(o.status.success(), "{}", stderr(&o));
    same_poses(
        &dir.path().join("poses.unrefined.npz"),
        &pinned("capture.unrefined.npz"),
    );
    same_poses(&out, &pinned("capture.npz"));
}
