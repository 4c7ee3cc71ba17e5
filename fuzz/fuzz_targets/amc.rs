//! Any text into the ASF/AMC readers: the first byte picks which (an ASF skeleton, or an AMC
//! motion read against CMU's subject-1 skeleton); never a panic, errors name the file.
#![no_main]

use std::path::Path;
use std::sync::OnceLock;

use egomocap_skeleton::mocap::amc::Asf;
use libfuzzer_sys::fuzz_target;

fn cmu_01() -> &'static Asf {
    static ASF: OnceLock<Asf> = OnceLock::new();
    ASF.get_or_init(|| {
        let text = include_str!("../../../shared/data/mocap/cmu/01.asf");
        Asf::parse(Path::new("01.asf"), text).expect("the shared ASF reads")
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    if mode % 2 == 0 {
        if let Err(e) = Asf::parse(Path::new("fuzz.asf"), text) {
            assert!(e.to_string().starts_with("fuzz.asf"), "{e}");
        }
    } else if let Err(e) = cmu_01().parse_amc(Path::new("fuzz.amc"), text, 120.0) {
        assert!(e.to_string().starts_with("fuzz.amc"), "{e}");
    }
});
