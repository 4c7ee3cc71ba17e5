//! Sequences at another frame rate than the prior's: the observation is resampled to the
//! prior's rate (linear interpolation in time), refined there, and the refined joints are
//! interpolated back at the sequence's own frame times. The prior learned motion at its
//! training rate (`PriorConfig::fps`); a 60 frames/s sequence refined as if it were 30 would
//! have every motion played at half speed.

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

/// `series` linearly interpolated at the fractional frame positions `at` (each within
/// `0..=len − 1`), `lerp(a, b, w)` mixing two neighbours with weight `w` on `b`.
fn interpolate<T: Copy>(series: &[T], at: &[f64], lerp: impl Fn(&T, &T, f32) -> T) -> Vec<T> {
    at.iter()
        .map(|&x| {
            let i = (x.floor() as usize).min(series.len() - 1);
            let w = (x - i as f64) as f32;
            match series.get(i + 1) {
                Some(next) if w > 0.0 => lerp(&series[i], next, w),
                _ => series[i],
            }
        })
        .collect()
}

fn lerp_pose(a: &WholeBody, b: &WholeBody, w: f32) -> WholeBody {
    std::array::from_fn(|j| std::array::from_fn(|c| a[j][c] + w * (b[j][c] - a[j][c])))
}

fn lerp_uncertainty(a: &[f32; WHOLE], b: &[f32; WHOLE], w: f32) -> [f32; WHOLE] {
    std::array::from_fn(|j| a[j] + w * (b[j] - a[j]))
}

/// The observation at the frame times `at` ([`resampled_times`]): joints and uncertainties
/// interpolated linearly.
pub fn resample_observation(ob: &Observation, at: &[f64]) -> Observation {
    if ob.poses.is_empty() {
        return ob.clone();
    }
    Observation {
        poses: interpolate(&ob.poses, at, lerp_pose),
        uncertainty: interpolate(&ob.uncertainty, at, lerp_uncertainty),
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
    interpolate(resampled, &positions, lerp_pose)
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
