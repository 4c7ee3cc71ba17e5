//! The synthetic dataset on disk (format version 1; see docs/synthetic-data.md):
//!
//! ```text
//! DIR/meta.json                 format version, calibration, generator settings, seed
//! DIR/seq_00000/images/000000.jpg ...   one image per frame, sorted names
//! DIR/seq_00000/labels.npz      float32 arrays, F = frames
//! DIR/seq_00000/info.json       subject, motion source, mount
//! ```
//!
//! Sequences are written into a hidden temporary folder and renamed into place when complete,
//! so an interrupted run leaves no half-written sequence and a rerun resumes after the last
//! finished one. Each sequence's randomness comes from `(seed, sequence index)` alone, so the
//! output does not depend on the thread count.

use std::path::{Path, PathBuf};

use egomocap_geometry::{FisheyeCamera, ImageTransform, OcamCalib, Resampled};
use egomocap_skeleton::mocap::body15::BodyTrack;
use egomocap_skeleton::Joint;
use ndarray::{Array2, Array3, ArrayD};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::appearance::Appearance;
use crate::effects::CameraEffects;
use crate::finger_jitter::FingerJitter;
use crate::frame::{frame_scene, render_frame, visibility};
use crate::hand::{HandClip, HandPose};
use crate::hand_crops::{joints_in_crop, render_crop, HandCropSettings, RenderedCrop};
use crate::limb_jitter::LimbJitter;
use crate::motion::{ego_sequence, floor_area, EgoFrame, FingerMotion, SequenceSetup};
use crate::procedural::{self, PropNeed, ACTIONS, FACE_ACTIONS, LEG_ACTIONS};
use crate::random_grips::random_grip_motion;
use crate::render::raycast::RayTable;
use crate::render::room::Fixture;
use crate::render::room::Room;
use crate::rig::HeadLook;
use crate::Subject;
pub use egomocap_skeleton::mocap::leap::LeapWrist;

/// The Leap wrist placement of datasets whose `meta.json` predates [`SynthSettings::leap_wrist`].
fn leap_wrist_before_the_key() -> LeapWrist {
    LeapWrist::PalmDoubled
}

/// Dataset format version written to `meta.json`.
pub const FORMAT_VERSION: u32 = 1;

/// Image size of the renders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RenderSize {
    /// The network's 256×256 input: columns 128..1151 of the 1280×1024 image, 4× smaller.
    Crop256,
    /// The full 1280×1024 fisheye image.
    Full,
}

/// Generator settings (stored in `meta.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SynthSettings {
    pub sequences: usize,
    /// Frames per sequence (fewer when a clip is shorter).
    pub frames: usize,
    pub seed: u64,
    pub size: RenderSize,
    /// Rays per pixel along each axis.
    pub samples: usize,
    /// Frame rate of the dataset; clips are resampled to it.
    pub fps: f64,
    /// Names of the motion sources, in the order sequences draw from.
    pub motions: Vec<String>,
    /// Names of the recorded hand takes fingers may play (empty: procedural grips only).
    #[serde(default)]
    pub hand_takes: Vec<String>,
    /// Also write `depth/NNNNNN.png`: 16-bit distance to the optical centre in millimetres
    /// (0 = nothing hit or outside the field of view).
    #[serde(default)]
    pub depth: bool,
    /// Also write `segmentation/NNNNNN.png`: 8-bit part labels (`render::scene::Part`).
    #[serde(default)]
    pub segmentation: bool,
    /// Share of sequences (0–1) that perform a procedural action (`procedural::Action`)
    /// instead of a mocap clip.
    #[serde(default)]
    pub procedural: f64,
    /// Random camera effects per sequence (exposure, white balance, blur, noise).
    #[serde(default)]
    pub effects: bool,
    /// Also render both hands' undistorted crops per frame (`hands/{left,right}/NNNNNN.jpg`)
    /// with their geometry in `labels.npz` (see [`CropLabels`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand_crops: Option<HandCropSettings>,
    /// Share of sequences (0–1) whose wearer looks elsewhere than the clip's actor
    /// ([`crate::rig::HeadLook`]: a random head pitch and yaw with a slow wander). Drawn from a
    /// stream of its own, so the rest of every sequence (subject, room, mount...) is the same
    /// as without it; 0 leaves the dataset byte-identical to one made before the option.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub head_look: f64,
    /// Share of the mocap sequences (0–1) whose limbs are jittered
    /// ([`crate::limb_jitter::LimbJitter`]: shoulders and hips turned, elbows and knees bent
    /// further, slowly wandering) for poses the clips do not have. Its own stream, as
    /// `head_look`; procedural actions are left as they are (their props must stay in reach).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub limb_jitter: f64,
    /// Share of the procedural hands (0–1, each hand drawn apart) whose fingers are jittered
    /// ([`crate::finger_jitter::FingerJitter`]: each finger curled further or less, its joints
    /// bent and the finger spread, slowly wandering) for finger poses beyond the six grips.
    /// Its own stream, as `head_look`; recorded (Leap) hands are left as they are.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub finger_jitter: f64,
    /// Share of the procedural hands (0–1, each hand drawn apart) whose grips are random
    /// ([`crate::random_grips`]: each finger extended, bent or curled on its own, the spread
    /// and the thumb anywhere in their range) instead of the six named ones; finger jitter
    /// then applies on top. Its own stream, as `head_look`; recorded (Leap) hands are left as
    /// they are.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub random_grips: f64,
    /// Where the recorded (Leap) hands' wrists were put when their takes were read
    /// (`egomocap_skeleton::mocap::leap::LeapWrist`). A `meta.json` without the key was written
    /// before 2026-12-21, with the older placement.
    #[serde(default = "leap_wrist_before_the_key")]
    pub leap_wrist: LeapWrist,
    /// Share of the procedural sequences (0–1) that move the legs
    /// ([`crate::procedural::LEG_ACTIONS`]: marching or running on the spot, kicks) instead of
    /// one of the eight [`ACTIONS`]. Drawn from the sequence's own stream when above 0, so
    /// such a dataset's subjects and rooms differ from one without; 0 (the default) gives the
    /// same frames as before the option.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub leg_actions: f64,
    /// Share of the procedural sequences without a leg action (0–1) that bring the hands up
    /// to the face instead ([`crate::procedural::FACE_ACTIONS`]), close to the camera. Drawn
    /// as `leg_actions` is, after it; 0 (the default) gives the same frames as before the
    /// option.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub face_actions: f64,
}

/// Which motions [`sample_motion`] draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionMix {
    /// Share of sequences (0–1) that perform a procedural action instead of a mocap clip.
    pub procedural: f64,
    /// Share of the procedural ones (0–1) drawn from [`crate::procedural::LEG_ACTIONS`].
    pub leg_actions: f64,
    /// Share of the remaining procedural ones (0–1) drawn from
    /// [`crate::procedural::FACE_ACTIONS`].
    pub face_actions: f64,
}

impl MotionMix {
    /// `procedural` sequences of the eight [`ACTIONS`], none of the leg actions.
    pub fn actions(procedural: f64) -> Self {
        MotionMix {
            procedural,
            leg_actions: 0.0,
            face_actions: 0.0,
        }
    }
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl SynthSettings {
    /// 256² sequences of procedural actions only: needs no motion files (demos, tests).
    pub fn procedural_only(
        sequences: usize,
        frames: usize,
        seed: u64,
        samples: usize,
        effects: bool,
    ) -> Self {
        SynthSettings {
            sequences,
            frames,
            seed,
            size: RenderSize::Crop256,
            samples,
            fps: 30.0,
            motions: vec![],
            hand_takes: vec![],
            depth: false,
            segmentation: false,
            procedural: 1.0,
            effects,
            hand_crops: None,
            head_look: 0.0,
            limb_jitter: 0.0,
            finger_jitter: 0.0,
            random_grips: 0.0,
            leap_wrist: LeapWrist::Metacarpal,
            leg_actions: 0.0,
            face_actions: 0.0,
        }
    }

    /// The motions its sequences draw.
    pub fn motion_mix(&self) -> MotionMix {
        MotionMix {
            procedural: self.procedural,
            leg_actions: self.leg_actions,
            face_actions: self.face_actions,
        }
    }
}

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

/// `meta.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    pub format_version: u32,
    /// The camera: `fisheye.calibration_01_12.json` (built in).
    pub calibration: String,
    pub settings: SynthSettings,
}

/// Why generation failed.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A named motion the generator can draw from.
#[derive(Debug, Clone)]
pub struct MotionSource {
    pub name: String,
    pub track: BodyTrack,
}

/// Resamples a track to `fps` with speed factor `speed` (>1 = faster), linearly.
pub fn resample(track: &BodyTrack, fps: f64, speed: f64) -> BodyTrack {
    let n = track.body.len();
    let duration = (n.max(1) - 1) as f64 / track.fps / speed;
    let frames = (duration * fps).floor() as usize + 1;
    let lerp = |a: &Joint, b: &Joint, t: f64| a + (b - a) * t;
    let dir = |a: &Joint, b: &Joint, t: f64| lerp(a, b, t).try_normalize(1e-12).unwrap_or(*a);
    let mut out = BodyTrack {
        fps,
        body: vec![],
        head: vec![],
        head_orientation: vec![],
        head_forward: vec![],
        head_up: vec![],
        palm_normal: vec![],
        hand_axis: vec![],
        ..track.clone()
    };
    for k in 0..frames {
        let src = (k as f64 / fps * speed * track.fps).min((n - 1) as f64);
        let (i, t) = (src.floor() as usize, src.fract());
        let j = (i + 1).min(n - 1);
        out.body.push(std::array::from_fn(|q| {
            lerp(&track.body[i][q], &track.body[j][q], t)
        }));
        out.head.push(lerp(&track.head[i], &track.head[j], t));
        out.head_orientation.push(if t < 0.5 {
            track.head_orientation[i]
        } else {
            track.head_orientation[j]
        });
        out.head_forward
            .push(dir(&track.head_forward[i], &track.head_forward[j], t));
        out.head_up
            .push(dir(&track.head_up[i], &track.head_up[j], t));
        out.palm_normal.push(std::array::from_fn(|h| {
            dir(&track.palm_normal[i][h], &track.palm_normal[j][h], t)
        }));
        out.hand_axis.push(std::array::from_fn(|h| {
            dir(&track.hand_axis[i][h], &track.hand_axis[j][h], t)
        }));
    }
    out
}

/// The track mirrored left ↔ right (world x negated, left and right joints swapped).
pub fn mirror(track: &BodyTrack) -> BodyTrack {
    let m = |p: &Joint| Joint::new(-p.x, p.y, p.z);
    BodyTrack {
        body: track
            .body
            .iter()
            .map(egomocap_skeleton::joints::mirror_body)
            .collect(),
        head: track.head.iter().map(m).collect(),
        head_forward: track.head_forward.iter().map(m).collect(),
        head_up: track.head_up.iter().map(m).collect(),
        palm_normal: track
            .palm_normal
            .iter()
            .map(|h| [m(&h[1]), m(&h[0])])
            .collect(),
        hand_axis: track
            .hand_axis
            .iter()
            .map(|h| [m(&h[1]), m(&h[0])])
            .collect(),
        ..track.clone()
    }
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
fn sequence_rng(seed: u64, index: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64 + 1);
    rng
}

/// Labels of one sequence, as stored in `labels.npz`.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceLabels {
    pub body: Array3<f32>,
    pub left_hand: Array3<f32>,
    pub right_hand: Array3<f32>,
    pub body_uv: Array3<f32>,
    pub left_hand_uv: Array3<f32>,
    pub right_hand_uv: Array3<f32>,
    pub body_visible: Array2<f32>,
    pub left_hand_visible: Array2<f32>,
    pub right_hand_visible: Array2<f32>,
    pub cam_to_world: Array3<f32>,
    /// Hand-crop geometry, when the dataset renders crops.
    pub crops: Option<CropLabels>,
}

/// Per frame and hand (`left_*`, `right_*` in `labels.npz`): the crop's box and frame, and the
/// hand in it. A frame without a box (no keypoint projects) has a zero box and rotation.
#[derive(Debug, Clone, PartialEq)]
pub struct CropLabels {
    /// `(F, 2, 3)`: box centre u, v and side, full-resolution pixels; `[f, 0]` left, `[f, 1]` right.
    pub boxes: Array3<f32>,
    /// `(F, 2, 3, 3)`: `R = [right | down | ray]`, crop frame → camera frame.
    pub rotation: ndarray::Array4<f32>,
    /// `(F, 2)`: half-extent h on the tangent plane at unit distance.
    pub half_extent: Array2<f32>,
    /// `(F, 2, 21, 3)`: the hand's joints relative to its wrist in the crop frame, `Rᵀ (p − p₀)`,
    /// metres.
    pub joints: ndarray::Array4<f32>,
}

impl CropLabels {
    fn new(frames: usize) -> Self {
        CropLabels {
            boxes: Array3::zeros((frames, 2, 3)),
            rotation: ndarray::Array4::zeros((frames, 2, 3, 3)),
            half_extent: Array2::zeros((frames, 2)),
            joints: ndarray::Array4::zeros((frames, 2, 21, 3)),
        }
    }

    fn set(&mut self, f: usize, side: usize, crop: &RenderedCrop, hand: &[Joint; 21]) {
        let b = &crop.hand_box;
        for (k, v) in [b.centre.x, b.centre.y, b.size].into_iter().enumerate() {
            self.boxes[[f, side, k]] = v as f32;
        }
        for r in 0..3 {
            for c in 0..3 {
                self.rotation[[f, side, r, c]] = crop.rotation[(r, c)] as f32;
            }
        }
        self.half_extent[[f, side]] = crop.half_extent as f32;
        for (j, p) in joints_in_crop(&crop.rotation, hand).iter().enumerate() {
            for k in 0..3 {
                self.joints[[f, side, j, k]] = p[k] as f32;
            }
        }
    }
}

impl SequenceLabels {
    fn new(frames: usize) -> Self {
        SequenceLabels {
            body: Array3::zeros((frames, 15, 3)),
            left_hand: Array3::zeros((frames, 21, 3)),
            right_hand: Array3::zeros((frames, 21, 3)),
            body_uv: Array3::zeros((frames, 15, 2)),
            left_hand_uv: Array3::zeros((frames, 21, 2)),
            right_hand_uv: Array3::zeros((frames, 21, 2)),
            body_visible: Array2::zeros((frames, 15)),
            left_hand_visible: Array2::zeros((frames, 21)),
            right_hand_visible: Array2::zeros((frames, 21)),
            cam_to_world: Array3::zeros((frames, 4, 4)),
            crops: None,
        }
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.body.shape()[0]
    }

    fn named(&self) -> Vec<(&'static str, ArrayD<f32>)> {
        let mut v = vec![
            ("body", self.body.clone().into_dyn()),
            ("left_hand", self.left_hand.clone().into_dyn()),
            ("right_hand", self.right_hand.clone().into_dyn()),
            ("body_uv", self.body_uv.clone().into_dyn()),
            ("left_hand_uv", self.left_hand_uv.clone().into_dyn()),
            ("right_hand_uv", self.right_hand_uv.clone().into_dyn()),
            ("body_visible", self.body_visible.clone().into_dyn()),
            (
                "left_hand_visible",
                self.left_hand_visible.clone().into_dyn(),
            ),
            (
                "right_hand_visible",
                self.right_hand_visible.clone().into_dyn(),
            ),
            ("cam_to_world", self.cam_to_world.clone().into_dyn()),
        ];
        if let Some(c) = &self.crops {
            v.extend([
                ("crop_box", c.boxes.clone().into_dyn()),
                ("crop_rotation", c.rotation.clone().into_dyn()),
                ("crop_half_extent", c.half_extent.clone().into_dyn()),
                ("crop_joints", c.joints.clone().into_dyn()),
            ]);
        }
        v
    }

    /// Writes `labels.npz` (compressed).
    pub fn write(&self, path: &Path) -> Result<(), DatasetError> {
        let file = std::fs::File::create(path).map_err(io_err(path))?;
        let mut npz = ndarray_npy::NpzWriter::new_compressed(file);
        for (name, array) in self.named() {
            npz.add_array(name, &array)
                .map_err(|e| DatasetError::Invalid {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                })?;
        }
        npz.finish().map_err(|e| DatasetError::Invalid {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(())
    }

    /// Reads `labels.npz`; errors name the file and the array.
    pub fn read(path: &Path) -> Result<Self, DatasetError> {
        let file = std::fs::File::open(path).map_err(io_err(path))?;
        let mut npz = ndarray_npy::NpzReader::new(file).map_err(|e| DatasetError::Invalid {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let has_crops = npz
            .names()
            .map_err(|e| DatasetError::Invalid {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?
            .iter()
            .any(|n| n.trim_end_matches(".npy") == "crop_box");
        let mut get = |name: &str| -> Result<ArrayD<f32>, DatasetError> {
            npz.by_name(&format!("{name}.npy"))
                .or_else(|_| npz.by_name(name))
                .map_err(|e| DatasetError::Invalid {
                    path: path.to_path_buf(),
                    message: format!("array {name}: {e}"),
                })
        };
        let a3 = |a: ArrayD<f32>, name: &str| {
            a.into_dimensionality::<ndarray::Ix3>()
                .map_err(|e| DatasetError::Invalid {
                    path: path.to_path_buf(),
                    message: format!("array {name}: {e}"),
                })
        };
        let a2 = |a: ArrayD<f32>, name: &str| {
            a.into_dimensionality::<ndarray::Ix2>()
                .map_err(|e| DatasetError::Invalid {
                    path: path.to_path_buf(),
                    message: format!("array {name}: {e}"),
                })
        };
        let crops = if has_crops {
            let a4 = |a: ArrayD<f32>, name: &str| {
                a.into_dimensionality::<ndarray::Ix4>()
                    .map_err(|e| DatasetError::Invalid {
                        path: path.to_path_buf(),
                        message: format!("array {name}: {e}"),
                    })
            };
            Some(CropLabels {
                boxes: a3(get("crop_box")?, "crop_box")?,
                rotation: a4(get("crop_rotation")?, "crop_rotation")?,
                half_extent: a2(get("crop_half_extent")?, "crop_half_extent")?,
                joints: a4(get("crop_joints")?, "crop_joints")?,
            })
        } else {
            None
        };
        Ok(SequenceLabels {
            body: a3(get("body")?, "body")?,
            left_hand: a3(get("left_hand")?, "left_hand")?,
            right_hand: a3(get("right_hand")?, "right_hand")?,
            body_uv: a3(get("body_uv")?, "body_uv")?,
            left_hand_uv: a3(get("left_hand_uv")?, "left_hand_uv")?,
            right_hand_uv: a3(get("right_hand_uv")?, "right_hand_uv")?,
            body_visible: a2(get("body_visible")?, "body_visible")?,
            left_hand_visible: a2(get("left_hand_visible")?, "left_hand_visible")?,
            right_hand_visible: a2(get("right_hand_visible")?, "right_hand_visible")?,
            cam_to_world: a3(get("cam_to_world")?, "cam_to_world")?,
            crops,
        })
    }
}

fn fill_points<const J: usize>(
    arr: &mut Array3<f32>,
    uv: &mut Array3<f32>,
    vis: &mut Array2<f32>,
    f: usize,
    pts: &[Joint; J],
    seen: &[bool; J],
    cam: &OcamCalib,
) {
    for j in 0..J {
        for k in 0..3 {
            arr[[f, j, k]] = pts[j][k] as f32;
        }
        let (px, ok) = match cam.project(pts[j]) {
            Ok(px) => (px, true),
            Err(_) => (egomocap_geometry::Pixel::new(-1.0, -1.0), false),
        };
        uv[[f, j, 0]] = px.x as f32;
        uv[[f, j, 1]] = px.y as f32;
        vis[[f, j]] = f32::from(u8::from(ok && seen[j]));
    }
}

/// The camera rays of a dataset's renders (build once, share between sequences).
pub fn ray_table(settings: &SynthSettings) -> RayTable {
    let cam = OcamCalib::builtin_01_12();
    match settings.size {
        RenderSize::Crop256 => RayTable::new(
            &Resampled::new(
                cam,
                ImageTransform::crop((128, 0), (1024, 1024)).then_resize((256, 256)),
            )
            .expect("valid transform"),
            settings.samples,
        ),
        RenderSize::Full => RayTable::new(&cam, settings.samples),
    }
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

/// One sequence's motion as drawn by the generator: the clip window (or procedural action),
/// the subject and rig, and the frames seen from the head-mounted camera.
#[derive(Debug, Clone)]
pub struct SampledMotion {
    /// The world-frame track (resampled, maybe mirrored, windowed).
    pub track: BodyTrack,
    /// Props a procedural action needs (a seat, a desk).
    pub needs: Vec<PropNeed>,
    /// Motion source name (`procedural:<action>` for procedural actions).
    pub name: String,
    /// First frame of the window in the resampled clip.
    pub start: usize,
    /// Speed factor of the resampling.
    pub speed: f64,
    pub mirrored: bool,
    pub setup: SequenceSetup,
    /// Whole-body frames in the camera frame.
    pub frames: Vec<EgoFrame>,
}

/// Draws a sequence's motion: with probability `procedural` (or when there are no `sources`)
/// a procedural action, else source `index % sources.len()` at a random speed (0.8–1.25),
/// mirrored half of the time, a random window of up to `frames` frames; then a random subject,
/// rig and finger motion. The generator and the motion-prior data share it, so both see the
/// same distribution.
pub fn sample_motion<R: Rng>(
    rng: &mut R,
    sources: &[MotionSource],
    hand_clips: &[HandClip],
    index: usize,
    frames: usize,
    fps: f64,
    mix: MotionMix,
) -> SampledMotion {
    let procedural = mix.procedural;
    let use_procedural =
        sources.is_empty() || (procedural > 0.0 && rng.gen_bool(procedural.clamp(0.0, 1.0)));
    if use_procedural {
        sample_procedural(rng, hand_clips, frames, fps, mix)
    } else {
        sample_mocap(
            rng,
            &sources[index % sources.len()],
            hand_clips,
            frames,
            fps,
        )
    }
}

/// [`sample_motion`]'s procedural action: drawn from the pool `mix` chooses, mirrored half of
/// the time, then the subject, rig and finger motion.
fn sample_procedural<R: Rng>(
    rng: &mut R,
    hand_clips: &[HandClip],
    frames: usize,
    fps: f64,
    mix: MotionMix,
) -> SampledMotion {
    let legs = mix.leg_actions > 0.0 && rng.gen_bool(mix.leg_actions.clamp(0.0, 1.0));
    // Drawn only when asked for, so that sets without face actions keep their frames.
    let face = !legs && mix.face_actions > 0.0 && rng.gen_bool(mix.face_actions.clamp(0.0, 1.0));
    let pool: &[procedural::Action] = if legs {
        &LEG_ACTIONS
    } else if face {
        &FACE_ACTIONS
    } else {
        &ACTIONS
    };
    let action = pool[rng.gen_range(0..pool.len())];
    let draw = |rng: &mut R| {
        let m = procedural::generate(rng, action, frames, fps);
        let mirrored = rng.gen_bool(0.5);
        let track = if mirrored { mirror(&m.track) } else { m.track };
        let setup = SequenceSetup::sample(rng, track.body.len(), fps, hand_clips);
        let seq = ego_sequence(&track, &setup);
        (track, m.props, mirrored, setup, seq)
    };
    let (mut track, mut props, mut mirrored, mut setup, mut seq) = draw(rng);
    if action == procedural::Action::Face {
        // The action keeps its hands clear of the mean camera; a subject's size or a mount can
        // still bring one into the lens, so such a draw is replaced (from the same stream, so
        // the sequence still repeats with the seed).
        for _ in 0..16 {
            if nearest_hand_joint(&seq) >= LENS_CLEARANCE {
                break;
            }
            (track, props, mirrored, setup, seq) = draw(rng);
        }
    }
    SampledMotion {
        track,
        needs: props,
        name: format!("procedural:{}", action.name()),
        start: 0,
        speed: 1.0,
        mirrored,
        setup,
        frames: seq,
    }
}

/// [`sample_motion`]'s mocap clip: `source` at a random speed (0.8–1.25), mirrored half of the
/// time, a random window of up to `frames` frames, then the subject, rig and finger motion.
fn sample_mocap<R: Rng>(
    rng: &mut R,
    source: &MotionSource,
    hand_clips: &[HandClip],
    frames: usize,
    fps: f64,
) -> SampledMotion {
    let speed = rng.gen_range(0.8..1.25);
    let mut track = resample(&source.track, fps, speed);
    let mirrored = rng.gen_bool(0.5);
    if mirrored {
        track = mirror(&track);
    }
    let total = track.body.len();
    let n = frames.min(total);
    let start = rng.gen_range(0..=total - n);
    let window = BodyTrack {
        body: track.body[start..start + n].to_vec(),
        head: track.head[start..start + n].to_vec(),
        head_orientation: track.head_orientation[start..start + n].to_vec(),
        head_forward: track.head_forward[start..start + n].to_vec(),
        head_up: track.head_up[start..start + n].to_vec(),
        palm_normal: track.palm_normal[start..start + n].to_vec(),
        hand_axis: track.hand_axis[start..start + n].to_vec(),
        ..track.clone()
    };
    let setup = SequenceSetup::sample(rng, window.body.len(), fps, hand_clips);
    let seq = ego_sequence(&window, &setup);
    SampledMotion {
        track: window,
        needs: Vec::new(),
        name: source.name.clone(),
        start,
        speed,
        mirrored,
        setup,
        frames: seq,
    }
}

/// Closest (metres) a hand joint of a face action may come to the camera's optical centre:
/// a real lens would be inside the hand.
pub const LENS_CLEARANCE: f64 = 0.03;

/// The smallest distance (metres) of any hand joint from the camera's optical centre over
/// `frames` (camera frame).
pub fn nearest_hand_joint(frames: &[EgoFrame]) -> f64 {
    frames
        .iter()
        .flat_map(|f| f.left_hand.iter().chain(&f.right_hand))
        .map(|p| p.norm())
        .fold(f64::INFINITY, f64::min)
}

/// Generates sequence `index` of a dataset: its frames' images (returned as RGB buffers) and
/// labels. `rays` is [`ray_table`] of the same settings.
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
    if changed {
        seq = ego_sequence(&track, &setup);
    }
    let frames = seq.len();
    let look = Appearance::sample(&mut rng);
    let fixtures = place_fixtures(&needs, &seq, &setup.subject);
    let room = Room::sample_with(&mut rng, floor_area(&seq), &fixtures);
    let effects = if settings.effects {
        CameraEffects::sample(&mut rng)
    } else {
        CameraEffects::none()
    };
    let noise_seed: u64 = rng.gen();
    let cam = OcamCalib::builtin_01_12();
    let mut labels = SequenceLabels::new(frames);
    if settings.hand_crops.is_some() {
        labels.crops = Some(CropLabels::new(frames));
    }
    // Box jitter draws from its own stream, so crops leave the rest of the dataset unchanged.
    let mut crop_rng = sequence_rng(settings.seed ^ 0x00c0_ffee_0000_0000, index);
    let mut images = Vec::with_capacity(frames);
    for (f, frame) in seq.iter().enumerate() {
        let scene = frame_scene(frame, &setup.subject, &look, &room);
        let mut r = render_frame(&scene, rays);
        let mut noise = ChaCha8Rng::seed_from_u64(noise_seed);
        noise.set_stream(f as u64);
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
                let Some((mut crop, table)) =
                    render_crop(&scene, &cam, &kp, &hc, settings.samples, &mut crop_rng)
                else {
                    continue;
                };
                let mut noise = ChaCha8Rng::seed_from_u64(noise_seed);
                noise.set_stream((frames * (1 + side) + f) as u64);
                let width = crop.rgb.width() as usize;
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
        let (vb, vl, vr) = visibility(&scene, &cam, frame, &setup.subject);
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

/// Folder name of sequence `index`.
pub fn sequence_name(index: usize) -> String {
    format!("seq_{index:05}")
}

/// Writes one finished sequence atomically (temporary folder, then rename).
pub fn write_sequence(
    dir: &Path,
    index: usize,
    images: &[FrameImages],
    labels: &SequenceLabels,
    info: &serde_json::Value,
) -> Result<(), DatasetError> {
    let name = sequence_name(index);
    let tmp = dir.join(format!(".{name}.tmp"));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(io_err(&tmp))?;
    }
    let img_dir = tmp.join("images");
    std::fs::create_dir_all(&img_dir).map_err(io_err(&img_dir))?;
    // Encoding in parallel: the last sequences of a run would otherwise encode alone on one
    // core (JPEG is about 15 % of the generator's work).
    let frame_path = |f: usize| img_dir.join(format!("{f:06}.jpg"));
    let jpegs: Vec<Vec<u8>> = images
        .par_iter()
        .enumerate()
        .map(|(f, img)| encode_jpeg(&img.rgb, &frame_path(f)))
        .collect::<Result<_, _>>()?;
    for (f, (img, jpeg)) in images.iter().zip(&jpegs).enumerate() {
        let p = frame_path(f);
        std::fs::write(&p, jpeg).map_err(io_err(&p))?;
        let png = |folder: &str,
                   save: &dyn Fn(&Path) -> image::ImageResult<()>|
         -> Result<(), DatasetError> {
            let d = tmp.join(folder);
            std::fs::create_dir_all(&d).map_err(io_err(&d))?;
            let p = d.join(format!("{f:06}.png"));
            save(&p).map_err(|e| DatasetError::Invalid {
                path: p.clone(),
                message: e.to_string(),
            })
        };
        if let Some(depth) = &img.depth_mm {
            png("depth", &|p| depth.save(p))?;
        }
        if let Some(parts) = &img.parts {
            png("segmentation", &|p| parts.save(p))?;
        }
        if let Some(hands) = &img.hands {
            for (name, crop) in ["left", "right"].iter().zip(hands) {
                let d = tmp.join("hands").join(name);
                std::fs::create_dir_all(&d).map_err(io_err(&d))?;
                let p = d.join(format!("{f:06}.jpg"));
                std::fs::write(&p, encode_jpeg(crop, &p)?).map_err(io_err(&p))?;
            }
        }
    }
    labels.write(&tmp.join("labels.npz"))?;
    let info_path = tmp.join("info.json");
    std::fs::write(
        &info_path,
        serde_json::to_string_pretty(info).expect("JSON value"),
    )
    .map_err(io_err(&info_path))?;
    let dest = dir.join(&name);
    std::fs::rename(&tmp, &dest).map_err(io_err(&dest))
}

/// JPEG quality of the frames (4:2:0 chroma).
pub const JPEG_QUALITY: u8 = 95;

/// Encodes a frame as JPEG in memory (the `jpeg-encoder` crate: about 4× faster than `image`'s
/// encoder here, which was 9 % of the generator's time).
fn encode_jpeg(rgb: &image::RgbImage, path: &Path) -> Result<Vec<u8>, DatasetError> {
    let mut bytes = Vec::new();
    let invalid = |e: jpeg_encoder::EncodingError| DatasetError::Invalid {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let (w, h) = (
        u16::try_from(rgb.width()).map_err(|_| DatasetError::Invalid {
            path: path.to_path_buf(),
            message: format!("{} pixels is too wide for JPEG", rgb.width()),
        })?,
        u16::try_from(rgb.height()).map_err(|_| DatasetError::Invalid {
            path: path.to_path_buf(),
            message: format!("{} pixels is too high for JPEG", rgb.height()),
        })?,
    );
    jpeg_encoder::Encoder::new(&mut bytes, JPEG_QUALITY)
        .encode(rgb.as_raw(), w, h, jpeg_encoder::ColorType::Rgb)
        .map_err(invalid)?;
    Ok(bytes)
}

/// Whether sequence `index` is already complete in `dir`.
pub fn sequence_done(dir: &Path, index: usize) -> bool {
    dir.join(sequence_name(index)).join("labels.npz").exists()
}

/// Writes `meta.json`, or checks that an existing one has the same settings (resuming).
pub fn write_or_check_meta(dir: &Path, settings: &SynthSettings) -> Result<(), DatasetError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let path = dir.join("meta.json");
    let meta = Meta {
        format_version: FORMAT_VERSION,
        calibration: "fisheye.calibration_01_12.json (built in)".into(),
        settings: settings.clone(),
    };
    if path.exists() {
        let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
        let old: Meta = serde_json::from_str(&text).map_err(|e| DatasetError::Invalid {
            path: path.clone(),
            message: e.to_string(),
        })?;
        if old != meta {
            return Err(DatasetError::Invalid { path, message: "a dataset with other settings is already here; choose another --out or delete it".into() });
        }
        return Ok(());
    }
    let tmp = dir.join(".meta.json.tmp");
    std::fs::write(
        &tmp,
        serde_json::to_string_pretty(&meta).expect("serialisable"),
    )
    .map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, &path).map_err(io_err(&path))
}

/// Reads `meta.json`.
pub fn read_meta(dir: &Path) -> Result<Meta, DatasetError> {
    let path = dir.join("meta.json");
    if !path.exists() {
        let message = if dir.is_dir() {
            "not a synthetic dataset: it has no meta.json (`egomocap synth --out DIR` makes one)"
        } else {
            "no such folder"
        };
        return Err(DatasetError::Invalid {
            path: dir.to_path_buf(),
            message: message.into(),
        });
    }
    let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
    let meta: Meta = serde_json::from_str(&text).map_err(|e| DatasetError::Invalid {
        path: path.clone(),
        message: e.to_string(),
    })?;
    if meta.format_version != FORMAT_VERSION {
        return Err(DatasetError::Invalid {
            path,
            message: format!(
                "format version {} (this egomocap reads {FORMAT_VERSION})",
                meta.format_version
            ),
        });
    }
    Ok(meta)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{cmu_walk, deepmimic};

    fn settings() -> SynthSettings {
        SynthSettings {
            sequences: 2,
            frames: 6,
            seed: 42,
            size: RenderSize::Crop256,
            samples: 1,
            fps: 30.0,
            motions: vec!["walk".into(), "jog".into()],
            hand_takes: vec![],
            depth: true,
            segmentation: true,
            procedural: 0.5,
            effects: true,
            hand_crops: None,
            head_look: 0.0,
            limb_jitter: 0.0,
            finger_jitter: 0.0,
            random_grips: 0.0,
            leap_wrist: LeapWrist::Metacarpal,
            leg_actions: 0.0,
            face_actions: 0.0,
        }
    }

    fn sources() -> Vec<MotionSource> {
        vec![
            MotionSource {
                name: "walk".into(),
                track: cmu_walk(),
            },
            MotionSource {
                name: "jog".into(),
                track: deepmimic("jog"),
            },
        ]
    }

    /// Five frames of mocap clips, one ray per pixel, no effects.
    fn mocap_only() -> SynthSettings {
        SynthSettings {
            procedural: 0.0,
            frames: 5,
            samples: 1,
            effects: false,
            ..settings()
        }
    }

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
        let rays = ray_table(plain);
        let src = sources();
        let (_, la, ia) = generate_sequence(plain, &src, &[], &rays, i);
        let (_, lb, mut ib) = generate_sequence(variant, &src, &[], &rays, i);
        let mark = ib.as_object_mut().unwrap().remove(key);
        assert_eq!(ia, ib, "sequence {i}: {key} may change only the poses");
        (la, lb, mark)
    }

    #[test]
    fn limb_jitter_moves_only_the_limbs_of_mocap_sequences() {
        let plain = mocap_only();
        let jittered = SynthSettings {
            limb_jitter: 1.0,
            ..plain.clone()
        };
        let src = sources();
        let rays = ray_table(&plain);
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
    fn a_meta_without_the_leap_wrist_says_the_older_placement() {
        let s = mocap_only();
        let mut json = serde_json::to_value(&s).unwrap();
        assert_eq!(json["leap_wrist"], "metacarpal");
        json.as_object_mut().unwrap().remove("leap_wrist");
        let old: SynthSettings = serde_json::from_value(json).unwrap();
        assert_eq!(old.leap_wrist, LeapWrist::PalmDoubled);
    }

    #[test]
    fn face_actions_keep_their_own_head_pose_and_the_lens_outside_the_hands() {
        let s = SynthSettings {
            face_actions: 1.0,
            head_look: 1.0,
            ..SynthSettings::procedural_only(2, 75, 5, 1, false)
        };
        let rays = ray_table(&s);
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

    #[test]
    fn head_looks_turn_only_the_camera() {
        let plain = mocap_only();
        let looking = SynthSettings {
            head_look: 1.0,
            ..plain.clone()
        };
        // Old datasets' meta.json stays byte-identical: no key when the option is off.
        assert!(!serde_json::to_string(&plain).unwrap().contains("head_look"));
        let rays = ray_table(&plain);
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
        let rays = ray_table(&plain);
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
    fn same_seed_same_bytes_and_labels_round_trip() {
        let (s, src) = (settings(), sources());
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        for d in [&a, &b] {
            write_or_check_meta(d, &s).unwrap();
            let rays = ray_table(&s);
            for i in 0..s.sequences {
                let (imgs, labels, info) = generate_sequence(&s, &src, &[], &rays, i);
                write_sequence(d, i, &imgs, &labels, &info).unwrap();
            }
        }
        for i in 0..2 {
            let name = sequence_name(i);
            for file in [
                "depth/000003.png",
                "segmentation/000003.png",
                "labels.npz",
                "info.json",
                "images/000000.jpg",
                "images/000005.jpg",
            ] {
                let (x, y) = (
                    std::fs::read(a.join(&name).join(file)).unwrap(),
                    std::fs::read(b.join(&name).join(file)).unwrap(),
                );
                assert!(
                    x == y,
                    "{name}/{file} differs between two runs with one seed"
                );
            }
        }
        // Depth and segmentation agree: body pixels are nearer than 2 m, and nothing-hit is 0.
        let depth = image::open(a.join("seq_00000/depth/000000.png"))
            .unwrap()
            .to_luma16();
        let parts = image::open(a.join("seq_00000/segmentation/000000.png"))
            .unwrap()
            .to_luma8();
        let mut body_pixels = 0;
        for (d, p) in depth.pixels().zip(parts.pixels()) {
            if (1..=14).contains(&p.0[0]) {
                body_pixels += 1;
                assert!(
                    d.0[0] > 0 && d.0[0] < 2000,
                    "a body pixel {} mm away",
                    d.0[0]
                );
            }
            if p.0[0] == 0 {
                assert_eq!(d.0[0], 0);
            }
        }
        assert!(body_pixels > 1000);
        let labels = SequenceLabels::read(&a.join("seq_00000/labels.npz")).unwrap();
        let (_, again, _) = generate_sequence(&s, &src, &[], &ray_table(&s), 0);
        assert_eq!(labels, again);
        assert_eq!(labels.frames(), 6);
        // 3D labels reproject to the 2D labels through the camera model.
        let cam = OcamCalib::builtin_01_12();
        for f in 0..6 {
            for j in 0..15 {
                let p = Joint::new(
                    labels.body[[f, j, 0]].into(),
                    labels.body[[f, j, 1]].into(),
                    labels.body[[f, j, 2]].into(),
                );
                let px = cam.project(p).unwrap();
                assert!(
                    (px.x - f64::from(labels.body_uv[[f, j, 0]])).abs() < 0.01
                        && (px.y - f64::from(labels.body_uv[[f, j, 1]])).abs() < 0.01
                );
            }
        }
        // Resuming with other settings is refused.
        let mut other = s.clone();
        other.frames = 7;
        assert!(write_or_check_meta(&a, &other).is_err());
        assert_eq!(read_meta(&a).unwrap().settings, s);
    }

    #[test]
    fn mirroring_twice_is_the_identity_and_resampling_keeps_duration() {
        let t = deepmimic("jog");
        let back = mirror(&mirror(&t));
        assert_eq!(back.body, t.body);
        let r = resample(&t, 60.0, 1.0);
        let (d0, d1) = (
            (t.body.len() - 1) as f64 / t.fps,
            (r.body.len() - 1) as f64 / 60.0,
        );
        assert!((d0 - d1).abs() <= 1.0 / 60.0, "{d0} vs {d1}");
        assert!((r.body[0][3] - t.body[0][3]).norm() < 1e-12);
    }
}
