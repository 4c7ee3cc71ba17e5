//! Refinement speed of the motion-prior presets on this CPU (Flex backend): one 196-frame
//! sequence with the full sampler (100 denoiser passes per window, the original's setting),
//! the fast one (20 strided passes) and egomocap's default (the mean of 4 fast samples).
//! Weights are random: the time does not depend on them.
//! `cargo bench -p egomocap-nets --bench refine [-- paper/fast]`.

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
        let fast = Sampler::Strided {
            passes: 20,
            eta: 1.0,
        };
        for (label, sampler, samples) in [
            ("full-100", Sampler::Ancestral, 1),
            ("fast-20", fast, 1),
            ("fast-20x4", fast, 4),
        ] {
            let s = RefineSettings {
                sampler,
                samples,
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
