//! `synth` and `mocap`: datasets and motion files.

use crate::*;

#[test]
fn a_folder_that_is_no_dataset_is_named_and_an_unreadable_meta_its_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("preview.png");
    let o = egomocap(&["synth", "preview", p(dir.path()), "--out", p(&out)], "");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains(&format!(
            "{}: not a synthetic dataset: it has no meta.json",
            dir.path().display()
        )),
        "{e}"
    );
    assert!(!out.exists());
    // A folder that is not there is called so, by every command that reads a dataset.
    let none = dir.path().join("none");
    for args in [
        vec!["synth", "stats", p(&none)],
        vec!["eval", "body", "--data", p(&none)],
    ] {
        let o = egomocap(&args, "");
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let e = stderr(&o);
        assert!(
            e.contains(&format!("{}: no such folder", none.display())),
            "{e}"
        );
    }
    // The io error's text once: the dataset error's own message already holds it.
    std::fs::create_dir(dir.path().join("meta.json")).unwrap();
    let o = egomocap(&["synth", "stats", p(dir.path())], "");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("meta.json"), "{e}");
    assert_eq!(e.matches("(os error").count(), 1, "{e}");
}

#[test]
fn mocap_info_recognises_every_format() {
    for (file, profile) in [
        ("mocap/cmu/131_01.bvh", "cmu-3dsmax-bvh"),
        ("mocap/cmu/01_01.bvh", "motionbuilder-bvh"),
        ("mocap/cmu/01_01.amc", "cmu-asf"),
        ("mocap/deepmimic/humanoid3d_kick.txt", "deepmimic"),
    ] {
        let o = egomocap(&["mocap", "info", &shared(file)], "");
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        assert_eq!(v["body_profile"], profile, "{file}");
        assert!(v["frames"].as_u64().unwrap() > 10);
    }
    let o = egomocap(&["mocap", "info", "/nonexistent/take.bvh"], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("/nonexistent/take.bvh"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn mocap_view_draws_a_contact_sheet() {
    let dir = tempfile::tempdir().unwrap();
    let jog = shared("mocap/deepmimic/humanoid3d_jog.txt");
    let view = |out: &Path, extra: &[&str]| {
        let mut args = vec!["mocap", "view", &jog, "--out", p(out), "--frames", "4"];
        args.extend_from_slice(extra);
        let o = egomocap(&args, "");
        assert!(o.status.success(), "{}", stderr(&o));
        image::open(out).unwrap().to_rgb8()
    };
    let img = view(&dir.path().join("sheet.png"), &[]);
    assert_eq!(img.dimensions(), (2 * 426 + 3 * 4, 2 * 341 + 3 * 4));
    // Something was drawn besides the background and the image circle.
    let coloured = img
        .pixels()
        .filter(|p| p.0.iter().max().unwrap() - p.0.iter().min().unwrap() > 60)
        .count();
    assert!(coloured > 200, "{coloured} coloured pixels");
    // Through another camera: the first tile's image circle sits where its principal point
    // says, (659.71 − 614.67) / 3 = 15.0 tile pixels right of the 01_12 camera's.
    let disc_x = |img: &image::RgbImage| {
        let xs: Vec<f64> = (0..426)
            .flat_map(|x| (0..341).map(move |y| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x + 4, y + 4).0 == [38, 38, 44])
            .map(|(x, _)| f64::from(x))
            .collect();
        xs.iter().sum::<f64>() / xs.len() as f64
    };
    let egosyn = shared("calibration/fisheye.calibration.json");
    let other = view(&dir.path().join("egosyn.png"), &["--calib", &egosyn]);
    let shift = disc_x(&other) - disc_x(&img);
    assert!((shift - 15.0).abs() < 1.5, "the circle moved {shift} px");
}

#[test]
fn synth_generates_resumes_previews_and_summarises() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds");
    let jog = shared("mocap/deepmimic/humanoid3d_jog.txt");
    let args = [
        "synth",
        "--out",
        p(&out),
        "--sequences",
        "2",
        "--frames",
        "3",
        "--seed",
        "9",
        "--samples",
        "1",
        "--motions",
        &jog,
    ];
    let o = egomocap(&args, "");
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "meta.json",
        "seq_00000/labels.npz",
        "seq_00001/images/000002.jpg",
        "seq_00001/info.json",
    ] {
        assert!(out.join(f).exists(), "no {f}");
    }
    assert_eq!(
        image::image_dimensions(out.join("seq_00000/images/000000.jpg")).unwrap(),
        (256, 256)
    );
    // A rerun finds everything done; a rerun with other settings is refused.
    let o = egomocap(&args, "");
    assert!(
        o.status.success() && stderr(&o).contains("2 of 2 sequences already complete"),
        "{}",
        stderr(&o)
    );
    let o = egomocap(
        &[
            "synth",
            "--out",
            p(&out),
            "--sequences",
            "2",
            "--frames",
            "4",
            "--motions",
            &jog,
        ],
        "",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));

    let sheet = dir.path().join("sheet.png");
    let o = egomocap(
        &[
            "synth",
            "preview",
            p(&out),
            "--out",
            p(&sheet),
            "--frames",
            "4",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(sheet.exists());
    let o = egomocap(&["synth", "stats", p(&out)], "");
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["frames"], 6);
    assert_eq!(v["camera"], "fisheye.calibration_01_12.json (built in)");
    assert!(v["body"][0]["visible"].as_f64().unwrap() >= 0.0);
}

#[test]
fn synth_renders_through_the_camera_of_calib_and_keeps_it_in_meta() {
    let dir = tempfile::tempdir().unwrap();
    let run = one_jog_frame;
    // The 01_12 camera given as its file changes nothing in meta.json.
    let (plain, named) = (dir.path().join("plain"), dir.path().join("named"));
    assert!(run(&plain, &[]).status.success());
    let shared_file = calib("fisheye.calibration_01_12.json");
    let o = run(&named, &["--calib", &shared_file]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(plain.join("meta.json")).unwrap(),
        std::fs::read(named.join("meta.json")).unwrap()
    );
    // A camera for frames resized to 640×512: refused for the 256² input, rendered full size.
    let small = dir.path().join("small.txt");
    let o = egomocap(
        &[
            "camera",
            "export",
            "--calib",
            &shared_file,
            "--resize",
            "640,512",
            "--out",
            p(&small),
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&dir.path().join("refused"), &["--calib", p(&small)]);
    says(&o, false, "640×512");
    says(&o, false, "camera export");
    assert!(!dir.path().join("refused").join("meta.json").exists());
    let full = dir.path().join("full");
    let o = run(&full, &["--calib", p(&small), "--size", "full"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        image::image_dimensions(full.join("seq_00000/images/000000.jpg")).unwrap(),
        (640, 512)
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(full.join("meta.json")).unwrap()).unwrap();
    let camera = &meta["settings"]["camera"];
    assert_eq!(camera["size_px"], serde_json::json!([640, 512]));
    // Half the size: the principal point (614.67, 527.48) maps to ((614.67 + 0.5) / 2 − 0.5, …).
    let c = camera["principal_point_px"].as_array().unwrap();
    assert!((c[0].as_f64().unwrap() - 307.084437).abs() < 1e-6, "{c:?}");
    assert!((c[1].as_f64().unwrap() - 263.4895005).abs() < 1e-6, "{c:?}");
    assert!(meta["calibration"]
        .as_str()
        .unwrap()
        .ends_with("(in settings.camera)"));
    let o = egomocap(&["synth", "stats", p(&full)], "");
    let stats: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(stats["camera"], camera["name"]);
    // Kannala–Brandt cameras are refused: the networks unproject through OCamCalib.
    let kb = dir.path().join("kb.json");
    std::fs::write(
        &kb,
        r#"{ "model": "kannala-brandt", "name": "kb", "size": [1280, 1024],
             "fx": 310.5, "fy": 310.2, "cx": 640.1, "cy": 511.7, "k": [0.02, -0.01, 0.003, -0.0004] }"#,
    )
    .unwrap();
    says(
        &run(&dir.path().join("kb"), &["--calib", p(&kb)]),
        false,
        "Kannala",
    );
}

/// Every file below `dir` with its bytes, by path relative to `dir`.
fn tree_bytes(dir: &std::path::Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let path = e.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path
                    .strip_prefix(dir)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                out.insert(rel, std::fs::read(&path).unwrap());
            }
        }
    }
    out
}

#[test]
fn a_corpus_renders_in_shards_that_merge_into_the_one_run_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let corpus = dir.path().join("corpus");
    let mocap = dir.path().join("mocap");
    std::fs::create_dir_all(&mocap).unwrap();
    for f in ["131_01.bvh", "01_01.bvh"] {
        std::fs::copy(shared(&format!("mocap/cmu/{f}")), mocap.join(f)).unwrap();
    }
    let o = egomocap(
        &[
            "mocap",
            "corpus",
            "build",
            "--from",
            p(&mocap),
            "--out",
            p(&corpus),
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("2 clips"), "{}", stdout(&o));
    let o = egomocap(&["mocap", "corpus", "stats", p(&corpus), "--json"], "");
    assert!(o.status.success(), "{}", stderr(&o));
    let stats: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(stats["clips"], 2);
    let render = |out: &std::path::Path, shard: Option<&str>| {
        let mut args = vec![
            "synth",
            "--corpus",
            p(&corpus),
            "--split",
            "train",
            "--sequences",
            "5",
            "--frames",
            "2",
            "--seed",
            "4",
            "--samples",
            "1",
            "--out",
            p(out),
        ];
        if let Some(s) = shard {
            args.extend(["--shard", s]);
        }
        let o = egomocap(&args, "");
        assert!(o.status.success(), "{}", stderr(&o));
    };
    // Both clips are CMU subjects 1 and 131; whichever the split put in train renders.
    let whole = dir.path().join("whole");
    let o = egomocap(
        &[
            "mocap",
            "corpus",
            "build",
            "--from",
            p(&mocap),
            "--out",
            p(&corpus),
            "--test-share",
            "0",
            "--validation-share",
            "0",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    render(&whole, None);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    render(&a, Some("1/2"));
    render(&b, Some("2/2"));
    assert!(a.join("seq_00000").exists() && !a.join("seq_00001").exists());
    assert!(b.join("seq_00001").exists() && !b.join("seq_00002").exists());
    let merged = dir.path().join("merged");
    let o = egomocap(&["synth", "merge", p(&a), p(&b), "--out", p(&merged)], "");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        tree_bytes(&merged),
        tree_bytes(&whole),
        "merged shards = one run"
    );
    // A missing shard is named; a bad shard specification exits 2.
    let lone = dir.path().join("lone");
    let o = egomocap(&["synth", "merge", p(&a), "--out", p(&lone)], "");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("in no shard"), "{}", stderr(&o));
    let o = egomocap(
        &[
            "synth",
            "--corpus",
            p(&corpus),
            "--shard",
            "3/2",
            "--out",
            p(&lone),
        ],
        "",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn an_unmappable_bvh_exits_2_naming_the_joints_it_lacks() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("robot.bvh");
    std::fs::write(
        &f,
        "HIERARCHY\nROOT base\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  JOINT link1\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n      OFFSET 0 10 0\n    }\n  }\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0 0 0 0\n",
    )
    .unwrap();
    let o = egomocap(
        &[
            "mocap",
            "view",
            p(&f),
            "--out",
            p(&dir.path().join("v.png")),
        ],
        "",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    for needle in ["robot.bvh", "right_elbow", "base, link1", "--joint-map"] {
        assert!(
            stderr(&o).contains(needle),
            "{needle:?} not in {}",
            stderr(&o)
        );
    }
}

#[test]
fn synth_body_mesh_says_so_in_meta_and_a_missing_body_model_is_named_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds");
    let jog = shared("mocap/deepmimic/humanoid3d_jog.txt");
    let args = [
        "synth",
        "--out",
        p(&out),
        "--sequences",
        "1",
        "--frames",
        "2",
        "--samples",
        "1",
        "--motions",
        &jog,
        "--body",
        "mesh",
    ];
    let o = egomocap(&args, "");
    assert!(o.status.success(), "{}", stderr(&o));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["settings"]["body"], "mesh");
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("seq_00000/info.json")).unwrap())
            .unwrap();
    assert_eq!(info["body"]["kind"], "mesh");
    let h = info["body"]["height_m"].as_f64().unwrap();
    assert!((1.5..=2.0).contains(&h), "{h}");
    // Without the body model: exit 2, the folder named, no meta.json.
    let other = dir.path().join("none");
    let missing = dir.path().join("no-bodymodel");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_egomocap"))
        .args([
            "synth",
            "--out",
            p(&other),
            "--sequences",
            "1",
            "--frames",
            "1",
            "--motions",
            &jog,
            "--body",
            "mesh",
        ])
        .env("EGOMOCAP_BODYMODEL_DIR", &missing)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains(p(&missing)), "{}", stderr(&o));
    assert!(!other.join("meta.json").exists());
}
