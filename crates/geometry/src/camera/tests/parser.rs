//! The calibration parser on hostile input (the cargo-fuzz target explores further; these run in CI).

use proptest::prelude::*;
use serde_json::{json, Value};

use super::super::test_support::calibration_path;
use super::super::{AnyCamera, FisheyeCamera};
use crate::{PatchGridSpec, Pixel, Point3};

fn exercise(camera: &AnyCamera) {
    let (w, h) = camera.image_size();
    for (u, v) in [
        (0.0, 0.0),
        (f64::from(w) / 2.0, f64::from(h) / 2.0),
        (-1e9, 1e9),
    ] {
        if let Ok(ray) = camera.pixel_to_ray(Pixel::new(u, v)) {
            assert!(ray.iter().all(|c| c.is_finite()), "ray {ray:?}");
            if let Ok(px) = camera.project(ray) {
                assert!(px.iter().all(|c| c.is_finite()), "pixel {px:?}");
            }
        }
    }
    if let Ok(px) = camera.project(Point3::new(0.3, -0.2, 1.0)) {
        assert!(px.iter().all(|c| c.is_finite()));
    }
    let _ = PatchGridSpec {
        patches: 2,
        patch_size: 2,
        half_extent: 0.2,
    }
    .build(camera);
}

fn any_json() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<f64>()
            .prop_filter("JSON has no NaN/inf", |v| v.is_finite())
            .prop_map(Value::from),
        (-1e6f64..1e6).prop_map(Value::from),
        "[a-z]{0,6}".prop_map(Value::from),
        prop::collection::vec(-1e3f64..1e3, 0..20).prop_map(|v| json!(v)),
        prop::collection::vec(prop::collection::vec(-1e3f64..1e3, 0..5), 0..5)
            .prop_map(|v| json!(v)),
    ]
}

fn base() -> Value {
    serde_json::from_str(
        &std::fs::read_to_string(calibration_path("fisheye.calibration_01_12.json")).unwrap(),
    )
    .unwrap()
}

const FIELDS: [&str; 6] = [
    "size",
    "intrinsic",
    "polynomialC2W",
    "polynomialW2C",
    "imageCircleRadius",
    "name",
];

proptest! {
    #[test]
    fn arbitrary_text_never_panics(text in ".{0,200}") {
        if let Ok(camera) = AnyCamera::from_json_str(&text) {
            exercise(&camera);
        }
    }

    #[test]
    fn mutated_ocam_files_load_or_fail_cleanly(field in 0usize..FIELDS.len(), value in any_json()) {
        let mut v = base();
        v[FIELDS[field]] = value;
        match AnyCamera::from_json_str(&v.to_string()) {
            Ok(camera) => exercise(&camera),
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    #[test]
    fn mutated_coefficients_load_or_fail_cleanly(which in 0usize..2, index in 0usize..15, value in -1e12f64..1e12) {
        let mut v = base();
        let key = ["polynomialC2W", "polynomialW2C"][which];
        let len = v[key].as_array().unwrap().len();
        v[key][index % len] = json!(value);
        if let Ok(camera) = AnyCamera::from_json_str(&v.to_string()) {
            exercise(&camera);
        }
    }

    #[test]
    fn mutated_kannala_brandt_files_load_or_fail_cleanly(
        field in 0usize..7, value in any_json()
    ) {
        let mut v = json!({"model": "kannala-brandt", "size": [640, 480], "fx": 200, "fy": 200,
                           "cx": 320, "cy": 240, "k": [0.01, 0.0, 0.0, 0.0]});
        let key = ["size", "fx", "fy", "cx", "cy", "k", "max_angle_deg"][field];
        v[key] = value;
        if let Ok(camera) = AnyCamera::from_json_str(&v.to_string()) {
            exercise(&camera);
        }
    }
}

#[test]
fn absurd_radii_and_sizes_load_quickly() {
    let start = std::time::Instant::now();
    let text = r#"{"size": [4000000000, 4000000000], "intrinsic": [[1, 0, 5], [0, 1, 5]],
        "polynomialC2W": [-1], "polynomialW2C": [0, 1], "imageCircleRadius": 1e300}"#;
    if let Ok(camera) = AnyCamera::from_json_str(text) {
        exercise(&camera);
    }
    assert!(
        start.elapsed().as_secs_f64() < 2.0,
        "took {:?}",
        start.elapsed()
    );
}
