//! `egomocap eval body` and `egomocap predict body | whole-body`: the body network (and the
//! hands stage) on frames, through `egomocap_pipeline`.

use anyhow::Result;
use egomocap_nets::predict::{evaluate, predict_dataset};
use egomocap_skeleton::metrics::SkeletonKind;
use egomocap_synth::reader::Dataset;
use serde_json::json;

use crate::args::{EvalBodyArgs, PredictBodyArgs, PredictWholeBodyArgs};
use crate::bad_input;
use crate::report::{metrics_json, metrics_table, mm};
use crate::resumable::{run_key, say_wrote_whole_body};

pub fn eval(args: &EvalBodyArgs) -> Result<()> {
    let ds = Dataset::open(&args.data).map_err(|e| bad_input!("{e}"))?;
    let model = crate::load::body_model(&args.model)?
        .with_camera(&ds.camera())
        .map_err(|e| bad_input!("{}: {e}", args.data.display()))?;
    if ds.is_empty() {
        return Err(bad_input!(
            "{}: the dataset has no frames",
            args.data.display()
        ));
    }
    let n = ds.len();
    let count = args.frames.unwrap_or(n).clamp(1, n);
    let frames: Vec<usize> = (0..count).map(|i| i * n / count).collect();
    let pb = crate::progress::bar(frames.len() as u64, "frames");
    let preds = predict_dataset(&model, &ds, &frames, args.model.batch, &|d| {
        pb.set_position(d as u64)
    })?;
    pb.finish_and_clear();
    let ev = evaluate(&ds, &frames, &preds)?;
    let unc = json!({
        "spearman_spread": ev.spearman_spread,
        "spearman_reference_hm": ev.spearman_reference,
        "note": "Spearman correlation between each joint's error and its uncertainty (the reference value negated); higher is better",
    });
    if let Some(path) = &args.sheet {
        let sheet = egomocap_viz::sheet::median_and_worst(&args.data, &ds, &frames, &preds)?;
        crate::io::write_png(path, &sheet)?;
        eprintln!("{}: each motion's median and worst frame", path.display());
    }
    if args.json {
        let mut v = metrics_json(&ev.metrics, SkeletonKind::Body);
        v["uncertainty"] = unc;
        v["model"] = json!(model.config.name);
        v["flip_test"] = json!(model.flip_test());
        v["roll_test_degrees"] = json!(model.roll_test());
        let (ray, visibility) = splits_mm(&ev);
        v["ray"] = json!(ray);
        v["visibility"] = json!(visibility);
        v["by_motion"] = ev
            .by_motion
            .iter()
            .map(|m| {
                json!({
                    "motion": m.motion,
                    "sequences": m.sequences,
                    "frames": m.metrics.frames,
                    "mpjpe_mm": mm(m.metrics.mpjpe),
                    "pa_mpjpe_mm": mm(m.metrics.pa_mpjpe),
                })
            })
            .collect();
        println!("{}", serde_json::to_string(&v)?);
    } else {
        print!("{}", metrics_table(&ev.metrics, SkeletonKind::Body));
        let f = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.3}"));
        println!(
            "uncertainty vs. error (Spearman): spread {}, reference HM {}",
            f(ev.spearman_spread),
            f(ev.spearman_reference)
        );
        let (ray, visibility) = splits_mm(&ev);
        println!("{}", ray.describe(&visibility));
        println!(
            "\n  {:<32}{:>6}{:>8}{:>9}{:>10}",
            "motion", "seqs", "frames", "MPJPE", "PA-MPJPE"
        );
        for m in &ev.by_motion {
            println!(
                "  {:<32}{:>6}{:>8}{:>9.1}{:>10.1}",
                m.motion,
                m.sequences,
                m.metrics.frames,
                mm(m.metrics.mpjpe),
                mm(m.metrics.pa_mpjpe)
            );
        }
    }
    Ok(())
}

pub fn predict(args: &PredictBodyArgs) -> Result<()> {
    let body = crate::load::body_model(&args.model)?;
    let (pipeline, camera_name) =
        crate::load::for_frames(body, None, args.io.calib.as_deref(), &args.io.input)?;
    let stamp = egomocap_pipeline::resume::weights_stamp(&[args.model.weights.as_deref()]);
    let key = run_key("predict body", &args.io, &[&args.model, &stamp]);
    let Some(poses) = crate::resumable::predict(&pipeline, &args.io, args.model.batch, key)? else {
        return Ok(());
    };
    if args.io.json {
        println!("{}", serde_json::to_string(&poses.to_json())?);
    }
    eprintln!(
        "wrote {} ({} frames, model {}, camera {camera_name})",
        args.io.out.display(),
        poses.frames(),
        pipeline.body().config.name
    );
    Ok(())
}

pub fn predict_whole_body(args: &PredictWholeBodyArgs) -> Result<()> {
    let body = crate::load::body_model(&args.model)?;
    let hands = crate::load::hand_stage(&args.hands, &args.detector)?;
    let (pipeline, camera_name) =
        crate::load::for_frames(body, Some(hands), args.io.calib.as_deref(), &args.io.input)?;
    let stamp = egomocap_pipeline::resume::weights_stamp(&[
        args.model.weights.as_deref(),
        args.hands.hand_weights.as_deref(),
        args.detector.detector_weights.as_deref(),
    ]);
    let key = run_key(
        "predict whole-body",
        &args.io,
        &[&args.model, &args.hands, &args.detector, &stamp],
    );
    let Some(poses) = crate::resumable::predict(&pipeline, &args.io, args.model.batch, key)? else {
        return Ok(());
    };
    if args.io.json {
        println!("{}", serde_json::to_string(&poses.to_json())?);
    }
    say_wrote_whole_body(&args.io.out, &poses, &pipeline, &camera_name);
    Ok(())
}

/// The evaluation's error splits in millimetres, as `eval poses` reports them.
fn splits_mm(
    ev: &egomocap_nets::predict::BodyEvaluation,
) -> (
    egomocap_pipeline::score::RaySplit,
    egomocap_pipeline::score::VisibilitySplit,
) {
    (ev.ray.into(), ev.visibility.into())
}
