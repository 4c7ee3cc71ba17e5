//! Training the motion prior (reference-method §5.8): x̂₀ prediction, t uniform in [0, T),
//! x_t = √ᾱ_t x₀ + √(1 − ᾱ_t) ε, mean squared error with the body dimensions weighted (all of
//! them, unlike the original). Adam with warm-up and cosine decay, checkpoints with exact
//! resume, a log with a validation loss on held-out motions.

use std::io::Write;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use egomocap_synth::dataset::MotionSource;
use egomocap_synth::hand::HandClip;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::data::{random_window, window_features, window_of, Corpus, CorpusSettings};
pub use super::denoiser::push_observation_row;
use super::denoiser::{Denoiser, PriorConfig};
use super::features::Normalisation;
use super::model::{file_err, save_prior, PriorError, PriorMeta};
use super::schedule::Schedule;
use super::simulate::{simulate, ErrorModel};
use crate::train::Progress;

/// Everything that decides a training run besides the network's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PriorTrainSettings {
    pub steps: u64,
    /// Windows per step.
    pub batch: usize,
    pub lr: f64,
    pub warmup_steps: u64,
    pub final_lr_share: f64,
    pub seed: u64,
    pub checkpoint_every: u64,
    pub validate_every: u64,
    /// Validation windows (fixed steps and noise).
    pub validation_windows: usize,
    pub corpus: CorpusSettings,
    pub val_corpus: CorpusSettings,
    /// Names of the training and validation motion sources and hand takes (for the record;
    /// a resumed run must be given the same ones).
    pub motions: Vec<String>,
    pub val_motions: Vec<String>,
    pub hand_takes: Vec<String>,
    pub val_hand_takes: Vec<String>,
    /// How the observations of a conditioned prior are made (conditioned presets only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conditioning: Option<ConditionTraining>,
    /// The unconditional prior a conditioned one grows from (for the record; its weights and
    /// normalisation are read when the run starts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<String>,
}

/// The observations a conditioned prior learns from: each training window's truth through
/// the test bench's simulated single-frame estimator ([`ErrorModel`]), its error sizes scaled
/// per window so that the prior sees better and worse estimators than the bench's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConditionTraining {
    /// Share of windows trained without an observation, so that the unconditional prior
    /// stays available.
    pub null_share: f64,
    /// Range of the per-window factor on the error model's sizes (drawn log-uniformly).
    pub error_scale: [f64; 2],
    /// Frames simulated before each window, so that its drifting errors are under way.
    pub lead_in: usize,
    pub errors: ErrorModel,
    /// Share of the observed windows drawn from recorded estimates (a [`RecordedCorpus`])
    /// instead of simulated ones, when the run is given some.
    #[serde(default)]
    pub recorded_share: f64,
    /// What the recorded estimates are (for the record; a resumed run must be given them
    /// again).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub recorded: Vec<String>,
}

/// Recorded single-frame estimates with their truth, sequence by sequence: e.g. the body
/// network's predictions of a synthetic dataset against its labels. A conditioned prior
/// trained on them learns the estimator's real errors, not only the simulated ones.
#[derive(Debug, Clone)]
pub struct RecordedCorpus {
    /// The true motion; its windows are drawn as the simulated corpus's are.
    pub truth: Corpus,
    /// The estimates of the same frames.
    pub observed: Vec<super::refine::Observation>,
}

/// A recorded corpus ready for training: per sequence the normalised observed features and
/// uncertainties.
struct PreparedRecorded<'a> {
    truth: &'a Corpus,
    observed: Vec<super::refine::ObservedFeatures>,
}

/// How a conditioned prior's training windows get their observations.
#[derive(Clone, Copy)]
struct Observing<'a> {
    settings: &'a ConditionTraining,
    recorded: Option<&'a PreparedRecorded<'a>>,
}

impl Default for ConditionTraining {
    fn default() -> Self {
        ConditionTraining {
            null_share: 0.15,
            error_scale: [0.5, 2.0],
            lead_in: 32,
            errors: ErrorModel::default(),
            recorded_share: 0.0,
            recorded: vec![],
        }
    }
}

/// One line of a prior run's `log.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PriorLogEntry {
    pub step: u64,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub loss: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub lr: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub val_loss: Option<f64>,
    pub elapsed_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct State {
    step: u64,
    config: PriorConfig,
    settings: PriorTrainSettings,
}

/// Reads a prior run's log (`run` is the run folder or its log file, see
/// [`crate::train::log_path`]).
pub fn read_prior_log(run: &Path) -> Result<Vec<PriorLogEntry>, PriorError> {
    let path = crate::train::log_path(run);
    let text = std::fs::read_to_string(&path).map_err(|e| file_err(&path)(e.to_string()))?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| file_err(&path)(format!("line {}: {e}", i + 1)))
        })
        .collect()
}

/// Learning rate at `step`: linear warm-up, then a cosine to `final_lr_share` of the peak.
pub fn learning_rate(s: &PriorTrainSettings, step: u64) -> f64 {
    crate::train::warmup_cosine(s.lr, s.warmup_steps, s.steps, s.final_lr_share, step)
}

/// A batch of noised windows: x_t, the network's target (x₀ or v) and t, and for a
/// conditioned prior each window's observation (all zeros for the null condition).
struct NoisedBatch {
    xt: Vec<f32>,
    target: Vec<f32>,
    t: Vec<usize>,
    observation: Option<Vec<f32>>,
}

/// Observation rows (`frames × condition_dims`) of per-frame normalised features and
/// uncertainties.
fn observation_rows(feats: &[Vec<f32>], unc: &[[f32; super::features::WHOLE]]) -> Vec<f32> {
    let mut rows = Vec::new();
    for (f, u) in feats.iter().zip(unc) {
        push_observation_row(&mut rows, f, u);
    }
    rows
}

/// Simulated observation rows of the window `start..start + len` of `seq`.
fn simulated_observation(
    rng: &mut ChaCha8Rng,
    seq: &[super::features::WholeBody],
    start: usize,
    config: &PriorConfig,
    norm: &Normalisation,
    c: &ConditionTraining,
) -> Vec<f32> {
    let l = config.window;
    let lead = c.lead_in.min(start);
    let truth = window_of(seq, start - lead, l + lead);
    let (lo, hi) = (c.error_scale[0].max(1e-3), c.error_scale[1].max(1e-3));
    let k = (lo.ln() + rng.gen::<f64>() * (hi.ln() - lo.ln())).exp();
    let mut m = c.errors.clone();
    m.body_sigma.iter_mut().for_each(|s| *s *= k);
    m.hand_sigma *= k;
    m.gross_size = [m.gross_size[0] * k, m.gross_size[1] * k];
    let ob = simulate(&truth, &m, rng.gen(), 0);
    let (feats, unc) = super::refine::observed_features(&ob, config.representation, norm);
    observation_rows(&feats[lead..], &unc[lead..])
}

fn noised_batch(
    rng: &mut ChaCha8Rng,
    corpus: &Corpus,
    config: &PriorConfig,
    norm: &Normalisation,
    schedule: &Schedule,
    batch: usize,
    observing: Option<Observing>,
) -> NoisedBatch {
    let (l, f) = (config.window, config.representation.dims());
    let mut xt = Vec::with_capacity(batch * l * f);
    let mut target = Vec::with_capacity(batch * l * f);
    let mut t = Vec::with_capacity(batch);
    let mut observation = observing.map(|_| Vec::new());
    for _ in 0..batch {
        let mut source = corpus;
        let mut window = None;
        // The anchored prior's observed features for this window (empty: none).
        let mut anchor: Vec<f32> = Vec::new();
        if let (Some(ob), Some(o)) = (observing, observation.as_mut()) {
            let c = ob.settings;
            let recorded = ob
                .recorded
                .filter(|_| rng.gen_bool(c.recorded_share.clamp(0.0, 1.0)));
            let src = recorded.map_or(corpus, |r| r.truth);
            let (s, st) = random_window(rng, src, l);
            let rows = match recorded {
                Some(r) => {
                    let (feats, unc) = &r.observed[s];
                    observation_rows(&window_of(feats, st, l), &window_of(unc, st, l))
                }
                None => simulated_observation(rng, &corpus.sequences[s], st, config, norm, c),
            };
            // The null condition for a share of the windows, whatever their source.
            if rng.gen_bool(c.null_share.clamp(0.0, 1.0)) {
                o.extend(std::iter::repeat_n(0.0, rows.len()));
            } else {
                if config.anchored {
                    let per_frame = config.condition_dims();
                    anchor = rows
                        .chunks(per_frame)
                        .flat_map(|r| r[..f].iter().copied())
                        .collect();
                }
                o.extend(rows);
            }
            source = src;
            window = Some((s, st));
        }
        let (s, st) = window.unwrap_or_else(|| random_window(rng, corpus, l));
        let w = window_features(&source.sequences[s], st, l, config.representation, norm);
        let focus = config.focus_steps.clamp(1, config.diffusion_steps);
        let step = if config.focus_share > 0.0 && rng.gen_bool(config.focus_share.min(1.0)) {
            rng.gen_range(0..focus)
        } else {
            rng.gen_range(0..config.diffusion_steps)
        };
        let ab = schedule.alpha_bar[step];
        let (a, b) = (ab.sqrt(), (1.0 - ab).sqrt());
        for (i, v) in w.iter().enumerate() {
            let u1: f32 = rng.gen_range(f32::MIN_POSITIVE..1.0);
            let u2: f32 = rng.gen();
            let n = (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos();
            xt.push(a * v + b * n);
            let o = anchor.get(i).copied().unwrap_or(0.0);
            target.push(config.prediction.target(*v, n, a, b, o));
        }
        t.push(step);
    }
    NoisedBatch {
        xt,
        target,
        t,
        observation,
    }
}

/// Per-dimension loss weights `(1, 1, F)`.
fn loss_weights(config: &PriorConfig, device: &Device) -> Tensor<3> {
    let f = config.representation.dims();
    let body = config.representation.body_dims();
    let w: Vec<f32> = (0..f)
        .map(|i| {
            if i < body {
                config.body_loss_weight as f32
            } else {
                1.0
            }
        })
        .collect();
    Tensor::from_data(TensorData::new(w, [1, 1, f]), device)
}

fn weighted_mse(pred: Tensor<3>, target: Tensor<3>, weights: Tensor<3>) -> Tensor<1> {
    ((pred - target).powf_scalar(2.0) * weights).mean()
}

/// How a call to [`train_prior`] ended.
#[derive(Debug, Clone, PartialEq)]
pub enum PriorTrainEnd {
    /// All steps done; the model folder (the run folder itself).
    Finished(PathBuf),
    Stopped(u64),
}

/// Trains (or resumes) a prior in `run`: `prior.json`, `model.safetensors`, `log.jsonl`,
/// `checkpoint/`.
#[allow(clippy::too_many_arguments)]
pub fn train_prior(
    config: &PriorConfig,
    settings: &PriorTrainSettings,
    sources: &[MotionSource],
    hands: &[HandClip],
    val_sources: &[MotionSource],
    val_hands: &[HandClip],
    run: &Path,
    progress: &dyn Progress,
) -> Result<PriorTrainEnd, PriorError> {
    train_prior_with(
        config,
        settings,
        sources,
        hands,
        val_sources,
        val_hands,
        None,
        run,
        progress,
    )
}

/// [`train_prior`], a conditioned prior also learning from `recorded` estimates (a share
/// `recorded_share` of its observed windows).
#[allow(clippy::too_many_arguments)]
pub fn train_prior_with(
    config: &PriorConfig,
    settings: &PriorTrainSettings,
    sources: &[MotionSource],
    hands: &[HandClip],
    val_sources: &[MotionSource],
    val_hands: &[HandClip],
    recorded: Option<&RecordedCorpus>,
    run: &Path,
    progress: &dyn Progress,
) -> Result<PriorTrainEnd, PriorError> {
    config.check().map_err(PriorError::Invalid)?;
    if let Some(r) = recorded {
        if !config.conditioned {
            return Err(PriorError::Invalid(
                "recorded estimates train a conditioned prior; the preset is not conditioned"
                    .into(),
            ));
        }
        let differs = |i: usize| {
            let o = &r.observed[i];
            r.truth.sequences[i].len() != o.poses.len() || o.poses.len() != o.uncertainty.len()
        };
        if r.truth.sequences.len() != r.observed.len()
            || (0..r.observed.len()).any(differs)
            || r.truth.frames() == 0
        {
            return Err(PriorError::Invalid(
                "the recorded estimates and their truth differ in sequences or frames".into(),
            ));
        }
    }
    std::fs::create_dir_all(run).map_err(|e| file_err(run)(e.to_string()))?;
    progress.message("drawing the motion corpus");
    let corpus = Corpus::draw(&settings.corpus, sources, hands);
    let val = Corpus::draw(&settings.val_corpus, val_sources, val_hands);
    if corpus.frames() == 0 || val.frames() == 0 {
        return Err(PriorError::Invalid("a motion corpus has no frames".into()));
    }
    progress.message(&format!(
        "{} training frames in {} sequences, {} validation frames",
        corpus.frames(),
        corpus.sequences.len(),
        val.frames()
    ));
    let conditioning = match (config.conditioned, &settings.conditioning) {
        (true, c) => Some(c.clone().unwrap_or_default()),
        (false, None) => None,
        (false, Some(_)) => {
            return Err(PriorError::Invalid(
                "observation settings were given for an unconditional preset".into(),
            ))
        }
    };
    let base = crate::compute::device();
    let device = base.clone().autodiff();
    device.seed(settings.seed);
    let (mut net, norm) =
        match &settings.init {
            Some(init) if config.conditioned => {
                progress.message(&format!("growing the conditioned prior from {init}"));
                super::model::conditioned_from(Path::new(init), config, &device)?
            }
            Some(_) => return Err(PriorError::Invalid(
                "--init grows a conditioned prior from an unconditional one; the preset is not \
                 conditioned"
                    .into(),
            )),
            None => (
                Denoiser::new(config, &device),
                corpus.normalisation(config.representation),
            ),
        };
    let prepared = recorded.map(|r| PreparedRecorded {
        truth: &r.truth,
        observed: r
            .observed
            .iter()
            .map(|o| super::refine::observed_features(o, config.representation, &norm))
            .collect(),
    });
    let meta = PriorMeta {
        config: config.clone(),
        normalisation: norm.clone(),
        recommended: None,
    };
    let schedule = Schedule::cosine(config.diffusion_steps);
    let mut optim = AdamConfig::new().init();
    let ckpt = run.join("checkpoint");
    let state_path = ckpt.join("state.json");
    let mut start = 0;
    if state_path.exists() {
        let (n, o, state) = crate::checkpoint::restore(net, optim, &ckpt, |s: &State| {
            s.config == *config && s.settings == *settings
        })
        .map_err(PriorError::Invalid)?;
        (net, optim) = (n, o);
        start = state.step;
        crate::checkpoint::truncate_log(&run.join("log.jsonl"), start)
            .map_err(PriorError::Invalid)?;
        progress.message(&format!("resuming at step {start}"));
    } else {
        let _ = std::fs::remove_file(run.join("log.jsonl"));
        // Written first, so that a checkpoint can be used before the run ends.
        super::model::save_meta(&meta, run)?;
    }
    let log_path = run.join("log.jsonl");
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| file_err(&log_path)(e.to_string()))?;
    let mut write_log = |e: &PriorLogEntry| -> Result<(), PriorError> {
        writeln!(log, "{}", serde_json::to_string(e).expect("serialisable"))
            .map_err(|x| file_err(&log_path)(x.to_string()))
    };
    let mut vrng = ChaCha8Rng::seed_from_u64(settings.seed ^ 0x005e_ed0f_7a11);
    let val_batch = noised_batch(
        &mut vrng,
        &val,
        config,
        &norm,
        &schedule,
        settings.validation_windows.max(1),
        conditioning.as_ref().map(|settings| Observing {
            settings,
            recorded: None,
        }),
    );
    let weights = loss_weights(config, &device);
    let (l, f) = (config.window, config.representation.dims());
    let clock = std::time::Instant::now();
    for step in start..settings.steps {
        let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
        rng.set_stream(step + 1);
        let b = noised_batch(
            &mut rng,
            &corpus,
            config,
            &norm,
            &schedule,
            settings.batch,
            conditioning.as_ref().map(|settings| Observing {
                settings,
                recorded: prepared.as_ref(),
            }),
        );
        device.seed(settings.seed.wrapping_mul(0x9e37_79b9).wrapping_add(step));
        let n = b.t.len();
        let xt = Tensor::<3>::from_data(TensorData::new(b.xt, [n, l, f]), &device);
        let x0 = Tensor::<3>::from_data(TensorData::new(b.target, [n, l, f]), &device);
        let obs = b.observation.map(|o| {
            Tensor::<3>::from_data(TensorData::new(o, [n, l, config.condition_dims()]), &device)
        });
        let pred = net.forward_observed(xt, &b.t, obs);
        let loss = weighted_mse(pred, x0, weights.clone());
        let value = f64::from(loss.clone().into_scalar::<f32>());
        if !value.is_finite() {
            return Err(PriorError::Invalid(format!(
                "the loss became {value} at step {step}; lower --lr"
            )));
        }
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        let lr = learning_rate(settings, step);
        net = optim.step(lr, net, grads);
        let done = step + 1;
        progress.step(done, settings.steps, value);
        write_log(&PriorLogEntry {
            step: done,
            loss: Some(value),
            lr: Some(lr),
            val_loss: None,
            elapsed_s: clock.elapsed().as_secs_f64(),
        })?;
        if done % settings.validate_every == 0 || done == settings.steps {
            let v = validation_loss(&net.valid(), &val_batch, config, &base);
            progress.message(&format!("step {done}: validation loss {v:.4}"));
            write_log(&PriorLogEntry {
                step: done,
                loss: None,
                lr: None,
                val_loss: Some(v),
                elapsed_s: clock.elapsed().as_secs_f64(),
            })?;
        }
        let stop = progress.should_stop() && done < settings.steps;
        if done % settings.checkpoint_every == 0 || done == settings.steps || stop {
            save_checkpoint(&net, &optim, config, settings, done, &ckpt)?;
        }
        if stop {
            return Ok(PriorTrainEnd::Stopped(done));
        }
    }
    save_prior(&net.valid(), &meta, run)?;
    Ok(PriorTrainEnd::Finished(run.to_path_buf()))
}

/// The weighted MSE of `net` on fixed noised validation windows.
fn validation_loss(net: &Denoiser, b: &NoisedBatch, config: &PriorConfig, device: &Device) -> f64 {
    let (l, f) = (config.window, config.representation.dims());
    let weights = loss_weights(config, device);
    let mut total = 0.0;
    let chunk = 16;
    let n = b.t.len();
    for s in (0..n).step_by(chunk) {
        let e = (s + chunk).min(n);
        let xt = Tensor::<3>::from_data(
            TensorData::new(b.xt[s * l * f..e * l * f].to_vec(), [e - s, l, f]),
            device,
        );
        let x0 = Tensor::<3>::from_data(
            TensorData::new(b.target[s * l * f..e * l * f].to_vec(), [e - s, l, f]),
            device,
        );
        let c = config.condition_dims();
        let obs = b.observation.as_ref().map(|o| {
            Tensor::<3>::from_data(
                TensorData::new(o[s * l * c..e * l * c].to_vec(), [e - s, l, c]),
                device,
            )
        });
        let pred = net.forward_observed(xt, &b.t[s..e], obs);
        let loss = weighted_mse(pred, x0, weights.clone());
        total += f64::from(loss.into_scalar::<f32>()) * (e - s) as f64;
    }
    total / n as f64
}

fn save_checkpoint(
    net: &Denoiser,
    optim: &burn::optim::ModuleOptimizer,
    config: &PriorConfig,
    settings: &PriorTrainSettings,
    step: u64,
    ckpt: &Path,
) -> Result<(), PriorError> {
    let state = State {
        step,
        config: config.clone(),
        settings: settings.clone(),
    };
    crate::checkpoint::save(&net.valid(), optim, &state, ckpt).map_err(PriorError::Invalid)
}
