//! Procedural whole-body motions that the mocap collection lacks and that keep the hands in
//! view: reaching, waving, bending to the floor, squatting, sitting down on a prop, looking
//! around, typing at a desk and reading; on request also marching, kicking and hands brought
//! up to the face. Each is a timeline of key poses blended with
//! smoothstep and turned into joints by two-bone inverse kinematics, on a standing average
//! 1.7 m body; [`crate::retarget`] then gives it any subject's proportions like any mocap.
//!
//! World frame as the mocap readers': Y up, floor at y = 0, metres. The body stands at the
//! origin facing +z; the generator's mirroring, room and rig do the rest.

use egomocap_skeleton::mocap::body15::BodyTrack;
use egomocap_skeleton::Joint;
use nalgebra::{Matrix3, Rotation3};
use rand::Rng;

use crate::Subject;

/// A procedural action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// One or both hands reach for points around the body.
    Reach,
    /// One hand waves above the shoulder.
    Wave,
    /// Bending at the hips to the floor and back.
    Bend,
    /// Squatting down and up.
    Squat,
    /// Sitting down on a seat (and sometimes standing up again).
    Sit,
    /// Turning the head to look around, hands idle.
    LookAround,
    /// Typing at a desk, standing or seated.
    Type,
    /// Holding something at chest height and reading it.
    Read,
    /// Marching or running on the spot: knees lifted in turn, arms swinging against them.
    March,
    /// Kicks forward, sideways or back with one leg, arms out for balance.
    Kick,
    /// One hand or both brought up to the face or beside the head, close to the head-mounted
    /// camera: drinking or eating, a phone looked at or held to the ear, touching the glasses,
    /// the headset or the hair.
    Face,
}

/// Every action, for sampling.
pub const ACTIONS: [Action; 8] = [
    Action::Reach,
    Action::Wave,
    Action::Bend,
    Action::Squat,
    Action::Sit,
    Action::LookAround,
    Action::Type,
    Action::Read,
];

impl Action {
    /// Lower-case name (`reach`, `look_around`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Action::Reach => "reach",
            Action::Wave => "wave",
            Action::Bend => "bend",
            Action::Squat => "squat",
            Action::Sit => "sit",
            Action::LookAround => "look_around",
            Action::Type => "type",
            Action::Read => "read",
            Action::March => "march",
            Action::Kick => "kick",
            Action::Face => "face",
        }
    }
}

/// Actions that move the legs, which the mocap clips' walks, runs and kicks need more of;
/// sampled only when asked for (`SynthSettings::leg_actions`), so that the datasets of
/// [`ACTIONS`] stay as they were.
pub const LEG_ACTIONS: [Action; 2] = [Action::March, Action::Kick];

/// Actions that bring the hands within a few centimetres of the head-mounted camera, where the
/// fisheye shows them large and strongly distorted and the mocap clips seldom put them; sampled
/// only when asked for (`SynthSettings::face_actions`), like [`LEG_ACTIONS`].
pub const FACE_ACTIONS: [Action; 1] = [Action::Face];

/// A prop the motion needs in the room, to be placed from the retargeted poses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PropNeed {
    /// A seat under the pelvis at the frame where it is lowest.
    Seat,
    /// A desk under the hands at this frame.
    Desk { frame: usize },
}

/// A generated motion.
#[derive(Debug, Clone)]
pub struct ProceduralMotion {
    pub action: Action,
    pub track: BodyTrack,
    pub props: Vec<PropNeed>,
}

/// One key pose. Vectors in the body frame are (right, up, forward) components.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key {
    /// Pelvis below its standing height, metres.
    drop: f64,
    /// Pelvis behind the root, metres.
    back: f64,
    /// Torso lean forward, radians.
    lean: f64,
    /// Head turn to the right, radians.
    head_yaw: f64,
    /// Head pitch down, radians.
    head_pitch: f64,
    /// Wrist targets (left, right) as offsets from each shoulder in the (unleaned) body frame.
    wrist: [Joint; 2],
    /// Palm normals (left, right) in the body frame (need not be unit).
    palm: [Joint; 2],
    /// Ankles ahead of the root, metres.
    feet_forward: f64,
    /// Half the distance between the ankles, metres.
    stance: f64,
    /// Ankles (left, right) moved from their standing place, body frame, metres.
    foot: [Joint; 2],
}

/// Side sign in the body frame: the left hand is at −right.
const SIDE: [f64; 2] = [-1.0, 1.0];

impl Key {
    fn rest() -> Self {
        Key {
            drop: 0.01,
            back: 0.0,
            lean: 0.04,
            head_yaw: 0.0,
            head_pitch: 0.25,
            wrist: SIDE.map(|s| Joint::new(s * 0.07, -0.52, 0.05)),
            palm: SIDE.map(|s| Joint::new(-s, 0.0, 0.2)),
            feet_forward: 0.0,
            stance: 0.1,
            foot: [Joint::zeros(); 2],
        }
    }

    fn blend(&self, o: &Key, t: f64) -> Key {
        let l = |a: f64, b: f64| a + (b - a) * t;
        let v = |a: &Joint, b: &Joint| a + (b - a) * t;
        Key {
            drop: l(self.drop, o.drop),
            back: l(self.back, o.back),
            lean: l(self.lean, o.lean),
            head_yaw: l(self.head_yaw, o.head_yaw),
            head_pitch: l(self.head_pitch, o.head_pitch),
            wrist: [
                v(&self.wrist[0], &o.wrist[0]),
                v(&self.wrist[1], &o.wrist[1]),
            ],
            palm: [v(&self.palm[0], &o.palm[0]), v(&self.palm[1], &o.palm[1])],
            feet_forward: l(self.feet_forward, o.feet_forward),
            stance: l(self.stance, o.stance),
            foot: [v(&self.foot[0], &o.foot[0]), v(&self.foot[1], &o.foot[1])],
        }
    }
}

/// A timeline of key poses: (time in seconds, pose), times increasing; poses are held before
/// the first key and after the last.
#[derive(Debug, Clone, Default)]
struct Timeline {
    keys: Vec<(f64, Key)>,
}

impl Timeline {
    fn at(&self, t: f64) -> Key {
        let k = &self.keys;
        if t <= k[0].0 {
            return k[0].1;
        }
        for w in k.windows(2) {
            if t <= w[1].0 {
                let span = (w[1].0 - w[0].0).max(1e-9);
                let x = ((t - w[0].0) / span).clamp(0.0, 1.0);
                return w[0].1.blend(&w[1].1, x * x * (3.0 - 2.0 * x));
            }
        }
        k[k.len() - 1].1
    }

    fn end(&self) -> f64 {
        self.keys.last().map_or(0.0, |k| k.0)
    }

    /// Moves to `key` over `move_s` seconds, then holds it for `hold_s`.
    fn go(&mut self, key: Key, move_s: f64, hold_s: f64) {
        let t = self.end();
        self.keys.push((t + move_s, key));
        if hold_s > 0.0 {
            self.keys.push((t + move_s + hold_s, key));
        }
    }
}

/// The body the motions are built on: an average 1.7 m subject.
fn body() -> Subject {
    Subject::average(1.7)
}

/// A random point in a box, as a body-frame vector.
fn pick<R: Rng>(rng: &mut R, r: (f64, f64), u: (f64, f64), f: (f64, f64)) -> Joint {
    Joint::new(
        rng.gen_range(r.0..r.1),
        rng.gen_range(u.0..u.1),
        rng.gen_range(f.0..f.1),
    )
}

/// Key poses of `action` lasting at least `duration` seconds, and whether it sits.
fn timeline<R: Rng>(rng: &mut R, action: Action, duration: f64) -> (Timeline, bool) {
    let rest = Key::rest();
    let mut tl = Timeline {
        keys: vec![(0.0, rest)],
    };
    let mut seated = false;
    // Idle arms sway a little so no frame is frozen.
    let idle = |rng: &mut R, k: &Key| {
        let mut k = *k;
        for w in k.wrist.iter_mut() {
            *w += pick(rng, (-0.02, 0.02), (-0.02, 0.08), (-0.05, 0.15));
        }
        k
    };
    match action {
        Action::Reach => {
            tl.go(rest, rng.gen_range(0.1..0.6), 0.0);
            while tl.end() < duration {
                let mut k = rest;
                let both = rng.gen_bool(0.3);
                let first = rng.gen_range(0..2);
                for (h, &s) in SIDE.iter().enumerate() {
                    if both || h == first {
                        k.wrist[h] = pick(rng, (-0.1, 0.35), (-0.45, 0.45), (0.25, 0.55));
                        k.wrist[h].x *= s;
                        k.palm[h] = Joint::new(-s * 0.6, rng.gen_range(-1.0..0.3), 0.4);
                    }
                }
                k.head_pitch = rng.gen_range(0.1..0.6);
                k.head_yaw = (k.wrist[1].x + k.wrist[0].x) * rng.gen_range(0.5..1.2);
                k.lean = rng.gen_range(0.0..0.25);
                tl.go(k, rng.gen_range(0.5..1.1), rng.gen_range(0.2..1.2));
                if rng.gen_bool(0.4) {
                    let r = idle(rng, &rest);
                    tl.go(r, rng.gen_range(0.5..1.0), rng.gen_range(0.0..0.6));
                }
            }
        }
        Action::Wave => {
            let h = rng.gen_range(0..2);
            let s = SIDE[h];
            let mut up = rest;
            up.wrist[h] = Joint::new(
                s * rng.gen_range(0.15..0.3),
                rng.gen_range(0.15..0.35),
                rng.gen_range(0.1..0.3),
            );
            up.palm[h] = Joint::new(0.0, 0.1, 1.0);
            up.head_pitch = rng.gen_range(0.0..0.3);
            tl.go(up, rng.gen_range(0.4..0.8), 0.0);
            let half_period = 0.5 / rng.gen_range(1.5..2.5);
            let amp = rng.gen_range(0.06..0.14);
            let mut sign = 1.0;
            while tl.end() < duration {
                let mut k = up;
                k.wrist[h].x += s * amp * sign;
                sign = -sign;
                tl.go(k, half_period, 0.0);
            }
        }
        Action::Bend => {
            tl.go(rest, rng.gen_range(0.0..0.8), 0.0);
            while tl.end() < duration {
                let mut k = rest;
                k.lean = rng.gen_range(1.1..1.45);
                k.back = rng.gen_range(0.1..0.2);
                k.drop = rng.gen_range(0.08..0.3);
                k.head_pitch = rng.gen_range(0.3..0.7);
                for (h, s) in SIDE.iter().enumerate() {
                    k.wrist[h] = Joint::new(s * rng.gen_range(0.02..0.15), -0.6, 0.1);
                    k.palm[h] = Joint::new(-s * 0.3, -0.2, -1.0);
                }
                tl.go(k, rng.gen_range(0.8..1.4), rng.gen_range(0.3..1.5));
                tl.go(
                    idle(rng, &rest),
                    rng.gen_range(0.8..1.3),
                    rng.gen_range(0.2..1.0),
                );
            }
        }
        Action::Squat => {
            tl.go(rest, rng.gen_range(0.0..0.6), 0.0);
            while tl.end() < duration {
                let mut k = rest;
                k.drop = rng.gen_range(0.3..0.5);
                k.back = rng.gen_range(0.1..0.2);
                k.lean = rng.gen_range(0.3..0.6);
                k.stance = rng.gen_range(0.14..0.22);
                k.head_pitch = rng.gen_range(0.2..0.6);
                for (h, s) in SIDE.iter().enumerate() {
                    k.wrist[h] = pick(rng, (0.05, 0.2), (-0.45, -0.15), (0.25, 0.45));
                    k.wrist[h].x *= s;
                    k.palm[h] = Joint::new(-s * 0.5, -1.0, 0.2);
                }
                tl.go(k, rng.gen_range(0.8..1.4), rng.gen_range(0.5..2.0));
                tl.go(
                    idle(rng, &rest),
                    rng.gen_range(0.8..1.3),
                    rng.gen_range(0.2..1.0),
                );
            }
        }
        Action::Sit | Action::Type | Action::Read => {
            let sits = action == Action::Sit || rng.gen_bool(0.5);
            let mut base = rest;
            if sits {
                seated = true;
                let seat = rng.gen_range(0.42..0.52);
                let b = body();
                let standing = b.leg() - 0.01;
                base.drop = standing - (seat + 0.09);
                base.back = 0.28;
                base.feet_forward = rng.gen_range(0.05..0.15);
                base.lean = rng.gen_range(0.0..0.2);
                base.stance = rng.gen_range(0.1..0.16);
                for (h, s) in SIDE.iter().enumerate() {
                    // Hands on the thighs.
                    base.wrist[h] = Joint::new(s * 0.02, -0.4, 0.32);
                    base.palm[h] = Joint::new(0.0, -1.0, 0.0);
                }
            }
            let mut key = base;
            match action {
                Action::Type => {
                    for (h, s) in SIDE.iter().enumerate() {
                        key.wrist[h] = Joint::new(-s * rng.gen_range(0.05..0.12), -0.33, 0.36);
                        key.palm[h] = Joint::new(0.0, -1.0, 0.1);
                    }
                    key.head_pitch = rng.gen_range(0.5..0.8);
                }
                Action::Read => {
                    for (h, s) in SIDE.iter().enumerate() {
                        key.wrist[h] = Joint::new(-s * rng.gen_range(0.08..0.14), -0.28, 0.3);
                        key.palm[h] = Joint::new(-s * 0.7, 0.6, -0.2);
                    }
                    key.head_pitch = rng.gen_range(0.6..0.9);
                }
                _ => {}
            }
            if sits && (action == Action::Sit || rng.gen_bool(0.4)) {
                // Sit down during the clip: lean forward while descending.
                tl.go(rest, rng.gen_range(0.1..0.5), 0.0);
                let mut mid = rest.blend(&base, 0.5);
                mid.lean = rng.gen_range(0.45..0.7);
                tl.go(mid, rng.gen_range(0.5..0.8), 0.0);
                tl.go(base, rng.gen_range(0.4..0.7), 0.0);
            } else {
                tl.keys[0].1 = base;
            }
            while tl.end() < duration {
                // Small movements of the task: keystrokes, page turns, shifting on the seat.
                let mut k = key;
                for (h, _) in SIDE.iter().enumerate() {
                    k.wrist[h] += pick(rng, (-0.03, 0.03), (-0.015, 0.02), (-0.03, 0.03));
                }
                if action == Action::Sit {
                    k = idle(rng, &base);
                }
                tl.go(k, rng.gen_range(0.25..0.6), rng.gen_range(0.0..0.5));
            }
        }
        Action::March => {
            // Knee up to hip height at a run's cadence or a march's, arms against the legs.
            let half_period = 0.5 / rng.gen_range(1.0..2.0);
            let lift = rng.gen_range(0.15..0.45);
            let swing = rng.gen_range(0.08..0.22);
            let mut lead = rng.gen_range(0..2);
            tl.go(rest, rng.gen_range(0.1..0.4), 0.0);
            while tl.end() < duration {
                let mut k = rest;
                k.lean = rng.gen_range(0.0..0.2);
                k.head_pitch = rng.gen_range(0.0..0.6);
                k.foot[lead] = Joint::new(0.0, lift, rng.gen_range(0.1..0.3));
                let other = 1 - lead;
                k.foot[other] = Joint::new(0.0, 0.0, rng.gen_range(-0.15..0.0));
                // The arm of the lifted leg's side swings back, the other forward, elbows bent.
                k.wrist[lead] = Joint::new(SIDE[lead] * 0.12, -0.3, -swing);
                k.wrist[other] = Joint::new(SIDE[other] * 0.05, -0.2, swing + 0.15);
                tl.go(k, half_period, 0.0);
                lead = other;
            }
        }
        Action::Kick => {
            tl.go(rest, rng.gen_range(0.1..0.5), 0.0);
            while tl.end() < duration {
                let leg = rng.gen_range(0..2);
                let s = SIDE[leg];
                let mut chamber = rest;
                chamber.foot[leg] = Joint::new(0.0, rng.gen_range(0.25..0.45), 0.15);
                let mut kick = rest;
                kick.foot[leg] = match rng.gen_range(0..3) {
                    // Front kick, side kick, back kick.
                    0 => Joint::new(0.0, rng.gen_range(0.3..0.75), rng.gen_range(0.4..0.7)),
                    1 => Joint::new(s * rng.gen_range(0.35..0.6), rng.gen_range(0.25..0.6), 0.1),
                    _ => Joint::new(0.0, rng.gen_range(0.15..0.4), -rng.gen_range(0.3..0.5)),
                };
                // Arms go out for balance while the knee comes up, and stay out.
                for (h, sh) in SIDE.iter().enumerate() {
                    chamber.wrist[h] = pick(rng, (0.15, 0.35), (-0.4, -0.05), (0.0, 0.25));
                    chamber.wrist[h].x *= sh;
                    kick.wrist[h] = chamber.wrist[h];
                }
                kick.lean = -rng.gen_range(0.0..0.25);
                kick.head_pitch = rng.gen_range(0.1..0.7);
                tl.go(chamber, rng.gen_range(0.35..0.6), 0.0);
                tl.go(kick, rng.gen_range(0.3..0.5), rng.gen_range(0.0..0.3));
                tl.go(chamber, rng.gen_range(0.3..0.5), 0.0);
                tl.go(
                    idle(rng, &rest),
                    rng.gen_range(0.4..0.7),
                    rng.gen_range(0.1..0.8),
                );
            }
        }
        Action::Face => {
            let b = body();
            tl.go(idle(rng, &rest), rng.gen_range(0.1..0.5), 0.0);
            while tl.end() < duration {
                let from = tl.keys[tl.keys.len() - 1].1;
                let Some(k) = (0..32)
                    .map(|_| face_key(rng, &rest))
                    .find(|k| clear_path(&b, &from, k))
                else {
                    tl.go(rest, rng.gen_range(0.9..1.5), rng.gen_range(0.0..0.5));
                    continue;
                };
                tl.go(k, rng.gen_range(0.9..1.5), rng.gen_range(0.3..1.5));
                // Small movements while the hand is there: sipping, scrolling, adjusting.
                let mut at = k;
                for _ in 0..rng.gen_range(0..4) {
                    let mut m = at;
                    for w in m.wrist.iter_mut() {
                        *w += pick(rng, (-0.03, 0.03), (-0.03, 0.03), (-0.03, 0.03));
                    }
                    if clear_path(&b, &at, &m) {
                        tl.go(m, rng.gen_range(0.25..0.6), rng.gen_range(0.0..0.4));
                        at = m;
                    }
                }
                if rng.gen_bool(0.25) {
                    let r = idle(rng, &rest);
                    if clear_path(&b, &at, &r) {
                        tl.go(r, rng.gen_range(0.9..1.5), rng.gen_range(0.0..0.8));
                    }
                }
            }
        }
        Action::LookAround => {
            while tl.end() < duration {
                let mut k = idle(rng, &rest);
                k.head_yaw = rng.gen_range(-1.1..1.1);
                k.head_pitch = rng.gen_range(-0.15..0.6);
                if rng.gen_bool(0.3) {
                    // Hands on the hips.
                    for (h, s) in SIDE.iter().enumerate() {
                        k.wrist[h] = Joint::new(s * 0.1, -0.4, -0.02);
                        k.palm[h] = Joint::new(-s, 0.0, 0.0);
                    }
                }
                tl.go(k, rng.gen_range(0.4..1.0), rng.gen_range(0.2..1.2));
            }
        }
    }
    (tl, seated)
}

/// One key pose of [`Action::Face`]: one hand or both (40 %) in front of the face or beside
/// the head. The camera hangs about 0.2 m ahead of the skull base and 0.1 m above it
/// (`crate::rig`), so either place is close to the lens.
fn face_key<R: Rng>(rng: &mut R, rest: &Key) -> Key {
    let mut k = *rest;
    let both = rng.gen_bool(0.4);
    let first = rng.gen_range(0..2);
    for (h, &s) in SIDE.iter().enumerate() {
        if !(both || h == first) {
            continue;
        }
        if rng.gen_bool(0.5) {
            // In front of the face (drinking, a phone looked at, the glasses): from the
            // shoulder towards the midline, up to face height, ahead.
            k.wrist[h] = pick(rng, (0.0, 0.24), (-0.05, 0.28), (0.12, 0.4));
            k.wrist[h].x *= -s;
            // Palm towards the face, the midline or the floor.
            k.palm[h] = Joint::new(
                -s * rng.gen_range(0.0..1.0),
                rng.gen_range(-0.6..0.3),
                -rng.gen_range(0.2..1.0),
            );
        } else {
            // Beside the head (a phone call, the headset, the hair): above the shoulder, the
            // forearm nearly upright, the palm towards the head.
            k.wrist[h] = pick(rng, (-0.08, 0.05), (0.1, 0.3), (0.05, 0.25));
            k.wrist[h].x *= s;
            k.palm[h] = Joint::new(
                -s * rng.gen_range(0.5..1.0),
                rng.gen_range(-0.3..0.3),
                rng.gen_range(-0.3..0.3),
            );
        }
    }
    k.head_pitch = rng.gen_range(-0.1..0.45);
    k.head_yaw = rng.gen_range(-0.3..0.3);
    k.lean = rng.gen_range(0.0..0.15);
    k
}

/// Whether the move from key `a` to key `b` keeps both hands [`FACE_CLEARANCE`] from the
/// camera, checked at eight points along the blend (the timeline eases along the same path).
fn clear_path(body: &Subject, a: &Key, b: &Key) -> bool {
    (1..=8).all(|i| face_clearance(body, &a.blend(b, f64::from(i) / 8.0)) >= FACE_CLEARANCE)
}

/// Two-bone inverse kinematics: the middle joint for a chain from `root` towards `target` with
/// segment lengths `a` and `b`, bending towards `pole`. Returns (middle, end); an unreachable
/// target is approached along the same line.
fn two_bone(root: Joint, target: Joint, a: f64, b: f64, pole: Joint) -> (Joint, Joint) {
    let to = target - root;
    let d = to.norm().clamp((a - b).abs() + 1e-6, a + b - 1e-6);
    let dir = to.try_normalize(1e-12).unwrap_or(-Joint::y());
    let end = root + dir * d;
    // Law of cosines: distance along `dir` to the middle joint's foot, and its height.
    let along = (a * a - b * b + d * d) / (2.0 * d);
    let height = (a * a - along * along).max(0.0).sqrt();
    let side = (pole - dir * pole.dot(&dir))
        .try_normalize(1e-9)
        .unwrap_or_else(|| dir.cross(&Joint::x()).normalize());
    (root + dir * along + side * height, end)
}

/// The joints of one key pose on `b`, standing at the origin facing +z.
fn pose(b: &Subject, k: &Key) -> (Vec<Joint>, Joint, Joint, Joint, [Joint; 2], [Joint; 2]) {
    let up = Joint::y();
    let fwd = Joint::z();
    let right = fwd.cross(&up);
    let frame = |v: &Joint| right * v.x + up * v.y + fwd * v.z;
    let standing = b.leg() - 0.01;
    let pelvis = up * (standing + 0.01 - k.drop) - fwd * k.back;
    let spine = up * k.lean.cos() + fwd * k.lean.sin();
    let neck = pelvis + spine * b.torso;
    let mut j = vec![Joint::zeros(); 15];
    j[0] = neck;
    // Shoulders sit slightly below the neck base.
    j[1] = neck + right * b.clavicle - spine * 0.02;
    j[4] = neck - right * b.clavicle - spine * 0.02;
    j[7] = pelvis + right * b.half_hip;
    j[11] = pelvis - right * b.half_hip;
    let mut hand_axis = [Joint::zeros(); 2];
    let mut palm = [Joint::zeros(); 2];
    for (h, (sh, el, wr)) in [(4, 5, 6), (1, 2, 3)].into_iter().enumerate() {
        let s = SIDE[h];
        let target = j[sh] + frame(&k.wrist[h]);
        let pole = -up * 0.6 + right * (s * 0.6) - fwd * 0.3;
        let (e, w) = two_bone(j[sh], target, b.upper_arm, b.forearm, pole);
        j[el] = e;
        j[wr] = w;
        let axis = (w - e).normalize();
        hand_axis[h] = axis;
        let n = frame(&k.palm[h]);
        palm[h] = (n - axis * n.dot(&axis))
            .try_normalize(1e-9)
            .unwrap_or_else(|| axis.cross(&up).normalize());
    }
    for (h, (hip, knee, ankle, toe)) in [(11, 12, 13, 14), (7, 8, 9, 10)].into_iter().enumerate() {
        let s = SIDE[h];
        let mut at = right * (s * k.stance) + fwd * k.feet_forward + up * b.ankle_height;
        // Only when moved, so that the actions without leg keys keep their exact numbers.
        let moved = k.foot[h] != Joint::zeros();
        if moved {
            at += frame(&k.foot[h]);
        }
        let (kn, an) = two_bone(j[hip], at, b.thigh, b.shin, fwd + right * (s * 0.15));
        j[knee] = kn;
        j[ankle] = an;
        let toe_h = 0.012 * b.height;
        let ahead = (fwd + right * (s * 0.12)).normalize();
        let rise = (an.y - toe_h).max(0.0);
        let reach = (b.foot * b.foot - rise * rise).max(0.0).sqrt();
        let planted = Joint::new(an.x, toe_h.min(an.y), an.z) + ahead * reach;
        // A planted foot reaches the floor; a lifted one points ahead and a little down.
        let lifted = ((an.y - b.ankle_height) / 0.1).clamp(0.0, 1.0);
        j[toe] = if moved && lifted > 0.0 {
            let pointed = an + (ahead - up * 0.4).normalize() * b.foot;
            planted + (pointed - planted) * lifted
        } else {
            planted
        };
    }
    // Head: the neck bends forward by part of the pitch; the face turns and pitches fully.
    let head = neck
        + (spine * (1.0 - 0.35 * k.head_pitch.abs()) + fwd * 0.35 * k.head_pitch).normalize()
            * b.neck;
    let turn = Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), -k.head_yaw);
    let f_turned = turn * fwd;
    let r_turned = turn * right;
    // About the right axis a positive angle lifts the face; pitching down is negative.
    let pitch = Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(r_turned),
        -(k.head_pitch + k.lean),
    );
    let head_forward = pitch * f_turned;
    let head_up = pitch * up;
    (j, head, head_forward, head_up, hand_axis, palm)
}

/// Closest a hand may come to the mean camera in a face action, metres: the mount varies by
/// about 3 cm and the subject's size by about a tenth, and the lens must stay outside the hand.
const FACE_CLEARANCE: f64 = 0.05;

/// A random `action` lasting `frames` frames at `fps`.
pub fn generate<R: Rng>(rng: &mut R, action: Action, frames: usize, fps: f64) -> ProceduralMotion {
    let duration = frames as f64 / fps;
    let (tl, seated) = timeline(rng, action, duration);
    let b = body();
    let mut track = BodyTrack {
        profile: "procedural",
        source: format!("procedural:{}", action.name()),
        fps,
        body: Vec::with_capacity(frames),
        head: Vec::with_capacity(frames),
        head_orientation: Vec::with_capacity(frames),
        head_forward: Vec::with_capacity(frames),
        head_up: Vec::with_capacity(frames),
        palm_normal: Vec::with_capacity(frames),
        hand_axis: Vec::with_capacity(frames),
    };
    for f in 0..frames {
        let k = tl.at(f as f64 / fps);
        let (j, head, fwd, up, axis, palm) = pose(&b, &k);
        track.body.push(std::array::from_fn(|i| j[i]));
        track.head.push(head);
        let x = up.cross(&fwd);
        track
            .head_orientation
            .push(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
                x, up, fwd,
            ])));
        track.head_forward.push(fwd);
        track.head_up.push(up);
        track.palm_normal.push(palm);
        track.hand_axis.push(axis);
    }
    let mut props = Vec::new();
    if seated {
        props.push(PropNeed::Seat);
    }
    if action == Action::Type {
        props.push(PropNeed::Desk { frame: frames - 1 });
    }
    ProceduralMotion {
        action,
        track,
        props,
    }
}

/// The distance (metres) from the mean mount's camera (`crate::rig::Mount::default`) to the
/// nearer hand in pose `k`, each hand taken as the segment from its wrist along the forearm
/// for the hand's length.
fn face_clearance(b: &Subject, k: &Key) -> f64 {
    let (j, head, fwd, up, axis, _) = pose(b, k);
    let camera = crate::rig::Mount::default().optical_centre(head, fwd, up);
    [(6, axis[0]), (3, axis[1])]
        .into_iter()
        .map(|(w, a)| {
            let along = (camera - j[w]).dot(&a).clamp(0.0, b.hand_length);
            (camera - (j[w] + a * along)).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn two_bone_chains_keep_their_lengths_and_reach_reachable_targets() {
        let root = Joint::new(0.1, 1.4, 0.0);
        for target in [
            Joint::new(0.3, 1.0, 0.3),
            Joint::new(0.0, 0.9, 0.1),
            Joint::new(2.0, 1.4, 0.0),
        ] {
            let (m, e) = two_bone(root, target, 0.3, 0.25, -Joint::y());
            assert!(((m - root).norm() - 0.3).abs() < 1e-9);
            assert!(((e - m).norm() - 0.25).abs() < 1e-9);
            if (target - root).norm() < 0.55 {
                assert!((e - target).norm() < 1e-9);
            }
        }
    }

    #[test]
    fn every_action_keeps_bones_and_feet_plausible_and_repeats_per_seed() {
        let b = body();
        for action in ACTIONS.into_iter().chain(LEG_ACTIONS).chain(FACE_ACTIONS) {
            let legs = LEG_ACTIONS.contains(&action);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
            let m = generate(&mut rng, action, 150, 30.0);
            assert_eq!(m.track.body.len(), 150);
            for (f, j) in m.track.body.iter().enumerate() {
                for (c, p, len) in [
                    (2, 1, b.upper_arm),
                    (3, 2, b.forearm),
                    (8, 7, b.thigh),
                    (9, 8, b.shin),
                ] {
                    assert!(
                        ((j[c] - j[p]).norm() - len).abs() < 1e-6,
                        "{action:?} frame {f} bone {c}"
                    );
                }
                // Feet stay on (not under) the floor, off it only in the leg actions; wrists
                // above it.
                let highest = if legs { 0.9 } else { 0.12 };
                for a in [9, 13] {
                    assert!(
                        j[a].y > 0.0 && j[a].y < highest,
                        "{action:?} frame {f}: ankle at {}",
                        j[a].y
                    );
                }
                assert!(j[3].y > 0.0 && j[6].y > 0.0, "{action:?} frame {f}");
                // Toes stay a foot's length from their ankle, on or above the floor.
                for (t, a) in [(10, 9), (14, 13)] {
                    assert!(
                        ((j[t] - j[a]).norm() - b.foot).abs() < 0.02 && j[t].y >= 0.0,
                        "{action:?} frame {f}: toe {t}"
                    );
                }
                assert!(j.iter().all(|p| p.iter().all(|v| v.is_finite())));
            }
            // Consecutive frames move smoothly (no jumps above 4 m/s at 30 fps).
            for w in m.track.body.windows(2) {
                for (j, (a, b)) in w[0].iter().zip(&w[1]).enumerate() {
                    assert!(
                        (b - a).norm() < 4.0 / 30.0,
                        "{action:?} joint {j}: {} m/s",
                        (b - a).norm() * 30.0
                    );
                }
            }
            let mut again = rand_chacha::ChaCha8Rng::seed_from_u64(4);
            assert_eq!(
                generate(&mut again, action, 150, 30.0).track.body,
                m.track.body
            );
        }
    }

    #[test]
    fn actions_do_what_they_say() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let sit = generate(&mut rng, Action::Sit, 120, 30.0);
        let pelvis = |j: &[Joint; 15]| (j[7] + j[11]) / 2.0;
        let last = pelvis(sit.track.body.last().unwrap());
        assert!(last.y < 0.65, "seated pelvis at {}", last.y);
        assert!(sit.props.contains(&PropNeed::Seat));
        let wave = generate(&mut rng, Action::Wave, 90, 30.0);
        let high = wave.track.body[60];
        assert!(
            high[3].y > high[1].y || high[6].y > high[4].y,
            "a wrist above its shoulder"
        );
        let typing = generate(&mut rng, Action::Type, 90, 30.0);
        assert!(matches!(typing.props.last(), Some(PropNeed::Desk { .. })));
        let j = typing.track.body[45];
        // Both hands in front of the body at desk height, palms down.
        for (w, n) in [(3, 1), (6, 0)] {
            assert!(j[w].z > pelvis(&j).z + 0.2, "wrist in front");
            assert!(typing.track.palm_normal[45][n].y < -0.8);
        }
        let bend = generate(&mut rng, Action::Bend, 120, 30.0);
        let lowest = bend
            .track
            .body
            .iter()
            .map(|j| j[3].y.min(j[6].y))
            .fold(9.0, f64::min);
        assert!(lowest < 0.4, "hands go down towards the floor: {lowest}");
    }

    #[test]
    fn leg_actions_lift_the_knees_and_kick_while_the_other_foot_stands() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let hip_y = |j: &[Joint; 15]| (j[7].y + j[11].y) / 2.0;
        let march = generate(&mut rng, Action::March, 150, 30.0);
        // Each knee comes within 0.3 m of hip height at some frame, each in turn.
        for knee in [8, 12] {
            let best = march
                .track
                .body
                .iter()
                .map(|j| hip_y(j) - j[knee].y)
                .fold(9.0, f64::min);
            assert!(best < 0.3, "knee {knee} stays {best} m below the hips");
        }
        let kick = generate(&mut rng, Action::Kick, 150, 30.0);
        let mut kicked = false;
        for j in &kick.track.body {
            let (low, high) = (j[9].y.min(j[13].y), j[9].y.max(j[13].y));
            // One foot always stands.
            assert!(low < 0.12, "both feet off the floor: {low}");
            kicked |= high > 0.35;
        }
        assert!(kicked, "no foot rose above 0.35 m");
        // The ordinary actions never draw these.
        assert!(LEG_ACTIONS.iter().all(|a| !ACTIONS.contains(a)));
        assert!(FACE_ACTIONS.iter().all(|a| !ACTIONS.contains(a)));
    }
}
