//! Training data of the motion prior: whole-body sequences in the egocentric camera frame,
//! made by putting the head-mounted rig on retargeted mocap (or procedural actions) exactly as
//! the image generator does (`synth::dataset::sample_motion`: random subject proportions,
//! mount jitter and shake, mirroring, speed 0.8–1.25, recorded or procedural fingers), and
//! windows cut from them.

use egomocap_synth::dataset::{sample_motion, MotionMix, MotionSource};
use egomocap_synth::hand::HandClip;
use egomocap_synth::motion::EgoFrame;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::features::{Normalisation, Representation, WholeBody, LEFT, RIGHT, WHOLE};

/// The whole-body pose of a labelled frame.
pub fn whole_body(f: &EgoFrame) -> WholeBody {
    whole_body_of(&f.body, &f.left_hand, &f.right_hand)
}

/// The whole-body pose of body-15 and both hands (MANO order), camera frame, metres.
pub fn whole_body_of(
    body: &[egomocap_skeleton::Joint; 15],
    left_hand: &[egomocap_skeleton::Joint; 21],
    right_hand: &[egomocap_skeleton::Joint; 21],
) -> WholeBody {
    let mut p = [[0f32; 3]; WHOLE];
    let put = |p: &mut WholeBody, at: usize, j: &egomocap_skeleton::Joint| {
        p[at] = [j.x as f32, j.y as f32, j.z as f32];
    };
    for (i, j) in body.iter().enumerate() {
        put(&mut p, i, j);
    }
    for (i, j) in left_hand.iter().enumerate() {
        put(&mut p, LEFT + i, j);
    }
    for (i, j) in right_hand.iter().enumerate() {
        put(&mut p, RIGHT + i, j);
    }
    p
}

/// How to draw a corpus of sequences.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CorpusSettings {
    pub sequences: usize,
    /// Frames per sequence (fewer when a clip is shorter).
    pub frames: usize,
    pub fps: f64,
    /// Share of procedural actions.
    pub procedural: f64,
    pub seed: u64,
}

/// Whole-body sequences, camera frame.
#[derive(Debug, Clone)]
pub struct Corpus {
    pub sequences: Vec<Vec<WholeBody>>,
    /// Motion source of each sequence.
    pub names: Vec<String>,
}

impl Corpus {
    /// Draws `s.sequences` sequences; sequence i depends on (seed, i) only, not on threads.
    pub fn draw(s: &CorpusSettings, sources: &[MotionSource], hands: &[HandClip]) -> Self {
        let drawn: Vec<(Vec<WholeBody>, String)> = (0..s.sequences)
            .into_par_iter()
            .map(|i| {
                let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
                rng.set_stream(i as u64 + 1);
                let m = sample_motion(
                    &mut rng,
                    sources,
                    hands,
                    i,
                    s.frames,
                    s.fps,
                    MotionMix::actions(s.procedural),
                );
                (m.frames.iter().map(whole_body).collect(), m.name)
            })
            .collect();
        let (sequences, names) = drawn.into_iter().unzip();
        Corpus { sequences, names }
    }

    pub fn frames(&self) -> usize {
        self.sequences.iter().map(|s| s.len()).sum()
    }

    /// Feature statistics of every frame.
    pub fn normalisation(&self, repr: Representation) -> Normalisation {
        let feats: Vec<Vec<f32>> = self
            .sequences
            .iter()
            .flatten()
            .map(|p| repr.encode(p))
            .collect();
        Normalisation::fit(feats.iter().map(|f| f.as_slice()), repr.dims())
    }
}

/// Frames `start..start + len` of `seq`, the last frame repeated past its end (sequences
/// shorter than a window).
pub fn window_of<T: Clone>(seq: &[T], start: usize, len: usize) -> Vec<T> {
    (0..len)
        .map(|i| seq[(start + i).min(seq.len() - 1)].clone())
        .collect()
}

/// Normalised features of a window, `len × dims` row-major.
pub fn window_features(
    seq: &[WholeBody],
    start: usize,
    len: usize,
    repr: Representation,
    norm: &Normalisation,
) -> Vec<f32> {
    let mut out = Vec::with_capacity(len * repr.dims());
    for p in window_of(seq, start, len) {
        let mut f = repr.encode(&p);
        norm.apply(&mut f);
        out.extend(f);
    }
    out
}

/// A random window: a sequence drawn in proportion to its usable starts, then a start.
pub fn random_window<R: Rng>(rng: &mut R, corpus: &Corpus, len: usize) -> (usize, usize) {
    let starts: Vec<usize> = corpus
        .sequences
        .iter()
        .map(|s| s.len().saturating_sub(len) + 1)
        .collect();
    let total: usize = starts.iter().sum();
    let mut k = rng.gen_range(0..total);
    for (i, n) in starts.iter().enumerate() {
        if k < *n {
            return (i, k);
        }
        k -= n;
    }
    unreachable!("k < total")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corpora_repeat_per_seed_and_hands_hang_at_the_wrists() {
        let s = CorpusSettings {
            sequences: 3,
            frames: 12,
            fps: 30.0,
            procedural: 1.0,
            seed: 9,
        };
        let a = Corpus::draw(&s, &[], &[]);
        let b = Corpus::draw(&s, &[], &[]);
        assert_eq!(a.sequences, b.sequences);
        assert_eq!(a.frames(), 36);
        for p in a.sequences.iter().flatten() {
            assert_eq!(p[LEFT], p[6]);
            assert_eq!(p[RIGHT], p[3]);
            // Below the camera, within reach of a body.
            assert!(p[0][2] > -0.5 && p[0][2] < 1.0 && p[0][1] > 0.0);
        }
        let other = Corpus::draw(&CorpusSettings { seed: 10, ..s }, &[], &[]);
        assert_ne!(a.sequences, other.sequences);
    }

    #[test]
    fn short_sequences_repeat_their_last_frame() {
        let mut seq = vec![[[0f32; 3]; WHOLE]; 3];
        for (i, p) in seq.iter_mut().enumerate() {
            p[0] = [i as f32, 0.0, 0.0];
        }
        let w = window_of(&seq, 1, 4);
        let xs: Vec<f32> = w.iter().map(|p| p[0][0]).collect();
        assert_eq!(xs, vec![1.0, 2.0, 2.0, 2.0]);
        let corpus = Corpus {
            sequences: vec![seq.clone(), vec![seq[0]; 10]],
            names: vec!["a".into(), "b".into()],
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..50 {
            let (i, s) = random_window(&mut rng, &corpus, 4);
            assert!(i < 2 && s + 4 <= corpus.sequences[i].len().max(4));
        }
    }
}
