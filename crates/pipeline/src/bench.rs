//! Refinement methods scored on test benches (`egomocap eval prior`): held-out clips with
//! simulated network errors, or a pose file against its synthetic dataset's labels, sequence
//! by sequence. Errors are in millimetres (`egomocap_nets::prior::simulate::score`).

use std::path::Path;
use std::time::Instant;

use egomocap_nets::posefile::Poses;
use egomocap_nets::prior::data::{whole_body_of, Corpus};
use egomocap_nets::prior::features::WholeBody;
use egomocap_nets::prior::simulate::{
    error_autocorrelation, score, simulate, slow_error, ErrorModel, MotionScores,
};
use egomocap_nets::prior::{Mapping, Observation, PriorModel, RefineSettings, Sampler};
use egomocap_synth::reader::Dataset;

use crate::error::{bad_input, PipelineError};
use crate::refine::{
    mapping_name, observation, prior_settings, run_method, MappingKind, Method, PriorOptions,
};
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

/// What [`compare`] runs: the prior's options (its eta, scale and mapping; passes and samples
/// are each row's own), the fast sampler's passes, the mean-of-K rows, and whether to leave out
/// the rows that run every step.
#[derive(Debug, Clone)]
pub struct CompareOptions {
    pub prior: PriorOptions,
    pub fast_passes: usize,
    /// Also score the mean of this many fast samples per window (1: no such rows).
    pub mean_of: usize,
    pub fast_only: bool,
}

/// One row of [`compare`].
#[derive(Debug, Clone)]
pub struct MethodRow {
    pub name: String,
    /// Denoiser passes per window (`None`: no prior).
    pub passes: Option<usize>,
    pub scores: MotionScores,
    /// Seconds per 196 frames.
    pub seconds: f64,
}

/// What [`compare`] found: the tuned baselines' settings, the input's error structure and
/// every method's row (the input first).
#[derive(Debug, Clone)]
pub struct Comparison {
    /// Lag-1 autocorrelation of the input's error.
    pub autocorrelation: f64,
    /// The input's body error left if its part faster than σ = 4 and 16 frames, and then its
    /// constant part per sequence, were removed exactly (mm; [`SLOW_ERROR_SIGMAS`]).
    pub slow_error_mm: [f64; 3],
    /// Tuned Gaussian σ (frames), fixed u and paper-mapping scale.
    pub sigma: f64,
    pub fixed_u: f64,
    pub scale: f64,
    /// The start step of the prior's rows.
    pub start_step: usize,
    pub rows: Vec<MethodRow>,
}

/// Every refinement method on `test` (`egomocap eval prior`): the baselines' σ and u, and
/// unless given the paper mapping's scale, tuned on `tune` with the fast sampler; then the
/// input, Gaussian smoothing, the fixed-u prior, the prior with the uncertainty mapping (all
/// steps and fast), the other mappings, the mean-of-K rows, and for a conditioned prior its
/// own modes. `say` hears the progress.
pub fn compare(
    model: &PriorModel,
    tune: &Bench,
    test: &Bench,
    o: &CompareOptions,
    say: &dyn Fn(&str),
) -> Comparison {
    let observed: Vec<Vec<WholeBody>> = test.observed.iter().map(|o| o.poses.clone()).collect();
    let autocorrelation = error_autocorrelation(&observed, &test.truth);
    say(&format!(
        "input error autocorrelation (lag 1 frame): {autocorrelation:.3}"
    ));
    // How much of the input's error no smoothing over time can reach (an oracle on the truth).
    let slow = SLOW_ERROR_SIGMAS.map(|sigma| slow_error(&observed, &test.truth, sigma) * 1000.0);
    say(&format!(
        "input body error left if its part faster than σ = 4 / 16 frames were removed exactly: \
         {:.1} / {:.1} mm; its constant part per sequence: {:.1} mm",
        slow[0], slow[1], slow[2]
    ));
    // Every row says its own sampler and sample count; the options' passes and samples do not
    // apply.
    let base = RefineSettings {
        samples: 1,
        ..o.prior.settings(Mapping::Code)
    };
    // Tune on the tuning bench: the baselines' σ and u, and (unless given) the scale of the
    // paper mapping; the prior's settings with the fast sampler.
    let fast = Sampler::Strided {
        passes: o.fast_passes,
        eta: o.prior.eta,
    };
    let tune_grid = |grid: &[f64], make: &dyn Fn(f64) -> Method, what: &str| -> f64 {
        let mut best = (f64::MAX, grid[0]);
        for &x in grid {
            let (s, _) = run_bench(Some(model), tune, make(x), &base);
            if s.body_mpjpe < best.0 {
                best = (s.body_mpjpe, x);
            }
        }
        say(&format!(
            "{what} = {} (tuning MPJPE {:.1} mm)",
            best.1, best.0
        ));
        best.1
    };
    let sigma = tune_grid(
        &[0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0],
        &Method::Gaussian,
        "Gaussian σ (frames)",
    );
    let fixed_u = tune_grid(
        &[0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3],
        &|u| Method::Prior(Mapping::Fixed { u }, fast),
        "fixed u",
    );
    let scale = match o.prior.scale {
        Some(s) => s,
        None => tune_grid(
            &[0.03, 0.05, 0.07, 0.1, 0.13, 0.17, 0.2, 0.3, 0.5],
            &|scale| Method::Prior(Mapping::Paper { scale }, fast),
            "paper-mapping scale",
        ),
    };
    let mapping = match o.prior.mapping {
        MappingKind::Paper => Mapping::Paper { scale },
        MappingKind::Code => Mapping::Code,
    };
    let mut methods: Vec<(String, Method)> = vec![
        ("input".into(), Method::Input),
        (format!("gaussian σ={sigma}"), Method::Gaussian(sigma)),
        (
            format!("fixed u={fixed_u}"),
            Method::Prior(Mapping::Fixed { u: fixed_u }, Sampler::Ancestral),
        ),
        (
            format!("diffusion ({})", mapping_name(mapping)),
            Method::Prior(mapping, Sampler::Ancestral),
        ),
        (
            format!(
                "diffusion fast ({} passes, η={})",
                o.fast_passes, o.prior.eta
            ),
            Method::Prior(mapping, fast),
        ),
    ];
    if mapping != (Mapping::Paper { scale: 0.05 }) {
        methods.push((
            "diffusion (paper, scale 0.05)".into(),
            Method::Prior(Mapping::Paper { scale: 0.05 }, Sampler::Ancestral),
        ));
    }
    if mapping != Mapping::Code {
        methods.push((
            "diffusion (code mapping)".into(),
            Method::Prior(Mapping::Code, Sampler::Ancestral),
        ));
    }
    if o.fast_only {
        methods.retain(|(_, m)| !matches!(m, Method::Prior(_, Sampler::Ancestral)));
    }
    // One sample per row, except the mean-of-K rows: `--mean-of` fast samples averaged, with
    // and without the uncertainty (K = 4 is `refine`'s default).
    let mut methods: Vec<(String, Method, usize)> =
        methods.into_iter().map(|(n, m)| (n, m, 1)).collect();
    if o.mean_of > 1 {
        let k = o.mean_of;
        let at = methods.len().min(5);
        methods.insert(
            at,
            (
                format!("fixed u={fixed_u}, fast, mean of {k}"),
                Method::Prior(Mapping::Fixed { u: fixed_u }, fast),
                k,
            ),
        );
        methods.insert(
            at + 1,
            (
                format!("diffusion fast, mean of {k}"),
                Method::Prior(mapping, fast),
                k,
            ),
        );
    }
    if model.net.is_conditioned() {
        // The conditioned prior's own ways: the observation through its input only, from
        // pure noise and from the start step; and its unconditional mode, as the rows above.
        let k = o.mean_of.max(1);
        let big_t = model.meta.config.diffusion_steps;
        methods.push((
            format!("observed from T, no blend, fast, mean of {k}"),
            Method::Observed {
                start: big_t,
                sampler: fast,
            },
            k,
        ));
        methods.push((
            format!(
                "observed from step {}, no blend, fast, mean of {k}",
                base.start_step
            ),
            Method::Observed {
                start: base.start_step,
                sampler: fast,
            },
            k,
        ));
        methods.push((
            format!("unobserved (null condition), fast, mean of {k}"),
            Method::Unobserved(mapping, fast),
            k,
        ));
    }
    let mut rows = Vec::new();
    for (name, m, k) in &methods {
        say(&format!("running {name}"));
        let s = RefineSettings {
            samples: *k,
            ..base.clone()
        };
        let (score, t) = run_bench(Some(model), test, *m, &s);
        let p = passes(*m, &base, model.meta.config.diffusion_steps).map(|p| p * k);
        rows.push((name.clone(), p, score, t));
    }
    Comparison {
        autocorrelation,
        slow_error_mm: slow,
        sigma,
        fixed_u,
        scale,
        start_step: base.start_step,
        rows: rows
            .into_iter()
            .map(|(name, passes, scores, seconds)| MethodRow {
                name,
                passes,
                scores,
                seconds,
            })
            .collect(),
    }
}
