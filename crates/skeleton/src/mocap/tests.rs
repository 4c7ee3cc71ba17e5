use std::path::{Path, PathBuf};

use super::amc::Asf;
use super::body15::extract;
use super::bvh::{Bvh, BvhUnits, CMU_UNIT_M};
use super::deepmimic::Character;
use super::leap::{LeapTake, Side};
use crate::Joint;

fn data(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    assert!(
        p.exists(),
        "this test needs the shared mocap data at {p:?} (see ../shared/data/DATA.md)"
    );
    p
}

const TINY: &str = "HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT arm
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 0 0 0 90 0 0
0 0 0 0 0 0 90 90 0
";

#[test]
fn bvh_rotations_compose_in_channel_order() {
    let bvh = Bvh::parse(Path::new("tiny.bvh"), TINY).unwrap();
    assert_eq!(bvh.names(), vec!["hips", "arm", "arm_end"]);
    let m = bvh.to_motion(BvhUnits::Scale(1.0), "tiny");
    assert_eq!(m.fps, 2.0);
    // Frame 0: root at (1, 2, 3); arm rotated 90° about z: its end site (0, 1, 0) → (−1, 0, 0).
    let close = |a: Joint, b: [f64; 3]| (a - Joint::from(b)).norm() < 1e-12;
    assert!(close(m.positions[0][1], [1.0, 3.0, 3.0]));
    assert!(
        close(m.positions[0][2], [0.0, 3.0, 3.0]),
        "{:?}",
        m.positions[0][2]
    );
    // Frame 1: "Zrotation Xrotation" 90, 90 ⇒ R = Rz·Rx: Rx takes (0,1,0) to (0,0,1), Rz keeps it.
    // (The other order, Rx·Rz, would give (−1, 0, 0).)
    assert!(
        close(m.positions[1][2] - m.positions[1][1], [0.0, 0.0, 1.0]),
        "{:?}",
        m.positions[1][2]
    );
    let cm = bvh.to_motion(BvhUnits::Scale(0.01), "tiny");
    assert!(close(cm.positions[0][2], [0.0, 0.03, 0.03]));
}

#[test]
fn bvh_errors_name_the_line() {
    let bad = TINY.replace("OFFSET 0 1 0\n    CHANNELS", "OFFSET 0 x 0\n    CHANNELS");
    let err = Bvh::parse(Path::new("bad.bvh"), &bad).unwrap_err();
    assert_eq!(err.line, Some(8), "{err}");
    assert!(err.to_string().starts_with("bad.bvh:8"), "{err}");
    // A frame count far beyond the values there is a missing frame, not an allocation of
    // terabytes.
    let huge = TINY.replace("Frames: 2", "Frames: 100000000000000");
    let err = Bvh::parse(Path::new("huge.bvh"), &huge).unwrap_err();
    assert!(err.to_string().contains("frame 2"), "{err}");
    let short = TINY.replace("0 0 0 0 0 0 90 90 0\n", "0 0 0\n");
    let err = Bvh::parse(Path::new("short.bvh"), &short).unwrap_err();
    assert!(err.to_string().contains("frame 1"), "{err}");
    let long = TINY.replace("0 0 0 0 0 0 90 90 0\n", "0 0 0 0 0 0 90 90 0 7\n");
    assert!(Bvh::parse(Path::new("long.bvh"), &long)
        .unwrap_err()
        .to_string()
        .contains("more values"));
    assert!(Bvh::parse(Path::new("empty.bvh"), "").is_err());
}

fn bone_lengths(frames: &[[Joint; 15]], parents: &[usize; 15]) -> Vec<(f64, f64)> {
    (1..15)
        .map(|j| {
            let l: Vec<f64> = frames
                .iter()
                .map(|f| (f[j] - f[parents[j]]).norm())
                .collect();
            let lo = l.iter().copied().fold(f64::MAX, f64::min);
            let hi = l.iter().copied().fold(f64::MIN, f64::max);
            (lo, hi)
        })
        .collect()
}

/// mo2cap2 bones whose length a rigid skeleton keeps: the limbs (the neck–shoulder and
/// shoulder–hip "bones" of BA-MPJPE span spine joints and may stretch).
const LIMBS: [usize; 8] = [2, 3, 5, 6, 8, 9, 12, 13];

#[test]
fn cmu_bvh_3dsmax_flavour_reads_as_a_person_in_metres() {
    let bvh = Bvh::from_path(data("mocap/cmu/131_01.bvh")).unwrap();
    let m = bvh.to_motion(BvhUnits::Auto, "131_01");
    assert_eq!(m.frames(), 994);
    assert!((m.fps - 120.0).abs() < 0.01);
    assert!((m.positions[0][0] - Joint::new(5.23, 16.9002, -33.8986) * CMU_UNIT_M).norm() < 1e-9);
    let body = extract(&m).unwrap();
    assert_eq!(body.profile, "cmu-3dsmax-bvh");
    // Knee → ankle keeps the OFFSET length of LeftAnkle (2.36770, −6.50520, 0) in every frame.
    let want = (2.36770f64.hypot(6.50520)) * CMU_UNIT_M;
    for f in &body.body {
        assert!(((f[12] - f[13]).norm() - want).abs() < 1e-9);
    }
    for (j, (lo, hi)) in bone_lengths(&body.body, &crate::joints::BODY_PARENTS)
        .into_iter()
        .enumerate()
    {
        if LIMBS.contains(&(j + 1)) {
            assert!(hi - lo < 1e-9, "bone {} varies {lo}..{hi}", j + 1);
        }
    }
    // A standing adult: the head joint (the base of the skull) 1.1–1.8 m above the lower ankle.
    let f0 = &body.body[0];
    let height = body.head[0].y - f0[9].y.min(f0[13].y);
    assert!((1.1..1.8).contains(&height), "head above ankle: {height} m");
}

#[test]
fn cmu_asf_amc_and_its_bvh_conversion_agree() {
    let asf = Asf::from_path(data("mocap/cmu/01.asf")).unwrap();
    let amc = asf.read_amc(data("mocap/cmu/01_01.amc"), 120.0).unwrap();
    let bvh = Bvh::from_path(data("mocap/cmu/01_01.bvh"))
        .unwrap()
        .to_motion(BvhUnits::Auto, "01_01");
    let (a, b) = (extract(&amc).unwrap(), extract(&bvh).unwrap());
    assert_eq!(a.profile, "cmu-asf");
    assert_eq!(b.profile, "motionbuilder-bvh");
    // The BVH conversion starts with one extra frame, the rest pose.
    assert_eq!(a.body.len() + 1, b.body.len());
    // Same take, two files. The BVH conversion drops ASF's thorax bone (its Neck has OFFSET 0 0 0
    // under Spine1), so the upper body sits one thorax length lower: compare the legs relative to
    // the pelvis, the arms relative to the neck, and the neck's offset with the thorax length.
    let thorax = 2.06488 * CMU_UNIT_M;
    let (mut legs, mut arms, mut neck_gap): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for (fa, fb) in a.body.iter().zip(&b.body[1..]) {
        let (ra, rb) = ((fa[7] + fa[11]) / 2.0, (fb[7] + fb[11]) / 2.0);
        for j in 7..15 {
            legs = legs.max(((fa[j] - ra) - (fb[j] - rb)).norm());
        }
        for j in 1..7 {
            arms = arms.max(((fa[j] - fa[0]) - (fb[j] - fb[0])).norm());
        }
        neck_gap = neck_gap.max((((fa[0] - ra) - (fb[0] - rb)).norm() - thorax).abs());
    }
    eprintln!(
        "ASF/AMC vs BVH, worst: legs {:.4} mm, arms {:.4} mm, neck gap − thorax {:.4} mm",
        legs * 1e3,
        arms * 1e3,
        neck_gap * 1e3
    );
    assert!(
        legs < 1e-3 && arms < 1e-3 && neck_gap < 1e-3,
        "legs {legs}, arms {arms}, neck {neck_gap} m"
    );
}

#[test]
fn deepmimic_clips_keep_their_bone_lengths() {
    let ch = Character::from_path(data("mocap/deepmimic/char_humanoid3d.txt")).unwrap();
    let m = ch
        .read_motion(data("mocap/deepmimic/humanoid3d_jog.txt"))
        .unwrap();
    assert!((m.fps - 30.0).abs() < 0.1, "{}", m.fps);
    let body = extract(&m).unwrap();
    assert_eq!(body.profile, "deepmimic");
    for f in &body.body {
        // right_hip → right_knee is the knee's attach offset (0, −0.421546, 0).
        assert!(((f[7] - f[8]).norm() - 0.421546).abs() < 1e-9);
        assert!(((f[8] - f[9]).norm() - 0.40987).abs() < 1e-9);
    }
    // Feet touch a floor at y ≈ 0 sometime: the lowest toe over the clip is within 5 cm of 0.
    let lowest = body
        .body
        .iter()
        .flat_map(|f| [f[10].y, f[14].y])
        .fold(f64::MAX, f64::min);
    assert!(lowest.abs() < 0.05, "lowest toe at y = {lowest}");
}

#[test]
fn leap_takes_map_to_mano_hands_with_rigid_fingers() {
    let take = LeapTake::from_path(data("hands/leap/pinch.csv")).unwrap();
    let right = take.side(Side::Right);
    assert!(right.len() > 100);
    let fps = take.fps(Side::Right).unwrap();
    assert!((90.0..130.0).contains(&fps), "{fps} fps");
    // The index finger's proximal phalanx (joints 5 → 6) is rigid in Leap's hand model.
    let l: Vec<f64> = right
        .iter()
        .map(|h| (h.joints[5] - h.joints[6]).norm())
        .collect();
    let (lo, hi) = l
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    assert!(
        (0.02..0.06).contains(&lo) && hi - lo < 1e-3,
        "index proximal {lo}..{hi} m"
    );
    // The wrist sits behind the knuckles: farther from the middle tip than the middle knuckle.
    let h = &right[0].joints;
    assert!((h[0] - h[12]).norm() > (h[9] - h[12]).norm());
}

#[test]
fn leap_wrists_sit_one_palm_behind_the_middle_knuckle() {
    use super::leap::{LeapWrist, WRIST_TO_KNUCKLE};
    let finger =
        |j: &[crate::Joint; 21]| -> f64 { (10..13).map(|k| (j[k] - j[k - 1]).norm()).sum() };
    // pinch.csv has no carpal points, pinch-57fps.csv has them.
    for (file, carpal) in [("pinch.csv", false), ("pinch-57fps.csv", true)] {
        let path = data(&format!("hands/leap/{file}"));
        let text = std::fs::read_to_string(&path).unwrap();
        let new = LeapTake::from_path(&path).unwrap();
        let old = LeapTake::from_path_with(&path, LeapWrist::PalmDoubled).unwrap();
        // Row 1 of the CSV, read independently: palm and middle knuckle (columns 3–5, 39–41),
        // millimetres.
        let row: Vec<f64> = text
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .map(|c| c.parse().unwrap_or(f64::NAN))
            .collect();
        let palm = crate::Joint::new(row[3], row[4], row[5]) * 0.001;
        let knuckle = crate::Joint::new(row[39], row[40], row[41]) * 0.001;
        let (j, o) = (&new.hands[0].joints, &old.hands[0].joints);
        assert!((j[9] - knuckle).norm() < 1e-9, "{file}: column layout");
        let d = (j[0] - j[9]).norm();
        assert!(
            (d - WRIST_TO_KNUCKLE * finger(j)).abs() < 1e-9,
            "{file}: {d} m"
        );
        // A realistic palm: 70–90 mm behind the knuckle for these 88–93 mm fingers.
        assert!((0.07..0.09).contains(&d), "{file}: {d} m");
        // Along the line from the knuckle through the carpal points' mean (columns 6, 21, 36,
        // 51, 66: each finger's `carp`, where given), else through the palm point.
        let carps: Vec<crate::Joint> = [6, 21, 36, 51, 66]
            .iter()
            .map(|&c| crate::Joint::new(row[c], row[c + 1], row[c + 2]) * 0.001)
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .collect();
        assert_eq!(carps.is_empty(), !carpal, "{file}");
        let towards = if carpal {
            carps.iter().sum::<crate::Joint>() / carps.len() as f64
        } else {
            palm
        };
        let along = (j[0] - j[9])
            .normalize()
            .dot(&(towards - knuckle).normalize());
        assert!(along > 1.0 - 1e-9, "{file}: {along}");
        // The older placement, kept for old datasets: the palm doubled (about 42 mm) or the
        // carpal points' mean.
        if !carpal {
            assert!((o[0] - (palm * 2.0 - knuckle)).norm() < 1e-9);
            assert!((0.035..0.05).contains(&(o[0] - o[9]).norm()));
        }
        // Only the wrist differs.
        assert_eq!(j[1..], o[1..]);
    }
}

#[test]
fn every_shared_motion_file_reads_and_is_recognised() {
    let ch = Character::from_path(data("mocap/deepmimic/char_humanoid3d.txt")).unwrap();
    for entry in std::fs::read_dir(data("mocap/deepmimic")).unwrap() {
        let p = entry.unwrap().path();
        if p.file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("humanoid3d_")
        {
            let m = ch.read_motion(&p).unwrap_or_else(|e| panic!("{e}"));
            extract(&m).unwrap_or_else(|e| panic!("{e}"));
        }
    }
    for f in ["131_01.bvh", "131_02.bvh", "01_01.bvh"] {
        let m = Bvh::from_path(data(&format!("mocap/cmu/{f}")))
            .unwrap()
            .to_motion(BvhUnits::Auto, f);
        extract(&m).unwrap();
    }
    for entry in std::fs::read_dir(data("hands/leap")).unwrap() {
        let p = entry.unwrap().path();
        LeapTake::from_path(&p).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn heads_face_forward_and_upright_at_the_start_of_walks() {
    let bvh = Bvh::from_path(data("mocap/cmu/131_01.bvh"))
        .unwrap()
        .to_motion(BvhUnits::Auto, "131_01");
    let ch = Character::from_path(data("mocap/deepmimic/char_humanoid3d.txt")).unwrap();
    let jog = ch
        .read_motion(data("mocap/deepmimic/humanoid3d_jog.txt"))
        .unwrap();
    for m in [bvh, jog] {
        let b = extract(&m).unwrap();
        let f = &b.body[0];
        // The body's own facing from its joints: (left − right shoulder) × up.
        let facing = (f[4] - f[1]).cross(&Joint::y()).normalize();
        let fwd = b.head_forward[0];
        assert!(
            fwd.dot(&facing) > 0.7,
            "{}: head looks {fwd:?}, body faces {facing:?}",
            m.source
        );
        assert!(
            b.head_up[0].y > 0.8,
            "{}: head up {:?}",
            m.source,
            b.head_up[0]
        );
        for n in &b.palm_normal[0] {
            assert!((n.norm() - 1.0).abs() < 1e-9);
        }
    }
}
