//! `eval` of two joint arrays.

use std::path::Path;

use ndarray::Array3;

use crate::*;

fn write_joints(path: &Path, frames: &[Vec<[f64; 3]>]) {
    let j = frames[0].len();
    let flat: Vec<f64> = frames.iter().flatten().flatten().copied().collect();
    ndarray_npy::write_npy(
        path,
        &Array3::from_shape_vec((frames.len(), j, 3), flat).unwrap(),
    )
    .unwrap();
}

fn body(seed: f64) -> Vec<[f64; 3]> {
    (0..15)
        .map(|i| {
            let t = i as f64 + seed;
            [0.2 * t.sin(), 0.3 + 0.05 * (2.0 * t).cos(), 0.1 * i as f64]
        })
        .collect()
}

#[test]
fn eval_prints_millimetres_and_json() {
    let dir = tempfile::tempdir().unwrap();
    let (pred, gt) = (dir.path().join("pred.npy"), dir.path().join("gt.npy"));
    let gt_frames = vec![body(0.0), body(1.0)];
    // Every joint 10 mm off along x: MPJPE 10 mm; PA and BA remove a translation: 0 mm.
    let pred_frames: Vec<Vec<[f64; 3]>> = gt_frames
        .iter()
        .map(|f| f.iter().map(|j| [j[0] + 0.01, j[1], j[2]]).collect())
        .collect();
    write_joints(&gt, &gt_frames);
    write_joints(&pred, &pred_frames);
    let o = egomocap(&["eval", "--pred", p(&pred), "--gt", p(&gt), "--json"], "");
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!((v["mpjpe_mm"].as_f64().unwrap() - 10.0).abs() < 1e-9);
    assert!(v["pa_mpjpe_mm"].as_f64().unwrap() < 1e-6);
    assert!(v["ba_mpjpe_mm"].as_f64().unwrap() < 1e-6);
    assert_eq!(v["per_joint"][3]["joint"], "right_wrist");

    let o = egomocap(&["eval", "--pred", p(&pred), "--gt", p(&gt)], "");
    assert!(o.status.success());
    let text = stdout(&o);
    assert!(
        text.contains("MPJPE") && text.contains("10.00") && text.contains("left_foot"),
        "{text}"
    );
}

#[test]
fn eval_reads_float32_and_hands() {
    let dir = tempfile::tempdir().unwrap();
    let (pred, gt) = (dir.path().join("pred.npy"), dir.path().join("gt.npy"));
    let hand: Vec<f32> = (0..21 * 3).map(|i| i as f32 * 0.001).collect();
    let shifted: Vec<f32> = hand.iter().map(|v| v + 0.5).collect();
    ndarray_npy::write_npy(&gt, &Array3::from_shape_vec((1, 21, 3), hand).unwrap()).unwrap();
    ndarray_npy::write_npy(&pred, &Array3::from_shape_vec((1, 21, 3), shifted).unwrap()).unwrap();
    let o = egomocap(
        &[
            "eval",
            "--pred",
            p(&pred),
            "--gt",
            p(&gt),
            "--skeleton",
            "hand",
            "--json",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(
        v["mpjpe_mm"].as_f64().unwrap() < 1e-3,
        "root-aligned: a shifted hand has no error"
    );
    assert!(v.get("ba_mpjpe_mm").is_none());
}

#[test]
fn eval_rejects_bad_arrays_with_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, bad) = (
        dir.path().join("a.npy"),
        dir.path().join("b.npy"),
        dir.path().join("bad.npy"),
    );
    write_joints(&a, &[body(0.0), body(1.0)]);
    write_joints(&b, &[body(0.0)]);
    let o = egomocap(&["eval", "--pred", p(&a), "--gt", p(&b)], "");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("frames"), "{}", stderr(&o));

    let mut nan = body(0.0);
    nan[4][1] = f64::NAN;
    write_joints(&bad, &[nan]);
    let o = egomocap(&["eval", "--pred", p(&bad), "--gt", p(&b)], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("frame 0 joint 4"), "{}", stderr(&o));

    ndarray_npy::write_npy(&bad, &Array3::<f64>::zeros((0, 15, 3))).unwrap();
    let o = egomocap(&["eval", "--pred", p(&bad), "--gt", p(&bad)], "");
    assert_eq!(o.status.code(), Some(2));

    ndarray_npy::write_npy(&bad, &ndarray::Array2::<f64>::zeros((15, 3))).unwrap();
    let o = egomocap(&["eval", "--pred", p(&bad), "--gt", p(&b)], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.npy"), "{}", stderr(&o));

    std::fs::write(&bad, b"not a numpy file").unwrap();
    let o = egomocap(&["eval", "--pred", p(&bad), "--gt", p(&b)], "");
    assert_eq!(o.status.code(), Some(2));
    // A pose file (.npz) points to the command that reads it.
    let npz = dir.path().join("poses.npz");
    let mut w = ndarray_npy::NpzWriter::new(std::fs::File::create(&npz).unwrap());
    w.add_array("body", &ndarray::Array3::<f32>::zeros((1, 15, 3)))
        .unwrap();
    w.finish().unwrap();
    let o = egomocap(&["eval", "--pred", p(&npz), "--gt", p(&b)], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("is an .npz archive"), "{}", stderr(&o));
    assert!(stderr(&o).contains("egomocap eval poses"), "{}", stderr(&o));
}
