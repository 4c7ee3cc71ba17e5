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
}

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
    })
}
