//! `import mediapipe-hands` and the MediaPipe path of the hands stage.

use std::io::Write;
use std::path::{Path, PathBuf};

use burn::tensor::{Tensor, TensorData};
use egomocap_tflite::{GraphNet, HandLandmarkNet, Model};

use crate::*;

/// A tiny graph shaped like the hand landmark network (built by egomocap-tflite's tests).
fn tiny_tflite() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tflite/tests/fixtures/tiny-hand-landmark.tflite")
}

/// All four outputs of a network on a colour-ramp crop.
fn outputs(net: &HandLandmarkNet) -> Vec<Vec<f32>> {
    let device = burn::tensor::Device::default();
    let v: Vec<f32> = (0..3 * 224 * 224)
        .map(|i| ((i * 31) % 256) as f32 / 255.0)
        .collect();
    let out = net
        .forward(Tensor::from_data(
            TensorData::new(v, [1, 3, 224, 224]),
            &device,
        ))
        .unwrap();
    let f = |d: TensorData| d.try_to_vec::<f32>().unwrap();
    vec![
        f(out.landmarks.into_data()),
        f(out.presence.into_data()),
        f(out.handedness.into_data()),
        f(out.world_landmarks.into_data()),
    ]
}

fn from_tflite(path: &Path) -> HandLandmarkNet {
    let device = burn::tensor::Device::default();
    let model = Model::open(path).unwrap();
    HandLandmarkNet::from_graph(GraphNet::from_tflite(&model, &device).unwrap()).unwrap()
}

fn load(dir: &Path) -> HandLandmarkNet {
    HandLandmarkNet::load(
        &dir.join("hand-landmark-full.plan.json"),
        &dir.join("hand-landmark-full.safetensors"),
        &burn::tensor::Device::default(),
    )
    .unwrap()
}

#[test]
fn import_from_a_tflite_or_a_wheel_loads_back_with_equal_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let tflite = tiny_tflite();
    let want = outputs(&from_tflite(&tflite));
    let out = dir.path().join("from-tflite");
    let o = egomocap(
        &[
            "import",
            "mediapipe-hands",
            "--tflite",
            p(&tflite),
            "--out",
            p(&out),
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(outputs(&load(&out)), want);
    let card = std::fs::read_to_string(out.join("MODEL_CARD.md")).unwrap();
    // The card names the source's sha256, computed here independently.
    let sha = std::process::Command::new("sha256sum")
        .arg(&tflite)
        .output()
        .unwrap();
    let sha = String::from_utf8_lossy(&sha.stdout)
        .split_whitespace()
        .next()
        .unwrap()
        .to_owned();
    assert!(card.contains(&sha), "{card}");
    let licence = std::fs::read_to_string(out.join("LICENSE")).unwrap();
    assert!(licence.contains("Apache License") && licence.contains("Version 2.0"));

    // The same file inside a wheel, with a licence of its own.
    let wheel = dir.path().join("mediapipe-0.10.14-test.whl");
    {
        let mut z = zip::ZipWriter::new(std::fs::File::create(&wheel).unwrap());
        let opts = zip::write::SimpleFileOptions::default();
        z.start_file(
            "mediapipe/modules/hand_landmark/hand_landmark_full.tflite",
            opts,
        )
        .unwrap();
        z.write_all(&std::fs::read(&tflite).unwrap()).unwrap();
        z.start_file("mediapipe-0.10.14.dist-info/LICENSE", opts)
            .unwrap();
        z.write_all(b"Apache License, the wheel's own copy\n")
            .unwrap();
        z.finish().unwrap();
    }
    let out = dir.path().join("from-wheel");
    let o = egomocap(
        &[
            "import",
            "mediapipe-hands",
            "--wheel",
            p(&wheel),
            "--out",
            p(&out),
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(outputs(&load(&out)), want);
    assert_eq!(
        std::fs::read_to_string(out.join("LICENSE")).unwrap(),
        "Apache License, the wheel's own copy\n"
    );
    let card = std::fs::read_to_string(out.join("MODEL_CARD.md")).unwrap();
    assert!(card.contains("mediapipe-0.10.14-test.whl") && card.contains(&sha));

    // Bad input: exit 2 naming the file.
    let empty = dir.path().join("empty.whl");
    std::fs::write(&empty, b"").unwrap();
    let o = egomocap(
        &[
            "import",
            "mediapipe-hands",
            "--wheel",
            p(&empty),
            "--out",
            p(&out),
        ],
        "",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("empty.whl"), "{}", stderr(&o));
    let o = egomocap(
        &[
            "import",
            "mediapipe-hands",
            "--tflite",
            p(&empty),
            "--out",
            p(&out),
        ],
        "",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("empty.whl"), "{}", stderr(&o));
}

#[test]
fn the_mediapipe_hands_stage_gives_plausible_hands_on_a_rendered_frame() {
    if egomocap_tflite::shipped::files().is_none() {
        eprintln!("SKIPPED: this build embeds no models/hands-mediapipe");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("full");
    let o = egomocap(
        &[
            "synth",
            "--out",
            p(&data),
            "--sequences",
            "1",
            "--frames",
            "2",
            "--seed",
            "3",
            "--samples",
            "1",
            "--procedural",
            "1",
            "--size",
            "full",
            "--motions",
            &shared("mocap/deepmimic/humanoid3d_jog.txt"),
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let poses = dir.path().join("poses.npz");
    let o = egomocap(
        &[
            "predict",
            "whole-body",
            "--input",
            p(&data),
            "--out",
            p(&poses),
            "--hand-model",
            "mediapipe",
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // Finite and plausible: every hand joint finite, within 30 cm of its wrist (a hand spans
    // about 19 cm, wrist to middle tip), the wrist on the body's, in-view flags probabilities.
    let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&poses).unwrap()).unwrap();
    let body: ndarray::Array3<f32> = npz.by_name("body").unwrap();
    for (name, wrist) in [("left_hand", 6), ("right_hand", 3)] {
        let hand: ndarray::Array3<f32> = npz.by_name(name).unwrap();
        let flag: ndarray::Array1<f32> = npz.by_name(&format!("{name}_in_view")).unwrap();
        assert_eq!(hand.shape(), &[2, 21, 3]);
        assert!(flag.iter().all(|p| (0.0..=1.0).contains(p)), "{flag}");
        for f in 0..2 {
            let at = |j: usize| ndarray::Array1::from_iter((0..3).map(|c| hand[[f, j, c]]));
            let w = at(0);
            for c in 0..3 {
                assert!(
                    (w[c] - body[[f, wrist, c]]).abs() < 1e-5,
                    "{name} frame {f}"
                );
            }
            let mut reach = 0f32;
            for j in 1..21 {
                let d = (at(j) - &w).mapv(|v| v * v).sum().sqrt();
                assert!(
                    d.is_finite() && d < 0.3,
                    "{name} frame {f} joint {j}: {d} m"
                );
                reach = reach.max(d);
            }
            assert!(reach > 0.02, "{name} frame {f}: a hand of {reach} m");
        }
    }
}
