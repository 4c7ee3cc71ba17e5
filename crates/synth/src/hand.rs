//! A procedural hand: 21 MANO-order joints from a wrist frame, a hand length and finger angles;
//! grips (open, relaxed, fist, point, pinch, grasp) with smooth, per-finger staggered transitions.
//!
//! Hand frame: `axis` = wrist → fingers, `normal` = out of the palm, `thumb side` = `axis × normal`
//! for a right hand and `normal × axis` for a left hand (mirror images). Flexion turns a segment
//! towards the palm; abduction turns it about the palm normal, positive towards the thumb.

use egomocap_skeleton::Joint;
use rand::Rng;

/// Which hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

/// Angles of one finger, radians: flexion at the three joints (MCP, PIP, DIP — for the thumb
/// CMC, MCP, IP) and abduction at the base.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FingerAngles {
    pub flex: [f64; 3],
    pub abduction: f64,
}

/// A hand pose: thumb, index, middle, ring, pinky.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HandPose {
    pub fingers: [FingerAngles; 5],
}

/// Named grips.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Grip {
    Open,
    Relaxed,
    Fist,
    Point,
    Pinch,
    Grasp,
}

/// Every grip, for sampling.
pub const GRIPS: [Grip; 6] = [
    Grip::Open,
    Grip::Relaxed,
    Grip::Fist,
    Grip::Point,
    Grip::Pinch,
    Grip::Grasp,
];

fn finger(mcp: f64, pip: f64, dip: f64, abduction: f64) -> FingerAngles {
    FingerAngles {
        flex: [mcp.to_radians(), pip.to_radians(), dip.to_radians()],
        abduction: abduction.to_radians(),
    }
}

impl Grip {
    /// The grip's angles (degrees in the table below, converted).
    pub fn pose(self) -> HandPose {
        let spread = [0.0, 8.0, 0.0, -7.0, -15.0];
        let curl =
            |m: f64, p: f64, d: f64, i: usize| finger(m, p, d, spread[i] * (1.0 - m / 100.0));
        let fingers = match self {
            Grip::Open => [
                finger(0.0, 0.0, 0.0, 10.0),
                curl(0.0, 0.0, 0.0, 1),
                curl(0.0, 0.0, 0.0, 2),
                curl(0.0, 0.0, 0.0, 3),
                curl(0.0, 0.0, 0.0, 4),
            ],
            Grip::Relaxed => [
                finger(15.0, 15.0, 15.0, 0.0),
                curl(20.0, 30.0, 20.0, 1),
                curl(25.0, 35.0, 23.0, 2),
                curl(28.0, 38.0, 25.0, 3),
                curl(30.0, 40.0, 27.0, 4),
            ],
            Grip::Fist => [
                finger(35.0, 45.0, 40.0, -15.0),
                curl(85.0, 100.0, 65.0, 1),
                curl(88.0, 100.0, 65.0, 2),
                curl(88.0, 100.0, 65.0, 3),
                curl(90.0, 100.0, 65.0, 4),
            ],
            Grip::Point => [
                finger(35.0, 45.0, 40.0, -10.0),
                curl(5.0, 5.0, 3.0, 1),
                curl(88.0, 100.0, 65.0, 2),
                curl(88.0, 100.0, 65.0, 3),
                curl(90.0, 100.0, 65.0, 4),
            ],
            Grip::Pinch => [
                finger(30.0, 25.0, 20.0, -5.0),
                curl(40.0, 45.0, 30.0, 1),
                curl(30.0, 40.0, 27.0, 2),
                curl(35.0, 45.0, 30.0, 3),
                curl(40.0, 45.0, 30.0, 4),
            ],
            Grip::Grasp => [
                finger(25.0, 30.0, 25.0, -5.0),
                curl(45.0, 50.0, 33.0, 1),
                curl(48.0, 52.0, 35.0, 2),
                curl(50.0, 52.0, 35.0, 3),
                curl(52.0, 52.0, 35.0, 4),
            ],
        };
        HandPose { fingers }
    }
}

impl HandPose {
    /// Per-component linear blend, `t` in [0, 1].
    pub fn blend(&self, other: &HandPose, t: [f64; 5]) -> HandPose {
        let mut out = *self;
        for (i, f) in out.fingers.iter_mut().enumerate() {
            let (a, b) = (self.fingers[i], other.fingers[i]);
            for k in 0..3 {
                f.flex[k] = a.flex[k] + (b.flex[k] - a.flex[k]) * t[i];
            }
            f.abduction = a.abduction + (b.abduction - a.abduction) * t[i];
        }
        out
    }
}

/// Base of each finger in the hand frame as fractions of the hand length: (along the axis,
/// towards the thumb, out of the palm), and its phalanx lengths.
const FINGER_BASES: [([f64; 3], [f64; 3]); 5] = [
    ([0.12, 0.11, 0.03], [0.22, 0.17, 0.13]),
    ([0.44, 0.10, 0.0], [0.22, 0.13, 0.10]),
    ([0.45, 0.03, 0.0], [0.245, 0.155, 0.11]),
    ([0.43, -0.04, 0.0], [0.23, 0.15, 0.105]),
    ([0.39, -0.10, 0.0], [0.18, 0.10, 0.095]),
];

/// The hand frame (axis, thumb side, palm normal), orthonormal, from a possibly skewed axis and
/// normal; see the module documentation for the sides.
fn hand_frame(side: Side, axis: Joint, normal: Joint) -> (Joint, Joint, Joint) {
    let a = axis.try_normalize(1e-12).unwrap_or(-Joint::y());
    let n = (normal - a * normal.dot(&a))
        .try_normalize(1e-12)
        .unwrap_or_else(|| a.cross(&Joint::x()).normalize());
    let t = match side {
        Side::Right => a.cross(&n),
        Side::Left => n.cross(&a),
    };
    (a, t, n)
}

/// The 21 joints (MANO order) of a hand of `length` metres (wrist → middle fingertip, open)
/// at `wrist`, oriented by `axis` and `normal` (world, need not be exactly orthogonal).
pub fn joints(
    side: Side,
    length: f64,
    pose: &HandPose,
    wrist: Joint,
    axis: Joint,
    normal: Joint,
) -> [Joint; 21] {
    let (a, t, n) = hand_frame(side, axis, normal);
    let mut out = [wrist; 21];
    for (f, (base, phalanges)) in FINGER_BASES.iter().enumerate() {
        let ang = pose.fingers[f];
        let mut p = wrist + (a * base[0] + t * base[1] + n * base[2]) * length;
        // Rest direction: along the axis, the thumb pointing out to its side and a little
        // in front of the palm.
        let rest = if f == 0 {
            (a * 0.55 + t * 0.75 + n * 0.35).normalize()
        } else {
            a
        };
        // Abduction turns the finger within the palm plane, towards the thumb side.
        let sideways = (t - rest * t.dot(&rest)).normalize_or(&t);
        let r = (rest * ang.abduction.cos() + sideways * ang.abduction.sin()).normalize();
        // Flexion bends towards the palm; the thumb bends across it, towards the little finger.
        let bend_to = if f == 0 { (n - t * 0.6).normalize() } else { n };
        let b = (bend_to - r * bend_to.dot(&r)).normalize_or(&n);
        out[1 + 4 * f] = p;
        let mut total = 0.0;
        for k in 0..3 {
            total += ang.flex[k];
            p += (r * total.cos() + b * total.sin()) * phalanges[k] * length;
            out[2 + 4 * f + k] = p;
        }
    }
    out
}

trait NormalizeOr {
    fn normalize_or(&self, fallback: &Joint) -> Joint;
}

impl NormalizeOr for Joint {
    fn normalize_or(&self, fallback: &Joint) -> Joint {
        self.try_normalize(1e-12).unwrap_or(*fallback)
    }
}

/// Procedural finger motion: a chain of random grips held for 0.5–2.5 s, with 0.25–0.6 s
/// smoothstep transitions whose start is staggered per finger by up to 0.12 s.
pub fn procedural_motion<R: Rng>(rng: &mut R, frames: usize, fps: f64) -> Vec<HandPose> {
    grip_chain(rng, frames, fps, |rng| {
        GRIPS[rng.gen_range(0..GRIPS.len())].pose()
    })
}

/// A chain of grips drawn by `draw`, with the timing of [`procedural_motion`].
pub fn grip_chain<R: Rng>(
    rng: &mut R,
    frames: usize,
    fps: f64,
    mut draw: impl FnMut(&mut R) -> HandPose,
) -> Vec<HandPose> {
    let mut out = Vec::with_capacity(frames);
    let mut current = draw(rng);
    while out.len() < frames {
        let hold = (rng.gen_range(0.5..2.5) * fps) as usize;
        for _ in 0..hold.min(frames - out.len()) {
            out.push(current);
        }
        let next = draw(rng);
        let dur = rng.gen_range(0.25..0.6) * fps;
        let delays: [f64; 5] = std::array::from_fn(|_| rng.gen_range(0.0..0.12) * fps);
        let span = (dur + 0.12 * fps).ceil() as usize;
        for k in 0..span.min(frames.saturating_sub(out.len())) {
            let t = delays.map(|d| smoothstep(((k as f64 - d) / dur).clamp(0.0, 1.0)));
            out.push(current.blend(&next, t));
        }
        current = next;
    }
    out.truncate(frames);
    out
}

fn smoothstep(x: f64) -> f64 {
    x * x * (3.0 - 2.0 * x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    const L: f64 = 0.19;

    fn right(pose: &HandPose) -> [Joint; 21] {
        joints(
            Side::Right,
            L,
            pose,
            Joint::zeros(),
            -Joint::y(),
            Joint::z(),
        )
    }

    #[test]
    fn open_hand_has_the_requested_length_and_rigid_phalanges() {
        let open = right(&Grip::Open.pose());
        // Wrist → middle tip straight: 0.45 + 0.245 + 0.155 + 0.11 = 0.96 of L along the axis,
        // plus the small lateral offset of the middle finger.
        let tip = open[12];
        assert!(
            (tip.norm() - L * (0.96f64.powi(2) + 0.03f64.powi(2)).sqrt()).abs() < 1e-3,
            "{}",
            tip.norm()
        );
        for grip in GRIPS {
            let j = right(&grip.pose());
            for (f, (_, ph)) in FINGER_BASES.iter().enumerate() {
                for k in 0..3 {
                    let len = (j[2 + 4 * f + k] - j[1 + 4 * f + k]).norm();
                    assert!(
                        (len - ph[k] * L).abs() < 1e-9,
                        "{grip:?} finger {f} phalanx {k}: {len}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_fist_brings_the_tips_back_towards_the_palm() {
        let open = right(&Grip::Open.pose());
        let fist = right(&Grip::Fist.pose());
        for f in 1..5 {
            let tip = 4 + 4 * f;
            assert!(fist[tip].norm() < 0.6 * open[tip].norm(), "finger {f}");
            // Curled towards the palm side (+z here).
            assert!(
                fist[tip].z > 0.0,
                "finger {f} curls to the palm: {:?}",
                fist[tip]
            );
        }
    }

    #[test]
    fn left_and_right_hands_are_mirror_images() {
        let pose = Grip::Point.pose();
        let r = right(&pose);
        let l = joints(
            Side::Left,
            L,
            &pose,
            Joint::zeros(),
            -Joint::y(),
            Joint::z(),
        );
        // axis −y, normal +z: the thumb side is x for one hand and −x for the other.
        for (a, b) in r.iter().zip(&l) {
            assert!((a - Joint::new(-b.x, b.y, b.z)).norm() < 1e-12);
        }
        let open = right(&Grip::Open.pose());
        // Axis −y, palm +z: the anatomical position of a right hand seen from its owner, whose
        // right (the thumb side) is −x = axis × normal.
        assert!(
            open[4].x < -0.05,
            "an open right thumb points to −x: {:?}",
            open[4]
        );
    }

    #[test]
    fn procedural_motion_is_smooth_and_seeded() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let m = procedural_motion(&mut rng, 600, 30.0);
        assert_eq!(m.len(), 600);
        for w in m.windows(2) {
            for f in 0..5 {
                for k in 0..3 {
                    let step = (w[1].fingers[f].flex[k] - w[0].fingers[f].flex[k]).abs();
                    assert!(step < 0.35, "a {step} rad jump in one frame");
                }
            }
        }
        let mut again = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        assert_eq!(procedural_motion(&mut again, 600, 30.0), m);
    }
}

/// Recorded finger motion in the hand's own frame: per frame the 21 joints as coordinates
/// `(along the axis, towards the thumb, out of the palm)` in units of the hand's length, so a
/// clip drives a hand of any size and either side (the thumb side is mirrored for left hands).
#[derive(Debug, Clone, PartialEq)]
pub struct HandClip {
    /// Where it came from.
    pub source: String,
    pub fps: f64,
    pub frames: Vec<[Joint; 21]>,
}

impl HandClip {
    /// One hand of a Leap Motion take. The frame: axis = wrist → middle knuckle, thumb side =
    /// index knuckle − little knuckle (orthogonalised), palm normal = thumb side × axis for a
    /// right hand (axis × thumb side for a left one). The length unit is the take's wrist →
    /// middle fingertip chain length (constant: Leap's bones are rigid). `None` with fewer than
    /// two rows of that hand.
    pub fn from_leap(
        take: &egomocap_skeleton::mocap::leap::LeapTake,
        side: egomocap_skeleton::mocap::leap::Side,
    ) -> Option<Self> {
        let rows = take.side(side);
        let fps = take.fps(side)?;
        let first = &rows.first()?.joints;
        let length = (first[9] - first[0]).norm()
            + egomocap_skeleton::mocap::leap::middle_finger_length(first);
        if length.is_nan() || length <= 1e-3 {
            return None;
        }
        let right = side == egomocap_skeleton::mocap::leap::Side::Right;
        let frames = rows
            .iter()
            .map(|h| {
                let j = &h.joints;
                let a = (j[9] - j[0]).try_normalize(1e-9).unwrap_or(Joint::x());
                let across = j[5] - j[17];
                let t = (across - a * across.dot(&a))
                    .try_normalize(1e-9)
                    .unwrap_or(Joint::y());
                let n = if right { t.cross(&a) } else { a.cross(&t) };
                j.map(|p| {
                    let d = p - j[0];
                    Joint::new(d.dot(&a), d.dot(&t), d.dot(&n)) / length
                })
            })
            .collect();
        Some(HandClip {
            source: take.source.clone(),
            fps,
            frames,
        })
    }

    /// The local joints at time `t` seconds (looping), linearly interpolated.
    pub fn at(&self, t: f64) -> [Joint; 21] {
        let n = self.frames.len();
        let pos = (t * self.fps).rem_euclid(n as f64);
        let (i, f) = (pos.floor() as usize % n, pos.fract());
        let j = (i + 1) % n;
        std::array::from_fn(|k| self.frames[i][k] * (1.0 - f) + self.frames[j][k] * f)
    }
}

/// Places clip-local joints (see [`HandClip`]) at a wrist frame, like [`joints`] does for
/// procedural poses.
pub fn place_local(
    side: Side,
    length: f64,
    local: &[Joint; 21],
    wrist: Joint,
    axis: Joint,
    normal: Joint,
) -> [Joint; 21] {
    let (a, t, n) = hand_frame(side, axis, normal);
    local.map(|p| wrist + (a * p.x + t * p.y + n * p.z) * length)
}

#[cfg(test)]
mod clip_tests {
    use super::*;
    use egomocap_skeleton::mocap::leap::{LeapTake, Side as LeapSide};

    #[test]
    fn leap_clips_drive_either_hand_with_rigid_fingers() {
        let path = crate::test_data::data("hands/leap/pinch.csv");
        let take = LeapTake::from_path(&path).unwrap();
        let clip = HandClip::from_leap(&take, LeapSide::Right).unwrap();
        assert!(clip.frames.len() > 100);
        // In its own frame the wrist is the origin and the middle knuckle lies on the axis.
        for f in &clip.frames {
            assert!(f[0].norm() < 1e-12);
            assert!(f[9].y.abs() < 1e-9 && f[9].z.abs() < 1e-9 && f[9].x > 0.2);
            // The index knuckle is on the thumb side.
            assert!(f[5].y > 0.0);
        }
        let (wrist, axis, normal) = (Joint::new(0.1, 0.2, 0.5), -Joint::y(), Joint::z());
        let local = clip.at(0.37);
        let r = place_local(Side::Right, 0.19, &local, wrist, axis, normal);
        let l = place_local(Side::Left, 0.19, &local, wrist, axis, normal);
        assert!((r[0] - wrist).norm() < 1e-12);
        // Mirror images about the plane through the wrist spanned by axis and normal (x = 0.1 here).
        for (a, b) in r.iter().zip(&l) {
            assert!((a.x - 0.1 + (b.x - 0.1)).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12);
        }
        // Phalanx lengths stay constant over the clip (Leap's bones are rigid) once scaled.
        let lens: Vec<f64> = clip.frames.iter().map(|f| (f[6] - f[5]).norm()).collect();
        let (lo, hi) = lens
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
        assert!(hi - lo < 0.01, "{lo}..{hi}");
    }
}
