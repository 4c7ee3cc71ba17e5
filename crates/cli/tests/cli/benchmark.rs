//! `eval benchmark` on the benchmark fixtures of crates/data (scripts/make-benchmark-fixtures.py):
//! the figures printed and written as JSON against the script's own numpy computations.

use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use crate::*;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/tests/fixtures/benchmark")
}

fn expected() -> Value {
    let text = std::fs::read_to_string(fixtures().join("expected.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn fixture(name: &str) -> String {
    fixtures().join(name).to_string_lossy().into_owned()
}

/// Runs `eval benchmark` with `args` and `--json`, and returns the JSON report and the text.
fn run(args: &[&str]) -> (Value, String) {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("report.json");
    let mut all = vec!["eval", "benchmark"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--json", p(&json)]);
    let o = egomocap(&all, "");
    assert!(o.status.success(), "{}", stderr(&o));
    let report = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (report, stdout(&o))
}

/// Every number of the script's table (`want`: sequences, overall, mean of sequences) equals
/// the report's to 1e-6 m (1e-3 mm); a `null` stays `null`.
fn same_table(got: &Value, want: &Value, at: &str) {
    match want {
        Value::Number(w) => {
            let g = got
                .as_f64()
                .unwrap_or_else(|| panic!("{at}: {got} is no number"));
            let w = w.as_f64().unwrap();
            assert!((g - w).abs() < 1e-3, "{at}: {g} mm, numpy {w} mm");
        }
        Value::Object(m) => {
            for (k, v) in m {
                same_table(&got[k], v, &format!("{at}.{k}"));
            }
        }
        Value::Array(a) => {
            assert_eq!(got.as_array().map(Vec::len), Some(a.len()), "{at}");
            for (i, v) in a.iter().enumerate() {
                same_table(&got[i], v, &format!("{at}[{i}]"));
            }
        }
        other => assert_eq!(got, other, "{at}"),
    }
}

/// The report's skipped labels are the script's, in order.
fn same_skips(got: &Value, want: &Value) {
    let key = |v: &Value| {
        (
            v["sequence"].as_str().unwrap().to_owned(),
            v["entry"].as_u64().unwrap(),
            v["frame_id"].as_i64().unwrap(),
            v["reason"].as_str().unwrap().to_owned(),
        )
    };
    let got: Vec<_> = got.as_array().unwrap().iter().map(key).collect();
    let want: Vec<_> = want.as_array().unwrap().iter().map(key).collect();
    assert_eq!(got, want);
}

#[test]
fn sceneego_scores_given_predictions_as_numpy_does() {
    let e = expected();
    let (r, text) = run(&[
        "sceneego",
        "--root",
        &fixture("sceneego"),
        "--predictions",
        &fixture("sceneego_pred_body.npy"),
    ]);
    same_table(&r["single_frame"], &e["sceneego"]["table"], "sceneego");
    assert!(r["refined"].is_null());
    assert_eq!(r["frames"], json!(11));
    same_skips(&r["skipped"], &e["sceneego"]["skipped"]);
    // The paper's table beside: the compared methods and its own rows.
    for s in [
        "EgoPW (paper)",
        "189.60",
        "Ours-Single (paper)",
        "64.19",
        "50.06",
        "57.59",
        "46.55",
        "egomocap single-frame",
        "6 labels skipped (before-sync 2, no-pose 3, missing-image 1)",
        "jian1 entry 0 (frame 998): before the sync frame ext 1000",
        "diogo2 entry 0 (frame 10): no pose",
    ] {
        assert!(text.contains(s), "{s:?} missing from\n{text}");
    }
    // The overall row in the text is the JSON's, rounded.
    let overall = &e["sceneego"]["table"]["overall"]["body"];
    let line = text
        .lines()
        .find(|l| l.starts_with("egomocap single-frame"))
        .unwrap();
    for k in ["mpjpe_mm", "pa_mpjpe_mm", "ba_mpjpe_mm"] {
        let v = format!("{:.2}", overall[k].as_f64().unwrap());
        assert!(line.contains(&v), "{v} missing from {line}");
    }
}

#[test]
fn the_hand_sets_score_both_hands_as_numpy_does() {
    let e = expected();
    let (r, text) = run(&[
        "sceneego-hands",
        "--root",
        &fixture("sceneego"),
        "--predictions",
        &fixture("sceneego_pred_body.npy"),
        "--hand-predictions",
        &fixture("sceneego_pred_hands.npy"),
    ]);
    let want = &e["sceneego-hands"]["table"];
    for part in ["sequences", "overall", "mean_of_sequences"] {
        let rows = match &want[part] {
            Value::Array(a) => a.clone(),
            one => vec![one.clone()],
        };
        for (i, w) in rows.iter().enumerate() {
            let g = match &r["single_frame"][part] {
                Value::Array(a) => a[i].clone(),
                one => one.clone(),
            };
            same_table(&g["hands"], &w["hands"], &format!("{part}[{i}].hands"));
        }
    }
    same_skips(&r["skipped"], &e["sceneego-hands"]["skipped"]);
    for s in ["Hand4Whole (paper)", "49.66", "23.63", "19.37", "9.05"] {
        assert!(text.contains(s), "{s:?} missing from\n{text}");
    }

    let (r, _) = run(&[
        "egowholebody-test",
        "--root",
        &fixture("egowholebody"),
        "--predictions",
        &fixture("egowholebody_pred_body.npy"),
        "--hand-predictions",
        &fixture("egowholebody_pred_hands.npy"),
    ]);
    same_table(
        &r["single_frame"],
        &e["egowholebody-test"]["table"],
        "egowholebody-test",
    );
    assert_eq!(r["skipped"], json!([]));
}

#[test]
fn globalego_reads_a_layout_file() {
    let e = expected();
    let dir = tempfile::tempdir().unwrap();
    let sequences: Vec<Value> = e["globalego"]["layout"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            json!({"name": s["name"], "labels": s["labels"], "images": s["images"],
                   "sync": null, "frames": [s["start"], s["end"]]})
        })
        .collect();
    let layout = dir.path().join("layout.json");
    std::fs::write(&layout, json!({ "sequences": sequences }).to_string()).unwrap();
    let (r, text) = run(&[
        "globalego",
        "--root",
        &fixture("globalego"),
        "--layout",
        p(&layout),
        "--predictions",
        &fixture("globalego_pred_body.npy"),
    ]);
    same_table(&r["single_frame"], &e["globalego"]["table"], "globalego");
    same_skips(&r["skipped"], &e["globalego"]["skipped"]);
    assert!(
        text.contains("past the last of the folder's 6 entries"),
        "{text}"
    );
    assert!(
        text.contains("warning:") && text.contains("Thumbs.db"),
        "{text}"
    );
}

/// The fixture's body predictions as a pose file (float32), its frames named as the set's
/// images under the root; `refined` also gives it a `body_input` (then the file is refined).
fn pose_file(path: &Path, names: Vec<String>, refined: bool) {
    use ndarray::{Array2, Array3};
    use ndarray_npy::ReadNpyExt;
    let file = std::fs::File::open(fixtures().join("sceneego_pred_body.npy")).unwrap();
    let body = Array3::<f64>::read_npy(file).unwrap().mapv(|v| v as f32);
    // As many poses as names: the first ones.
    let f = names.len();
    let body = body.slice(ndarray::s![..f, .., ..]).to_owned();
    let mut poses =
        egomocap_nets::posefile::Poses::body_only(body.clone(), Array2::zeros((f, 15)), names);
    if refined {
        // The refined poses: every joint 10 mm further along x than the input.
        poses.body_input = Some(body.clone());
        poses.body = &body
            + &Array3::from_shape_fn((f, 15, 3), |(_, _, c)| if c == 0 { 0.01f32 } else { 0.0 });
    }
    poses.write(path).unwrap();
}

#[test]
fn a_pose_file_gives_the_single_frame_and_refined_rows() {
    let e = expected();
    let dir = tempfile::tempdir().unwrap();
    let names: Vec<String> = e["sceneego"]["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let image = f["image"].as_str().unwrap();
            image.strip_prefix("sceneego/").unwrap().to_owned()
        })
        .collect();
    let poses = dir.path().join("refined.npz");
    pose_file(&poses, names.clone(), true);
    let (r, text) = run(&[
        "sceneego",
        "--root",
        &fixture("sceneego"),
        "--predictions",
        p(&poses),
    ]);
    // float32 predictions: 1e-7 m from the script's float64, well inside 1e-6 m.
    same_table(&r["single_frame"], &e["sceneego"]["table"], "single");
    // The refined row is the input moved 10 mm: its MPJPE differs, its PA-MPJPE does not.
    let single = &r["single_frame"]["overall"]["body"];
    let refined = &r["refined"]["overall"]["body"];
    assert!(
        (single["pa_mpjpe_mm"].as_f64().unwrap() - refined["pa_mpjpe_mm"].as_f64().unwrap()).abs()
            < 1e-3
    );
    assert!(
        (single["mpjpe_mm"].as_f64().unwrap() - refined["mpjpe_mm"].as_f64().unwrap()).abs() > 0.1
    );
    assert!(text.contains("egomocap refined"), "{text}");

    // A pose file of other frames is refused, naming the frame.
    let mut wrong = names.clone();
    wrong.swap(0, 1);
    pose_file(&poses, wrong, false);
    let o = egomocap(
        &[
            "eval",
            "benchmark",
            "sceneego",
            "--root",
            &fixture("sceneego"),
            "--predictions",
            p(&poses),
        ],
        "",
    );
    says(&o, false, "frame 0 is \"jian1/imgs/img_000022.jpg\"");
    // And so is a body of the wrong length.
    pose_file(&poses, names[..10].to_vec(), false);
    let o = egomocap(
        &[
            "eval",
            "benchmark",
            "sceneego",
            "--root",
            &fixture("sceneego"),
            "--predictions",
            p(&poses),
        ],
        "",
    );
    says(&o, false, "10 frames, but sceneego has 11");
}

/// Copies the SceneEgo fixture into `to`.
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

#[test]
fn a_malformed_pickle_exits_2_naming_the_file_and_the_byte() {
    let e = expected();
    for bad in ["unknown_opcode", "truncated"] {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("sceneego");
        copy_dir(&fixtures().join("sceneego"), &root);
        let labels = root.join("jian2/local_pose_gt.pkl");
        std::fs::copy(fixtures().join(format!("bad/{bad}.pkl")), &labels).unwrap();
        let o = egomocap(
            &[
                "eval",
                "benchmark",
                "sceneego",
                "--root",
                p(&root),
                "--predictions",
                &fixture("sceneego_pred_body.npy"),
            ],
            "",
        );
        let offset = e["malformed"][bad]["offset"].as_u64().unwrap();
        says(&o, false, &format!("{}: byte {offset}: ", labels.display()));
    }
}

#[test]
fn the_networks_run_over_the_frames_and_their_poses_score_again() {
    let e = expected();
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("sceneego");
    copy_dir(&fixtures().join("sceneego"), &root);
    // The fixture's images are empty files; the networks need pictures: 256² network inputs,
    // each a different shade.
    for (i, f) in e["sceneego"]["frames"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        let rel = f["image"]
            .as_str()
            .unwrap()
            .strip_prefix("sceneego/")
            .unwrap();
        let shade = 40 + 15 * i as u8;
        image::RgbImage::from_fn(256, 256, |x, y| {
            image::Rgb([shade, (x % 256) as u8, (y % 256) as u8])
        })
        .save_with_format(root.join(rel), image::ImageFormat::Jpeg)
        .unwrap();
    }
    let poses = dir.path().join("poses.npz");
    let (r, text) = run(&[
        "sceneego",
        "--root",
        p(&root),
        "--refine",
        "--prior-samples",
        "1",
        "--write-predictions",
        p(&poses),
    ]);
    assert_eq!(r["frames"], json!(11));
    same_skips(&r["skipped"], &e["sceneego"]["skipped"]);
    assert!(text.contains("egomocap single-frame") && text.contains("egomocap refined"));
    assert!(r["predicted_by"]
        .as_str()
        .unwrap()
        .contains("prior shipped"));
    // The written (refined) file scores to the same rows.
    let (again, _) = run(&["sceneego", "--root", p(&root), "--predictions", p(&poses)]);
    for row in ["single_frame", "refined"] {
        let (a, b) = (&r[row]["overall"]["body"], &again[row]["overall"]["body"]);
        for k in ["mpjpe_mm", "pa_mpjpe_mm", "ba_mpjpe_mm"] {
            let (a, b) = (a[k].as_f64().unwrap(), b[k].as_f64().unwrap());
            assert!((a - b).abs() < 1e-9, "{row} {k}: {a} vs {b}");
        }
    }
}
