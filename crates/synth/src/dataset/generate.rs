//! One sequence made: its motion with the options applied, the room, the renders and the labels.

use egomocap_geometry::preprocess::Preprocess;
use egomocap_geometry::{FisheyeCamera, Resampled};
use egomocap_skeleton::Joint;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::labels::fill_points;
use super::{
    sample_motion, BodyKind, CropLabels, DatasetError, MotionSource, RenderSize, SampledMotion,
    SequenceLabels, SynthSettings,
};
use crate::appearance::Appearance;
use crate::effects::{CameraEffects, LensEffects};
use crate::finger_jitter::FingerJitter;
use crate::frame::{frame_scene, render_frame, room_scene, visibility, visibility_mesh};
use crate::hand::{HandClip, HandPose};
use crate::hand_crops::{render_crop, render_crop_by};
use crate::limb_jitter::LimbJitter;
use crate::mesh::render_mesh;
use crate::motion::{ego_sequence, floor_area, EgoFrame, FingerMotion};
use crate::procedural::{self, PropNeed};
use crate::random_grips::random_grip_motion;
use crate::render::raycast::RayTable;
use crate::render::room::Fixture;
use crate::render::room::Room;
use crate::rig::HeadLook;
use crate::Subject;

/// The pictures of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameImages {
    pub rgb: image::RgbImage,
    /// Distance to the optical centre, millimetres; 0 = nothing.
    pub depth_mm: Option<image::ImageBuffer<image::Luma<u16>, Vec<u16>>>,
    /// Part label per pixel.
    pub parts: Option<image::GrayImage>,
    /// The left and right hand crops (black where a hand has no box).
    pub hands: Option<[image::RgbImage; 2]>,
}

/// Gives each procedural hand (left, right), with probability `share` drawn from `rng` (its
/// own stream, untouched when `share` is 0), the poses `change` makes of its own; recorded
/// hands are left as they are. Which hands changed.
fn change_procedural_hands(
    hands: &mut [FingerMotion; 2],
    mut rng: ChaCha8Rng,
    share: f64,
    mut change: impl FnMut(&mut ChaCha8Rng, &[HandPose]) -> Vec<HandPose>,
) -> [bool; 2] {
    let mut changed = [false; 2];
    if share <= 0.0 {
        return changed;
    }
    for (hand, c) in hands.iter_mut().zip(&mut changed) {
        if let FingerMotion::Procedural(poses) = hand {
            if rng.gen_bool(share.clamp(0.0, 1.0)) {
                *poses = change(&mut rng, poses);
                *c = true;
            }
        }
    }
    changed
}

/// The per-sequence random generator: depends on the seed and the sequence index only.
/// Mixed into the seed for the lens's stream ([`SynthSettings::lens`]).
const LENS_STREAM: u64 = 0x1e45_0000_0000_0000;

fn sequence_rng(seed: u64, index: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64 + 1);
    rng
}

/// The camera of a dataset's renders as a projection into their pixels (the camera
/// [`ray_table`] inverts).
enum RenderCamera {
    Crop(Resampled<egomocap_geometry::OcamCalib>),
    Full(egomocap_geometry::OcamCalib),
}

impl RenderCamera {
    /// Errors where [`ray_table`] does; call it after that.
    fn new(settings: &SynthSettings) -> Self {
        let cam = settings.render_camera();
        match settings.size {
            RenderSize::Crop256 => RenderCamera::Crop(
                Resampled::new(cam, Preprocess::default().input_transform())
                    .expect("ray_table checked the transform"),
            ),
            RenderSize::Full => RenderCamera::Full(cam),
        }
    }

    /// Continuous pixel coordinates of a camera-frame point, `None` outside the field of view.
    fn project(&self, p: &Joint) -> Option<[f64; 2]> {
        fn through<C: FisheyeCamera>(c: &C, p: &Joint) -> Option<[f64; 2]> {
            if !c.sees_direction(*p) {
                return None;
            }
            c.project(*p).ok().map(|px| [px.x, px.y])
        }
        match self {
            RenderCamera::Crop(c) => through(c, p),
            RenderCamera::Full(c) => through(c, p),
        }
    }
}

/// The camera rays of a dataset's renders (build once, share between sequences), through
/// [`SynthSettings::render_camera`]. Errors where [`SynthSettings::check`] does.
pub fn ray_table(settings: &SynthSettings) -> Result<RayTable, DatasetError> {
    settings.check().map_err(DatasetError::Settings)?;
    if settings.body == BodyKind::Mesh {
        crate::mesh::shared_model().map_err(DatasetError::Settings)?;
    }
    let cam = settings.render_camera();
    Ok(match settings.size {
        RenderSize::Crop256 => RayTable::new(
            &Resampled::new(cam, Preprocess::default().input_transform())
                .map_err(|e| DatasetError::Settings(e.to_string()))?,
            settings.samples,
        ),
        RenderSize::Full => RayTable::new(&cam, settings.samples),
    })
}

/// Seat top below a sitter's pelvis joint, as a share of the leg length (the procedural sitter
/// is built with the pelvis 0.10 m above the seat on a 0.90 m leg).
const SEAT_BELOW_PELVIS: f64 = 0.10 / 0.90;

/// The fixtures a procedural motion needs, from its retargeted frames: a seat under the pelvis
/// where it is lowest, a desk whose top is 6 cm under the lower wrist at the given frame, its front
/// edge 10 cm behind the wrists.
fn place_fixtures(needs: &[PropNeed], seq: &[EgoFrame], subject: &Subject) -> Vec<Fixture> {
    let facing = |f: &EgoFrame| {
        let right = f.world.body[7] - f.world.body[11];
        let fwd = Joint::y().cross(&right);
        Joint::new(fwd.x, 0.0, fwd.z)
            .try_normalize(1e-9)
            .unwrap_or(Joint::z())
    };
    needs
        .iter()
        .filter_map(|need| match *need {
            PropNeed::Seat => {
                let f = seq
                    .iter()
                    .min_by(|a, b| a.world.pelvis.y.total_cmp(&b.world.pelvis.y))?;
                let p = f.world.pelvis;
                let dir = facing(f);
                Some(Fixture::Seat {
                    top: Joint::new(p.x, p.y - SEAT_BELOW_PELVIS * subject.leg(), p.z) - dir * 0.04,
                    facing: dir,
                })
            }
            PropNeed::Desk { frame } => {
                let f = seq.get(frame.min(seq.len().saturating_sub(1)))?;
                let (l, r) = (f.world.body[6], f.world.body[3]);
                let dir = facing(f);
                let mid = (l + r) / 2.0 - dir * 0.1;
                Some(Fixture::Desk {
                    edge: Joint::new(mid.x, l.y.min(r.y) - 0.06, mid.z),
                    facing: dir,
                })
            }
        })
        .collect()
}

/// Sequence `index` of a dataset: its frames' pictures, its labels and its `info.json`.
/// `rays` is [`ray_table`] of the same settings (which, for the mesh body, has loaded the body
/// model).
pub fn generate_sequence(
    settings: &SynthSettings,
    sources: &[MotionSource],
    hand_clips: &[HandClip],
    rays: &RayTable,
    index: usize,
) -> (Vec<FrameImages>, SequenceLabels, serde_json::Value) {
    let mut rng = sequence_rng(settings.seed, index);
    let SampledMotion {
        mut track,
        needs,
        name: motion_name,
        start,
        speed,
        mirrored,
        mut setup,
        frames: mut seq,
    } = sample_motion(
        &mut rng,
        sources,
        hand_clips,
        index,
        settings.frames,
        settings.fps,
        settings.motion_mix(),
    );
    // Both draw from streams of their own: the subject, room and everything else stay as
    // without them.
    let mut changed = false;
    let mut jittered = false;
    if settings.limb_jitter > 0.0 && !motion_name.starts_with("procedural:") {
        let mut limb_rng = sequence_rng(settings.seed ^ 0x0001_1b00_0000_0000, index);
        if limb_rng.gen_bool(settings.limb_jitter.clamp(0.0, 1.0)) {
            track = LimbJitter::sample(&mut limb_rng).apply(&track);
            (changed, jittered) = (true, true);
        }
    }
    if settings.head_look > 0.0 {
        let mut look_rng = sequence_rng(settings.seed ^ 0x1001_c000_0000_0000, index);
        // A face action's head is where the action put it: looking around would swing the
        // camera into the hand held at the face.
        let face = motion_name == format!("procedural:{}", procedural::Action::Face.name());
        if look_rng.gen_bool(settings.head_look.clamp(0.0, 1.0)) && !face {
            setup.look = Some(HeadLook::sample(&mut look_rng, seq.len(), settings.fps));
            changed = true;
        }
    }
    let fps = settings.fps;
    let random_gripped = change_procedural_hands(
        &mut setup.hands,
        sequence_rng(settings.seed ^ 0x009a_1b00_0000_0000, index),
        settings.random_grips,
        |rng, poses| random_grip_motion(rng, poses.len(), fps),
    );
    let finger_jittered = change_procedural_hands(
        &mut setup.hands,
        sequence_rng(settings.seed ^ 0x00f1_9e00_0000_0000, index),
        settings.finger_jitter,
        |rng, poses| FingerJitter::sample(rng).apply(poses, fps),
    );
    changed |= random_gripped.iter().chain(&finger_jittered).any(|&c| c);
    // The mesh person (shape, then clothes) draws from a stream of its own too; its subject
    // carries the person's own bone lengths into the retarget.
    let mesh = match settings.body {
        BodyKind::Mesh => {
            Some(crate::mesh::shared_model().expect("ray_table loads the body model"))
        }
        BodyKind::Capsules => None,
    };
    let mut mesh_rng = sequence_rng(settings.seed ^ 0x00b0_d7e5_0000_0000, index);
    let person = mesh.map(|m| {
        let body = m
            .sample_body(&mut mesh_rng)
            .expect("the subject sampler draws shapes the model supports");
        setup.subject = body.subject.clone();
        (m, body)
    });
    changed |= person.is_some();
    if changed {
        seq = ego_sequence(&track, &setup);
    }
    // The mesh person's labels are its rig's points, the camera hangs from its head.
    let skeletons = match &person {
        Some((m, body)) => m.perform(body, &setup, &mut seq),
        None => Vec::new(),
    };
    let frames = seq.len();
    let look = Appearance::sample(&mut rng);
    let dress = person
        .as_ref()
        .map(|(m, body)| m.dress(body, &look, &mut mesh_rng));
    let fixtures = place_fixtures(&needs, &seq, &setup.subject);
    let room = Room::sample_with(&mut rng, floor_area(&seq), &fixtures);
    let effects = if settings.effects {
        CameraEffects::sample(&mut rng)
    } else {
        CameraEffects::none()
    };
    let noise_seed: u64 = rng.gen();
    // The lens draws from its own stream, so a dataset without it is unchanged.
    let lens = settings
        .lens
        .then(|| LensEffects::sample(&mut sequence_rng(settings.seed ^ LENS_STREAM, index)));
    let field = rays.widest_angle();
    let ring: Option<Vec<f32>> = lens.map(|l| {
        (0..rays.width * rays.height)
            .map(|p| rays.centre_ray(p).map_or(0.0, |r| l.ring_gain(&r, field)))
            .collect()
    });
    let cam = settings.render_camera();
    let render_cam = RenderCamera::new(settings);
    let mut labels = SequenceLabels::new(frames);
    if settings.hand_crops.is_some() {
        labels.crops = Some(CropLabels::new(frames));
    }
    // Box jitter draws from its own stream, so crops leave the rest of the dataset unchanged.
    let mut crop_rng = sequence_rng(settings.seed ^ 0x00c0_ffee_0000_0000, index);
    let mut images = Vec::with_capacity(frames);
    let project = |p: &Joint| render_cam.project(p);
    for (f, frame) in seq.iter().enumerate() {
        let skin = person.as_ref().map(|(m, body)| m.skin(body, &skeletons[f]));
        let (scene, mut r, mesh_image) = match (&person, &dress, &skin) {
            (Some((m, _)), Some(dress), Some(skin)) => {
                let scene = room_scene(frame, &setup.subject, &look, &room);
                let (r, img) = render_mesh(m, skin, dress, frame, &scene, rays, project);
                (scene, r, Some(img))
            }
            _ => {
                let scene = frame_scene(frame, &setup.subject, &look, &room);
                let r = render_frame(&scene, rays);
                (scene, r, None)
            }
        };
        let mut noise = ChaCha8Rng::seed_from_u64(noise_seed);
        noise.set_stream(f as u64);
        // The lens's ring darkens the light before the sensor adds its noise.
        if let Some(gain) = &ring {
            LensEffects::darken(&mut r.rgb, |p| gain[p]);
        }
        effects.apply(&mut r.rgb, r.width, |p| rays.inside(p), &mut noise);
        let (w, h) = (r.width as u32, r.height as u32);
        let depth_mm = settings.depth.then(|| {
            let mm = r
                .depth
                .iter()
                .map(|d| (f64::from(*d) * 1000.0).round().clamp(0.0, 65535.0) as u16)
                .collect();
            image::ImageBuffer::from_raw(w, h, mm).expect("sized by the ray table")
        });
        let parts = settings.segmentation.then(|| {
            image::GrayImage::from_raw(w, h, r.part.clone()).expect("sized by the ray table")
        });
        let hands = settings.hand_crops.map(|hc| {
            let mut out: [image::RgbImage; 2] =
                std::array::from_fn(|_| image::RgbImage::new(hc.size as u32, hc.size as u32));
            for (side, hand) in [&frame.left_hand, &frame.right_hand]
                .into_iter()
                .enumerate()
            {
                let kp: Vec<egomocap_geometry::Pixel> =
                    hand.iter().filter_map(|p| cam.project(*p).ok()).collect();
                let crop = match (&person, &dress, &skin) {
                    (Some((m, _)), Some(dress), Some(skin)) => render_crop_by(
                        &cam,
                        &kp,
                        &hc,
                        settings.samples,
                        &mut crop_rng,
                        |table, project| {
                            render_mesh(m, skin, dress, frame, &scene, table, project).0
                        },
                    ),
                    _ => render_crop(&scene, &cam, &kp, &hc, settings.samples, &mut crop_rng),
                };
                let Some((mut crop, table)) = crop else {
                    continue;
                };
                let mut noise = ChaCha8Rng::seed_from_u64(noise_seed);
                noise.set_stream((frames * (1 + side) + f) as u64);
                let width = crop.rgb.width() as usize;
                // A crop's rays are camera-frame rays, so the ring falls where the fisheye's does.
                if let Some(l) = lens {
                    LensEffects::darken(&mut crop.rgb, |p| {
                        table.centre_ray(p).map_or(0.0, |r| l.ring_gain(&r, field))
                    });
                }
                effects.apply(&mut crop.rgb, width, |p| table.inside(p), &mut noise);
                if let Some(c) = labels.crops.as_mut() {
                    c.set(f, side, &crop, hand);
                }
                out[side] = crop.rgb;
            }
            out
        });
        images.push(FrameImages {
            rgb: image::RgbImage::from_raw(w, h, r.rgb).expect("sized by the ray table"),
            depth_mm,
            parts,
            hands,
        });
        let (vb, vl, vr) = match &mesh_image {
            Some(img) => visibility_mesh(&scene, &cam, frame, &setup.subject, img, project),
            None => visibility(&scene, &cam, frame, &setup.subject),
        };
        fill_points(
            &mut labels.body,
            &mut labels.body_uv,
            &mut labels.body_visible,
            f,
            &frame.body,
            &vb,
            &cam,
        );
        fill_points(
            &mut labels.left_hand,
            &mut labels.left_hand_uv,
            &mut labels.left_hand_visible,
            f,
            &frame.left_hand,
            &vl,
            &cam,
        );
        fill_points(
            &mut labels.right_hand,
            &mut labels.right_hand_uv,
            &mut labels.right_hand_visible,
            f,
            &frame.right_hand,
            &vr,
            &cam,
        );
        let m = frame.cam_to_world.to_homogeneous();
        for r in 0..4 {
            for c in 0..4 {
                labels.cam_to_world[[f, r, c]] = m[(r, c)] as f32;
            }
        }
    }
    let mut info = serde_json::json!({
        "sequence": index,
        "motion": motion_name,
        "room": format!("{:?}", room.style).to_lowercase(),
        "fixtures": fixtures.len(),
        "effects": effects,
        "start_frame": start,
        "speed": speed,
        "mirrored": mirrored,
        "hands": setup.hands.iter().map(|h| match h {
            crate::motion::FingerMotion::Procedural(_) => "procedural".to_string(),
            crate::motion::FingerMotion::Recorded { clip, .. } => clip.source.clone(),
        }).collect::<Vec<_>>(),
        "subject_height_m": setup.subject.height,
        "subject_girth": setup.subject.girth,
        "mount": { "forward_m": setup.mount.forward, "up_m": setup.mount.up, "pitch_deg": setup.mount.pitch_deg, "yaw_deg": setup.mount.yaw_deg, "roll_deg": setup.mount.roll_deg },
    });
    if let Some(l) = lens {
        // write_sequence encodes the frames at the quality recorded here.
        info["lens"] = serde_json::json!(l);
    }
    if let (Some((_, body)), Some(dress)) = (&person, &dress) {
        let sh = &body.shape;
        info["body"] = serde_json::json!({
            "kind": "mesh",
            "height_m": body.height,
            "shape": {
                "gender": sh.gender, "age": sh.age, "muscle": sh.muscle, "weight": sh.weight,
                "height": sh.height, "proportions": sh.proportions, "cupsize": sh.cupsize,
                "firmness": sh.firmness, "races": sh.races,
            },
            "sleeve_end": dress.sleeve_end,
            "leg_end": dress.leg_end,
        });
    }
    if jittered {
        info["limb_jitter"] = serde_json::json!(true);
    }
    if random_gripped.iter().any(|&r| r) {
        info["random_grips"] = serde_json::json!(random_gripped);
    }
    if finger_jittered.iter().any(|&j| j) {
        info["finger_jitter"] = serde_json::json!(finger_jittered);
    }
    if let Some(look) = &setup.look {
        let (pitch, yaw) = look.mean_deg();
        info["head_look"] = serde_json::json!({ "mean_pitch_deg": pitch, "mean_yaw_deg": yaw });
    }
    (images, labels, info)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::test_settings::{mocap_only, settings, sources};
    use crate::hand_crops::HandCropSettings;
    use ndarray::Array3;

    use crate::dataset::{nearest_hand_joint, sequence_name, write_sequence, LeapWrist};
    /// Sequence `i` made with `plain` and with `variant` (`plain` with one option on): both
    /// label sets and the value `variant`'s `info.json` gives `key`, the rest of its info
    /// equal to `plain`'s. `plain`'s meta.json has no `key`, so datasets made before the
    /// option stay byte-identical.
    fn with_option(
        plain: &SynthSettings,
        variant: &SynthSettings,
        key: &str,
        i: usize,
    ) -> (SequenceLabels, SequenceLabels, Option<serde_json::Value>) {
        assert!(!serde_json::to_string(plain).unwrap().contains(key));
        let rays = ray_table(plain).unwrap();
        let src = sources();
        let (_, la, ia) = generate_sequence(plain, &src, &[], &rays, i);
        let (_, lb, mut ib) = generate_sequence(variant, &src, &[], &rays, i);
        let mark = ib.as_object_mut().unwrap().remove(key);
        assert_eq!(ia, ib, "sequence {i}: {key} may change only the poses");
        (la, lb, mark)
    }

    #[test]
    fn the_lens_darkens_only_the_image_circles_edge_and_sets_the_jpeg_quality() {
        let plain = mocap_only();
        let lensed = SynthSettings {
            lens: true,
            ..plain.clone()
        };
        let rays = ray_table(&plain).unwrap();
        let field = rays.widest_angle();
        let src = sources();
        for i in 0..2 {
            let (la, lb, mark) = with_option(&plain, &lensed, "lens", i);
            assert_eq!(la, lb, "sequence {i}: the lens changes no label");
            let lens: LensEffects = serde_json::from_value(mark.expect("info.lens")).unwrap();
            assert!((60..=95).contains(&lens.jpeg_quality));
            let (a, _, _) = generate_sequence(&plain, &src, &[], &rays, i);
            let (b, _, _) = generate_sequence(&lensed, &src, &[], &rays, i);
            let (mut ring, mut darker) = (0usize, 0usize);
            for (fa, fb) in a.iter().zip(&b) {
                for p in 0..rays.width * rays.height {
                    let (pa, pb) = (
                        &fa.rgb.as_raw()[3 * p..3 * p + 3],
                        &fb.rgb.as_raw()[3 * p..3 * p + 3],
                    );
                    let Some(r) = rays.centre_ray(p) else {
                        assert_eq!(pa, pb);
                        continue;
                    };
                    // The share of the field, computed apart from ring_gain.
                    let share = r.z.acos() / field;
                    if share <= f64::from(lens.ring_start) {
                        assert_eq!(pa, pb, "sequence {i} pixel {p} inside the ring's start");
                    } else {
                        ring += 1;
                        assert!(
                            pa.iter().zip(pb).all(|(x, y)| y <= x),
                            "pixel {p} brightened"
                        );
                        darker += usize::from(pa != pb);
                    }
                }
            }
            assert!(
                ring > 0 && darker * 2 > ring,
                "sequence {i}: {darker} of {ring} ring pixels darker"
            );
            // The frames are written at the sequence's quality: a lower one makes smaller files.
            let dir = tempfile::tempdir().unwrap();
            let (_, lab, info) = generate_sequence(&lensed, &src, &[], &rays, i);
            let mut low = info.clone();
            low["lens"]["jpeg_quality"] = 20.into();
            write_sequence(dir.path(), 0, &b, &lab, &info).unwrap();
            write_sequence(dir.path(), 1, &b, &lab, &low).unwrap();
            let size = |k: usize| {
                std::fs::metadata(dir.path().join(sequence_name(k)).join("images/000000.jpg"))
                    .unwrap()
                    .len()
            };
            assert!(
                size(1) < size(0),
                "quality 20: {} bytes, {}: {}",
                size(1),
                lens.jpeg_quality,
                size(0)
            );
        }
    }

    #[test]
    fn limb_jitter_moves_only_the_limbs_of_mocap_sequences() {
        let plain = mocap_only();
        let jittered = SynthSettings {
            limb_jitter: 1.0,
            ..plain.clone()
        };
        let src = sources();
        let rays = ray_table(&plain).unwrap();
        for i in 0..2 {
            let (la, lb, mark) = with_option(&plain, &jittered, "limb_jitter", i);
            assert_eq!(mark, Some(true.into()));
            let mut moved = 0.0f32;
            for f in 0..la.frames() {
                for j in 0..15 {
                    let d: f32 = (0..3)
                        .map(|c| (la.body[[f, j, c]] - lb.body[[f, j, c]]).powi(2))
                        .sum::<f32>()
                        .sqrt();
                    if [0, 1, 4, 7, 11].contains(&j) {
                        // The camera hangs on the head: the torso stays put in its frame.
                        assert!(d < 1e-5, "sequence {i} frame {f} joint {j}: {d} m");
                    } else {
                        moved = moved.max(d);
                    }
                }
            }
            assert!(
                moved > 0.02,
                "sequence {i}: the limbs did not move ({moved} m)"
            );
        }
        // Procedural actions keep their poses.
        let procedural = SynthSettings {
            procedural: 1.0,
            ..jittered.clone()
        };
        let (_, lp, ip) = generate_sequence(&procedural, &src, &[], &rays, 0);
        let (_, lq, _) = generate_sequence(
            &SynthSettings {
                limb_jitter: 0.0,
                finger_jitter: 0.0,
                random_grips: 0.0,
                leap_wrist: LeapWrist::Metacarpal,
                ..procedural.clone()
            },
            &src,
            &[],
            &rays,
            0,
        );
        assert!(ip.get("limb_jitter").is_none());
        assert_eq!(lp, lq);
    }

    #[test]
    fn leg_actions_replace_the_procedural_actions_by_their_share() {
        let base = SynthSettings::procedural_only(12, 2, 7, 1, false);
        let names = |s: &SynthSettings| -> Vec<String> {
            (0..s.sequences)
                .map(|i| {
                    let mut rng = sequence_rng(s.seed, i);
                    sample_motion(&mut rng, &[], &[], i, s.frames, s.fps, s.motion_mix()).name
                })
                .collect()
        };
        let legs = |n: &String| n == "procedural:march" || n == "procedural:kick";
        let plain = names(&base);
        assert!(plain
            .iter()
            .all(|n| n.starts_with("procedural:") && !legs(n)));
        let all = names(&SynthSettings {
            leg_actions: 1.0,
            ..base.clone()
        });
        assert!(all.iter().all(legs), "{all:?}");
        assert!(
            all.iter().any(|n| n.ends_with("march")) && all.iter().any(|n| n.ends_with("kick"))
        );
        let half = names(&SynthSettings {
            leg_actions: 0.5,
            ..base.clone()
        });
        let k = half.iter().filter(|n| legs(n)).count();
        assert!(
            (2..=10).contains(&k),
            "{k} of 12 leg actions at a share of 0.5"
        );
        // The setting is written to meta.json only when used.
        let json = serde_json::to_value(&base).unwrap();
        assert!(json.get("leg_actions").is_none());
    }

    #[test]
    fn face_actions_bring_the_hands_close_to_the_camera_but_not_into_it() {
        let base = SynthSettings::procedural_only(12, 90, 3, 1, false);
        // Per sequence: its motion's name and the nearest any hand joint comes to the
        // camera's optical centre (camera frame, metres).
        let nearest = |s: &SynthSettings| -> Vec<(String, f64)> {
            (0..s.sequences)
                .map(|i| {
                    let mut rng = sequence_rng(s.seed, i);
                    let m = sample_motion(&mut rng, &[], &[], i, s.frames, s.fps, s.motion_mix());
                    let d = nearest_hand_joint(&m.frames);
                    (m.name, d)
                })
                .collect()
        };
        let face = nearest(&SynthSettings {
            face_actions: 1.0,
            ..base.clone()
        });
        assert!(face.iter().all(|(n, _)| n == "procedural:face"), "{face:?}");
        let close = |v: &[(String, f64)]| v.iter().filter(|(_, d)| *d < 0.15).count();
        assert!(close(&face) >= 8, "{face:?}");
        assert!(face.iter().all(|(_, d)| *d > 0.025), "{face:?}");
        let plain = nearest(&base);
        assert!(close(&plain) <= 2, "{plain:?}");
        // Leg actions take their share first; the face actions share the rest.
        let both = nearest(&SynthSettings {
            face_actions: 1.0,
            leg_actions: 0.5,
            ..base.clone()
        });
        assert!(both
            .iter()
            .all(|(n, _)| n.ends_with("face") || n.ends_with("march") || n.ends_with("kick")));
        assert!(both.iter().any(|(n, _)| n.ends_with("face")));
        assert!(serde_json::to_value(&base)
            .unwrap()
            .get("face_actions")
            .is_none());
    }

    #[test]
    fn finger_jitter_and_random_grips_move_only_the_fingers_of_procedural_hands() {
        let plain = mocap_only();
        for (key, variant) in [
            (
                "finger_jitter",
                SynthSettings {
                    finger_jitter: 1.0,
                    ..plain.clone()
                },
            ),
            (
                "random_grips",
                SynthSettings {
                    random_grips: 1.0,
                    ..plain.clone()
                },
            ),
        ] {
            fingers_moved_alone(&plain, &variant, key);
        }
    }

    /// Checks that `key` changed only the fingers (wrists, bones and body kept) and moved them.
    fn fingers_moved_alone(plain: &SynthSettings, variant: &SynthSettings, key: &str) {
        let (la, lb, mark) = with_option(plain, variant, key, 0);
        // No hand takes: both hands are procedural, both changed.
        assert_eq!(mark, Some(serde_json::json!([true, true])), "{key}");
        assert_eq!(la.body, lb.body);
        let dist = |h: &Array3<f32>, f: usize, a: usize, b: usize| {
            (0..3)
                .map(|c| (h[[f, a, c]] - h[[f, b, c]]).powi(2))
                .sum::<f32>()
                .sqrt()
        };
        let mut moved = 0.0f32;
        for (ha, hb) in [
            (&la.left_hand, &lb.left_hand),
            (&la.right_hand, &lb.right_hand),
        ] {
            for f in 0..la.frames() {
                for c in 0..3 {
                    assert_eq!(ha[[f, 0, c]], hb[[f, 0, c]], "frame {f}: the wrist moved");
                }
                for finger in 0..5 {
                    let chain = [
                        0,
                        1 + 4 * finger,
                        2 + 4 * finger,
                        3 + 4 * finger,
                        4 + 4 * finger,
                    ];
                    for w in chain.windows(2) {
                        let (da, db) = (dist(ha, f, w[0], w[1]), dist(hb, f, w[0], w[1]));
                        assert!(
                            (da - db).abs() < 1e-5,
                            "{key} frame {f}: bone {w:?} {da} → {db}"
                        );
                    }
                    for &j in &chain[1..] {
                        let d: f32 = (0..3)
                            .map(|c| (ha[[f, j, c]] - hb[[f, j, c]]).powi(2))
                            .sum::<f32>()
                            .sqrt();
                        moved = moved.max(d);
                    }
                }
            }
        }
        assert!(moved > 0.01, "{key}: the fingers did not move ({moved} m)");
    }

    #[test]
    fn face_actions_keep_their_own_head_pose_and_the_lens_outside_the_hands() {
        let s = SynthSettings {
            face_actions: 1.0,
            head_look: 1.0,
            ..SynthSettings::procedural_only(2, 75, 5, 1, false)
        };
        let rays = ray_table(&s).unwrap();
        for i in 0..2 {
            let (_, labels, info) = generate_sequence(&s, &[], &[], &rays, i);
            assert_eq!(info["motion"], "procedural:face");
            assert!(
                info.get("head_look").is_none(),
                "sequence {i} looked around"
            );
            let nearest = labels
                .left_hand
                .rows()
                .into_iter()
                .chain(labels.right_hand.rows())
                .map(|p| p.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>().sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest > 0.025 && nearest < 0.3,
                "sequence {i}: {nearest} m"
            );
        }
    }

    /// The mesh body: its meta.json says so (capsules say nothing), the room, motion and mount
    /// are the capsule sequence's, the pictures differ, a rerun gives the same bytes, every
    /// visible body joint projects onto one of its own parts in the segmentation (the labels
    /// are where the drawn body's joints are), and at every hidden one inside the field of
    /// view the depth image shows a surface at least 1 cm nearer.
    #[test]
    fn mesh_bodies_keep_the_sequence_and_their_labels_sit_on_their_parts() {
        let plain = mocap_only();
        let mesh = SynthSettings {
            body: BodyKind::Mesh,
            ..plain.clone()
        };
        assert!(!serde_json::to_string(&plain).unwrap().contains("\"body\""));
        assert!(serde_json::to_string(&mesh)
            .unwrap()
            .contains("\"body\":\"mesh\""));
        let rays = ray_table(&mesh).unwrap();
        let src = sources();
        let cam = Resampled::new(
            mesh.render_camera(),
            Preprocess::default().input_transform(),
        )
        .unwrap();
        let (mut checked, mut hidden) = (0, 0);
        for i in 0..2 {
            let (ia_img, _, ia) = generate_sequence(&plain, &src, &[], &rays, i);
            let (img, labels, info) = generate_sequence(&mesh, &src, &[], &rays, i);
            for key in ["motion", "room", "mount", "start_frame", "mirrored"] {
                assert_eq!(info[key], ia[key], "sequence {i}: {key}");
            }
            assert_eq!(info["body"]["kind"], "mesh");
            assert_ne!(img[0].rgb, ia_img[0].rgb);
            let (again, labels2, _) = generate_sequence(&mesh, &src, &[], &rays, i);
            assert_eq!(again, img, "sequence {i}: the renders repeat");
            assert_eq!(labels2, labels);
            for (f, frame) in img.iter().enumerate() {
                let parts = frame.parts.as_ref().unwrap();
                let body_pixels = parts
                    .pixels()
                    .filter(|p| (1..=14).contains(&p.0[0]))
                    .count();
                assert!(
                    body_pixels > 2000,
                    "sequence {i} frame {f}: {body_pixels} body pixels"
                );
                let depth = frame.depth_mm.as_ref().unwrap();
                for j in 0..15 {
                    let p = Joint::new(
                        f64::from(labels.body[[f, j, 0]]),
                        f64::from(labels.body[[f, j, 1]]),
                        f64::from(labels.body[[f, j, 2]]),
                    );
                    let px = cam.project(p).unwrap();
                    let (x, y) = (px.x.round() as i64, px.y.round() as i64);
                    if x < 1 || y < 1 || x >= 255 || y >= 255 {
                        continue;
                    }
                    if labels.body_visible[[f, j]] < 0.5 {
                        // Hidden inside the field of view: something is nearer at its pixel.
                        if mesh.render_camera().sees_direction(p) {
                            let near = (-1..=1)
                                .flat_map(|dy| (-1..=1).map(move |dx| (x + dx, y + dy)))
                                .map(|(x, y)| depth.get_pixel(x as u32, y as u32).0[0])
                                .filter(|&d| d > 0)
                                .min()
                                .unwrap_or(u16::MAX);
                            assert!(
                                f64::from(near) < 1000.0 * p.norm() - 10.0,
                                "sequence {i} frame {f} joint {j}: hidden, but the surface is \
                                 {near} mm away and the joint {} m",
                                p.norm()
                            );
                            hidden += 1;
                        }
                        continue;
                    }
                    let own = crate::frame::own_parts(j);
                    let near = (-1..=1).flat_map(|dy| (-1..=1).map(move |dx| (x + dx, y + dy)));
                    let hit = near
                        .map(|(x, y)| parts.get_pixel(x as u32, y as u32).0[0])
                        .any(|p| own.iter().any(|q| *q as u8 == p));
                    assert!(hit, "sequence {i} frame {f} joint {j} is not on its parts");
                    checked += 1;
                }
            }
        }
        assert!(checked > 20, "only {checked} joints checked");
        eprintln!("{checked} visible and {hidden} hidden joints checked");
    }

    /// Hand crops of the mesh body: the frames are those without crops (the boxes draw from
    /// their own stream), and in a crop of a hand in view every visible joint falls inside the
    /// crop on a drawn pixel.
    #[test]
    fn mesh_hand_crops_show_the_mesh_hands_and_leave_the_frames_unchanged() {
        let plain = SynthSettings {
            body: BodyKind::Mesh,
            procedural: 1.0,
            frames: 4,
            ..settings()
        };
        let with = SynthSettings {
            hand_crops: Some(HandCropSettings {
                size: 48,
                jitter: 0.0,
            }),
            ..plain.clone()
        };
        let rays = ray_table(&plain).unwrap();
        let mut crops_seen = 0;
        for i in 0..2 {
            let (a, _, _) = generate_sequence(&plain, &[], &[], &rays, i);
            let (b, lb, _) = generate_sequence(&with, &[], &[], &rays, i);
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(x.rgb, y.rgb, "sequence {i}: crops changed a frame");
            }
            let crops = lb.crops.as_ref().unwrap();
            for (f, img) in b.iter().enumerate() {
                for (side, crop) in img.hands.as_ref().unwrap().iter().enumerate() {
                    let vis = if side == 0 {
                        &lb.left_hand_visible
                    } else {
                        &lb.right_hand_visible
                    };
                    let h = crops.half_extent[[f, side]];
                    if h == 0.0 || !crate::hand_crops::in_view(vis.row(f).as_slice().unwrap()) {
                        continue;
                    }
                    // Every visible joint lies inside the crop on a drawn pixel.
                    let (hand, h) = (
                        if side == 0 {
                            &lb.left_hand
                        } else {
                            &lb.right_hand
                        },
                        f64::from(h),
                    );
                    let r = nalgebra::Matrix3::from_fn(|a, c| {
                        f64::from(crops.rotation[[f, side, a, c]])
                    });
                    for j in 0..21 {
                        if vis[[f, j]] < 0.5 {
                            continue;
                        }
                        let q = r.transpose() * Joint::from_fn(|k, _| f64::from(hand[[f, j, k]]));
                        let m = |s: f64| ((s / (2.0 * h) + 0.5) * 47.0).round();
                        let (x, y) = (m(q.x / q.z), m(q.y / q.z));
                        assert!((0.0..48.0).contains(&x) && (0.0..48.0).contains(&y));
                        let px = crop.get_pixel(x as u32, y as u32);
                        assert!(px.0.iter().any(|&c| c > 10), "joint {j} on a black pixel");
                    }
                    crops_seen += 1;
                }
            }
        }
        assert!(crops_seen > 0, "no hand in view");
    }

    #[test]
    fn head_looks_turn_only_the_camera() {
        let plain = mocap_only();
        let looking = SynthSettings {
            head_look: 1.0,
            ..plain.clone()
        };
        // Old datasets' meta.json stays byte-identical: no key when the option is off.
        assert!(!serde_json::to_string(&plain).unwrap().contains("head_look"));
        let rays = ray_table(&plain).unwrap();
        let src = sources();
        for i in 0..2 {
            let (_, la, ia) = generate_sequence(&plain, &src, &[], &rays, i);
            let (_, lb, mut ib) = generate_sequence(&looking, &src, &[], &rays, i);
            let look = ib
                .as_object_mut()
                .unwrap()
                .remove("head_look")
                .expect("recorded");
            assert_eq!(ia, ib, "sequence {i}: only the look may differ");
            assert!(look["mean_pitch_deg"].as_f64().unwrap().abs() <= 55.0 + 12.0);
            let mut turned = 0.0f64;
            for f in 0..la.frames() {
                let cam = |l: &SequenceLabels| {
                    nalgebra::Matrix4::from_fn(|r, c| f64::from(l.cam_to_world[[f, r, c]]))
                };
                let (ca, cb) = (cam(&la), cam(&lb));
                // The same body in the world, seen from a turned camera.
                for j in 0..15 {
                    let world = |c: &nalgebra::Matrix4<f64>, l: &SequenceLabels| {
                        let p = nalgebra::Vector4::new(
                            f64::from(l.body[[f, j, 0]]),
                            f64::from(l.body[[f, j, 1]]),
                            f64::from(l.body[[f, j, 2]]),
                            1.0,
                        );
                        c * p
                    };
                    let d = (world(&ca, &la) - world(&cb, &lb)).norm();
                    assert!(d < 1e-4, "sequence {i} frame {f} joint {j}: {d} m");
                }
                let axis = |c: &nalgebra::Matrix4<f64>| {
                    nalgebra::Vector3::new(c[(0, 2)], c[(1, 2)], c[(2, 2)])
                };
                turned = turned.max(axis(&ca).angle(&axis(&cb)).to_degrees());
            }
            assert!(
                turned > 1.0,
                "sequence {i}: the camera did not turn ({turned}°)"
            );
        }
    }

    #[test]
    fn hand_crops_show_their_hands_and_leave_the_frames_unchanged() {
        let plain = SynthSettings {
            procedural: 1.0,
            frames: 8,
            ..settings()
        };
        let with = SynthSettings {
            hand_crops: Some(HandCropSettings {
                size: 48,
                jitter: 0.1,
            }),
            ..plain.clone()
        };
        let rays = ray_table(&plain).unwrap();
        let mut checked = 0;
        for i in 0..2 {
            let (a, la, _) = generate_sequence(&plain, &[], &[], &rays, i);
            let (b, lb, _) = generate_sequence(&with, &[], &[], &rays, i);
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(x.rgb, y.rgb, "sequence {i}: crops changed a frame");
            }
            assert_eq!(la.body, lb.body);
            let crops = lb.crops.as_ref().expect("crop labels");
            // Round trip through labels.npz.
            let dir = tempfile::tempdir().unwrap();
            write_sequence(dir.path(), i, &b, &lb, &serde_json::json!({})).unwrap();
            let back = SequenceLabels::read(&dir.path().join(sequence_name(i)).join("labels.npz"))
                .unwrap();
            assert_eq!(back, lb);
            assert!(dir
                .path()
                .join(sequence_name(i))
                .join("hands/right/000007.jpg")
                .exists());
            for (f, img) in b.iter().enumerate() {
                let hands = img.hands.as_ref().unwrap();
                for (side, crop_img) in hands.iter().enumerate() {
                    let (hand, vis) = if side == 0 {
                        (&lb.left_hand, &lb.left_hand_visible)
                    } else {
                        (&lb.right_hand, &lb.right_hand_visible)
                    };
                    let r = nalgebra::Matrix3::from_fn(|a, c| {
                        f64::from(crops.rotation[[f, side, a, c]])
                    });
                    let h = f64::from(crops.half_extent[[f, side]]);
                    if h == 0.0 {
                        continue;
                    }
                    let wrist = Joint::from_fn(|k, _| f64::from(hand[[f, 0, k]]));
                    for j in 0..21 {
                        let p = Joint::from_fn(|k, _| f64::from(hand[[f, j, k]]));
                        // The stored crop-frame joint rotates back onto the camera-frame label.
                        let local = Joint::from_fn(|k, _| f64::from(crops.joints[[f, side, j, k]]));
                        assert!((r * local + wrist - p).norm() < 1e-5);
                        if vis[[f, j]] < 0.5 {
                            continue;
                        }
                        // A visible joint falls inside its crop (the box holds every keypoint,
                        // enlarged 1.3 and jittered 10 %), on a lit, non-black pixel.
                        let q = r.transpose() * p;
                        let (x, y) = (
                            (q.x / q.z / h / 2.0 + 0.5) * 47.0,
                            (q.y / q.z / h / 2.0 + 0.5) * 47.0,
                        );
                        assert!(
                            (-1.0..=48.0).contains(&x) && (-1.0..=48.0).contains(&y),
                            "sequence {i} frame {f} side {side} joint {j}: crop pixel ({x:.1}, {y:.1})"
                        );
                        let px = crop_img.get_pixel(
                            x.round().clamp(0.0, 47.0) as u32,
                            y.round().clamp(0.0, 47.0) as u32,
                        );
                        assert!(px.0.iter().any(|&c| c > 0), "black at a visible joint");
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 50, "only {checked} visible hand joints checked");
    }

    #[test]
    fn another_camera_moves_the_pictures_and_the_pixels_but_not_the_body() {
        // The 01_12 lens with its principal point 20 px right and 16 px up: every ray is
        // imaged 20 px right and 16 px up, i.e. 5 px and 4 px in the 4× smaller 256² render,
        // while the scene and the camera-frame joints stay as they were.
        let plain = SynthSettings {
            frames: 1,
            ..mocap_only()
        };
        let builtin = egomocap_geometry::OcamCalib::builtin_01_12();
        let moved = builtin
            .with_principal_point(
                builtin.principal_point() + egomocap_geometry::Pixel::new(20.0, -16.0),
            )
            .unwrap();
        let other = SynthSettings {
            camera: Some(moved),
            ..plain.clone()
        };
        let src = sources();
        let (ia, la, _) = generate_sequence(&plain, &src, &[], &ray_table(&plain).unwrap(), 0);
        let (ib, lb, _) = generate_sequence(&other, &src, &[], &ray_table(&other).unwrap(), 0);
        assert_eq!(la.body, lb.body);
        assert_eq!(la.left_hand, lb.left_hand);
        for (a, b) in [
            (&la.body_uv, &lb.body_uv),
            (&la.left_hand_uv, &lb.left_hand_uv),
        ] {
            for j in 0..a.shape()[1] {
                assert!(
                    (b[[0, j, 0]] - a[[0, j, 0]] - 20.0).abs() < 1e-3,
                    "joint {j}"
                );
                assert!(
                    (b[[0, j, 1]] - a[[0, j, 1]] + 16.0).abs() < 1e-3,
                    "joint {j}"
                );
            }
        }
        let (a, b) = (&ia[0].rgb, &ib[0].rgb);
        let mut lit = 0;
        for y in 0..252 {
            for x in 5..256 {
                let (pa, pb) = (a.get_pixel(x - 5, y + 4), b.get_pixel(x, y));
                assert_eq!(pa, pb, "256² pixel ({x}, {y})");
                lit += usize::from(pb.0.iter().any(|&c| c > 0));
            }
        }
        assert!(lit > 30_000, "only {lit} lit pixels compared");
    }

    #[test]
    fn the_256_renders_need_a_1280_by_1024_camera() {
        let small = egomocap_geometry::OcamCalib::builtin_01_12()
            .transformed(&egomocap_geometry::ImageTransform::resize(
                (1280, 1024),
                (640, 512),
            ))
            .unwrap();
        let s = SynthSettings {
            camera: Some(small),
            ..mocap_only()
        };
        let e = ray_table(&s)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("640×512") && e.contains("camera export"), "{e}");
        let full = SynthSettings {
            size: RenderSize::Full,
            ..s
        };
        let rays = ray_table(&full).unwrap();
        let (images, _, _) = generate_sequence(&full, &sources(), &[], &rays, 0);
        assert_eq!(images[0].rgb.dimensions(), (640, 512));
    }
}
