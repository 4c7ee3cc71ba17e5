//! `mocap corpus stats`: minutes by source, kind, family and split, and a 2D map of the
//! pose space so a user sees what the corpus covers and what it lacks.

use std::collections::BTreeMap;

use egomocap_skeleton::Joint;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use super::{Corpus, Split};

/// Minutes and clips of one group.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Tally {
    pub clips: usize,
    pub minutes: f64,
}

/// What a corpus holds.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Stats {
    pub clips: usize,
    pub minutes: f64,
    pub subjects: usize,
    pub duplicates: usize,
    pub rejected: usize,
    /// By the first folder of the clip's id.
    pub by_source: BTreeMap<String, Tally>,
    pub by_kind: BTreeMap<String, Tally>,
    pub by_family: BTreeMap<String, Tally>,
    pub by_split: BTreeMap<String, Tally>,
    /// Minutes per kind within each split.
    pub kind_by_split: BTreeMap<String, BTreeMap<String, f64>>,
    /// Subjects per split.
    pub subjects_by_split: BTreeMap<String, Vec<String>>,
    /// Where each naming family puts the shoulders relative to the neck (issue 46's label
    /// shift: rigs disagree by up to 18 cm, so a renderer that draws one body must pick one).
    pub shoulders_by_family: BTreeMap<String, ShoulderLine>,
}

/// A naming family's shoulder convention, frame-weighted over its clips' every frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ShoulderLine {
    /// Mean angle between the neck → shoulder direction and the hips' midpoint → neck
    /// direction, degrees: above 90 the shoulders sit below the neck point (the anatomical
    /// neck base, as MakeHuman's `neck01` and most studio rigs put it), below 90 above it.
    pub angle_deg: f64,
    /// Mean height of the neck point above the shoulders along the hips → neck axis, metres
    /// (negative: the shoulders are higher).
    pub neck_above_shoulders_m: f64,
    /// Mean neck → shoulder distance, metres.
    pub neck_to_shoulder_m: f64,
    /// Frames measured.
    pub frames: usize,
}

impl ShoulderLine {
    /// Sums one frame (mo2cap2 order: neck 0, shoulders 1 and 4, hips 7 and 11) into the
    /// running totals; frames whose torso or shoulder vector vanishes are skipped.
    fn add(&mut self, f: &[Joint; 15]) {
        let Some(up) = (f[0] - (f[7] + f[11]) / 2.0).try_normalize(1e-9) else {
            return;
        };
        let mut sum = [0.0; 3];
        for s in [1, 4] {
            let d = f[s] - f[0];
            let Some(dir) = d.try_normalize(1e-9) else {
                return;
            };
            sum[0] += dir.dot(&up).clamp(-1.0, 1.0).acos().to_degrees() / 2.0;
            sum[1] += -d.dot(&up) / 2.0;
            sum[2] += d.norm() / 2.0;
        }
        self.angle_deg += sum[0];
        self.neck_above_shoulders_m += sum[1];
        self.neck_to_shoulder_m += sum[2];
        self.frames += 1;
    }

    /// Turns the totals into means.
    fn finish(&mut self) {
        let n = self.frames.max(1) as f64;
        self.angle_deg /= n;
        self.neck_above_shoulders_m /= n;
        self.neck_to_shoulder_m /= n;
    }
}

impl Stats {
    /// Counts the corpus.
    pub fn of(corpus: &Corpus) -> Self {
        let mut s = Stats {
            duplicates: corpus.manifest.duplicates.len(),
            rejected: corpus.manifest.rejected.len(),
            ..Default::default()
        };
        let mut subjects = std::collections::BTreeSet::new();
        for c in &corpus.manifest.clips {
            let m = c.seconds() / 60.0;
            s.clips += 1;
            s.minutes += m;
            subjects.insert(c.subject.clone());
            let source = c.id.split(['/', '\\']).next().unwrap_or(&c.id).to_string();
            for (map, key) in [
                (&mut s.by_source, source),
                (&mut s.by_kind, c.kind.clone()),
                (&mut s.by_family, c.family.clone()),
                (&mut s.by_split, c.split.name().to_string()),
            ] {
                let t = map.entry(key).or_default();
                t.clips += 1;
                t.minutes += m;
            }
            *s.kind_by_split
                .entry(c.split.name().to_string())
                .or_default()
                .entry(c.kind.clone())
                .or_default() += m;
            let list = s
                .subjects_by_split
                .entry(c.split.name().to_string())
                .or_default();
            if !list.contains(&c.subject) {
                list.push(c.subject.clone());
            }
        }
        for (clip, track) in corpus.manifest.clips.iter().zip(&corpus.tracks) {
            let line = s
                .shoulders_by_family
                .entry(clip.family.clone())
                .or_default();
            for f in &track.body {
                line.add(f);
            }
        }
        for line in s.shoulders_by_family.values_mut() {
            line.finish();
        }
        s.subjects = subjects.len();
        s
    }
}

/// A pose as the map compares it: body-15 relative to the hips' midpoint, turned about the
/// vertical so the hips face +z, divided by the body's size (a 42-number vector without the
/// neck, which anchors nothing).
fn pose_vector(f: &[Joint; 15]) -> Vec<f64> {
    let pelvis = (f[7] + f[11]) / 2.0;
    let lateral = f[11] - f[7];
    let heading = lateral.z.atan2(lateral.x);
    let (s, c) = heading.sin_cos();
    let size = (f[0] - pelvis).norm().max(1e-6);
    let mut v = Vec::with_capacity(45);
    for j in f.iter() {
        let d = j - pelvis;
        v.extend([
            (c * d.x + s * d.z) / size,
            d.y / size,
            (-s * d.x + c * d.z) / size,
        ]);
    }
    v
}

/// A 2D map of the corpus's poses: every `step`-th frame's [`pose_vector`] projected on the
/// two principal components of them all. Returns (x, y, split) per sampled frame and the
/// share of the variance the two components hold.
pub fn pose_embedding(corpus: &Corpus, step: usize) -> (Vec<(f64, f64, Split)>, f64) {
    let mut rows = Vec::new();
    let mut splits = Vec::new();
    for (clip, track) in corpus.manifest.clips.iter().zip(&corpus.tracks) {
        for f in (0..track.body.len()).step_by(step.max(1)) {
            rows.push(pose_vector(&track.body[f]));
            splits.push(clip.split);
        }
    }
    project(&rows, &splits)
}

fn project(rows: &[Vec<f64>], splits: &[Split]) -> (Vec<(f64, f64, Split)>, f64) {
    if rows.len() < 3 {
        return (Vec::new(), 0.0);
    }
    let d = rows[0].len();
    let x = DMatrix::from_fn(rows.len(), d, |i, j| rows[i][j]);
    let mean: DVector<f64> = x.row_mean().transpose();
    let centred = DMatrix::from_fn(rows.len(), d, |i, j| x[(i, j)] - mean[j]);
    let cov = centred.transpose() * &centred / (rows.len() - 1) as f64;
    let eig = nalgebra::SymmetricEigen::new(cov);
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let total: f64 = eig.eigenvalues.iter().map(|v| v.max(0.0)).sum();
    let share = (eig.eigenvalues[order[0]] + eig.eigenvalues[order[1]]) / total.max(1e-12);
    let (a, b) = (
        eig.eigenvectors.column(order[0]),
        eig.eigenvectors.column(order[1]),
    );
    let points = (0..rows.len())
        .map(|i| {
            let r = centred.row(i);
            (r.dot(&a.transpose()), r.dot(&b.transpose()), splits[i])
        })
        .collect();
    (points, share)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shoulder_line_is_measured_from_the_torso() {
        // Hips at ±0.1 m, neck 0.5 m above their midpoint, shoulders 0.15 m out and 0.05 m
        // below the neck: angle = 90° + atan(0.05 / 0.15) = 108.43°, the neck 0.05 m above.
        let mut f = [Joint::zeros(); 15];
        f[7] = Joint::new(-0.1, 0.0, 0.0);
        f[11] = Joint::new(0.1, 0.0, 0.0);
        f[0] = Joint::new(0.0, 0.5, 0.0);
        f[1] = Joint::new(-0.15, 0.45, 0.0);
        f[4] = Joint::new(0.15, 0.45, 0.0);
        let mut line = ShoulderLine::default();
        line.add(&f);
        // A frame with the shoulders above the neck by as much: 71.57°, −0.05 m.
        let mut g = f;
        g[1].y = 0.55;
        g[4].y = 0.55;
        line.add(&g);
        // A degenerate frame (shoulder on the neck) is skipped, not averaged in as NaN.
        let mut h = f;
        h[1] = h[0];
        line.add(&h);
        line.finish();
        assert_eq!(line.frames, 2);
        let a = 90.0 + (0.05f64 / 0.15).atan().to_degrees();
        let b = 90.0 - (0.05f64 / 0.15).atan().to_degrees();
        assert!(
            (line.angle_deg - (a + b) / 2.0).abs() < 1e-9,
            "{}",
            line.angle_deg
        );
        assert!(line.neck_above_shoulders_m.abs() < 1e-12);
        assert!((line.neck_to_shoulder_m - 0.05f64.hypot(0.15)).abs() < 1e-12);
        let mut one = ShoulderLine::default();
        one.add(&f);
        one.finish();
        assert!((one.angle_deg - a).abs() < 1e-9);
        assert!((one.neck_above_shoulders_m - 0.05).abs() < 1e-12);
    }

    #[test]
    fn the_map_spreads_along_the_direction_of_most_variance() {
        // Points on a line in 3D plus small noise in one other direction: the first
        // coordinate carries the line's position.
        let rows: Vec<Vec<f64>> = (0..50)
            .map(|i| {
                let t = i as f64 / 10.0;
                vec![t, 2.0 * t, 0.01 * ((i * 7) % 5) as f64]
            })
            .collect();
        let splits = vec![Split::Train; rows.len()];
        let (pts, share) = project(&rows, &splits);
        assert!(share > 0.999, "{share}");
        let span = |k: usize| {
            let v: Vec<f64> = pts.iter().map(|p| if k == 0 { p.0 } else { p.1 }).collect();
            v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
        };
        // The line spans 4.9 · √5 ≈ 10.96 along the first component.
        assert!((span(0) - 4.9 * 5f64.sqrt()).abs() < 1e-3, "{}", span(0));
        assert!(span(1) < 0.05);
    }
}
