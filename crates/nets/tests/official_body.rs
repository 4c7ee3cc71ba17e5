//! Parity of the imported official FisheyeViT with the PyTorch transcription's outputs
//! (`tests/fixtures/official/`, written by `scripts/official-fixtures.py`: random weights at
//! reduced widths with the official depth structure, expected values in float64).

use std::path::{Path, PathBuf};

use burn::tensor::{Device, Tensor, TensorData};
use egomocap_nets::data::Tokeniser;
use egomocap_nets::official::body;
use egomocap_nets::predict::BodyModel;
use ndarray::{Array2, Array3, Array5};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/official")
        .join(name)
}

fn npy<A: ndarray_npy::ReadableElement, D: ndarray::Dimension>(name: &str) -> ndarray::Array<A, D> {
    egomocap_npy::read_npy(&fixture(name)).unwrap()
}

fn input_image() -> image::RgbImage {
    let rgb: Array3<u8> = npy("body_input_rgb.npy");
    assert_eq!(rgb.shape(), &[256, 256, 3]);
    image::RgbImage::from_raw(256, 256, rgb.iter().copied().collect()).unwrap()
}

fn max_diff(a: impl IntoIterator<Item = f64>, b: impl IntoIterator<Item = f64>) -> f64 {
    a.into_iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_imported_fisheyevit_computes_the_official_logits_joints_and_uncertainty() {
    let device = Device::flex();
    let imported = body::import(&fixture("fisheyevit.pth"), None, &device).unwrap();
    let config = imported.config.clone();
    let img = input_image();

    // The tokens: the checkpoint's grid, sampled as grid_sample(align_corners=True).
    let tok = Tokeniser::from_grid_values(&config.input, &imported.grid).unwrap();
    let tokens = tok.tokens(&tok.normalise(&img, None));
    let k = tok.token_len();
    let want: Array5<f32> = npy("body_tokens_sample.npy");
    let got = (0..7).flat_map(|s| tokens[37 * s * k..(37 * s + 1) * k].iter().copied());
    let d = max_diff(got.map(f64::from), want.iter().map(|&v| f64::from(v)));
    assert!(d < 1e-5, "tokens differ by {d}");

    // The logits: the strided sample and the per-joint statistics over all 64³ voxels.
    let x = Tensor::<3>::from_data(TensorData::new(tokens, [1, 256, k]), &device);
    let out = imported
        .net
        .forward(x, &egomocap_nets::model::default_rays());
    let logits = out.heatmap.unwrap().logits;
    assert_eq!(logits.dims(), [1, 15, 64, 64, 64]);
    let l = logits.into_data().try_to_vec::<f32>().unwrap();
    let at = |j: usize, z: usize, y: usize, x: usize| l[((j * 64 + z) * 64 + y) * 64 + x];
    let want: Array5<f32> = npy("body_logits_sample.npy");
    let mut worst = 0.0f64;
    for ((_, j, a, b, c), &w) in want.indexed_iter() {
        let g = at(j, 1 + 8 * a, 3 + 8 * b, 6 + 8 * c);
        worst = worst.max((f64::from(g) - f64::from(w)).abs());
    }
    assert!(worst < 1e-4, "logits differ by {worst}");
    let stats: Array3<f64> = npy("body_logits_stats.npy");
    for j in 0..15 {
        let v = &l[j * 262_144..(j + 1) * 262_144];
        let sum: f64 = v.iter().map(|&x| f64::from(x)).sum();
        let max = v.iter().copied().fold(f32::MIN, f32::max);
        let positive = v.iter().filter(|&&x| x > 0.0).count() as f64 / 262_144.0;
        let s = stats[[0, j, 0]];
        assert!(
            (sum - s).abs() < 1e-6 * s.abs().max(1.0),
            "joint {j}: sum {sum} vs {s}"
        );
        assert!(
            (f64::from(max) - stats[[0, j, 1]]).abs() < 1e-4,
            "joint {j}: max"
        );
        // A voxel within rounding of 0 may fall either side of the ReLU: 30 of 262,144.
        assert!(
            (positive - stats[[0, j, 2]]).abs() < 30.0 / 262_144.0,
            "joint {j}"
        );
    }

    // Joints, pixels and HM through the model as `predict` runs it.
    let model = BodyModel::from_parts(config, imported.net, Some(imported.grid)).unwrap();
    let pred = &model.predict_images(&[img])[0];
    let joints: Array3<f64> = npy("body_joints.npy");
    let uvd: Array3<f64> = npy("body_uvd.npy");
    let hm: Array2<f64> = npy("body_hm.npy");
    let mut worst_mm = 0.0f64;
    for j in 0..15 {
        for c in 0..3 {
            worst_mm = worst_mm.max((pred.joints[j][c] - joints[[0, j, c]]).abs() * 1000.0);
        }
        for c in 0..2 {
            let d = (f64::from(pred.uv[j][c]) - uvd[[0, j, c]]).abs();
            assert!(d < 1e-3, "joint {j} pixel {c}: {d} px");
        }
        let d = (f64::from(pred.hm[j]) - hm[[0, j]]).abs();
        assert!(d < 1e-4, "joint {j} HM: {} vs {}", pred.hm[j], hm[[0, j]]);
    }
    assert!(worst_mm < 1e-3, "joints differ by {worst_mm} mm");
    eprintln!("official parity: logits {worst:.2e}, joints {worst_mm:.2e} mm");
}

/// The import at the official sizes (115 M parameters) with random weights that the fixtures do
/// not use, against the float64 outputs of the PyTorch transcription: written by
/// `scripts/official-full-size.py --out DIR` where torch is installed; skipped unless
/// `EGOMOCAP_OFFICIAL_FULL=DIR` names that folder (a 460 MB checkpoint is not committed).
#[test]
fn full_size_random_weights_import_within_1_mm() {
    let Some(dir) = std::env::var_os("EGOMOCAP_OFFICIAL_FULL").map(PathBuf::from) else {
        eprintln!("skipped: EGOMOCAP_OFFICIAL_FULL is not set (scripts/official-full-size.py)");
        return;
    };
    let read =
        |name: &str| -> ndarray::ArrayD<f64> { egomocap_npy::read_npy(&dir.join(name)).unwrap() };
    let imported = body::import(&dir.join("fisheyevit.pth"), None, &Device::flex()).unwrap();
    let c = &imported.config;
    assert_eq!((c.width, c.depth, c.heads, c.mlp), (768, 12, 12, 3072));
    assert!(imported.report.unknown.is_empty());
    let rgb: Array3<u8> = egomocap_npy::read_npy(&dir.join("input_rgb.npy")).unwrap();
    let img = image::RgbImage::from_raw(256, 256, rgb.iter().copied().collect()).unwrap();
    let model = BodyModel::from_parts(imported.config, imported.net, Some(imported.grid)).unwrap();
    let pred = &model.predict_images(&[img])[0];
    let (joints, hm) = (read("joints.npy"), read("hm.npy"));
    let mut worst_mm = 0.0f64;
    let mut worst_hm = 0.0f64;
    for j in 0..15 {
        for k in 0..3 {
            worst_mm = worst_mm.max((pred.joints[j][k] - joints[[0, j, k]]).abs() * 1000.0);
        }
        worst_hm = worst_hm.max((f64::from(pred.hm[j]) - hm[[0, j]]).abs());
    }
    eprintln!("full size: joints within {worst_mm:.2e} mm, HM within {worst_hm:.2e}");
    assert!(worst_mm < 1.0, "joints differ by {worst_mm} mm");
}

/// The model folder `egomocap import official` writes (safetensors, config.json naming the grid
/// file, the grid as .npy), read back through `BodyModel::load` as `predict body --weights`
/// reads it: the same joints, so the BatchNorm statistics and the grid survive the round trip.
#[test]
fn an_imported_network_written_as_a_model_folder_loads_and_predicts_the_same() {
    let imported = body::import(&fixture("fisheyevit.pth"), None, &Device::flex()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    egomocap_nets::train::save_weights(&imported.net, &dir.path().join("model.safetensors"))
        .unwrap();
    let grid = ndarray::Array4::from_shape_vec(imported.grid_shape, imported.grid.clone()).unwrap();
    ndarray_npy::write_npy(dir.path().join(body::GRID_FILE), &grid).unwrap();
    std::fs::write(
        dir.path().join("config.json"),
        serde_json::to_string_pretty(&imported.config).unwrap(),
    )
    .unwrap();
    let model = BodyModel::load(dir.path(), None).unwrap();
    let pred = &model.predict_images(&[input_image()])[0];
    let joints: Array3<f64> = npy("body_joints.npy");
    for j in 0..15 {
        for c in 0..3 {
            let d = (pred.joints[j][c] - joints[[0, j, c]]).abs() * 1000.0;
            assert!(d < 1e-3, "joint {j}: {d} mm");
        }
    }
    // Without its grid file the folder is refused, naming the file.
    std::fs::remove_file(dir.path().join(body::GRID_FILE)).unwrap();
    let e = BodyModel::load(dir.path(), None).err().unwrap().to_string();
    assert!(e.contains(body::GRID_FILE), "{e}");
}
