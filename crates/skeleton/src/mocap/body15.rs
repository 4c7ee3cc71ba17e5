//! Picks the mo2cap2 body-15 joints (and the head) out of a recognised mocap skeleton.
//!
//! mo2cap2's joints are the *starts* of the upper arm, forearm, hand, thigh, shin and foot, the
//! ball of the foot, and the base of the neck. Each known skeleton names them differently:

use nalgebra::Rotation3;

use super::{naming, JointMotion};
use crate::joints::{BODY_JOINTS, BODY_NAMES};
use crate::Joint;

/// A recognised skeleton: the joint names that give body-15 (mo2cap2 order) and the head.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Profile {
    /// Short identifier.
    pub id: &'static str,
    /// Source joint per body-15 joint, mo2cap2 order.
    pub body: [&'static str; BODY_JOINTS],
    /// Source joint whose position and orientation carry the head (and the head-mounted camera).
    pub head: &'static str,
    /// Source joints whose orientation is the (left, right) hand's.
    pub hands: [&'static str; 2],
    /// A joint only this skeleton has, to recognise it.
    pub marker: &'static str,
}

/// The skeletons egomocap recognises.
pub const PROFILES: [Profile; 4] = [
    Profile {
        id: "cmu-3dsmax-bvh",
        body: [
            "lowerneck",
            "RightShoulder",
            "RightElbow",
            "RightWrist",
            "LeftShoulder",
            "LeftElbow",
            "LeftWrist",
            "RightHip",
            "RightKnee",
            "RightAnkle",
            "RightToe",
            "LeftHip",
            "LeftKnee",
            "LeftAnkle",
            "LeftToe",
        ],
        head: "Head",
        hands: ["LeftWrist", "RightWrist"],
        marker: "LeftCollar",
    },
    Profile {
        id: "motionbuilder-bvh",
        body: [
            "Neck",
            "RightArm",
            "RightForeArm",
            "RightHand",
            "LeftArm",
            "LeftForeArm",
            "LeftHand",
            "RightUpLeg",
            "RightLeg",
            "RightFoot",
            "RightToeBase",
            "LeftUpLeg",
            "LeftLeg",
            "LeftFoot",
            "LeftToeBase",
        ],
        head: "Head",
        hands: ["LeftHand", "RightHand"],
        marker: "LeftUpLeg",
    },
    Profile {
        // ASF/AMC joints are bone *ends*: the neck base is where the thorax ends, etc.
        id: "cmu-asf",
        body: [
            "thorax",
            "rclavicle",
            "rhumerus",
            "rradius",
            "lclavicle",
            "lhumerus",
            "lradius",
            "rhipjoint",
            "rfemur",
            "rtibia",
            "rfoot",
            "lhipjoint",
            "lfemur",
            "ltibia",
            "lfoot",
        ],
        head: "upperneck",
        hands: ["lhand", "rhand"],
        // The AMC reader's root joint: a BVH with ASF bone names places joints at bone
        // *starts*, which the naming recogniser handles.
        marker: "root",
    },
    Profile {
        id: "deepmimic",
        body: [
            "neck",
            "right_shoulder",
            "right_elbow",
            "right_wrist",
            "left_shoulder",
            "left_elbow",
            "left_wrist",
            "right_hip",
            "right_knee",
            "right_ankle",
            "right_toe",
            "left_hip",
            "left_knee",
            "left_ankle",
            "left_toe",
        ],
        head: "neck",
        hands: ["left_wrist", "right_wrist"],
        marker: "right_ankle",
    },
];

/// Body-15 and head tracks of a motion, world frame of the source, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyTrack {
    /// The profile that matched.
    pub profile: &'static str,
    pub source: String,
    pub fps: f64,
    /// `body[frame]`: mo2cap2 order.
    pub body: Vec<[Joint; BODY_JOINTS]>,
    /// Head joint position per frame.
    pub head: Vec<Joint>,
    /// Head joint orientation per frame (world).
    pub head_orientation: Vec<Rotation3<f64>>,
    /// Unit direction the face looks along, per frame (world).
    pub head_forward: Vec<Joint>,
    /// Unit direction from chin to crown, per frame (world).
    pub head_up: Vec<Joint>,
    /// Unit palm normals (left, right) per frame (world): out of the palm, away from the back
    /// of the hand.
    pub palm_normal: Vec<[Joint; 2]>,
    /// Unit direction from the wrist towards the fingers (left, right) per frame (world): the
    /// rest-pose forearm direction turned by the hand joint, so it includes wrist flexion.
    pub hand_axis: Vec<[Joint; 2]>,
}

/// World up of every supported format.
const UP: Joint = Joint::new(0.0, 1.0, 0.0);

/// A skeleton whose body-15 joints could not all be found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{motion}: unknown skeleton: could not find the body-15 joint(s) {missing} among its joints ({joints}); egomocap recognises CMU (3ds Max, MotionBuilder, ASF), Mixamo, Bandai-Namco, Blender/Rigify, DAZ, Reallusion CC, MakeHuman/MPFB, SMPL, Unreal and DeepMimic namings; for any other, pass --joint-map FILE (docs/mocap-formats.md)")]
pub struct UnknownSkeleton {
    /// The motion's source.
    pub motion: String,
    /// The mo2cap2 names of the joints not found, comma-separated.
    pub missing: String,
    /// The skeleton's joint names, comma-separated.
    pub joints: String,
}

/// Where body-15 comes from in a skeleton: each joint the mean of one or more source joints.
#[derive(Debug, Clone, PartialEq)]
struct Picks {
    profile: &'static str,
    body: [Vec<usize>; BODY_JOINTS],
    head: usize,
    hands: [usize; 2],
}

/// Finds the profile of `motion` and extracts body-15 and the head: an exact [`PROFILES`]
/// match first, then the naming recogniser ([`super::naming`]).
pub fn extract(motion: &JointMotion) -> Result<BodyTrack, UnknownSkeleton> {
    extract_with(motion, None)
}

/// [`extract`], with a user's joint map taking precedence over recognition.
pub fn extract_with(
    motion: &JointMotion,
    map: Option<&JointMap>,
) -> Result<BodyTrack, UnknownSkeleton> {
    let picks = match map {
        Some(map) => map.picks(motion)?,
        None => match exact_profile(motion) {
            Some(p) => p,
            None => recognised(motion)?,
        },
    };
    Ok(track_from(motion, &picks))
}

fn unknown(motion: &JointMotion, missing: &[&str]) -> UnknownSkeleton {
    UnknownSkeleton {
        motion: motion.source.clone(),
        missing: missing.join(", "),
        joints: motion.names.join(", "),
    }
}

fn exact_profile(motion: &JointMotion) -> Option<Picks> {
    let profile = PROFILES.iter().find(|p| {
        motion.index_of(p.marker).is_some() && p.body.iter().all(|n| motion.index_of(n).is_some())
    })?;
    let body = profile
        .body
        .map(|n| vec![motion.index_of(n).expect("checked above")]);
    let head = motion.index_of(profile.head)?;
    let hands = [
        motion.index_of(profile.hands[0])?,
        motion.index_of(profile.hands[1])?,
    ];
    Some(Picks {
        profile: profile.id,
        body,
        head,
        hands,
    })
}

fn recognised(motion: &JointMotion) -> Result<Picks, UnknownSkeleton> {
    let found = naming::find_body(motion).map_err(|e| {
        let missing = if e.missing.is_empty() {
            vec!["head", "hands"]
        } else {
            e.missing
        };
        unknown(motion, &missing)
    })?;
    Ok(Picks {
        profile: found.family,
        body: found.body,
        head: found.head,
        hands: found.hands,
    })
}

/// A user's map from body-15 (mo2cap2 names, [`BODY_NAMES`]) to a skeleton's joint names, for
/// skeletons the recogniser does not know. TOML, one line per joint:
///
/// ```toml
/// neck = "Neck"
/// right_shoulder = "R_UpperArm"
/// right_foot = ["R_Toe1", "R_Toe2"]   # several joints: their mean
/// head = "Head"                        # optional: default the neck
/// left_hand = "L_Hand"                 # optional: the joint whose orientation is the hand's;
///                                      # default the wrist
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct JointMap {
    body: std::collections::BTreeMap<String, OneOrMany>,
}

#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(untagged)]
enum OneOrMany {
    One(String),
    Many(Vec<String>),
}

impl OneOrMany {
    fn names(&self) -> Vec<&str> {
        match self {
            OneOrMany::One(s) => vec![s.as_str()],
            OneOrMany::Many(v) => v.iter().map(String::as_str).collect(),
        }
    }
}

/// A joint map that cannot be read or does not fit.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct JointMapError {
    pub path: String,
    pub message: String,
}

impl JointMap {
    /// Reads a TOML joint map; every key must be a mo2cap2 joint, `head`, `left_hand` or
    /// `right_hand`, and every body-15 joint must be there.
    pub fn from_toml(path: &str, text: &str) -> Result<Self, JointMapError> {
        let err = |message: String| JointMapError {
            path: path.to_string(),
            message,
        };
        let map = JointMap {
            body: toml::from_str(text).map_err(|e| err(e.to_string()))?,
        };
        let allowed =
            |k: &str| BODY_NAMES.contains(&k) || matches!(k, "head" | "left_hand" | "right_hand");
        if let Some(k) = map.body.keys().find(|k| !allowed(k)) {
            return Err(err(format!(
                "unknown key {k:?}: expected the body-15 names ({}), head, left_hand or right_hand",
                BODY_NAMES.join(", ")
            )));
        }
        let missing: Vec<&str> = BODY_NAMES
            .iter()
            .copied()
            .filter(|n| !map.body.contains_key(*n))
            .collect();
        if !missing.is_empty() {
            return Err(err(format!(
                "missing body-15 joint(s) {}",
                missing.join(", ")
            )));
        }
        Ok(map)
    }

    /// Reads a TOML joint map from a file.
    pub fn from_path(path: &std::path::Path) -> Result<Self, JointMapError> {
        let text = std::fs::read_to_string(path).map_err(|e| JointMapError {
            path: path.display().to_string(),
            message: format!("cannot read: {e}"),
        })?;
        Self::from_toml(&path.display().to_string(), &text)
    }

    fn picks(&self, motion: &JointMotion) -> Result<Picks, UnknownSkeleton> {
        let mut missing = Vec::new();
        let mut find = |key: &'static str, names: Vec<&str>| -> Vec<usize> {
            let idx: Vec<usize> = names.iter().filter_map(|n| motion.index_of(n)).collect();
            if idx.len() != names.len() || idx.is_empty() {
                missing.push(key);
            }
            idx
        };
        let body: [Vec<usize>; BODY_JOINTS] =
            std::array::from_fn(|j| find(BODY_NAMES[j], self.body[BODY_NAMES[j]].names()));
        let optional = |key: &str, default: usize| -> Option<usize> {
            match self.body.get(key) {
                Some(v) => v.names().first().and_then(|n| motion.index_of(n)),
                None => Some(default),
            }
        };
        let first = |j: usize| body[j].first().copied().unwrap_or(0);
        let head = optional("head", first(0));
        let hands = [
            optional("left_hand", first(6)),
            optional("right_hand", first(3)),
        ];
        if head.is_none() {
            missing.push("head");
        }
        if hands.iter().any(Option::is_none) {
            missing.push("hands");
        }
        if !missing.is_empty() {
            return Err(unknown(motion, &missing));
        }
        Ok(Picks {
            profile: "joint-map",
            body,
            head: head.expect("checked"),
            hands: [hands[0].expect("checked"), hands[1].expect("checked")],
        })
    }
}

fn mean_of(frame: &[Joint], idx: &[usize]) -> Joint {
    idx.iter().map(|&i| frame[i]).sum::<Joint>() / idx.len() as f64
}

/// The head joint's local up and forward axes for a rig whose rest pose is not upright,
/// learnt from the motion in the world (Y up): up is the head bone's own direction (towards its
/// end site, the top of the skull, rigid in the head's frame; else the mean of neck → head in
/// the head's frame); forward is the
/// mean over frames, in the head's frame, of the way the shoulders face (the head looks where
/// the body faces on average), made perpendicular to up.
fn head_axes_from_motion(motion: &JointMotion, picks: &Picks) -> (Joint, Joint) {
    let head = picks.head;
    // The skull's end site where the rig has one (not a face or jaw bone, which also hang
    // from the head in some rigs).
    let child = (0..motion.names.len())
        .find(|&c| motion.parents[c] == Some(head) && motion.names[c].ends_with("_end"));
    let neck = picks.body[0][0];
    let mut up_sum = Joint::zeros();
    let mut fwd_sum = Joint::zeros();
    for (pos, rot) in motion.positions.iter().zip(&motion.orientations) {
        let inv = rot[head].inverse();
        let up_world = match child {
            Some(c) => pos[c] - pos[head],
            None => pos[head] - pos[neck],
        };
        if let Some(u) = up_world.try_normalize(1e-9) {
            up_sum += inv * u;
        }
        let lateral = mean_of(pos, &picks.body[4]) - mean_of(pos, &picks.body[1]);
        if let Some(f) = lateral.cross(&UP).try_normalize(1e-9) {
            fwd_sum += inv * f;
        }
    }
    let up = up_sum.try_normalize(1e-9).unwrap_or(UP);
    let fwd = (fwd_sum - up * fwd_sum.dot(&up))
        .try_normalize(1e-9)
        .unwrap_or_else(|| up.cross(&Joint::x()).normalize());
    (fwd, up)
}

fn track_from(motion: &JointMotion, picks: &Picks) -> BodyTrack {
    let (head, hands) = (picks.head, picks.hands);
    let rest: Vec<Joint> = picks
        .body
        .iter()
        .map(|i| mean_of(&motion.rest, i))
        .collect();
    // In the rest pose every joint frame is the world frame, so rest-pose directions are the
    // joints' local axes.
    let lateral = rest[4] - rest[1];
    let pelvis_rest = (rest[7] + rest[11]) / 2.0;
    let rest_up = (rest[0] - pelvis_rest).try_normalize(1e-9).unwrap_or(UP);
    // Most rigs rest upright (a T- or A-pose, Y up), and for them the head's and palms' local
    // axes follow from world up. Others rest in their bones' own axes (ACCAD's MotionBuilder
    // export lies along +x, iClone's legs run along +y): there the head's axes are learnt from
    // the motion itself, see `head_axes_from_motion`.
    let upright = rest_up.dot(&UP) > 0.9;
    let (forward_local, up_local) = if upright {
        (
            lateral.cross(&UP).try_normalize(1e-9).unwrap_or(Joint::z()),
            UP,
        )
    } else {
        head_axes_from_motion(motion, picks)
    };
    let up = if upright { UP } else { rest_up };
    let forearm_rest =
        [(6, 5), (3, 2)].map(|(w, e)| (rest[w] - rest[e]).try_normalize(1e-9).unwrap_or(-up));
    let palm_local = [(0, 1.0), (1, -1.0)].map(|(hand, side): (usize, f64)| {
        let forearm = forearm_rest[hand];
        if forearm.dot(&up).abs() < 0.7 {
            // A T-pose arm: palms face down.
            (-up - forearm * (-up).dot(&forearm))
                .try_normalize(1e-9)
                .unwrap_or(-up)
        } else {
            // Arms hanging: palms face the body (towards −lateral for the left hand).
            let inward = -lateral.try_normalize(1e-9).unwrap_or(Joint::x()) * side;
            (inward - forearm * inward.dot(&forearm))
                .try_normalize(1e-9)
                .unwrap_or(inward)
        }
    });
    BodyTrack {
        profile: picks.profile,
        source: motion.source.clone(),
        fps: motion.fps,
        body: motion
            .positions
            .iter()
            .map(|f| std::array::from_fn(|j| mean_of(f, &picks.body[j])))
            .collect(),
        head: motion.positions.iter().map(|f| f[head]).collect(),
        head_orientation: motion.orientations.iter().map(|f| f[head]).collect(),
        head_forward: motion
            .orientations
            .iter()
            .map(|f| f[head] * forward_local)
            .collect(),
        head_up: motion
            .orientations
            .iter()
            .map(|f| f[head] * up_local)
            .collect(),
        palm_normal: motion
            .orientations
            .iter()
            .map(|f| [f[hands[0]] * palm_local[0], f[hands[1]] * palm_local[1]])
            .collect(),
        hand_axis: motion
            .orientations
            .iter()
            .map(|f| [f[hands[0]] * forearm_rest[0], f[hands[1]] * forearm_rest[1]])
            .collect(),
    }
}

/// The lengths of a track's body from ankle to head joint that a person of 1.4-2.2 m has,
/// metres: the leg (hip → knee → ankle) plus hips → neck → head joint, about 0.82 of the
/// height.
pub const PLAUSIBLE_BODY_M: std::ops::RangeInclusive<f64> = 1.15..=1.85;

/// A typical adult's ankle-to-head-joint length (1.7 m tall), metres: what a track of unknown
/// scale is normalised to.
pub const TYPICAL_BODY_M: f64 = 1.39;

/// How [`check_scale`] judged a track's length unit; `body_m` is [`body_length`] as read.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "scale", rename_all = "snake_case")]
pub enum ScaleCheck {
    /// The body was of adult length as read.
    AsRead { body_m: f64 },
    /// A unit mix-up (a power of ten, inches, CMU units) put right by `factor`.
    Rescaled { body_m: f64, factor: f64 },
    /// No unit fits: scaled so that the body is [`TYPICAL_BODY_M`] long.
    Normalised { body_m: f64, factor: f64 },
}

impl ScaleCheck {
    /// The factor applied to the track's positions.
    pub fn factor(&self) -> f64 {
        match *self {
            ScaleCheck::AsRead { .. } => 1.0,
            ScaleCheck::Rescaled { factor, .. } | ScaleCheck::Normalised { factor, .. } => factor,
        }
    }
}

/// Median over frames of the body's length along its joints, track units: the mean of the
/// left and right leg (hip → knee → ankle) plus pelvis → neck → head joint. Bone lengths do
/// not change with the pose, so a crouch or a crawl measures as a stand does (the spine
/// segments bend a little).
pub fn body_length(track: &BodyTrack) -> f64 {
    let mut l: Vec<f64> = track
        .body
        .iter()
        .zip(&track.head)
        .map(|(f, head)| {
            let pelvis = (f[7] + f[11]) / 2.0;
            ((f[7] - f[8]).norm()
                + (f[8] - f[9]).norm()
                + (f[11] - f[12]).norm()
                + (f[12] - f[13]).norm())
                / 2.0
                + (f[0] - pelvis).norm()
                + (head - f[0]).norm()
        })
        .filter(|l| l.is_finite())
        .collect();
    if l.is_empty() {
        return f64::NAN;
    }
    l.sort_by(f64::total_cmp);
    l[l.len() / 2]
}

/// Checks the track's unit against adult body lengths ([`PLAUSIBLE_BODY_M`]) and rescales it
/// where they do not fit: by the unit ratio (powers of ten, inch ↔ cm, CMU units) that brings
/// the body nearest [`TYPICAL_BODY_M`], else by whatever factor makes it that long (a file in
/// an arbitrary unit, such as the rescaled salsa takes).
pub fn check_scale(track: &mut BodyTrack) -> ScaleCheck {
    let len = body_length(track);
    if PLAUSIBLE_BODY_M.contains(&len) || !len.is_finite() || len <= 0.0 {
        return ScaleCheck::AsRead { body_m: len };
    }
    let cmu = super::bvh::CMU_UNIT_M;
    let ratios = [
        1e-3,
        1e-2,
        1e-1,
        10.0,
        100.0,
        1000.0,
        2.54,
        1.0 / 2.54,
        0.254,
        1.0 / 0.254,
        cmu / 0.01,
        0.01 / cmu,
        cmu / 0.0254,
        0.0254 / cmu,
        cmu,
        1.0 / cmu,
    ];
    let best = ratios
        .iter()
        .copied()
        .filter(|r| PLAUSIBLE_BODY_M.contains(&(len * r)))
        .min_by(|a, b| {
            let d = |r: f64| (len * r / TYPICAL_BODY_M).ln().abs();
            d(*a).total_cmp(&d(*b))
        });
    let check = match best {
        Some(factor) => ScaleCheck::Rescaled {
            body_m: len,
            factor,
        },
        None => ScaleCheck::Normalised {
            body_m: len,
            factor: TYPICAL_BODY_M / len,
        },
    };
    let f = check.factor();
    for frame in &mut track.body {
        for j in frame.iter_mut() {
            *j *= f;
        }
    }
    for h in &mut track.head {
        *h *= f;
    }
    check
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
