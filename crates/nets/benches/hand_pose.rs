//! Speed of the 3D hand-pose network on this CPU (Flex backend): one batch of undistorted hand
//! crops (both hands of 16 frames for `small` and `small-aligned`, of 1 frame for `paper`),
//! forward only, inference
//! mode. Weights are random: the time does not depend on them. Divide by the batch for crops
//! per second. `cargo bench -p egomocap-nets --bench hand_pose`.

use burn::tensor::{Device, Distribution, Tensor, TensorData};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use egomocap_nets::hands::pose_net::size;
use egomocap_nets::hands::{HandPoseConfig, HandPoseNet};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("hand_pose_forward");
    group.sample_size(10);
    let dev = Device::flex();
    for (name, batch) in [("small", 32), ("small-aligned", 32), ("paper", 2)] {
        let config = HandPoseConfig::preset(name).expect("built-in preset");
        let (params, macs) = size(&config);
        eprintln!(
            "{name}: {params} weights, {:.2} GMAC per crop, batch {batch}",
            macs / 1e9
        );
        let net = HandPoseNet::new(&config, &dev);
        let x = Tensor::<4>::random(
            [batch, 3, config.crop, config.crop],
            Distribution::Normal(0.0, 1.0),
            &dev,
        );
        // A typical crop's half-extent (the pixel-aligned head reads it; the metric one not).
        let h = Tensor::<1>::from_data(TensorData::new(vec![0.3f32; batch], [batch]), &dev);
        group.bench_with_input(BenchmarkId::new(name, batch), &x, |b, x| {
            b.iter(|| net.forward(x.clone(), h.clone()).joints.into_data())
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
