//! Rendering one typical 256×256 training frame (CMU 131_01 walking, a random subject, room
//! and rig): the ray caster alone at 1 and 2×2 rays per pixel, and the whole frame with its
//! labels' visibility tests. `cargo bench -p egomocap-synth`.

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use egomocap_geometry::{ImageTransform, OcamCalib, Resampled};
use egomocap_skeleton::mocap::body15::extract;
use egomocap_skeleton::mocap::bvh::{Bvh, BvhUnits};
use egomocap_synth::appearance::Appearance;
use egomocap_synth::frame::{frame_scene, render_frame, visibility};
use egomocap_synth::motion::{ego_sequence, floor_area, SequenceSetup};
use egomocap_synth::render::raycast::RayTable;
use egomocap_synth::render::room::Room;
use rand::SeedableRng;

fn bench(c: &mut Criterion) {
    let bvh =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mocap/cmu/131_01.bvh");
    let motion = Bvh::from_path(&bvh)
        .unwrap_or_else(|e| panic!("this benchmark needs {bvh:?}: {e}"))
        .to_motion(BvhUnits::Auto, "131_01");
    let track = extract(&motion).expect("a CMU skeleton");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let setup = SequenceSetup::sample(&mut rng, track.body.len(), track.fps, &[]);
    let look = Appearance::sample(&mut rng);
    let seq = ego_sequence(&track, &setup);
    let room = Room::sample(&mut rng, floor_area(&seq));
    let full = OcamCalib::builtin_01_12();
    let cam = Resampled::new(
        full.clone(),
        ImageTransform::crop((128, 0), (1024, 1024)).then_resize((256, 256)),
    )
    .expect("valid transform");
    let scene = frame_scene(&seq[400], &setup.subject, &look, &room);
    for k in [1, 2] {
        let rays = RayTable::new(&cam, k);
        c.bench_function(&format!("render 256x256 {k}x{k} rays"), |b| {
            b.iter(|| render_frame(&scene, &rays))
        });
    }
    let rays = RayTable::new(&cam, 2);
    c.bench_function("frame 256x256 2x2: scene, render, visibility", |b| {
        b.iter(|| {
            let scene = frame_scene(&seq[400], &setup.subject, &look, &room);
            let img = render_frame(&scene, &rays);
            (img, visibility(&scene, &full, &seq[400], &setup.subject))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
