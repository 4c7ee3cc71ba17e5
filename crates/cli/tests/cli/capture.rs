//! `capture`: the three stages in one command.

use crate::*;

#[test]
fn capture_runs_predict_refine_and_view_as_the_three_commands_would() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("ds");
    jog_dataset(&data, 5, 9);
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
    // Another camera: predicted again.
    let calib = calib("fisheye.calibration_01_12.json");
    let o = egomocap(&[&capture[..5], &["--calib", &calib]].concat(), "");
    says(&o, true, "1/2: body and hands of 5 frames");
    // A video given where the frames belong: how to make them.
    let video = dir.path().join("walk.mp4");
    std::fs::write(&video, b"not really a video").unwrap();
    says(
        &egomocap(&["capture", "--input", p(&video), "--out", p(&out)], ""),
        false,
        "frames/%06d.png",
    );
    let none = dir.path().join("none");
    says(
        &egomocap(&["capture", "--input", p(&none), "--out", p(&out)], ""),
        false,
        "not a folder",
    );
}
