//! Rendering training data from a motion corpus on this CPU: one 30-frame sequence at 256²
//! (2×2 rays per pixel, camera effects; synth's defaults) drawn from a corpus built from the
//! CMU folder of ../shared/data, as `egomocap synth --corpus` does, with no procedural
//! actions so that every sequence plays a corpus clip. Sequential, one thread per sequence;
//! `synth` renders sequences in parallel on all cores. `cargo bench -p egomocap-synth --bench
//! corpus`.

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use egomocap_data::corpus::{build, BuildOptions, Split};
use egomocap_synth::dataset::{corpus_sources, generate_sequence, ray_table, SynthSettings};

const FRAMES: usize = 30;

fn bench(c: &mut Criterion) {
    let cmu = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mocap/cmu");
    assert!(
        cmu.exists(),
        "this benchmark needs {cmu:?} (../shared/data/DATA.md)"
    );
    let options = BuildOptions {
        from: vec![cmu],
        ..Default::default()
    };
    let corpus = build(&options, &|_, _| {}).expect("the CMU folder builds");
    // The CMU folder has few subjects: draw from whichever split holds clips.
    let sources = Split::ALL
        .iter()
        .find_map(|&s| corpus_sources(&corpus, s).ok())
        .expect("a split with clips");
    let settings = SynthSettings {
        procedural: 0.0,
        motions: vec!["corpus".into()],
        ..SynthSettings::procedural_only(1_000, FRAMES, 7, 2, true)
    };
    let rays = ray_table(&settings).expect("valid settings");
    let mut group = c.benchmark_group("synth_from_corpus");
    group.sample_size(10);
    group.throughput(Throughput::Elements(FRAMES as u64));
    let mut index = 0;
    group.bench_function("sequence_30_frames_256x256_2x2", |b| {
        b.iter(|| {
            // A new sequence each time: another clip, subject and room.
            index += 1;
            generate_sequence(&settings, &sources, &[], &rays, index)
                .0
                .len()
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
