//! `egomocap train hand-pose` and `egomocap eval hands`: the 3D hand-pose network on the hand
//! crops of synthetic datasets.

use anyhow::{Context, Result};
use egomocap_nets::hands::crops::{load_samples, Keep};
use egomocap_nets::hands::model::HandPoseModel;
use egomocap_nets::hands::train::{
    evaluate_pose, train_hand_pose, HandPoseEvaluation, HandTrainEnd, HandTrainSettings,
};
use egomocap_nets::hands::HandPoseConfig;
use egomocap_skeleton::joints::HAND_NAMES;
use egomocap_synth::reader::Dataset;

use super::train::{check_schedule, mm_loss_curve, step_bar, Bar};
use crate::args::{EvalHandsArgs, HandWeightsArgs, TrainHandPoseArgs};
use crate::bad_input;

fn open(dir: &std::path::Path, what: &str) -> Result<Dataset> {
    Dataset::open(dir).map_err(|e| bad_input!("{what} {}: {e}", dir.display()))
}

pub fn train(args: &TrainHandPoseArgs) -> Result<()> {
    let config = HandPoseConfig::load(&args.preset).map_err(|e| bad_input!("{e}"))?;
    check_schedule(
        args.steps,
        args.batch,
        args.checkpoint_every,
        args.validate_every,
        args.lr,
    )?;
    if !(0.0..=180.0).contains(&args.turn) {
        return Err(bad_input!(
            "--turn {} must be in [0, 180] degrees",
            args.turn
        ));
    }
    let (ds, vs) = (
        open(&args.data, "training data")?,
        open(&args.val, "validation data")?,
    );
    eprintln!("reading hand crops ...");
    let train = load_samples(&ds, Keep::InView, args.every).map_err(|e| bad_input!("{e}"))?;
    let val = load_samples(&vs, Keep::InView, 1).map_err(|e| bad_input!("{e}"))?;
    eprintln!(
        "{} training and {} validation crops of hands in view",
        train.len(),
        val.len()
    );
    let settings = HandTrainSettings {
        steps: args.steps,
        batch: args.batch,
        lr: args.lr,
        warmup_steps: args.warmup.min(args.steps),
        final_lr_share: 0.01,
        seed: args.seed,
        checkpoint_every: args.checkpoint_every,
        validate_every: args.validate_every,
        validation_crops: args.val_crops,
        augment: !args.no_augment,
        turn_degrees: args.turn,
        train_crops: train.len(),
    };
    let bar = step_bar(args.steps);
    let end = train_hand_pose(
        &config,
        &settings,
        &train,
        &val,
        &args.out,
        &Bar::with_unit(bar.clone(), "mm"),
    )
    .with_context(|| format!("training {}", args.out.display()))?;
    bar.finish();
    let weights = match end {
        HandTrainEnd::Finished(w) => w,
        HandTrainEnd::Stopped(step) => {
            eprintln!("stopped after step {step}; run the same command to resume");
            return Ok(());
        }
    };
    let png = mm_loss_curve(&args.out)?;
    eprintln!("wrote {} and {}", weights.display(), png.display());
    Ok(())
}

/// The hand-pose model of `--hand-weights`, else the shipped one.
pub fn hand_model(args: &HandWeightsArgs) -> Result<HandPoseModel> {
    match &args.hand_weights {
        Some(w) => HandPoseModel::load(w).map_err(|e| bad_input!("{e}")),
        None => HandPoseModel::shipped().map_err(|e| bad_input!("{e}")),
    }
}

pub fn eval(args: &EvalHandsArgs) -> Result<()> {
    let model = hand_model(&args.model)?;
    let ds = open(&args.data, "dataset")?;
    let samples = load_samples(&ds, Keep::InView, args.every).map_err(|e| bad_input!("{e}"))?;
    if samples.is_empty() {
        return Err(bad_input!("{}: no hand in view", args.data.display()));
    }
    if samples[0].pixels.len() != 3 * model.config.crop * model.config.crop {
        return Err(bad_input!(
            "{}: crops are {} pixels wide, the network expects {}",
            args.data.display(),
            ((samples[0].pixels.len() / 3) as f64).sqrt(),
            model.config.crop
        ));
    }
    let clock = std::time::Instant::now();
    let e = evaluate_pose(&model.net, &samples, args.batch, &model.device);
    let secs = clock.elapsed().as_secs_f64();
    if args.json {
        println!("{}", serde_json::to_string(&to_json(&e, secs))?);
    } else {
        print!("{}", table(&e));
        eprintln!(
            "{} crops in {secs:.1} s ({:.0} crops/s, batch {})",
            e.all.crops,
            e.all.crops as f64 / secs,
            args.batch
        );
    }
    Ok(())
}

fn to_json(e: &HandPoseEvaluation, secs: f64) -> serde_json::Value {
    let side = |s: &egomocap_nets::hands::train::HandScores| {
        serde_json::json!({
            "crops": s.crops,
            "mpjpe_mm": s.mpjpe_mm,
            "pa_mpjpe_mm": s.pa_mpjpe_mm,
        })
    };
    serde_json::json!({
        "left": side(&e.left),
        "right": side(&e.right),
        "mpjpe_mm": e.all.mpjpe_mm,
        "pa_mpjpe_mm": e.all.pa_mpjpe_mm,
        "crops": e.all.crops,
        "per_joint_mm": HAND_NAMES.iter().zip(&e.per_joint_mm).map(|(n, v)| (n.to_string(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
        "uncertainty_spearman": e.uncertainty_spearman,
        "seconds": secs,
    })
}

fn table(e: &HandPoseEvaluation) -> String {
    let mut s = String::new();
    s += "hand     crops   MPJPE (root-aligned) mm   PA-MPJPE mm\n";
    for (name, h) in [("left", &e.left), ("right", &e.right), ("both", &e.all)] {
        s += &format!(
            "{name:<8} {:>5}   {:>24.1}   {:>11.1}\n",
            h.crops, h.mpjpe_mm, h.pa_mpjpe_mm
        );
    }
    s += "per joint (mm):";
    for (n, v) in HAND_NAMES.iter().zip(&e.per_joint_mm).skip(1) {
        s += &format!(" {n} {v:.1}");
    }
    s += "\n";
    if let Some(r) = e.uncertainty_spearman {
        s += &format!("uncertainty (softmax spread) vs error, Spearman: {r:.3}\n");
    }
    s
}
