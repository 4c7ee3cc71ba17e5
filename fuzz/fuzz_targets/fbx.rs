//! Any bytes into the binary FBX reader: it must return a motion or an error, never panic, and
//! a motion it returns must be well formed (one position and orientation per joint per frame,
//! parents before children).
#![no_main]

use std::path::Path;

use egomocap_skeleton::mocap::fbx::{binary, parse_motion, FbxUnits};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.fbx");
    if let Err(e) = binary::parse(path, data) {
        // Every node-tree error names the byte it found wrong.
        assert!(e.message.starts_with("byte "), "{e}");
        return;
    }
    for units in [FbxUnits::Auto, FbxUnits::Declared] {
        let Ok(m) = parse_motion(path, data, units) else {
            continue;
        };
        let n = m.names.len();
        assert!(n > 0 && m.frames() > 0);
        assert_eq!((m.parents.len(), m.rest.len()), (n, n));
        assert_eq!(m.orientations.len(), m.frames());
        for (f, o) in m.positions.iter().zip(&m.orientations) {
            assert_eq!((f.len(), o.len()), (n, n));
        }
        for (j, p) in m.parents.iter().enumerate() {
            assert!(
                p.is_none_or(|p| p < j),
                "joint {j}'s parent {p:?} comes after it"
            );
        }
    }
});
