//! `egomocap import official` on the parity fixtures of crates/nets/tests/fixtures/official
//! (random weights at reduced widths, expected values from the PyTorch transcription).

use std::path::PathBuf;

use ndarray::{Array3, ArrayD};

use super::{egomocap, p, says};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../nets/tests/fixtures/official")
        .join(name)
}

#[test]
fn an_imported_official_body_network_predicts_the_official_joints() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("official");
    let pth = fixture("fisheyevit.pth");
    let o = egomocap(
        &["import", "official", "--body", p(&pth), "--out", p(&out)],
        "",
    );
    says(&o, true, "160 tensors used");
    let body = out.join("body");
    for f in [
        "config.json",
        "model.safetensors",
        "patches_2d.npy",
        "MODEL_CARD.md",
    ] {
        assert!(body.join(f).exists(), "{f}");
    }

    // The fixture's network input as a 256² frame.
    let rgb: Array3<u8> = ndarray_npy::read_npy(fixture("body_input_rgb.npy")).unwrap();
    let frames = tmp.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    image::RgbImage::from_raw(256, 256, rgb.iter().copied().collect())
        .unwrap()
        .save(frames.join("000000.png"))
        .unwrap();
    let poses = tmp.path().join("poses.npz");
    let o = egomocap(
        &[
            "predict",
            "body",
            "--input",
            p(&frames),
            "--weights",
            p(&body),
            "--out",
            p(&poses),
        ],
        "",
    );
    says(&o, true, "official-fisheyevit");
    let mut npz = ndarray_npy::NpzReader::new(std::fs::File::open(&poses).unwrap()).unwrap();
    let got: ArrayD<f32> = npz.by_name("body").unwrap();
    let want: ArrayD<f64> = ndarray_npy::read_npy(fixture("body_joints.npy")).unwrap();
    assert_eq!(got.shape(), want.shape());
    let worst_mm = got
        .iter()
        .zip(want.iter())
        .map(|(g, w)| (f64::from(*g) - w).abs() * 1000.0)
        .fold(0.0, f64::max);
    assert!(worst_mm < 1e-3, "joints differ by {worst_mm} mm");

    // A sampling grid of the wrong shape is refused, naming the file.
    let grid = body.join("patches_2d.npy");
    ndarray_npy::write_npy(&grid, &ndarray::Array4::<f32>::zeros((255, 16, 16, 2))).unwrap();
    let o = egomocap(
        &[
            "predict",
            "body",
            "--input",
            p(&frames),
            "--weights",
            p(&body),
            "--out",
            p(&poses),
        ],
        "",
    );
    says(&o, false, "patches_2d.npy");
}

#[test]
fn what_cannot_be_imported_is_refused_by_name_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("official");
    let body = fixture("fisheyevit.pth");
    let den = fixture("diffusion_denoiser.pth");
    let o = egomocap(
        &[
            "import",
            "official",
            "--body",
            p(&body),
            "--diffusion",
            p(&den),
            "--out",
            p(&out),
        ],
        "",
    );
    says(
        &o,
        false,
        "diffusion_denoiser.pth: importing the official denoiser",
    );
    assert!(!out.exists());
    // A checkpoint of another network: the key it lacks is named.
    let o = egomocap(
        &["import", "official", "--body", p(&den), "--out", p(&out)],
        "",
    );
    says(&o, false, "backbone.patch_embed.proj.weight");
    let o = egomocap(
        &[
            "import",
            "official",
            "--body",
            p(&body),
            "--heads",
            "5",
            "--out",
            p(&out),
        ],
        "",
    );
    says(&o, false, "5 attention heads");
    assert!(!out.exists());
}
