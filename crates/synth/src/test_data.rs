//! Real mocap from ../shared/data for tests, with a message saying where it was looked for.

use std::path::PathBuf;

use egomocap_skeleton::mocap::body15::{extract, BodyTrack};
use egomocap_skeleton::mocap::bvh::{Bvh, BvhUnits};
use egomocap_skeleton::mocap::deepmimic::Character;

pub fn data(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    assert!(
        p.exists(),
        "this test needs the shared mocap data at {p:?} (see ../shared/data/DATA.md)"
    );
    p
}

/// CMU 131_01: start, walk, stop.
pub fn cmu_walk() -> BodyTrack {
    let m = Bvh::from_path(data("mocap/cmu/131_01.bvh"))
        .unwrap()
        .to_motion(BvhUnits::Auto, "131_01");
    extract(&m).unwrap()
}

/// A DeepMimic clip by name (`jog`, `backflip`, ...).
pub fn deepmimic(name: &str) -> BodyTrack {
    let ch = Character::from_path(data("mocap/deepmimic/char_humanoid3d.txt")).unwrap();
    extract(
        &ch.read_motion(data(&format!("mocap/deepmimic/humanoid3d_{name}.txt")))
            .unwrap(),
    )
    .unwrap()
}
