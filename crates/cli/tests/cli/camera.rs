//! `camera`, `patch-grid` and `undistort`: the lens as JSON filters and pictures.

use ndarray::ArrayD;

use crate::*;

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
fn camera_info_reports_the_field_of_view() {
    let o = egomocap(&["camera", "info"], "");
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["model"], "ocamcalib");
    assert!((v["max_angle_deg"].as_f64().unwrap() - 112.3).abs() < 0.05);
}

#[test]
fn patch_grid_reports_how_finely_the_patches_read_the_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("grid.npy");
    let mut medians = Vec::new();
    for l in ["0.1", "0.2"] {
        let o = egomocap(&["patch-grid", "--half-extent", l, "--out", p(&out)], "");
        assert!(o.status.success(), "{}", stderr(&o));
        // The median over patches wholly inside 1280×1024 of the mean neighbour distance,
        // from the written grid, in pixels of the 256² input (4 calibrated pixels each).
        let g: ArrayD<f64> = ndarray_npy::read_npy(&out).unwrap();
        let at = |n: usize, r: usize, k: usize| (g[[n, r, k, 0]], g[[n, r, k, 1]]);
        let mut spacing = Vec::new();
        for n in 0..256 {
            let inside = (0..16).all(|r| {
                (0..16).all(|k| {
                    let (u, v) = at(n, r, k);
                    (0.0..=1279.0).contains(&u) && (0.0..=1023.0).contains(&v)
                })
            });
            if !inside {
                continue;
            }
            let (mut sum, mut count) = (0.0, 0.0);
            for r in 0..16 {
                for k in 0..16 {
                    let (u, v) = at(n, r, k);
                    for (r2, k2) in [(r, k + 1), (r + 1, k)] {
                        if r2 < 16 && k2 < 16 {
                            let (u2, v2) = at(n, r2, k2);
                            sum += (u2 - u).hypot(v2 - v);
                            count += 1.0;
                        }
                    }
                }
            }
            spacing.push(sum / count / 4.0);
        }
        spacing.sort_by(f64::total_cmp);
        let median = spacing[(spacing.len() - 1) / 2 + (spacing.len() - 1) % 2];
        let text = stderr(&o);
        let want = format!("{median:.2} px of the 256² network input");
        assert!(text.contains(&want), "{text}\nwant {want}");
        medians.push(median);
    }
    // l = 0.1 reads the input at about its own pixels, l = 0.2 at about half of them.
    assert!(medians[0] > 0.9 && medians[0] < 1.5, "{medians:?}");
    assert!(medians[1] > 1.9 && medians[1] < 3.0, "{medians:?}");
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

#[test]
fn undistort_writes_the_mosaic_and_overlay() {
    let dir = tempfile::tempdir().unwrap();
    // The demo's checkered room through the 01_12 lens (the demo itself runs in pinned.rs).
    let fisheye = dir.path().join("fisheye.png");
    egomocap_geometry::pattern::Scene::checker_room()
        .render(&egomocap_geometry::OcamCalib::builtin_01_12(), 1)
        .save(&fisheye)
        .unwrap();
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
