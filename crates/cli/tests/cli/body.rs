//! The body network: `predict body`, `eval body`, `view`, `train body`, `train curve`.

use std::path::Path;

use crate::*;

#[test]
fn predict_and_eval_body_run_the_shipped_model_and_name_bad_images() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    jog_dataset(&ds, 3, 4);
    let poses = dir.path().join("out/poses.npz");
    let o = egomocap(
        &[
            "predict",
            "body",
            "--input",
            p(&ds),
            "--out",
            p(&poses),
            "--json",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["frames"].as_array().unwrap().len(), 3);
    assert_eq!(v["frames"][0], "seq_00000/images/000000.jpg");
    assert_eq!(v["body"][0].as_array().unwrap().len(), 15);
    // The pose file holds the documented arrays.
    let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&poses).unwrap()).unwrap();
    let body: ndarray::Array3<f32> = npz.by_name("body").unwrap();
    assert_eq!(body.shape(), &[3, 15, 3]);
    let unc: ndarray::Array2<f32> = npz.by_name("body_uncertainty").unwrap();
    assert!(unc.iter().all(|u| (0.0..=1.0).contains(u)));
    // A synthetic dataset's frame rate (the generator's default, 30 frames/s) is recorded.
    let fps: ndarray::Array0<f32> = npz.by_name("fps").unwrap();
    assert_eq!(fps.into_scalar(), 30.0);
    assert_eq!(v["fps"], 30.0);
    // Stopped after a frame and resumed: the same file as in one go, the part removed.
    let part = dir.path().join("out/part.npz");
    let kept = dir.path().join("out/part.npz.partial");
    let predict = |extra: &[&str]| {
        let mut args = vec!["predict", "body", "--input", p(&ds), "--out", p(&part)];
        args.extend_from_slice(extra);
        egomocap(&args, "")
    };
    says(
        &predict(&["--batch", "1", "--stop-after", "1"]),
        true,
        "stopped after 1 input frames",
    );
    assert!(!part.exists() && kept.join("part-00000.npz").exists());
    says(
        &predict(&["--batch", "2"]),
        false,
        "other inputs or settings",
    );
    says(
        &predict(&["--batch", "1"]),
        true,
        "resuming after 1 input frames",
    );
    // Weights given as a run folder whose weights change between the stop and the resume
    // (a training that moved on) are other settings: the part is not continued.
    let run = dir.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/body-small-deep");
    for f in ["config.json", "model.safetensors"] {
        std::fs::copy(shipped.join(f), run.join(f)).unwrap();
    }
    let by_run = |extra: &[&str]| {
        let out = dir.path().join("out/by-run.npz");
        let mut args = vec!["predict", "body", "--input", p(&ds), "--out", p(&out)];
        args.extend_from_slice(&["--weights", p(&run), "--batch", "1"]);
        args.extend_from_slice(extra);
        egomocap(&args, "")
    };
    says(
        &by_run(&["--stop-after", "1"]),
        true,
        "stopped after 1 input frames",
    );
    let weights = std::fs::File::options()
        .write(true)
        .open(run.join("model.safetensors"))
        .unwrap();
    let later = std::time::SystemTime::now() + std::time::Duration::from_secs(60);
    weights.set_modified(later).unwrap();
    drop(weights);
    says(&by_run(&[]), false, "other inputs or settings");
    let whole = dir.path().join("out/whole.npz");
    let one_go = [
        "predict",
        "body",
        "--input",
        p(&ds),
        "--batch",
        "1",
        "--out",
        p(&whole),
    ];
    let o = egomocap(&one_go, "");
    assert!(o.status.success(), "{}", stderr(&o));
    let same = |a: &Path, b: &Path| std::fs::read(a).unwrap() == std::fs::read(b).unwrap();
    assert!(same(&part, &whole));
    assert!(!kept.exists());
    // A stop at or past the last frame is no stop.
    std::fs::remove_file(&part).unwrap();
    says(
        &predict(&["--batch", "1", "--stop-after", "3"]),
        true,
        "wrote",
    );
    assert!(same(&part, &whole) && !kept.exists());
    // --json printed the file's arrays.
    assert_eq!(v["body"][2][7][1], body[[2, 7, 1]] as f64);
    assert_eq!(v["body_uncertainty"][1][9], unc[[1, 9]] as f64);
    assert_eq!(v["body_uv"][0].as_array().unwrap().len(), 15);
    assert_eq!(v["body_hm"][0].as_array().unwrap().len(), 15);
    // Drawn over its frames: a sheet of all three (the 256² inputs at 2×) and one picture each.
    let sheet = dir.path().join("view/sheet.png");
    let each = dir.path().join("view/frames");
    let args = [
        "view",
        "--pred",
        p(&poses),
        "--input",
        p(&ds),
        "--out",
        p(&sheet),
    ];
    let o = egomocap(&[&args[..], &["--each", p(&each)]].concat(), "");
    says(&o, true, "wrote 3 pictures");
    let png = image::open(&sheet).unwrap().to_rgb8();
    assert_eq!(png.width(), 3 * (512 + 4) + 4);
    let count = |png: &image::RgbImage, c: [u8; 3]| png.pixels().filter(|p| p.0 == c).count();
    let red = count(&png, [240, 40, 40]);
    assert!(red > 200, "{red} pixels of the body's colour");
    // With the labels: the true skeletons in green as well.
    says(
        &egomocap(&[&args[..], &["--truth"]].concat(), ""),
        true,
        "wrote",
    );
    let with_truth = image::open(&sheet).unwrap().to_rgb8();
    let green = [40, 230, 60];
    assert!(count(&with_truth, green) > count(&png, green) + 200);
    let one = image::open(each.join("seq_00000_images_000001.png")).unwrap();
    assert_eq!((one.width(), one.height()), (512, 512));
    assert_eq!(std::fs::read_dir(&each).unwrap().count(), 3);
    // With the side view: each frame beside its panel, two frames a row; the panel has the
    // body (red) and the truth (green) on it as well.
    let side = dir.path().join("view/side");
    says(
        &egomocap(
            &[&args[..], &["--side", "--truth", "--each", p(&side)]].concat(),
            "",
        ),
        true,
        "wrote 3 pictures",
    );
    let sheet_side = image::open(&sheet).unwrap().to_rgb8();
    assert_eq!(sheet_side.width(), 2 * (1024 + 4) + 4);
    let one = image::open(side.join("seq_00000_images_000001.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(one.dimensions(), (1024, 512));
    let panel = image::imageops::crop_imm(&one, 512, 0, 512, 512).to_image();
    assert!(count(&panel, [240, 40, 40]) > 100 && count(&panel, green) > 100);
    // Another folder: the first frame it lacks is named.
    let args = [
        "view",
        "--pred",
        p(&poses),
        "--input",
        p(dir.path()),
        "--out",
        p(&sheet),
    ];
    says(
        &egomocap(&args, ""),
        false,
        "frame seq_00000/images/000000.jpg is not in",
    );
    // Scores on the same frames, with the eval command's keys.
    let o = egomocap(&["eval", "body", "--data", p(&ds), "--json"], "");
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["mpjpe_mm"].as_f64().unwrap() > 0.0 && v["frames"] == 3);
    assert!(v.get("uncertainty").is_some());
    // One sequence, one motion: its group holds every frame.
    assert_eq!(v["by_motion"].as_array().unwrap().len(), 1, "{v}");
    assert_eq!(v["by_motion"][0]["frames"], 3);
    assert_eq!(v["by_motion"][0]["mpjpe_mm"], v["mpjpe_mm"]);
    // The predictions of a dataset at another frame rate than the prior's are refused by the
    // prior's bench: the same dataset, its meta.json saying 60 frames/s.
    let ds60 = dir.path().join("ds60");
    for entry in ["seq_00000/images", "seq_00000"] {
        std::fs::create_dir_all(ds60.join(entry)).unwrap();
    }
    for file in ["seq_00000/labels.npz", "seq_00000/info.json"] {
        std::fs::copy(ds.join(file), ds60.join(file)).unwrap();
    }
    let meta = std::fs::read_to_string(ds.join("meta.json")).unwrap();
    assert!(meta.contains("\"fps\": 30.0"), "{meta}");
    std::fs::write(
        ds60.join("meta.json"),
        meta.replace("\"fps\": 30.0", "\"fps\": 60.0"),
    )
    .unwrap();
    let args = [
        "eval",
        "prior",
        "--predictions",
        p(&poses),
        "--data",
        p(&ds60),
    ];
    says(&egomocap(&args, ""), false, "60 frames/s, the prior 30");
    // The pose file scored against the dataset's labels by `eval poses` gives what `eval
    // body` computed from the network's output directly.
    let o = egomocap(
        &[
            "eval",
            "poses",
            "--pred",
            p(&poses),
            "--data",
            p(&ds),
            "--json",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(
        (s["frames"].as_u64(), s["sequences"].as_u64()),
        (Some(3), Some(1))
    );
    for key in ["mpjpe_mm", "pa_mpjpe_mm", "ba_mpjpe_mm"] {
        let (a, b) = (s["body"][key].as_f64().unwrap(), v[key].as_f64().unwrap());
        assert!((a - b).abs() < 0.01, "{key}: {a} vs {b}");
    }
    assert!(s["body"]["accel_error_mm"].as_f64().unwrap() > 0.0, "{s}");
    assert!(s["hands"].is_null() && s["body_input"].is_null(), "{s}");
    // Against another dataset its frames are named as missing.
    let other = dir.path().join("other");
    jog_dataset(&other, 2, 5);
    let o = egomocap(
        &["eval", "poses", "--pred", p(&poses), "--data", p(&other)],
        "",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("frame 2 (seq_00000/images/000002.jpg)"),
        "{}",
        stderr(&o)
    );
    // Flip averaging scores the same frames differently; the sheet holds the one motion's
    // median and worst frame side by side (two 512² tiles).
    let sheet = dir.path().join("sheet.png");
    let o = egomocap(
        &[
            "eval",
            "body",
            "--data",
            p(&ds),
            "--json",
            "--flip-test",
            "--sheet",
            p(&sheet),
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let f: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(f["frames"], 3);
    assert_ne!(f["mpjpe_mm"], v["mpjpe_mm"]);
    assert_eq!(
        (f["flip_test"].as_bool(), v["flip_test"].as_bool()),
        (Some(true), Some(false))
    );
    let png = image::open(&sheet).unwrap();
    assert!(
        png.width() > 2 * 512 && png.width() < 3 * 512,
        "{}",
        png.width()
    );
    assert!(
        png.height() > 512 && png.height() < 2 * 512,
        "{}",
        png.height()
    );
    // Roll averaging: other scores again; an angle past 45° is refused by name.
    let o = egomocap(
        &[
            "eval",
            "body",
            "--data",
            p(&ds),
            "--json",
            "--roll-test",
            "5",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(r["roll_test_degrees"].as_f64(), Some(5.0));
    assert_ne!(r["mpjpe_mm"], v["mpjpe_mm"]);
    assert_ne!(r["mpjpe_mm"], f["mpjpe_mm"]);
    let o = egomocap(&["eval", "body", "--data", p(&ds), "--roll-test", "60"], "");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--roll-test"), "{}", stderr(&o));
    // A folder with a broken image: exit code 2, the file named, nothing written.
    let imgs = dir.path().join("imgs");
    std::fs::create_dir_all(&imgs).unwrap();
    std::fs::copy(ds.join("seq_00000/images/000000.jpg"), imgs.join("a.jpg")).unwrap();
    std::fs::write(imgs.join("b.jpg"), b"not a jpeg").unwrap();
    let bad = dir.path().join("bad.npz");
    let o = egomocap(
        &["predict", "body", "--input", p(&imgs), "--out", p(&bad)],
        "",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("b.jpg"), "{}", stderr(&o));
    assert!(!bad.exists());
    let o = egomocap(
        &[
            "predict",
            "body",
            "--input",
            p(&imgs),
            "--out",
            p(&bad),
            "--skip-bad",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(bad.exists() && stderr(&o).contains("skipped"));
    // Another 1280×1024 camera (the synthetic EgoWholeBody one): other rays, other joints.
    std::fs::remove_file(imgs.join("b.jpg")).unwrap();
    let one = |calib: Option<&str>| {
        let out = dir.path().join("calib.npz");
        let mut a = vec!["predict", "body", "--input", p(&imgs), "--out", p(&out)];
        if let Some(c) = calib {
            a.extend(["--calib", c]);
        }
        let o = egomocap(&a, "");
        assert!(o.status.success(), "{}", stderr(&o));
        let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&out).unwrap()).unwrap();
        let body: ndarray::Array3<f32> = npz.by_name("body").unwrap();
        // A folder of images has no frame rate unless told.
        assert!(npz
            .by_name::<ndarray::OwnedRepr<f32>, ndarray::Ix0>("fps")
            .is_err());
        (body, stderr(&o))
    };
    let egosyn = shared("calibration/fisheye.calibration.json");
    let (builtin, said) = one(None);
    assert!(
        said.contains("built-in") && !said.contains("note:"),
        "{said}"
    );
    let (other, said) = one(Some(&egosyn));
    assert!(said.contains("fisheye.calibration.json"), "{said}");
    // The shipped network learned the 01_12 lens: running it through another is said.
    assert!(
        said.contains("note: model") && said.contains("camera \"egosyn\""),
        "{said}"
    );
    let moved = builtin
        .iter()
        .zip(other.iter())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(moved > 1e-3, "the calibration changed nothing ({moved} m)");
    // A calibration of another size is refused, naming the size.
    let text = std::fs::read_to_string(&egosyn).unwrap();
    let small = dir.path().join("small.json");
    std::fs::write(&small, text.replacen("1280, 1024", "640, 512", 1)).unwrap();
    let o = egomocap(
        &[
            "predict",
            "body",
            "--input",
            p(&imgs),
            "--out",
            p(&bad),
            "--calib",
            p(&small),
        ],
        "",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("640×512"), "{}", stderr(&o));
    // A dataset's broken frame: named, or skipped with --skip-bad.
    std::fs::write(ds.join("seq_00000/images/000001.jpg"), b"not a jpeg").unwrap();
    let ds_out = dir.path().join("ds-bad.npz");
    let run = |extra: &[&str]| {
        let mut args = vec!["predict", "body", "--input", p(&ds), "--out", p(&ds_out)];
        args.extend_from_slice(extra);
        egomocap(&args, "")
    };
    says(&run(&[]), false, "000001.jpg");
    says(&run(&["--skip-bad"]), true, "skipped");
    let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&ds_out).unwrap()).unwrap();
    let body: ndarray::Array3<f32> = npz.by_name("body").unwrap();
    // The broken frame is kept as a placeholder, flagged unreadable: the timeline stays whole.
    assert_eq!(body.shape(), &[3, 15, 3]);
    let valid: ndarray::Array1<f32> = npz.by_name("frame_valid").unwrap();
    assert_eq!(valid.to_vec(), [1.0, 0.0, 1.0]);
}

#[test]
fn train_body_stops_after_a_step_and_the_same_command_finishes_the_schedule() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    jog_dataset(&ds, 4, 5);
    let run = dir.path().join("run");
    let train_into = |run: &Path, extra: &[&str]| {
        let mut args = vec![
            "train",
            "body",
            "--data",
            p(&ds),
            "--val",
            p(&ds),
            "--preset",
            "tiny",
            "--out",
            p(run),
            "--steps",
            "4",
            "--batch",
            "2",
            "--warmup",
            "1",
            "--checkpoint-every",
            "10",
            "--validate-every",
            "10",
            "--val-frames",
            "2",
        ];
        args.extend_from_slice(extra);
        egomocap(&args, "")
    };
    let train = |extra: &[&str]| train_into(&run, extra);
    let logged_steps = || {
        std::fs::read_to_string(run.join("log.jsonl"))
            .unwrap()
            .lines()
            .filter(|l| l.contains("loss_mm"))
            .count()
    };
    // Stopping at or after the schedule's end is refused.
    let o = train(&["--stop-after", "4"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--stop-after 4 must be below --steps 4"),
        "{}",
        stderr(&o)
    );
    // Step 2 is saved although it is no checkpoint step, and nothing is exported.
    let o = train(&["--stop-after", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("stopped after step 2"),
        "{}",
        stderr(&o)
    );
    assert_eq!(logged_steps(), 2);
    assert!(run.join("checkpoint/state.json").exists());
    assert!(!run.join("model.safetensors").exists());
    // Asked again, it does not train past the step.
    let o = train(&["--stop-after", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("nothing to do"), "{}", stderr(&o));
    assert_eq!(logged_steps(), 2);
    // The part-way weights can be exported.
    let part = dir.path().join("part.safetensors");
    let o = egomocap(&["train", "export", p(&run), "--out", p(&part)], "");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("checkpoint of step 2"),
        "{}",
        stderr(&o)
    );
    // The run folder scores its checkpoint; the exported file, alone, needs the run's
    // configuration, and with it scores the same.
    let score = |weights: &[&str]| {
        let mut args = vec!["eval", "body", "--data", p(&ds), "--frames", "2", "--json"];
        args.extend_from_slice(weights);
        let o = egomocap(&args, "");
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["mpjpe_mm"].as_f64().unwrap()
    };
    let from_folder = score(&["--weights", p(&run)]);
    let cfg = run.join("config.json");
    assert_eq!(
        score(&["--weights", p(&part), "--config", p(&cfg)]),
        from_folder
    );
    let o = egomocap(
        &["eval", "body", "--data", p(&ds), "--weights", p(&part)],
        "",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let want = format!(
        "{}: no such configuration",
        dir.path().join("config.json").display()
    );
    assert!(stderr(&o).contains(&want), "{}", stderr(&o));
    // A folder without one says so.
    let o = egomocap(&["train", "export", p(dir.path()), "--out", p(&part)], "");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no checkpoint to export"),
        "{}",
        stderr(&o)
    );
    // Without the flag the schedule resumes at step 3 and finishes.
    let o = train(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("resuming at step 2"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    assert_eq!(logged_steps(), 4);
    assert!(run.join("model.safetensors").exists());
    // A further stage starts from the run's folder: its exported weights.
    let next = dir.path().join("next");
    let o = train_into(&next, &["--init", p(&run), "--stop-after", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let want = format!("starting from {}", run.join("model.safetensors").display());
    assert!(stderr(&o).contains(&want), "{}", stderr(&o));
    // A set whose second sequence is not written yet (being rendered) trains, with a warning
    // that names it.
    let meta = std::fs::read_to_string(ds.join("meta.json")).unwrap();
    assert!(meta.contains("\"sequences\": 1,"), "{meta}");
    let meta = meta.replace("\"sequences\": 1,", "\"sequences\": 2,");
    std::fs::write(ds.join("meta.json"), meta).unwrap();
    let o = train_into(&dir.path().join("partial"), &["--stop-after", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!(
            "warning: {}: 1 of its 2 sequences are finished",
            ds.display()
        )),
        "{}",
        stderr(&o)
    );
    // --data and --val are one folder here: it is named once.
    assert_eq!(stderr(&o).matches("warning:").count(), 1, "{}", stderr(&o));
}

#[test]
fn train_curve_compare_draws_runs_side_by_side_and_refuses_a_mixed_set() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, log: &str| {
        let r = dir.path().join(name);
        std::fs::create_dir_all(&r).unwrap();
        std::fs::write(r.join("log.jsonl"), log).unwrap();
        r
    };
    let body = "{\"step\":1,\"loss_mm\":300.0,\"elapsed_s\":1.0}\n\
                {\"step\":2,\"loss_mm\":250.0,\"elapsed_s\":2.0}\n\
                {\"step\":2,\"val_mpjpe_mm\":260.0,\"elapsed_s\":3.0}\n";
    let (a, b) = (run("fisheye", body), run("plain", body));
    let out = dir.path().join("ablation.png");
    let o = egomocap(
        &[
            "train",
            "curve",
            "--compare",
            p(&a),
            p(&b),
            "--out",
            p(&out),
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("2 runs compared"), "{}", stderr(&o));
    let img = image::open(&out).unwrap();
    assert!(img.width() > 400 && img.height() > 200);

    let prior = run("prior", "{\"step\":1,\"loss\":0.5,\"elapsed_s\":1.0}\n");
    let o = egomocap(
        &[
            "train",
            "curve",
            "--compare",
            p(&a),
            p(&prior),
            "--out",
            p(&out),
        ],
        "",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("prior/log.jsonl"), "{}", stderr(&o));
}
