//! Finds the mo2cap2 body-15 joints in a skeleton of any common naming, from the joint names
//! *and* the hierarchy.
//!
//! Names alone are ambiguous across tools: `LeftShoulder` is the upper arm's start in CMU's
//! 3ds Max export and SMPL, but the clavicle in Mixamo and MotionBuilder; `shoulder.L` is the
//! clavicle in Rigify. The elbow and the knee have no such ambiguity (`ForeArm`, `lowerarm`,
//! `elbow`, `radius`, `lForeArm`, `forearm.L`; `Leg`, `knee`, `shin`, `calf`, `tibia`,
//! `lowerleg`), so the recogniser anchors each limb there and takes the shoulder (hip) as the
//! elbow's (knee's) parent, the wrist (ankle) as its child, and the ball of the foot as the
//! ankle's toe child (the mean of several toes, or the foot's end site where a rig has no
//! toes). Twist and helper joints (`ForearmTwist01`, `KneeShareBone`, MocapNET's `__` joints)
//! are stepped over; a limb split in numbered segments (MakeHuman's `upperarm01`/`upperarm02`)
//! starts at its first segment.

use super::JointMotion;
use crate::joints::{BODY_JOINTS, BODY_NAMES};

/// Which side of the body a joint name says it is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

/// A joint name taken apart: its side, its stem (lower case, no side, separators or trailing
/// numbers: `CC_Base_L_Upperarm` → `upperarm`, `spine.001` → `spine`) and what kind of joint
/// it is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NameInfo {
    pub side: Option<Side>,
    pub stem: String,
    /// A twist, share or helper joint that no body-15 joint is placed at.
    pub helper: bool,
    /// An end site (named `<parent>_end` by the readers).
    pub end_site: bool,
}

/// Tool prefixes that carry no anatomy.
const PREFIXES: [&str; 7] = [
    "cc_base_", "neo_", "bip01_", "bip01 ", "bip001 ", "def-", "rl_",
];

/// Stems that may follow a one-letter side prefix (`lThigh`, `rShldr`, `lfemur`, `relbow`).
const SIDE_PREFIXED_STEMS: [&str; 35] = [
    "thigh",
    "shin",
    "foot",
    "shldr",
    "forearm",
    "hand",
    "collar",
    "buttock",
    "femur",
    "tibia",
    "hipjoint",
    "humerus",
    "radius",
    "wrist",
    "clavicle",
    "hip",
    "knee",
    "elbow",
    "shoulder",
    "thumb",
    "index",
    "mid",
    "ring",
    "pinky",
    "fingers",
    "fingerbase",
    "toes",
    "toe",
    "upleg",
    "leg",
    "arm",
    "calf",
    "eye",
    "ankle",
    "uparm",
];

fn strip_separators(s: &str) -> &str {
    s.trim_matches(|c: char| matches!(c, '_' | '.' | '-' | ' '))
}

/// The stem of a side-free name: separators removed, trailing numbers dropped.
fn stem_of(rest: &str) -> String {
    let mut s: String = rest
        .chars()
        .filter(|c| !matches!(c, '_' | '.' | '-' | ' '))
        .collect();
    while s.ends_with(|c: char| c.is_ascii_digit()) {
        s.pop();
    }
    s
}

fn starts_with_stem(s: &str) -> bool {
    let stem = stem_of(s);
    SIDE_PREFIXED_STEMS.iter().any(|k| stem.starts_with(k))
}

/// Takes a joint name apart (see [`NameInfo`]).
pub fn parse_name(name: &str) -> NameInfo {
    let mut n = name.rsplit(':').next().unwrap_or(name);
    let end_site = n.ends_with("_end");
    if end_site {
        n = &n[..n.len() - 4];
    }
    let mut helper = n.starts_with("__");
    let mut lower = n.trim_start_matches('_').to_ascii_lowercase();
    for p in PREFIXES {
        if let Some(rest) = lower.strip_prefix(p) {
            lower = rest.to_string();
        }
    }
    let (side, rest) = split_side(&lower);
    let stem = stem_of(rest);
    helper |= ["twist", "share", "helper", "roll"]
        .iter()
        .any(|k| stem.contains(k));
    NameInfo {
        side,
        stem,
        helper,
        end_site,
    }
}

fn split_side(lower: &str) -> (Option<Side>, &str) {
    for (word, side) in [("left", Side::Left), ("right", Side::Right)] {
        if let Some(rest) = lower.strip_prefix(word) {
            return (Some(side), strip_separators(rest));
        }
    }
    for (suffixes, side) in [
        ([".l", "_l", "-l", " l", "_left", ".left"], Side::Left),
        ([".r", "_r", "-r", " r", "_right", ".right"], Side::Right),
    ] {
        for s in suffixes {
            if let Some(rest) = lower.strip_suffix(s) {
                if !rest.is_empty() {
                    return (Some(side), rest);
                }
            }
        }
    }
    for (prefix, side) in [("l", Side::Left), ("r", Side::Right)] {
        if let Some(rest) = lower.strip_prefix(prefix) {
            let after_sep = rest.strip_prefix(['_', '.', ' ']);
            if let Some(r) = after_sep {
                if !r.is_empty() {
                    return (Some(side), r);
                }
            }
            if starts_with_stem(rest) {
                return (Some(side), rest);
            }
        }
    }
    (None, lower)
}

const ELBOW_STEMS: [&str; 6] = ["forearm", "lowerarm", "elbow", "radius", "loarm", "lowarm"];
const KNEE_STEMS: [&str; 8] = [
    "leg", "knee", "shin", "calf", "tibia", "lowerleg", "loleg", "crus",
];

fn is_toe(stem: &str) -> bool {
    stem.starts_with("toe") || stem == "ball" || stem == "bigtoe"
}

/// Where each body-15 joint (mo2cap2 order) and the head were found: each body joint is the
/// mean of one or more source joints (several toes for the ball of the foot).
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    pub body: [Vec<usize>; BODY_JOINTS],
    pub head: usize,
    /// The joints whose orientation is the (left, right) hand's.
    pub hands: [usize; 2],
    /// The naming family the names look like, for reports.
    pub family: &'static str,
}

/// The body-15 joints that could not be found, by mo2cap2 name.
#[derive(Debug, Clone, PartialEq)]
pub struct NotFound {
    pub missing: Vec<&'static str>,
}

struct Tree<'a> {
    motion: &'a JointMotion,
    info: Vec<NameInfo>,
    children: Vec<Vec<usize>>,
    depth: Vec<usize>,
}

impl<'a> Tree<'a> {
    fn new(motion: &'a JointMotion) -> Self {
        let n = motion.names.len();
        let mut children = vec![Vec::new(); n];
        let mut depth = vec![0; n];
        for (i, p) in motion.parents.iter().enumerate() {
            if let Some(p) = *p {
                children[p].push(i);
                depth[i] = depth[p] + 1;
            }
        }
        Tree {
            motion,
            info: motion.names.iter().map(|n| parse_name(n)).collect(),
            children,
            depth,
        }
    }

    fn parent(&self, i: usize) -> Option<usize> {
        self.motion.parents[i]
    }

    /// The rootmost non-helper joint on `side` whose stem is one of `stems`.
    fn anchor(&self, side: Side, stems: &[&str]) -> Option<usize> {
        (0..self.info.len())
            .filter(|&i| {
                let n = &self.info[i];
                n.side == Some(side) && !n.helper && !n.end_site && stems.contains(&n.stem.as_str())
            })
            .min_by_key(|&i| self.depth[i])
    }

    /// The start of the segment above `joint`: its parent, twist joints stepped over, then up
    /// through numbered segments of one bone (`upperarm02` → `upperarm01`).
    fn segment_above(&self, joint: usize) -> Option<usize> {
        let mut p = self.parent(joint)?;
        while self.info[p].helper {
            p = self.parent(p)?;
        }
        while let Some(q) = self.parent(p) {
            if self.info[q].stem == self.info[p].stem && !self.info[q].helper {
                p = q;
            } else {
                break;
            }
        }
        Some(p)
    }

    fn real_children(&self, joint: usize) -> Vec<usize> {
        self.children[joint]
            .iter()
            .copied()
            .filter(|&c| !self.info[c].helper)
            .collect()
    }

    /// The end of `joint`'s bone: down through its numbered segments (`lowerarm01` →
    /// `lowerarm02`), then the child whose stem is in `prefer`, else its only child.
    fn segment_below(&self, joint: usize, prefer: &dyn Fn(&str) -> bool) -> Option<Vec<usize>> {
        let mut j = joint;
        loop {
            let kids = self.real_children(j);
            if let Some(&same) = kids
                .iter()
                .find(|&&c| self.info[c].stem == self.info[j].stem && !self.info[c].end_site)
            {
                j = same;
                continue;
            }
            let preferred: Vec<usize> = kids
                .iter()
                .copied()
                .filter(|&c| !self.info[c].end_site && prefer(&self.info[c].stem))
                .collect();
            return match (preferred.len(), kids.len()) {
                (n, _) if n > 0 => Some(preferred),
                (_, 1) => Some(kids),
                _ => None,
            };
        }
    }

    fn family(&self) -> &'static str {
        let names = &self.motion.names;
        let has = |s: &str| names.iter().any(|n| n.contains(s));
        let has_ci = |s: &str| names.iter().any(|n| n.eq_ignore_ascii_case(s));
        if has("mixamorig") {
            "mixamo"
        } else if has("CC_Base_") {
            "reallusion-cc"
        } else if has("Neo_") {
            "unity-humanoid"
        } else if has("upper_arm.") {
            "blender-rigify"
        } else if has("upperarm01") {
            "makehuman"
        } else if has("UpperArm_L") {
            "bandai-namco"
        } else if has("upperarm_l") {
            "unreal-mannequin"
        } else if has("left_hip") {
            "smpl"
        } else if has("lShldr") || has("rShldr") {
            "daz"
        } else if has_ci("lfemur") {
            "cmu-asf-names"
        } else if has("finger2-1") {
            "mocapnet-makehuman"
        } else if has("InHandIndex") {
            "perception-neuron"
        } else if has("LeftUpLeg") {
            "motionbuilder"
        } else if has("LeftElbow") {
            "3dsmax-biped"
        } else {
            "generic"
        }
    }
}

/// Finds body-15, the head and the hand joints in `motion` (see the module notes).
pub fn find_body(motion: &JointMotion) -> Result<Found, NotFound> {
    let t = Tree::new(motion);
    let mut body: [Option<Vec<usize>>; BODY_JOINTS] = Default::default();
    let is_wrist = |s: &str| s == "wrist" || s == "hand";
    let is_ankle = |s: &str| s == "ankle" || s == "foot";
    // (side, shoulder/hip, elbow/knee, wrist/ankle, foot ball) in mo2cap2 indices.
    let arms = [(Side::Right, 1, 2, 3), (Side::Left, 4, 5, 6)];
    let mut hands = [None, None];
    for (side, s, e, w) in arms {
        if let Some(elbow) = t.anchor(side, &ELBOW_STEMS) {
            body[e] = Some(vec![elbow]);
            body[s] = t.segment_above(elbow).map(|j| vec![j]);
            let wrist = t.segment_below(elbow, &|st| is_wrist(st)).and_then(|ws| {
                // A wrist with the hand as its child (ASF names: `lwrist` → `lhand`) beats
                // the hand itself.
                ws.iter()
                    .copied()
                    .find(|&i| t.info[i].stem == "wrist")
                    .or(ws.first().copied())
            });
            body[w] = wrist.map(|j| vec![j]);
            hands[if side == Side::Left { 0 } else { 1 }] = wrist;
        }
    }
    let legs = [(Side::Right, 7, 8, 9, 10), (Side::Left, 11, 12, 13, 14)];
    for (side, h, k, a, f) in legs {
        if let Some(knee) = t.anchor(side, &KNEE_STEMS) {
            body[k] = Some(vec![knee]);
            body[h] = t.segment_above(knee).map(|j| vec![j]);
            let ankle = t
                .segment_below(knee, &|s| is_ankle(s))
                .and_then(|v| v.first().copied());
            body[a] = ankle.map(|j| vec![j]);
            body[f] = ankle.and_then(|a| t.segment_below(a, &is_toe));
        }
    }
    let neck = (0..t.info.len())
        .filter(|&i| {
            let n = &t.info[i];
            n.side.is_none() && !n.end_site && n.stem.contains("neck")
        })
        .min_by_key(|&i| t.depth[i]);
    body[0] = neck.map(|j| vec![j]);
    let head = (0..t.info.len())
        .filter(|&i| {
            let n = &t.info[i];
            n.side.is_none() && !n.end_site && matches!(n.stem.as_str(), "head" | "skull" | "face")
        })
        .min_by_key(|&i| t.depth[i])
        .or(neck);
    let missing: Vec<&'static str> = body
        .iter()
        .zip(BODY_NAMES)
        .filter(|(b, _)| b.is_none())
        .map(|(_, n)| n)
        .collect();
    match (missing.is_empty(), head, hands) {
        (true, Some(head), [Some(l), Some(r)]) => Ok(Found {
            body: body.map(|b| b.expect("none missing")),
            head,
            hands: [l, r],
            family: t.family(),
        }),
        _ => Err(NotFound { missing }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_of_every_family_come_apart() {
        let cases = [
            ("mixamorig:LeftForeArm", Some(Side::Left), "forearm"),
            ("CC_Base_R_Upperarm", Some(Side::Right), "upperarm"),
            ("upper_arm.L", Some(Side::Left), "upperarm"),
            ("shin.R", Some(Side::Right), "shin"),
            ("rShldr", Some(Side::Right), "shldr"),
            ("lThigh", Some(Side::Left), "thigh"),
            ("upperarm01.L", Some(Side::Left), "upperarm"),
            ("left_hip", Some(Side::Left), "hip"),
            ("UpperArm_L", Some(Side::Left), "upperarm"),
            ("lowerarm_l", Some(Side::Left), "lowerarm"),
            ("lfemur", Some(Side::Left), "femur"),
            ("relbow", Some(Side::Right), "elbow"),
            ("Neo_RightUpLeg", Some(Side::Right), "upleg"),
            ("lowerneck", None, "lowerneck"),
            ("lowerback", None, "lowerback"),
            ("spine.001", None, "spine"),
            ("neck_01", None, "neck"),
            ("Hips", None, "hips"),
        ];
        for (name, side, stem) in cases {
            let n = parse_name(name);
            assert_eq!((n.side, n.stem.as_str()), (side, stem), "{name}");
            assert!(!n.helper && !n.end_site, "{name}");
        }
        assert!(parse_name("CC_Base_L_ForearmTwist01").helper);
        assert!(parse_name("CC_Base_L_KneeShareBone").helper);
        assert!(parse_name("__metacarpal3.r").helper);
        let end = parse_name("foot.L_end");
        assert!(end.end_site && end.side == Some(Side::Left) && end.stem == "foot");
    }
}
