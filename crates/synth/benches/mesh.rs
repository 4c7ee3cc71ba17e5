//! One whole 256×256 2×2 training frame with the mesh body beside the same frame with the
//! capsule body (CMU 131_01 walking, frame 400, the same room and mount): for the mesh, the
//! rig solved from the frame, the skin skinned, rasterised and composited over the ray-cast
//! room, and the labels' visibility; for the capsules, the scene built, ray cast, and the
//! visibility. `cargo bench -p egomocap-synth --bench mesh` (needs ../shared/data/mocap and
//! ../shared/data/bodymodel).

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use egomocap_geometry::{FisheyeCamera, ImageTransform, OcamCalib, Resampled};
use egomocap_skeleton::mocap::body15::extract;
use egomocap_skeleton::mocap::bvh::{Bvh, BvhUnits};
use egomocap_synth::appearance::Appearance;
use egomocap_synth::frame::{frame_scene, render_frame, room_scene, visibility, visibility_mesh};
use egomocap_synth::mesh::{render_mesh, MeshModel};
use egomocap_synth::motion::{ego_sequence, floor_area, SequenceSetup};
use egomocap_synth::render::raycast::RayTable;
use egomocap_synth::render::room::Room;
use rand::SeedableRng;

fn bench(c: &mut Criterion) {
    let shared = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    let bvh = shared.join("mocap/cmu/131_01.bvh");
    let motion = Bvh::from_path(&bvh)
        .unwrap_or_else(|e| panic!("this benchmark needs {bvh:?}: {e}"))
        .to_motion(BvhUnits::Auto, "131_01");
    let track = extract(&motion).expect("a CMU skeleton");
    let model = MeshModel::load(&shared.join("bodymodel")).unwrap_or_else(|e| panic!("{e}"));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut setup = SequenceSetup::sample(&mut rng, track.body.len(), track.fps, &[]);
    let look = Appearance::sample(&mut rng);
    let capsule_seq = ego_sequence(&track, &setup);
    let room = Room::sample(&mut rng, floor_area(&capsule_seq));
    let mut mesh_rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let capsule_subject = setup.subject.clone();
    let body = model.sample_body(&mut mesh_rng).expect("a person");
    setup.subject = body.subject.clone();
    let mut mesh_seq = ego_sequence(&track, &setup);
    let dress = model.dress(&body, &look, &mut mesh_rng);
    let full = OcamCalib::builtin_01_12();
    let cam = Resampled::new(
        full.clone(),
        ImageTransform::crop((128, 0), (1024, 1024)).then_resize((256, 256)),
    )
    .expect("valid transform");
    let project = |p: &egomocap_skeleton::Joint| {
        cam.sees_direction(*p)
            .then(|| cam.project(*p).ok().map(|px| [px.x, px.y]))
            .flatten()
    };
    let rays = RayTable::new(&cam, 2);
    let f = 400;
    let mut group = c.benchmark_group("frame_256x256_2x2");
    group.throughput(Throughput::Elements(1));
    group.bench_function("capsules: scene, render, visibility", |b| {
        b.iter(|| {
            let frame = &capsule_seq[f];
            let scene = frame_scene(frame, &capsule_subject, &look, &room);
            let img = render_frame(&scene, &rays);
            (img, visibility(&scene, &full, frame, &capsule_subject))
        })
    });
    group.bench_function(
        "mesh: solve, skin, raster, room, composite, visibility",
        |b| {
            b.iter(|| {
                let skeletons = model.perform(&body, &setup, &mut mesh_seq[f..f + 1]);
                let frame = &mesh_seq[f];
                let scene = room_scene(frame, &body.subject, &look, &room);
                let skin = model.skin(&body, &skeletons[0]);
                let (img, raster) =
                    render_mesh(&model, &skin, &dress, frame, &scene, &rays, project);
                let vis = visibility_mesh(&scene, &full, frame, &body.subject, &raster, project);
                (img, vis)
            })
        },
    );
    group.finish();
    // The mesh frame's parts.
    let mut parts = c.benchmark_group("mesh_frame_parts");
    let skeletons = model.perform(&body, &setup, &mut mesh_seq[f..f + 1]);
    let frame = mesh_seq[f].clone();
    let scene = room_scene(&frame, &body.subject, &look, &room);
    let skin = model.skin(&body, &skeletons[0]);
    parts.bench_function("solve (rig pose, labels, camera)", |b| {
        b.iter(|| model.solve(&body, &frame.world, &frame.world_hands))
    });
    parts.bench_function("skin", |b| b.iter(|| model.skin(&body, &skeletons[0])));
    parts.bench_function("room ray cast, all of it", |b| {
        b.iter(|| egomocap_synth::render::raycast::render(&scene, &rays))
    });
    parts.bench_function("raster", |b| {
        b.iter(|| {
            egomocap_synth::mesh::raster_mesh(&model, &skin, &dress, &frame, &scene, &rays, project)
        })
    });
    parts.bench_function("raster + room + composite", |b| {
        b.iter(|| render_mesh(&model, &skin, &dress, &frame, &scene, &rays, project))
    });
    parts.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
