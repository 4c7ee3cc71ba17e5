//! `egomocap train prior`, `egomocap refine` and `egomocap eval prior`: the motion prior's
//! training, the refinement of pose files, and the comparison of every refinement method.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use egomocap_nets::posefile::Poses;
use egomocap_nets::prior::data::{whole_body_of, Corpus, CorpusSettings};
use egomocap_nets::prior::features::{WholeBody, LEFT, RIGHT, WHOLE};
use egomocap_nets::prior::refine::{gaussian_smooth, gaussian_smooth_series, refine};
use egomocap_nets::prior::simulate::{
    error_autocorrelation, score, simulate, slow_error, ErrorModel, MotionScores,
};
use egomocap_nets::prior::train::{
    read_prior_log, train_prior_with, ConditionTraining, PriorTrainEnd, PriorTrainSettings,
    RecordedCorpus,
};
use egomocap_nets::prior::{
    Init, Mapping, Observation, PriorConfig, PriorModel, RefineSettings, Sampler,
};
use egomocap_pipeline::score::labelled_frames;
use egomocap_synth::dataset::MotionSource;
use egomocap_synth::hand::HandClip;
use egomocap_synth::reader::Dataset;
use serde_json::json;

use crate::args::{
    EvalPriorArgs, InitArg, MappingArg, MotionCorpusArgs, RefineArgs, RefineMethod, RefineOptions,
    TrainPriorArgs,
};
use crate::bad_input;

/// Training and test motions: the clips named in `--test-clips` (and hand takes in
/// `--test-hands`) go to the test side only.
struct Motions {
    train: Vec<MotionSource>,
    train_hands: Vec<HandClip>,
    test: Vec<MotionSource>,
    test_hands: Vec<HandClip>,
}

fn hand_file_name(clip: &HandClip) -> String {
    let path = clip.source.split(" (").next().unwrap_or(&clip.source);
    Path::new(path)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn motions(args: &MotionCorpusArgs) -> Result<Motions> {
    let all = super::synth::load_sources(&args.motions)?;
    let hand_paths = if args.hands.is_empty() {
        let d = PathBuf::from("../shared/data/hands/leap");
        if d.exists() {
            vec![d]
        } else {
            vec![]
        }
    } else {
        args.hands.clone()
    };
    let hands = super::synth::load_hand_clips(&hand_paths, args.leap_wrist.into())?;
    let (test, train): (Vec<_>, Vec<_>) = all
        .into_iter()
        .partition(|s| args.test_clips.iter().any(|t| t == &s.name));
    let (test_hands, train_hands): (Vec<_>, Vec<_>) = hands
        .into_iter()
        .partition(|h| args.test_hands.contains(&hand_file_name(h)));
    if train.is_empty() {
        return Err(bad_input!(
            "every motion is a --test-clips clip; nothing is left to train on"
        ));
    }
    Ok(Motions {
        train,
        train_hands,
        test,
        test_hands,
    })
}

fn names(s: &[MotionSource]) -> Vec<String> {
    s.iter().map(|m| m.name.clone()).collect()
}

fn hand_names(h: &[HandClip]) -> Vec<String> {
    let mut v: Vec<String> = h.iter().map(hand_file_name).collect();
    v.dedup();
    v
}

pub fn train(args: &TrainPriorArgs) -> Result<()> {
    let config = PriorConfig::load(&args.preset).map_err(|e| bad_input!("{e}"))?;
    if args.init.is_some() && !config.conditioned {
        return Err(bad_input!(
            "--init grows a conditioned prior (--preset small-conditioned, or a configuration \
             with \"conditioned\": true) from an unconditional one; preset {} is not conditioned",
            args.preset
        ));
    }
    if let Some(init) = args.init.as_ref().filter(|p| !p.exists()) {
        return Err(bad_input!(
            "--init {}: no such prior (a model folder, or its model.safetensors)",
            init.display()
        ));
    }
    for (name, v) in [
        ("--null-share", args.null_share),
        ("--recorded-share", args.recorded_share),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(bad_input!("{name} must be in [0, 1], not {v}"));
        }
    }
    super::train::check_schedule(
        args.steps,
        args.batch,
        args.checkpoint_every,
        args.validate_every,
        args.lr,
    )?;
    let recorded = match args.recorded.as_slice() {
        [] => None,
        [poses, data] => {
            if !config.conditioned {
                return Err(bad_input!(
                    "--recorded trains a conditioned prior; preset {} is not conditioned",
                    args.preset
                ));
            }
            let (truth, observed, _) = paired_sequences(poses, data)?;
            eprintln!(
                "{} recorded sequences ({} frames) from {}",
                truth.len(),
                truth.iter().map(|t| t.len()).sum::<usize>(),
                poses.display()
            );
            Some(RecordedCorpus {
                truth: Corpus {
                    names: vec![poses.display().to_string(); truth.len()],
                    sequences: truth,
                },
                observed,
            })
        }
        more => {
            return Err(bad_input!(
                "--recorded takes one pose file and its dataset, given once; got {} paths",
                more.len()
            ))
        }
    };
    let m = motions(&args.corpus)?;
    if m.test.is_empty() {
        return Err(bad_input!(
            "none of --test-clips {:?} is among the motions; the validation loss needs held-out clips",
            args.corpus.test_clips
        ));
    }
    let corpus = CorpusSettings {
        sequences: args.sequences,
        frames: args.frames,
        fps: config.fps,
        procedural: args.corpus.procedural,
        seed: args.seed,
    };
    let settings = PriorTrainSettings {
        steps: args.steps,
        batch: args.batch,
        lr: args.lr,
        warmup_steps: args.warmup.min(args.steps),
        final_lr_share: 0.01,
        seed: args.seed,
        checkpoint_every: args.checkpoint_every,
        validate_every: args.validate_every,
        validation_windows: args.val_windows,
        val_corpus: CorpusSettings {
            sequences: (args.sequences / 10).max(8),
            procedural: 0.0,
            seed: args.seed.wrapping_add(1000),
            ..corpus.clone()
        },
        corpus,
        motions: names(&m.train),
        val_motions: names(&m.test),
        hand_takes: hand_names(&m.train_hands),
        val_hand_takes: hand_names(&m.test_hands),
        conditioning: config.conditioned.then(|| ConditionTraining {
            null_share: args.null_share,
            recorded_share: if recorded.is_some() {
                args.recorded_share
            } else {
                0.0
            },
            recorded: args
                .recorded
                .iter()
                .map(|p| p.display().to_string())
                .collect(),
            ..ConditionTraining::default()
        }),
        init: args.init.as_ref().map(|p| p.display().to_string()),
    };
    let bar = super::train::step_bar(args.steps);
    let shown = super::train::Bar::with_unit(bar.clone(), "");
    let Some(progress) =
        super::train::StopAfter::new(&shown, args.stop_after, args.steps, &args.out)?
    else {
        return Ok(());
    };
    let end = train_prior_with(
        &config,
        &settings,
        &m.train,
        &m.train_hands,
        &m.test,
        &m.test_hands,
        recorded.as_ref(),
        &args.out,
        &progress,
    )
    .with_context(|| format!("training {}", args.out.display()))?;
    bar.finish();
    if let PriorTrainEnd::Stopped(step) = end {
        super::train::say_stopped(step);
        return Ok(());
    }
    let png = prior_loss_curve(&args.out, &args.out)?;
    eprintln!(
        "wrote {} and {}",
        args.out.join("model.safetensors").display(),
        png.display()
    );
    Ok(())
}

/// Draws `run`'s log as `out/loss.png` (training loss per step, validation loss dots).
pub fn prior_loss_curve(run: &Path, out: &Path) -> Result<PathBuf> {
    let log = read_prior_log(run)?;
    let train: Vec<(f64, f64)> = log
        .iter()
        .filter_map(|e| e.loss.map(|l| (e.step as f64, l)))
        .collect();
    let val: Vec<(f64, f64)> = log
        .iter()
        .filter_map(|e| e.val_loss.map(|l| (e.step as f64, l)))
        .collect();
    let png = out.join("loss.png");
    super::train::loss_curve(&train, &val, 1e-3, super::train::LogKind::Prior.text())
        .save(&png)
        .with_context(|| format!("writing {}", png.display()))?;
    Ok(png)
}

/// The prior asked for, with the first step checked against its schedule.
fn load_prior(o: &RefineOptions) -> Result<PriorModel> {
    let model = match &o.weights {
        Some(w) => PriorModel::load(w).map_err(|e| bad_input!("{e}"))?,
        None => PriorModel::shipped().map_err(|e| bad_input!("{e}"))?,
    };
    let big_t = model.meta.config.diffusion_steps;
    if o.steps > big_t {
        return Err(bad_input!(
            "--steps {}: the prior's schedule has {big_t} steps; the first step lies in 1..={big_t}",
            o.steps
        ));
    }
    Ok(model)
}

fn settings(o: &RefineOptions, mapping: Mapping) -> RefineSettings {
    RefineSettings {
        start_step: o.steps,
        k: o.k,
        sampler: if o.passes == 0 {
            Sampler::Ancestral
        } else {
            Sampler::Strided {
                passes: o.passes,
                eta: o.eta,
            }
        },
        init: match o.init {
            InitArg::Observation => Init::Observation,
            InitArg::Noise => Init::Noise,
        },
        mapping,
        seed: o.seed,
        batch: o.batch,
        samples: o.samples,
        blend: !o.no_blend,
        observe: !o.unobserved,
    }
}

/// The mapping asked for; the paper mapping's scale defaults to the prior's recommended one
/// (tuned when it was shipped), else the paper's 0.05.
fn uncertainty_mapping(o: &RefineOptions, model: Option<&PriorModel>) -> Mapping {
    match o.mapping {
        MappingArg::Paper => Mapping::Paper {
            scale: o.scale.unwrap_or_else(|| {
                model
                    .and_then(|m| m.meta.recommended.as_ref())
                    .map_or(0.05, |r| r.scale)
            }),
        },
        MappingArg::Code => Mapping::Code,
    }
}

fn mapping_name(m: Mapping) -> String {
    match m {
        Mapping::Paper { scale } => format!("paper, scale {scale}"),
        Mapping::Code => "code mapping".into(),
        Mapping::Fixed { u } => format!("fixed u {u}"),
    }
}

/// One sequence of a pose file as the refiner's observation.
fn observation(p: &Poses, range: std::ops::Range<usize>) -> Observation {
    let hands = p.left_hand.is_some() && p.right_hand.is_some();
    let mut poses = Vec::with_capacity(range.len());
    let mut unc = Vec::with_capacity(range.len());
    for f in range {
        let mut q = [[0f32; 3]; WHOLE];
        let mut u = [0.5f32; WHOLE];
        for j in 0..15 {
            q[j] = [p.body[[f, j, 0]], p.body[[f, j, 1]], p.body[[f, j, 2]]];
            u[j] = p.body_uncertainty[[f, j]];
        }
        for (first, h, hu, wrist) in [
            (LEFT, &p.left_hand, &p.left_hand_uncertainty, 6),
            (RIGHT, &p.right_hand, &p.right_hand_uncertainty, 3),
        ] {
            for k in 0..21 {
                q[first + k] = match h {
                    // Hands hang at the body's wrists (as the hand stage attaches them).
                    Some(h) => [
                        h[[f, k, 0]] - h[[f, 0, 0]] + q[wrist][0],
                        h[[f, k, 1]] - h[[f, 0, 1]] + q[wrist][1],
                        h[[f, k, 2]] - h[[f, 0, 2]] + q[wrist][2],
                    ],
                    None => q[wrist],
                };
                if let Some(hu) = hu {
                    u[first + k] = hu[[f, k]];
                }
            }
            u[first] = u[wrist];
        }
        poses.push(q);
        unc.push(u);
    }
    Observation {
        poses,
        uncertainty: unc,
        hands_missing: !hands,
    }
}

/// Runs one refinement method on one observation.
#[derive(Debug, Clone, Copy)]
enum Method {
    Input,
    Gaussian(f64),
    Prior(Mapping, Sampler),
    /// A conditioned prior shown the observation through its input only (no blend), started
    /// at `start` (from pure noise when that is T).
    Observed {
        start: usize,
        sampler: Sampler,
    },
    /// A conditioned prior in its unconditional mode, blended as `Prior`.
    Unobserved(Mapping, Sampler),
}

/// The refinement settings of a prior method (`None` for the input and Gaussian smoothing).
fn prior_settings(method: Method, base: &RefineSettings, steps: usize) -> Option<RefineSettings> {
    let (mapping, sampler) = match method {
        Method::Input | Method::Gaussian(_) => return None,
        Method::Prior(m, s) | Method::Unobserved(m, s) => (m, s),
        Method::Observed { sampler, .. } => (base.mapping, sampler),
    };
    let mut s = RefineSettings {
        mapping,
        sampler,
        ..base.clone()
    };
    match method {
        Method::Observed { start, .. } => {
            s.start_step = start;
            s.init = if start >= steps {
                Init::Noise
            } else {
                Init::Observation
            };
            s.blend = false;
            s.observe = true;
        }
        Method::Unobserved(..) => s.observe = false,
        _ => {}
    }
    Some(s)
}

/// A 64-bit FNV-1a hash of `bytes`: whether a resumed run reads the same input file.
fn content_hash(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn run_method(
    model: Option<&PriorModel>,
    ob: &Observation,
    method: Method,
    base: &RefineSettings,
) -> Vec<WholeBody> {
    match method {
        Method::Input => ob.poses.clone(),
        Method::Gaussian(s) => gaussian_smooth(&ob.poses, s),
        _ => {
            let model = model.expect("the prior methods have a model");
            let s = prior_settings(method, base, model.meta.config.diffusion_steps)
                .expect("a prior method");
            refine(model, ob, &s)
        }
    }
}

pub fn refine_file(args: &RefineArgs) -> Result<()> {
    let poses = Poses::read(&args.input).map_err(|e| bad_input!("{e}"))?;
    if !(args.in_view_sigma.is_finite() && args.in_view_sigma >= 0.0) {
        return Err(bad_input!(
            "--in-view-sigma {} must be ≥ 0",
            args.in_view_sigma
        ));
    }
    // The Gaussian baseline needs no prior, but takes its tuned σ from one when there is one.
    let model = match (args.method, &args.refine.weights) {
        (RefineMethod::Gaussian, None) => PriorModel::shipped().ok(),
        _ => Some(load_prior(&args.refine)?),
    };
    let recommended = model.as_ref().and_then(|m| m.meta.recommended.clone());
    let method = match args.method {
        RefineMethod::Gaussian => {
            let sigma = args
                .sigma
                .unwrap_or(recommended.as_ref().map_or(2.0, |r| r.gaussian_sigma));
            if !(sigma.is_finite() && sigma >= 0.0) {
                return Err(bad_input!("--sigma {sigma} must be ≥ 0"));
            }
            Method::Gaussian(sigma)
        }
        RefineMethod::Fixed => Method::Prior(
            Mapping::Fixed {
                u: args
                    .fixed_u
                    .unwrap_or(recommended.as_ref().map_or(0.01, |r| r.fixed_u)),
            },
            Sampler::Ancestral,
        ),
        RefineMethod::Diffusion => Method::Prior(
            uncertainty_mapping(&args.refine, model.as_ref()),
            Sampler::Ancestral,
        ),
    };
    let base = settings(&args.refine, Mapping::Code);
    let method = match method {
        Method::Prior(m, _) => Method::Prior(m, base.sampler),
        other => other,
    };
    let seqs = poses.sequences();
    // The key of a resumed run: this input file's bytes and every setting.
    let bytes =
        std::fs::read(&args.input).with_context(|| format!("reading {}", args.input.display()))?;
    let key = format!(
        "refine {} in {:?}\n{:016x}\n{:?}\n{:?}\nsigma {:?}, fixed u {:?}, in-view sigma {}",
        args.input.display(),
        std::env::current_dir().ok(),
        content_hash(&bytes),
        args.method,
        args.refine,
        args.sigma,
        args.fixed_u,
        args.in_view_sigma
    );
    let mut partial = super::partial::PartialPoses::open(&args.out, key)?;
    let bar = indicatif::ProgressBar::new(poses.frames() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} frames (eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_position(partial.frames_done() as u64);
    let clock = Instant::now();
    let mut out = poses.clone();
    // A refined file refined again keeps the network's estimate as its input.
    out.body_input = Some(
        poses
            .body_input
            .clone()
            .unwrap_or_else(|| poses.body.clone()),
    );
    // The refined body no longer matches the heatmap's pixels.
    out.body_uv = None;
    for (i, r) in seqs.iter().enumerate() {
        if r.end <= partial.frames_done() {
            continue;
        }
        let ob = observation(&poses, r.clone());
        let s = RefineSettings {
            seed: base.seed.wrapping_add(i as u64),
            ..base.clone()
        };
        let refined = run_method(model.as_ref(), &ob, method, &s);
        for (k, f) in r.clone().enumerate() {
            for (j, p) in refined[k].iter().take(15).enumerate() {
                for (c, v) in p.iter().enumerate() {
                    out.body[[f, j, c]] = *v;
                }
            }
            for (first, h) in [(LEFT, &mut out.left_hand), (RIGHT, &mut out.right_hand)] {
                if let Some(h) = h {
                    for q in 0..21 {
                        for c in 0..3 {
                            h[[f, q, c]] = refined[k][first + q][c];
                        }
                    }
                }
            }
        }
        for (flags, smoothed) in [
            (&poses.left_hand_in_view, &mut out.left_hand_in_view),
            (&poses.right_hand_in_view, &mut out.right_hand_in_view),
        ] {
            if let (Some(flags), Some(smoothed)) = (flags, smoothed) {
                let series = flags.slice(ndarray::s![r.clone()]).to_vec();
                let s = gaussian_smooth_series(&series, args.in_view_sigma);
                smoothed
                    .slice_mut(ndarray::s![r.clone()])
                    .assign(&ndarray::Array1::from(s));
            }
        }
        partial.push(Some(out.slice(r.clone())), r.end, Vec::new())?;
        bar.set_position(r.end as u64);
        if args.stop_after.is_some_and(|n| r.end as u64 >= n) && r.end < poses.frames() {
            bar.finish_and_clear();
            return partial.stop();
        }
    }
    bar.finish_and_clear();
    let (out, _) = partial.finish()?;
    let secs = clock.elapsed().as_secs_f64();
    let moved: f64 = out
        .body
        .iter()
        .zip(poses.body.iter())
        .map(|(a, b)| f64::from((a - b).abs()))
        .sum::<f64>()
        / poses.body.len().max(1) as f64;
    if args.json {
        println!(
            "{}",
            json!({
                "frames": poses.frames(),
                "sequences": seqs.len(),
                "method": format!("{:?}", args.method).to_lowercase(),
                "seconds": secs,
                "mean_abs_change_mm": moved * 1000.0,
                "out": args.out.display().to_string(),
            })
        );
    } else {
        eprintln!(
            "refined {} frames in {} sequence{} in {secs:.1} s (mean change {:.1} mm per coordinate); wrote {}",
            poses.frames(),
            seqs.len(),
            if seqs.len() == 1 { "" } else { "s" },
            moved * 1000.0,
            args.out.display()
        );
    }
    Ok(())
}

/// A test set: truth and observations per sequence.
struct Bench {
    truth: Vec<Vec<WholeBody>>,
    observed: Vec<Observation>,
    /// Whether the observations carry hand estimates.
    hands: bool,
}

fn simulated_bench(corpus: &Corpus, seed: u64) -> Bench {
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
/// hands.
fn paired_sequences(
    pred: &Path,
    data: &Path,
) -> Result<(Vec<Vec<WholeBody>>, Vec<Observation>, bool)> {
    let poses = Poses::read(pred).map_err(|e| bad_input!("{e}"))?;
    let ds = Dataset::open(data).map_err(|e| bad_input!("{e}"))?;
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
fn prediction_benches(pred: &Path, data: &Path) -> Result<(Bench, Bench)> {
    let (truths, observed, hands) = paired_sequences(pred, data)?;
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

fn run_bench(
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
fn passes(method: Method, base: &RefineSettings, steps: usize) -> Option<usize> {
    let s = prior_settings(method, base, steps)?;
    Some(match s.sampler {
        Sampler::Ancestral => s.start_step,
        Sampler::Strided { passes, .. } => passes.min(s.start_step),
    })
}

/// The low-passes of `eval prior`'s slow-error line: σ = 4 and 16 frames, then the constant.
const SLOW_ERROR_SIGMAS: [Option<f64>; 3] = [Some(4.0), Some(16.0), None];

pub fn eval(args: &EvalPriorArgs) -> Result<()> {
    let model = load_prior(&args.refine)?;
    let config = model.meta.config.clone();
    let (tune, test, source) = match (&args.predictions, &args.data) {
        (Some(p), Some(d)) => {
            let (a, b) = prediction_benches(p, d)?;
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
