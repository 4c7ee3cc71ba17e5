//! Any bytes as a motion corpus folder: the input split at the first `\0\0` into
//! `manifest.json` and `tracks.npz`, written to a temporary folder and read back. The reader
//! must return a corpus or an error naming the file, never panic or allocate past the input.
#![no_main]

use egomocap_data::corpus::Corpus;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let cut = data.windows(2).position(|w| w == [0, 0]).unwrap_or(data.len());
    let (manifest, tracks) = data.split_at(cut);
    let tracks = tracks.get(2..).unwrap_or(&[]);
    let dir = tempfile::tempdir().expect("a temporary folder");
    std::fs::write(dir.path().join("manifest.json"), manifest).expect("written");
    std::fs::write(dir.path().join("tracks.npz"), tracks).expect("written");
    match Corpus::read(dir.path()) {
        Err(e) => {
            let s = e.to_string();
            assert!(s.contains("manifest.json") || s.contains("tracks.npz"), "{s}");
        }
        Ok(c) => assert_eq!(c.tracks.len(), c.manifest.clips.len()),
    }
});
