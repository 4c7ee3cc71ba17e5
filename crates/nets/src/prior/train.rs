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

use super::data::{random_window, window_features, Corpus, CorpusSettings};
use super::denoiser::{Denoiser, Prediction, PriorConfig};
use super::features::Normalisation;
use super::model::{file_err, save_prior, PriorError, PriorMeta};
use super::schedule::Schedule;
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

/// Reads a prior run's log.
pub fn read_prior_log(run: &Path) -> Result<Vec<PriorLogEntry>, PriorError> {
    let path = run.join("log.jsonl");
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

/// A batch of noised windows: x_t, the network's target (x₀ or v) and t.
struct NoisedBatch {
    xt: Vec<f32>,
    target: Vec<f32>,
    t: Vec<usize>,
}

fn noised_batch(
    rng: &mut ChaCha8Rng,
    corpus: &Corpus,
    config: &PriorConfig,
    norm: &Normalisation,
    schedule: &Schedule,
    batch: usize,
) -> NoisedBatch {
    let (l, f) = (config.window, config.representation.dims());
    let mut xt = Vec::with_capacity(batch * l * f);
    let mut target = Vec::with_capacity(batch * l * f);
    let mut t = Vec::with_capacity(batch);
    for _ in 0..batch {
        let (s, st) = random_window(rng, corpus, l);
        let w = window_features(&corpus.sequences[s], st, l, config.representation, norm);
        let focus = config.focus_steps.clamp(1, config.diffusion_steps);
        let step = if config.focus_share > 0.0 && rng.gen_bool(config.focus_share.min(1.0)) {
            rng.gen_range(0..focus)
        } else {
            rng.gen_range(0..config.diffusion_steps)
        };
        let ab = schedule.alpha_bar[step];
        let (a, b) = (ab.sqrt(), (1.0 - ab).sqrt());
        for v in &w {
            let u1: f32 = rng.gen_range(f32::MIN_POSITIVE..1.0);
            let u2: f32 = rng.gen();
            let n = (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos();
            xt.push(a * v + b * n);
            target.push(match config.prediction {
                Prediction::X0 => *v,
                Prediction::V => a * n - b * v,
            });
        }
        t.push(step);
    }
    NoisedBatch { xt, target, t }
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
    config.check().map_err(PriorError::Invalid)?;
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
    let norm = corpus.normalisation(config.representation);
    let meta = PriorMeta {
        config: config.clone(),
        normalisation: norm.clone(),
        recommended: None,
    };
    let schedule = Schedule::cosine(config.diffusion_steps);
    let base = Device::flex();
    let device = base.clone().autodiff();
    device.seed(settings.seed);
    let mut net = Denoiser::new(config, &device);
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
    );
    let weights = loss_weights(config, &device);
    let (l, f) = (config.window, config.representation.dims());
    let clock = std::time::Instant::now();
    for step in start..settings.steps {
        let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
        rng.set_stream(step + 1);
        let b = noised_batch(&mut rng, &corpus, config, &norm, &schedule, settings.batch);
        device.seed(settings.seed.wrapping_mul(0x9e37_79b9).wrapping_add(step));
        let n = b.t.len();
        let xt = Tensor::<3>::from_data(TensorData::new(b.xt, [n, l, f]), &device);
        let x0 = Tensor::<3>::from_data(TensorData::new(b.target, [n, l, f]), &device);
        let pred = net.forward(xt, &b.t);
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
        let pred = net.forward(xt, &b.t[s..e]);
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
