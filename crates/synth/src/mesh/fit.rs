//! Posing the MakeHuman rig from the generator's motion: per-bone rotations that put the rig's
//! label points (body-15, both hand-21) on a frame's joints.
//!
//! Everything here is in MakeHuman's units and axes (decimetres, +Y up, the body facing +Z, its
//! left at +X); the frame's world joints (metres, floor at y = 0) come in through
//! [`to_mh`]. The solve works on *world deltas*: `G_b` is the rotation that takes bone `b`'s rest
//! orientation to its posed one (mesh axes), `G_b = G_parent · Λ_b`, and the rig's local
//! rotation (in the bone's rest frame, as [`egomocap_bodymodel::Pose`] wants it) is
//! `q_b = B_b⁻¹ · Λ_b · B_b`. A bone's posed head is its parent's posed head plus
//! `G_parent · (rest head − parent's rest head)`.
//!
//! In order: the root (pelvis) from the hips (exact) and the neck's direction; the upper body
//! turned as the frame's shoulder line and neck direction are, the turn shared by the five
//! spine bones; the neck bones so the skull base is in the frame's direction from the neck; the
//! head from `head_forward` / `head_up`; each limb along the frame's directions from the rig's
//! own shoulder or hip (upper bone swung, then turned about itself so the elbow or knee bends in
//! the frame's plane, lower bone swung); the hand's turn shared between `lowerarm02` and
//! `wrist`; the metacarpals and finger bones along the frame's. Bones without a target
//! (`upperarm02`, `lowerleg02`, clavicles, toes, face, breasts, `pelvis.*`) stay at rest
//! relative to their parent.
//!
//! Only the hips (and so the legs, whose lengths are the rig's in a [`crate::Subject`] from
//! [`crate::Subject::from_rest_labels`]) land exactly on the frame's joints: the neck and
//! shoulders of the motion sources are not at the rig's anatomical places (a mocap "neck" is
//! often below the shoulder line, the rig's `neck01` is above it), so the rig keeps its own
//! upper-body shape; a bent arm reaches the frame's wrist from the rig's shoulder (hands at a
//! desk or at the face stay there), a straight one keeps its direction (reaching the frame's
//! wrist from the rig's lower shoulder would bend every hanging arm: [`arm_targets`]); the
//! head and fingers follow the frame's *directions*. Props are placed from the relabelled
//! frames.
//! The frame's labels then become the rig's points ([`super::relabel`]), and the camera hangs
//! from the rig's head.

use egomocap_bodymodel::{Pose, RestSkeleton, Rig};
use egomocap_skeleton::Joint;
use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};

use crate::retarget::BodyPose;

/// Bones of one side (`.R` or `.L`).
#[derive(Debug, Clone)]
pub struct SideBones {
    pub clavicle: usize,
    pub shoulder: usize,
    pub upperarm: [usize; 2],
    pub lowerarm: [usize; 2],
    pub wrist: usize,
    /// `metacarpal1` … `metacarpal4` (index … little finger).
    pub metacarpal: [usize; 4],
    /// `finger{k}-{1,2,3}`, thumb first.
    pub finger: [[usize; 3]; 5],
    pub upperleg: [usize; 2],
    pub lowerleg: [usize; 2],
    pub foot: usize,
    /// `toe{k}-1`: their heads' mean is the ball of the foot.
    pub toes: [usize; 5],
}

/// The rig's bones the solve drives.
#[derive(Debug, Clone)]
pub struct RigBones {
    pub root: usize,
    /// `spine05` (lowest) … `spine01`.
    pub spine: [usize; 5],
    /// `neck01` … `neck03`.
    pub neck: [usize; 3],
    pub head: usize,
    /// Right (`.R`, x < 0), left (`.L`).
    pub sides: [SideBones; 2],
}

impl RigBones {
    /// Finds the bones by name; the error names the missing bone.
    pub fn find(rig: &Rig) -> Result<RigBones, String> {
        let b = |n: String| {
            rig.bone(&n)
                .ok_or_else(|| format!("the rig has no bone `{n}`"))
        };
        let side = |s: &str| -> Result<SideBones, String> {
            let f = |n: &str| b(format!("{n}.{s}"));
            Ok(SideBones {
                clavicle: f("clavicle")?,
                shoulder: f("shoulder01")?,
                upperarm: [f("upperarm01")?, f("upperarm02")?],
                lowerarm: [f("lowerarm01")?, f("lowerarm02")?],
                wrist: f("wrist")?,
                metacarpal: [
                    f("metacarpal1")?,
                    f("metacarpal2")?,
                    f("metacarpal3")?,
                    f("metacarpal4")?,
                ],
                finger: {
                    let mut out = [[0; 3]; 5];
                    for (k, o) in out.iter_mut().enumerate() {
                        for (j, x) in o.iter_mut().enumerate() {
                            *x = f(&format!("finger{}-{}", k + 1, j + 1))?;
                        }
                    }
                    out
                },
                upperleg: [f("upperleg01")?, f("upperleg02")?],
                lowerleg: [f("lowerleg01")?, f("lowerleg02")?],
                foot: f("foot")?,
                toes: {
                    let mut out = [0; 5];
                    for (k, o) in out.iter_mut().enumerate() {
                        *o = f(&format!("toe{}-1", k + 1))?;
                    }
                    out
                },
            })
        };
        Ok(RigBones {
            root: b("root".into())?,
            spine: [
                b("spine05".into())?,
                b("spine04".into())?,
                b("spine03".into())?,
                b("spine02".into())?,
                b("spine01".into())?,
            ],
            neck: [
                b("neck01".into())?,
                b("neck02".into())?,
                b("neck03".into())?,
            ],
            head: b("head".into())?,
            sides: [side("R")?, side("L")?],
        })
    }
}

/// A world point (metres, floor at y = 0) in MakeHuman's axes and units for a subject whose rest
/// soles are at `ground_y_dm` (the inverse of `egomocap_bodymodel::labels::mh_to_world_m`).
pub fn to_mh(p: &Joint, ground_y_dm: f64) -> Vector3<f64> {
    Vector3::new(10.0 * p.x, 10.0 * p.y + ground_y_dm, 10.0 * p.z)
}

/// The rotation taking the orthonormalised frame of `(a0, b0)` (first axis exact, the second
/// made orthogonal to it) to that of `(a, b)`. Falls back to the swing of `a0` onto `a` when
/// either pair is (nearly) parallel.
pub fn frame_map(
    a0: &Vector3<f64>,
    b0: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
) -> UnitQuaternion<f64> {
    let frame = |a: &Vector3<f64>, b: &Vector3<f64>| -> Option<Matrix3<f64>> {
        let x = a.try_normalize(1e-12)?;
        let y = (b - x * b.dot(&x)).try_normalize(1e-9)?;
        Some(Matrix3::from_columns(&[x, y, x.cross(&y)]))
    };
    match (frame(a0, b0), frame(a, b)) {
        (Some(m0), Some(m)) => UnitQuaternion::from_rotation_matrix(
            &Rotation3::from_matrix_unchecked(m * m0.transpose()),
        ),
        _ => swing(a0, a),
    }
}

/// The smallest rotation taking direction `from` to direction `to` (identity for zero vectors;
/// a half turn about an orthogonal axis when they are opposite).
pub fn swing(from: &Vector3<f64>, to: &Vector3<f64>) -> UnitQuaternion<f64> {
    if let Some(q) = UnitQuaternion::rotation_between(from, to) {
        return q;
    }
    let Some(f) = from.try_normalize(1e-12) else {
        return UnitQuaternion::identity();
    };
    if to.norm() < 1e-12 {
        return UnitQuaternion::identity();
    }
    // Opposite: any axis orthogonal to `from`.
    let other = if f.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    UnitQuaternion::from_axis_angle(&Unit::new_normalize(f.cross(&other)), std::f64::consts::PI)
}

/// The signed angle from `a` to `b` about unit `axis`, both projected on the plane orthogonal
/// to it; `None` when either projection vanishes.
fn angle_about(a: &Vector3<f64>, b: &Vector3<f64>, axis: &Vector3<f64>) -> Option<f64> {
    let pa = (a - axis * a.dot(axis)).try_normalize(1e-9)?;
    let pb = (b - axis * b.dot(axis)).try_normalize(1e-9)?;
    Some(pa.cross(&pb).dot(axis).atan2(pa.dot(&pb)))
}

/// Targets of one frame in MakeHuman's axes and units.
#[derive(Debug, Clone)]
pub struct Targets {
    /// Body-15, mo2cap2 order.
    pub body: [Vector3<f64>; 15],
    /// Skull base.
    pub head: Vector3<f64>,
    /// Unit face direction and chin → crown direction.
    pub head_forward: Vector3<f64>,
    pub head_up: Vector3<f64>,
    /// Left and right hands, MANO order.
    pub hands: [[Vector3<f64>; 21]; 2],
}

impl Targets {
    /// A frame's world pose and hands (metres, floor at y = 0) for a subject whose rest soles
    /// are at `ground_y_dm`.
    pub fn from_world(pose: &BodyPose, hands: &[[Joint; 21]; 2], ground_y_dm: f64) -> Targets {
        let p = |j: &Joint| to_mh(j, ground_y_dm);
        Targets {
            body: pose.body.map(|j| p(&j)),
            head: p(&pose.head),
            head_forward: pose.head_forward,
            head_up: pose.head_up,
            hands: [hands[0].map(|j| p(&j)), hands[1].map(|j| p(&j))],
        }
    }
}

/// The solver's state: per-bone local deltas `Λ_b`, and from them (forward kinematics) the
/// world deltas `G_b` and the posed heads.
struct Solve<'a> {
    rig: &'a Rig,
    rest_heads: Vec<Vector3<f64>>,
    rest_tails: Vec<Vector3<f64>>,
    lambda: Vec<UnitQuaternion<f64>>,
    g: Vec<UnitQuaternion<f64>>,
    heads: Vec<Vector3<f64>>,
    /// The root's posed head.
    root_head: Vector3<f64>,
}

impl<'a> Solve<'a> {
    fn new(rig: &'a Rig, rest: &'a RestSkeleton) -> Self {
        let rest_heads: Vec<Vector3<f64>> =
            rest.frames.iter().map(|f| f.translation.vector).collect();
        let rest_tails = rig.bones.iter().map(|b| rest.joints[b.tail]).collect();
        let n = rig.bones.len();
        Solve {
            rig,
            root_head: rest_heads[0],
            heads: rest_heads.clone(),
            rest_heads,
            rest_tails,
            lambda: vec![UnitQuaternion::identity(); n],
            g: vec![UnitQuaternion::identity(); n],
        }
    }

    /// The same rig at rest.
    fn rest_of(&self) -> Solve<'a> {
        let n = self.rig.bones.len();
        Solve {
            rig: self.rig,
            root_head: self.rest_heads[0],
            heads: self.rest_heads.clone(),
            rest_heads: self.rest_heads.clone(),
            rest_tails: self.rest_tails.clone(),
            lambda: vec![UnitQuaternion::identity(); n],
            g: vec![UnitQuaternion::identity(); n],
        }
    }

    fn fk(&mut self) {
        for (i, b) in self.rig.bones.iter().enumerate() {
            match b.parent {
                None => {
                    self.g[i] = self.lambda[i];
                    self.heads[i] = self.root_head;
                }
                Some(p) => {
                    self.g[i] = self.g[p] * self.lambda[i];
                    self.heads[i] =
                        self.heads[p] + self.g[p] * (self.rest_heads[i] - self.rest_heads[p]);
                }
            }
        }
    }

    /// Where a rest point rigid with bone `b` is now.
    fn point(&self, b: usize, rest: &Vector3<f64>) -> Vector3<f64> {
        self.heads[b] + self.g[b] * (rest - self.rest_heads[b])
    }

    fn tail(&self, b: usize) -> Vector3<f64> {
        self.point(b, &self.rest_tails[b])
    }

    /// Turns bone `b` (and everything below it) by the world rotation `r` about its head.
    fn rotate(&mut self, b: usize, r: UnitQuaternion<f64>) {
        let gp = match self.rig.bones[b].parent {
            Some(p) => self.g[p],
            None => UnitQuaternion::identity(),
        };
        self.lambda[b] = gp.inverse() * r * gp * self.lambda[b];
        self.fk();
    }

    /// Swings bone `b` about its head so that `effector` (a function of the state) points at
    /// `target` from the head.
    fn aim(&mut self, b: usize, effector: impl Fn(&Self) -> Vector3<f64>, target: &Vector3<f64>) {
        let h = self.heads[b];
        let r = swing(&(effector(self) - h), &(target - h));
        self.rotate(b, r);
    }

    /// Cyclic coordinate descent over `chain` (root-most first) until `effector` reaches
    /// `target`: the first passes turn each bone half-way (the bend spreads over the chain),
    /// the last ones all the way.
    fn reach(
        &mut self,
        chain: &[usize],
        effector: impl Fn(&Self) -> Vector3<f64>,
        target: &Vector3<f64>,
        passes: usize,
    ) {
        for pass in 0..passes {
            let share = if pass + 3 < passes { 0.5 } else { 1.0 };
            for &b in chain {
                let h = self.heads[b];
                let r = swing(&(effector(self) - h), &(target - h));
                self.rotate(b, UnitQuaternion::identity().slerp(&r, share));
            }
            if (effector(self) - target).norm() < 1e-6 {
                break;
            }
        }
    }

    /// The rig's pose: local rotations in each bone's rest frame and the root's translation.
    fn pose(&self, rest: &RestSkeleton) -> Pose {
        let rotations = self
            .lambda
            .iter()
            .zip(&rest.frames)
            .map(|(l, f)| f.rotation.inverse() * l * f.rotation)
            .collect();
        Pose {
            rotations,
            root_translation: self.root_head - self.rest_heads[0],
        }
    }
}

/// Smooth step from 0 at `a` to 1 at `b`.
fn smoothstep(x: f64, a: f64, b: f64) -> f64 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A limb of two segments (upper arm + forearm, thigh + shin): swing the upper bone so the
/// middle joint (`mid`, the head of the lower bone) is on target, turn it about itself so the
/// joint bends the way the target's does, in proportion to how bent the target is (none below
/// 12°, all from 30°: a straight limb has no bending plane), then swing the lower bone so
/// `end` is on target. The rest limb's own bend sets the direction the lower segment goes
/// when the joint bends; where the rest limb is straighter than 5°, `flex_rest` does (mesh
/// axes: forwards for an elbow, backwards for a knee).
#[allow(clippy::too_many_arguments)]
fn limb(
    s: &mut Solve,
    upper: usize,
    lower: usize,
    end: impl Fn(&Solve) -> Vector3<f64> + Copy,
    t_mid: &Vector3<f64>,
    t_end: &Vector3<f64>,
    flex_rest: Vector3<f64>,
) {
    // The rest bend direction, before anything moves.
    let flex_rest = {
        let (h0, m0) = (s.rest_heads[upper], s.rest_heads[lower]);
        let a0 = (m0 - h0).normalize();
        let f0 = (end(&Solve::rest_of(s)) - m0).normalize();
        let bent = f0 - a0 * f0.dot(&a0);
        if bent.norm() > 5f64.to_radians().sin() {
            bent
        } else {
            flex_rest
        }
    };
    s.aim(upper, |s| s.heads[lower], t_mid);
    let a = (t_mid - s.heads[upper]).try_normalize(1e-12);
    let f = t_end - t_mid;
    if let (Some(a), Some(fd)) = (a, f.try_normalize(1e-12)) {
        let bend = a.dot(&fd).clamp(-1.0, 1.0).acos();
        let w = smoothstep(bend.to_degrees(), 12.0, 30.0);
        // The flexion direction now: the rest one carried by the upper bone.
        let now = s.g[upper] * flex_rest;
        if w > 0.0 {
            if let Some(theta) = angle_about(&now, &f, &a) {
                s.rotate(
                    upper,
                    UnitQuaternion::from_axis_angle(&Unit::new_unchecked(a), w * theta),
                );
            }
        }
    }
    s.aim(lower, end, t_end);
}

/// Where an arm of lengths `l1`, `l2` from the rig's shoulder `root` puts its elbow and wrist
/// for the frame's shoulder, elbow and wrist `frame`. The rig's shoulders are not the
/// frame's (see the module's notes), so the frame's wrist is carried by the shoulders' offset
/// for a straight arm (bent under 20°: a hanging or reaching arm keeps its direction) and not
/// at all for a bent one (from 60°: a hand at a desk, at the face, holding something stays
/// where the motion put it), smoothly between. The elbow bends to the frame's side of the
/// shoulder → wrist line ([`two_bone`]).
pub fn arm_targets(
    root: Vector3<f64>,
    l1: f64,
    l2: f64,
    frame: [Vector3<f64>; 3],
) -> (Vector3<f64>, Vector3<f64>) {
    let [s, e, w] = frame;
    let bend = match ((e - s).try_normalize(1e-12), (w - e).try_normalize(1e-12)) {
        (Some(a), Some(b)) => a.dot(&b).clamp(-1.0, 1.0).acos().to_degrees(),
        _ => 0.0,
    };
    let carried = 1.0 - smoothstep(bend, 20.0, 60.0);
    let end = w + (root - s) * carried;
    two_bone(root, l1, l2, &frame, &end)
}

/// Two-bone inverse kinematics: the middle and end joints of a limb of lengths `l1`, `l2`
/// from `root` with its end at `end` (as near as the limb reaches, on the same line when too
/// far or too near), the middle joint bent to the side of the frame's limb `frame` (base,
/// middle, end): where its middle joint is off its own base → end line.
pub fn two_bone(
    root: Vector3<f64>,
    l1: f64,
    l2: f64,
    frame: &[Vector3<f64>; 3],
    end: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let [base, mid, fend] = frame;
    let to = end - root;
    let u = to
        .try_normalize(1e-12)
        .or_else(|| (fend - base).try_normalize(1e-12))
        .unwrap_or(-Vector3::y());
    let d = to.norm().clamp((l1 - l2).abs() + 1e-9, l1 + l2 - 1e-9);
    let line = (fend - base).try_normalize(1e-12).unwrap_or(u);
    let off = (mid - base) - line * (mid - base).dot(&line);
    let pole = (off - u * off.dot(&u))
        .try_normalize(1e-9)
        .unwrap_or_else(|| {
            let any = if u.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::z()
            };
            (any - u * any.dot(&u)).normalize()
        });
    let x = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d);
    let h = (l1 * l1 - x * x).max(0.0).sqrt();
    (root + u * x + pole * h, root + u * d)
}

/// The rig's pose that puts its label points on `t`, for the rest skeleton `rest` (the
/// subject's morphed rest mesh). Bone lengths are the rig's: points reach their targets exactly
/// where the targets keep the rig's distances (a [`crate::Subject`] made by
/// [`crate::Subject::from_rest_labels`]), else along the targets' directions.
pub fn solve(rig: &Rig, rest: &RestSkeleton, bones: &RigBones, t: &Targets) -> Pose {
    let mut s = Solve::new(rig, rest);
    let rh = |b: usize| rest.frames[b].translation.vector;
    let [right, left] = &bones.sides;
    // Root: hips exact, the neck's direction from the pelvis as near as the hips allow.
    let (hr0, hl0) = (rh(right.upperleg[0]), rh(left.upperleg[0]));
    let mid0 = (hr0 + hl0) / 2.0;
    let neck0 = rh(bones.neck[0]);
    let (hr, hl, neck) = (t.body[7], t.body[11], t.body[0]);
    let mid = (hr + hl) / 2.0;
    let r = frame_map(&(hl0 - hr0), &(neck0 - mid0), &(hl - hr), &(neck - mid));
    s.lambda[bones.root] = r;
    s.root_head = mid - r * (mid0 - s.rest_heads[bones.root]);
    s.fk();
    // Spine: the upper body turned as the frame's shoulder line and neck are, relative to the
    // pelvis, the turn shared evenly by the five spine bones. The rig's neck base and
    // shoulders are then where its own proportions put them: the frame's neck and shoulder
    // points (the motion source's) need not be at the same anatomical places.
    let (sr, sl) = (right.upperarm[0], left.upperarm[0]);
    let top = frame_map(
        &(rh(sl) - rh(sr)),
        &(neck0 - mid0),
        &(t.body[4] - t.body[1]),
        &(neck - mid),
    );
    let per_bone = UnitQuaternion::identity().slerp(&(r.inverse() * top), 0.2);
    for &b in &bones.spine {
        s.lambda[b] = per_bone;
    }
    s.fk();
    // Neck: the skull base at the rig's neck length from its neck base, in the frame's
    // direction (neck01 and neck02 share the bend, neck03 stays).
    let head = bones.head;
    let [n1, n2, _] = bones.neck;
    let length = (s.rest_heads[head] - s.rest_heads[n1]).norm();
    let dir = (t.head - neck).try_normalize(1e-12).unwrap_or(Vector3::y());
    let goal = s.heads[n1] + dir * length;
    s.reach(&[n1, n2], |s| s.heads[head], &goal, 10);
    let f = t.head_forward.try_normalize(1e-12).unwrap_or(Vector3::z());
    let u = t.head_up - f * t.head_up.dot(&f);
    let want = frame_map(&Vector3::z(), &Vector3::y(), &f, &u);
    let r = want * s.g[head].inverse();
    s.rotate(head, r);
    // Arms and hands: the frame's limb directions from the rig's shoulders.
    for (k, (side, (sh, el, wr))) in [(right, (1, 2, 3)), (left, (4, 5, 6))]
        .into_iter()
        .enumerate()
    {
        let (ua, la) = (side.upperarm[0], side.lowerarm[0]);
        let wrist = side.wrist;
        let (t_el, t_wr) = arm_targets(
            s.heads[ua],
            (s.rest_heads[la] - s.rest_heads[ua]).norm(),
            (s.rest_heads[wrist] - s.rest_heads[la]).norm(),
            [t.body[sh], t.body[el], t.body[wr]],
        );
        limb(
            &mut s,
            ua,
            la,
            |s| s.heads[wrist],
            &t_el,
            &t_wr,
            Vector3::z(),
        );
        // The hand's frame: wrist → middle knuckle, and little → index knuckle.
        let hand = &t.hands[1 - k];
        let (w0, index0, middle0, little0) = (
            rh(side.wrist),
            rh(side.finger[1][0]),
            rh(side.finger[2][0]),
            rh(side.finger[4][0]),
        );
        let target = frame_map(
            &(middle0 - w0),
            &(index0 - little0),
            &(hand[9] - hand[0]),
            &(hand[5] - hand[17]),
        );
        // Share the forearm's turn: 60 % at lowerarm02 (its far half), about the line from its
        // head to the wrist (which stays put), the rest at the wrist.
        let la2 = side.lowerarm[1];
        if let Some(axis) = (s.heads[wrist] - s.heads[la2]).try_normalize(1e-12) {
            let delta = target * s.g[la].inverse();
            let v = delta.imag();
            let tau = 2.0 * v.dot(&axis).atan2(delta.w);
            let tau = (tau + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            s.rotate(
                la2,
                UnitQuaternion::from_axis_angle(&Unit::new_unchecked(axis), 0.6 * tau),
            );
        }
        let r = target * s.g[wrist].inverse();
        s.rotate(wrist, r);
        // Fingers: each bone swung along the frame's bone; metacarpals onto the knuckles'
        // directions from the wrist.
        let shift = s.heads[wrist] - hand[0];
        for (finger, bones_f) in side.finger.iter().enumerate() {
            let joint = |j: usize| hand[1 + 4 * finger + j];
            let along = |s: &Solve, from: usize, to: usize, b: usize, end: Vector3<f64>| {
                let d = (joint(to) - joint(from))
                    .try_normalize(1e-12)
                    .unwrap_or(Vector3::y());
                s.heads[b] + d * (end - s.heads[b]).norm()
            };
            if finger > 0 {
                let mc = side.metacarpal[finger - 1];
                let first = bones_f[0];
                // The knuckle where the frame's is relative to the wrist (metacarpals fan out).
                s.aim(mc, |s| s.heads[first], &(joint(0) + shift));
            }
            for j in 0..3 {
                let b = bones_f[j];
                if j < 2 {
                    let next = bones_f[j + 1];
                    let goal = along(&s, j, j + 1, b, s.heads[next]);
                    s.aim(b, |s| s.heads[next], &goal);
                } else {
                    let goal = along(&s, 2, 3, b, s.tail(b));
                    s.aim(b, |s| s.tail(b), &goal);
                }
            }
        }
    }
    // Legs and feet.
    for (side, (hip, knee, ankle, ball)) in [(right, (7, 8, 9, 10)), (left, (11, 12, 13, 14))] {
        let foot = side.foot;
        let ul = side.upperleg[0];
        let t_knee = s.heads[ul] + (t.body[knee] - t.body[hip]);
        let t_ankle = t_knee + (t.body[ankle] - t.body[knee]);
        limb(
            &mut s,
            ul,
            side.lowerleg[0],
            |s| s.heads[foot],
            &t_knee,
            &t_ankle,
            -Vector3::z(),
        );
        let toes = side.toes;
        let t_ball = s.heads[foot] + (t.body[ball] - t.body[ankle]);
        s.aim(
            foot,
            |s| toes.iter().map(|&b| s.heads[b]).sum::<Vector3<f64>>() / 5.0,
            &t_ball,
        );
    }
    s.pose(rest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_map_takes_one_frame_onto_the_other() {
        let r = UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0);
        let (a0, b0) = (Vector3::new(1.0, 0.2, 0.0), Vector3::new(0.1, 1.0, 0.3));
        let m = frame_map(&a0, &b0, &(r * a0 * 2.0), &(r * b0));
        assert!(m.angle_to(&r) < 1e-9, "{}", m.angle_to(&r));
        // Opposite directions still give a half turn taking one onto the other.
        let s = swing(&Vector3::x(), &-Vector3::x());
        assert!((s * Vector3::x() + Vector3::x()).norm() < 1e-12);
    }

    /// Independent checks: the segments keep their lengths, a reachable end is reached, the
    /// middle joint lies on the frame's side of the line, and a target beyond reach leaves the
    /// limb straight towards it.
    #[test]
    fn two_bone_keeps_lengths_reaches_and_bends_to_the_frames_side() {
        let root = Vector3::new(0.1, 1.4, 0.0);
        let frame = [
            Vector3::new(0.0, 1.5, 0.0),
            Vector3::new(0.05, 1.3, 0.2),
            Vector3::new(0.0, 1.5, 0.4),
        ];
        let end = Vector3::new(0.1, 1.45, 0.35);
        let (m, e) = two_bone(root, 0.3, 0.25, &frame, &end);
        assert!(((m - root).norm() - 0.3).abs() < 1e-9);
        assert!(((e - m).norm() - 0.25).abs() < 1e-9);
        assert!((e - end).norm() < 1e-9);
        // The frame's elbow is below its shoulder → wrist line: so is this one.
        let u = (end - root).normalize();
        let off = (m - root) - u * (m - root).dot(&u);
        assert!(off.y < 0.0, "{off:?}");
        let far = root + Vector3::new(0.0, 0.0, 2.0);
        let (m, e) = two_bone(root, 0.3, 0.25, &frame, &far);
        assert!((e - (root + Vector3::new(0.0, 0.0, 0.55))).norm() < 1e-6);
        assert!((m - (root + Vector3::new(0.0, 0.0, 0.3))).norm() < 1e-3);
    }

    /// A bent arm keeps its wrist, a straight one its direction from the (moved) shoulder.
    #[test]
    fn arm_targets_keep_a_bent_arms_wrist_and_a_straight_arms_direction() {
        let s = Vector3::new(0.2, 1.45, 0.0);
        let root = s - Vector3::new(0.0, 0.1, 0.0);
        let bent = [
            s,
            s + Vector3::new(0.0, -0.3, 0.0),
            s + Vector3::new(0.0, -0.3, 0.25),
        ];
        let (_, w) = arm_targets(root, 0.3, 0.25, bent);
        assert!((w - bent[2]).norm() < 1e-9);
        let straight = [
            s,
            s + Vector3::new(0.0, -0.3, 0.0),
            s + Vector3::new(0.0, -0.55, 0.0),
        ];
        let (e, w) = arm_targets(root, 0.3, 0.25, straight);
        assert!((w - (root + Vector3::new(0.0, -0.55, 0.0))).norm() < 1e-6);
        assert!((e - (root + Vector3::new(0.0, -0.3, 0.0))).norm() < 1e-3);
    }
}
