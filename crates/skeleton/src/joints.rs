//! Joint definitions: names, kinematic parents and drawing chains.

/// Joints per body (mo2cap2).
pub const BODY_JOINTS: usize = 15;
/// Joints per hand (MANO order with fingertips).
pub const HAND_JOINTS: usize = 21;
/// Body + left hand + right hand.
pub const WHOLE_BODY_JOINTS: usize = BODY_JOINTS + 2 * HAND_JOINTS;

/// Body-15 joint names in mo2cap2 order. "ankle" is renderpeople's `foot_*`, "foot" the toe ball.
pub const BODY_NAMES: [&str; BODY_JOINTS] = [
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
    "right_foot",
    "left_hip",
    "left_knee",
    "left_ankle",
    "left_foot",
];

/// Body-15 kinematic parents (the root, the neck, is its own parent). The hips hang from the
/// shoulders, as in the reference's BA-MPJPE.
pub const BODY_PARENTS: [usize; BODY_JOINTS] = [0, 0, 1, 2, 0, 4, 5, 1, 7, 8, 9, 4, 11, 12, 13];

/// Body-15 polylines for drawing (reference `mo2cap2_chain`).
pub const BODY_CHAINS: [&[usize]; 5] = [
    &[0, 1, 2, 3],
    &[0, 4, 5, 6],
    &[1, 7, 8, 9, 10],
    &[4, 11, 12, 13, 14],
    &[7, 11],
];

/// Body-15 left↔right swap: `BODY_MIRROR[i]` is the joint that `i` becomes in a mirrored body.
pub const BODY_MIRROR: [usize; BODY_JOINTS] = [0, 4, 5, 6, 1, 2, 3, 11, 12, 13, 14, 7, 8, 9, 10];

/// A body-15 pose mirrored left ↔ right in its own frame: x negated (the plane x = 0 is the
/// mirror; in the camera frame, the image's vertical centre line) and left and right joints
/// swapped ([`BODY_MIRROR`]), so that the result is again a body in mo2cap2 order.
pub fn mirror_body(pose: &[crate::Joint; BODY_JOINTS]) -> [crate::Joint; BODY_JOINTS] {
    std::array::from_fn(|i| {
        let p = pose[BODY_MIRROR[i]];
        crate::Joint::new(-p.x, p.y, p.z)
    })
}

/// Index of the right wrist in body-15 (where the right hand attaches).
pub const RIGHT_WRIST: usize = 3;
/// Index of the left wrist in body-15 (where the left hand attaches).
pub const LEFT_WRIST: usize = 6;

/// The reference's standard bone lengths in millimetres (`mean3D.mat`), indexed by child joint;
/// used by BA-MPJPE.
pub const BODY_BONE_LENGTHS_MM: [f64; BODY_JOINTS] = [
    0.0, 146.762, 220.041, 144.490, 147.745, 224.728, 147.078, 454.981, 362.099, 316.054, 157.179,
    458.426, 366.159, 317.777, 152.772,
];

/// Hand-21 joint names, MANO order: wrist, then thumb, index, middle, ring, pinky from base to tip.
pub const HAND_NAMES: [&str; HAND_JOINTS] = [
    "wrist",
    "thumb_1",
    "thumb_2",
    "thumb_3",
    "thumb_tip",
    "index_1",
    "index_2",
    "index_3",
    "index_tip",
    "middle_1",
    "middle_2",
    "middle_3",
    "middle_tip",
    "ring_1",
    "ring_2",
    "ring_3",
    "ring_tip",
    "pinky_1",
    "pinky_2",
    "pinky_3",
    "pinky_tip",
];

/// Hand-21 parents: each finger's base hangs from the wrist, every other joint from the previous one.
pub const HAND_PARENTS: [usize; HAND_JOINTS] = [
    0, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 0, 13, 14, 15, 0, 17, 18, 19,
];

/// Hand-21 polylines for drawing: one per finger, from the wrist to the tip.
pub const HAND_CHAINS: [&[usize]; 5] = [
    &[0, 1, 2, 3, 4],
    &[0, 5, 6, 7, 8],
    &[0, 9, 10, 11, 12],
    &[0, 13, 14, 15, 16],
    &[0, 17, 18, 19, 20],
];

/// First whole-body index of the left hand.
pub const WHOLE_LEFT_HAND: usize = BODY_JOINTS;
/// First whole-body index of the right hand.
pub const WHOLE_RIGHT_HAND: usize = BODY_JOINTS + HAND_JOINTS;

/// A joint set: names, parents, drawing chains.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JointSet {
    /// Short identifier: `body15`, `hand21` or `whole57`.
    pub id: &'static str,
    /// Joint names in index order.
    pub names: Vec<String>,
    /// Kinematic parent of each joint; a root is its own parent. Parents precede their children.
    pub parents: Vec<usize>,
    /// Polylines (joint indices) that draw the skeleton.
    pub chains: Vec<Vec<usize>>,
}

impl JointSet {
    /// The 15 mo2cap2 body joints.
    pub fn body15() -> Self {
        JointSet {
            id: "body15",
            names: BODY_NAMES.iter().map(|s| s.to_string()).collect(),
            parents: BODY_PARENTS.to_vec(),
            chains: BODY_CHAINS.iter().map(|c| c.to_vec()).collect(),
        }
    }

    /// The 21 MANO hand joints.
    pub fn hand21() -> Self {
        JointSet {
            id: "hand21",
            names: HAND_NAMES.iter().map(|s| s.to_string()).collect(),
            parents: HAND_PARENTS.to_vec(),
            chains: HAND_CHAINS.iter().map(|c| c.to_vec()).collect(),
        }
    }

    /// Body-15, then the left hand (15..36), then the right hand (36..57). Each hand's wrist
    /// hangs from the body's wrist on its side (a zero-length bone when the hand is attached).
    pub fn whole57() -> Self {
        let mut names: Vec<String> = BODY_NAMES.iter().map(|s| s.to_string()).collect();
        let mut parents = BODY_PARENTS.to_vec();
        let mut chains: Vec<Vec<usize>> = BODY_CHAINS.iter().map(|c| c.to_vec()).collect();
        for (side, offset, wrist) in [
            ("left", WHOLE_LEFT_HAND, LEFT_WRIST),
            ("right", WHOLE_RIGHT_HAND, RIGHT_WRIST),
        ] {
            names.extend(HAND_NAMES.iter().map(|n| format!("{side}_hand_{n}")));
            parents.extend(HAND_PARENTS.iter().enumerate().map(|(i, &p)| {
                if i == 0 {
                    wrist
                } else {
                    p + offset
                }
            }));
            chains.extend(
                HAND_CHAINS
                    .iter()
                    .map(|c| c.iter().map(|j| j + offset).collect()),
            );
        }
        JointSet {
            id: "whole57",
            names,
            parents,
            chains,
        }
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether the set has no joints.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Index of a joint by name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// `(child, parent)` pairs of every bone (roots excluded).
    pub fn bones(&self) -> Vec<(usize, usize)> {
        self.parents
            .iter()
            .enumerate()
            .filter(|&(i, &p)| i != p)
            .map(|(i, &p)| (i, p))
            .collect()
    }

    /// Every drawing segment `(a, b)` of the chains.
    pub fn segments(&self) -> Vec<(usize, usize)> {
        self.chains
            .iter()
            .flat_map(|c| c.windows(2).map(|w| (w[0], w[1])))
            .collect()
    }

    /// Length of every bone, indexed by child joint (0 for roots), in the pose's units.
    /// Panics if `pose` has a different joint count (a programming error).
    pub fn bone_lengths(&self, pose: &[crate::Joint]) -> Vec<f64> {
        assert_eq!(
            pose.len(),
            self.len(),
            "pose has {} joints, {} expects {}",
            pose.len(),
            self.id,
            self.len()
        );
        self.parents
            .iter()
            .enumerate()
            .map(|(i, &p)| (pose[i] - pose[p]).norm())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn body_definitions_match_reference_section_3_6() {
        let b = JointSet::body15();
        assert_eq!(b.len(), 15);
        assert_eq!(b.index_of("left_wrist"), Some(LEFT_WRIST));
        assert_eq!(b.index_of("right_wrist"), Some(RIGHT_WRIST));
        assert_eq!(b.names[10], "right_foot");
        assert_eq!(b.names[13], "left_ankle");
        assert_eq!(
            b.parents,
            vec![0, 0, 1, 2, 0, 4, 5, 1, 7, 8, 9, 4, 11, 12, 13]
        );
        assert_eq!(b.bones().len(), 14);
        assert_eq!(b.segments().len(), 3 + 3 + 4 + 4 + 1);
    }

    #[test]
    fn mirror_swaps_left_and_right_names() {
        for (i, &j) in BODY_MIRROR.iter().enumerate() {
            let swapped = BODY_NAMES[i]
                .replace("left", "L")
                .replace("right", "left")
                .replace('L', "right");
            assert_eq!(BODY_NAMES[j], swapped, "joint {i}");
            assert_eq!(BODY_MIRROR[j], i, "mirror is an involution");
        }
    }

    #[test]
    fn a_mirrored_body_has_its_right_shoulder_where_the_left_one_was_reflected() {
        let pose: [crate::Joint; BODY_JOINTS] = std::array::from_fn(|i| {
            crate::Joint::new(i as f64 + 0.5, 10.0 + i as f64, -(i as f64))
        });
        let m = mirror_body(&pose);
        // Joint 1 is the right shoulder, 4 the left one.
        assert_eq!(m[1], crate::Joint::new(-4.5, 14.0, -4.0));
        assert_eq!(m[4], crate::Joint::new(-1.5, 11.0, -1.0));
        // The neck stays, reflected.
        assert_eq!(m[0], crate::Joint::new(-0.5, 10.0, 0.0));
        assert_eq!(mirror_body(&m), pose);
    }

    #[test]
    fn hand_definitions_are_mano_order() {
        let h = JointSet::hand21();
        assert_eq!(h.names[0], "wrist");
        assert_eq!(h.names[4], "thumb_tip");
        assert_eq!(h.names[20], "pinky_tip");
        let roots: Vec<usize> = h.bones().iter().filter(|b| b.1 == 0).map(|b| b.0).collect();
        assert_eq!(
            roots,
            vec![1, 5, 9, 13, 17],
            "reference skeleton (0,1),(0,5),(0,9),(0,13),(0,17)"
        );
    }

    #[test]
    fn whole_body_attaches_hands_at_the_wrists() {
        let w = JointSet::whole57();
        assert_eq!(w.len(), WHOLE_BODY_JOINTS);
        assert_eq!(w.parents[WHOLE_LEFT_HAND], LEFT_WRIST);
        assert_eq!(w.parents[WHOLE_RIGHT_HAND], RIGHT_WRIST);
        assert_eq!(w.names[WHOLE_RIGHT_HAND + 8], "right_hand_index_tip");
        assert_eq!(w.parents[WHOLE_RIGHT_HAND + 8], WHOLE_RIGHT_HAND + 7);
        assert!(
            w.parents.iter().enumerate().all(|(i, &p)| p <= i),
            "parents precede children"
        );
        assert_eq!(w.chains.len(), 15);
    }
}
