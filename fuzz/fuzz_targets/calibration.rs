//! Any bytes into the calibration parser: it must return a camera or an error, never panic, and a
//! camera it accepts must answer every query without panicking or producing NaN.
#![no_main]

use egomocap_geometry::{AnyCamera, FisheyeCamera, PatchGridSpec, Pixel, Point3};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(camera) = AnyCamera::from_json_str(text) else { return };
    let (w, h) = camera.image_size();
    for (u, v) in [(0.0, 0.0), (f64::from(w) / 2.0, f64::from(h) / 2.0), (f64::from(w), f64::from(h)), (-1e9, 1e9)] {
        if let Ok(ray) = camera.pixel_to_ray(Pixel::new(u, v)) {
            assert!(ray.iter().all(|c| c.is_finite()), "ray of ({u}, {v}) is {ray:?}");
            if let Ok(px) = camera.project(ray) {
                assert!(px.iter().all(|c| !c.is_nan()), "pixel of {ray:?} is {px:?}");
            }
        }
    }
    for p in [Point3::new(0.3, -0.2, 1.0), Point3::new(1.0, 0.0, -1.0), Point3::new(0.0, 0.0, 1.0)] {
        if let Ok(px) = camera.project(p) {
            assert!(px.iter().all(|c| !c.is_nan()), "pixel of {p:?} is {px:?}");
        }
    }
    let _ = PatchGridSpec { patches: 2, patch_size: 2, half_extent: 0.2 }.build(&camera);
});
