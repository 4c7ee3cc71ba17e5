//! Refinement speed of the motion-prior presets on this CPU (Flex backend): one 196-frame
//! sequence with the full sampler (100 denoiser passes per window, the original's setting) and
//! the fast one (20 strided passes). Weights are random: the time does not depend on them.
//! `cargo bench -p egomocap-nets --bench refine`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use egomocap_nets::prior::features::WHOLE;
use egomocap_nets::prior::refine::{refine, window_starts};
use egomocap_nets::prior::{Observation, PriorConfig, PriorModel};
use egomocap_nets::prior::{RefineSettings, Sampler};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("refine_196_frames");
    group.sample_size(10);
    let frames = 196;
    let mut pose = [[0f32; 3]; WHOLE];
    for (j, p) in pose.iter_mut().enumerate() {
        *p = [0.01 * j as f32, 0.3, 0.6];
    }
    let ob = Observation {
        poses: vec![pose; frames],
        uncertainty: vec![[0.3; WHOLE]; frames],
        hands_missing: false,
    };
    for name in ["small", "paper"] {
        let config = PriorConfig::preset(name).expect("built-in preset");
        let windows = window_starts(frames, config.window).len();
        let flops = config.flops();
        let model = PriorModel::untrained(config, 1.0);
        eprintln!(
            "{name}: {} parameters, {:.2} GFLOP per denoiser pass, {windows} windows per 196 frames",
            model.parameters(),
            flops / 1e9
        );
        for (label, sampler) in [
            ("full-100", Sampler::Ancestral),
            ("fast-20", Sampler::Strided { passes: 20 }),
        ] {
            let s = RefineSettings {
                sampler,
                ..RefineSettings::default()
            };
            group.bench_with_input(BenchmarkId::new(name, label), &s, |b, s| {
                b.iter(|| refine(&model, &ob, s))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
