//! The benchmark readers and protocols against fixtures written by Python's pickle and numpy
//! (scripts/make-benchmark-fixtures.py). Every expected value — which labels are kept or
//! skipped and why, each frame's `ego_id`, the ground truth in mo2cap2 and MANO order, every
//! metric — was computed by that script, in numpy, not by the code under test.

use std::path::{Path, PathBuf};

use egomocap_data::benchmark::{
    Benchmark, BenchmarkError, BenchmarkKind, Layout, Predictions, Row, SequenceSpec, SkipReason,
    Table,
};
use egomocap_skeleton::Joint;
use ndarray::{Array3, Array4};
use serde_json::Value;

/// 1e-6 m, in the tables' millimetres.
const TOL_MM: f64 = 1e-3;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/benchmark")
}

fn expected() -> Value {
    let text = std::fs::read_to_string(fixtures().join("expected.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn body_pred(name: &str) -> Array3<f64> {
    egomocap_npy::read_npy(&fixtures().join(name)).unwrap()
}

fn hand_pred(name: &str) -> Array4<f64> {
    egomocap_npy::read_npy(&fixtures().join(name)).unwrap()
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: got {a}, expected {b}");
}

fn check_points(got: &[Joint], want: &Value, what: &str) {
    let want = want.as_array().unwrap();
    assert_eq!(got.len(), want.len(), "{what}: joint count");
    for (j, (g, w)) in got.iter().zip(want).enumerate() {
        for c in 0..3 {
            close(
                g[c],
                w[c].as_f64().unwrap(),
                1e-12,
                &format!("{what} joint {j}"),
            );
        }
    }
}

/// Frames, ground truth and skipped labels as the script expects them.
fn check_frames(b: &Benchmark, want: &Value) {
    let frames = want["frames"].as_array().unwrap();
    assert_eq!(b.frames.len(), frames.len(), "frame count");
    for (i, (f, w)) in b.frames.iter().zip(frames).enumerate() {
        assert_eq!(f.sequence, w["sequence"].as_str().unwrap(), "frame {i}");
        assert_eq!(f.frame_id, w["frame_id"].as_i64().unwrap(), "frame {i}");
        assert_eq!(
            f.image_index,
            w["image_index"].as_i64().unwrap(),
            "frame {i}"
        );
        assert_eq!(
            f.image,
            fixtures().join(w["image"].as_str().unwrap()),
            "frame {i}"
        );
        check_points(&f.body, &want["body"][i], &format!("frame {i} body"));
        match (&f.hands, want.get("hands")) {
            (Some(h), Some(wh)) => {
                check_points(&h.left, &wh[i][0], &format!("frame {i} left hand"));
                check_points(&h.right, &wh[i][1], &format!("frame {i} right hand"));
            }
            (None, None) => {}
            (got, _) => panic!("frame {i}: hands {got:?} against {:?}", want.get("hands")),
        }
    }
    let skipped = want["skipped"].as_array().unwrap();
    assert_eq!(b.skipped.len(), skipped.len(), "skipped: {:?}", b.skipped);
    for (s, w) in b.skipped.iter().zip(skipped) {
        assert_eq!(s.sequence, w["sequence"].as_str().unwrap());
        assert_eq!(s.entry as u64, w["entry"].as_u64().unwrap());
        assert_eq!(s.frame_id, w["frame_id"].as_i64().unwrap());
        let reason = w["reason"].as_str().unwrap();
        match &s.reason {
            SkipReason::NoPose => assert_eq!(reason, "no-pose"),
            SkipReason::BeforeSync { ext } => {
                assert_eq!(reason, "before-sync");
                assert_eq!(*ext, w["ext"].as_i64().unwrap());
            }
            SkipReason::MissingImage { image } => {
                assert_eq!(reason, "missing-image");
                assert_eq!(*image, fixtures().join(w["image"].as_str().unwrap()));
            }
            SkipReason::PastLastImage { images } => {
                assert_eq!(reason, "past-last-image");
                assert_eq!(*images as u64, w["images"].as_u64().unwrap());
            }
        }
    }
}

fn opt(v: &Value) -> Option<f64> {
    v.as_f64()
}

fn check_row(got: &Row, want: &Value) {
    let name = want["sequence"].as_str().unwrap();
    assert_eq!(got.sequence, name);
    assert_eq!(
        got.frames as u64,
        want["frames"].as_u64().unwrap(),
        "{name}"
    );
    match (&got.body, want.get("body")) {
        (Some(b), Some(w)) => {
            match (b.mpjpe_mm, opt(&w["mpjpe_mm"])) {
                (Some(g), Some(e)) => close(g, e, TOL_MM, &format!("{name} MPJPE")),
                (None, None) => {}
                other => panic!("{name} MPJPE: {other:?}"),
            }
            close(
                b.pa_mpjpe_mm,
                opt(&w["pa_mpjpe_mm"]).unwrap(),
                TOL_MM,
                &format!("{name} PA"),
            );
            close(
                b.ba_mpjpe_mm,
                opt(&w["ba_mpjpe_mm"]).unwrap(),
                TOL_MM,
                &format!("{name} BA"),
            );
        }
        (None, None) => {}
        other => panic!("{name} body: {other:?}"),
    }
    match (&got.hands, want.get("hands")) {
        (Some(h), Some(w)) => {
            for (side, pair) in [("left", h.left), ("right", h.right), ("mean", h.mean)] {
                let what = format!("{name} {side} hand");
                close(
                    pair.mpjpe_mm,
                    opt(&w[side]["mpjpe_mm"]).unwrap(),
                    TOL_MM,
                    &what,
                );
                close(
                    pair.pa_mpjpe_mm,
                    opt(&w[side]["pa_mpjpe_mm"]).unwrap(),
                    TOL_MM,
                    &what,
                );
            }
        }
        (None, None) => {}
        other => panic!("{name} hands: {other:?}"),
    }
}

fn check_table(t: &Table, want: &Value) {
    let seqs = want["sequences"].as_array().unwrap();
    assert_eq!(t.sequences.len(), seqs.len());
    for (g, w) in t.sequences.iter().zip(seqs) {
        check_row(g, w);
    }
    check_row(&t.overall, &want["overall"]);
    check_row(&t.mean_of_sequences, &want["mean_of_sequences"]);
}

#[test]
fn sceneego_body_frames_skips_and_table() {
    let want = expected();
    let want = &want["sceneego"];
    let b = Benchmark::open(BenchmarkKind::SceneEgo, &fixtures().join("sceneego")).unwrap();
    check_frames(&b, want);
    assert!(b.warnings.is_empty(), "{:?}", b.warnings);
    let pred = body_pred("sceneego_pred_body.npy");
    let t = b
        .score(&Predictions {
            body: Some(pred.view()),
            hands: None,
        })
        .unwrap();
    check_table(&t, &want["table"]);
    assert_eq!((t.frames, t.skipped), (11, 6));
    assert_eq!(t.published[0].mpjpe_mm, Some(64.19));
}

#[test]
fn sceneego_hands_frames_and_table() {
    let want = expected();
    let want = &want["sceneego-hands"];
    let b = Benchmark::open(BenchmarkKind::SceneEgoHands, &fixtures().join("sceneego")).unwrap();
    check_frames(&b, want);
    let pred = hand_pred("sceneego_pred_hands.npy");
    let t = b
        .score(&Predictions {
            body: None,
            hands: Some(pred.view()),
        })
        .unwrap();
    check_table(&t, &want["table"]);
    assert_eq!(t.published[1].mpjpe_mm, Some(19.37));
    // The hand protocol needs hand predictions.
    let e = b.score(&Predictions::default()).unwrap_err();
    assert!(matches!(e, BenchmarkError::Predictions(_)), "{e}");
}

fn globalego_layout(want: &Value) -> Layout {
    Layout {
        sequences: want["layout"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| SequenceSpec {
                name: s["name"].as_str().unwrap().to_owned(),
                labels: PathBuf::from(s["labels"].as_str().unwrap()),
                images: PathBuf::from(s["images"].as_str().unwrap()),
                sync: None,
                frames: Some((s["start"].as_i64().unwrap(), s["end"].as_i64().unwrap())),
            })
            .collect(),
    }
}

#[test]
fn globalego_natural_order_listing_and_table() {
    let want = expected();
    let want = &want["globalego"];
    let root = fixtures().join("globalego");
    let b =
        Benchmark::open_layout(BenchmarkKind::GlobalEgo, &root, &globalego_layout(want)).unwrap();
    check_frames(&b, want);
    // Thumbs.db takes a place in the sorted listing, as in the original, and is reported.
    assert_eq!(b.warnings.len(), 1, "{:?}", b.warnings);
    assert!(b.warnings[0].contains("Thumbs.db"), "{}", b.warnings[0]);
    let pred = body_pred("globalego_pred_body.npy");
    let t = b
        .score(&Predictions {
            body: Some(pred.view()),
            hands: None,
        })
        .unwrap();
    check_table(&t, &want["table"]);
    assert!(t.overall.body.unwrap().mpjpe_mm.is_none());
}

#[test]
fn egowholebody_test_frames_and_tables() {
    let want = expected();
    let want = &want["egowholebody-test"];
    let b = Benchmark::open(
        BenchmarkKind::EgoWholeBodyTest,
        &fixtures().join("egowholebody"),
    )
    .unwrap();
    check_frames(&b, want);
    let body = body_pred("egowholebody_pred_body.npy");
    let hands = hand_pred("egowholebody_pred_hands.npy");
    let t = b
        .score(&Predictions {
            body: Some(body.view()),
            hands: Some(hands.view()),
        })
        .unwrap();
    check_table(&t, &want["table"]);
    let t = b
        .score(&Predictions {
            body: Some(body.view()),
            hands: None,
        })
        .unwrap();
    check_table(&t, &want["table_body_only"]);
    assert!(t.published.is_empty());
}

/// A SceneEgo layout of one sequence whose labels are `labels` (under the fixtures) and whose
/// sync file and images are jian1's.
fn one_sequence(labels: &str, sync: &str) -> Layout {
    Layout {
        sequences: vec![SequenceSpec {
            name: "jian1".into(),
            labels: labels.into(),
            images: "sceneego/jian1/imgs".into(),
            sync: Some(sync.into()),
            frames: None,
        }],
    }
}

#[test]
fn malformed_pickles_name_the_file_and_byte_offset() {
    let want = expected();
    for case in ["unknown_opcode", "truncated"] {
        let w = &want["malformed"][case];
        let file = w["file"].as_str().unwrap();
        let layout = one_sequence(file, "sceneego/jian1/syn.json");
        let e = Benchmark::open_layout(BenchmarkKind::SceneEgo, &fixtures(), &layout).unwrap_err();
        let BenchmarkError::Pickle(p) = &e else {
            panic!("{case}: {e}")
        };
        assert_eq!(
            p.path.as_deref(),
            Some(fixtures().join(file).as_path()),
            "{case}"
        );
        let offset = w["offset"].as_u64().unwrap();
        assert_eq!(p.offset, Some(offset), "{case}: {e}");
        let text = e.to_string();
        assert!(
            text.contains(file) && text.contains(&format!("byte {offset}")),
            "{text}"
        );
    }
}

#[test]
fn label_errors_name_the_file_entry_and_field() {
    let want = expected();
    for case in ["wrong_shape", "missing_ext_id"] {
        let w = &want["malformed"][case];
        let file = w["file"].as_str().unwrap();
        let layout = one_sequence(file, "sceneego/jian1/syn.json");
        let e = Benchmark::open_layout(BenchmarkKind::SceneEgo, &fixtures(), &layout).unwrap_err();
        let BenchmarkError::Label { path, at, .. } = &e else {
            panic!("{case}: {e}")
        };
        assert_eq!(*path, fixtures().join(file));
        let entry = format!("entry {}", w["entry"].as_u64().unwrap());
        let field = w["field"].as_str().unwrap();
        assert!(at.contains(&entry) && at.contains(field), "{case}: {e}");
    }
    let w = &want["malformed"]["syn_float"];
    let file = w["file"].as_str().unwrap();
    let layout = one_sequence("sceneego/jian1/local_pose_gt.pkl", file);
    let e = Benchmark::open_layout(BenchmarkKind::SceneEgo, &fixtures(), &layout).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, BenchmarkError::Sync { .. }), "{text}");
    assert!(
        text.contains(file) && text.contains(w["field"].as_str().unwrap()),
        "{text}"
    );
}

#[test]
fn a_missing_sequence_names_its_file() {
    // The hands set's labels where the body set is looked for: a folder without the files.
    let e = Benchmark::open(BenchmarkKind::SceneEgo, &fixtures().join("globalego")).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, BenchmarkError::Io { .. }), "{text}");
    assert!(
        text.contains("jian1") && text.contains("syn.json"),
        "{text}"
    );
}

#[test]
fn predictions_that_do_not_fit_are_errors_naming_the_frame() {
    let b = Benchmark::open(BenchmarkKind::SceneEgo, &fixtures().join("sceneego")).unwrap();
    let short = Array3::<f64>::zeros((b.frames.len() - 1, 15, 3));
    let e = b
        .score(&Predictions {
            body: Some(short.view()),
            hands: None,
        })
        .unwrap_err();
    assert!(matches!(e, BenchmarkError::Predictions(_)), "{e}");

    let mut pred = body_pred("sceneego_pred_body.npy");
    // Frame 5 is jian2's second frame, ext_id 1800 (expected.json's frame list).
    pred[[5, 2, 1]] = f64::NAN;
    let e = b
        .score(&Predictions {
            body: Some(pred.view()),
            hands: None,
        })
        .unwrap_err();
    let BenchmarkError::Metric {
        sequence, frame_id, ..
    } = &e
    else {
        panic!("{e}")
    };
    assert_eq!((sequence.as_str(), *frame_id), ("jian2", Some(1800)), "{e}");

    // Hand predictions for a set without hand labels.
    let g = Benchmark::open_layout(
        BenchmarkKind::GlobalEgo,
        &fixtures().join("globalego"),
        &globalego_layout(&expected()["globalego"]),
    )
    .unwrap();
    let body = body_pred("globalego_pred_body.npy");
    let hands = Array4::<f64>::zeros((g.frames.len(), 2, 21, 3));
    let e = g
        .score(&Predictions {
            body: Some(body.view()),
            hands: Some(hands.view()),
        })
        .unwrap_err();
    assert!(e.to_string().contains("no hand labels"), "{e}");
}

#[test]
fn tables_serialise_and_print_the_published_numbers() {
    let b = Benchmark::open(BenchmarkKind::SceneEgo, &fixtures().join("sceneego")).unwrap();
    let pred = body_pred("sceneego_pred_body.npy");
    let t = b
        .score(&Predictions {
            body: Some(pred.view()),
            hands: None,
        })
        .unwrap();
    let json = serde_json::to_string(&t).unwrap();
    let back: Table = serde_json::from_str(&json).unwrap();
    assert_eq!(back, t);
    assert!(json.contains("\"benchmark\":\"sceneego\""), "{json}");
    let text = t.to_text();
    for s in ["jian1", "diogo2", "overall", "64.19", "57.59", "46.55"] {
        assert!(text.contains(s), "{s} missing from\n{text}");
    }
}

#[test]
fn egowholebody_training_labels_read_in_both_places_and_skip_missing_images() {
    let e = expected();
    let want = &e["egowholebody-train"];
    let root = fixtures().join("egowholebody_train");
    // The folder (the original's img_prefix) and the label file itself read the same.
    for at in [root.clone(), root.join("renderpeople_mixamo_labels.pkl")] {
        let t = egomocap_data::benchmark::read_training(&at).unwrap();
        assert_eq!(t.labels, root.join("renderpeople_mixamo_labels.pkl"));
        check_frames(
            &Benchmark {
                kind: BenchmarkKind::EgoWholeBodyTest,
                frames: t.frames,
                skipped: t.skipped,
                warnings: Vec::new(),
            },
            want,
        );
    }
    // A folder without labels names the files it looked for.
    let e = egomocap_data::benchmark::read_training(&fixtures().join("sceneego")).unwrap_err();
    assert!(
        e.to_string().contains("renderpeople_mixamo_labels.pkl"),
        "{e}"
    );
    // The test set's flat list reads as the old training format; its fixture has no images,
    // so every entry is skipped, each named.
    let t = egomocap_data::benchmark::read_training(
        &fixtures().join("egowholebody/renderpeople_mixamo_labels_test_seq.pkl"),
    )
    .unwrap();
    assert!(t.frames.is_empty());
    let frames = e_test()["frames"].as_array().unwrap().clone();
    assert_eq!(t.skipped.len(), frames.len());
    for (i, (s, w)) in t.skipped.iter().zip(&frames).enumerate() {
        assert_eq!(s.entry, i);
        assert_eq!(s.sequence, w["sequence"].as_str().unwrap());
        assert_eq!(s.frame_id, w["frame_id"].as_i64().unwrap());
        assert_eq!(
            s.reason,
            SkipReason::MissingImage {
                image: fixtures().join(w["image"].as_str().unwrap())
            }
        );
    }
}

fn e_test() -> Value {
    expected()["egowholebody-test"].clone()
}
