//! Refinement methods scored on test benches (`egomocap eval prior`): held-out clips with
//! simulated network errors, or a pose file against its synthetic dataset's labels, sequence
//! by sequence. Errors are in millimetres (`egomocap_nets::prior::simulate::score`).

use std::path::Path;
use std::time::Instant;

use egomocap_nets::posefile::Poses;
use egomocap_nets::prior::data::{whole_body_of, Corpus};
use egomocap_nets::prior::features::WholeBody;
use egomocap_nets::prior::simulate::{score, simulate, ErrorModel, MotionScores};
use egomocap_nets::prior::{Observation, PriorModel, RefineSettings, Sampler};
use egomocap_synth::reader::Dataset;

use crate::error::{bad_input, PipelineError};
use crate::refine::{observation, prior_settings, run_method, Method};
use crate::score::labelled_frames;

/// A test set: truth and observations per sequence.
pub struct Bench {
    /// Per sequence, per frame: the true whole body.
    pub truth: Vec<Vec<WholeBody>>,
    /// Per sequence: what the refiner sees.
    pub observed: Vec<Observation>,
    /// Whether the observations carry hand estimates.
    pub hands: bool,
}

/// The sequences of `corpus` with simulated network errors (`ErrorModel::default`, drawn from
/// `seed` and each sequence's number) as the observations.
pub fn simulated_bench(corpus: &Corpus, seed: u64) -> Bench {
    let m = ErrorModel::default();
    let observed = corpus
        .sequences
        .iter()
        .enumerate()
        .map(|(i, t)| simulate(t, &m, seed, i as u64 + 1))
        .collect();
    Bench {
        truth: corpus.sequences.clone(),
        observed,
        hands: true,
    }
}

/// The estimates of a pose file against a dataset's labels, sequence by sequence (the pose
/// file's sequences, docs/pose-file.md), as one bench. The dataset must be at the prior's frame
/// rate `prior_fps`: these sequences are scored or learned from frame by frame, as the prior
/// sees them.
pub fn paired_sequences(pred: &Path, data: &Path, prior_fps: f64) -> Result<Bench, PipelineError> {
    let poses = Poses::read(pred).map_err(|e| bad_input!("{e}"))?;
    let ds = Dataset::open(data).map_err(|e| bad_input!("{e}"))?;
    let fps = ds.meta.settings.fps;
    if !egomocap_nets::prior::resample::same_rate(fps, prior_fps) {
        return Err(bad_input!(
            "{}: {fps} frames/s, the prior {prior_fps}: use a dataset rendered at the prior's \
             rate (`synth --fps {prior_fps}`)",
            data.display()
        ));
    }
    let labels =
        labelled_frames(&poses, &ds, data).map_err(|e| bad_input!("{}: {e}", pred.display()))?;
    let hands = poses.left_hand.is_some() && poses.right_hand.is_some();
    let (mut truths, mut observed) = (vec![], vec![]);
    for r in poses.sequences() {
        truths.push(
            labels[r.clone()]
                .iter()
                .map(|l| whole_body_of(&l.body, &l.hands[0], &l.hands[1]))
                .collect(),
        );
        observed.push(observation(&poses, r));
    }
    Ok(Bench {
        truth: truths,
        observed,
        hands,
    })
}

/// The body network's predictions of a dataset against its labels, split into two benches
/// (even and odd sequences: tuning, testing).
pub fn prediction_benches(
    pred: &Path,
    data: &Path,
    prior_fps: f64,
) -> Result<(Bench, Bench), PipelineError> {
    let Bench {
        truth: truths,
        observed,
        hands,
    } = paired_sequences(pred, data, prior_fps)?;
    let mut benches = [
        Bench {
            truth: vec![],
            observed: vec![],
            hands,
        },
        Bench {
            truth: vec![],
            observed: vec![],
            hands,
        },
    ];
    for (i, (t, o)) in truths.into_iter().zip(observed).enumerate() {
        let b = &mut benches[1 - i % 2];
        b.truth.push(t);
        b.observed.push(o);
    }
    let [tune, test] = benches;
    if test.truth.is_empty() || tune.truth.is_empty() {
        return Err(bad_input!(
            "{}: fewer than two sequences; nothing to tune the baselines on",
            pred.display()
        ));
    }
    Ok((tune, test))
}

/// `method` on every sequence of `bench` (sequence i seeded with the settings' seed plus i):
/// its scores against the truth, and its time in seconds per 196 frames (the prior's window).
pub fn run_bench(
    model: Option<&PriorModel>,
    bench: &Bench,
    method: Method,
    base: &RefineSettings,
) -> (MotionScores, f64) {
    let clock = Instant::now();
    let pred: Vec<Vec<WholeBody>> = bench
        .observed
        .iter()
        .enumerate()
        .map(|(i, ob)| {
            let s = RefineSettings {
                seed: base.seed.wrapping_add(i as u64),
                ..base.clone()
            };
            run_method(model, ob, method, &s)
        })
        .collect();
    let secs = clock.elapsed().as_secs_f64();
    let frames: usize = bench.truth.iter().map(|t| t.len()).sum();
    (
        score(&pred, &bench.truth),
        secs / frames.max(1) as f64 * 196.0,
    )
}

/// Passes of the denoiser per window.
pub fn passes(method: Method, base: &RefineSettings, steps: usize) -> Option<usize> {
    let s = prior_settings(method, base, steps)?;
    Some(match s.sampler {
        Sampler::Ancestral => s.start_step,
        Sampler::Strided { passes, .. } => passes.min(s.start_step),
    })
}

/// The low-passes of `eval prior`'s slow-error line: σ = 4 and 16 frames, then the constant.
pub const SLOW_ERROR_SIGMAS: [Option<f64>; 3] = [Some(4.0), Some(16.0), None];
