//! Parity with TFLite on MediaPipe's `hand_landmark_full.tflite`.
//!
//! The model is not in the repository (docs/mediapipe-hands.md says how to get it); the tests
//! read it from `$EGOMOCAP_HAND_LANDMARK_TFLITE`, else `/work/dl/hand_landmark_full.tflite`,
//! and are skipped with a message when it is absent. The expected values come from TFLite's
//! own interpreter (scripts/mediapipe-hand-fixtures.py), never from this crate.

use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::tensor::{Device, Tensor, TensorData};
use egomocap_npy::Npz;
use egomocap_tflite::hand::OUTPUT_NAMES;
use egomocap_tflite::model::{Activation, BuiltinOp, Options, Padding};
use egomocap_tflite::{GraphNet, HandLandmarkNet, Model};
use ndarray::Array3;
use serde_json::Value;

/// Relative tolerance of the parity check: an output's largest difference over its largest
/// magnitude (outputs near zero, like a world landmark at the hand's centre, make an
/// element-wise ratio meaningless).
const TOLERANCE: f64 = 1e-4;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn model_path() -> Option<PathBuf> {
    let path = std::env::var_os("EGOMOCAP_HAND_LANDMARK_TFLITE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/work/dl/hand_landmark_full.tflite"));
    if path.exists() {
        Some(path)
    } else {
        eprintln!(
            "SKIPPED: {} is absent (set EGOMOCAP_HAND_LANDMARK_TFLITE; docs/mediapipe-hands.md)",
            path.display()
        );
        None
    }
}

fn json(name: &str) -> Value {
    let text = std::fs::read_to_string(fixtures().join(name)).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The crop as the network's NCHW input: byte / 255 in f32, as the fixture script computes.
fn crop(npz: &Npz, name: &str) -> Tensor<4> {
    let a: Array3<u8> = npz.array(name).unwrap();
    assert_eq!(a.dim(), (224, 224, 3));
    let mut chw = vec![0f32; 3 * 224 * 224];
    for ((y, x, c), &v) in a.indexed_iter() {
        chw[(c * 224 + y) * 224 + x] = f32::from(v) / 255.0;
    }
    Tensor::from_data(TensorData::new(chw, [1, 3, 224, 224]), &Device::default())
}

fn values(t: Tensor<2>) -> Vec<f64> {
    t.into_data()
        .try_to_vec::<f32>()
        .unwrap()
        .into_iter()
        .map(f64::from)
        .collect()
}

/// Largest |a − b| over the largest |b|.
fn relative(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    let diff = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let scale = want.iter().map(|b| b.abs()).fold(0.0, f64::max);
    diff / scale
}

#[test]
fn graph_matches_independent_readers() {
    let Some(path) = model_path() else { return };
    let model = Model::open(&path).unwrap();
    let graph = json("hand-graph.json");
    let sub = model.main().unwrap();
    assert_eq!(model.version, graph["version"].as_u64().unwrap() as u32);
    let tensors = graph["tensors"].as_array().unwrap();
    assert_eq!(sub.tensors.len(), tensors.len());
    for (t, want) in sub.tensors.iter().zip(tensors) {
        assert_eq!(t.name, want["name"].as_str().unwrap());
        let shape: Vec<i32> = serde_json::from_value(want["shape"].clone()).unwrap();
        assert_eq!(t.shape, shape, "{}", t.name);
        assert_eq!(t.dtype.name(), want["type"].as_str().unwrap(), "{}", t.name);
        assert_eq!(t.buffer as u64, want["buffer"].as_u64().unwrap());
        assert_eq!(
            model.tensor_bytes(t).len() as u64,
            want["buffer_bytes"].as_u64().unwrap()
        );
    }
    let codes = graph["operator_codes"].as_array().unwrap();
    assert_eq!(model.operator_codes.len(), codes.len());
    for (c, want) in model.operator_codes.iter().zip(codes) {
        assert_eq!(
            i64::from(c.deprecated_builtin_code),
            want["deprecated_builtin_code"].as_i64().unwrap()
        );
        assert_eq!(
            i64::from(c.builtin_code),
            want["builtin_code"].as_i64().unwrap()
        );
        assert_eq!(i64::from(c.version), want["version"].as_i64().unwrap());
    }
    let ops = graph["operators"].as_array().unwrap();
    assert_eq!(sub.operators.len(), ops.len());
    let act = |a: Activation| match a {
        Activation::None => 0,
        Activation::Relu => 1,
        Activation::ReluN1To1 => 2,
        Activation::Relu6 => 3,
        Activation::Tanh => 4,
        Activation::SignBit => 5,
    };
    let pad = |p: Padding| match p {
        Padding::Same => "same",
        Padding::Valid => "valid",
    };
    for (o, want) in sub.operators.iter().zip(ops) {
        assert_eq!(o.builtin.name(), want["op"].as_str().unwrap());
        let ins: Vec<i32> = serde_json::from_value(want["inputs"].clone()).unwrap();
        let outs: Vec<i32> = serde_json::from_value(want["outputs"].clone()).unwrap();
        assert_eq!((&o.inputs, &o.outputs), (&ins, &outs));
        let stride = |s: [i32; 2]| serde_json::json!(s);
        match o.options {
            Options::Conv2D(c) => {
                assert_eq!(pad(c.padding), want["padding"]);
                assert_eq!(stride(c.stride), want["stride"]);
                assert_eq!(stride(c.dilation), want["dilation"]);
                assert_eq!(act(c.activation), want["activation"]);
            }
            Options::DepthwiseConv2D(c) => {
                assert_eq!(pad(c.padding), want["padding"]);
                assert_eq!(stride(c.stride), want["stride"]);
                assert_eq!(stride(c.dilation), want["dilation"]);
                assert_eq!(c.depth_multiplier, want["depth_multiplier"]);
                assert_eq!(act(c.activation), want["activation"]);
            }
            Options::FullyConnected(f) => {
                assert_eq!(act(f.activation), want["activation"]);
                assert_eq!(f.keep_num_dims, want["keep_num_dims"]);
            }
            Options::Add(a) => assert_eq!(act(a), want["activation"]),
            Options::Reducer(k) => assert_eq!(k, want["keep_dims"]),
            Options::None => assert!(
                [BuiltinOp::DEQUANTIZE, BuiltinOp::LOGISTIC].contains(&o.builtin),
                "{o:?}"
            ),
            Options::Other(k) => panic!("options type {k} in {o:?}"),
        }
    }
}

/// Runs the three fixture crops and checks all four outputs and the sampled intermediates.
fn check_parity(net: &HandLandmarkNet, report: bool) {
    let reference = json("hand-reference.json");
    let npz = Npz::open(&fixtures().join("hand-inputs.npz")).unwrap();
    let mut worst = 0f64;
    for (name, want) in reference["crops"].as_object().unwrap() {
        let input = crop(&npz, name);
        let inter = want["intermediates"].as_object().unwrap();
        let keep: Vec<usize> = inter
            .values()
            .map(|v| v["tensor"].as_u64().unwrap() as usize)
            .collect();
        let (outputs, kept) = net.graph.forward_traced(input.clone(), &keep).unwrap();
        let plan = net.graph.plan();
        for (o, got) in plan.outputs.iter().zip(outputs) {
            let expected = floats(&want["reference_kernels"][&o.name]);
            let r = relative(&values(got), &expected);
            if report {
                eprintln!("{name} {}: relative error {r:.3e}", o.name);
            }
            assert!(r < TOLERANCE, "{name} {}: relative error {r:.3e}", o.name);
            worst = worst.max(r);
        }
        for ((tname, sample), got) in inter.iter().zip(kept) {
            let got = values(got.expect("traced tensor computed"));
            let idx = sample["flat_index"].as_array().unwrap();
            let got: Vec<f64> = idx
                .iter()
                .map(|i| got[i.as_u64().unwrap() as usize])
                .collect();
            let r = relative(&got, &floats(&sample["values"]));
            if report {
                eprintln!("{name} intermediate {tname}: relative error {r:.3e}");
            }
            assert!(r < TOLERANCE, "{name} {tname}: relative error {r:.3e}");
        }
        // The named outputs are the same numbers, reshaped.
        let named = net.forward(input).unwrap();
        let l = named.landmarks.reshape([1, 63]);
        let r = relative(
            &values(l),
            &floats(&want["reference_kernels"][OUTPUT_NAMES[0]]),
        );
        assert!(r < TOLERANCE, "{name} landmarks: {r:.3e}");
    }
    if report {
        eprintln!("largest relative error of all outputs: {worst:.3e}");
    }
}

#[test]
fn landmarks_match_tflite_and_export_round_trips() {
    let Some(path) = model_path() else { return };
    let device = Device::default();
    let reference = json("hand-reference.json");
    let sha = reference["model_sha256"].as_str().unwrap();
    let net = HandLandmarkNet::open(&path, &device).unwrap();
    check_parity(&net, true);

    // Forward time per crop, batch 1, after one warm-up pass.
    let npz = Npz::open(&fixtures().join("hand-inputs.npz")).unwrap();
    let input = crop(&npz, "blob");
    net.forward(input.clone()).unwrap();
    let runs = 5;
    let start = Instant::now();
    for _ in 0..runs {
        let out = net.forward(input.clone()).unwrap();
        out.presence.into_data();
    }
    eprintln!(
        "forward: {:.1} ms per crop (batch 1, {runs} runs; model sha256 {sha})",
        start.elapsed().as_secs_f64() * 1e3 / f64::from(runs)
    );

    let dir = tempfile::tempdir().unwrap();
    let (config, weights) = (
        dir.path().join("plan.json"),
        dir.path().join("w.safetensors"),
    );
    net.graph.save(&config, &weights).unwrap();
    let loaded = HandLandmarkNet::load(&config, &weights, &device).unwrap();
    check_parity(&loaded, false);
    // A weights file missing a tensor is refused, not loaded half-way.
    let plan: egomocap_tflite::Plan =
        serde_json::from_str(&std::fs::read_to_string(&config).unwrap()).unwrap();
    let mut bigger = plan.clone();
    bigger.linears.push(egomocap_tflite::plan::LinearSpec {
        in_features: 2,
        out_features: 2,
        activation: Activation::None,
    });
    let err = GraphNet::new(bigger, &device)
        .unwrap()
        .load_from(&mut burn::store::SafetensorsStore::from_file(&weights));
    assert!(err.is_err(), "a missing tensor must be an error");
}

use burn::store::ModuleSnapshot;

#[test]
fn truncated_real_model_is_an_error_with_an_offset() {
    let Some(path) = model_path() else { return };
    let bytes = std::fs::read(&path).unwrap();
    // 200 cuts spread over the file, plus the first 64 bytes one by one (the header and the
    // root table's offsets).
    let cuts = (0..64).chain((1..=200).map(|k| bytes.len() * k / 201));
    for len in cuts {
        match Model::from_bytes(bytes[..len].to_vec(), "cut.tflite") {
            Err(egomocap_tflite::TfliteError::Malformed { offset, .. }) => {
                assert!(offset <= len, "cut at {len}: offset {offset}")
            }
            Err(e) => panic!("cut at {len}: {e}"),
            Ok(_) => panic!("a model cut at {len} of {} bytes parsed", bytes.len()),
        }
    }
}

/// The model shipped in models/hands-mediapipe (float16 safetensors, embedded in the build
/// when the folder is there) against TFLite's outputs on the committed fixture crops: the
/// parity check that runs in CI without the `.tflite`.
#[test]
fn shipped_model_matches_tflite() {
    if egomocap_tflite::shipped::files().is_none() {
        eprintln!("SKIPPED: this build embeds no models/hands-mediapipe");
        return;
    }
    let net = egomocap_tflite::shipped::hand_landmarks(&Device::default()).unwrap();
    check_parity(&net, true);
}

/// Float16 storage gives back exactly the weights the `.tflite` DEQUANTIZEs: the reloaded
/// network's outputs equal the rebuilt one's bit for bit, at half the file size.
#[test]
fn float16_export_reloads_the_exact_weights() {
    let Some(path) = model_path() else { return };
    let device = Device::default();
    let net = HandLandmarkNet::open(&path, &device).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    net.graph
        .save_as(
            &p("plan.json"),
            &p("h.safetensors"),
            egomocap_tflite::WeightStorage::F16,
        )
        .unwrap();
    net.graph
        .save(&p("plan32.json"), &p("f.safetensors"))
        .unwrap();
    let (h, f) = (
        std::fs::metadata(p("h.safetensors")).unwrap().len(),
        std::fs::metadata(p("f.safetensors")).unwrap().len(),
    );
    // Twice the data, the same header (about 8 KB, counted twice here).
    assert!((2 * h as i64 - f as i64).abs() < 16_384, "{h} vs {f} bytes");
    let loaded = HandLandmarkNet::load(&p("plan.json"), &p("h.safetensors"), &device).unwrap();
    let npz = Npz::open(&fixtures().join("hand-inputs.npz")).unwrap();
    let input = crop(&npz, "blob");
    let (a, b) = (
        net.graph.forward(input.clone()).unwrap(),
        loaded.graph.forward(input).unwrap(),
    );
    for (x, y) in a.into_iter().zip(b) {
        assert_eq!(values(x), values(y));
    }
}
