//! The hands: crops, both hand networks, `predict whole-body` and the refinement of the hands.

use std::path::Path;

use ndarray::ArrayD;

use crate::*;

#[test]
fn hand_crops_hand_networks_whole_body_prediction_and_refinement_work_together() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("hands");
    let jog = shared("mocap/deepmimic/humanoid3d_jog.txt");
    let o = egomocap(
        &[
            "synth",
            "--out",
            p(&data),
            "--sequences",
            "2",
            "--frames",
            "6",
            "--seed",
            "3",
            "--samples",
            "1",
            "--procedural",
            "1",
            "--hand-crops",
            "32",
            "--motions",
            &jog,
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(data.join("seq_00001/hands/left/000005.jpg").exists());
    let sheet = dir.path().join("hands.png");
    let o = egomocap(
        &[
            "synth",
            "preview",
            p(&data),
            "--out",
            p(&sheet),
            "--hands",
            "--frames",
            "3",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(sheet.exists());
    // A network small enough for a test, as a JSON preset file.
    let cfg = dir.path().join("tiny.json");
    std::fs::write(
        &cfg,
        r#"{"crop": 32, "stem": 4, "stages": [8], "reduce": 4, "hidden": 8, "bins": 8, "range_m": 0.25}"#,
    )
    .unwrap();
    let run = dir.path().join("run");
    // `train hand-pose` on the test set with the tiny preset, small batches and one warm-up step.
    let train_pose = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "train",
            "hand-pose",
            "--data",
            p(&data),
            "--val",
            p(&data),
            "--preset",
            p(&cfg),
            "--out",
            p(out),
            "--batch",
            "4",
            "--val-crops",
            "8",
            "--warmup",
            "1",
        ];
        args.extend_from_slice(extra);
        egomocap(&args, "")
    };
    let train = |steps: &str| {
        train_pose(
            &run,
            &[
                "--steps",
                steps,
                "--validate-every",
                "2",
                "--checkpoint-every",
                "2",
                "--turn",
                "30",
            ],
        )
    };
    let o = train("3");
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["config.json", "model.safetensors", "loss.png", "log.jsonl"] {
        assert!(run.join(f).exists(), "{f}");
    }
    // A resumed run with other settings is refused, naming the reason.
    let o = train("5");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("other settings"), "{}", stderr(&o));
    // Fine-tuning on crops cut from the 256² renders, starting from that run's weights.
    let tuned = dir.path().join("tuned");
    let init = run.join("model.safetensors");
    let o = train_pose(
        &tuned,
        &[
            "--steps",
            "2",
            "--crops",
            "input",
            "--crop-jitter",
            "0.15",
            "--crop-scale-sd",
            "0.4",
            "--init",
            p(&init),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(tuned.join("model.safetensors").exists());
    assert!(stderr(&o).contains("cutting hand crops"), "{}", stderr(&o));
    // A presence head on top of that run (named by its folder): the hidden hands' crops too,
    // the head afresh.
    let present = dir.path().join("present");
    let o = train_pose(
        &present,
        &[
            "--steps",
            "2",
            "--crops",
            "input",
            "--presence",
            "--presence-in-crop",
            "--init",
            p(&run),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("of hidden hands"), "{}", stderr(&o));
    // The crop-level target needs a presence head.
    let o = train_pose(&dir.path().join("never"), &["--presence-in-crop"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("add --presence"), "{}", stderr(&o));
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(present.join("config.json")).unwrap())
            .unwrap();
    assert_eq!(c["presence"].as_bool(), Some(true), "{c}");
    // Gaussian box errors only make sense for crops cut from the renders.
    let o = train_pose(&dir.path().join("never"), &["--crop-scale-sd", "0.4"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--crops input"), "{}", stderr(&o));
    // A detector small enough for a test: trains, and resumes from its checkpoint.
    let det = dir.path().join("det");
    let train_det = |steps: &str| {
        egomocap(
            &[
                "train",
                "hand-detector",
                "--data",
                p(&data),
                "--val",
                p(&data),
                "--preset",
                "tiny",
                "--out",
                p(&det),
                "--steps",
                steps,
                "--batch",
                "2",
                "--validate-every",
                "2",
                "--checkpoint-every",
                "2",
                "--val-frames",
                "4",
                "--warmup",
                "1",
            ],
            "",
        )
    };
    let o = train_det("3");
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["config.json", "model.safetensors", "loss.png", "log.jsonl"] {
        assert!(det.join(f).exists(), "{f}");
    }
    let log = std::fs::read_to_string(det.join("log.jsonl")).unwrap();
    assert_eq!(log.matches("\"keypoint_px\"").count(), 3, "{log}");
    assert!(log.contains("val_in_view_accuracy"), "{log}");
    // `eval hands` of the trained networks on a dataset (the tiny one unless said), with more
    // arguments.
    let eval_hands_on = |on: &Path, more: &[&str]| {
        let mut a = vec![
            "eval",
            "hands",
            "--hand-weights",
            p(&run),
            "--detector-weights",
            p(&det),
            "--data",
            p(on),
        ];
        a.extend_from_slice(more);
        egomocap(&a, "")
    };
    let eval_hands = |more: &[&str]| eval_hands_on(&data, more);
    let o = eval_hands(&["--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let all: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // The detector: every (frame, hand) scored, accuracy a share.
    let d = &all["detector"];
    assert_eq!(d["frames"].as_u64(), Some(12));
    assert_eq!(d["all"]["hands"].as_u64(), Some(24));
    let acc = d["all"]["in_view_accuracy"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&acc), "{acc}");
    let brier = d["all"]["in_view_brier"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&brier), "{brier}");
    // The in-view calibration, fitted on these frames (each hand is in view in some and
    // hidden in others), goes into a configuration beside a copy of the weights, which eval
    // then reports as calibrated.
    for hand in ["left", "right"] {
        let n = d[hand]["in_view"].as_u64().unwrap();
        assert!(n > 0 && n < 12, "{hand}: {n} of 12 in view");
    }
    let cal = dir.path().join("det-cal");
    std::fs::create_dir_all(&cal).unwrap();
    std::fs::copy(det.join("model.safetensors"), cal.join("model.safetensors")).unwrap();
    let o = egomocap(
        &[
            "train",
            "calibrate-detector",
            "--detector-weights",
            p(&det),
            "--data",
            p(&data),
            "--out",
            p(&cal.join("config.json")),
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("decision logit"), "{}", stderr(&o));
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cal.join("config.json")).unwrap()).unwrap();
    for k in ["scale", "bias"] {
        let v = c["in_view_calibration"][k][1].as_f64().unwrap();
        assert!(v.is_finite(), "{k} = {v}");
    }
    let o = egomocap(
        &[
            "eval",
            "hands",
            "--detector-weights",
            p(&cal),
            "--data",
            p(&data),
            "--part",
            "detector",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("in-view probabilities calibrated on"), "{out}");
    // The whole stage: errors in millimetres for the hands in view; a detector without its
    // own box enlargement cuts the original's 1.3 boxes.
    let st = &all["stage"]["all"];
    for k in ["mpjpe_mm", "pa_mpjpe_mm", "absolute_mpjpe_mm"] {
        let x = st[k].as_f64().unwrap();
        assert!(x.is_finite() && x > 0.0 && x < 2000.0, "{k} = {x}");
    }
    // 256² renders: the crops are cut from them.
    assert_eq!(all["stage"]["crops_from_frames"], false);
    // The dataset's hands all move procedurally: one source, holding every hand in view.
    let by_source = all["stage"]["by_hand_source"].as_array().unwrap();
    assert_eq!(by_source.len(), 1, "{by_source:?}");
    assert_eq!(by_source[0]["source"], "procedural");
    assert_eq!(by_source[0]["hands"], st["hands"]);
    let (a, b) = (by_source[0]["mpjpe_mm"].as_f64(), st["mpjpe_mm"].as_f64());
    assert!((a.unwrap() - b.unwrap()).abs() < 1e-9, "{a:?} {b:?}");
    // The camera-distance groups hold every hand once, and the in-view ones' errors pool to
    // the total.
    let by_distance = all["stage"]["by_camera_distance"].as_array().unwrap();
    assert_eq!(by_distance.len(), 3, "{by_distance:?}");
    let count = |k: &str| -> u64 { by_distance.iter().map(|d| d[k].as_u64().unwrap()).sum() };
    assert_eq!(count("hands"), st["hands"].as_u64().unwrap());
    assert_eq!(
        count("all_hands"),
        all["stage"]["in_view"]["hands"].as_u64().unwrap()
    );
    let pooled: f64 = by_distance
        .iter()
        .filter(|d| d["hands"].as_u64().unwrap() > 0)
        .map(|d| d["mpjpe_mm"].as_f64().unwrap() * d["hands"].as_f64().unwrap())
        .sum::<f64>()
        / st["hands"].as_f64().unwrap();
    assert!((pooled - b.unwrap()).abs() < 1e-6, "{pooled} {b:?}");
    assert_eq!(by_distance[0]["max_m"].as_f64(), Some(0.15));
    assert!(by_distance[2]["max_m"].is_null());
    assert_eq!(all["stage"]["box_enlarge"].as_f64(), Some(1.3));
    assert_eq!(all["stage"]["hand_turn_test_degrees"].as_f64(), Some(0.0));
    assert_eq!(
        all["stage"]["hand_recrop"].as_f64(),
        Some(1.5),
        "two passes by default"
    );
    // The crop boxes against the true keypoints' boxes, over the hands in view.
    let b = &all["stage"]["crop_boxes"];
    assert!(b["hands"].as_u64().unwrap() > 0, "{b}");
    let r = b["size_ratio_median"].as_f64().unwrap();
    assert!(r.is_finite() && r > 0.0, "{r}");
    let c = b["close_share"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&c), "{c}");
    // Without a presence head the crop gives no in-view evidence; with one, `--in-view crop`
    // reports the crop's flag, and every hand of the frames is counted.
    assert!(all["stage"]["in_view"]["crop"].is_null());
    let o = egomocap(
        &[
            "eval",
            "hands",
            "--hand-weights",
            p(&present),
            "--detector-weights",
            p(&det),
            "--data",
            p(&data),
            "--part",
            "stage",
            "--in-view",
            "crop",
            "--json",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f = &v["stage"]["in_view"];
    assert_eq!(f["hands"].as_u64(), Some(24), "{f}");
    let crop = f["crop"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&crop), "{f}");
    assert_eq!(f["reported"].as_f64(), Some(crop), "{f}");
    let groups = f["by_visible_joints"].as_array().unwrap();
    let counted: u64 = groups.iter().map(|g| g["hands"].as_u64().unwrap()).sum();
    assert_eq!(counted, 24, "{f}");
    // Crops placed by that detector, for training and validation alike: its keypoints are
    // kept in the run and read back when the same run starts again.
    let placed = dir.path().join("placed");
    let by_detector = || {
        train_pose(
            &placed,
            &[
                "--steps",
                "2",
                "--crops",
                "detector",
                "--detector-weights",
                p(&det),
                "--box-enlarge",
                "1.7",
                "--presence",
                "--init",
                p(&present.join("model.safetensors")),
            ],
        )
    };
    let o = by_detector();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("detecting the hands of 12 train frames"),
        "{}",
        stderr(&o)
    );
    let kept: ArrayD<f32> =
        ndarray_npy::read_npy(placed.join("detections").join("train.npy")).unwrap();
    assert_eq!(kept.shape(), &[12, 2, 21, 2]);
    assert!(kept
        .iter()
        .all(|v| v.is_finite() && (-100.0..1400.0).contains(v)));
    let o = by_detector();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("detections of 12 frames read from"),
        "{}",
        stderr(&o)
    );
    let state: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(placed.join("checkpoint").join("state.json")).unwrap(),
    )
    .unwrap();
    let d = &state["settings"]["detector_crops"];
    assert_eq!(d["box_enlarge"].as_f64(), Some(1.7), "{state}");
    assert_eq!(d["detector"].as_str(), Some(p(&det)), "{state}");
    // The detector's options belong to `--crops detector` only.
    let o = train_pose(&dir.path().join("never"), &["--box-enlarge", "1.7"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--crops detector"), "{}", stderr(&o));
    // Out-of-range stage settings are refused by name.
    for (flag, value) in [
        ("--box-enlarge", "0"),
        ("--hand-turn-test", "100"),
        ("--hand-recrop", "nan"),
    ] {
        let o = eval_hands(&["--part", "stage", flag, value]);
        assert_eq!(o.status.code(), Some(2), "{flag}: {}", stderr(&o));
        assert!(stderr(&o).contains(flag), "{}", stderr(&o));
    }
    // One pass, as the original.
    let o = eval_hands(&["--part", "stage", "--hand-recrop", "0", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let re: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(re["stage"]["hand_recrop"].is_null(), "{}", re["stage"]);
    let x = re["stage"]["all"]["mpjpe_mm"].as_f64().unwrap();
    assert!(x.is_finite() && x > 0.0 && x < 2000.0, "{x}");
    // Body and hands of every frame as a pose file, which the refiner reads with its hands.
    let poses = dir.path().join("whole.npz");
    let o = egomocap(
        &[
            "predict",
            "whole-body",
            "--hand-weights",
            p(&run),
            "--detector-weights",
            p(&det),
            "--input",
            p(&data),
            "--out",
            p(&poses),
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&poses).unwrap()).unwrap();
    let names = npz.names().unwrap();
    for k in [
        "body",
        "left_hand",
        "right_hand_uncertainty",
        "left_hand_in_view",
        "right_hand_uv",
    ] {
        assert!(
            names.iter().any(|n| n.trim_end_matches(".npy") == k),
            "{k} in {names:?}"
        );
    }
    let lh: ndarray::Array3<f32> = npz.by_name("left_hand").unwrap();
    let body: ndarray::Array3<f32> = npz.by_name("body").unwrap();
    assert_eq!(lh.shape(), &[12, 21, 3]);
    // The left hand hangs at the body's left wrist (joint 6).
    for f in 0..12 {
        for c in 0..3 {
            assert!((lh[[f, 0, c]] - body[[f, 6, c]]).abs() < 1e-5);
        }
    }
    // Full 1280×1024 frames: preprocessed for the networks, the crops cut from the frame.
    let full = dir.path().join("full");
    let o = egomocap(
        &[
            "synth",
            "--out",
            p(&full),
            "--sequences",
            "1",
            "--frames",
            "2",
            "--seed",
            "5",
            "--samples",
            "1",
            "--procedural",
            "1",
            "--size",
            "full",
            "--motions",
            &jog,
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = egomocap(
        &[
            "predict",
            "whole-body",
            "--hand-weights",
            p(&run),
            "--detector-weights",
            p(&det),
            "--input",
            p(&full.join("seq_00000/images")),
            "--out",
            p(&dir.path().join("full.npz")),
            "--json",
            // Both flip averagings run on the full-frame path too.
            "--flip-test",
            "--detector-flip-test",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    // Every part of the evaluation reads the full frames too, the stage cutting its crops from
    // them as `predict` does.
    // Two frames, two hands each.
    let o = eval_hands_on(&full, &["--part", "detector", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(e["detector"]["all"]["hands"], 4, "{e}");
    // The crops from the 256² input by default, from the full frames when asked.
    let mut stage_mm = Vec::new();
    for (from, frames) in [("input", false), ("frames", true)] {
        let args = ["--part", "stage", "--hand-crops-from", from, "--json"];
        let o = eval_hands_on(&full, &args);
        assert!(o.status.success(), "{from}: {}", stderr(&o));
        let e: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        assert_eq!(e["stage"]["crops_from_frames"], frames, "{e}");
        assert_eq!(e["stage"]["in_view"]["hands"], 4, "{e}");
        stage_mm.push(e["stage"]["all"]["mpjpe_mm"].as_f64().unwrap());
    }
    assert_ne!(
        stage_mm[0], stage_mm[1],
        "the two crops give the same hands"
    );
    // The JSON is the pose file: its arrays under their names.
    assert_eq!(v["right_hand"].as_array().unwrap().len(), 2);
    assert_eq!(v["right_hand"][0].as_array().unwrap().len(), 21);
    assert_eq!(v["left_hand_in_view"].as_array().unwrap().len(), 2);
    assert_eq!(v["right_hand_uv"][1][20].as_array().unwrap().len(), 2);
    let refined = dir.path().join("refined.npz");
    let o = egomocap(
        &[
            "refine",
            "--input",
            p(&poses),
            "--out",
            p(&refined),
            "--method",
            "gaussian",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&refined).unwrap()).unwrap();
    let rh: ndarray::Array3<f32> = npz.by_name("right_hand").unwrap();
    assert_eq!(rh.shape(), &[12, 21, 3]);
    // Both files scored against the labels: the refined one's "before" row is the
    // prediction's, and the hands and flags of all 24 hands are there.
    let eval_poses = |file: &Path| -> serde_json::Value {
        let args = [
            "eval",
            "poses",
            "--pred",
            p(file),
            "--data",
            p(&data),
            "--json",
        ];
        let o = egomocap(&args, "");
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str(&stdout(&o)).unwrap()
    };
    let (before, after) = (eval_poses(&poses), eval_poses(&refined));
    assert_eq!(after["body_input"], before["body"]);
    assert_ne!(after["body"], before["body"]);
    // Refined again: the input stays the network's estimate.
    let twice = dir.path().join("twice.npz");
    let args = [
        "refine",
        "--input",
        p(&refined),
        "--out",
        p(&twice),
        "--method",
        "gaussian",
    ];
    let o = egomocap(&args, "");
    assert!(o.status.success(), "{}", stderr(&o));
    let again = eval_poses(&twice);
    assert_eq!(again["body_input"], before["body"]);
    assert_ne!(again["body"], after["body"]);
    let flags = &after["hands"]["in_view"];
    assert_eq!(flags["hands"], 24, "{after}");
    let in_view = flags["labelled_in_view"].as_u64().unwrap();
    assert_eq!(after["hands"]["all"]["hands"].as_u64(), Some(in_view));
    let v = &all["pose"];
    let crops = v["crops"].as_u64().unwrap();
    assert!(crops > 0);
    assert_eq!(
        v["left"]["crops"].as_u64().unwrap() + v["right"]["crops"].as_u64().unwrap(),
        crops
    );
    for k in ["mpjpe_mm", "pa_mpjpe_mm"] {
        let x = v[k].as_f64().unwrap();
        assert!(x.is_finite() && x > 0.0 && x < 500.0, "{k} = {x}");
    }
    assert_eq!(v["per_joint_mm"].as_object().unwrap().len(), 21);
    // A dataset without crops: a clear error that says how to make them.
    let plain = dir.path().join("plain");
    let o = egomocap(
        &[
            "synth",
            "--out",
            p(&plain),
            "--sequences",
            "1",
            "--frames",
            "2",
            "--samples",
            "1",
            "--procedural",
            "1",
            "--motions",
            &jog,
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = egomocap(
        &[
            "eval",
            "hands",
            "--hand-weights",
            p(&run),
            "--data",
            p(&plain),
            "--part",
            "pose",
        ],
        "",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--hand-crops"), "{}", stderr(&o));
}

#[test]
fn hand_training_refuses_validation_frames_of_another_lens() {
    let dir = tempfile::tempdir().unwrap();
    let egosyn = shared("calibration/fisheye.calibration.json");
    let (ours, theirs) = (dir.path().join("ours"), dir.path().join("theirs"));
    assert!(one_jog_frame(&ours, &[]).status.success());
    assert!(one_jog_frame(&theirs, &["--calib", &egosyn])
        .status
        .success());
    for network in ["hand-pose", "hand-detector"] {
        let out = dir.path().join(network);
        let o = egomocap(
            &[
                "train",
                network,
                "--data",
                p(&ours),
                "--val",
                p(&theirs),
                "--out",
                p(&out),
                "--steps",
                "1",
            ],
            "",
        );
        says(&o, false, "validate on frames of the lens");
        says(&o, false, "egosyn");
    }
}
