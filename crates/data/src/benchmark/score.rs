//! The paper's protocols: metrics per sequence and overall, in millimetres, beside the
//! published numbers.
//!
//! The overall figures pool every frame of every sequence, as the original's `evaluate` does
//! (one `keypoint_mpjpe` over the concatenated frames); the unweighted mean of the sequences'
//! figures is given beside them, since papers on these sets report either.

use ndarray::{ArrayView3, ArrayView4};
use serde::{Deserialize, Serialize};

use egomocap_skeleton::metrics::{MetricError, SequenceMetrics, SkeletonKind};
use egomocap_skeleton::{Joint, BODY_JOINTS, HAND_JOINTS};

use super::{Benchmark, BenchmarkError, BenchmarkKind, Frame};

/// Predictions aligned with [`Benchmark::frames`] (row `i` is frame `i`), camera frame, metres.
#[derive(Debug, Clone, Copy, Default)]
pub struct Predictions<'a> {
    /// Body-15, mo2cap2 order: `(F, 15, 3)`.
    pub body: Option<ArrayView3<'a, f64>>,
    /// Hands, MANO order, left then right: `(F, 2, 21, 3)`. Absolute or wrist-relative: the
    /// hand metrics align the wrists (MPJPE) or the whole hand (PA-MPJPE).
    pub hands: Option<ArrayView4<'a, f64>>,
}

/// Body metrics (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodyScores {
    /// On raw camera-frame positions; `None` on GlobalEgoMocap, whose ground truth has no
    /// egocentric camera pose (the original refuses it there).
    pub mpjpe_mm: Option<f64>,
    pub pa_mpjpe_mm: f64,
    pub ba_mpjpe_mm: f64,
}

/// One hand's metrics (mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandPair {
    /// After subtracting the wrist from both; the mean includes the wrist's zero.
    pub mpjpe_mm: f64,
    pub pa_mpjpe_mm: f64,
}

/// Hand metrics: each hand, and their mean (what the paper's Table 2 reports).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandScores {
    pub left: HandPair,
    pub right: HandPair,
    pub mean: HandPair,
}

/// The metrics of a set of frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The sequence, `overall` or `mean of sequences`.
    pub sequence: String,
    pub frames: usize,
    pub body: Option<BodyScores>,
    pub hands: Option<HandScores>,
}

/// A number the paper publishes for this benchmark (mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Published {
    /// The paper's row, e.g. `Ours-Single`.
    pub method: String,
    /// Where in paper-egowholemocap-cvpr2024.tex it is.
    pub source: String,
    pub mpjpe_mm: Option<f64>,
    pub pa_mpjpe_mm: Option<f64>,
    pub ba_mpjpe_mm: Option<f64>,
}

/// A benchmark's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table {
    pub benchmark: BenchmarkKind,
    /// Always `mm`.
    pub units: String,
    /// Frames evaluated.
    pub frames: usize,
    /// Labels the original code leaves out ([`Benchmark::skipped`]).
    pub skipped: usize,
    /// Per sequence, in the order of the frames.
    pub sequences: Vec<Row>,
    /// Every frame pooled: the reference's figure.
    pub overall: Row,
    /// The unweighted mean of the sequences' figures.
    pub mean_of_sequences: Row,
    pub published: Vec<Published>,
}

fn row(method: &str, source: &str, m: Option<f64>, pa: Option<f64>, ba: Option<f64>) -> Published {
    Published {
        method: method.to_owned(),
        source: source.to_owned(),
        mpjpe_mm: m,
        pa_mpjpe_mm: pa,
        ba_mpjpe_mm: ba,
    }
}

/// The paper's numbers for EgoWholeMocap itself on `kind` (paper-egowholemocap-cvpr2024.tex);
/// none for EgoWholeBody's test set, on which it publishes none.
pub fn published(kind: BenchmarkKind) -> Vec<Published> {
    const T1: &str = "Table 1 (table:main)";
    const T2: &str = "Table 2 (table:hand)";
    match kind {
        BenchmarkKind::SceneEgo => vec![
            row("Ours-Single", T1, Some(64.19), Some(50.06), None),
            row("Ours-Refined", T1, Some(57.59), Some(46.55), None),
        ],
        BenchmarkKind::SceneEgoHands => vec![
            row("Ours-Single", T2, Some(23.63), Some(9.59), None),
            row("Ours-Refined", T2, Some(19.37), Some(9.05), None),
        ],
        BenchmarkKind::GlobalEgo => vec![
            row("Ours-Single", T1, None, Some(68.59), Some(55.92)),
            row("Ours-Refined", T1, None, Some(65.83), Some(53.47)),
        ],
        BenchmarkKind::EgoWholeBodyTest => Vec::new(),
    }
}

const MM: f64 = 1000.0;

/// Predicted hands per frame: left, then right.
type HandPoses = (Vec<Vec<Joint>>, Vec<Vec<Joint>>);

/// `(F, J, 3)` rows as poses.
fn poses_of(view: ArrayView3<f64>) -> Vec<Vec<Joint>> {
    view.outer_iter()
        .map(|f| {
            f.outer_iter()
                .map(|j| Joint::new(j[0], j[1], j[2]))
                .collect()
        })
        .collect()
}

impl Benchmark {
    /// Scores `predictions` with the benchmark's protocol. Body predictions are needed for
    /// every kind but `sceneego-hands`, hand predictions for `sceneego-hands`; hand
    /// predictions given for `egowholebody-test` are scored too.
    pub fn score(&self, predictions: &Predictions) -> Result<Table, BenchmarkError> {
        let n = self.frames.len();
        if n == 0 {
            return Err(BenchmarkError::Predictions(format!(
                "{} has no frames to score",
                self.kind
            )));
        }
        let needs_body = self.kind != BenchmarkKind::SceneEgoHands;
        let needs_hands = self.kind == BenchmarkKind::SceneEgoHands;
        let body = match predictions.body {
            Some(b) => {
                if b.shape() != [n, BODY_JOINTS, 3] {
                    return Err(BenchmarkError::Predictions(format!(
                        "body is {:?}, {} needs ({n}, 15, 3): one pose per frame",
                        b.shape(),
                        self.kind
                    )));
                }
                Some(poses_of(b))
            }
            None if needs_body => {
                return Err(BenchmarkError::Predictions(format!(
                    "{} scores the body and no body predictions were given",
                    self.kind
                )))
            }
            None => None,
        };
        let hands = match predictions.hands {
            Some(h) => {
                if h.shape() != [n, 2, HAND_JOINTS, 3] {
                    return Err(BenchmarkError::Predictions(format!(
                        "hands are {:?}, {} needs ({n}, 2, 21, 3): left and right per frame",
                        h.shape(),
                        self.kind
                    )));
                }
                if let Some(f) = self.frames.iter().find(|f| f.hands.is_none()) {
                    return Err(BenchmarkError::Predictions(format!(
                        "hand predictions given, but {} sequence {} frame {} has no hand labels",
                        self.kind, f.sequence, f.frame_id
                    )));
                }
                let side = |s: usize| poses_of(h.index_axis(ndarray::Axis(1), s));
                Some((side(0), side(1)))
            }
            None if needs_hands => {
                return Err(BenchmarkError::Predictions(format!(
                    "{} scores the hands and no hand predictions were given",
                    self.kind
                )))
            }
            None => None,
        };

        let all: Vec<usize> = (0..n).collect();
        let mut sequences = Vec::new();
        for name in self.sequences() {
            let idx: Vec<usize> = all
                .iter()
                .copied()
                .filter(|&i| self.frames[i].sequence == name)
                .collect();
            sequences.push(self.row(name, &idx, body.as_deref(), hands.as_ref())?);
        }
        let overall = self.row("overall", &all, body.as_deref(), hands.as_ref())?;
        let mean_of_sequences = mean_row(&sequences);
        Ok(Table {
            benchmark: self.kind,
            units: "mm".to_owned(),
            frames: n,
            skipped: self.skipped.len(),
            sequences,
            overall,
            mean_of_sequences,
            published: published(self.kind),
        })
    }

    /// The metrics of the frames `idx`.
    fn row(
        &self,
        name: &str,
        idx: &[usize],
        body: Option<&[Vec<Joint>]>,
        hands: Option<&HandPoses>,
    ) -> Result<Row, BenchmarkError> {
        let frames: Vec<&Frame> = idx.iter().map(|&i| &self.frames[i]).collect();
        let take =
            |p: &[Vec<Joint>]| -> Vec<Vec<Joint>> { idx.iter().map(|&i| p[i].clone()).collect() };
        let wrap = |what: &str, e: MetricError| {
            let frame_id = match &e {
                MetricError::NonFinite { frame, .. } => frames.get(*frame).map(|f| f.frame_id),
                _ => None,
            };
            BenchmarkError::Metric {
                sequence: name.to_owned(),
                frame_id,
                what: what.to_owned(),
                source: e,
            }
        };
        let body = match body {
            Some(pred) => {
                let gt: Vec<Vec<Joint>> = frames.iter().map(|f| f.body.clone()).collect();
                let m = SequenceMetrics::evaluate(&take(pred), &gt, SkeletonKind::Body)
                    .map_err(|e| wrap("body", e))?;
                Some(BodyScores {
                    mpjpe_mm: (self.kind != BenchmarkKind::GlobalEgo).then_some(m.mpjpe * MM),
                    pa_mpjpe_mm: m.pa_mpjpe * MM,
                    ba_mpjpe_mm: m.ba_mpjpe.unwrap_or(f64::NAN) * MM,
                })
            }
            None => None,
        };
        let hands = match hands {
            Some((left, right)) => {
                let side = |pred: &[Vec<Joint>], left_side: bool, what: &str| {
                    let gt: Vec<Vec<Joint>> = frames
                        .iter()
                        .map(|f| {
                            let h = f.hands.as_ref().expect("checked in score");
                            if left_side {
                                h.left.clone()
                            } else {
                                h.right.clone()
                            }
                        })
                        .collect();
                    SequenceMetrics::evaluate(&take(pred), &gt, SkeletonKind::Hand)
                        .map(|m| HandPair {
                            mpjpe_mm: m.mpjpe * MM,
                            pa_mpjpe_mm: m.pa_mpjpe * MM,
                        })
                        .map_err(|e| wrap(what, e))
                };
                let l = side(left, true, "left hand")?;
                let r = side(right, false, "right hand")?;
                Some(HandScores {
                    left: l,
                    right: r,
                    mean: HandPair {
                        mpjpe_mm: (l.mpjpe_mm + r.mpjpe_mm) / 2.0,
                        pa_mpjpe_mm: (l.pa_mpjpe_mm + r.pa_mpjpe_mm) / 2.0,
                    },
                })
            }
            None => None,
        };
        Ok(Row {
            sequence: name.to_owned(),
            frames: idx.len(),
            body,
            hands,
        })
    }
}

/// The unweighted mean of the rows' figures.
fn mean_row(rows: &[Row]) -> Row {
    let k = rows.len().max(1) as f64;
    let avg = |f: &dyn Fn(&Row) -> Option<f64>| -> Option<f64> {
        let v: Option<Vec<f64>> = rows.iter().map(f).collect();
        v.map(|v| v.iter().sum::<f64>() / k)
    };
    let body = avg(&|r| r.body.map(|b| b.pa_mpjpe_mm)).map(|pa| BodyScores {
        mpjpe_mm: avg(&|r| r.body.and_then(|b| b.mpjpe_mm)),
        pa_mpjpe_mm: pa,
        ba_mpjpe_mm: avg(&|r| r.body.map(|b| b.ba_mpjpe_mm)).unwrap_or(f64::NAN),
    });
    let hand = |g: &dyn Fn(&HandScores) -> f64| avg(&|r| r.hands.as_ref().map(g));
    let hands = hand(&|h| h.left.mpjpe_mm).map(|_| {
        let pair = |m: &dyn Fn(&HandScores) -> f64, p: &dyn Fn(&HandScores) -> f64| HandPair {
            mpjpe_mm: hand(m).unwrap_or(f64::NAN),
            pa_mpjpe_mm: hand(p).unwrap_or(f64::NAN),
        };
        HandScores {
            left: pair(&|h| h.left.mpjpe_mm, &|h| h.left.pa_mpjpe_mm),
            right: pair(&|h| h.right.mpjpe_mm, &|h| h.right.pa_mpjpe_mm),
            mean: pair(&|h| h.mean.mpjpe_mm, &|h| h.mean.pa_mpjpe_mm),
        }
    });
    Row {
        sequence: "mean of sequences".to_owned(),
        frames: rows.iter().map(|r| r.frames).sum(),
        body,
        hands,
    }
}

impl Table {
    /// The table as aligned text, the published rows last.
    pub fn to_text(&self) -> String {
        let f = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |v| format!("{v:.2}"));
        let mut out = format!(
            "{} ({} frames, {} labels skipped), mm\n{:<22} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
            self.benchmark,
            self.frames,
            self.skipped,
            "sequence",
            "frames",
            "MPJPE",
            "PA-MPJPE",
            "BA-MPJPE",
            "hand",
            "hand PA",
            ""
        );
        let mut line = |name: &str, frames: String, m, pa, ba, h, hpa| {
            out.push_str(&format!(
                "{:<22} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
                name,
                frames,
                f(m),
                f(pa),
                f(ba),
                f(h),
                f(hpa)
            ));
        };
        for r in self
            .sequences
            .iter()
            .chain([&self.overall, &self.mean_of_sequences])
        {
            line(
                &r.sequence,
                r.frames.to_string(),
                r.body.and_then(|b| b.mpjpe_mm),
                r.body.map(|b| b.pa_mpjpe_mm),
                r.body.map(|b| b.ba_mpjpe_mm),
                r.hands.map(|h| h.mean.mpjpe_mm),
                r.hands.map(|h| h.mean.pa_mpjpe_mm),
            );
        }
        let hands = self.benchmark == BenchmarkKind::SceneEgoHands;
        for p in &self.published {
            let name = format!("paper {}", p.method);
            if hands {
                line(
                    &name,
                    String::new(),
                    None,
                    None,
                    None,
                    p.mpjpe_mm,
                    p.pa_mpjpe_mm,
                );
            } else {
                line(
                    &name,
                    String::new(),
                    p.mpjpe_mm,
                    p.pa_mpjpe_mm,
                    p.ba_mpjpe_mm,
                    None,
                    None,
                );
            }
        }
        out
    }
}
