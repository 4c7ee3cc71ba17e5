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
