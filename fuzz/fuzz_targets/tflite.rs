//! Any bytes into the TFLite reader: it must return a model or an error, never panic, and a
//! model it accepts must rebuild into a network or be refused, again without panicking.
#![no_main]

use burn::tensor::Device;
use egomocap_tflite::{GraphNet, Model};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(model) = Model::from_bytes(data.to_vec(), "fuzz.tflite") else { return };
    let _ = GraphNet::from_tflite(&model, &Device::default());
});
