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
    // Rigs resting in their bones' axes (ACCAD lies along +x, iClone's legs along +y) and
    // others from the newer folders, where the head's axes are learnt from the motion.
    let more = [
        "mocap/accad/male1/Male1_B3_Walk.bvh",
        "mocap/cmu-rigs/daz/07_01.bvh",
        "mocap/reactidle/genuine/003_genuine.bvh",
        "mocap/cmu-rigs/iclone-cc/002_06.bvh",
        "mocap/cmu-fbx/keijiro-unity/135_01.fbx",
    ]
    .map(|f| super::load_motion(&data(f), &Default::default()).unwrap());
    for m in [bvh, jog].into_iter().chain(more) {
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

/// Every BVH below `dir`, sorted.
fn bvh_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("bvh")) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn every_shared_bvh_of_every_naming_family_reads_as_an_adult() {
    use super::body15::{check_scale, ScaleCheck};
    let mut families = std::collections::BTreeMap::<&str, usize>::new();
    let mut failures = Vec::new();
    let files = bvh_files(&data("mocap"));
    assert!(files.len() > 150, "{} BVH files", files.len());
    for p in &files {
        let m = super::load_motion(p, &Default::default()).unwrap_or_else(|e| panic!("{e}"));
        let mut b = match extract(&m) {
            Ok(b) => b,
            Err(e) => {
                failures.push(e.to_string());
                continue;
            }
        };
        let check = check_scale(&mut b);
        *families.entry(b.profile).or_default() += 1;
        // Rigid limbs: a skeleton's bones keep their length (the ball of the foot may be a
        // mean of toes, which also keeps its distance).
        for (j, (lo, hi)) in bone_lengths(&b.body, &crate::joints::BODY_PARENTS)
            .into_iter()
            .enumerate()
        {
            // Axis Neuron writes every joint's measured translation: its bones stretch by
            // up to 40 mm.
            let tolerance = if p.ends_with("milad.bvh") { 0.05 } else { 1e-3 };
            if LIMBS.contains(&(j + 1)) && hi - lo > tolerance {
                failures.push(format!("{p:?}: bone {} varies {lo}..{hi}", j + 1));
            }
        }
        // Limbs of an adult after the scale check; the head 0.3-0.9 m from the hips.
        let mid = b.body.len() / 2;
        let f = &b.body[mid];
        let thigh = (f[7] - f[8]).norm();
        let shin = (f[8] - f[9]).norm();
        let upper_arm = (f[1] - f[2]).norm();
        let forearm = (f[2] - f[3]).norm();
        let foot = (f[9] - f[10]).norm();
        let head = (b.head[mid] - (f[7] + f[11]) / 2.0).norm();
        for (what, v, lo, hi) in [
            ("thigh", thigh, 0.28, 0.62),
            ("shin", shin, 0.25, 0.6),
            ("upper arm", upper_arm, 0.18, 0.45),
            ("forearm", forearm, 0.15, 0.4),
            ("ankle to ball", foot, 0.04, 0.25),
            ("hips to head", head, 0.3, 0.9),
        ] {
            if !(lo..hi).contains(&v) {
                failures.push(format!(
                    "{p:?} ({}): {what} {v:.3} m ({check:?})",
                    b.profile
                ));
            }
        }
        if p.to_string_lossy().contains("cmu-salsa")
            && !matches!(check, ScaleCheck::Normalised { .. })
        {
            failures.push(format!("{p:?}: {check:?}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // Every naming family of ../shared/data is told apart (the counts are DATA.md's takes).
    for (family, takes) in [
        ("blender-rigify", 14),
        ("daz", 76),
        ("reallusion-cc", 11),
        ("mocapnet-makehuman", 3),
        ("cmu-asf-names", 2),
        ("3dsmax-biped", 2),
        ("perception-neuron", 1),
        ("smpl", 2),
        ("unreal-mannequin", 1),
    ] {
        assert_eq!(families.get(family), Some(&takes), "{family}: {families:?}");
    }
}

/// A skeleton family's joints: (name, parent, offset in cm), parents first.
type Rig = Vec<(&'static str, Option<usize>, [f64; 3])>;

/// Writes a BVH of `rig` with every joint turning a little in each of `frames` frames.
fn write_bvh(rig: &Rig, frames: usize) -> String {
    fn children(rig: &Rig, i: usize) -> Vec<usize> {
        (0..rig.len()).filter(|&c| rig[c].1 == Some(i)).collect()
    }
    fn joint(rig: &Rig, i: usize, depth: usize, out: &mut String) {
        let pad = "  ".repeat(depth);
        let kw = if depth == 0 { "ROOT" } else { "JOINT" };
        let o = rig[i].2;
        out.push_str(&format!(
            "{pad}{kw} {}\n{pad}{{\n{pad}  OFFSET {} {} {}\n",
            rig[i].0, o[0], o[1], o[2]
        ));
        let ch = if depth == 0 {
            "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
        } else {
            "CHANNELS 3 Zrotation Xrotation Yrotation"
        };
        out.push_str(&format!("{pad}  {ch}\n"));
        let kids = children(rig, i);
        if kids.is_empty() {
            out.push_str(&format!(
                "{pad}  End Site\n{pad}  {{\n{pad}    OFFSET 0 -3 4\n{pad}  }}\n"
            ));
        }
        for c in kids {
            joint(rig, c, depth + 1, out);
        }
        out.push_str(&format!("{pad}}}\n"));
    }
    let mut out = String::from("HIERARCHY\n");
    joint(rig, 0, 0, &mut out);
    out.push_str(&format!(
        "MOTION\nFrames: {frames}\nFrame Time: 0.0333333\n"
    ));
    for f in 0..frames {
        let mut row = vec![format!("0 {} 0 0 0 0", 95.0 + f as f64)];
        for j in 1..rig.len() {
            let a = ((j * 7 + f * 3) % 11) as f64 - 5.0;
            row.push(format!("{a} {} {}", -a / 2.0, a / 3.0));
        }
        out.push_str(&row.join(" "));
        out.push('\n');
    }
    out
}

/// A rig of the shape tools export: `names` in this order — hips, spine, chest, neck, head,
/// then per side (left, right) clavicle, upper arm, forearm, hand, thigh, shin, foot, toe.
/// `split` gives MakeHuman's two-segment limbs (a second upper-arm/forearm/thigh/shin joint
/// named by `split`'s function of the first).
fn rig(names: &[&'static str; 21], split: Option<fn(&str) -> &'static str>) -> Rig {
    let mut r: Rig = vec![
        (names[0], None, [0.0, 95.0, 0.0]),
        (names[1], Some(0), [0.0, 10.0, 0.0]),
        (names[2], Some(1), [0.0, 20.0, 0.0]),
        (names[3], Some(2), [0.0, 25.0, 0.0]),
        (names[4], Some(3), [0.0, 10.0, 0.0]),
    ];
    for (s, sign) in [(0usize, 1.0), (1, -1.0)] {
        let n = |k: usize| names[5 + s * 8 + k];
        let mut push = |name: &'static str, parent: usize, o: [f64; 3]| {
            r.push((name, Some(parent), o));
            r.len() - 1
        };
        let clav = push(n(0), 2, [sign * 4.0, 22.0, 0.0]);
        let mut up = push(n(1), clav, [sign * 14.0, 0.0, 0.0]);
        if let Some(f) = split {
            up = push(f(n(1)), up, [sign * 14.0, 0.0, 0.0]);
        }
        let mut fore = push(n(2), up, [sign * 14.0, 0.0, 0.0]);
        if let Some(f) = split {
            fore = push(f(n(2)), fore, [sign * 13.0, 0.0, 0.0]);
        }
        push(n(3), fore, [sign * 13.0, 0.0, 0.0]);
        let mut thigh = push(n(4), 0, [sign * 9.0, -3.0, 0.0]);
        if let Some(f) = split {
            thigh = push(f(n(4)), thigh, [0.0, -21.0, 0.0]);
        }
        let mut shin = push(n(5), thigh, [0.0, -21.0, 0.0]);
        if let Some(f) = split {
            shin = push(f(n(5)), shin, [0.0, -20.0, 0.0]);
        }
        let foot = push(n(6), shin, [0.0, -20.0, 0.0]);
        push(n(7), foot, [0.0, -6.0, 14.0]);
    }
    r
}

/// Per family: the rig's names and which of them is each body-15 joint (mo2cap2 order).
/// A naming family: its name, the rig's names ([`rig`]'s order), how its limbs split, and
/// which names are body-15 (mo2cap2 order).
type Family = (
    &'static str,
    [&'static str; 21],
    Option<fn(&str) -> &'static str>,
    [&'static str; 15],
);

fn naming_families() -> Vec<Family> {
    vec![
        (
            "bandai-namco",
            [
                "Hips",
                "Spine",
                "Chest",
                "Neck",
                "Head",
                "Shoulder_L",
                "UpperArm_L",
                "LowerArm_L",
                "Hand_L",
                "UpperLeg_L",
                "LowerLeg_L",
                "Foot_L",
                "Toes_L",
                "Shoulder_R",
                "UpperArm_R",
                "LowerArm_R",
                "Hand_R",
                "UpperLeg_R",
                "LowerLeg_R",
                "Foot_R",
                "Toes_R",
            ],
            None,
            [
                "Neck",
                "UpperArm_R",
                "LowerArm_R",
                "Hand_R",
                "UpperArm_L",
                "LowerArm_L",
                "Hand_L",
                "UpperLeg_R",
                "LowerLeg_R",
                "Foot_R",
                "Toes_R",
                "UpperLeg_L",
                "LowerLeg_L",
                "Foot_L",
                "Toes_L",
            ],
        ),
        (
            "makehuman",
            [
                "root",
                "spine04",
                "spine01",
                "neck01",
                "head",
                "clavicle.L",
                "upperarm01.L",
                "lowerarm01.L",
                "wrist.L",
                "upperleg01.L",
                "lowerleg01.L",
                "foot.L",
                "toe1-1.L",
                "clavicle.R",
                "upperarm01.R",
                "lowerarm01.R",
                "wrist.R",
                "upperleg01.R",
                "lowerleg01.R",
                "foot.R",
                "toe1-1.R",
            ],
            Some(|n: &str| -> &'static str { Box::leak(n.replace("01.", "02.").into_boxed_str()) }),
            [
                "neck01",
                "upperarm01.R",
                "lowerarm01.R",
                "wrist.R",
                "upperarm01.L",
                "lowerarm01.L",
                "wrist.L",
                "upperleg01.R",
                "lowerleg01.R",
                "foot.R",
                "toe1-1.R",
                "upperleg01.L",
                "lowerleg01.L",
                "foot.L",
                "toe1-1.L",
            ],
        ),
        (
            "mixamo",
            [
                "mixamorig:Hips",
                "mixamorig:Spine",
                "mixamorig:Spine2",
                "mixamorig:Neck",
                "mixamorig:Head",
                "mixamorig:LeftShoulder",
                "mixamorig:LeftArm",
                "mixamorig:LeftForeArm",
                "mixamorig:LeftHand",
                "mixamorig:LeftUpLeg",
                "mixamorig:LeftLeg",
                "mixamorig:LeftFoot",
                "mixamorig:LeftToeBase",
                "mixamorig:RightShoulder",
                "mixamorig:RightArm",
                "mixamorig:RightForeArm",
                "mixamorig:RightHand",
                "mixamorig:RightUpLeg",
                "mixamorig:RightLeg",
                "mixamorig:RightFoot",
                "mixamorig:RightToeBase",
            ],
            None,
            [
                "mixamorig:Neck",
                "mixamorig:RightArm",
                "mixamorig:RightForeArm",
                "mixamorig:RightHand",
                "mixamorig:LeftArm",
                "mixamorig:LeftForeArm",
                "mixamorig:LeftHand",
                "mixamorig:RightUpLeg",
                "mixamorig:RightLeg",
                "mixamorig:RightFoot",
                "mixamorig:RightToeBase",
                "mixamorig:LeftUpLeg",
                "mixamorig:LeftLeg",
                "mixamorig:LeftFoot",
                "mixamorig:LeftToeBase",
            ],
        ),
        (
            "blender-rigify",
            [
                "pelvis",
                "spine",
                "spine.001",
                "neck",
                "face",
                "shoulder.L",
                "upper_arm.L",
                "forearm.L",
                "hand.L",
                "thigh.L",
                "shin.L",
                "foot.L",
                "toe.L",
                "shoulder.R",
                "upper_arm.R",
                "forearm.R",
                "hand.R",
                "thigh.R",
                "shin.R",
                "foot.R",
                "toe.R",
            ],
            None,
            [
                "neck",
                "upper_arm.R",
                "forearm.R",
                "hand.R",
                "upper_arm.L",
                "forearm.L",
                "hand.L",
                "thigh.R",
                "shin.R",
                "foot.R",
                "toe.R",
                "thigh.L",
                "shin.L",
                "foot.L",
                "toe.L",
            ],
        ),
        (
            "daz",
            [
                "hip", "abdomen", "chest", "neck", "head", "lCollar", "lShldr", "lForeArm",
                "lHand", "lThigh", "lShin", "lFoot", "lToe", "rCollar", "rShldr", "rForeArm",
                "rHand", "rThigh", "rShin", "rFoot", "rToe",
            ],
            None,
            [
                "neck", "rShldr", "rForeArm", "rHand", "lShldr", "lForeArm", "lHand", "rThigh",
                "rShin", "rFoot", "rToe", "lThigh", "lShin", "lFoot", "lToe",
            ],
        ),
        (
            "reallusion-cc",
            [
                "CC_Base_Hip",
                "CC_Base_Waist",
                "CC_Base_Spine02",
                "CC_Base_NeckTwist01",
                "CC_Base_Head",
                "CC_Base_L_Clavicle",
                "CC_Base_L_Upperarm",
                "CC_Base_L_Forearm",
                "CC_Base_L_Hand",
                "CC_Base_L_Thigh",
                "CC_Base_L_Calf",
                "CC_Base_L_Foot",
                "CC_Base_L_ToeBase",
                "CC_Base_R_Clavicle",
                "CC_Base_R_Upperarm",
                "CC_Base_R_Forearm",
                "CC_Base_R_Hand",
                "CC_Base_R_Thigh",
                "CC_Base_R_Calf",
                "CC_Base_R_Foot",
                "CC_Base_R_ToeBase",
            ],
            None,
            [
                "CC_Base_NeckTwist01",
                "CC_Base_R_Upperarm",
                "CC_Base_R_Forearm",
                "CC_Base_R_Hand",
                "CC_Base_L_Upperarm",
                "CC_Base_L_Forearm",
                "CC_Base_L_Hand",
                "CC_Base_R_Thigh",
                "CC_Base_R_Calf",
                "CC_Base_R_Foot",
                "CC_Base_R_ToeBase",
                "CC_Base_L_Thigh",
                "CC_Base_L_Calf",
                "CC_Base_L_Foot",
                "CC_Base_L_ToeBase",
            ],
        ),
        (
            "smpl",
            [
                "pelvis",
                "spine1",
                "spine3",
                "neck",
                "head",
                "left_collar",
                "left_shoulder",
                "left_elbow",
                "left_wrist",
                "left_hip",
                "left_knee",
                "left_ankle",
                "left_foot",
                "right_collar",
                "right_shoulder",
                "right_elbow",
                "right_wrist",
                "right_hip",
                "right_knee",
                "right_ankle",
                "right_foot",
            ],
            None,
            [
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
            ],
        ),
        (
            "cmu-3dsmax",
            [
                "Hips",
                "LowerBack",
                "Chest",
                "Neck",
                "Head",
                "LeftCollar",
                "LeftShoulder",
                "LeftElbow",
                "LeftWrist",
                "LeftHip",
                "LeftKnee",
                "LeftAnkle",
                "LeftToe",
                "RightCollar",
                "RightShoulder",
                "RightElbow",
                "RightWrist",
                "RightHip",
                "RightKnee",
                "RightAnkle",
                "RightToe",
            ],
            None,
            [
                "Neck",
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
        ),
    ]
}

#[test]
fn every_naming_family_maps_to_the_joints_it_names() {
    for (family, names, split, want) in naming_families() {
        let text = write_bvh(&rig(&names, split), 4);
        let path = PathBuf::from(format!("{family}.bvh"));
        let m = Bvh::parse(&path, &text)
            .unwrap_or_else(|e| panic!("{family}: {e}"))
            .to_motion(BvhUnits::Scale(0.01), family);
        let b = extract(&m).unwrap_or_else(|e| panic!("{family}: {e}"));
        for (f, frame) in b.body.iter().enumerate() {
            for (j, name) in want.iter().enumerate() {
                let i = m.names.iter().position(|n| n == name).unwrap();
                assert!(
                    (frame[j] - m.positions[f][i]).norm() < 1e-12,
                    "{family}: body-15 joint {j} is not {name}"
                );
            }
        }
    }
}

#[test]
fn a_joint_map_places_any_skeleton_and_an_unmappable_one_is_named() {
    use super::body15::{extract_with, JointMap};
    // A rig the recogniser cannot read: limbs named by number.
    let names: [&str; 21] = [
        "J0", "J1", "J2", "J3", "J4", "A0", "A1", "A2", "A3", "B0", "B1", "B2", "B3", "C0", "C1",
        "C2", "C3", "D0", "D1", "D2", "D3",
    ];
    let m = Bvh::parse(Path::new("numbered.bvh"), &write_bvh(&rig(&names, None), 3))
        .unwrap()
        .to_motion(BvhUnits::Scale(0.01), "numbered.bvh (BVH)");
    let err = extract(&m).unwrap_err().to_string();
    for needle in [
        "numbered.bvh",
        "right_elbow",
        "left_knee",
        "J0, J1",
        "--joint-map",
    ] {
        assert!(err.contains(needle), "{needle:?} not in {err}");
    }
    let toml = r#"
        neck = "J3"
        right_shoulder = "C1"
        right_elbow = "C2"
        right_wrist = "C3"
        left_shoulder = "A1"
        left_elbow = "A2"
        left_wrist = "A3"
        right_hip = "D0"
        right_knee = "D1"
        right_ankle = "D2"
        right_foot = ["D3", "D2"]
        left_hip = "B0"
        left_knee = "B1"
        left_ankle = "B2"
        left_foot = "B3"
        head = "J4"
    "#;
    let map = JointMap::from_toml("map.toml", toml).unwrap();
    let b = extract_with(&m, Some(&map)).unwrap();
    let at = |n: &str, f: usize| m.positions[f][m.names.iter().position(|x| x == n).unwrap()];
    assert!((b.body[1][3] - at("C3", 1)).norm() < 1e-12);
    assert!((b.body[2][10] - (at("D3", 2) + at("D2", 2)) / 2.0).norm() < 1e-12);
    assert!((b.head[0] - at("J4", 0)).norm() < 1e-12);
    // A map naming a joint the file lacks, and a map with a stray key, are refused by name.
    let wrong = JointMap::from_toml("map.toml", &toml.replace("\"C3\"", "\"Hand\"")).unwrap();
    assert!(extract_with(&m, Some(&wrong))
        .unwrap_err()
        .to_string()
        .contains("right_wrist"));
    let stray = JointMap::from_toml("map.toml", &format!("{toml}\nnose = \"J4\"")).unwrap_err();
    assert!(stray.to_string().contains("nose"), "{stray}");
    let short = JointMap::from_toml("map.toml", "neck = \"J3\"").unwrap_err();
    assert!(short.to_string().contains("left_foot"), "{short}");
}
