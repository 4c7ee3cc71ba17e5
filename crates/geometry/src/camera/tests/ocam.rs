use proptest::prelude::*;

use super::super::test_support::{calibration_path, cam_01_12, load};
use super::super::{CalibrationError, CameraError, FisheyeCamera, OcamCalib};
use crate::{Pixel, Point3};

fn assert_close3(got: Point3, want: [f64; 3], tol: f64) {
    for k in 0..3 {
        assert!(
            (got[k] - want[k]).abs() <= tol,
            "component {k}: got {got:?}, want {want:?} (tol {tol})"
        );
    }
}

#[test]
fn both_shared_calibrations_load_with_their_principal_points() {
    let a = load("fisheye.calibration.json");
    assert_eq!(a.name(), "egosyn");
    assert_eq!(a.image_size(), (1280, 1024));
    assert_eq!(
        a.principal_point(),
        Pixel::new(6.597087109684564E+02, 5.300556618148025E+02)
    );
    assert_eq!(a.c2w().len(), 7);
    assert_eq!(a.w2c().len(), 11);

    let b = cam_01_12();
    assert_eq!(b.principal_point(), Pixel::new(614.668874, 527.479001));
    assert_eq!(b.c2w()[0], -291.630265369031);
    assert_eq!(b.w2c().len(), 15);
    assert_eq!(b.w2c()[14], 0.203421);
}

#[test]
fn builtin_01_12_equals_the_shared_file() {
    assert_eq!(OcamCalib::builtin_01_12(), cam_01_12());
}

#[test]
fn unproject_matches_reference_values() {
    let cam = cam_01_12();
    let p = cam.unproject(Pixel::new(640.0, 512.0), 1.0).unwrap();
    assert_close3(p, [0.086668, -0.052960, 0.994829], 1e-6);
    let p = cam.unproject(Pixel::new(300.0, 800.0), 0.5).unwrap();
    assert_close3(p, [-0.376936, 0.326448, 0.036751], 1e-6);
}

#[test]
fn project_matches_reference_values() {
    let cam = cam_01_12();
    let px = cam.project(Point3::new(0.2, 0.3, 1.0)).unwrap();
    assert!(
        (px - Pixel::new(670.836977, 611.731155)).abs().max() < 1e-4,
        "{px:?}"
    );
    let px = cam.project(Point3::new(-0.2, 0.17, 0.53)).unwrap();
    assert!(
        (px - Pixel::new(512.012258, 614.737124)).abs().max() < 1e-4,
        "{px:?}"
    );
}

#[test]
fn field_of_view_matches_reference_angles() {
    let cam = cam_01_12();
    for (rho, deg) in [(100.0, 19.6), (256.0, 50.1), (400.0, 81.7), (512.0, 112.3)] {
        let got = cam.angle_at_radius(rho).to_degrees();
        assert!((got - deg).abs() < 0.05, "ρ = {rho}: {got}° vs {deg}°");
    }
    // The polynomials are monotonic over the whole image circle: the calibrated radius is 512 px.
    assert_eq!(cam.valid_radius(), 512.0);
    assert!((cam.max_angle().to_degrees() - 112.3).abs() < 0.05);
}

#[test]
fn near_axis_projects_to_the_w2c_constant_term_offset() {
    // W2C(−π/2) = 0.0067 px (reference §1.4): a point just off the axis lands that far from (cx, cy).
    let cam = cam_01_12();
    let px = cam.project(Point3::new(1e-9, 0.0, 1.0)).unwrap();
    let offset = px.x - cam.principal_point().x;
    assert!((offset - 0.0067).abs() < 5e-5, "offset {offset}");
}

#[test]
fn optical_axis_and_degenerate_points_are_defined() {
    let cam = cam_01_12();
    assert_eq!(
        cam.project(Point3::new(0.0, 0.0, 2.0)),
        Ok(cam.principal_point())
    );
    assert_eq!(
        cam.project(Point3::new(0.0, 0.0, -2.0)),
        Err(CameraError::BackwardAxis)
    );
    assert_eq!(cam.project(Point3::zeros()), Err(CameraError::ZeroVector));
    assert_eq!(
        cam.project(Point3::new(f64::NAN, 0.0, 1.0)),
        Err(CameraError::NonFinite)
    );
    assert_eq!(
        cam.project(Point3::new(0.0, f64::INFINITY, 1.0)),
        Err(CameraError::NonFinite)
    );
    assert_eq!(
        cam.pixel_to_ray(Pixel::new(f64::NAN, 3.0)),
        Err(CameraError::NonFinite)
    );
    assert_eq!(
        cam.unproject(Pixel::new(10.0, 3.0), -1.0),
        Err(CameraError::NegativeDistance(-1.0))
    );
    assert_eq!(
        cam.unproject(Pixel::new(10.0, 3.0), f64::NAN),
        Err(CameraError::NonFinite)
    );
}

#[test]
fn points_behind_the_image_plane_are_seen_inside_112_degrees() {
    let cam = cam_01_12();
    // 100° from the axis: z < 0, still inside the lens's field of view.
    let a = 100f64.to_radians();
    let p = Point3::new(a.sin(), 0.0, a.cos());
    assert!(p.z < 0.0 && cam.sees_direction(p));
    let px = cam.project_checked(p).unwrap();
    assert!((px - cam.principal_point()).norm() < 512.0);
    // 150°: outside; project extrapolates, project_checked refuses.
    let a = 150f64.to_radians();
    let p = Point3::new(0.0, a.sin(), a.cos());
    assert!(!cam.sees_direction(p));
    assert!(cam.project(p).unwrap().iter().all(|c| c.is_finite()));
    assert!(matches!(
        cam.project_checked(p),
        Err(CameraError::OutsideFieldOfView { .. })
    ));
}

#[test]
fn pixels_outside_the_calibrated_radius_extrapolate_or_error_when_checked() {
    let cam = cam_01_12();
    let far = Pixel::new(5.0, 5.0); // ρ ≈ 804 px
    let ray = cam.pixel_to_ray(far).unwrap();
    assert!((ray.norm() - 1.0).abs() < 1e-12);
    assert!(!cam.is_pixel_valid(far));
    assert!(matches!(
        cam.unproject_checked(far, 1.0),
        Err(CameraError::OutsideFieldOfView { .. })
    ));
    assert!(cam.is_pixel_valid(Pixel::new(640.0, 512.0)));
    assert!(
        !cam.is_pixel_valid(Pixel::new(640.0, 1100.0)),
        "below the image"
    );
    // Absurd pixels give finite rays or a typed error, never NaN.
    for p in [
        Pixel::new(1e30, 0.0),
        Pixel::new(-1e200, 1e200),
        Pixel::new(f64::MAX, 0.0),
    ] {
        match cam.pixel_to_ray(p) {
            Ok(r) => assert!(r.iter().all(|c| c.is_finite()), "{p:?} -> {r:?}"),
            Err(e) => assert!(matches!(e, CameraError::OutsideLensRange { .. }), "{e}"),
        }
    }
}

fn roundtrip_error(cam: &OcamCalib, rho: f64, phi: f64) -> f64 {
    let c = cam.principal_point();
    let px = c + Pixel::new(rho * phi.cos(), rho * phi.sin());
    let ray = cam.pixel_to_ray(px).unwrap();
    (cam.project(ray).unwrap() - px).norm()
}

proptest! {
    #[test]
    fn pixel_ray_pixel_roundtrip_under_a_hundredth_of_a_pixel(
        rho_frac in 0.0f64..=1.0, phi in 0.0f64..std::f64::consts::TAU, which in 0usize..2
    ) {
        let cam = if which == 0 { cam_01_12() } else { load("fisheye.calibration.json") };
        let err = roundtrip_error(&cam, rho_frac * cam.valid_radius(), phi);
        prop_assert!(err < 0.01, "ρ = {}: {} px", rho_frac * cam.valid_radius(), err);
    }

    #[test]
    fn unproject_has_the_requested_distance(u in 0.0f64..1280.0, v in 0.0f64..1024.0, d in 0.0f64..10.0) {
        let cam = cam_01_12();
        let p = cam.unproject(Pixel::new(u, v), d).unwrap();
        prop_assert!((p.norm() - d).abs() < 1e-12 * d.max(1.0));
    }

    #[test]
    fn project_is_scale_invariant(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0, s in 0.01f64..100.0) {
        let cam = cam_01_12();
        let p = Point3::new(x, y, z);
        prop_assume!(p.xy().norm() > 1e-6);
        let a = cam.project(p).unwrap();
        let b = cam.project(p * s).unwrap();
        prop_assert!((a - b).norm() < 1e-7);
    }
}

#[test]
fn roundtrip_holds_on_a_dense_sweep_of_the_whole_circle() {
    // Property tests sample; this sweep makes sure the circle's rim and every direction are covered.
    for cam in [cam_01_12(), load("fisheye.calibration.json")] {
        let mut worst: f64 = 0.0;
        for ri in 0..=256 {
            let rho = cam.valid_radius() * f64::from(ri) / 256.0;
            for k in 0..64 {
                let phi = std::f64::consts::TAU * f64::from(k) / 64.0;
                worst = worst.max(roundtrip_error(&cam, rho, phi));
            }
        }
        assert!(worst < 0.01, "{}: worst round trip {worst} px", cam.name());
    }
}

#[test]
fn missing_and_malformed_fields_are_named() {
    let good: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(calibration_path("fisheye.calibration_01_12.json")).unwrap(),
    )
    .unwrap();

    let mut v = good.clone();
    v.as_object_mut().unwrap().remove("polynomialW2C");
    let err = OcamCalib::from_json_str(&v.to_string()).unwrap_err();
    assert!(err.to_string().contains("polynomialW2C"), "{err}");

    let mut v = good.clone();
    v["polynomialC2W"][3] = serde_json::json!("x");
    let err = OcamCalib::from_json_str(&v.to_string()).unwrap_err();
    assert!(
        matches!(&err, CalibrationError::Field { field, .. } if field == "polynomialC2W[3]"),
        "{err}"
    );

    let mut v = good.clone();
    v["polynomialC2W"] = serde_json::json!([]);
    let err = OcamCalib::from_json_str(&v.to_string()).unwrap_err();
    assert!(err.to_string().contains("polynomialC2W"), "{err}");

    let mut v = good.clone();
    v["polynomialC2W"][0] = serde_json::json!(291.6);
    let err = OcamCalib::from_json_str(&v.to_string()).unwrap_err();
    assert!(
        err.to_string().contains("constant term must be negative"),
        "{err}"
    );

    let mut v = good.clone();
    v["intrinsic"] = serde_json::json!([[500, 0]]);
    let err = OcamCalib::from_json_str(&v.to_string()).unwrap_err();
    assert!(err.to_string().contains("intrinsic"), "{err}");

    let mut v = good;
    v["size"] = serde_json::json!([1280.5, 1024]);
    let err = OcamCalib::from_json_str(&v.to_string()).unwrap_err();
    assert!(err.to_string().contains("size"), "{err}");

    let err = OcamCalib::from_json_str("{ \"size\": [1280, 1024], ").unwrap_err();
    assert!(matches!(err, CalibrationError::Syntax { .. }), "{err}");
}

#[test]
fn file_errors_name_the_file() {
    let dir = std::env::temp_dir().join(format!("egomocap-calib-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.json");
    std::fs::write(&path, "{\"size\": [1280, 1024], \"intrinsic\": [[1,0,2],[0,1,3]], \"polynomialC2W\": [-1], \"polynomialW2C\": \"no\"}").unwrap();
    let err = OcamCalib::from_path(&path).unwrap_err().to_string();
    assert!(
        err.contains("broken.json") && err.contains("polynomialW2C"),
        "{err}"
    );
    let err = OcamCalib::from_path(dir.join("missing.json"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.json"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
