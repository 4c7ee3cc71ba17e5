//! Expected values here are derived by hand from the model's definition
//! θ_d = θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸), u = fx·θ_d·x/r + cx, v = fy·θ_d·y/r + cy,
//! with the arithmetic written out, not computed by the code under test.

use proptest::prelude::*;

use super::super::{AnyCamera, CalibrationError, CameraError, FisheyeCamera, KannalaBrandt};
use crate::{Pixel, Point3};

const PI: f64 = std::f64::consts::PI;

fn equidistant() -> KannalaBrandt {
    KannalaBrandt::new(
        "eq",
        (1280, 1024),
        (300.0, 300.0),
        Pixel::new(640.0, 512.0),
        [0.0; 4],
        None,
    )
    .unwrap()
}

fn distorted() -> KannalaBrandt {
    KannalaBrandt::new(
        "kb",
        (1280, 1024),
        (320.0, 310.0),
        Pixel::new(630.0, 520.0),
        [0.1, -0.02, 0.0, 0.0],
        None,
    )
    .unwrap()
}

#[test]
fn equidistant_lens_maps_angle_linearly_to_radius() {
    let cam = equidistant();
    // (0, 1, 1): θ = π/4 along +y ⇒ v = 512 + 300·π/4 = 512 + 235.61944901923448.
    let px = cam.project(Point3::new(0.0, 1.0, 1.0)).unwrap();
    assert!(
        (px - Pixel::new(640.0, 747.619_449_019_234_5)).norm() < 1e-9,
        "{px:?}"
    );
    // (−1, 0, 0): θ = π/2 along −x ⇒ u = 640 − 300·π/2 = 640 − 471.23889803846896.
    let px = cam.project(Point3::new(-1.0, 0.0, 0.0)).unwrap();
    assert!(
        (px - Pixel::new(168.761_101_961_531, 512.0)).norm() < 1e-9,
        "{px:?}"
    );
    // (1, 0, −√3): θ = 150° = 5π/6 (behind the camera) ⇒ u = 640 + 300·2.6179938779914944.
    let px = cam.project(Point3::new(1.0, 0.0, -(3f64.sqrt()))).unwrap();
    assert!(
        (px - Pixel::new(1_425.398_163_397_448, 512.0)).norm() < 1e-9,
        "{px:?}"
    );
}

#[test]
fn distortion_coefficients_enter_as_odd_powers_of_theta() {
    let cam = distorted();
    // (1, 1, √2): r = √2 = z ⇒ θ = π/4 = 0.7853981633974483, θ² = 0.6168502750680849,
    // θ⁴ = 0.380504261851572, θ_d = θ(1 + 0.1·0.6168502750680849 − 0.02·0.380504261851572)
    //     = 0.7853981633974483 · 1.054074942269777 = 0.8278685237419542.
    // x/r = y/r = 1/√2 = 0.7071067811865476.
    // u = 630 + 320·0.8278685237419542·0.7071067811865476 = 817.3252630620264.
    let theta_d = std::f64::consts::FRAC_PI_4 * 1.054_074_942_269_777;
    let u = 630.0 + 320.0 * theta_d * std::f64::consts::FRAC_1_SQRT_2;
    let v = 520.0 + 310.0 * theta_d * std::f64::consts::FRAC_1_SQRT_2;
    let px = cam.project(Point3::new(1.0, 1.0, 2f64.sqrt())).unwrap();
    assert!(
        (px - Pixel::new(u, v)).norm() < 1e-9,
        "{px:?} vs ({u}, {v})"
    );
    assert!(
        (u - 817.325_263_062_026_4).abs() < 1e-9,
        "hand value of u: {u}"
    );
}

#[test]
fn unproject_inverts_the_hand_values() {
    let cam = equidistant();
    let ray = cam
        .pixel_to_ray(Pixel::new(640.0, 747.619_449_019_234_5))
        .unwrap();
    let want = Point3::new(0.0, 1.0, 1.0).normalize();
    assert!((ray - want).norm() < 1e-12, "{ray:?}");
    assert_eq!(
        cam.pixel_to_ray(Pixel::new(640.0, 512.0)).unwrap(),
        Point3::z()
    );
}

#[test]
fn degenerate_input_is_an_error_not_a_panic() {
    let cam = distorted();
    assert_eq!(cam.project(Point3::zeros()), Err(CameraError::ZeroVector));
    assert_eq!(
        cam.project(Point3::new(0.0, 0.0, -1.0)),
        Err(CameraError::BackwardAxis)
    );
    assert_eq!(
        cam.project(Point3::new(0.0, 0.0, 1.0)),
        Ok(Pixel::new(630.0, 520.0))
    );
    assert_eq!(
        cam.project(Point3::new(f64::NAN, 0.0, 1.0)),
        Err(CameraError::NonFinite)
    );
    // θ_d(θ) = θ + 0.1θ³ − 0.02θ⁵ peaks where 1 + 0.3θ² − 0.1θ⁴ = 0 ⇒ θ² = (0.3 + √0.49)/0.2 = 5
    // ⇒ θ = √5 = 2.2360679... rad; beyond θ_d(√5) there is no ray.
    assert!(
        (cam.max_angle() - 5f64.sqrt()).abs() < 1e-9,
        "{}",
        cam.max_angle()
    );
    let far = Pixel::new(630.0 + 320.0 * 10.0, 520.0);
    assert!(matches!(
        cam.pixel_to_ray(far),
        Err(CameraError::OutsideLensRange { .. })
    ));
}

proptest! {
    #[test]
    fn roundtrip_within_the_field_of_view(frac in 0.0f64..0.999, phi in 0.0f64..(2.0 * PI)) {
        let cam = distorted();
        let theta = frac * cam.max_angle();
        let p = Point3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
        prop_assume!(p.xy().norm() > 1e-9);
        let ray = cam.pixel_to_ray(cam.project(p).unwrap()).unwrap();
        prop_assert!((ray - p).norm() < 1e-9, "{:?} vs {:?}", ray, p);
    }
}

#[test]
fn json_format_loads_and_names_bad_fields() {
    let text = r#"{"model": "kannala-brandt", "name": "test", "size": [1280, 1024],
        "fx": 320, "fy": 310, "cx": 630, "cy": 520, "k": [0.1, -0.02, 0, 0], "max_angle_deg": 100}"#;
    let cam = AnyCamera::from_json_str(text).unwrap();
    assert_eq!(cam.name(), "test");
    assert!((cam.max_angle().to_degrees() - 100.0).abs() < 1e-12);
    assert_eq!(
        cam.project(Point3::new(1.0, 1.0, 2f64.sqrt())),
        distorted().project(Point3::new(1.0, 1.0, 2f64.sqrt()))
    );

    let bad = text.replace("\"fy\": 310", "\"fy\": -1");
    let err = AnyCamera::from_json_str(&bad).unwrap_err().to_string();
    assert!(err.contains("fy"), "{err}");
    let bad = text.replace("[0.1, -0.02, 0, 0]", "[0.1, -0.02, 0]");
    let err = AnyCamera::from_json_str(&bad).unwrap_err().to_string();
    assert!(err.contains('k'), "{err}");
    let bad = text.replace("\"max_angle_deg\": 100", "\"max_angle_deg\": 170");
    let err = AnyCamera::from_json_str(&bad).unwrap_err().to_string();
    assert!(err.contains("max_angle_deg"), "{err}");
    let bad = text.replace("kannala-brandt", "pinhole");
    let err = AnyCamera::from_json_str(&bad).unwrap_err().to_string();
    assert!(err.contains("model"), "{err}");
    let err = AnyCamera::from_json_str("{\"foo\": 1}").unwrap_err();
    assert!(
        matches!(err, CalibrationError::UnknownFormat { .. }),
        "{err}"
    );
}
