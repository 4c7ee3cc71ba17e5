//! Speed of the whole hands stage on this CPU (Flex backend): the detector on the 256² inputs,
//! the two undistorted crops per frame cut from the input, the 3D hand-pose network on them,
//! the rotation into the camera frame — for a batch of frames, inference mode. Weights are
//! random: the time does not depend on them (the crops' boxes do a little; an untrained
//! detector's keypoints spread over the image, giving large boxes). Divide by the batch for
//! frames per second. `cargo bench -p egomocap-pipeline --bench hands_stage`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use egomocap_nets::hands::{HandDetectorConfig, HandPoseConfig};
use egomocap_pipeline::hands::{CropSource, HandStage};
use egomocap_skeleton::Joint;
use image::{Rgb, RgbImage};

fn stage(preset: &str) -> HandStage {
    HandStage::untrained(
        &HandDetectorConfig::preset(preset).expect("built-in preset"),
        &HandPoseConfig::preset(preset).expect("built-in preset"),
    )
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("hands_stage");
    group.sample_size(10);
    for (name, batch) in [("small", 16), ("paper", 2)] {
        let st = stage(name);
        let (params, macs) = egomocap_nets::hands::detector::size(&st.detector.config);
        let (pose_params, pose_macs) = egomocap_nets::hands::pose_net::size(&st.pose.config);
        eprintln!(
            "{name}: detector {params} weights, {:.2} GMAC per frame; hand pose {pose_params} weights, {:.2} GMAC per crop; batch {batch} frames",
            macs / 1e9,
            pose_macs / 1e9
        );
        // A textured input, so that the crops sample something.
        let inputs: Vec<RgbImage> = (0..batch)
            .map(|k| {
                RgbImage::from_fn(256, 256, |x, y| {
                    Rgb([(x * 7 + k) as u8, (y * 5) as u8, ((x ^ y) * 3) as u8])
                })
            })
            .collect();
        let wrists = vec![[Joint::new(-0.2, 0.3, 0.4), Joint::new(0.2, 0.3, 0.4)]; batch as usize];
        group.bench_with_input(BenchmarkId::new(name, batch), &inputs, |b, inputs| {
            b.iter(|| {
                st.run(inputs, CropSource::Input, &wrists)
                    .expect("valid inputs")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
