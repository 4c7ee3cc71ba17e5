//! Motion-corpus speed on this CPU: building a corpus from the CMU folder of ../shared/data
//! (five files: BVH, ASF/AMC; read, recognised, resampled, compared for copies, split) and
//! reading one back: `cargo bench -p egomocap-data`. The whole shared corpus's build time and
//! size are printed by `egomocap mocap corpus build` (docs/motion-corpus.md).

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use egomocap_data::corpus::{build, BuildOptions, Corpus};

fn cmu_folder() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mocap/cmu");
    assert!(
        p.exists(),
        "this benchmark needs {p:?} (../shared/data/DATA.md)"
    );
    p
}

fn bench(c: &mut Criterion) {
    let options = BuildOptions {
        from: vec![cmu_folder()],
        ..Default::default()
    };
    let corpus = build(&options, &|_, _| {}).expect("the CMU folder builds");
    let frames: usize = corpus.manifest.clips.iter().map(|c| c.frames).sum();
    let dir = tempfile::tempdir().expect("a temporary folder");
    corpus.write(dir.path()).expect("written");
    let mut group = c.benchmark_group("motion_corpus");
    group.sample_size(10);
    group.throughput(Throughput::Elements(frames as u64));
    group.bench_function("build_cmu_folder", |b| {
        b.iter(|| {
            build(&options, &|_, _| {})
                .expect("builds")
                .manifest
                .clips
                .len()
        })
    });
    group.bench_function("read", |b| {
        b.iter(|| Corpus::read(dir.path()).expect("reads").tracks.len())
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
