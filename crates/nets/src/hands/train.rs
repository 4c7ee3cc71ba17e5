//! Training and evaluating the hand-pose network: MPJPE on the wrist-relative crop-frame
//! joints, Adam with warm-up and cosine decay, photometric augmentation, checkpoints with exact
//! resume, a log with validation MPJPE / PA-MPJPE; the same run layout and log format as the body
//! network (`crate::train::read_log` reads it).

use std::path::Path;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use egomocap_skeleton::metrics::{joint_errors, pa_joint_errors};
use egomocap_skeleton::Joint;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::crops::{normalise, turn_and_zoom, HandSample, LEFT};
use super::pose_net::{HandPoseConfig, HandPoseNet, HandPoseOut, HAND_JOINTS};
use crate::train::{
    mpjpe_loss, save_weights, warmup_cosine, LogEntry, Progress, TrainEnd, TrainError,
};
use crate::uncertainty::spearman;

/// Everything that decides a hand-pose run besides the architecture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandTrainSettings {
    pub steps: u64,
    /// Crops per step.
    pub batch: usize,
    /// Peak learning rate.
    pub lr: f64,
    pub warmup_steps: u64,
    /// Final learning rate as a share of the peak.
    pub final_lr_share: f64,
    pub seed: u64,
    pub checkpoint_every: u64,
    pub validate_every: u64,
    /// Validation crops (evenly spread over the validation set).
    pub validation_crops: usize,
    /// Photometric augmentation of the training crops.
    pub augment: bool,
    /// Geometric augmentation: each training crop turned about its central ray by a uniform
    /// angle in ±`turn_degrees` and zoomed by 0.9–1.1 (`crops::turn_and_zoom`, exact for
    /// tangent-plane crops; the labels turn with it). 0 = off.
    #[serde(default)]
    pub turn_degrees: f64,
    /// Training crops (for the record: a resumed run must see the same data).
    pub train_crops: usize,
    /// Where the crops come from: `None` = rendered by the generator; `Some(jitter)` = cut from
    /// the 256² renders around the true keypoints' box jittered by `jitter`
    /// (`crops::load_input_crops`), as the pipeline cuts them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_crops_jitter: Option<f64>,
    /// With `input_crops_jitter`: `Some(sd)` = Gaussian box errors (centre sd = the jitter, log
    /// scale sd = `sd`, `egomocap_synth::hand_crops::BoxJitter::Gaussian`), `None` = uniform.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_crops_scale_sd: Option<f64>,
    /// Start from these weights (same configuration) instead of random ones: a new schedule
    /// on top of an earlier model (fine-tuning).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_weights: Option<std::path::PathBuf>,
    /// Start the backbone — stem, stages, reduction and MLP hidden layer — from these weights
    /// (a network of either head with the same backbone), the output layer and any
    /// pixel-aligned head afresh: a pixel-aligned network on top of a trained metric one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_backbone: Option<std::path::PathBuf>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct State {
    step: u64,
    config: HandPoseConfig,
    settings: HandTrainSettings,
}

/// A batch of crops as the network and its losses take it.
struct Batch {
    /// `(B, 3, S, S)` normalised crops.
    x: Tensor<4>,
    /// `(B)` half-extents h.
    half_extent: Tensor<1>,
    /// `(B, 21, 3)` joints relative to the wrist, crop frame, metres.
    y: Tensor<3>,
    /// `(B, 21, 2)` where the joints appear in the crop, crop coordinates.
    crop_xy: Tensor<3>,
    /// `(B, 1, 1)` the crop's metric half-width at the wrist, `z₀ · h`, metres.
    metric_half_width: Tensor<3>,
}

/// Weight of the pixel-aligned head's crop-keypoint term against the 3D MPJPE: the mean
/// distance of the predicted and true crop coordinates, scaled to metres by the crop's true
/// metric half-width, so both terms are metres of comparable size.
pub const CROP_KEYPOINT_WEIGHT: f64 = 1.0;

/// The crops `samples[idx]` as a batch.
fn batch(
    samples: &[HandSample],
    idx: &[usize],
    side: usize,
    mut augment: Option<&mut ChaCha8Rng>,
    turn_degrees: f64,
    device: &Device,
) -> Batch {
    let mut x = Vec::with_capacity(idx.len() * 3 * side * side);
    let mut y = Vec::with_capacity(idx.len() * HAND_JOINTS * 3);
    let mut h = Vec::with_capacity(idx.len());
    let mut xy = Vec::with_capacity(idx.len() * HAND_JOINTS * 2);
    let mut m = Vec::with_capacity(idx.len());
    for &i in idx {
        let turned = match augment.as_deref_mut() {
            Some(rng) if turn_degrees > 0.0 => {
                let max = turn_degrees.to_radians();
                let angle = rng.gen_range(-max..=max);
                let zoom = rng.gen_range(0.9..1.1);
                Some(turn_and_zoom(&samples[i], side, angle, zoom))
            }
            _ => None,
        };
        let s = turned.as_ref().unwrap_or(&samples[i]);
        x.extend(normalise(&s.pixels, augment.as_deref_mut()));
        y.extend_from_slice(&s.joints);
        let hs = f64::from(s.half_extent);
        h.push(s.half_extent);
        m.push((f64::from(s.wrist[2]) * hs) as f32);
        for j in s.joints.chunks_exact(3) {
            let q: Vec<f64> = (0..3).map(|k| f64::from(j[k] + s.wrist[k])).collect();
            // A joint behind the camera's plane cannot appear; it keeps the crop's centre.
            let z = q[2].max(1e-3);
            xy.push((q[0] / z / hs) as f32);
            xy.push((q[1] / z / hs) as f32);
        }
    }
    let b = idx.len();
    Batch {
        x: Tensor::from_data(TensorData::new(x, [b, 3, side, side]), device),
        half_extent: Tensor::from_data(TensorData::new(h, [b]), device),
        y: Tensor::from_data(TensorData::new(y, [b, HAND_JOINTS, 3]), device),
        crop_xy: Tensor::from_data(TensorData::new(xy, [b, HAND_JOINTS, 2]), device),
        metric_half_width: Tensor::from_data(TensorData::new(m, [b, 1, 1]), device),
    }
}

/// The training loss, metres: MPJPE of the wrist-relative joints, plus for the pixel-aligned
/// head [`CROP_KEYPOINT_WEIGHT`] × the crop keypoints' mean distance in metres at the hand.
fn pose_loss(out: HandPoseOut, batch: Batch) -> Tensor<1> {
    let joints = mpjpe_loss(out.joints, batch.y);
    match out.crop_xy {
        None => joints,
        Some(xy) => {
            let d = (xy - batch.crop_xy) * batch.metric_half_width;
            let dist = d.powf_scalar(2.0).sum_dim(2).add_scalar(1e-12).sqrt();
            joints + dist.mean().mul_scalar(CROP_KEYPOINT_WEIGHT)
        }
    }
}

/// Trains (or resumes) a hand-pose run in `run`: `config.json`, `log.jsonl`, `checkpoint/`,
/// and `model.safetensors` at the end.
pub fn train_hand_pose(
    config: &HandPoseConfig,
    settings: &HandTrainSettings,
    train: &[HandSample],
    val: &[HandSample],
    run: &Path,
    progress: &dyn Progress,
) -> Result<TrainEnd, TrainError> {
    config.check().map_err(TrainError::Invalid)?;
    if train.is_empty() || val.is_empty() {
        return Err(TrainError::Invalid(
            "no hand crops to train or validate on".into(),
        ));
    }
    let side = config.crop;
    if let Some(s) = train
        .iter()
        .chain(val)
        .find(|s| s.pixels.len() != 3 * side * side)
    {
        return Err(TrainError::Invalid(format!(
            "a crop of frame {:?} has {} values, the preset's {side}² crops need {}; render the data with --hand-crops {side}",
            s.frame,
            s.pixels.len(),
            3 * side * side
        )));
    }
    let ckpt = run.join("checkpoint");
    let base = Device::flex();
    let device = base.clone().autodiff();
    device.seed(settings.seed);
    let mut net = HandPoseNet::new(config, &device);
    let fresh = !ckpt.join("state.json").exists();
    if let (true, Some(w)) = (fresh, &settings.init_weights) {
        net = crate::train::load_into(net, w)
            .map_err(|e| TrainError::Invalid(format!("--init {}: {e}", w.display())))?;
        progress.message(&format!("starting from {}", w.display()));
    }
    if let (true, Some(w)) = (fresh, &settings.init_backbone) {
        net = net
            .with_backbone_from(w)
            .map_err(|e| TrainError::Invalid(format!("--init-backbone {}: {e}", w.display())))?;
        progress.message(&format!(
            "backbone from {} (output layer afresh)",
            w.display()
        ));
    }
    let optim = AdamConfig::new().with_epsilon(1e-8).init();
    let (mut net, mut optim, start, mut log) = crate::checkpoint::open_run(
        run,
        net,
        optim,
        config,
        |s: &State| s.config == *config && s.settings == *settings,
        |s: &State| s.step,
    )
    .map_err(TrainError::Invalid)?;
    if start > 0 {
        progress.message(&format!("resuming at step {start}"));
    }
    let mut write_log = |e: &LogEntry| log.write(e).map_err(TrainError::Invalid);
    let n_val = settings.validation_crops.clamp(1, val.len());
    let val_idx: Vec<usize> = (0..n_val).map(|i| i * val.len() / n_val).collect();
    let val_set: Vec<HandSample> = val_idx.iter().map(|&i| val[i].clone()).collect();
    let clock = std::time::Instant::now();
    for step in start..settings.steps {
        let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
        rng.set_stream(step + 1);
        let idx: Vec<usize> = (0..settings.batch)
            .map(|_| rng.gen_range(0..train.len()))
            .collect();
        let b = batch(
            train,
            &idx,
            side,
            settings.augment.then_some(&mut rng),
            settings.turn_degrees,
            &device,
        );
        device.seed(settings.seed.wrapping_mul(0x9e37_79b9).wrapping_add(step));
        let out = net.forward(b.x.clone(), b.half_extent.clone());
        let loss = pose_loss(out, b);
        let loss_mm = f64::from(loss.clone().into_scalar::<f32>()) * 1000.0;
        if !loss_mm.is_finite() {
            return Err(TrainError::Invalid(format!(
                "the loss became {loss_mm} at step {step}; lower --lr"
            )));
        }
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        let lr = warmup_cosine(
            settings.lr,
            settings.warmup_steps,
            settings.steps,
            settings.final_lr_share,
            step,
        );
        net = optim.step(lr, net, grads);
        let done = step + 1;
        progress.step(done, settings.steps, loss_mm);
        write_log(&LogEntry {
            step: done,
            loss_mm: Some(loss_mm),
            lr: Some(lr),
            val_mpjpe_mm: None,
            val_pa_mpjpe_mm: None,
            elapsed_s: clock.elapsed().as_secs_f64(),
        })?;
        if done % settings.validate_every == 0 || done == settings.steps {
            let e = evaluate_pose(&net.valid(), &val_set, settings.batch.max(1), &base);
            progress.message(&format!(
                "step {done}: validation MPJPE {:.1} mm, PA-MPJPE {:.1} mm",
                e.all.mpjpe_mm, e.all.pa_mpjpe_mm
            ));
            write_log(&LogEntry {
                step: done,
                loss_mm: None,
                lr: None,
                val_mpjpe_mm: Some(e.all.mpjpe_mm),
                val_pa_mpjpe_mm: Some(e.all.pa_mpjpe_mm),
                elapsed_s: clock.elapsed().as_secs_f64(),
            })?;
        }
        let stop = progress.should_stop() && done < settings.steps;
        crate::checkpoint::save_if_due(
            || net.valid(),
            &optim,
            || State {
                step: done,
                config: config.clone(),
                settings: settings.clone(),
            },
            &ckpt,
            done,
            settings.steps,
            settings.checkpoint_every,
            stop,
        )
        .map_err(TrainError::Invalid)?;
        if stop {
            return Ok(TrainEnd::Stopped(done));
        }
    }
    let final_path = run.join("model.safetensors");
    save_weights(&net.valid(), &final_path)?;
    Ok(TrainEnd::Finished(final_path))
}

/// Errors of one group of crops, millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HandScores {
    pub crops: usize,
    /// Mean joint error of the wrist-relative joints (root-aligned MPJPE, §6), over the 20
    /// non-wrist joints (the wrist is 0 by construction).
    pub mpjpe_mm: f64,
    /// After a similarity (Procrustes) alignment of all 21 joints.
    pub pa_mpjpe_mm: f64,
}

/// Evaluation of the hand-pose network on crops.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandPoseEvaluation {
    pub left: HandScores,
    pub right: HandScores,
    pub all: HandScores,
    /// Spearman rank correlation of each joint's predicted spread with its error.
    pub uncertainty_spearman: Option<f64>,
    /// Mean error per joint (MANO order), millimetres.
    pub per_joint_mm: Vec<f64>,
}

/// Runs `net` on `samples` and scores it.
pub fn evaluate_pose(
    net: &HandPoseNet,
    samples: &[HandSample],
    batch_size: usize,
    device: &Device,
) -> HandPoseEvaluation {
    let side = (samples.first().map_or(0, |s| s.pixels.len() / 3) as f64).sqrt() as usize;
    let mut sums = [[0f64; 3]; 2];
    let mut per_joint = [0f64; HAND_JOINTS];
    let (mut spreads, mut errors) = (Vec::new(), Vec::new());
    let idx: Vec<usize> = (0..samples.len()).collect();
    for chunk in idx.chunks(batch_size.max(1)) {
        let b = batch(samples, chunk, side, None, 0.0, device);
        let out = net.forward(b.x, b.half_extent);
        let joints = out.joints.into_data().try_to_vec::<f32>().expect("f32");
        let spread = out.spread.into_data().try_to_vec::<f32>().expect("f32");
        for (k, &i) in chunk.iter().enumerate() {
            let to_joints = |v: &[f32]| -> Vec<Joint> {
                (0..HAND_JOINTS)
                    .map(|j| {
                        Joint::new(
                            f64::from(v[j * 3]),
                            f64::from(v[j * 3 + 1]),
                            f64::from(v[j * 3 + 2]),
                        )
                    })
                    .collect()
            };
            let pred = to_joints(&joints[k * 63..(k + 1) * 63]);
            let gt = to_joints(&samples[i].joints);
            let e = joint_errors(&pred, &gt);
            let pa = pa_joint_errors(&pred, &gt);
            let s = usize::from(samples[i].side != LEFT);
            sums[s][0] += 1.0;
            sums[s][1] += e[1..].iter().sum::<f64>() / 20.0 * 1000.0;
            sums[s][2] += pa.iter().sum::<f64>() / 21.0 * 1000.0;
            for j in 0..HAND_JOINTS {
                per_joint[j] += e[j] * 1000.0;
            }
            for j in 1..HAND_JOINTS {
                spreads.push(f64::from(spread[k * HAND_JOINTS + j]));
                errors.push(e[j]);
            }
        }
    }
    let scores = |c: f64, m: f64, p: f64| HandScores {
        crops: c as usize,
        mpjpe_mm: if c > 0.0 { m / c } else { f64::NAN },
        pa_mpjpe_mm: if c > 0.0 { p / c } else { f64::NAN },
    };
    let n = samples.len().max(1) as f64;
    HandPoseEvaluation {
        left: scores(sums[0][0], sums[0][1], sums[0][2]),
        right: scores(sums[1][0], sums[1][1], sums[1][2]),
        all: scores(
            sums[0][0] + sums[1][0],
            sums[0][1] + sums[1][1],
            sums[0][2] + sums[1][2],
        ),
        uncertainty_spearman: spearman(&spreads, &errors),
        per_joint_mm: per_joint.iter().map(|v| v / n).collect(),
    }
}
