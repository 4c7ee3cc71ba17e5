//! Any bytes into the pickle and checkpoint readers: each must return a value or an error,
//! never panic, never allocate what a declared length or shape claims without the bytes to
//! back it (libFuzzer's -rss_limit_mb and -malloc_limit_mb catch that), and a value it returns
//! must flatten and convert without panicking.
//!
//! Three ways in, so the torch code is reached without the fuzzer having to invent zip files:
//! the bytes as a plain pickle; the bytes as a `.pth` file when they start like a zip; and
//! otherwise the bytes as the `data.pkl` of an archive that holds a few storage records.
#![no_main]

use std::io::{Cursor, Write};

use egomocap_pickle::{torch, Value};
use libfuzzer_sys::fuzz_target;
use zip::write::SimpleFileOptions;

/// Walks the tree, converting every array and tensor, as callers will.
fn exercise(value: &Value) {
    let _ = torch::flatten_tensors(value);
    match value {
        Value::Array(t) => {
            assert_eq!(t.numel(), t.shape.iter().product::<usize>());
            let _ = t.to_f32();
        }
        Value::Tensor(t) => {
            let dense = t.to_tensor();
            assert_eq!(dense.numel(), t.numel());
        }
        Value::List(v) | Value::Tuple(v) | Value::Set(v) | Value::FrozenSet(v) => {
            v.iter().for_each(exercise)
        }
        Value::Dict(items) => items.iter().for_each(|(k, v)| {
            exercise(k);
            exercise(v);
        }),
        Value::Object(o) => {
            exercise(&o.callable);
            o.args.iter().for_each(exercise);
            if let Some(s) = &o.state {
                exercise(s);
            }
        }
        _ => {}
    }
    let _ = format!("{value:?}");
}

/// `data_pkl` inside an archive laid out as torch.save lays it out, with storage records
/// `0` to `15` of 2 KiB each.
fn archive(data_pkl: &[u8]) -> Vec<u8> {
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let stored = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file("archive/data.pkl", stored)
        .expect("in memory");
    zip.write_all(data_pkl).expect("in memory");
    zip.start_file("archive/byteorder", stored)
        .expect("in memory");
    zip.write_all(b"little").expect("in memory");
    for key in 0..16 {
        zip.start_file(format!("archive/data/{key}"), stored)
            .expect("in memory");
        let record: Vec<u8> = (0..2048u32)
            .map(|i| (i.wrapping_mul(31) ^ key) as u8)
            .collect();
        zip.write_all(&record).expect("in memory");
    }
    zip.finish().expect("in memory").into_inner()
}

fuzz_target!(|data: &[u8]| {
    if let Ok(value) = egomocap_pickle::from_slice(data) {
        exercise(&value);
    }
    let checkpoint = if data.starts_with(b"PK") {
        torch::from_slice(data)
    } else {
        torch::from_slice(&archive(data))
    };
    if let Ok(value) = checkpoint {
        exercise(&value);
    }
});
