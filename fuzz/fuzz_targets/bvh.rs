//! Any text into the BVH reader, then body-15 recognition and the unit check: each returns a
//! value or an error, never panics, and the error names the file.
#![no_main]

use std::path::Path;

use egomocap_skeleton::mocap::body15::{check_scale, extract};
use egomocap_skeleton::mocap::bvh::{Bvh, BvhUnits};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz.bvh");
    match Bvh::parse(path, text) {
        Err(e) => assert!(e.to_string().starts_with("fuzz.bvh"), "{e}"),
        Ok(bvh) => {
            // Forward kinematics over every frame: bounded by the text's length (each value
            // needs two characters), so no input allocates without bound.
            let m = bvh.to_motion(BvhUnits::Auto, "fuzz.bvh (BVH)");
            assert_eq!(m.positions.len(), m.orientations.len());
            if let Ok(mut track) = extract(&m) {
                let _ = check_scale(&mut track);
            }
        }
    }
});
