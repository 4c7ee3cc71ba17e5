//! Whole-body motion in the egocentric camera frame: a subject performing a mocap clip with
//! hands attached, seen from the head-mounted camera (x right, y down, z forward, metres).

use egomocap_skeleton::mocap::body15::BodyTrack;
use egomocap_skeleton::Joint;
use nalgebra::Isometry3;
use rand::Rng;

use crate::hand::{self, HandClip, HandPose, Side};
use crate::retarget::{retarget, BodyPose};
use crate::rig::{HeadLook, Mount, Shake};
use crate::Subject;

/// One frame of whole-body labels.
#[derive(Debug, Clone, PartialEq)]
pub struct EgoFrame {
    /// Body-15, camera frame.
    pub body: [Joint; 15],
    /// Left hand, MANO order, camera frame; its wrist is body joint 6.
    pub left_hand: [Joint; 21],
    /// Right hand, MANO order, camera frame; its wrist is body joint 3.
    pub right_hand: [Joint; 21],
    /// Camera-to-world transform (world Y up, floor y = 0).
    pub cam_to_world: Isometry3<f64>,
    /// The pose in the world frame.
    pub world: BodyPose,
    /// World-frame hands (left, right).
    pub world_hands: [[Joint; 21]; 2],
}

/// Where a hand's finger motion comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum FingerMotion {
    /// Procedural grips, one pose per frame.
    Procedural(Vec<HandPose>),
    /// A recorded clip, started `offset` seconds in and played at `speed`.
    Recorded {
        clip: HandClip,
        offset: f64,
        speed: f64,
    },
}

/// Everything random about a sequence besides the clip.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceSetup {
    pub subject: Subject,
    pub mount: Mount,
    pub shake: Shake,
    /// Left, right.
    pub hands: [FingerMotion; 2],
    /// Sequence frame rate.
    pub fps: f64,
    /// Where the wearer looks beyond the clip's head motion (`None`: the clip's gaze).
    pub look: Option<HeadLook>,
}

impl SequenceSetup {
    /// Random subject, mount, shake and finger motion for `frames` frames at `fps`. With hand
    /// `clips`, each hand plays a random recorded clip with probability ½, else procedural grips;
    /// without, the random draws are exactly those of procedural hands only.
    pub fn sample<R: Rng>(rng: &mut R, frames: usize, fps: f64, clips: &[HandClip]) -> Self {
        let subject = Subject::sample(rng);
        let mount = Mount::sample(rng);
        let shake = Shake::sample(rng, frames, fps, 0.6, 0.003);
        let mut hands = [
            FingerMotion::Procedural(hand::procedural_motion(rng, frames, fps)),
            FingerMotion::Procedural(hand::procedural_motion(rng, frames, fps)),
        ];
        if !clips.is_empty() {
            for h in hands.iter_mut() {
                if rng.gen_bool(0.5) {
                    let clip = clips[rng.gen_range(0..clips.len())].clone();
                    let duration = clip.frames.len() as f64 / clip.fps;
                    *h = FingerMotion::Recorded {
                        offset: rng.gen_range(0.0..duration),
                        speed: rng.gen_range(0.8..1.25),
                        clip,
                    };
                }
            }
        }
        SequenceSetup {
            subject,
            mount,
            shake,
            hands,
            fps,
            look: None,
        }
    }
}

/// The extent of a sequence's body joints on the floor: (min, max) of world x and z, metres.
pub fn floor_area(seq: &[EgoFrame]) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::MAX; 2];
    let mut hi = [f64::MIN; 2];
    for p in seq.iter().flat_map(|f| f.world.body.iter()) {
        lo = [lo[0].min(p.x), lo[1].min(p.z)];
        hi = [hi[0].max(p.x), hi[1].max(p.z)];
    }
    (lo, hi)
}

/// The clip performed by `setup.subject`, as seen from its head-mounted camera.
pub fn ego_sequence(track: &BodyTrack, setup: &SequenceSetup) -> Vec<EgoFrame> {
    let poses = retarget(track, &setup.subject);
    poses
        .into_iter()
        .enumerate()
        .map(|(f, mut world)| {
            if let Some(look) = &setup.look {
                look.apply(f, &mut world);
            }
            let cam = setup.shake.apply(f, &setup.mount.camera_to_world(&world));
            let to_cam = cam.inverse();
            let world_hands = [(Side::Left, 0, 6), (Side::Right, 1, 3)].map(|(side, i, wrist)| {
                let (length, at, axis, normal) = (
                    setup.subject.hand_length,
                    world.body[wrist],
                    world.hand_axis[i],
                    world.palm_normal[i],
                );
                match &setup.hands[i] {
                    FingerMotion::Procedural(poses) => {
                        let pose = poses
                            .get(f)
                            .copied()
                            .unwrap_or_else(|| hand::Grip::Relaxed.pose());
                        hand::joints(side, length, &pose, at, axis, normal)
                    }
                    FingerMotion::Recorded {
                        clip,
                        offset,
                        speed,
                    } => {
                        let local = clip.at(offset + f as f64 / setup.fps * speed);
                        hand::place_local(side, length, &local, at, axis, normal)
                    }
                }
            });
            let tf = |p: &Joint| to_cam.transform_point(&(*p).into()).coords;
            EgoFrame {
                body: world.body.map(|p| tf(&p)),
                left_hand: world_hands[0].map(|p| tf(&p)),
                right_hand: world_hands[1].map(|p| tf(&p)),
                cam_to_world: cam,
                world,
                world_hands,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::cmu_walk;
    use rand::SeedableRng;

    /// The mean of EgoWholeMocap's egocentric training poses (reference-method §5.1), metres.
    const REF_NECK: [f64; 3] = [0.01812, 0.31133, 0.15615];
    const REF_RIGHT_FOOT: [f64; 3] = [0.20320, 0.17609, 1.38633];
    const REF_LEFT_FOOT: [f64; 3] = [-0.11163, 0.18370, 1.39189];
    const REF_RIGHT_WRIST: [f64; 3] = [0.24662, 0.14143, 0.51054];
    const REF_LEFT_WRIST: [f64; 3] = [-0.20736, 0.17626, 0.53578];

    #[test]
    fn mean_pose_resembles_the_reference() {
        let track = cmu_walk();
        let setup = SequenceSetup {
            subject: Subject::average(1.7),
            mount: Mount::default(),
            shake: Shake::none(track.body.len()),
            hands: [
                FingerMotion::Procedural(vec![]),
                FingerMotion::Procedural(vec![]),
            ],
            fps: track.fps,
            look: None,
        };
        let frames = ego_sequence(&track, &setup);
        let n = frames.len() as f64;
        let mean = |j: usize| frames.iter().map(|f| f.body[j]).sum::<Joint>() / n;
        for (name, j, want, tol) in [
            // A walk, not the reference's mix of actions: hands hang lower and further back.
            ("neck", 0, REF_NECK, 0.10),
            ("right_wrist", 3, REF_RIGHT_WRIST, 0.35),
            ("left_wrist", 6, REF_LEFT_WRIST, 0.35),
            ("right_foot", 10, REF_RIGHT_FOOT, 0.12),
            ("left_foot", 14, REF_LEFT_FOOT, 0.12),
        ] {
            let m = mean(j);
            eprintln!(
                "{name}: ours ({:.3}, {:.3}, {:.3}) reference ({:.3}, {:.3}, {:.3})",
                m.x, m.y, m.z, want[0], want[1], want[2]
            );
            assert!(
                (m - Joint::from(want)).norm() < tol,
                "{name}: {m:?} vs {want:?}"
            );
        }
        // The wearer's right side is +x, the body below the camera has positive z.
        assert!(mean(1).x > 0.0 && mean(4).x < 0.0);
    }

    #[test]
    fn hands_attach_at_the_wrists_and_sequences_repeat_per_seed() {
        let track = cmu_walk();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let setup = SequenceSetup::sample(&mut rng, track.body.len(), track.fps, &[]);
        let frames = ego_sequence(&track, &setup);
        for f in &frames {
            assert!((f.left_hand[0] - f.body[6]).norm() < 1e-9);
            assert!((f.right_hand[0] - f.body[3]).norm() < 1e-9);
        }
        let mut again = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let setup2 = SequenceSetup::sample(&mut again, track.body.len(), track.fps, &[]);
        assert_eq!(setup, setup2);
    }
}
