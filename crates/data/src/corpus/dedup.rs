//! Near-duplicate clips: the same take exported on two rigs (DATA.md lists several) must count
//! once, or it leaks across the split. Clips are compared by what the motion is, not by
//! their files: each frame becomes the directions of its 14 body-15 bones in a frame that
//! turns with the hips (so rigs whose worlds face different ways compare), and two clips are
//! copies when, at the best time offset, those directions differ by less than
//! [`DUPLICATE_DEG`] on average *and* their frame-to-frame changes correlate above
//! [`DUPLICATE_CORRELATION`]. The angle alone cannot tell a copy from another take of a
//! still pose: two idle takes of one person differ by 1.2°, two walks of one CMU subject by
//! 2.4°, while copies on two rigs differ by up to 3°; but only a copy moves in step.

use egomocap_skeleton::joints::BODY_PARENTS;
use egomocap_skeleton::mocap::body15::BodyTrack;
use egomocap_skeleton::Joint;

/// Mean bone-direction angle (degrees) below which two clips are one take. The copies in
/// ../shared/data measure below 6° and the closest distinct takes above 15° (docs/motion-corpus.md).
pub const DUPLICATE_DEG: f64 = 3.3;

/// Correlation of the frame-to-frame bone-direction changes above which two aligned clips move
/// in step (docs/motion-corpus.md).
pub const DUPLICATE_CORRELATION: f64 = 0.95;

/// Frames per second of the comparison.
const RATE: f64 = 10.0;

/// One clip's bone directions at [`RATE`], heading-normalised: `[frame][bone]`.
pub(crate) type Descriptor = Vec<[Joint; 14]>;

/// The clip's descriptor (the track must be at `fps` frames per second).
pub(crate) fn descriptor(track: &BodyTrack) -> Descriptor {
    let step = (track.fps / RATE).max(1.0);
    let mut out = Vec::new();
    let mut t = 0.0;
    while (t as usize) < track.body.len() {
        let f = &track.body[t as usize];
        let lateral = f[11] - f[7];
        let heading = lateral.z.atan2(lateral.x);
        let (s, c) = heading.sin_cos();
        // Turn about y so that the hips' left-pointing axis is +x.
        let turn = |v: Joint| Joint::new(c * v.x + s * v.z, v.y, -s * v.x + c * v.z);
        out.push(std::array::from_fn(|b| {
            let j = b + 1;
            turn(f[j] - f[BODY_PARENTS[j]])
                .try_normalize(1e-9)
                .unwrap_or_else(Joint::y)
        }));
        t += step;
    }
    out
}

fn frame_angle(a: &[Joint; 14], b: &[Joint; 14]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(u, v)| u.dot(v).clamp(-1.0, 1.0).acos())
        .sum::<f64>()
        / 14.0
}

/// Mean bone-direction angle between two clips at the best time offset, degrees: the shorter
/// slides along the longer (by up to a fifth of its length past either end), over offsets
/// where at least 80 % of it overlaps. Infinity when the lengths differ by more than 25 %.
pub(crate) fn descriptor_distance_deg(a: &Descriptor, b: &Descriptor) -> f64 {
    descriptor_match(a, b).0
}

/// Correlation of the frame-to-frame changes of `short` and `long[off..]` over their overlap.
fn change_correlation(short: &Descriptor, long: &Descriptor, off: isize) -> f64 {
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for i in 0..short.len().saturating_sub(1) {
        let j = i as isize + off;
        if j < 0 || j as usize + 1 >= long.len() {
            continue;
        }
        let j = j as usize;
        for b in 0..14 {
            let da = short[i + 1][b] - short[i][b];
            let db = long[j + 1][b] - long[j][b];
            sab += da.dot(&db);
            saa += da.dot(&da);
            sbb += db.dot(&db);
        }
    }
    sab / (saa * sbb).sqrt().max(1e-12)
}

/// (mean angle in degrees, change correlation) at the offset of least angle; see
/// [`descriptor_distance_deg`].
pub(crate) fn descriptor_match(a: &Descriptor, b: &Descriptor) -> (f64, f64) {
    let (short, long) = if a.len() <= b.len() { (a, b) } else { (b, a) };
    if short.is_empty() || (long.len() as f64) > 1.25 * short.len() as f64 + 2.0 {
        return (f64::INFINITY, 0.0);
    }
    let slack = short.len() as isize / 5;
    let mut best = f64::INFINITY;
    let mut best_off = 0;
    for off in -slack..=(long.len() as isize - short.len() as isize + slack) {
        let (mut sum, mut n) = (0.0, 0usize);
        for (i, s) in short.iter().enumerate() {
            let j = i as isize + off;
            if j >= 0 && (j as usize) < long.len() {
                sum += frame_angle(s, &long[j as usize]);
                n += 1;
            }
        }
        if n * 5 >= short.len() * 4 && sum / (n as f64) < best {
            best = sum / n as f64;
            best_off = off;
        }
    }
    if !best.is_finite() {
        return (f64::INFINITY, 0.0);
    }
    (best.to_degrees(), change_correlation(short, long, best_off))
}

/// Whether two descriptors are one take (see the module notes); the angle and correlation.
pub(crate) fn is_duplicate(a: &Descriptor, b: &Descriptor) -> (bool, f64, f64) {
    let (deg, corr) = descriptor_match(a, b);
    (
        deg < DUPLICATE_DEG && corr > DUPLICATE_CORRELATION,
        deg,
        corr,
    )
}

/// [`descriptor_distance_deg`] of two tracks at the same frame rate.
pub fn clip_distance_deg(a: &BodyTrack, b: &BodyTrack) -> f64 {
    descriptor_distance_deg(&descriptor(a), &descriptor(b))
}
