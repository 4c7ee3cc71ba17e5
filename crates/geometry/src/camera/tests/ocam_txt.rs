use super::super::{load_camera, AnyCamera, CalibrationError, FisheyeCamera, OcamCalib};
use crate::{Pixel, Point3};

/// A `calib_results.txt` as the OCamCalib toolbox writes it: the 01_12 lens polynomials (to the
/// toolbox's six decimals) with another centre and a visible affine stretch.
const STRETCHED: &str = "\
#polynomial coefficients for the DIRECT mapping function (ocam_model.ss in MATLAB). These are used by cam2world

7 -2.916303e+02 0.000000e+00 9.394035e-04 1.432565e-06 -3.963361e-09 7.189761e-12 4.606704e-15 

#polynomial coefficients for the inverse mapping function (ocam_model.invpol in MATLAB). These are used by world2cam

15 432.369530 215.266504 -44.714138 36.138109 19.152423 -19.063185 10.143698 15.609481 -9.845174 -4.933322 5.333398 0.984883 -1.098085 0.171683 0.203421 

#center: \"row\" and \"column\", starting from 0 (C convention)

520.250000 630.750000

#affine parameters \"c\", \"d\", \"e\"

1.012000 0.006000 -0.009000

#image size: \"height\" and \"width\"

1024 1280
";

fn stretched() -> OcamCalib {
    OcamCalib::from_ocam_txt_str(STRETCHED, "stretched").unwrap()
}

#[test]
fn the_toolbox_file_is_read_with_rows_and_columns_swapped() {
    let cam = stretched();
    assert_eq!(cam.name(), "stretched");
    assert_eq!(cam.image_size(), (1280, 1024));
    assert_eq!(cam.principal_point(), Pixel::new(630.75, 520.25));
    assert_eq!(cam.stretch(), [1.012, 0.006, -0.009]);
    assert_eq!(cam.c2w().len(), 7);
    assert_eq!(cam.c2w()[2], 9.394035e-04);
    assert_eq!(cam.w2c().len(), 15);
    assert_eq!(cam.w2c()[14], 0.203421);
}

/// Expected values from a literal transcription of the toolbox's C `cam2world` and
/// `world2cam` (ocam_functions.c: point2D = (row, column), its 3D axes (row, column, z), z
/// negative in front), run in Python on this file's numbers and turned into this crate's axes
/// (column, row, −z); not computed by this crate.
#[test]
fn rays_and_pixels_match_the_toolbox_formulas() {
    let cam = stretched();
    let rays = [
        (
            (300.0, 800.0),
            [-0.762628081687574, 0.6467725250287523, 0.009149310873666404],
        ),
        (
            (640.0, 512.0),
            [
                0.03145258586358032,
                -0.028129265016283017,
                0.9991093430111331,
            ],
        ),
        (
            (1000.0, 150.0),
            [0.6423723402322489, -0.646043857015245, -0.4122925069867384],
        ),
    ];
    for ((u, v), want) in rays {
        let ray = cam.pixel_to_ray(Pixel::new(u, v)).unwrap();
        for k in 0..3 {
            assert!((ray[k] - want[k]).abs() < 1e-12, "({u}, {v}): {ray:?}");
        }
    }
    let pixels = [
        ((0.2, 0.3, 1.0), (686.1598331557879, 605.8501882710802)),
        ((-0.4, 0.1, -0.05), (185.65494145851267, 629.9416731950585)),
    ];
    for ((x, y, z), (u, v)) in pixels {
        let px = cam.project(Point3::new(x, y, z)).unwrap();
        assert!(
            (px - Pixel::new(u, v)).abs().max() < 1e-9,
            "({x}, {y}, {z}): {px:?}"
        );
    }
}

#[test]
fn a_stretched_camera_round_trips_over_its_image_circle() {
    let cam = stretched();
    for ri in 0..=32 {
        for k in 0..16 {
            let rho = 0.98 * cam.valid_radius() * f64::from(ri) / 32.0;
            let phi = f64::from(k) * std::f64::consts::TAU / 16.0;
            let c = cam.principal_point();
            let px = Pixel::new(c.x + rho * phi.cos(), c.y + rho * phi.sin());
            let back = cam.project(cam.pixel_to_ray(px).unwrap()).unwrap();
            assert!((back - px).abs().max() < 0.01, "{px:?} → {back:?}");
        }
    }
}

#[test]
fn without_a_stretch_the_file_is_the_same_camera_as_the_json() {
    let json = OcamCalib::builtin_01_12();
    let ss: Vec<String> = json.c2w().iter().map(|c| format!("{c:e}")).collect();
    let inv: Vec<String> = json.w2c().iter().map(|c| c.to_string()).collect();
    let c = json.principal_point();
    let text = format!(
        "#ss\n{} {}\n#invpol\n{} {}\n#center: row, column\n{} {}\n#affine\n1 0 0\n#size: height, width\n1024 1280\n",
        ss.len(),
        ss.join(" "),
        inv.len(),
        inv.join(" "),
        c.y,
        c.x
    );
    let txt = OcamCalib::from_ocam_txt_str(&text, "01_12").unwrap();
    for px in [(640.0, 512.0), (300.0, 800.0), (1100.0, 90.0)] {
        let px = Pixel::new(px.0, px.1);
        assert_eq!(
            txt.pixel_to_ray(px).unwrap(),
            json.pixel_to_ray(px).unwrap()
        );
    }
    let p = Point3::new(-0.3, 0.2, 0.4);
    assert_eq!(txt.project(p).unwrap(), json.project(p).unwrap());
    assert_eq!(txt.valid_radius(), 512.0);
}

fn message(text: &str) -> String {
    OcamCalib::from_ocam_txt_str(text, "x")
        .unwrap_err()
        .to_string()
}

#[test]
fn broken_files_say_which_line_and_section() {
    let e = message(&STRETCHED.replace("520.250000", "5x0.25"));
    assert!(e.contains("line 11") && e.contains("\"5x0.25\""), "{e}");
    let cut = &STRETCHED[..STRETCHED.find("#image size").unwrap()];
    let e = message(cut);
    assert!(
        e.contains("the image size (height, width) needs 2 numbers"),
        "{e}"
    );
    let e = message(&STRETCHED.replace("\n7 -2.916303e+02", "\n8 -2.916303e+02"));
    // The DIRECT polynomial then swallows the next length, and the misread shows there.
    assert!(e.contains("the inverse polynomial"), "{e}");
    let e = message(&STRETCHED.replace("\n15 432.369530", "\n1.5 432.369530"));
    assert!(e.contains("line 7") && e.contains("whole number"), "{e}");
    let e = message(&STRETCHED.replace("1.012000 0.006000", "-1.012000 0.006000"));
    assert!(e.contains("mirror"), "{e}");
    let e = message("# nothing here\n");
    assert!(
        e.contains("five sections") || e.contains("no numbers"),
        "{e}"
    );
}

#[test]
fn load_camera_tells_the_formats_apart_and_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("calib_results.txt");
    std::fs::write(&path, STRETCHED).unwrap();
    match load_camera(&path).unwrap() {
        AnyCamera::Ocam(c) => {
            assert_eq!(c.name(), "calib_results");
            assert_eq!(c.stretch(), stretched().stretch());
            let px = Pixel::new(300.0, 800.0);
            assert_eq!(
                c.pixel_to_ray(px).unwrap(),
                stretched().pixel_to_ray(px).unwrap()
            );
        }
        other => panic!("{other:?}"),
    }
    std::fs::write(&path, STRETCHED.replace("1024 1280", "1024")).unwrap();
    let e = load_camera(&path).unwrap_err();
    assert!(matches!(e, CalibrationError::Syntax { .. }), "{e:?}");
    assert!(e.to_string().contains("calib_results.txt"), "{e}");
}

#[test]
fn the_written_file_reads_back_as_the_same_camera() {
    for cam in [stretched(), OcamCalib::builtin_01_12()] {
        let back = OcamCalib::from_ocam_txt_str(&cam.to_ocam_txt(), cam.name()).unwrap();
        assert_eq!(back.c2w(), cam.c2w());
        assert_eq!(back.w2c(), cam.w2c());
        assert_eq!(back.principal_point(), cam.principal_point());
        assert_eq!(back.stretch(), cam.stretch());
        assert_eq!(back.image_size(), cam.image_size());
    }
    let text = stretched().to_ocam_txt();
    assert!(text.contains("#center: \"row\" and \"column\""), "{text}");
    assert!(text.trim_end().ends_with("1024 1280"), "{text}");
}

#[test]
fn a_cropped_and_resized_camera_has_the_resampled_rays() {
    use super::super::{ImageTransform, Resampled};
    // A 2560×2048 calibration (the stretched lens at twice the size) cropped and reduced to
    // 1280×1024 with rows scaled a little more than columns.
    let big = stretched()
        .transformed(&ImageTransform::resize((1280, 1024), (2560, 2048)))
        .unwrap();
    assert_eq!(big.image_size(), (2560, 2048));
    let cases = [
        ImageTransform::resize((2560, 2048), (1280, 1024)),
        ImageTransform::crop((100, 40), (2400, 1920)).then_resize((1280, 1000)),
    ];
    for t in cases {
        let exact = Resampled::new(big.clone(), t).unwrap();
        let model = big.transformed(&t).unwrap();
        assert_eq!(model.image_size(), t.output);
        for (u, v) in [
            (640.0, 512.0),
            (100.0, 900.0),
            (1200.0, 80.0),
            (333.3, 444.4),
        ] {
            let px = Pixel::new(u, v);
            let a = exact.pixel_to_ray(px).unwrap();
            let b = model.pixel_to_ray(px).unwrap();
            assert!((a - b).norm() < 1e-12, "{t:?} ({u}, {v}): {a:?} vs {b:?}");
        }
        let p = Point3::new(0.3, -0.2, 0.5);
        let d = exact.project(p).unwrap() - model.project(p).unwrap();
        assert!(d.abs().max() < 1e-9, "{t:?}: {d:?}");
    }
    // Twice the size and back is the original camera.
    let back = big
        .transformed(&ImageTransform::resize((2560, 2048), (1280, 1024)))
        .unwrap();
    let px = Pixel::new(300.0, 800.0);
    let moved = back.pixel_to_ray(px).unwrap() - stretched().pixel_to_ray(px).unwrap();
    assert!(moved.norm() < 1e-12, "{moved:?}");
}
