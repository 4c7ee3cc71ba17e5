//! The per-frame input path of FisheyeViT: preprocessing a 1280×1024 frame and gathering the
//! 16×16 undistorted patches from the 256² input, plus the one-off grid construction.
//!
//! `cargo bench -p egomocap-geometry`

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use egomocap_geometry::preprocess::Preprocess;
use egomocap_geometry::sampling::BilinearPlan;
use egomocap_geometry::{OcamCalib, PatchGridSpec};
use image::RgbImage;

fn bench(c: &mut Criterion) {
    let cam = OcamCalib::builtin_01_12();
    let spec = PatchGridSpec::default();
    c.bench_function("patch grid 16x16x16x16 (build once)", |b| {
        b.iter(|| spec.build(black_box(&cam)).unwrap())
    });

    let grid = spec.build(&cam).unwrap();
    let plan = BilinearPlan::new(&grid.input_indices(256), 256, 256);
    let input: Vec<f32> = (0..3 * 256 * 256)
        .map(|i| (i % 251) as f32 / 251.0)
        .collect();
    c.bench_function("gather 256 patches from a 3x256x256 input", |b| {
        b.iter(|| plan.sample_planar_grouped(black_box(&input), 256))
    });

    let pre = Preprocess::default();
    let frame = RgbImage::from_fn(1280, 1024, |x, y| {
        image::Rgb([(x % 256) as u8, (y % 256) as u8, ((x + y) % 256) as u8])
    });
    c.bench_function("preprocess a 1280x1024 frame", |b| {
        b.iter(|| pre.run(black_box(&frame)).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
