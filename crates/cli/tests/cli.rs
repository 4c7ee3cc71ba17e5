//! The `egomocap` binary as scripts call it: arguments, stdin/stdout, files and exit codes.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use ndarray::{Array3, ArrayD};

fn egomocap(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_egomocap"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    // The binary may exit before reading stdin (a bad argument): a broken pipe is expected then.
    let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    child.wait_with_output().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts that the command succeeded (`ok`) or was refused as bad input (exit 2), saying
/// `text` on stderr.
fn says(o: &Output, ok: bool, text: &str) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(if ok { 0 } else { 2 }), "{e}");
    assert!(e.contains(text), "wanted {text:?} in: {e}");
}

fn calib(name: &str) -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/calibration")
        .join(name);
    assert!(
        p.exists(),
        "this test needs the shared calibration data at {p:?} (see ../shared/data/DATA.md)"
    );
    p.to_string_lossy().into_owned()
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn camera_project_and_unproject_are_json_filters() {
    let c = calib("fisheye.calibration_01_12.json");
    let o = egomocap(
        &["camera", "project", "--calib", &c],
        "[[0.2, 0.3, 1.0], [-0.2, 0.17, 0.53]]",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let uv: Vec<[f64; 2]> = serde_json::from_str(&stdout(&o)).unwrap();
    assert!((uv[0][0] - 670.836977).abs() < 1e-4 && (uv[0][1] - 611.731155).abs() < 1e-4);
    assert!((uv[1][0] - 512.012258).abs() < 1e-4 && (uv[1][1] - 614.737124).abs() < 1e-4);

    let o = egomocap(
        &["camera", "unproject", "--calib", &c],
        "[[640, 512, 1], [300, 800, 0.5]]",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let xyz: Vec<[f64; 3]> = serde_json::from_str(&stdout(&o)).unwrap();
    let want = [
        [0.086668, -0.052960, 0.994829],
        [-0.376936, 0.326448, 0.036751],
    ];
    for (got, want) in xyz.iter().zip(want) {
        for k in 0..3 {
            assert!((got[k] - want[k]).abs() < 1e-6, "{got:?} vs {want:?}");
        }
    }
}

#[test]
fn camera_errors_exit_with_code_2_and_say_what_is_wrong() {
    let c = calib("fisheye.calibration_01_12.json");
    let o = egomocap(&["camera", "project", "--calib", &c], "[[1, 2]]");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("stdin"), "{}", stderr(&o));
    let o = egomocap(&["camera", "project", "--calib", &c], "[[0, 0, 0]]");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("point 0"), "{}", stderr(&o));
    let o = egomocap(
        &["camera", "project", "--calib", "/nonexistent/cam.json"],
        "[]",
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("/nonexistent/cam.json"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_device_this_build_lacks_is_refused_naming_the_feature() {
    let info = ["camera", "info"];
    says(
        &egomocap(&[&info[..], &["--device", "cpu"]].concat(), ""),
        true,
        "",
    );
    if !cfg!(feature = "cuda") {
        let o = egomocap(&["--device", "cuda:1", "camera", "info"], "");
        says(&o, false, "built without the `cuda` feature");
        says(&o, false, "--features cuda");
    }
    let o = egomocap(&["--device", "gpu", "camera", "info"], "");
    says(
        &o,
        false,
        "expected cpu, cuda, cuda:N (a GPU index) or wgpu",
    );
    if !cfg!(feature = "wgpu") {
        // The environment variable, for scripts that run many commands.
        let o = Command::new(env!("CARGO_BIN_EXE_egomocap"))
            .args(info)
            .env("EGOMOCAP_DEVICE", "wgpu")
            .output()
            .unwrap();
        says(&o, false, "--features wgpu");
    }
}

#[test]
fn models_lists_what_the_binary_embeds_and_prints_a_card() {
    let o = egomocap(&["models", "--json"], "");
    says(&o, true, "");
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let names: Vec<&str> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["model"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["body", "hand-detector", "hand-pose", "prior"]);
    // This repository ships all four: each counted from its safetensors header.
    for m in v.as_array().unwrap() {
        assert_eq!(m["embedded"], true, "{m}");
        assert!(m["parameters"].as_u64().unwrap() > 1_000_000, "{m}");
        assert!(m["weights_bytes"].as_u64().unwrap() > 4 * 1_000_000, "{m}");
    }
    assert_eq!(v[0]["preset"], "small-deep");
    let text = stdout(&egomocap(&["models"], ""));
    assert_eq!(text.matches(" parameters (+").count(), 4, "{text}");
    let card = egomocap(&["models", "--card", "body"], "");
    says(&card, true, "");
    assert!(
        stdout(&card).starts_with("# body-small-deep"),
        "{}",
        stdout(&card)
    );
    says(
        &egomocap(&["models", "--card", "feet"], ""),
        false,
        "possible values",
    );
}

/// One sequence of `frames` procedural frames at 256², one ray per pixel, into `out`.
fn synth_procedural(out: &Path, frames: usize, seed: u64) -> Output {
    let jog = shared("mocap/deepmimic/humanoid3d_jog.txt");
    let (frames, seed) = (frames.to_string(), seed.to_string());
    let args = [
        "synth",
        "--out",
        p(out),
        "--sequences",
        "1",
        "--frames",
        &frames,
        "--seed",
        &seed,
        "--samples",
        "1",
        "--procedural",
        "1",
        "--motions",
        &jog,
    ];
    egomocap(&args, "")
}

#[test]
fn capture_runs_predict_refine_and_view_as_the_three_commands_would() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("ds");
    says(&synth_procedural(&data, 5, 9), true, "wrote 5 frames");
    let (out, sheet) = (dir.path().join("poses.npz"), dir.path().join("sheet.png"));
    let capture = [
        "capture",
        "--input",
        p(&data),
        "--out",
        p(&out),
        "--sheet",
        p(&sheet),
    ];
    let o = egomocap(&capture, "");
    says(&o, true, "1/3: body and hands of 5 frames");
    let raw = dir.path().join("poses.unrefined.npz");
    assert!(raw.is_file() && out.is_file());
    assert_eq!(
        image::image_dimensions(&sheet).unwrap().0,
        2 * (1024 + 4) + 4
    );
    // The same files as the commands one by one.
    let by_hand = dir.path().join("by_hand.npz");
    let predict = [
        "predict",
        "whole-body",
        "--input",
        p(&data),
        "--out",
        p(&by_hand),
    ];
    says(&egomocap(&predict, ""), true, "wrote");
    assert_eq!(
        std::fs::read(&by_hand).unwrap(),
        std::fs::read(&raw).unwrap()
    );
    let refined = dir.path().join("refined.npz");
    let refine = ["refine", "--input", p(&raw), "--out", p(&refined)];
    says(&egomocap(&refine, ""), true, "refined 5 frames");
    assert_eq!(
        std::fs::read(&refined).unwrap(),
        std::fs::read(&out).unwrap()
    );
    // Again: the networks' poses are kept, the refinement redone to the same bytes.
    let o = egomocap(&capture[..5], "");
    says(&o, true, "1/2: using the poses of every frame already in");
    assert_eq!(
        std::fs::read(&refined).unwrap(),
        std::fs::read(&out).unwrap()
    );
    let none = dir.path().join("none");
    says(
        &egomocap(&["capture", "--input", p(&none), "--out", p(&out)], ""),
        false,
        "not a folder",
    );
}

#[test]
fn camera_info_reports_the_field_of_view() {
    let o = egomocap(&["camera", "info"], "");
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["model"], "ocamcalib");
    assert!((v["max_angle_deg"].as_f64().unwrap() - 112.3).abs() < 0.05);
}

#[test]
fn patch_grid_writes_reference_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("grid.npy");
    let c = calib("fisheye.calibration_01_12.json");
    let o = egomocap(&["patch-grid", "--calib", &c, "--out", p(&out)], "");
    assert!(o.status.success(), "{}", stderr(&o));
    let g: ArrayD<f64> = ndarray_npy::read_npy(&out).unwrap();
    assert_eq!(g.shape(), &[256, 16, 16, 2]);
    // Reference n = 136, [0, 15] = (0.173271, −0.051091) normalised ⇒ pixels 512·g + (640, 512).
    let (u, v) = (g[[136, 0, 15, 0]], g[[136, 0, 15, 1]]);
    assert!(
        (u - (512.0 * 0.173271 + 640.0)).abs() < 3e-4
            && (v - (512.0 * -0.051091 + 512.0)).abs() < 3e-4
    );

    let o = egomocap(
        &[
            "patch-grid",
            "--calib",
            &c,
            "--patches",
            "4",
            "--patch-size",
            "3",
            "--half-extent",
            "0.1",
            "--normalised",
            "--out",
            p(&out),
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let g: ArrayD<f64> = ndarray_npy::read_npy(&out).unwrap();
    assert_eq!(g.shape(), &[16, 3, 3, 2]);
    let o = egomocap(&["patch-grid", "--patches", "0", "--out", p(&out)], "");
    assert_eq!(o.status.code(), Some(2));
}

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
fn undistort_writes_the_mosaic_and_overlay() {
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
    ] {
        assert!(demo.join(f).exists(), "demo wrote no {f}");
    }
    let fisheye = demo.join("fisheye.png");
    let (mosaic, overlay) = (dir.path().join("m.png"), dir.path().join("o.png"));
    let c = calib("fisheye.calibration_01_12.json");
    let o = egomocap(
        &[
            "undistort",
            "--calib",
            &c,
            "--image",
            p(&fisheye),
            "--out",
            p(&mosaic),
            "--overlay",
            p(&overlay),
            "--zoom",
            "1",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(image::image_dimensions(&mosaic).unwrap(), (256, 256));
    assert_eq!(image::image_dimensions(&overlay).unwrap(), (1280, 1024));
    // Same picture at half size: resized to the calibrated size first, same mosaic size.
    let half = dir.path().join("half.png");
    image::imageops::resize(
        &image::open(&fisheye).unwrap().to_rgb8(),
        640,
        512,
        image::imageops::FilterType::Triangle,
    )
    .save(&half)
    .unwrap();
    let o = egomocap(
        &[
            "undistort",
            "--image",
            p(&half),
            "--out",
            p(&mosaic),
            "--source",
            "full",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(image::image_dimensions(&mosaic).unwrap(), (512, 512));
}

#[test]
fn undistort_names_unusable_images() {
    let dir = tempfile::tempdir().unwrap();
    let square = dir.path().join("square.png");
    image::RgbImage::new(300, 300).save(&square).unwrap();
    let out = dir.path().join("m.png");
    let o = egomocap(&["undistort", "--image", p(&square), "--out", p(&out)], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("square.png") && stderr(&o).contains("300×300"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists(), "nothing written on failure");
    let o = egomocap(
        &["undistort", "--image", "/nonexistent.png", "--out", p(&out)],
        "",
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/nonexistent.png"));
}

fn shared(rel: &str) -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    assert!(
        p.exists(),
        "this test needs the shared data at {p:?} (see ../shared/data/DATA.md)"
    );
    p.to_string_lossy().into_owned()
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
    let out = dir.path().join("sheet.png");
    let o = egomocap(
        &[
            "mocap",
            "view",
            &shared("mocap/deepmimic/humanoid3d_jog.txt"),
            "--out",
            p(&out),
            "--frames",
            "4",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let img = image::open(&out).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (2 * 426 + 3 * 4, 2 * 341 + 3 * 4));
    // Something was drawn besides the background and the image circle.
    let coloured = img
        .pixels()
        .filter(|p| p.0.iter().max().unwrap() - p.0.iter().min().unwrap() > 60)
        .count();
    assert!(coloured > 200, "{coloured} coloured pixels");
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
    assert!(v["body"][0]["visible"].as_f64().unwrap() >= 0.0);
}

/// Renders a one-sequence dataset of the jog clip (one sample per pixel) into `ds`.
fn jog_dataset(ds: &Path, frames: u32, seed: u64) {
    let jog = shared("mocap/deepmimic/humanoid3d_jog.txt");
    let (frames, seed) = (frames.to_string(), seed.to_string());
    let o = egomocap(
        &[
            "synth",
            "--out",
            p(ds),
            "--sequences",
            "1",
            "--frames",
            &frames,
            "--seed",
            &seed,
            "--samples",
            "1",
            "--motions",
            &jog,
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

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
        (body, stderr(&o))
    };
    let egosyn = shared("calibration/fisheye.calibration.json");
    let (builtin, said) = one(None);
    assert!(said.contains("built-in"), "{said}");
    let (other, said) = one(Some(&egosyn));
    assert!(said.contains("fisheye.calibration.json"), "{said}");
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
    assert_eq!(body.shape(), &[2, 15, 3]);
}

/// `train prior` arguments for a two-step run into `out`: `lead` (e.g. `--init` and its
/// prior, at indices 2 and 3), tiny sizes, then the corpus options.
fn short_prior_training<'a>(lead: &[&'a str], out: &'a str, corpus: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["train", "prior"];
    args.extend(lead);
    args.extend([
        "--out",
        out,
        "--sequences",
        "4",
        "--frames",
        "12",
        "--steps",
        "2",
        "--batch",
        "2",
        "--validate-every",
        "2",
        "--val-windows",
        "2",
    ]);
    args.extend(corpus);
    args
}

#[test]
fn train_prior_refine_and_eval_prior_work_together() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("prior");
    let jog = shared("mocap/deepmimic/humanoid3d_jog.txt");
    let walk = shared("mocap/deepmimic/humanoid3d_stealthy_walk.txt");
    let corpus = [
        "--motions",
        &jog,
        &walk,
        "--test-clips",
        "humanoid3d_jog.txt",
        "--test-hands",
        "none.csv",
    ];
    let mut args = vec![
        "train",
        "prior",
        "--preset",
        "tiny",
        "--out",
        p(&run),
        "--sequences",
        "4",
        "--frames",
        "12",
        "--steps",
        "3",
        "--batch",
        "2",
        "--validate-every",
        "3",
        "--val-windows",
        "2",
    ];
    args.extend(corpus);
    // Stopped after step 2 of 3 (the option every training command shares), asked again
    // (nothing to do), then resumed to the end.
    let stopped = [args.clone(), vec!["--stop-after", "2"]].concat();
    for said in ["stopped after step 2", "nothing to do"] {
        let o = egomocap(&stopped, "");
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stderr(&o).contains(said), "{}", stderr(&o));
        assert!(!run.join("model.safetensors").exists());
    }
    let o = egomocap(&args, "");
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["prior.json", "model.safetensors", "loss.png", "log.jsonl"] {
        assert!(run.join(f).exists(), "{f}");
    }
    // A body-only pose file of two 10-frame sequences.
    let poses = dir.path().join("poses.npz");
    {
        let mut npz = ndarray_npy::NpzWriter::new(std::fs::File::create(&poses).unwrap());
        let body = ndarray::Array3::<f32>::from_shape_fn((20, 15, 3), |(f, j, c)| {
            [0.01 * j as f32, 0.3, 0.5][c] + 0.002 * f as f32
        });
        npz.add_array("body", &body).unwrap();
        npz.add_array(
            "body_uncertainty",
            &ndarray::Array2::<f32>::from_elem((20, 15), 0.2),
        )
        .unwrap();
        npz.finish().unwrap();
    }
    let out = dir.path().join("refined.npz");
    let refine_with = |weights: &Path, extra: &[&str]| -> serde_json::Value {
        let mut args = vec![
            "refine",
            "--input",
            p(&poses),
            "--out",
            p(&out),
            "--weights",
            p(weights),
            "--steps",
            "4",
            "--json",
        ];
        args.extend(extra);
        let o = egomocap(&args, "");
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str(&stdout(&o)).unwrap()
    };
    let v = refine_with(&run, &[]);
    assert_eq!(v["frames"], 20);
    let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&out).unwrap()).unwrap();
    let refined: ndarray::Array3<f32> = npz.by_name("body").unwrap();
    let input: ndarray::Array3<f32> = npz.by_name("body_input").unwrap();
    assert_eq!(refined.shape(), &[20, 15, 3]);
    assert!(refined.iter().all(|x| x.is_finite()));
    assert!((input[[3, 2, 1]] - 0.306).abs() < 1e-6);
    // No hands in, no hands out.
    assert!(npz
        .by_name::<ndarray::OwnedRepr<f32>, ndarray::Ix3>("left_hand")
        .is_err());
    let o = egomocap(
        &[
            "refine",
            "--input",
            p(&poses),
            "--out",
            p(&out),
            "--method",
            "gaussian",
            "--sigma",
            "1.5",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // Bad input: exit code 2 and a message that says what is wrong.
    let refused = |input: &Path, weights: &Path, extra: &[&str], says: &str| {
        let mut args = vec!["refine", "--input", p(input), "--out", p(&out)];
        args.extend(["--weights", p(weights)]);
        args.extend(extra);
        let o = egomocap(&args, "");
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(says), "{}", stderr(&o));
    };
    // A missing input, named.
    refused(Path::new("nope.npz"), &run, &[], "nope.npz");
    // Missing weights: named, not their absent prior.json.
    let missing = dir.path().join("no-prior.safetensors");
    let says = format!("{}: no such file or folder", missing.display());
    refused(&poses, &missing, &[], &says);
    // A first step outside the prior's schedule, or none: refused, not clamped.
    refused(&poses, &run, &["--steps", "1001"], "1..=1000");
    refused(&poses, &run, &["--steps", "0"], "--steps");
    // Every method on the held-out clip, one table.
    let eval_prior = |weights: &Path, extra: &[&str]| -> serde_json::Value {
        let mut args = vec![
            "eval",
            "prior",
            "--weights",
            p(weights),
            "--sequences",
            "2",
            "--val-sequences",
            "2",
            "--frames",
            "12",
            "--steps",
            "3",
            "--fast-passes",
            "2",
            "--json",
        ];
        args.extend(corpus);
        args.extend(extra);
        let o = egomocap(&args, "");
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str(&stdout(&o)).unwrap()
    };
    let v = eval_prior(&run, &[]);
    let methods = v["methods"].as_array().unwrap();
    // input, Gaussian, fixed u, diffusion, fast, the two mean-of-4 rows, the code mapping
    // (and the paper's scale 0.05 unless the tuned scale is 0.05).
    assert!((8..=9).contains(&methods.len()), "{methods:?}");
    assert_eq!(methods[0]["method"], "input");
    let mean = methods
        .iter()
        .find(|m| m["method"] == "diffusion fast, mean of 4")
        .expect("a mean-of-4 row");
    assert_eq!(mean["denoiser_passes_per_window"], 8);
    assert!(methods
        .iter()
        .all(|m| m["body_mpjpe_mm"].as_f64().unwrap() > 0.0));
    // The input error's slow parts: the constant one is no larger than the error itself (the
    // norm of a mean is at most the mean of the norms), and none is zero.
    let input = methods[0]["body_mpjpe_mm"].as_f64().unwrap();
    let slow = &v["input_slow_error_mm"];
    for key in ["sigma_4_frames", "sigma_16_frames", "constant_per_sequence"] {
        assert!(slow[key].as_f64().unwrap() > 0.0, "{key}: {slow}");
    }
    assert!(
        slow["constant_per_sequence"].as_f64().unwrap() <= input + 1e-9,
        "{slow}"
    );

    // An observation-conditioned prior grown from this one: `--init` with an unconditional
    // preset is refused; with a conditioned configuration it trains, refines without the
    // blend, and `eval prior` adds its own rows.
    let cond_config = dir.path().join("tiny-conditioned.json");
    let mut c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("prior.json")).unwrap()).unwrap();
    c["config"]["conditioned"] = serde_json::Value::Bool(true);
    std::fs::write(&cond_config, c["config"].to_string()).unwrap();
    let grown = dir.path().join("grown");
    let args = short_prior_training(&["--init", p(&run)], p(&grown), &corpus);
    let o = egomocap(&[args.clone(), vec!["--preset", "tiny"]].concat(), "");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("not conditioned"), "{}", stderr(&o));
    let missing = dir.path().join("no-such-prior");
    let mut elsewhere = args.clone();
    elsewhere[3] = p(&missing);
    let o = egomocap(&[elsewhere, vec!["--preset", p(&cond_config)]].concat(), "");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no-such-prior"), "{}", stderr(&o));
    let o = egomocap(&[args, vec!["--preset", p(&cond_config)]].concat(), "");
    assert!(o.status.success(), "{}", stderr(&o));
    let v = refine_with(&grown, &["--no-blend"]);
    assert_eq!(v["frames"], 20);
    let v = eval_prior(&grown, &["--fast-only"]);
    let names: Vec<&str> = v["methods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["method"].as_str().unwrap())
        .collect();
    for want in [
        "observed from T, no blend, fast, mean of 4",
        "observed from step 3, no blend, fast, mean of 4",
        "unobserved (null condition), fast, mean of 4",
    ] {
        assert!(names.contains(&want), "{names:?}");
    }

    // An anchored one (v-predicting, so trained from nothing): it trains and refines from the
    // observation and from noise, and its output is finite.
    let anchored_config = dir.path().join("tiny-anchored.json");
    c["config"]["anchored"] = serde_json::Value::Bool(true);
    c["config"]["prediction"] = serde_json::Value::String("v".into());
    std::fs::write(&anchored_config, c["config"].to_string()).unwrap();
    let anchored = dir.path().join("anchored");
    let args = short_prior_training(&["--preset", p(&anchored_config)], p(&anchored), &corpus);
    let o = egomocap(&args, "");
    assert!(o.status.success(), "{}", stderr(&o));
    for extra in [&["--no-blend"][..], &["--no-blend", "--init", "noise"][..]] {
        let v = refine_with(&anchored, extra);
        assert_eq!(v["frames"], 20);
        let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&out).unwrap()).unwrap();
        let refined: ndarray::Array3<f32> = npz.by_name("body").unwrap();
        assert!(refined.iter().all(|x| x.is_finite()));
    }
}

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
    // A presence head on top of that run: the hidden hands' crops too, the head afresh.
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
            p(&init),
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
    // `eval hands` of the trained networks on the tiny dataset, with more arguments.
    let eval_hands = |more: &[&str]| {
        let mut a = vec![
            "eval",
            "hands",
            "--hand-weights",
            p(&run),
            "--detector-weights",
            p(&det),
            "--data",
            p(&data),
        ];
        a.extend_from_slice(more);
        egomocap(&a, "")
    };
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

#[test]
fn refine_stops_after_a_sequence_and_the_same_command_writes_the_same_file() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("poses.npz");
    let frames: Vec<String> = (0..40)
        .map(|i| {
            format!(
                "{}/images/{:06}.jpg",
                if i < 20 { "a" } else { "b" },
                i % 20
            )
        })
        .collect();
    let body = Array3::from_shape_fn((40, 15, 3), |(i, j, c)| {
        0.3 * c as f32 + 0.05 * j as f32 + 0.02 * ((i * 7 + j) % 5) as f32
    });
    let mut poses =
        egomocap_nets::posefile::Poses::body_only(body, ndarray::Array2::zeros((40, 15)), frames);
    // One frame's in-view flag drops out: smoothed over its sequence by default.
    let mut flags = ndarray::Array1::ones(40);
    flags[10] = 0.0;
    poses.left_hand_in_view = Some(flags);
    poses.write(&input).unwrap();
    let refine = |out: &Path, extra: &[&str]| {
        let mut args = vec!["refine", "--input", p(&input), "--out", p(out)];
        args.extend(["--method", "gaussian"]);
        args.extend_from_slice(extra);
        egomocap(&args, "")
    };
    let whole = dir.path().join("whole.npz");
    says(
        &refine(&whole, &[]),
        true,
        "refined 40 frames in 2 sequences",
    );
    let flags = |file: &Path| -> ndarray::Array1<f32> {
        let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(file).unwrap()).unwrap();
        npz.by_name("left_hand_in_view").unwrap()
    };
    // σ = 1 frame: 1 − 1 / (1 + 2e^-1/2 + 2e^-2 + 2e^-9/2) at the dip, its neighbours lowered,
    // the other sequence untouched.
    let smoothed = flags(&whole);
    assert!((smoothed[10] - 0.600_950).abs() < 1e-5, "{smoothed}");
    assert!(smoothed[9] < 1.0 && smoothed[11] < 1.0 && smoothed[25] == 1.0);
    let raw = dir.path().join("raw.npz");
    says(&refine(&raw, &["--in-view-sigma", "0"]), true, "refined");
    assert_eq!(flags(&raw), flags(&input));
    // Stopped within the first sequence: it ends there, the refined frames kept.
    let part = dir.path().join("part.npz");
    let kept = dir.path().join("part.npz.partial");
    says(
        &refine(&part, &["--stop-after", "5"]),
        true,
        "stopped after 20 input frames",
    );
    assert!(!part.exists() && kept.join("progress.json").exists());
    says(
        &refine(&part, &["--sigma", "3"]),
        false,
        "other inputs or settings",
    );
    says(&refine(&part, &[]), true, "resuming after 20 input frames");
    assert_eq!(
        std::fs::read(&part).unwrap(),
        std::fs::read(&whole).unwrap()
    );
    assert!(!kept.exists());
}
