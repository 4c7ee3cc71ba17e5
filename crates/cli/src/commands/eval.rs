//! `egomocap eval`: MPJPE, PA-MPJPE and BA-MPJPE of predicted against ground-truth joints,
//! and `egomocap eval poses`: a pose file against its synthetic dataset's labels.

use anyhow::Result;
use egomocap_skeleton::joints::{BODY_NAMES, HAND_NAMES};
use egomocap_skeleton::metrics::SkeletonKind;
use egomocap_skeleton::SequenceMetrics;
use serde_json::{json, Value};

use crate::args::{EvalArgs, EvalPosesArgs, SkeletonArg};
use crate::bad_input;
use crate::io;

pub fn run(args: &EvalArgs) -> Result<()> {
    match &args.what {
        Some(crate::args::EvalCommand::Body(body)) => return super::body::eval(body),
        Some(crate::args::EvalCommand::Prior(p)) => return super::prior::eval(p),
        Some(crate::args::EvalCommand::Hands(h)) => return super::hands::eval(h),
        Some(crate::args::EvalCommand::Poses(p)) => return eval_poses(p),
        Some(crate::args::EvalCommand::Benchmark(b)) => return super::benchmark::run(b),
        None => {}
    }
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
        println!("{}", serde_json::to_string(&to_json(&metrics, kind))?);
    } else {
        print!("{}", table(&metrics, kind));
    }
    Ok(())
}

fn names(kind: SkeletonKind) -> &'static [&'static str] {
    match kind {
        SkeletonKind::Body => &BODY_NAMES,
        SkeletonKind::Hand => &HAND_NAMES,
    }
}

pub(crate) fn mm(v: f64) -> f64 {
    v * 1000.0
}

/// `{"mpjpe_mm", "pa_mpjpe_mm", "ba_mpjpe_mm" (body only), "frames", "skeleton", "per_joint"}`.
pub fn to_json(m: &SequenceMetrics, kind: SkeletonKind) -> Value {
    let per_joint: Vec<Value> = names(kind)
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let mut v = json!({
                "joint": name,
                "mpjpe_mm": mm(m.per_joint_mpjpe[j]),
                "pa_mpjpe_mm": mm(m.per_joint_pa_mpjpe[j]),
            });
            if let Some(ba) = &m.per_joint_ba_mpjpe {
                v["ba_mpjpe_mm"] = json!(mm(ba[j]));
            }
            v
        })
        .collect();
    let mut out = json!({
        "mpjpe_mm": mm(m.mpjpe),
        "pa_mpjpe_mm": mm(m.pa_mpjpe),
    });
    if let Some(ba) = m.ba_mpjpe {
        out["ba_mpjpe_mm"] = json!(mm(ba));
    }
    out["frames"] = json!(m.frames);
    out["skeleton"] = json!(match kind {
        SkeletonKind::Body => "body",
        SkeletonKind::Hand => "hand",
    });
    out["per_joint"] = Value::Array(per_joint);
    out
}

/// A human-readable table in millimetres.
pub fn table(m: &SequenceMetrics, kind: SkeletonKind) -> String {
    let mut s = String::new();
    let (label, note) = match kind {
        SkeletonKind::Body => ("body, 15 joints", "MPJPE on camera-frame positions"),
        SkeletonKind::Hand => (
            "hand, 21 joints",
            "MPJPE after aligning the wrists (joint 0)",
        ),
    };
    s += &format!("{} frames, {label}; {note}; millimetres\n", m.frames);
    s += &format!("  MPJPE     {:8.2}\n", mm(m.mpjpe));
    s += &format!("  PA-MPJPE  {:8.2}\n", mm(m.pa_mpjpe));
    if let Some(ba) = m.ba_mpjpe {
        s += &format!("  BA-MPJPE  {:8.2}\n", mm(ba));
    }
    s += &format!("\n  {:<16}{:>9}{:>10}", "joint", "MPJPE", "PA-MPJPE");
    if m.ba_mpjpe.is_some() {
        s += &format!("{:>10}", "BA-MPJPE");
    }
    s.push('\n');
    for (j, name) in names(kind).iter().enumerate() {
        s += &format!(
            "  {:<16}{:>9.2}{:>10.2}",
            name,
            mm(m.per_joint_mpjpe[j]),
            mm(m.per_joint_pa_mpjpe[j])
        );
        if let Some(ba) = &m.per_joint_ba_mpjpe {
            s += &format!("{:>10.2}", mm(ba[j]));
        }
        s.push('\n');
    }
    s
}

/// `egomocap eval poses`: a pose file against the labels of the dataset it was predicted from.
fn eval_poses(args: &EvalPosesArgs) -> Result<()> {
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
        super::count(s.sequences, "sequence")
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
