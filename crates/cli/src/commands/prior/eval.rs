//! `egomocap eval prior`: every refinement method on the simulated and the recorded benches.

use super::train::{motions, names};
use super::*;

/// A test set: truth and observations per sequence.
pub(super) struct Bench {
    truth: Vec<Vec<WholeBody>>,
    observed: Vec<Observation>,
    /// Whether the observations carry hand estimates.
    hands: bool,
}

pub(super) fn simulated_bench(corpus: &Corpus, seed: u64) -> Bench {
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
/// file's sequences, docs/pose-file.md): the truth, the observations, and whether those have
/// hands. The dataset must be at the prior's frame rate `prior_fps`: these sequences are scored or
/// learned from frame by frame, as the prior sees them.
pub(super) fn paired_sequences(
    pred: &Path,
    data: &Path,
    prior_fps: f64,
) -> Result<(Vec<Vec<WholeBody>>, Vec<Observation>, bool)> {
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
    Ok((truths, observed, hands))
}

/// The body network's predictions of a dataset against its labels, split into two benches
/// (even and odd sequences: tuning, testing).
pub(super) fn prediction_benches(
    pred: &Path,
    data: &Path,
    prior_fps: f64,
) -> Result<(Bench, Bench)> {
    let (truths, observed, hands) = paired_sequences(pred, data, prior_fps)?;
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

pub(super) fn run_bench(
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
pub(super) fn passes(method: Method, base: &RefineSettings, steps: usize) -> Option<usize> {
    let s = prior_settings(method, base, steps)?;
    Some(match s.sampler {
        Sampler::Ancestral => s.start_step,
        Sampler::Strided { passes, .. } => passes.min(s.start_step),
    })
}

/// The low-passes of `eval prior`'s slow-error line: σ = 4 and 16 frames, then the constant.
pub(super) const SLOW_ERROR_SIGMAS: [Option<f64>; 3] = [Some(4.0), Some(16.0), None];

pub fn eval(args: &EvalPriorArgs) -> Result<()> {
    let model = load_prior(&args.refine)?;
    let config = model.meta.config.clone();
    let (tune, test, source) = match (&args.predictions, &args.data) {
        (Some(p), Some(d)) => {
            let (a, b) = prediction_benches(p, d, config.fps)?;
            (
                a,
                b,
                format!(
                    "body-network predictions {} on {}",
                    p.display(),
                    d.display()
                ),
            )
        }
        _ => {
            let m = motions(&args.corpus)?;
            if m.test.is_empty() {
                return Err(bad_input!(
                    "none of --test-clips {:?} is among the motions",
                    args.corpus.test_clips
                ));
            }
            eprintln!(
                "drawing {} test and {} tuning sequences",
                args.sequences, args.val_sequences
            );
            let test_corpus = Corpus::draw(
                &CorpusSettings {
                    sequences: args.sequences,
                    frames: args.frames,
                    fps: config.fps,
                    procedural: 0.0,
                    seed: args.data_seed,
                },
                &m.test,
                &m.test_hands,
            );
            let tune_corpus = Corpus::draw(
                &CorpusSettings {
                    sequences: args.val_sequences,
                    frames: args.frames,
                    fps: config.fps,
                    procedural: args.corpus.procedural,
                    seed: args.data_seed.wrapping_add(1),
                },
                &m.train,
                &m.train_hands,
            );
            (
                simulated_bench(&tune_corpus, args.data_seed.wrapping_add(1)),
                simulated_bench(&test_corpus, args.data_seed),
                format!(
                    "held-out clips {:?} with simulated errors (seed {})",
                    names(&m.test),
                    args.data_seed
                ),
            )
        }
    };
    let observed: Vec<Vec<WholeBody>> = test.observed.iter().map(|o| o.poses.clone()).collect();
    let autocorrelation = error_autocorrelation(&observed, &test.truth);
    eprintln!("input error autocorrelation (lag 1 frame): {autocorrelation:.3}");
    // How much of the input's error no smoothing over time can reach (an oracle on the truth).
    let slow = SLOW_ERROR_SIGMAS.map(|sigma| slow_error(&observed, &test.truth, sigma) * 1000.0);
    eprintln!(
        "input body error left if its part faster than σ = 4 / 16 frames were removed exactly: \
         {:.1} / {:.1} mm; its constant part per sequence: {:.1} mm",
        slow[0], slow[1], slow[2]
    );
    // Every row says its own sampler and sample count; `--passes` and `--samples` do not apply.
    let base = RefineSettings {
        samples: 1,
        ..settings(&args.refine, Mapping::Code)
    };
    // Tune on the tuning bench: the baselines' σ and u, and (unless given) the scale of the
    // paper mapping; the prior's settings with the fast sampler.
    let fast = Sampler::Strided {
        passes: args.fast_passes,
        eta: args.refine.eta,
    };
    let tune_grid = |grid: &[f64], make: &dyn Fn(f64) -> Method, what: &str| -> f64 {
        let mut best = (f64::MAX, grid[0]);
        for &x in grid {
            let (s, _) = run_bench(Some(&model), &tune, make(x), &base);
            if s.body_mpjpe < best.0 {
                best = (s.body_mpjpe, x);
            }
        }
        eprintln!("{what} = {} (tuning MPJPE {:.1} mm)", best.1, best.0);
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
    let scale = match args.refine.scale {
        Some(s) => s,
        None => tune_grid(
            &[0.03, 0.05, 0.07, 0.1, 0.13, 0.17, 0.2, 0.3, 0.5],
            &|scale| Method::Prior(Mapping::Paper { scale }, fast),
            "paper-mapping scale",
        ),
    };
    let mapping = match args.refine.mapping {
        MappingArg::Paper => Mapping::Paper { scale },
        MappingArg::Code => Mapping::Code,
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
                args.fast_passes, args.refine.eta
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
    if args.fast_only {
        methods.retain(|(_, m)| !matches!(m, Method::Prior(_, Sampler::Ancestral)));
    }
    // One sample per row, except the mean-of-K rows: `--mean-of` fast samples averaged, with
    // and without the uncertainty (K = 4 is `refine`'s default).
    let mut methods: Vec<(String, Method, usize)> =
        methods.into_iter().map(|(n, m)| (n, m, 1)).collect();
    if args.mean_of > 1 {
        let k = args.mean_of;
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
        let k = args.mean_of.max(1);
        let big_t = config.diffusion_steps;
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
        eprintln!("running {name}");
        let s = RefineSettings {
            samples: *k,
            ..base.clone()
        };
        let (score, t) = run_bench(Some(&model), &test, *m, &s);
        let p = passes(*m, &base, config.diffusion_steps).map(|p| p * k);
        rows.push((name.clone(), p, score, t));
    }
    let frames: usize = test.truth.iter().map(|t| t.len()).sum();
    let input = rows[0].2;
    if args.json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|(n, p, s, t)| {
                json!({
                    "method": n,
                    "body_mpjpe_mm": s.body_mpjpe,
                    "body_pa_mpjpe_mm": s.body_pa_mpjpe,
                    "hand_mpjpe_mm": test.hands.then_some(s.hand_mpjpe),
                    "body_accel_mm_per_frame2": s.body_accel,
                    "hand_accel_mm_per_frame2": test.hands.then_some(s.hand_accel),
                    "body_mpjpe_change_percent": 100.0 * (s.body_mpjpe / input.body_mpjpe - 1.0),
                    "denoiser_passes_per_window": p,
                    "seconds_per_196_frames": t,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "test_set": source,
                "sequences": test.truth.len(),
                "frames": frames,
                "window": config.window,
                "parameters": model.parameters(),
                "gflop_per_pass": config.flops() / 1e9,
                "start_step": base.start_step,
                "input_error_autocorrelation": autocorrelation,
                "input_slow_error_mm": {
                    "sigma_4_frames": slow[0],
                    "sigma_16_frames": slow[1],
                    "constant_per_sequence": slow[2],
                },
                "gaussian_sigma_frames": sigma,
                "fixed_u": fixed_u,
                "paper_scale": scale,
                "methods": v,
            }))?
        );
    } else {
        println!(
            "test set: {source}; {} sequences, {frames} frames",
            test.truth.len()
        );
        println!(
            "{:<34} {:>9} {:>9} {:>9} {:>8} {:>10} {:>10} {:>7} {:>9}",
            "method",
            "body mm",
            "change",
            "PA mm",
            "hand mm",
            "accel",
            "hand accel",
            "passes",
            "s/196 fr"
        );
        for (n, p, s, t) in &rows {
            let hand = |v: f64| {
                if test.hands {
                    format!("{v:.1}")
                } else {
                    "–".into()
                }
            };
            println!(
                "{:<34} {:>9.1} {:>8.1}% {:>9.1} {:>8} {:>10.2} {:>10} {:>7} {:>9.2}",
                n,
                s.body_mpjpe,
                100.0 * (s.body_mpjpe / input.body_mpjpe - 1.0),
                s.body_pa_mpjpe,
                hand(s.hand_mpjpe),
                s.body_accel,
                hand(s.hand_accel),
                p.map_or("–".into(), |p| p.to_string()),
                t
            );
        }
        println!("accel: acceleration error, mm/frame²");
    }
    Ok(())
}
