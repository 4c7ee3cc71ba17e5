//! Sequences at another frame rate than the prior's: the observation is resampled to the
//! prior's rate (a local linear fit in time, [`resample_observation`]), refined there, and the
//! refined joints are interpolated back at the sequence's own frame times. The prior learned
//! motion at its training rate (`PriorConfig::fps`); a 60 frames/s sequence refined as if it
//! were 30 would have every motion played at half speed.

use super::features::{WholeBody, WHOLE};
use super::refine::Observation;

/// The times of the resampled frames, in frames of the source: `k · from / to` for
/// `k = 0, 1, …`, the last one placed on the source's last frame so that the resampled
/// sequence spans all of it (its last step is then shorter than the others). One time (0)
/// for a sequence of one frame, none for an empty one.
pub fn resampled_times(frames: usize, from_fps: f64, to_fps: f64) -> Vec<f64> {
    if frames == 0 {
        return Vec::new();
    }
    let last = (frames - 1) as f64;
    let step = from_fps / to_fps;
    // The small tolerance keeps a time that is a whole frame up to rounding from adding a
    // frame of its own.
    let count = (last / step - 1e-9).ceil().max(0.0) as usize + 1;
    (0..count).map(|k| (k as f64 * step).min(last)).collect()
}

/// `poses` linearly interpolated at the fractional frame positions `at` (each within
/// `0..=len − 1`).
fn interpolate(poses: &[WholeBody], at: &[f64]) -> Vec<WholeBody> {
    at.iter()
        .map(|&x| {
            let i = (x.floor() as usize).min(poses.len() - 1);
            let w = (x - i as f64) as f32;
            match poses.get(i + 1) {
                Some(b) if w > 0.0 => {
                    let a = &poses[i];
                    std::array::from_fn(|j| {
                        std::array::from_fn(|c| a[j][c] + w * (b[j][c] - a[j][c]))
                    })
                }
                _ => poses[i],
            }
        })
        .collect()
}

/// The weights of the source frames for a value at the fractional frame `x`: a local linear fit
/// (weighted least squares of a line through the frames within `half_width` of `x`, weighted by
/// a triangle), read at `x`. With `half_width` 1 this is linear interpolation between the two
/// neighbours; wider, it averages the frames a coarser rate leaves out instead of dropping them,
/// and it keeps motion linear in time exact up to the sequence's ends (a plain weighted mean
/// would pull the ends inwards).
fn local_linear_weights(x: f64, half_width: f64, len: usize) -> Vec<(usize, f64)> {
    let first = (x - half_width).ceil().max(0.0) as usize;
    let last = ((x + half_width).floor() as usize).min(len - 1);
    let taps: Vec<(usize, f64, f64)> = (first..=last)
        .map(|i| {
            let d = i as f64 - x;
            (i, d, (1.0 - d.abs() / half_width).max(0.0))
        })
        .filter(|&(_, _, w)| w > 0.0)
        .collect();
    let (s0, s1, s2) = taps.iter().fold((0.0, 0.0, 0.0), |(a, b, c), &(_, d, w)| {
        (a + w, b + w * d, c + w * d * d)
    });
    let det = s0 * s2 - s1 * s1;
    if det <= 1e-12 * s0 * s0.max(1.0) {
        // One frame (or frames all on one side at one distance): their mean.
        return taps.iter().map(|&(i, _, w)| (i, w / s0)).collect();
    }
    taps.iter()
        .map(|&(i, d, w)| (i, w * (s2 - s1 * d) / det))
        .collect()
}

/// The observation at the frame times `at` ([`resampled_times`], evenly spaced but for the
/// last): joints and uncertainties by a local linear fit over the source frames within one
/// step of each time ([`local_linear_weights`]; linear interpolation when the step is at most
/// one frame, i.e. when the source is the slower), uncertainties clamped to [0, 1].
pub fn resample_observation(ob: &Observation, at: &[f64]) -> Observation {
    if ob.poses.is_empty() {
        return ob.clone();
    }
    let step = match at {
        [a, b, ..] => b - a,
        _ => 1.0,
    };
    let half_width = step.max(1.0);
    let n = ob.poses.len();
    let mut poses = Vec::with_capacity(at.len());
    let mut uncertainty = Vec::with_capacity(at.len());
    for &x in at {
        let taps = local_linear_weights(x, half_width, n);
        let mut p = [[0f64; 3]; WHOLE];
        let mut u = [0f64; WHOLE];
        for &(i, w) in &taps {
            for (acc, joint) in p.iter_mut().zip(&ob.poses[i]) {
                for (a, &v) in acc.iter_mut().zip(joint) {
                    *a += w * f64::from(v);
                }
            }
            for (a, &v) in u.iter_mut().zip(&ob.uncertainty[i]) {
                *a += w * f64::from(v);
            }
        }
        poses.push(p.map(|q| q.map(|v| v as f32)));
        uncertainty.push(u.map(|v| v.clamp(0.0, 1.0) as f32));
    }
    Observation {
        poses,
        uncertainty,
        hands_missing: ob.hands_missing,
    }
}

/// Poses of the resampled frames (at the source times `at`, increasing) interpolated back at
/// each of the source's `frames` frames.
pub fn back_to_source(resampled: &[WholeBody], at: &[f64], frames: usize) -> Vec<WholeBody> {
    assert_eq!(resampled.len(), at.len(), "one pose per resampled time");
    if resampled.is_empty() {
        return Vec::new();
    }
    // Each source frame as a fractional position among the resampled frames.
    let mut k = 0;
    let positions: Vec<f64> = (0..frames)
        .map(|i| {
            let t = i as f64;
            while k + 1 < at.len() && at[k + 1] <= t {
                k += 1;
            }
            match at.get(k + 1) {
                Some(&next) if next > at[k] => k as f64 + ((t - at[k]) / (next - at[k])).max(0.0),
                _ => k as f64,
            }
        })
        .collect();
    interpolate(resampled, &positions)
}

/// Whether two frame rates are the same for the refiner (no resampling needed).
pub fn same_rate(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pose whose every coordinate is `a + b·t` (t in seconds), different per joint.
    fn linear_pose(t: f64) -> WholeBody {
        std::array::from_fn(|j| {
            std::array::from_fn(|c| {
                (0.01 * j as f64 + 0.1 * c as f64 + (0.5 - 0.2 * c as f64) * t) as f32
            })
        })
    }

    fn close(a: &WholeBody, b: &WholeBody) -> bool {
        a.iter()
            .zip(b)
            .all(|(p, q)| p.iter().zip(q).all(|(x, y)| (x - y).abs() < 1e-5))
    }

    #[test]
    fn the_resampled_times_span_the_whole_sequence() {
        // 61 frames at 60/s: every second frame at 30/s.
        let t = resampled_times(61, 60.0, 30.0);
        assert_eq!(t.len(), 31);
        assert!(t.iter().enumerate().all(|(k, &x)| x == 2.0 * k as f64));
        // 10 frames at 25/s → 30/s: steps of 5/6 frame, the twelfth time (9.17) placed on
        // the last frame (9).
        let t = resampled_times(10, 25.0, 30.0);
        assert_eq!(t.len(), 12);
        assert!((t[1] - 5.0 / 6.0).abs() < 1e-12 && (t[10] - 25.0 / 3.0).abs() < 1e-12);
        assert_eq!(t[11], 9.0);
        // 62 frames at 60/s: frame 61 lies between two 30/s frames, so one more is added.
        assert_eq!(resampled_times(62, 60.0, 30.0).last(), Some(&61.0));
        assert_eq!(resampled_times(62, 60.0, 30.0).len(), 32);
        assert_eq!(resampled_times(1, 60.0, 30.0), [0.0]);
        assert!(resampled_times(0, 60.0, 30.0).is_empty());
        // Same rate: the frames themselves.
        assert_eq!(resampled_times(4, 30.0, 30.0), [0.0, 1.0, 2.0, 3.0]);
    }

    #[test]
    fn motion_linear_in_time_survives_the_round_trip_exactly() {
        for (n, from) in [(61usize, 60.0), (40, 90.0), (23, 25.0), (17, 24.0)] {
            let poses: Vec<WholeBody> = (0..n).map(|i| linear_pose(i as f64 / from)).collect();
            let ob = Observation {
                uncertainty: (0..n).map(|i| [i as f32 / n as f32; WHOLE]).collect(),
                poses,
                hands_missing: false,
            };
            let at = resampled_times(n, from, 30.0);
            let r = resample_observation(&ob, &at);
            // The resampled frames are the motion at the prior's frame times (the last one at
            // the sequence's end).
            for (k, (p, &x)) in r.poses.iter().zip(&at).enumerate() {
                assert!(close(p, &linear_pose(x / from)), "{from}/s, frame {k}");
            }
            assert!((r.uncertainty[1][7] - (at[1] / n as f64) as f32).abs() < 1e-6);
            let back = back_to_source(&r.poses, &at, n);
            assert_eq!(back.len(), n);
            for (i, p) in back.iter().enumerate() {
                assert!(close(p, &ob.poses[i]), "{from}/s, frame {i}");
            }
        }
    }

    #[test]
    fn a_slower_rate_averages_the_frames_it_leaves_out() {
        // 60 frames/s alternating ±5 mm about a still pose: dropping every second frame would
        // keep +5 mm everywhere; the fit over the frames within one step averages it away
        // (triangle weights ½, 1, ½ on −5, +5, −5).
        let still = linear_pose(0.0);
        let poses: Vec<WholeBody> = (0..61)
            .map(|i| {
                let e = if i % 2 == 0 { 0.005 } else { -0.005 };
                still.map(|p| p.map(|v| v + e))
            })
            .collect();
        let ob = Observation {
            uncertainty: vec![[0.5; WHOLE]; 61],
            poses,
            hands_missing: true,
        };
        let at = resampled_times(61, 60.0, 30.0);
        let r = resample_observation(&ob, &at);
        for p in &r.poses[1..r.poses.len() - 1] {
            assert!(close(p, &still));
        }
        assert!(r.hands_missing);
        assert!(r
            .uncertainty
            .iter()
            .all(|u| u.iter().all(|&v| (v - 0.5).abs() < 1e-6)));
    }

    #[test]
    fn back_to_source_interpolates_between_the_resampled_frames() {
        // Two resampled frames at source times 0 and 2: source frame 1 is their mean.
        let a = [[0.0f32, 1.0, 2.0]; WHOLE];
        let b = [[2.0f32, 3.0, 6.0]; WHOLE];
        let back = back_to_source(&[a, b], &[0.0, 2.0], 3);
        assert_eq!(back[0], a);
        assert_eq!(back[1], [[1.0, 2.0, 4.0]; WHOLE]);
        assert_eq!(back[2], b);
    }

    #[test]
    fn rates_are_the_same_up_to_rounding() {
        assert!(same_rate(30.0, 30.0));
        assert!(same_rate(30.0, 30.0 + 1e-12));
        assert!(!same_rate(30.0, 29.97));
    }
}
