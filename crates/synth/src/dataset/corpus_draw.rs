//! A motion corpus's clips as the generator's sources: weighted so that the large kinds of
//! motion (idle standing, walking) do not drown the rest (docs/motion-corpus.md).

use egomocap_data::corpus::{Corpus, Split};
use rand::seq::SliceRandom;
use rand::SeedableRng;

use super::MotionSource;

/// Slots of the weighted round-robin a corpus's clips are drawn through (sequence i plays
/// slot i mod SLOTS).
pub const CORPUS_SLOTS: usize = 1024;

/// The corpus has no clip in the split asked for.
#[derive(Debug, thiserror::Error)]
#[error("no clips in its {0} split")]
pub struct EmptySplit(pub &'static str);

/// The clips of one split as a list of at least [`CORPUS_SLOTS`] sources in which each clip
/// appears in proportion to its weight — each kind of motion weighted by the square root of
/// its minutes, each clip within its kind by its own minutes, every clip at least once — in
/// an order shuffled from the corpus alone, so that sequence i's motion depends on the corpus
/// and i only.
pub fn corpus_sources(corpus: &Corpus, split: Split) -> Result<Vec<MotionSource>, EmptySplit> {
    let clips: Vec<_> = corpus.split(split).collect();
    if clips.is_empty() {
        return Err(EmptySplit(split.name()));
    }
    let mut kind_minutes = std::collections::BTreeMap::<&str, f64>::new();
    for (c, _) in &clips {
        *kind_minutes.entry(c.kind.as_str()).or_default() += c.seconds() / 60.0;
    }
    let kind_total: f64 = kind_minutes.values().map(|m| m.sqrt()).sum();
    let weights: Vec<f64> = clips
        .iter()
        .map(|(c, _)| {
            let km = kind_minutes[c.kind.as_str()];
            km.sqrt() / kind_total * (c.seconds() / 60.0) / km
        })
        .collect();
    let counts = largest_remainders(&weights, CORPUS_SLOTS.max(clips.len()));
    let mut list: Vec<usize> = counts
        .iter()
        .enumerate()
        .flat_map(|(i, &n)| std::iter::repeat_n(i, n))
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(clips.len() as u64);
    list.shuffle(&mut rng);
    Ok(list
        .iter()
        .map(|&i| MotionSource {
            name: clips[i].0.id.clone(),
            track: clips[i].1.clone(),
        })
        .collect())
}

/// Whole-number counts summing to `slots` in proportion to `weights` (which sum to 1), each
/// at least 1: the floors, then one more to the largest remainders in turn.
fn largest_remainders(weights: &[f64], slots: usize) -> Vec<usize> {
    let exact: Vec<f64> = weights.iter().map(|w| w * slots as f64).collect();
    let mut counts: Vec<usize> = exact.iter().map(|e| (e.floor() as usize).max(1)).collect();
    let mut order: Vec<usize> = (0..weights.len()).collect();
    order.sort_by(|&a, &b| (exact[b] - exact[b].floor()).total_cmp(&(exact[a] - exact[a].floor())));
    let mut k = 0;
    while counts.iter().sum::<usize>() < slots {
        counts[order[k % order.len()]] += 1;
        k += 1;
    }
    counts
}

/// The clips of one split, each once, in the manifest's order (for held-out evaluation,
/// where weighting would repeat clips).
pub fn corpus_clips(corpus: &Corpus, split: Split) -> Vec<MotionSource> {
    corpus
        .split(split)
        .map(|(c, t)| MotionSource {
            name: c.id.clone(),
            track: t.clone(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn largest_remainders_sum_to_the_slots_in_proportion() {
        // 0.5 / 0.3 / 0.2 of 10 slots are whole: exactly 5, 3, 2.
        assert_eq!(largest_remainders(&[0.5, 0.3, 0.2], 10), vec![5, 3, 2]);
        // 1/3 each of 10: floors 3, 3, 3 and one more to the first of equal remainders.
        let c = largest_remainders(&[1.0 / 3.0; 3], 10);
        assert_eq!(c.iter().sum::<usize>(), 10);
        assert!(c.iter().all(|&n| n == 3 || n == 4), "{c:?}");
        // A tiny weight still gets its one slot.
        let c = largest_remainders(&[0.999, 0.001], 10);
        assert_eq!(c[1], 1);
        assert!(c.iter().sum::<usize>() >= 10);
    }
}
