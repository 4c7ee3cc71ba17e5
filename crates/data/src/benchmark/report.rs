//! A benchmark run as the paper reports it: the single-frame and the refined rows of egomocap
//! beside the paper's rows for the same set (its Tables 1 and 2), the labels left out listed.

use serde::{Deserialize, Serialize};

use super::score::{published, Published, Row, Table};
use super::{Benchmark, BenchmarkKind, SkipReason, Skipped};

/// Every row the paper's table has for `kind` (paper-egowholemocap-cvpr2024.tex): the other
/// methods it compares with, then its own ([`published`]). Millimetres.
pub fn paper_table(kind: BenchmarkKind) -> Vec<Published> {
    const T1: &str = "Table 1 (table:main)";
    const T2: &str = "Table 2 (table:hand)";
    let row = |method: &str, source: &str, m, pa, ba| Published {
        method: method.to_owned(),
        source: source.to_owned(),
        mpjpe_mm: m,
        pa_mpjpe_mm: pa,
        ba_mpjpe_mm: ba,
    };
    let mut rows = match kind {
        BenchmarkKind::SceneEgo => vec![
            row("EgoPW", T1, Some(189.6), Some(105.3), None),
            row("SceneEgo", T1, Some(118.5), Some(92.75), None),
        ],
        BenchmarkKind::SceneEgoHands => vec![row("Hand4Whole", T2, Some(49.66), Some(13.85), None)],
        BenchmarkKind::GlobalEgo => vec![
            row("EgoPW", T1, None, Some(81.71), Some(64.87)),
            row("EgoHMR", T1, None, Some(85.80), None),
            row("SceneEgo", T1, None, Some(76.50), Some(61.92)),
        ],
        BenchmarkKind::EgoWholeBodyTest => Vec::new(),
    };
    rows.extend(published(kind));
    rows
}

/// One benchmark run: what was scored, the tables, and the labels left out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub benchmark: BenchmarkKind,
    /// Where the predictions came from (the networks and their weights, or a file).
    pub predicted_by: String,
    /// Frames scored.
    pub frames: usize,
    /// The labels the original code leaves out, each with its reason.
    pub skipped: Vec<Skipped>,
    /// Oddities of the layout ([`Benchmark::warnings`]).
    pub warnings: Vec<String>,
    /// The single-frame predictions ("Ours-Single" in the paper).
    pub single_frame: Option<Table>,
    /// After the motion refinement ("Ours-Refined").
    pub refined: Option<Table>,
    /// The paper's rows for this set ([`paper_table`]).
    pub paper: Vec<Published>,
}

/// The columns the paper's table has for a kind: (header, value of a row, value of a paper
/// row).
type Column = (
    &'static str,
    fn(&Row) -> Option<f64>,
    fn(&Published) -> Option<f64>,
);

fn columns(kind: BenchmarkKind) -> Vec<Column> {
    let mpjpe: Column = ("MPJPE", |r| r.body.and_then(|b| b.mpjpe_mm), |p| p.mpjpe_mm);
    let pa: Column = (
        "PA-MPJPE",
        |r| r.body.map(|b| b.pa_mpjpe_mm),
        |p| p.pa_mpjpe_mm,
    );
    let ba: Column = (
        "BA-MPJPE",
        |r| r.body.map(|b| b.ba_mpjpe_mm),
        |p| p.ba_mpjpe_mm,
    );
    let hand: Column = ("hand MPJPE", |r| r.hands.map(|h| h.mean.mpjpe_mm), |_| None);
    let hand_pa: Column = ("hand PA", |r| r.hands.map(|h| h.mean.pa_mpjpe_mm), |_| None);
    match kind {
        // Table 1 gives MPJPE and PA-MPJPE; BA-MPJPE is added as the protocol computes it.
        BenchmarkKind::SceneEgo => vec![mpjpe, pa, ba],
        BenchmarkKind::GlobalEgo => vec![pa, ba],
        // Table 2: the mean of both hands, wrist-aligned.
        BenchmarkKind::SceneEgoHands => {
            let m: Column = ("MPJPE", hand.1, |p| p.mpjpe_mm);
            let pa: Column = ("PA-MPJPE", hand_pa.1, |p| p.pa_mpjpe_mm);
            vec![m, pa]
        }
        BenchmarkKind::EgoWholeBodyTest => vec![mpjpe, pa, ba, hand, hand_pa],
    }
}

/// `what` of each reason, counted: "no-pose 3, before-sync 1".
fn reason_counts(skipped: &[Skipped]) -> String {
    let mut counts: Vec<(&'static str, usize)> = Vec::new();
    for s in skipped {
        let name = reason_name(&s.reason);
        match counts.iter_mut().find(|(n, _)| *n == name) {
            Some(c) => c.1 += 1,
            None => counts.push((name, 1)),
        }
    }
    counts
        .iter()
        .map(|(n, c)| format!("{n} {c}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn reason_name(r: &SkipReason) -> &'static str {
    match r {
        SkipReason::NoPose => "no-pose",
        SkipReason::BeforeSync { .. } => "before-sync",
        SkipReason::MissingImage { .. } => "missing-image",
        SkipReason::PastLastImage { .. } => "past-last-image",
    }
}

fn describe_skip(s: &Skipped) -> String {
    let why = match &s.reason {
        SkipReason::NoPose => "no pose (ego_pose_gt is None)".to_owned(),
        SkipReason::BeforeSync { ext } => format!("before the sync frame ext {ext}"),
        SkipReason::MissingImage { image } => format!("no image {}", image.display()),
        SkipReason::PastLastImage { images } => {
            format!("past the last of the folder's {images} entries")
        }
    };
    format!(
        "{} entry {} (frame {}): {}",
        s.sequence, s.entry, s.frame_id, why
    )
}

impl Report {
    /// A report of `bench` scored as `single_frame` and `refined`.
    pub fn new(
        bench: &Benchmark,
        predicted_by: String,
        single_frame: Option<Table>,
        refined: Option<Table>,
    ) -> Report {
        Report {
            benchmark: bench.kind,
            predicted_by,
            frames: bench.frames.len(),
            skipped: bench.skipped.clone(),
            warnings: bench.warnings.clone(),
            single_frame,
            refined,
            paper: paper_table(bench.kind),
        }
    }

    /// The report as text: the paper's table with egomocap's rows under it, then each
    /// sequence, then every label left out.
    pub fn to_text(&self) -> String {
        let cols = columns(self.benchmark);
        let f = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |v| format!("{v:.2}"));
        let mut out = format!(
            "{}: {} frames scored, {} labels skipped{}; predicted by {}; millimetres\n\n",
            self.benchmark,
            self.frames,
            self.skipped.len(),
            if self.skipped.is_empty() {
                String::new()
            } else {
                format!(" ({})", reason_counts(&self.skipped))
            },
            self.predicted_by
        );
        let header = |first: &str| {
            let mut h = format!("{first:<30}");
            for (name, _, _) in &cols {
                h.push_str(&format!("{name:>12}"));
            }
            h.push('\n');
            h
        };
        out.push_str(&header("method"));
        for p in &self.paper {
            out.push_str(&format!("{:<30}", format!("{} (paper)", p.method)));
            for (_, _, of) in &cols {
                out.push_str(&format!("{:>12}", f(of(p))));
            }
            out.push('\n');
        }
        let ours = [
            ("egomocap single-frame", &self.single_frame),
            ("egomocap refined", &self.refined),
        ];
        for (name, table) in ours {
            if let Some(t) = table {
                out.push_str(&format!("{name:<30}"));
                for (_, of, _) in &cols {
                    out.push_str(&format!("{:>12}", f(of(&t.overall))));
                }
                out.push('\n');
            }
        }
        for (name, table) in ours {
            let Some(t) = table else { continue };
            out.push_str(&format!("\n{}", header(&format!("{name}, by sequence"))));
            for r in t.sequences.iter().chain([&t.overall, &t.mean_of_sequences]) {
                out.push_str(&format!("{:<30}", format!("{} ({})", r.sequence, r.frames)));
                for (_, of, _) in &cols {
                    out.push_str(&format!("{:>12}", f(of(r))));
                }
                out.push('\n');
            }
            if self.benchmark != BenchmarkKind::GlobalEgo {
                if let Some(h) = t.overall.hands {
                    out.push_str(&format!(
                        "{:<30}{:>12}{:>12}\n{:<30}{:>12}{:>12}\n",
                        "  left hand (overall)",
                        f(Some(h.left.mpjpe_mm)),
                        f(Some(h.left.pa_mpjpe_mm)),
                        "  right hand (overall)",
                        f(Some(h.right.mpjpe_mm)),
                        f(Some(h.right.pa_mpjpe_mm)),
                    ));
                }
            }
        }
        if !self.skipped.is_empty() {
            out.push_str(&format!("\n{} labels skipped:\n", self.skipped.len()));
            for s in &self.skipped {
                out.push_str(&format!("  {}\n", describe_skip(s)));
            }
        }
        for w in &self.warnings {
            out.push_str(&format!("warning: {w}\n"));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_tables_are_typed_in() {
        // paper-egowholemocap-cvpr2024.tex, Tables 1 and 2: the compared methods first.
        let s = paper_table(BenchmarkKind::SceneEgo);
        assert_eq!(
            s.iter().map(|p| p.method.as_str()).collect::<Vec<_>>(),
            ["EgoPW", "SceneEgo", "Ours-Single", "Ours-Refined"]
        );
        assert_eq!(s[1].mpjpe_mm, Some(118.5));
        let g = paper_table(BenchmarkKind::GlobalEgo);
        assert_eq!((g[1].pa_mpjpe_mm, g[1].ba_mpjpe_mm), (Some(85.80), None));
        let h = paper_table(BenchmarkKind::SceneEgoHands);
        assert_eq!(
            (h[0].mpjpe_mm, h[0].pa_mpjpe_mm),
            (Some(49.66), Some(13.85))
        );
        assert_eq!(h[2].mpjpe_mm, Some(19.37));
    }

    #[test]
    fn skips_are_counted_by_reason() {
        let skip = |reason| Skipped {
            sequence: "jian1".into(),
            entry: 0,
            frame_id: 7,
            reason,
        };
        let s = [
            skip(SkipReason::NoPose),
            skip(SkipReason::BeforeSync { ext: 9 }),
            skip(SkipReason::NoPose),
        ];
        assert_eq!(reason_counts(&s), "no-pose 2, before-sync 1");
        assert_eq!(
            describe_skip(&s[1]),
            "jian1 entry 0 (frame 7): before the sync frame ext 9"
        );
    }
}
