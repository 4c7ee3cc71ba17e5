//! `egomocap eval`: MPJPE, PA-MPJPE and BA-MPJPE of predicted against ground-truth joints,
//! and `egomocap eval poses`: a pose file against its synthetic dataset's labels.

use anyhow::Result;
use egomocap_skeleton::joints::BODY_NAMES;
use egomocap_skeleton::metrics::SkeletonKind;
use egomocap_skeleton::SequenceMetrics;

use crate::args::{EvalArgs, EvalPosesArgs, SkeletonArg};
use crate::bad_input;
use crate::io;
use crate::report::{metrics_json, metrics_table};

/// `egomocap eval --pred --gt` (the subcommands of `eval` are their own modules').
pub fn run(args: &EvalArgs) -> Result<()> {
    let (Some(pred_path), Some(gt_path)) = (&args.pred, &args.gt) else {
        return Err(bad_input!("--pred and --gt are required"));
    };
    let pred = io::read_joints(pred_path)?;
    let gt = io::read_joints(gt_path)?;
    let kind = match args.skeleton {
        SkeletonArg::Body => SkeletonKind::Body,
        SkeletonArg::Hand => SkeletonKind::Hand,
    };
    let metrics = SequenceMetrics::evaluate(&pred, &gt, kind)
        .map_err(|e| bad_input!("{:?} vs {:?}: {e}", pred_path, gt_path))?;
    if args.json {
        println!("{}", serde_json::to_string(&metrics_json(&metrics, kind))?);
    } else {
        print!("{}", metrics_table(&metrics, kind));
    }
    Ok(())
}

/// `egomocap eval poses`: a pose file against the labels of the dataset it was predicted from.
pub fn eval_poses(args: &EvalPosesArgs) -> Result<()> {
    use egomocap_pipeline::score::{labelled_frames, score};
    let poses = egomocap_nets::posefile::Poses::read(&args.pred).map_err(|e| bad_input!("{e}"))?;
    let ds = egomocap_synth::reader::Dataset::open(&args.data).map_err(|e| bad_input!("{e}"))?;
    let truth = labelled_frames(&poses, &ds, &args.data)
        .map_err(|e| bad_input!("{}: {e}", args.pred.display()))?;
    let s = score(&poses, &truth).map_err(|e| bad_input!("{}: {e}", args.pred.display()))?;
    if args.json {
        println!("{}", serde_json::to_string(&s)?);
        return Ok(());
    }
    print!("{}", poses_table(&s, &args.pred, &args.data));
    Ok(())
}

/// `eval poses`' table, millimetres.
fn poses_table(
    s: &egomocap_pipeline::score::PoseScores,
    pred: &std::path::Path,
    data: &std::path::Path,
) -> String {
    use egomocap_pipeline::score::BodyScores;
    let mut t = format!(
        "{} against {}: {} frames in {}; millimetres\n\n",
        pred.display(),
        data.display(),
        s.frames,
        crate::report::count(s.sequences, "sequence")
    );
    let accel = |b: &BodyScores| b.accel_error_mm.map_or("—".into(), |a| format!("{a:.2}"));
    t += &format!(
        "  {:<22}{:>9}{:>10}{:>10}{:>14}\n",
        "body", "MPJPE", "PA-MPJPE", "BA-MPJPE", "accel (/fr²)"
    );
    let mut rows = vec![("as written", &s.body)];
    if let Some(b) = &s.body_input {
        rows = vec![("before refinement", b), ("refined", &s.body)];
    }
    for (name, b) in rows {
        t += &format!(
            "  {:<22}{:>9.2}{:>10.2}{:>10.2}{:>14}\n",
            name,
            b.mpjpe_mm,
            b.pa_mpjpe_mm,
            b.ba_mpjpe_mm,
            accel(b)
        );
    }
    t += &format!("\n  {}\n", s.body.ray.describe(&s.body.visibility));
    if let Some(h) = &s.hands {
        t += &format!(
            "\n  {:<22}{:>7}{:>14}{:>10}{:>10}\n",
            "hands labelled in view", "hands", "root-aligned", "PA-MPJPE", "absolute"
        );
        for (name, x) in [("left", &h.left), ("right", &h.right), ("both", &h.all)] {
            t += &format!(
                "  {:<22}{:>7}{:>14.2}{:>10.2}{:>10.2}\n",
                name, x.hands, x.mpjpe_mm, x.pa_mpjpe_mm, x.absolute_mpjpe_mm
            );
        }
        if let Some(f) = &h.in_view {
            t += &format!(
                "\n  in-view flags right for {:.1} % of {} hands ({} labelled in view; {} hidden \
                 flagged in view, {} in view flagged hidden)\n",
                100.0 * f.right_share,
                f.hands,
                f.labelled_in_view,
                f.false_alarms,
                f.missed
            );
        }
    }
    let refined = s.body_input.is_some();
    t += &format!(
        "\n  {:<30}{:>6}{:>9}{:>10}{}\n",
        "body by motion",
        "frames",
        "MPJPE",
        "PA-MPJPE",
        if refined { "    before" } else { "" }
    );
    for m in &s.by_motion {
        t += &format!(
            "  {:<30}{:>6}{:>9.2}{:>10.2}",
            m.motion, m.frames, m.mpjpe_mm, m.pa_mpjpe_mm
        );
        if let Some(b) = m.input_mpjpe_mm {
            t += &format!("{b:>10.2}");
        }
        t.push('\n');
    }
    t += &format!("\n  {:<16}{:>9}\n", "joint", "MPJPE");
    for (name, e) in BODY_NAMES.iter().zip(&s.body.per_joint_mpjpe_mm) {
        t += &format!("  {name:<16}{e:>9.2}\n");
    }
    t
}
