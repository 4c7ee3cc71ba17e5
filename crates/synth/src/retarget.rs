//! Direction-preserving retargeting: every bone of the source keeps its direction and takes the
//! subject's length, so the subject's bone lengths are exactly constant over a sequence; the
//! pelvis trajectory is scaled by the ratio of leg lengths, and the clip is lifted so that its
//! lowest foot contact touches the floor (y = 0) and no frame goes through it.

use egomocap_skeleton::mocap::body15::BodyTrack;
use egomocap_skeleton::Joint;

use crate::Subject;

/// A retargeted body in the world frame (Y up, floor at y = 0, metres).
#[derive(Debug, Clone, PartialEq)]
pub struct BodyPose {
    /// Body-15 in mo2cap2 order.
    pub body: [Joint; 15],
    /// Midpoint of the hips.
    pub pelvis: Joint,
    /// Skull base (the head joint the camera rig hangs from).
    pub head: Joint,
    /// Unit direction the face looks along.
    pub head_forward: Joint,
    /// Unit direction from chin to crown.
    pub head_up: Joint,
    /// Unit wrist → fingers directions (left, right).
    pub hand_axis: [Joint; 2],
    /// Unit palm normals (left, right).
    pub palm_normal: [Joint; 2],
}

/// Bones in build order: (child, parent, length of the subject) for the limbs below the
/// shoulders and hips; neck, shoulders and hips are placed first.
fn limb_lengths(s: &Subject) -> [(usize, usize, f64); 10] {
    [
        (2, 1, s.upper_arm),
        (3, 2, s.forearm),
        (5, 4, s.upper_arm),
        (6, 5, s.forearm),
        (8, 7, s.thigh),
        (9, 8, s.shin),
        (10, 9, s.foot),
        (12, 11, s.thigh),
        (13, 12, s.shin),
        (14, 13, s.foot),
    ]
}

fn dir(v: Joint, fallback: Joint) -> Joint {
    v.try_normalize(1e-12).unwrap_or(fallback)
}

/// The subject performing the track, frame by frame.
pub fn retarget(track: &BodyTrack, subject: &Subject) -> Vec<BodyPose> {
    if track.body.is_empty() {
        return Vec::new();
    }
    let down = -Joint::y();
    let src_floor = track
        .body
        .iter()
        .flat_map(|f| [f[9].y, f[10].y, f[13].y, f[14].y])
        .fold(f64::MAX, f64::min);
    let src_leg = {
        let mut l: Vec<f64> = track
            .body
            .iter()
            .map(|f| {
                ((f[7] - f[8]).norm()
                    + (f[8] - f[9]).norm()
                    + (f[11] - f[12]).norm()
                    + (f[12] - f[13]).norm())
                    / 2.0
            })
            .collect();
        l.sort_by(f64::total_cmp);
        l[l.len() / 2]
    };
    let k = (subject.thigh + subject.shin) / src_leg.max(1e-6);
    let mut poses: Vec<BodyPose> = track
        .body
        .iter()
        .enumerate()
        .map(|(f, src)| {
            let src_pelvis = (src[7] + src[11]) / 2.0;
            let pelvis = Joint::new(src_pelvis.x, src_pelvis.y - src_floor, src_pelvis.z) * k;
            let mut b = [Joint::zeros(); 15];
            let lateral = dir(src[7] - src[11], Joint::x());
            b[7] = pelvis + lateral * subject.half_hip;
            b[11] = pelvis - lateral * subject.half_hip;
            b[0] = pelvis + dir(src[0] - src_pelvis, Joint::y()) * subject.torso;
            b[1] = b[0] + dir(src[1] - src[0], lateral) * subject.clavicle;
            b[4] = b[0] + dir(src[4] - src[0], -lateral) * subject.clavicle;
            for (child, parent, len) in limb_lengths(subject) {
                b[child] = b[parent] + dir(src[child] - src[parent], down) * len;
            }
            let head = b[0] + dir(track.head[f] - src[0], Joint::y()) * subject.neck;
            BodyPose {
                body: b,
                pelvis,
                head,
                head_forward: track.head_forward[f],
                head_up: track.head_up[f],
                hand_axis: track.hand_axis[f],
                palm_normal: track.palm_normal[f],
            }
        })
        .collect();
    // Lift the clip so that its lowest sole point is on the floor.
    let toe = subject.ball_height;
    let lowest = poses
        .iter()
        .map(|p| sole_height(p, subject.ankle_height, toe))
        .fold(f64::MAX, f64::min);
    for p in &mut poses {
        let lift = Joint::new(0.0, -lowest, 0.0);
        for j in p.body.iter_mut() {
            *j += lift;
        }
        p.pelvis += lift;
        p.head += lift;
    }
    poses
}

/// Height of the lowest point of either sole: ankles carry `ankle` above it, toe balls `toe`.
pub fn sole_height(p: &BodyPose, ankle: f64, toe: f64) -> f64 {
    [
        p.body[9].y - ankle,
        p.body[13].y - ankle,
        p.body[10].y - toe,
        p.body[14].y - toe,
    ]
    .into_iter()
    .fold(f64::MAX, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{cmu_walk, deepmimic};

    fn check(track: &BodyTrack) {
        let s = Subject::average(1.62);
        let poses = retarget(track, &s);
        assert_eq!(poses.len(), track.body.len());
        let want = [
            (1, 0, s.clavicle),
            (4, 0, s.clavicle),
            (7, 11, 2.0 * s.half_hip),
            (2, 1, s.upper_arm),
            (3, 2, s.forearm),
            (8, 7, s.thigh),
            (9, 8, s.shin),
            (10, 9, s.foot),
            (14, 13, s.foot),
        ];
        let mut lowest = f64::MAX;
        for p in &poses {
            for (a, b, len) in want {
                assert!(
                    ((p.body[a] - p.body[b]).norm() - len).abs() < 1e-9,
                    "bone {a}-{b}"
                );
            }
            assert!((((p.body[7] + p.body[11]) / 2.0 - p.body[0]).norm() - s.torso).abs() < 1e-9);
            assert!(((p.head - p.body[0]).norm() - s.neck).abs() < 1e-9);
            let sole = sole_height(p, s.ankle_height, s.ball_height);
            assert!(sole > -1e-9, "a foot goes through the floor: {sole}");
            lowest = lowest.min(sole);
        }
        assert!(
            lowest.abs() < 1e-9,
            "the lowest contact touches the floor: {lowest}"
        );
        // Standing height: head joint well above the pelvis, pelvis about a leg above the floor.
        let p = &poses[0];
        assert!(
            p.head.y > p.pelvis.y + 0.4 && (0.6..1.1).contains(&p.pelvis.y),
            "{p:?}"
        );
    }

    #[test]
    fn bones_take_the_subjects_lengths_and_feet_stay_above_the_floor() {
        check(&cmu_walk());
        check(&deepmimic("jog"));
        check(&deepmimic("backflip"));
    }

    /// One take of every naming family in ../shared/data (BVH and FBX), read as a user's file
    /// is read: constant bones, feet on the floor, standing up at the start.
    #[test]
    fn a_take_of_every_naming_family_renders_with_constant_bones_and_feet_on_the_floor() {
        use egomocap_skeleton::mocap::body15::{check_scale, extract};
        use egomocap_skeleton::mocap::{load_motion, LoadOptions};
        let root =
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mocap");
        assert!(
            root.exists(),
            "this test needs ../shared/data/mocap (DATA.md)"
        );
        for (file, family) in [
            ("accad/male1/Male1_B3_Walk.bvh", "motionbuilder-bvh"),
            ("reactidle/genuine/003_genuine.bvh", "blender-rigify"),
            ("cmu-rigs/daz/07_01.bvh", "daz"),
            ("cmu-rigs/asf-names/16_01.bvh", "cmu-asf-names"),
            ("cmu-rigs/iclone-cc/002_06.bvh", "reallusion-cc"),
            ("cmu-rigs/mocapnet-hybrid/05_01.bvh", "mocapnet-makehuman"),
            ("cmu-rigs/charstudio-biped/10_01.bvh", "3dsmax-biped"),
            ("cmu-salsa/60_01_scaled.bvh", "daz"),
            ("adelaide/louise.bvh", "3dsmax-biped"),
            ("adelaide/milad.bvh", "perception-neuron"),
            (
                "converted-from-accad/Male1_A4_LookAround_mixamorig.bvh",
                "motionbuilder-bvh",
            ),
            (
                "converted-from-accad/Male1_A5_PickUpBox_ue.bvh",
                "unreal-mannequin",
            ),
            (
                "converted-from-accad/Male1_A4_LookAround_smpl_m.bvh",
                "smpl",
            ),
            (
                "converted-from-accad/Male1_A5_PickUpBox_ue_zup.fbx",
                "unreal-mannequin",
            ),
            ("cmu-fbx/keijiro-unity/135_01.fbx", "unity-humanoid"),
            ("cmu-fbx/isaacgym/07_01_cmu.fbx", "motionbuilder-bvh"),
        ] {
            let path = root.join(file);
            let m = load_motion(&path, &LoadOptions::default())
                .unwrap_or_else(|e| panic!("{file}: {e}"));
            let mut track = extract(&m).unwrap_or_else(|e| panic!("{file}: {e}"));
            assert_eq!(track.profile, family, "{file}");
            check_scale(&mut track);
            let track = crate::dataset::resample(&track, 30.0, 1.0);
            check(&track);
        }
    }
}
