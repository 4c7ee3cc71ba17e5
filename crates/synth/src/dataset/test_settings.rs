//! Settings and motion sources shared by the dataset's tests.

use super::*;
use crate::test_data::{cmu_walk, deepmimic};

pub(super) fn settings() -> SynthSettings {
    SynthSettings {
        motions: vec!["walk".into(), "jog".into()],
        depth: true,
        segmentation: true,
        procedural: 0.5,
        ..SynthSettings::procedural_only(2, 6, 42, 1, true)
    }
}

pub(super) fn sources() -> Vec<MotionSource> {
    vec![
        MotionSource {
            name: "walk".into(),
            track: cmu_walk(),
        },
        MotionSource {
            name: "jog".into(),
            track: deepmimic("jog"),
        },
    ]
}

/// Five frames of mocap clips, one ray per pixel, no effects.
pub(super) fn mocap_only() -> SynthSettings {
    SynthSettings {
        procedural: 0.0,
        frames: 5,
        samples: 1,
        effects: false,
        ..settings()
    }
}
