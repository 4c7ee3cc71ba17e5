use super::super::test_support::cam_01_12;
use super::super::{FisheyeCamera, ImageTransform, Resampled};
use crate::{Pixel, Point3};

#[test]
fn network_input_pixels_map_as_reference_section_1_5() {
    // 256² input pixel x ↔ u = 4x + 1.5 + 128, v = 4y + 1.5 (reference-method §1.5 table).
    let t = ImageTransform::crop((128, 0), (1024, 1024)).then_resize((256, 256));
    for (x, y) in [(0.0, 0.0), (10.0, 200.0), (255.0, 255.0)] {
        let orig = t.inverse(Pixel::new(x, y));
        assert!((orig - Pixel::new(4.0 * x + 1.5 + 128.0, 4.0 * y + 1.5)).norm() < 1e-12);
        assert!((t.forward(orig) - Pixel::new(x, y)).norm() < 1e-12);
    }
}

#[test]
fn resampled_camera_sees_the_same_rays() {
    let cam = cam_01_12();
    let small = Resampled::new(
        cam.clone(),
        ImageTransform::resize((1280, 1024), (640, 512)),
    )
    .unwrap();
    assert_eq!(small.image_size(), (640, 512));
    let p = Point3::new(0.2, 0.3, 1.0);
    let full = cam.project(p).unwrap();
    let half = small.project(p).unwrap();
    // Half size: new = (old + 0.5)/2 − 0.5.
    assert!(
        (half - Pixel::new((full.x + 0.5) / 2.0 - 0.5, (full.y + 0.5) / 2.0 - 0.5)).norm() < 1e-12
    );
    let ray = small.pixel_to_ray(half).unwrap();
    assert!((ray - cam.pixel_to_ray(full).unwrap()).norm() < 1e-12);
    assert!(small.is_pixel_valid(Pixel::new(320.0, 256.0)));
    assert!(!small.is_pixel_valid(Pixel::new(700.0, 256.0)));
}

#[test]
fn degenerate_transforms_are_rejected() {
    let t = ImageTransform {
        crop_origin: (0.0, 0.0),
        crop_size: (0.0, 10.0),
        output: (10, 10),
    };
    assert!(Resampled::new(cam_01_12(), t).is_err());
}
