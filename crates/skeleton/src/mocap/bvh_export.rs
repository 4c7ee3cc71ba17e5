//! BVH export of a whole-body motion: body-15 (mo2cap2) plus two MANO hands, fitted with a
//! skeleton of constant bone lengths and written as Biovision hierarchy text.
//!
//! **Input.** `F` frames of [`WHOLE_BODY_JOINTS`] joints (body-15, then the left hand, then the
//! right hand, [`crate::JointSet::whole57`]), metres, in some input frame, and the rotation
//! [`ExportOptions::to_world`] from that frame to the exported world. The exporter does not
//! guess the up axis: the caller states it through that rotation. The exported world is Y up,
//! the character facing +Z with its left at +X (the axes of MotionBuilder's and Blender's BVH
//! files). [`camera_to_world`] is the rotation for egomocap's camera frame (x right, y down,
//! z forward): up is the camera's −y, forward its +z, the wearer's left its −x. It is the
//! world's up only as far as the camera is level; and because the camera is worn on the head,
//! camera-frame poses are *relative to the head*: the exported body moves about a head that
//! stays still, and a turn of the head shows as the whole body turning the other way.
//!
//! **Skeleton** (names as MotionBuilder's, so that [`super::body15`] recognises it):
//!
//! - `Hips`, the root, at the pelvis: the midpoint of the hips (a joint mo2cap2 does not have);
//! - legs `LeftUpLeg` (hip) → `LeftLeg` (knee) → `LeftFoot` (ankle) → `LeftToeBase` (ball of the
//!   foot) → end site, and the same on the right;
//! - `Spine` at the pelvis → `Neck` (mo2cap2's neck) → `Head` → end site; mo2cap2 has no head, so
//!   `Head` sits [`NECK_TO_HEAD_M`] along the spine above the neck and its end site (the crown)
//!   [`HEAD_TO_CROWN_M`] above that, both turned only with the spine;
//! - arms `LeftShoulder` (the clavicle, at the neck) → `LeftArm` (shoulder) → `LeftForeArm`
//!   (elbow) → `LeftHand` (wrist);
//! - per hand, from the wrist, `LeftHandThumb1..3`, `LeftHandIndex1..3`, `LeftHandMiddle1..3`,
//!   `LeftHandRing1..3`, `LeftHandPinky1..3` (MANO joints 1–3 of each finger), each finger's
//!   tip its end site.
//!
//! 50 joints, 13 end sites. The toes' end sites lie [`TOE_END_M`] beyond the balls of the feet
//! (mo2cap2 has no toe tips; nothing is fitted to them).
//!
//! **Rest pose** (every rotation zero): a T-pose, arms along ±X with the palms down and the
//! thumbs forward, legs straight down, spine up. Bone lengths are the median over frames of each
//! bone's length. The palm is taken from the data: each finger base's place relative to the
//! wrist is the median over frames of its position in the hand's frame (below), and every finger
//! rests straight, pointing from the wrist through its base.
//!
//! **Rotations.** Joints are solved from the root outwards. Each joint turns its bone from where
//! its parent's rotation carries the rest direction to the observed direction with the minimal
//! rotation, then twists about the bone so that a second, reference direction lies where it was
//! observed:
//!
//! | joint | bone aimed at | twist reference (rest direction) |
//! |---|---|---|
//! | `Hips` | left hip (the hips' lateral axis, rest +X) | the spine, pelvis → neck (+Y) |
//! | `Spine` | neck | right → left shoulder (+X) |
//! | `*UpLeg` | knee | the shin, knee → ankle: the knee's plane (−Z: knees bend backwards) |
//! | `*Leg` | ankle | the foot, ankle → ball (+Z) |
//! | `*Arm` | elbow | the forearm: the elbow's plane (+Z: elbows bend forwards) |
//! | `*ForeArm` | wrist | pinky → index base, the width of the palm (+Z) |
//! | `*Hand` | middle finger's base | pinky → index base: the palm's plane (+Z) |
//! | finger 1, 2 | next finger joint | the next bone: the finger's curl (−Y, towards the palm) |
//! | `*Foot`, `*Shoulder`, finger 3 | ball of foot, shoulder, tip | none: minimal rotation only |
//! | `Neck`, `Head`, `*ToeBase` | — | zero rotation (nothing observed) |
//!
//! Where the reference is nearly parallel to the bone (a straight arm, leg or finger), its
//! plane is undefined; the twist then blends smoothly, below [`TWIST_BLEND_SIN`], into the twist
//! the minimal rotation alone gives, so rotations stay continuous. The bending joints' references
//! (knee, elbow, fingers) fix the bending plane but not its side, which follows the previous
//! frame: a finger straightening into hyperextension bends the other way instead of twisting by
//! a half turn. A bone is aimed from where
//! the exported skeleton has put its joint (not where the input has it), so length errors do not
//! pile up along a chain.
//!
//! **Fit error.** With constant bone lengths the exported joints cannot all lie on the input
//! joints; [`FitReport`] gives, per input joint and overall, the mean and maximum distance (mm)
//! between the exported skeleton's joints and the input's.
//!
//! **File.** `OFFSET`s and root positions in [`LengthUnit`] (centimetres by default); the root
//! has 6 channels, `Xposition Yposition Zposition Zrotation Xrotation Yrotation`, every other
//! joint 3, `Zrotation Xrotation Yrotation` (R = Rz·Rx·Ry, degrees, as [`super::bvh`] reads
//! them); the root's OFFSET is zero, so its position channels are its position. Numbers have 6
//! decimals; the frame time is 1/fps to full precision. Euler angles are unwrapped from frame to
//! frame (no ±180° jumps). Written atomically (a temporary file renamed into place).

use std::f64::consts::PI;
use std::io::Write;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

use super::axis_rotation;
use crate::joints::{BODY_NAMES, HAND_NAMES, WHOLE_BODY_JOINTS, WHOLE_LEFT_HAND, WHOLE_RIGHT_HAND};
use crate::Joint;

/// Length of the nominal neck bone, neck joint → `Head`, metres (mo2cap2 has no head joint).
pub const NECK_TO_HEAD_M: f64 = 0.10;
/// Length of the nominal head bone, `Head` → its end site (the crown), metres.
pub const HEAD_TO_CROWN_M: f64 = 0.15;
/// Length of the toes beyond the ball of the foot (each `*ToeBase`'s end site), metres.
pub const TOE_END_M: f64 = 0.04;
/// Below this sine of the angle between a bone and its twist reference, the twist blends into
/// the minimal rotation's (about 10°).
pub const TWIST_BLEND_SIN: f64 = 0.17;
/// A bone shorter than this in a frame has no direction: an error, metres (a micrometre).
pub const MIN_BONE_M: f64 = 1e-6;
/// In a body-only export ([`fit_body`]), the length of each `*Hand` joint's end site beyond
/// the wrist, metres (nominal: nothing is fitted to it).
pub const HAND_END_M: f64 = 0.08;

/// The unit of the BVH's OFFSETs and root positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LengthUnit {
    /// Centimetres (the default: MotionBuilder's and most BVH libraries' unit).
    #[default]
    Centimetres,
    /// Metres.
    Metres,
    /// Millimetres.
    Millimetres,
}

impl LengthUnit {
    /// File units per metre.
    pub fn per_metre(self) -> f64 {
        match self {
            LengthUnit::Centimetres => 100.0,
            LengthUnit::Metres => 1.0,
            LengthUnit::Millimetres => 1000.0,
        }
    }
}

/// The rotation from egomocap's camera frame (x right, y down, z forward, [`crate::Joint`]) to
/// the exported Y-up world (the wearer's left +X, up +Y, forward +Z): a half turn about the
/// camera's z axis, `(x, y, z) ↦ (−x, −y, z)`.
pub fn camera_to_world() -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::new(
        -1.0, 0.0, 0.0, //
        0.0, -1.0, 0.0, //
        0.0, 0.0, 1.0,
    ))
}

/// How to export.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOptions {
    /// Rotation from the input's frame to the exported world (Y up, facing +Z, left +X).
    pub to_world: Rotation3<f64>,
    /// Frames per second of the input (the BVH's `Frame Time` is its inverse).
    pub fps: f64,
    /// Unit of the file's lengths.
    pub unit: LengthUnit,
}

impl ExportOptions {
    /// Input in egomocap's camera frame ([`camera_to_world`]), centimetres in the file.
    pub fn camera_frame(fps: f64) -> Self {
        ExportOptions {
            to_world: camera_to_world(),
            fps,
            unit: LengthUnit::Centimetres,
        }
    }

    /// Input already in a Y-up world facing +Z with its left at +X, centimetres in the file.
    pub fn y_up(fps: f64) -> Self {
        ExportOptions {
            to_world: Rotation3::identity(),
            fps,
            unit: LengthUnit::Centimetres,
        }
    }
}

/// Why a motion could not be exported.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    /// No frames.
    #[error("the motion has no frames to export")]
    Empty,
    /// A frame rate that is not a positive number.
    #[error("frame rate {0} is not a positive, finite number of frames per second")]
    Fps(f64),
    /// A rotation to the world that is not a finite rotation.
    #[error("the rotation to the world is not a finite rotation matrix: {0}")]
    ToWorld(String),
    /// A frame that cannot be fitted (a non-finite joint, a bone of zero length).
    #[error("frame {frame}, joint {joint}: {message}")]
    Frame {
        /// 0-based frame index.
        frame: usize,
        /// The input joint (whole-body name, e.g. `left_elbow`, `right_hand_index_2`).
        joint: String,
        /// What is wrong.
        message: String,
    },
    /// The file could not be written.
    #[error("{}: {message}", .path.display())]
    Io {
        /// The file being written.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

/// The fit error of one input joint: distance between the exported skeleton's joint and the
/// input's, over frames.
#[derive(Debug, Clone, PartialEq)]
pub struct JointFitError {
    /// Whole-body name of the input joint (`left_knee`, `right_hand_thumb_tip`).
    pub name: String,
    /// Mean distance, millimetres.
    pub mean_mm: f64,
    /// Largest distance, millimetres.
    pub max_mm: f64,
    /// Frame of the largest distance.
    pub max_frame: usize,
}

/// How far the exported skeleton's joints (forward kinematics of the file's values before their
/// rounding to 6 decimals) are from the input joints. Non-zero where bone lengths vary in the
/// input, since the exported ones are constant.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// One entry per input joint, whole-body order (body-15, left hand, right hand).
    pub joints: Vec<JointFitError>,
    /// Mean over frames and joints, millimetres.
    pub mean_mm: f64,
    /// Largest over frames and joints, millimetres.
    pub max_mm: f64,
}

impl FitReport {
    /// A few lines for people: overall error, then the worst joints.
    pub fn summary(&self, worst: usize) -> String {
        let mut s = format!(
            "fit error: mean {:.2} mm, max {:.2} mm over {} joints\n",
            self.mean_mm,
            self.max_mm,
            self.joints.len()
        );
        let mut order: Vec<&JointFitError> = self.joints.iter().collect();
        order.sort_by(|a, b| b.max_mm.total_cmp(&a.max_mm));
        for j in order.into_iter().take(worst) {
            s += &format!(
                "  {:<24} mean {:7.2} mm  max {:7.2} mm (frame {})\n",
                j.name, j.mean_mm, j.max_mm, j.max_frame
            );
        }
        s
    }
}

/// Where a BVH joint sits in each frame.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    /// The midpoint of the hips.
    Pelvis,
    /// An input joint (whole-body index).
    Input(usize),
    /// Not observed: placed by its rest offset of this length (metres).
    Nominal(f64),
}

/// The rest direction of a joint's offset from its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RestDir {
    Fixed([f64; 3]),
    /// A finger base: its offset is the median of its place in the hand's frame.
    FingerBase,
    /// A bone of a finger: along the finger's base offset (`base` is the base's node).
    Finger {
        base: usize,
    },
}

/// A twist reference: the observed vector `to − from`, and where it points at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Twist {
    from: Target,
    to: Target,
    rest: [f64; 3],
    /// The reference is a bend (a knee's, an elbow's, a finger's): it fixes the bending plane
    /// but not its side, since a limb straightening past zero bends the other way in the same
    /// plane rather than twisting by a half turn. The side follows the previous frame.
    hinge: bool,
}

/// How a joint's rotation is solved.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rule {
    /// Zero local rotation.
    Zero,
    /// Aim at `child` (a node, or the end site when `None`), twist from the reference if any.
    Aim {
        child: Option<usize>,
        twist: Option<Twist>,
    },
    /// The hand's frame from the palm: middle base along the rest axis, pinky → index base in
    /// the rest +Z plane. `hand` is the whole-body index of the hand's joint 0.
    Palm { hand: usize, side: f64 },
}

#[derive(Debug, Clone)]
struct Node {
    name: String,
    parent: Option<usize>,
    target: Target,
    rest: RestDir,
    rule: Rule,
    /// The end site: where it sits and its rest direction.
    end: Option<(Target, RestDir)>,
}

/// Names of the input joints, whole-body order.
fn input_name(i: usize) -> String {
    if i < WHOLE_LEFT_HAND {
        BODY_NAMES[i].to_string()
    } else if i < WHOLE_RIGHT_HAND {
        format!("left_hand_{}", HAND_NAMES[i - WHOLE_LEFT_HAND])
    } else {
        format!("right_hand_{}", HAND_NAMES[i - WHOLE_RIGHT_HAND])
    }
}

fn target_name(t: Target) -> String {
    match t {
        Target::Pelvis => "pelvis (midpoint of the hips)".to_string(),
        Target::Input(i) => input_name(i),
        Target::Nominal(_) => "a nominal joint".to_string(),
    }
}

/// The exported skeleton, in file (depth-first) order; without `hands`, each `*Hand` is an end
/// of its arm (no fingers, an end site [`HAND_END_M`] on) and turns with its forearm.
fn skeleton(hands: bool) -> Vec<Node> {
    let mut nodes: Vec<Node> = Vec::new();
    fn add(
        nodes: &mut Vec<Node>,
        name: String,
        parent: Option<usize>,
        target: Target,
        rest: RestDir,
        rule: Rule,
    ) -> usize {
        nodes.push(Node {
            name,
            parent,
            target,
            rest,
            rule,
            end: None,
        });
        nodes.len() - 1
    }
    let aim = |child: usize, twist: Option<Twist>| Rule::Aim {
        child: Some(child),
        twist,
    };
    // Node indices are known in advance because the tree is laid out depth first: a joint's
    // first child is the next node.
    let hips = add(
        &mut nodes,
        "Hips".into(),
        None,
        Target::Pelvis,
        RestDir::Fixed([0.0; 3]),
        aim(
            1,
            Some(Twist {
                from: Target::Pelvis,
                to: Target::Input(0),
                rest: [0.0, 1.0, 0.0],
                hinge: false,
            }),
        ),
    );
    let mut ends: Vec<(usize, Target, RestDir)> = Vec::new();
    // Legs: (side name, sign of x, hip, knee, ankle, ball).
    for (side, sx, hip, knee, ankle, ball) in
        [("Left", 1.0, 11, 12, 13, 14), ("Right", -1.0, 7, 8, 9, 10)]
    {
        let up = add(
            &mut nodes,
            format!("{side}UpLeg"),
            Some(hips),
            Target::Input(hip),
            RestDir::Fixed([sx, 0.0, 0.0]),
            Rule::Zero,
        );
        let leg = add(
            &mut nodes,
            format!("{side}Leg"),
            Some(up),
            Target::Input(knee),
            RestDir::Fixed([0.0, -1.0, 0.0]),
            Rule::Zero,
        );
        let foot = add(
            &mut nodes,
            format!("{side}Foot"),
            Some(leg),
            Target::Input(ankle),
            RestDir::Fixed([0.0, -1.0, 0.0]),
            Rule::Zero,
        );
        let toe = add(
            &mut nodes,
            format!("{side}ToeBase"),
            Some(foot),
            Target::Input(ball),
            RestDir::Fixed([0.0, 0.0, 1.0]),
            Rule::Zero,
        );
        ends.push((
            toe,
            Target::Nominal(TOE_END_M),
            RestDir::Fixed([0.0, 0.0, 1.0]),
        ));
        nodes[up].rule = aim(
            leg,
            Some(Twist {
                from: Target::Input(knee),
                to: Target::Input(ankle),
                rest: [0.0, 0.0, -1.0],
                hinge: true,
            }),
        );
        nodes[leg].rule = aim(
            foot,
            Some(Twist {
                from: Target::Input(ankle),
                to: Target::Input(ball),
                rest: [0.0, 0.0, 1.0],
                hinge: false,
            }),
        );
        nodes[foot].rule = aim(toe, None);
    }
    let spine = nodes.len();
    nodes.push(Node {
        name: "Spine".into(),
        parent: Some(hips),
        target: Target::Pelvis,
        rest: RestDir::Fixed([0.0, 1.0, 0.0]),
        rule: aim(
            spine + 1,
            Some(Twist {
                from: Target::Input(1),
                to: Target::Input(4),
                rest: [1.0, 0.0, 0.0],
                hinge: false,
            }),
        ),
        end: None,
    });
    let neck = nodes.len();
    nodes.push(Node {
        name: "Neck".into(),
        parent: Some(spine),
        target: Target::Input(0),
        rest: RestDir::Fixed([0.0, 1.0, 0.0]),
        rule: Rule::Zero,
        end: None,
    });
    nodes.push(Node {
        name: "Head".into(),
        parent: Some(neck),
        target: Target::Nominal(NECK_TO_HEAD_M),
        rest: RestDir::Fixed([0.0, 1.0, 0.0]),
        rule: Rule::Zero,
        end: Some((
            Target::Nominal(HEAD_TO_CROWN_M),
            RestDir::Fixed([0.0, 1.0, 0.0]),
        )),
    });
    // Arms: (side, sign of x, shoulder, elbow, wrist, the hand's first whole-body index).
    for (side, sx, shoulder, elbow, wrist, hand) in [
        ("Left", 1.0, 4, 5, 6, WHOLE_LEFT_HAND),
        ("Right", -1.0, 1, 2, 3, WHOLE_RIGHT_HAND),
    ] {
        let lateral = RestDir::Fixed([sx, 0.0, 0.0]);
        let palm_width = |rest| Twist {
            from: Target::Input(hand + 17),
            to: Target::Input(hand + 5),
            rest,
            hinge: false,
        };
        let n = nodes.len();
        nodes.push(Node {
            name: format!("{side}Shoulder"),
            parent: Some(neck),
            target: Target::Input(0),
            rest: lateral,
            rule: aim(n + 1, None),
            end: None,
        });
        nodes.push(Node {
            name: format!("{side}Arm"),
            parent: Some(n),
            target: Target::Input(shoulder),
            rest: lateral,
            rule: aim(
                n + 2,
                Some(Twist {
                    from: Target::Input(elbow),
                    to: Target::Input(wrist),
                    rest: [0.0, 0.0, 1.0],
                    hinge: true,
                }),
            ),
            end: None,
        });
        nodes.push(Node {
            name: format!("{side}ForeArm"),
            parent: Some(n + 1),
            target: Target::Input(elbow),
            rest: lateral,
            rule: aim(n + 3, hands.then(|| palm_width([0.0, 0.0, 1.0]))),
            end: None,
        });
        let hand_node = n + 3;
        if !hands {
            nodes.push(Node {
                name: format!("{side}Hand"),
                parent: Some(n + 2),
                target: Target::Input(wrist),
                rest: lateral,
                rule: Rule::Zero,
                end: Some((Target::Nominal(HAND_END_M), lateral)),
            });
            continue;
        }
        nodes.push(Node {
            name: format!("{side}Hand"),
            parent: Some(n + 2),
            target: Target::Input(wrist),
            rest: lateral,
            rule: Rule::Palm { hand, side: sx },
            end: None,
        });
        for (f, finger) in ["Thumb", "Index", "Middle", "Ring", "Pinky"]
            .iter()
            .enumerate()
        {
            let first = hand + 1 + 4 * f;
            let base = nodes.len();
            for k in 0..3 {
                let node = base + k;
                let curl = Twist {
                    from: Target::Input(first + k + 1),
                    to: Target::Input(first + k + 2),
                    rest: [0.0, -1.0, 0.0],
                    hinge: true,
                };
                nodes.push(Node {
                    name: format!("{side}Hand{finger}{}", k + 1),
                    parent: Some(if k == 0 { hand_node } else { node - 1 }),
                    target: Target::Input(first + k),
                    rest: if k == 0 {
                        RestDir::FingerBase
                    } else {
                        RestDir::Finger { base }
                    },
                    rule: if k < 2 {
                        aim(node + 1, Some(curl))
                    } else {
                        Rule::Aim {
                            child: None,
                            twist: None,
                        }
                    },
                    end: None,
                });
            }
            nodes[base + 2].end = Some((Target::Input(first + 3), RestDir::Finger { base }));
        }
    }
    for (node, target, rest) in ends {
        nodes[node].end = Some((target, rest));
    }
    nodes
}

/// Where each input joint is in the exported skeleton: a joint (`false`) or its end site
/// (`true`). The neck is the `Neck` joint (the clavicles' joints share its place); each hand's
/// joint 0 is the body's wrist joint on its side.
fn input_points(nodes: &[Node], inputs: usize) -> Vec<(usize, bool)> {
    let mut out: Vec<Option<(usize, bool)>> = vec![None; WHOLE_BODY_JOINTS];
    for (n, node) in nodes.iter().enumerate() {
        if let Target::Input(i) = node.target {
            out[i].get_or_insert((n, false));
        }
        if let Some((Target::Input(i), _)) = node.end {
            out[i].get_or_insert((n, true));
        }
    }
    out[WHOLE_LEFT_HAND] = out[6];
    out[WHOLE_RIGHT_HAND] = out[3];
    out.into_iter()
        .take(inputs)
        .map(|p| p.expect("every input joint has a place in the skeleton"))
        .collect()
}

/// A motion fitted to the exported skeleton, ready to write.
#[derive(Debug, Clone)]
pub struct BvhExport {
    names: Vec<String>,
    parents: Vec<Option<usize>>,
    /// Rest offset of every joint from its parent, metres (the root's is zero).
    offsets: Vec<Vector3<f64>>,
    /// Rest offset of each joint's end site, metres.
    ends: Vec<Option<Vector3<f64>>>,
    /// Root (pelvis) position per frame, world, metres.
    root: Vec<Vector3<f64>>,
    /// Local rotation of every joint per frame as (Z, X, Y) degrees, R = Rz·Rx·Ry.
    angles: Vec<Vec<[f64; 3]>>,
    fps: f64,
    unit: LengthUnit,
    report: FitReport,
}

fn perp(v: &Vector3<f64>, axis: &Vector3<f64>) -> Vector3<f64> {
    v - axis * v.dot(axis)
}

/// The rotation taking the orthonormal frame of (`p0`, `r0`) to that of (`p1`, `r1`): `p0` onto
/// `p1` exactly, `r0`'s part across `p0` onto `r1`'s across `p1`. `None` when a pair is parallel.
fn align(
    p0: &Vector3<f64>,
    r0: &Vector3<f64>,
    p1: &Vector3<f64>,
    r1: &Vector3<f64>,
) -> Option<Rotation3<f64>> {
    let frame = |p: &Vector3<f64>, r: &Vector3<f64>| -> Option<Matrix3<f64>> {
        let e1 = p.try_normalize(1e-12)?;
        let e2 = perp(r, &e1).try_normalize(1e-12)?;
        Some(Matrix3::from_columns(&[e1, e2, e1.cross(&e2)]))
    };
    let (f0, f1) = (frame(p0, r0)?, frame(p1, r1)?);
    Some(Rotation3::from_matrix_unchecked(f1 * f0.transpose()))
}

/// The minimal rotation taking unit `a` to unit `b`; for opposite vectors, a half turn about
/// an axis across `a` (the part of `spare` across it, else any).
fn minimal_rotation(a: &Vector3<f64>, b: &Vector3<f64>, spare: &Vector3<f64>) -> Rotation3<f64> {
    if a.dot(b) > -1.0 + 1e-12 {
        if let Some(r) = Rotation3::rotation_between(a, b) {
            return r;
        }
    }
    let axis = perp(spare, a)
        .try_normalize(1e-9)
        .or_else(|| a.cross(&Vector3::x()).try_normalize(1e-9))
        .unwrap_or_else(|| a.cross(&Vector3::y()).normalize());
    Rotation3::from_axis_angle(&Unit::new_unchecked(axis), PI)
}

/// `R = Rz(z)·Rx(x)·Ry(y)` decomposed into degrees `[z, x, y]`.
fn zxy_degrees(r: &Rotation3<f64>) -> [f64; 3] {
    let m = r.matrix();
    // With R = Rz·Rx·Ry: R[2][1] = sin x, R[2][0] = −cos x sin y, R[2][2] = cos x cos y,
    // R[0][1] = −sin z cos x, R[1][1] = cos z cos x.
    let sx = m[(2, 1)].clamp(-1.0, 1.0);
    let x = sx.asin();
    let (z, y) = if sx.abs() < 1.0 - 1e-12 {
        ((-m[(0, 1)]).atan2(m[(1, 1)]), (-m[(2, 0)]).atan2(m[(2, 2)]))
    } else {
        // Gimbal lock (x = ±90°): only z ± y is defined; y = 0 leaves R[1][0] = sin z,
        // R[0][0] = cos z.
        (m[(1, 0)].atan2(m[(0, 0)]), 0.0)
    };
    [z.to_degrees(), x.to_degrees(), y.to_degrees()]
}

/// Of the two ZXY angle triples of a rotation, each shifted by whole turns, the nearest to
/// `prev`: keeps curves free of ±180° jumps.
fn unwrap_near(a: [f64; 3], prev: &[f64; 3]) -> [f64; 3] {
    let other = [a[0] + 180.0, 180.0 - a[1], a[2] + 180.0];
    let shift = |c: [f64; 3]| -> [f64; 3] {
        std::array::from_fn(|i| c[i] + 360.0 * ((prev[i] - c[i]) / 360.0).round())
    };
    let dist = |c: &[f64; 3]| -> f64 { (0..3).map(|i| (c[i] - prev[i]).abs()).sum() };
    let (s0, s1) = (shift(a), shift(other));
    if dist(&s1) < dist(&s0) {
        s1
    } else {
        s0
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

fn zxy_rotation(a: &[f64; 3]) -> Rotation3<f64> {
    axis_rotation(2, a[0]) * axis_rotation(0, a[1]) * axis_rotation(1, a[2])
}

/// The hand's frame in a frame of the motion: the rest hand (wrist → middle base along
/// `side`·X, pinky → index base towards +Z) turned onto the observed one.
fn palm_frame(
    p: &[Joint],
    wrist: usize,
    hand: usize,
    side: f64,
    frame: usize,
) -> Result<Rotation3<f64>, ExportError> {
    let axis = p[hand + 9] - p[wrist];
    let width = p[hand + 5] - p[hand + 17];
    align(&Vector3::new(side, 0.0, 0.0), &Vector3::z(), &axis, &width).ok_or_else(|| {
        ExportError::Frame {
            frame,
            joint: input_name(hand + 9),
            message: format!(
                "the palm has no plane: the wrist ({}) → middle-finger base and the pinky → index \
             base are {} (the hand's rotation is undefined)",
                input_name(wrist),
                if axis.norm() < MIN_BONE_M || width.norm() < MIN_BONE_M {
                    "of zero length"
                } else {
                    "parallel"
                }
            ),
        }
    })
}

/// Fits the skeleton (see the module documentation) to `poses`: `F` frames of whole-body joints
/// (body-15, left hand, right hand), metres, in the frame that `options.to_world` turns into the
/// Y-up world.
pub fn fit(
    poses: &[[Joint; WHOLE_BODY_JOINTS]],
    options: &ExportOptions,
) -> Result<BvhExport, ExportError> {
    fit_skeleton(poses, options, true)
}

/// [`fit`] for a body without hands: `F` frames of body-15 joints (mo2cap2 order), metres. The
/// skeleton is the same without the fingers: each `*Hand` joint sits at the wrist, turns with
/// its forearm (the forearm's twist is then unobserved: the minimal rotation's) and ends in an
/// end site [`HAND_END_M`] on. The report has the 15 body joints.
pub fn fit_body(
    poses: &[[Joint; crate::joints::BODY_JOINTS]],
    options: &ExportOptions,
) -> Result<BvhExport, ExportError> {
    // The hands' slots hold the wrists (finite, never read: no joint of this skeleton aims at
    // them).
    let padded: Vec<[Joint; WHOLE_BODY_JOINTS]> = poses
        .iter()
        .map(|p| {
            std::array::from_fn(|i| {
                if i < WHOLE_LEFT_HAND {
                    p[i]
                } else if i < WHOLE_RIGHT_HAND {
                    p[6]
                } else {
                    p[3]
                }
            })
        })
        .collect();
    fit_skeleton(&padded, options, false)
}

fn fit_skeleton(
    poses: &[[Joint; WHOLE_BODY_JOINTS]],
    options: &ExportOptions,
    hands: bool,
) -> Result<BvhExport, ExportError> {
    let inputs = if hands {
        WHOLE_BODY_JOINTS
    } else {
        crate::joints::BODY_JOINTS
    };
    if poses.is_empty() {
        return Err(ExportError::Empty);
    }
    if !(options.fps.is_finite() && options.fps > 0.0) {
        return Err(ExportError::Fps(options.fps));
    }
    let m = options.to_world.matrix();
    if !m.iter().all(|v| v.is_finite())
        || (m.transpose() * m - Matrix3::identity()).norm() > 1e-6
        || m.determinant() < 0.0
    {
        return Err(ExportError::ToWorld(format!("{m}")));
    }
    for (f, pose) in poses.iter().enumerate() {
        if let Some(j) = pose.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(ExportError::Frame {
                frame: f,
                joint: input_name(j),
                message: format!("not finite: {:?}", pose[j].as_slice()),
            });
        }
    }
    let world: Vec<Vec<Joint>> = poses
        .iter()
        .map(|p| p.iter().map(|j| options.to_world * j).collect())
        .collect();
    let nodes = skeleton(hands);
    let at = |t: Target, p: &[Joint]| -> Option<Joint> {
        match t {
            Target::Pelvis => Some((p[7] + p[11]) / 2.0),
            Target::Input(i) => Some(p[i]),
            Target::Nominal(_) => None,
        }
    };
    // Every aimed bone must have a direction in every frame.
    for (f, p) in world.iter().enumerate() {
        for node in &nodes {
            if let Rule::Aim { child, .. } = node.rule {
                let child_target = match child {
                    Some(c) => nodes[c].target,
                    None => node.end.expect("an end-aimed joint has an end site").0,
                };
                let (Some(a), Some(b)) = (at(node.target, p), at(child_target, p)) else {
                    continue;
                };
                let len = (b - a).norm();
                if len < MIN_BONE_M {
                    return Err(ExportError::Frame {
                        frame: f,
                        joint: target_name(child_target),
                        message: format!(
                            "the bone from {} to it is {:.3} mm long, under {} mm: its \
                             direction, and so the rotation of the BVH joint {}, is undefined",
                            target_name(node.target),
                            len * 1e3,
                            MIN_BONE_M * 1e3,
                            node.name
                        ),
                    });
                }
            }
        }
    }
    // The hands' frames, then the palm: each finger base's median place in its hand's frame.
    let mut palms: Vec<Vec<Rotation3<f64>>> = vec![Vec::new(); nodes.len()];
    for (n, node) in nodes.iter().enumerate() {
        if let (Rule::Palm { hand, side }, Target::Input(wrist)) = (node.rule, node.target) {
            palms[n] = world
                .iter()
                .enumerate()
                .map(|(f, p)| palm_frame(p, wrist, hand, side, f))
                .collect::<Result<_, _>>()?;
        }
    }
    let mut offsets: Vec<Vector3<f64>> = vec![Vector3::zeros(); nodes.len()];
    let length = |a: Target, b: Target| -> f64 {
        match b {
            Target::Nominal(l) => l,
            _ => median(
                world
                    .iter()
                    .map(|p| match (at(a, p), at(b, p)) {
                        (Some(x), Some(y)) => (y - x).norm(),
                        _ => 0.0,
                    })
                    .collect(),
            ),
        }
    };
    for n in 0..nodes.len() {
        let Some(parent) = nodes[n].parent else {
            continue;
        };
        offsets[n] = match nodes[n].rest {
            RestDir::Fixed(d) => Vector3::from(d) * length(nodes[parent].target, nodes[n].target),
            RestDir::FingerBase => {
                let (Target::Input(wrist), Target::Input(base)) =
                    (nodes[parent].target, nodes[n].target)
                else {
                    unreachable!("finger bases hang from the wrist")
                };
                let local: Vec<Vector3<f64>> = world
                    .iter()
                    .zip(&palms[parent])
                    .map(|(p, h)| h.inverse() * (p[base] - p[wrist]))
                    .collect();
                Vector3::from_fn(|i, _| median(local.iter().map(|v| v[i]).collect()))
            }
            RestDir::Finger { base } => {
                let dir = offsets[base].try_normalize(1e-12).unwrap_or(Vector3::x());
                dir * length(nodes[parent].target, nodes[n].target)
            }
        };
    }
    let rest_dir = |r: RestDir, offsets: &[Vector3<f64>]| -> Vector3<f64> {
        match r {
            RestDir::Fixed(d) => Vector3::from(d),
            RestDir::FingerBase => Vector3::x(),
            RestDir::Finger { base } => offsets[base].try_normalize(1e-12).unwrap_or(Vector3::x()),
        }
    };
    let ends: Vec<Option<Vector3<f64>>> = nodes
        .iter()
        .map(|node| {
            node.end
                .map(|(t, r)| rest_dir(r, &offsets) * length(node.target, t))
        })
        .collect();

    // Per frame: world rotations from the root out, the exported joints' positions, the local
    // rotations as angles.
    let points = input_points(&nodes, inputs);
    let mut angles: Vec<Vec<[f64; 3]>> = Vec::with_capacity(world.len());
    let mut root = Vec::with_capacity(world.len());
    let mut sum = vec![0.0; inputs];
    let mut max = vec![(0.0_f64, 0_usize); inputs];
    // Each hinge's solved reference direction (world) in the previous frame.
    let mut hinge_side: Vec<Option<Vector3<f64>>> = vec![None; nodes.len()];
    for (f, p) in world.iter().enumerate() {
        let mut rot: Vec<Rotation3<f64>> = Vec::with_capacity(nodes.len());
        let mut pos: Vec<Joint> = Vec::with_capacity(nodes.len());
        let mut frame_angles = Vec::with_capacity(nodes.len());
        for (n, node) in nodes.iter().enumerate() {
            let (parent_rot, here) = match node.parent {
                Some(q) => (rot[q], pos[q] + rot[q] * offsets[n]),
                None => (
                    Rotation3::identity(),
                    at(node.target, p).expect("observed root"),
                ),
            };
            let world_rot = match node.rule {
                Rule::Zero => parent_rot,
                Rule::Palm { .. } => palms[n][f],
                Rule::Aim { child, twist } => {
                    let (rest_p, child_target) = match child {
                        Some(c) => (offsets[c], nodes[c].target),
                        None => (
                            ends[n].expect("an end-aimed joint has an end site"),
                            node.end.expect("an end-aimed joint has an end site").0,
                        ),
                    };
                    let rest_p = rest_p.normalize();
                    let goal = at(child_target, p).expect("aimed joints are observed");
                    // Aim from where the exported joint is, so that length errors do not add
                    // up along the chain; the input's own bone where that point coincides.
                    let obs_p = (goal - here)
                        .try_normalize(MIN_BONE_M)
                        .or_else(|| {
                            (goal - at(node.target, p).expect("observed")).try_normalize(0.0)
                        })
                        .expect("checked: the bone has a length");
                    let spare = twist.map_or(Vector3::y(), |t| Vector3::from(t.rest));
                    let carried = parent_rot * rest_p;
                    let minimal =
                        minimal_rotation(&carried, &obs_p, &(parent_rot * spare)) * parent_rot;
                    match twist {
                        None => minimal,
                        Some(t) => {
                            let rest_r = Vector3::from(t.rest);
                            let fallback = perp(&(minimal * rest_r), &obs_p)
                                .try_normalize(1e-12)
                                .unwrap_or_else(|| perp(&Vector3::y(), &obs_p));
                            let mut observed = match (at(t.from, p), at(t.to, p)) {
                                (Some(a), Some(b)) => (b - a)
                                    .try_normalize(MIN_BONE_M)
                                    .map_or(Vector3::zeros(), |v| perp(&v, &obs_p)),
                                _ => Vector3::zeros(),
                            };
                            if t.hinge && observed.dot(&hinge_side[n].unwrap_or(fallback)) < 0.0 {
                                observed = -observed;
                            }
                            // Below TWIST_BLEND_SIN the reference's plane is ill defined; its
                            // weight against the fallback fades out smoothly (C¹) towards zero.
                            let s = observed.norm();
                            let w = if s < TWIST_BLEND_SIN {
                                TWIST_BLEND_SIN * (1.0 - s / TWIST_BLEND_SIN).powi(2)
                            } else {
                                0.0
                            };
                            let mut reference = observed + fallback * w;
                            if reference.norm() < 1e-9 {
                                reference = fallback;
                            }
                            let solved =
                                align(&rest_p, &rest_r, &obs_p, &reference).unwrap_or(minimal);
                            hinge_side[n] = Some(solved * rest_r);
                            solved
                        }
                    }
                }
            };
            let local = parent_rot.inverse() * world_rot;
            let mut a = zxy_degrees(&local);
            if let Some(prev) = angles.last().map(|fr: &Vec<[f64; 3]>| fr[n]) {
                a = unwrap_near(a, &prev);
            }
            // Positions from the angles as they will be written, so the report is about the
            // file, not about an intermediate.
            let world_rot = parent_rot * zxy_rotation(&a);
            frame_angles.push(a);
            rot.push(world_rot);
            pos.push(here);
        }
        root.push(pos[0]);
        for (i, &(n, end)) in points.iter().enumerate() {
            let exported = if end {
                pos[n] + rot[n] * ends[n].expect("end point has an end site")
            } else {
                pos[n]
            };
            let d = (exported - p[i]).norm() * 1e3;
            sum[i] += d;
            if d > max[i].0 {
                max[i] = (d, f);
            }
        }
        angles.push(frame_angles);
    }
    let frames = world.len() as f64;
    let joints: Vec<JointFitError> = (0..inputs)
        .map(|i| JointFitError {
            name: input_name(i),
            mean_mm: sum[i] / frames,
            max_mm: max[i].0,
            max_frame: max[i].1,
        })
        .collect();
    let report = FitReport {
        mean_mm: sum.iter().sum::<f64>() / (frames * inputs as f64),
        max_mm: joints.iter().map(|j| j.max_mm).fold(0.0, f64::max),
        joints,
    };
    Ok(BvhExport {
        names: nodes.iter().map(|n| n.name.clone()).collect(),
        parents: nodes.iter().map(|n| n.parent).collect(),
        offsets,
        ends,
        root,
        angles,
        fps: options.fps,
        unit: options.unit,
        report,
    })
}

/// A number as written: 6 decimals, no negative zero.
fn num(v: f64) -> String {
    let s = format!("{v:.6}");
    if s.trim_start_matches('-')
        .bytes()
        .all(|b| b == b'0' || b == b'.')
    {
        "0.000000".to_string()
    } else {
        s
    }
}

impl BvhExport {
    /// The fit error.
    pub fn report(&self) -> &FitReport {
        &self.report
    }

    /// Joint names in file order (end sites not included; a BVH reader names them
    /// `<joint>_end`).
    pub fn joint_names(&self) -> &[String] {
        &self.names
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.root.len()
    }

    /// The BVH text.
    pub fn to_text(&self) -> String {
        let u = self.unit.per_metre();
        let v3 = |v: &Vector3<f64>| format!("{} {} {}", num(v.x * u), num(v.y * u), num(v.z * u));
        let mut s = String::from("HIERARCHY\n");
        let children = |n: usize| -> Vec<usize> {
            (0..self.names.len())
                .filter(|&c| self.parents[c] == Some(n))
                .collect()
        };
        // Depth-first with an explicit stack of (node, depth, opened): the tree is shallow, but
        // this keeps the writer free of recursion limits and borrow juggling.
        let mut stack = vec![(0usize, 0usize, false)];
        while let Some((n, depth, opened)) = stack.pop() {
            let ind = "\t".repeat(depth);
            if opened {
                if let Some(e) = &self.ends[n] {
                    s += &format!(
                        "{ind}\tEnd Site\n{ind}\t{{\n{ind}\t\tOFFSET {}\n{ind}\t}}\n",
                        v3(e)
                    );
                }
                s += &format!("{ind}}}\n");
                continue;
            }
            let keyword = if self.parents[n].is_none() {
                "ROOT"
            } else {
                "JOINT"
            };
            s += &format!("{ind}{keyword} {}\n{ind}{{\n", self.names[n]);
            s += &format!("{ind}\tOFFSET {}\n", v3(&self.offsets[n]));
            s += &format!(
                "{ind}\tCHANNELS {}\n",
                if self.parents[n].is_none() {
                    "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
                } else {
                    "3 Zrotation Xrotation Yrotation"
                }
            );
            stack.push((n, depth, true));
            for c in children(n).into_iter().rev() {
                stack.push((c, depth + 1, false));
            }
        }
        s += &format!(
            "MOTION\nFrames: {}\nFrame Time: {}\n",
            self.frames(),
            1.0 / self.fps
        );
        for (root, angles) in self.root.iter().zip(&self.angles) {
            let mut line = v3(root);
            for a in angles {
                for v in a {
                    line.push(' ');
                    line += &num(*v);
                }
            }
            s += &line;
            s.push('\n');
        }
        s
    }

    /// Writes the BVH atomically: to a temporary file beside `path`, then renamed over it, so a
    /// reader never sees half a file.
    pub fn write(&self, path: &Path) -> Result<(), ExportError> {
        let text = self.to_text();
        // Every value is finite by construction (finite inputs, normalised directions); this
        // guards the promise that no NaN reaches a file.
        if text.contains("NaN") || text.contains("inf") {
            return Err(ExportError::Io {
                path: path.to_path_buf(),
                message: "internal error: a non-finite value in the BVH; nothing written".into(),
            });
        }
        write_atomic(path, text.as_bytes())
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    let io = |e: std::io::Error| ExportError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let name = path.file_name().ok_or_else(|| ExportError::Io {
        path: path.to_path_buf(),
        message: "not a file name".into(),
    })?;
    let tmp = path.with_file_name(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        // The temporary file may not exist (create failed); either way nothing is left behind.
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    Ok(())
}

/// [`fit`], then [`BvhExport::write`] to `path`; returns the fit error.
pub fn export(
    poses: &[[Joint; WHOLE_BODY_JOINTS]],
    options: &ExportOptions,
    path: &Path,
) -> Result<FitReport, ExportError> {
    let fitted = fit(poses, options)?;
    fitted.write(path)?;
    Ok(fitted.report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mocap::body15::extract;
    use crate::mocap::bvh::{Bvh, BvhUnits};
    use crate::mocap::JointMotion;

    type Pose = [Joint; WHOLE_BODY_JOINTS];

    /// One joint of the test's own generator: a rest offset from its parent (in the parent's
    /// frame), a local rotation about `axis` by `bias + amp·sin(phase + 2π·f/period)` radians,
    /// and the input joints it produces.
    struct Gen {
        parent: Option<usize>,
        offset: [f64; 3],
        axis: [f64; 3],
        bias: f64,
        amp: f64,
        inputs: Vec<usize>,
    }

    /// A small xorshift generator, so the noisy test is reproducible without a dependency.
    struct Rng(u64);
    impl Rng {
        /// Uniform in [−1, 1].
        fn symmetric(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// A body in a Y-up world facing +Z, left at +X, built joint by joint from rotations.
    /// Written independently of the exporter's skeleton: its pelvis, chest and palm are rigid
    /// bodies of their own, with offsets a person might have.
    fn generator() -> Vec<Gen> {
        let mut g: Vec<Gen> = Vec::new();
        let mut push = |parent: Option<usize>,
                        offset: [f64; 3],
                        axis: [f64; 3],
                        bias: f64,
                        amp: f64,
                        inputs: Vec<usize>| {
            g.push(Gen {
                parent,
                offset,
                axis,
                bias,
                amp,
                inputs,
            });
            g.len() - 1
        };
        let pelvis = push(None, [0.0; 3], [0.2, 1.0, 0.1], 0.2, 0.8, vec![]);
        for (sx, hip, knee, ankle, ball) in [(1.0, 11, 12, 13, 14), (-1.0, 7, 8, 9, 10)] {
            let h = push(
                Some(pelvis),
                [0.09 * sx, -0.04, 0.01],
                [1.0, 0.1 * sx, 0.3 * sx],
                -0.3,
                0.6 * sx,
                vec![hip],
            );
            let k = push(
                Some(h),
                [0.0, -0.42, 0.0],
                [1.0, 0.0, 0.0],
                0.7,
                0.6,
                vec![knee],
            );
            let a = push(
                Some(k),
                [0.0, -0.40, -0.01],
                [1.0, 0.0, 0.2],
                -0.2,
                0.3,
                vec![ankle],
            );
            push(
                Some(a),
                [0.0, -0.05, 0.13],
                [1.0, 0.0, 0.0],
                0.0,
                0.0,
                vec![ball],
            );
        }
        let chest = push(
            Some(pelvis),
            [0.0, -0.04, 0.01],
            [1.0, 0.3, 0.2],
            0.1,
            0.3,
            vec![],
        );
        let neck = push(
            Some(chest),
            [0.0, 0.45, 0.02],
            [0.3, 1.0, 0.0],
            0.0,
            0.2,
            vec![0],
        );
        for (sx, shoulder, elbow, wrist, hand) in [
            (1.0, 4, 5, 6, WHOLE_LEFT_HAND),
            (-1.0, 1, 2, 3, WHOLE_RIGHT_HAND),
        ] {
            let s = push(
                Some(neck),
                [0.16 * sx, -0.03, -0.01],
                [0.2, 0.5, sx],
                -0.6,
                0.9,
                vec![shoulder],
            );
            let e = push(
                Some(s),
                [0.28 * sx, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                -0.9 * sx,
                0.8,
                vec![elbow],
            );
            let w = push(
                Some(e),
                [0.25 * sx, 0.0, 0.0],
                [1.0, 0.3, 0.5],
                0.0,
                0.7,
                vec![wrist, hand],
            );
            // (base offset from the wrist, bone lengths) per finger, MANO order.
            let fingers: [([f64; 3], [f64; 3]); 5] = [
                ([0.025, -0.01, 0.025], [0.035, 0.03, 0.025]),
                ([0.09, 0.0, 0.025], [0.04, 0.025, 0.02]),
                ([0.095, 0.0, 0.0], [0.045, 0.03, 0.022]),
                ([0.09, 0.0, -0.02], [0.04, 0.028, 0.02]),
                ([0.08, 0.0, -0.038], [0.03, 0.02, 0.018]),
            ];
            for (f, (base, lengths)) in fingers.iter().enumerate() {
                let dir = Vector3::new(base[0] * sx, 0.0, base[2]).normalize();
                let first = hand + 1 + 4 * f;
                let mut parent = push(
                    Some(w),
                    [base[0] * sx, base[1], base[2]],
                    [0.0, 0.3, sx],
                    -0.3,
                    0.5,
                    vec![first],
                );
                for (k, l) in lengths.iter().enumerate() {
                    let o = dir * *l;
                    let (bias, amp) = if k < 2 { (-0.5, 0.6) } else { (0.0, 0.0) };
                    parent = push(
                        Some(parent),
                        [o.x, o.y, o.z],
                        [0.0, 0.0, sx],
                        bias,
                        amp,
                        vec![first + k + 1],
                    );
                }
            }
        }
        g
    }

    /// `frames` poses in the Y-up world; `noise_m` perturbs every bone's length, per frame,
    /// uniformly within ±noise_m.
    fn motion(frames: usize, noise_m: f64) -> Vec<Pose> {
        let gens = generator();
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        (0..frames)
            .map(|f| {
                let t = f as f64 / frames as f64 * 2.0 * PI;
                let mut pos: Vec<Joint> = Vec::new();
                let mut rot: Vec<Rotation3<f64>> = Vec::new();
                let mut pose = [Joint::zeros(); WHOLE_BODY_JOINTS];
                for (i, g) in gens.iter().enumerate() {
                    let angle = g.bias + g.amp * (t + i as f64 * 0.7).sin();
                    let local = Rotation3::from_axis_angle(
                        &Unit::new_normalize(Vector3::from(g.axis)),
                        angle,
                    );
                    let (p, r) = match g.parent {
                        None => (
                            Joint::new(0.1 * t.sin(), 1.0 + 0.05 * (2.0 * t).sin(), 0.3 * t),
                            local,
                        ),
                        Some(q) => {
                            let o = Vector3::from(g.offset);
                            let l = o.norm();
                            let o = o * ((l + noise_m * rng.symmetric()) / l);
                            (pos[q] + rot[q] * o, rot[q] * local)
                        }
                    };
                    for &j in &g.inputs {
                        pose[j] = p;
                    }
                    pos.push(p);
                    rot.push(r);
                }
                pose
            })
            .collect()
    }

    /// World → egomocap's camera frame, written out: x ↦ −x, y ↦ −y (the camera frame's y is
    /// down), z kept.
    fn to_camera(world: &[Pose]) -> Vec<Pose> {
        world
            .iter()
            .map(|p| p.map(|j| Joint::new(-j.x, -j.y, j.z)))
            .collect()
    }

    const FINGERS: [&str; 5] = ["Thumb", "Index", "Middle", "Ring", "Pinky"];

    /// The BVH name (as the reader names joints and end sites) of each input joint, whole-body
    /// order, as documented.
    fn documented_names() -> Vec<String> {
        let mut v: Vec<String> = [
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
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for side in ["Left", "Right"] {
            v.push(format!("{side}Hand"));
            for f in FINGERS {
                for k in 1..=3 {
                    v.push(format!("{side}Hand{f}{k}"));
                }
                v.push(format!("{side}Hand{f}3_end"));
            }
        }
        v
    }

    fn read_back(text: &str) -> JointMotion {
        Bvh::parse(Path::new("export.bvh"), text)
            .expect("the reader accepts the export")
            .to_motion(BvhUnits::Scale(0.01), "export.bvh")
    }

    /// Read-back distance (mm) of every input joint in every frame.
    fn distances(motion: &JointMotion, world: &[Pose]) -> Vec<Vec<f64>> {
        let idx: Vec<usize> = documented_names()
            .iter()
            .map(|n| motion.index_of(n).unwrap_or_else(|| panic!("no joint {n}")))
            .collect();
        motion
            .positions
            .iter()
            .zip(world)
            .map(|(got, want)| {
                idx.iter()
                    .zip(want)
                    .map(|(&i, w)| (got[i] - w).norm() * 1e3)
                    .collect()
            })
            .collect()
    }

    #[test]
    fn constant_bones_read_back_onto_the_joints() {
        let world = motion(60, 0.0);
        let fitted = fit(&to_camera(&world), &ExportOptions::camera_frame(30.0)).unwrap();
        let d = distances(&read_back(&fitted.to_text()), &world);
        let worst = d.iter().flatten().copied().fold(0.0, f64::max);
        assert!(worst < 1e-3, "read back {worst} mm from the joints");
        assert!(
            fitted.report().max_mm < 1e-3,
            "{}",
            fitted.report().summary(5)
        );
    }

    #[test]
    fn noisy_bones_read_back_within_the_stated_error() {
        let world = motion(80, 0.005);
        let fitted = fit(&world, &ExportOptions::y_up(30.0)).unwrap();
        let report = fitted.report();
        let d = distances(&read_back(&fitted.to_text()), &world);
        for (j, stated) in report.joints.iter().enumerate() {
            let got: Vec<f64> = d.iter().map(|f| f[j]).collect();
            let max = got.iter().copied().fold(0.0, f64::max);
            let mean = got.iter().sum::<f64>() / got.len() as f64;
            assert!(
                max <= stated.max_mm + 1.0,
                "{}: {max} mm > {stated:?}",
                stated.name
            );
            assert!(
                (mean - stated.mean_mm).abs() <= 1.0,
                "{}: mean {mean} vs {stated:?}",
                stated.name
            );
        }
        // Lengths vary by up to ±5 mm per bone, so the fit cannot be exact. Each bone is aimed
        // from the exported joint, so a joint's error is that of its own bone and of the few
        // that set its parent's frame (a fingertip's: the palm's), not the sum along its chain
        // of up to 11 bones from the root (which could reach 55 mm).
        assert!(report.mean_mm > 0.5, "{}", report.summary(5));
        assert!(report.mean_mm < 5.0, "{}", report.summary(5));
        assert!(report.max_mm < 25.0, "{}", report.summary(5));
        println!("{}", report.summary(8));
    }

    #[test]
    fn a_body_without_hands_exports_without_fingers_and_reads_back() {
        let world = motion(40, 0.0);
        let body: Vec<[Joint; crate::joints::BODY_JOINTS]> = to_camera(&world)
            .iter()
            .map(|p| std::array::from_fn(|i| p[i]))
            .collect();
        let fitted = fit_body(&body, &ExportOptions::camera_frame(30.0)).unwrap();
        assert_eq!(fitted.report().joints.len(), 15);
        assert_eq!(fitted.report().joints[3].name, "right_wrist");
        assert!(
            fitted.report().max_mm < 1e-3,
            "{}",
            fitted.report().summary(5)
        );
        assert!(!fitted.joint_names().iter().any(|n| n.contains("Thumb")));
        assert_eq!(fitted.joint_names().len(), 50 - 2 * 15);
        let motion = read_back(&fitted.to_text());
        assert!(motion.index_of("LeftHand_end").is_some());
        let names = &documented_names()[..15];
        for (f, want) in world.iter().enumerate() {
            for (j, n) in names.iter().enumerate() {
                let got = motion.positions[f][motion.index_of(n).unwrap()];
                let d = (got - want[j]).norm() * 1e3;
                assert!(d < 1e-3, "frame {f}, {n}: {d} mm");
            }
        }
        // The hand's end site lies HAND_END_M beyond the wrist, along the forearm.
        let (w, e) = (
            motion.index_of("LeftHand").unwrap(),
            motion.index_of("LeftHand_end").unwrap(),
        );
        let l = (motion.positions[0][e] - motion.positions[0][w]).norm();
        assert!((l - HAND_END_M).abs() < 1e-6, "{l}");
    }

    #[test]
    fn the_file_is_well_formed_as_documented() {
        let world = motion(25, 0.0);
        let fitted = fit(&to_camera(&world), &ExportOptions::camera_frame(25.0)).unwrap();
        let text = fitted.to_text();
        let bvh = Bvh::parse(Path::new("export.bvh"), &text).unwrap();
        let mut want: Vec<String> = vec!["Hips".into()];
        for side in ["Left", "Right"] {
            for j in ["UpLeg", "Leg", "Foot", "ToeBase"] {
                want.push(format!("{side}{j}"));
            }
            want.push(format!("{side}ToeBase_end"));
        }
        want.extend(["Spine", "Neck", "Head", "Head_end"].map(String::from));
        for side in ["Left", "Right"] {
            for j in ["Shoulder", "Arm", "ForeArm", "Hand"] {
                want.push(format!("{side}{j}"));
            }
            for f in FINGERS {
                for k in 1..=3 {
                    want.push(format!("{side}Hand{f}{k}"));
                }
                want.push(format!("{side}Hand{f}3_end"));
            }
        }
        assert_eq!(bvh.names(), want);
        assert_eq!(want.len(), 63, "50 joints and 13 end sites");
        assert!((bvh.fps() - 25.0).abs() < 1e-9);
        let m = bvh.to_motion(BvhUnits::Auto, "export.bvh");
        assert_eq!(m.frames(), 25);
        // Centimetres: the reader's unit guess (from the rest pose's height) agrees.
        assert_eq!(super::super::bvh::guess_units(&bvh.rest_pose()), 0.01);
        assert!(
            text.contains("CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
        );
        assert_eq!(
            text.matches("CHANNELS 3 Zrotation Xrotation Yrotation")
                .count(),
            49
        );
        assert!(!text.contains("NaN") && !text.contains("inf"));
        // Every motion line has 6 + 49·3 values.
        let motion_lines: Vec<&str> = text
            .lines()
            .skip_while(|l| !l.starts_with("Frame Time"))
            .skip(1)
            .collect();
        assert_eq!(motion_lines.len(), 25);
        assert!(motion_lines
            .iter()
            .all(|l| l.split_whitespace().count() == 153));
    }

    #[test]
    fn camera_frame_input_stands_up_facing_forward() {
        // In the camera frame the body hangs below the camera (y down) and the wearer's left
        // is at −x; exported, the neck is above the feet and the left side at +X.
        let world = motion(5, 0.0);
        let camera = to_camera(&world);
        assert!(
            camera[0][14].y > camera[0][0].y,
            "the test's feet are below in the camera frame"
        );
        let m = read_back(
            &fit(&camera, &ExportOptions::camera_frame(30.0))
                .unwrap()
                .to_text(),
        );
        let neck = m.index_of("Neck").unwrap();
        let toe = m.index_of("LeftToeBase").unwrap();
        let (l, r) = (
            m.index_of("LeftArm").unwrap(),
            m.index_of("RightArm").unwrap(),
        );
        for f in &m.positions {
            assert!(f[neck].y > f[toe].y + 0.5);
        }
        let rest = &m.rest;
        assert!(rest[l].x > rest[r].x + 0.2, "rest T-pose: left arm at +X");
        assert!(rest[neck].y > rest[toe].y + 1.0, "rest pose upright");
    }

    #[test]
    fn body15_recognises_the_exported_skeleton() {
        let world = motion(20, 0.0);
        let fitted = fit(&world, &ExportOptions::y_up(30.0)).unwrap();
        let track = extract(&read_back(&fitted.to_text())).unwrap();
        assert_eq!(track.profile, "motionbuilder-bvh");
        for (got, want) in track.body.iter().zip(&world) {
            for j in 0..15 {
                assert!((got[j] - want[j]).norm() < 1e-6, "joint {}", BODY_NAMES[j]);
            }
        }
    }

    #[test]
    fn a_zero_length_bone_names_the_frame_and_joint() {
        let mut world = motion(6, 0.0);
        world[3][5] = world[3][4]; // left elbow on the left shoulder
        let err = fit(&world, &ExportOptions::y_up(30.0)).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("frame 3")
                && text.contains("left_elbow")
                && text.contains("left_shoulder"),
            "{text}"
        );
        assert!(matches!(err, ExportError::Frame { frame: 3, .. }));

        let mut world = motion(6, 0.0);
        world[2][WHOLE_RIGHT_HAND + 8] = world[2][WHOLE_RIGHT_HAND + 7];
        let text = fit(&world, &ExportOptions::y_up(30.0))
            .unwrap_err()
            .to_string();
        assert!(
            text.contains("frame 2") && text.contains("right_hand_index_tip"),
            "{text}"
        );
    }

    #[test]
    fn a_nan_joint_is_refused_and_nothing_is_written() {
        let dir = std::env::temp_dir().join(format!("egomocap-bvh-export-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("nan.bvh");
        let mut world = motion(6, 0.0);
        world[4][8].y = f64::NAN;
        let err = export(&world, &ExportOptions::y_up(30.0), &path).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("frame 4") && text.contains("right_knee") && text.contains("not finite"),
            "{text}"
        );
        assert!(!path.exists());
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            0,
            "no temporary file left"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_options_are_refused() {
        let world = motion(3, 0.0);
        assert_eq!(
            fit(&[], &ExportOptions::y_up(30.0)).unwrap_err(),
            ExportError::Empty
        );
        for fps in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                fit(&world, &ExportOptions::y_up(fps)),
                Err(ExportError::Fps(_))
            ));
        }
        let mut o = ExportOptions::y_up(30.0);
        o.to_world = Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        assert!(
            matches!(fit(&world, &o), Err(ExportError::ToWorld(_))),
            "a reflection"
        );
    }

    #[test]
    fn export_writes_atomically_over_an_old_file() {
        let dir = std::env::temp_dir().join(format!("egomocap-bvh-write-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("take.bvh");
        std::fs::write(&path, "old").unwrap();
        let world = motion(4, 0.0);
        let report = export(&world, &ExportOptions::y_up(30.0), &path).unwrap();
        assert!(report.max_mm < 1e-3);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("HIERARCHY\nROOT Hips\n"));
        assert_eq!(read_back(&text).frames(), 4);
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            1,
            "only the BVH remains"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn unit_scales_offsets_and_positions() {
        let world = motion(3, 0.0);
        let mut o = ExportOptions::y_up(30.0);
        o.unit = LengthUnit::Millimetres;
        let text = fit(&world, &o).unwrap().to_text();
        let m = Bvh::parse(Path::new("mm.bvh"), &text)
            .unwrap()
            .to_motion(BvhUnits::Scale(0.001), "mm");
        let neck = m.index_of("Neck").unwrap();
        assert!((m.positions[1][neck] - world[1][0]).norm() < 1e-6);
    }

    #[test]
    fn zxy_angles_rebuild_the_rotation_even_at_gimbal_lock() {
        let mut rng = Rng(12345);
        let mut cases: Vec<Rotation3<f64>> = (0..200)
            .map(|_| {
                Rotation3::from_euler_angles(
                    PI * rng.symmetric(),
                    PI * rng.symmetric(),
                    PI * rng.symmetric(),
                )
            })
            .collect();
        // x = ±90°, written out with the reader's convention Rz·Rx·Ry.
        for x in [90.0, -90.0] {
            cases.push(axis_rotation(2, 30.0) * axis_rotation(0, x) * axis_rotation(1, -50.0));
        }
        for r in cases {
            let a = zxy_degrees(&r);
            let back = axis_rotation(2, a[0]) * axis_rotation(0, a[1]) * axis_rotation(1, a[2]);
            assert!((back.matrix() - r.matrix()).norm() < 1e-9, "{a:?}");
            // Unwrapped near an arbitrary previous triple: the same rotation, within a half
            // turn of it per angle sum.
            let prev = [400.0, 170.0, -300.0];
            let u = unwrap_near(a, &prev);
            let back = axis_rotation(2, u[0]) * axis_rotation(0, u[1]) * axis_rotation(1, u[2]);
            assert!((back.matrix() - r.matrix()).norm() < 1e-9, "{u:?}");
            assert!(
                (0..3).all(|i| (u[i] - prev[i]).abs() <= 180.0 + 1e-9),
                "{u:?}"
            );
        }
    }

    #[test]
    fn angles_have_no_jumps_between_frames() {
        // 240 frames of a smooth motion: consecutive frames differ by a few degrees, so no
        // channel may jump by more than 30° (a ±180° or 360° wrap would).
        let world = motion(240, 0.0);
        let text = fit(&world, &ExportOptions::y_up(60.0)).unwrap().to_text();
        let rows: Vec<Vec<f64>> = text
            .lines()
            .skip_while(|l| !l.starts_with("Frame Time"))
            .skip(1)
            .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
            .collect();
        for w in rows.windows(2) {
            for (c, (a, b)) in w[0].iter().zip(&w[1]).enumerate().skip(3) {
                assert!((b - a).abs() < 30.0, "channel {c}: {a} → {b}");
            }
        }
    }
}
