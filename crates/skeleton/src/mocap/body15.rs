//! Picks the mo2cap2 body-15 joints (and the head) out of a recognised mocap skeleton.
//!
//! mo2cap2's joints are the *starts* of the upper arm, forearm, hand, thigh, shin and foot, the
//! ball of the foot, and the base of the neck. Each known skeleton names them differently:

use nalgebra::Rotation3;

use super::JointMotion;
use crate::joints::BODY_JOINTS;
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
        marker: "lhumerus",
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

/// A skeleton none of the [`PROFILES`] recognises.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{motion}: unknown skeleton (joints: {joints}); egomocap recognises CMU BVH (3ds Max or MotionBuilder naming, Mixamo too), CMU ASF/AMC and DeepMimic")]
pub struct UnknownSkeleton {
    /// The motion's source.
    pub motion: String,
    pub joints: String,
}

/// Finds the profile of `motion` and extracts body-15 and the head.
pub fn extract(motion: &JointMotion) -> Result<BodyTrack, UnknownSkeleton> {
    let unknown = || UnknownSkeleton {
        motion: motion.source.clone(),
        joints: motion.names.join(", "),
    };
    let profile = PROFILES
        .iter()
        .find(|p| {
            motion.index_of(p.marker).is_some()
                && p.body.iter().all(|n| motion.index_of(n).is_some())
        })
        .ok_or_else(unknown)?;
    let idx: Vec<usize> = profile
        .body
        .iter()
        .map(|n| motion.index_of(n).expect("checked above"))
        .collect();
    let head = motion.index_of(profile.head).ok_or_else(unknown)?;
    let hands: Vec<usize> = profile
        .hands
        .iter()
        .map(|n| motion.index_of(n))
        .collect::<Option<_>>()
        .ok_or_else(unknown)?;
    let rest: Vec<Joint> = idx.iter().map(|&i| motion.rest[i]).collect();
    // In the rest pose every joint frame is the world frame, so rest-pose directions are the
    // joints' local axes.
    let lateral = rest[4] - rest[1];
    let forward_local = lateral.cross(&UP).try_normalize(1e-9).unwrap_or(Joint::z());
    let forearm_rest =
        [(6, 5), (3, 2)].map(|(w, e)| (rest[w] - rest[e]).try_normalize(1e-9).unwrap_or(-UP));
    let palm_local = [(0, 1.0), (1, -1.0)].map(|(hand, side): (usize, f64)| {
        let forearm = forearm_rest[hand];
        if forearm.dot(&UP).abs() < 0.7 {
            // A T-pose arm: palms face down.
            (-UP - forearm * (-UP).dot(&forearm)).normalize()
        } else {
            // Arms hanging: palms face the body (towards −lateral for the left hand).
            let inward = -lateral.normalize() * side;
            (inward - forearm * inward.dot(&forearm)).normalize()
        }
    });
    Ok(BodyTrack {
        profile: profile.id,
        source: motion.source.clone(),
        fps: motion.fps,
        body: motion
            .positions
            .iter()
            .map(|f| std::array::from_fn(|j| f[idx[j]]))
            .collect(),
        head: motion.positions.iter().map(|f| f[head]).collect(),
        head_orientation: motion.orientations.iter().map(|f| f[head]).collect(),
        head_forward: motion
            .orientations
            .iter()
            .map(|f| f[head] * forward_local)
            .collect(),
        head_up: motion.orientations.iter().map(|f| f[head] * UP).collect(),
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
    })
}
