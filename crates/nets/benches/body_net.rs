//! Forward-pass speed of the body network presets on this CPU (Flex backend), batch 1 and 16,
//! with each preset's GFLOP per image so that the throughput in GFLOP/s can be read off:
//! `cargo bench -p egomocap-nets`. The patch gather is benchmarked in egomocap-geometry.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use egomocap_nets::model::{default_rays, BodyNet};
use egomocap_nets::BodyNetConfig;

use burn::tensor::{Device, Distribution, Tensor};

fn bench(c: &mut Criterion) {
    let device = Device::flex();
    let rays = default_rays();
    let mut group = c.benchmark_group("body_net_forward");
    group.sample_size(10);
    for name in ["small", "small-deep", "paper"] {
        let config = BodyNetConfig::preset(name).expect("built-in preset");
        let net = BodyNet::new(&config, &device);
        let t = config.input.patches().pow(2);
        let k = config.input.token_len(256);
        eprintln!("{name}: {:.2} GFLOP per image", config.gflops());
        for batch in [1usize, 16] {
            let x = Tensor::<3>::random([batch, t, k], Distribution::Normal(0.0, 1.0), &device);
            group.throughput(Throughput::Elements(batch as u64));
            group.bench_with_input(BenchmarkId::new(name, batch), &batch, |b, _| {
                b.iter(|| {
                    let out = net.forward(x.clone(), &rays);
                    out.joints.into_data()
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
