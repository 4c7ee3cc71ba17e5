//! Text and JSON of results, shared by the commands (this module imports none of them):
//! joint-error metrics in millimetres, counts with their nouns.

use egomocap_skeleton::joints::{BODY_NAMES, HAND_NAMES};
use egomocap_skeleton::metrics::SkeletonKind;
use egomocap_skeleton::SequenceMetrics;
use serde_json::{json, Value};

/// `n` and `noun`, plural unless `n` is 1: "1 sequence", "3 sequences".
pub fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

fn names(kind: SkeletonKind) -> &'static [&'static str] {
    match kind {
        SkeletonKind::Body => &BODY_NAMES,
        SkeletonKind::Hand => &HAND_NAMES,
    }
}

pub fn mm(v: f64) -> f64 {
    v * 1000.0
}

/// `{"mpjpe_mm", "pa_mpjpe_mm", "ba_mpjpe_mm" (body only), "frames", "skeleton", "per_joint"}`.
pub fn metrics_json(m: &SequenceMetrics, kind: SkeletonKind) -> Value {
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
pub fn metrics_table(m: &SequenceMetrics, kind: SkeletonKind) -> String {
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

#[cfg(test)]
mod tests {
    #[test]
    fn counts_say_one_or_many() {
        assert_eq!(super::count(1, "sequence"), "1 sequence");
        assert_eq!(super::count(0, "sequence"), "0 sequences");
        assert_eq!(super::count(40, "frame"), "40 frames");
    }
}
