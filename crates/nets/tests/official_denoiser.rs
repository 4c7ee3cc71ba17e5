//! Parity of the imported official denoiser and one refinement step with the PyTorch
//! transcription (`tests/fixtures/official/`, `scripts/official-fixtures.py`: random weights at
//! reduced widths, 8 layers, expected values in float64).

use std::path::{Path, PathBuf};

use burn::tensor::{Device, Tensor, TensorData};
use egomocap_nets::official::denoiser;
use ndarray::{Array1, Array3, Array4};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/official")
        .join(name)
}

fn npy<A: ndarray_npy::ReadableElement, D: ndarray::Dimension>(name: &str) -> ndarray::Array<A, D> {
    egomocap_npy::read_npy(&fixture(name)).unwrap()
}

fn worst(got: &[f64], want: impl Iterator<Item = f64>) -> f64 {
    got.iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_imported_denoiser_takes_the_official_steps() {
    let device = Device::flex();
    let imported = denoiser::import(&fixture("diffusion_denoiser.pth"), None, &device).unwrap();
    let c = &imported.config;
    // The fixture's reduced sizes (manifest.json `reduced_config.denoiser`), full depth.
    assert_eq!(
        (
            c.width,
            c.layers,
            c.heads,
            c.ff,
            c.window,
            c.diffusion_steps
        ),
        (8, 8, 2, 16, 8, 1000)
    );
    assert!(
        imported.report.unknown.is_empty(),
        "{:?}",
        imported.report.unknown
    );

    let x_t: Array3<f32> = npy("denoiser_x_t.npy");
    let obs: Array3<f32> = npy("denoiser_obs.npy");
    let conf: Array3<f32> = npy("denoiser_conf.npy");
    let noise: Array4<f32> = npy("denoiser_noise.npy");
    let steps: Array1<i64> = npy("denoiser_steps.npy");
    let expected = |name: &str| -> Array4<f32> { npy(name) };
    let (x0s, weights, blended, means, nexts) = (
        expected("denoiser_x0.npy"),
        expected("denoiser_weight.npy"),
        expected("denoiser_x0_blended.npy"),
        expected("denoiser_mean.npy"),
        expected("denoiser_x_next.npy"),
    );
    let flat = |a: &Array3<f32>| a.iter().copied().collect::<Vec<f32>>();
    let (xt, ob, cf) = (flat(&x_t), flat(&obs), flat(&conf));
    let (l, f) = (x_t.shape()[1], x_t.shape()[2]);
    for (s, &t) in steps.iter().enumerate() {
        let t = t as usize;
        let x = Tensor::<3>::from_data(TensorData::new(xt.clone(), [1, l, f]), &device);
        let x0 = imported
            .net
            .forward(x, &[t])
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let row = |a: &Array4<f32>| {
            a.index_axis(ndarray::Axis(0), s)
                .iter()
                .map(|&v| f64::from(v))
                .collect::<Vec<_>>()
        };
        let x0_64: Vec<f64> = x0.iter().map(|&v| f64::from(v)).collect();
        let d_x0 = worst(&x0_64, row(&x0s).into_iter());
        assert!(d_x0 < 1e-4, "t = {t}: x̂₀ differs by {d_x0}");
        let n: Vec<f32> = noise
            .index_axis(ndarray::Axis(0), s)
            .iter()
            .copied()
            .collect();
        let step = imported.schedule.step(&x0, &xt, &ob, &cf, &n, t, 0.1);
        for (name, got, want) in [
            ("weight", &step.weight, &weights),
            ("blended x̂₀", &step.blended, &blended),
            ("mean", &step.mean, &means),
            ("next x", &step.next, &nexts),
        ] {
            let d = worst(got, row(want).into_iter());
            assert!(d < 1e-4, "t = {t}: {name} differs by {d}");
        }
        eprintln!("t = {t}: x̂₀ within {d_x0:.2e}");
    }
}
