//! The evaluation sets of EgoWholeMocap as researchers hold them on disk, and the paper's
//! protocols on them (reference-method §6, §7; docs/benchmarks.md).
//!
//! - [`Benchmark::open`] reads one set into [`Frame`]s: the image path, the ground-truth body-15
//!   (camera frame, metres, mo2cap2 order, §3.6), both hands where the set has them (camera
//!   frame, metres, MANO order, §4.4.6), the sequence and the frame id. Frames the original
//!   code leaves out are listed in [`Benchmark::skipped`] with the reason, never dropped silently.
//! - [`Benchmark::score`] evaluates predictions aligned with the frames and returns a [`Table`]
//!   (per sequence, overall, the paper's published numbers beside).
//!
//! | kind | layout under the root | labels |
//! |---|---|---|
//! | `sceneego` | `{jian1,jian2,diogo1,diogo2}/{imgs/img_%06d.jpg, local_pose_gt.pkl, syn.json}` | `MocapStudioDataset` |
//! | `sceneego-hands` | the same folders, `local_pose_gt_with_hand.pkl` | `MocapStudioHandDataset` |
//! | `globalego` | `<seq>/<name>.pkl` and `<REC>/<seq>/imgs/` | `GlobalEgoTestDataset` |
//! | `egowholebody-test` | `renderpeople_mixamo_labels_test_seq.pkl` and the images it names | `RenderpeopleMixamoHandTestDataset` |

mod egowholebody;
mod globalego;
mod labels;
mod natsort;
mod report;
mod sceneego;
mod score;

use std::path::{Path, PathBuf};

use egomocap_skeleton::{Joint, MetricError};
use serde::{Deserialize, Serialize};

pub use egowholebody::{read_training, TrainingSet, TRAINING_LABELS};
pub use natsort::natural_cmp;
pub use report::{paper_table, Report};
pub use sceneego::{ego_id, SyncPoint};
pub use score::{published, BodyScores, HandPair, HandScores, Predictions, Published, Row, Table};

/// One of the evaluation protocols.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BenchmarkKind {
    /// SceneEgo test set, body (paper Table 1): MPJPE and PA-MPJPE.
    #[serde(rename = "sceneego")]
    SceneEgo,
    /// SceneEgo test set, hands (paper Table 2): wrist-aligned MPJPE and PA-MPJPE per hand.
    #[serde(rename = "sceneego-hands")]
    SceneEgoHands,
    /// GlobalEgoMocap test set (paper Table 1): PA-MPJPE and BA-MPJPE.
    #[serde(rename = "globalego")]
    GlobalEgo,
    /// EgoWholeBody's synthetic test set: body MPJPE, PA-, BA-MPJPE, hands where given.
    #[serde(rename = "egowholebody-test")]
    EgoWholeBodyTest,
}

impl BenchmarkKind {
    /// Every kind, in the order the docs list them.
    pub const ALL: [BenchmarkKind; 4] = [
        BenchmarkKind::SceneEgo,
        BenchmarkKind::SceneEgoHands,
        BenchmarkKind::GlobalEgo,
        BenchmarkKind::EgoWholeBodyTest,
    ];

    /// Its name on the command line and in tables.
    pub fn name(self) -> &'static str {
        match self {
            BenchmarkKind::SceneEgo => "sceneego",
            BenchmarkKind::SceneEgoHands => "sceneego-hands",
            BenchmarkKind::GlobalEgo => "globalego",
            BenchmarkKind::EgoWholeBodyTest => "egowholebody-test",
        }
    }
}

impl std::fmt::Display for BenchmarkKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for BenchmarkKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        BenchmarkKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                format!("unknown benchmark {s:?}: sceneego, sceneego-hands, globalego or egowholebody-test")
            })
    }
}

/// Both hands of a frame: 21 joints each, MANO order (wrist, thumb 1–3 and tip, index, middle,
/// ring, pinky), camera frame, metres, absolute (not wrist-relative).
#[derive(Debug, Clone, PartialEq)]
pub struct Hands {
    pub left: Vec<Joint>,
    pub right: Vec<Joint>,
}

/// One evaluated frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The sequence: SceneEgo's folder (`jian1`), GlobalEgo's name (`studio-jian1`),
    /// EgoWholeBody's `<identity folder>_<motion>` (the reference's `seq_name`).
    pub sequence: String,
    /// The label's frame id: SceneEgo's `ext_id` (the studio capture's frame), GlobalEgo's
    /// frame number (`start..end`), EgoWholeBody's image id (1, 6, 11, …).
    pub frame_id: i64,
    /// The image's number: SceneEgo's `ego_id` (`img_%06d.jpg`), GlobalEgo's index into the
    /// natural-sorted listing (= `frame_id`), EgoWholeBody's render frame `(id − 1)/5`.
    pub image_index: i64,
    /// The egocentric image.
    pub image: PathBuf,
    /// Ground-truth body: 15 joints, mo2cap2 order, fisheye camera frame (x right, y down,
    /// z forward), metres.
    pub body: Vec<Joint>,
    /// Ground-truth hands, where the set has them.
    pub hands: Option<Hands>,
}

/// Why the original code leaves a label out.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "reason", rename_all = "kebab-case")]
pub enum SkipReason {
    /// SceneEgo: `ego_pose_gt` is `None` (checked first, before the sync).
    NoPose,
    /// SceneEgo: `ext_id` is before the studio frame `ext` that `syn.json` synchronises.
    BeforeSync { ext: i64 },
    /// SceneEgo: the synchronised image does not exist.
    MissingImage { image: PathBuf },
    /// GlobalEgo: the natural-sorted image listing ends before this frame (the original's `zip`
    /// stops at the shorter of labels and images).
    PastLastImage { images: usize },
}

/// A label the original code does not evaluate.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Skipped {
    pub sequence: String,
    /// The label's position in its file's list.
    pub entry: usize,
    /// The label's frame id (as [`Frame::frame_id`]).
    pub frame_id: i64,
    #[serde(flatten)]
    pub reason: SkipReason,
}

/// Where one sequence's files are. Relative paths are taken from the root given to
/// [`Benchmark::open_layout`]; absolute ones as they are.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SequenceSpec {
    /// The sequence's name in frames and tables (EgoWholeBody: unused, its names come from
    /// the image paths).
    pub name: String,
    /// The label pickle.
    pub labels: PathBuf,
    /// The image folder (EgoWholeBody: the prefix the label paths are relative to).
    pub images: PathBuf,
    /// SceneEgo: the `syn.json` of the sequence.
    pub sync: Option<PathBuf>,
    /// GlobalEgo: the evaluated frames `start..end` (end exclusive).
    pub frames: Option<(i64, i64)>,
}

/// The files of a benchmark: its sequences in evaluation order.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Layout {
    pub sequences: Vec<SequenceSpec>,
}

/// SceneEgo's four test sequences (reference-method §7), in the original's order.
pub const SCENEEGO_SEQUENCES: [&str; 4] = ["jian1", "jian2", "diogo1", "diogo2"];

/// GlobalEgoMocap's test sequences (reference-method §7): name, ground-truth pickle (its
/// folder and file), recording folder of the images, first and one-past-last frame.
pub const GLOBALEGO_SEQUENCES: [(&str, &str, &str, i64, i64); 5] = [
    ("jian3", "jian3/jian3.pkl", "REC08102020", 557, 1857),
    (
        "studio-jian1",
        "studio-jian1/jian1.pkl",
        "REC23102020",
        503,
        3603,
    ),
    (
        "studio-jian2",
        "studio-jian2/jian2.pkl",
        "REC23102020",
        600,
        3400,
    ),
    (
        "studio-lingjie1",
        "studio-lingjie1/lingjie1.pkl",
        "REC23102020",
        551,
        3251,
    ),
    (
        "studio-lingjie2",
        "studio-lingjie2/lingjie2.pkl",
        "REC23102020",
        438,
        2738,
    ),
];

/// EgoWholeBody's test label files, the first that exists is read: the released sequence
/// test set, then the single-frame one (reference-method §7).
pub const EGOWHOLEBODY_LABELS: [&str; 2] = [
    "renderpeople_mixamo_labels_test_seq.pkl",
    "renderpeople_mixamo_labels_test.pkl",
];

impl Layout {
    /// The files as the original code names them, relative to one root (docs/benchmarks.md).
    pub fn standard(kind: BenchmarkKind) -> Layout {
        let sceneego = |pkl: &str| {
            SCENEEGO_SEQUENCES
                .iter()
                .map(|s| SequenceSpec {
                    name: (*s).to_owned(),
                    labels: Path::new(s).join(pkl),
                    images: Path::new(s).join("imgs"),
                    sync: Some(Path::new(s).join("syn.json")),
                    frames: None,
                })
                .collect()
        };
        let sequences = match kind {
            BenchmarkKind::SceneEgo => sceneego(sceneego::BODY_LABELS),
            BenchmarkKind::SceneEgoHands => sceneego(sceneego::HAND_LABELS),
            BenchmarkKind::GlobalEgo => GLOBALEGO_SEQUENCES
                .iter()
                .map(|(name, gt, rec, start, end)| SequenceSpec {
                    name: (*name).to_owned(),
                    labels: PathBuf::from(gt),
                    images: Path::new(rec).join(name).join("imgs"),
                    sync: None,
                    frames: Some((*start, *end)),
                })
                .collect(),
            BenchmarkKind::EgoWholeBodyTest => vec![SequenceSpec {
                name: "test".to_owned(),
                labels: PathBuf::from(EGOWHOLEBODY_LABELS[0]),
                images: PathBuf::from("."),
                sync: None,
                frames: None,
            }],
        };
        Layout { sequences }
    }
}

/// Why a benchmark could not be read or scored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BenchmarkError {
    /// A file or folder could not be read.
    #[error("{}: {message}", path.display())]
    Io { path: PathBuf, message: String },
    /// A malformed pickle; its message names the file and the byte offset.
    #[error("{0}")]
    Pickle(#[from] egomocap_pickle::Error),
    /// A label pickle that reads but does not hold what the set's format says.
    #[error("{}: {at}: {problem}", path.display())]
    Label {
        path: PathBuf,
        /// e.g. "entry 3, field `ego_pose_gt`".
        at: String,
        problem: String,
    },
    /// A `syn.json` without integer `ego` and `ext`.
    #[error("{}: {problem}", path.display())]
    Sync { path: PathBuf, problem: String },
    /// A layout that does not fit the benchmark kind.
    #[error("{0}")]
    Layout(String),
    /// Predictions that do not fit the frames.
    #[error("predictions: {0}")]
    Predictions(String),
    /// A metric that cannot be computed (NaN, ...), with the sequence and the frame's id.
    #[error("sequence {sequence}{}: {what}: {source}", frame_id.map(|f| format!(" frame {f}")).unwrap_or_default())]
    Metric {
        sequence: String,
        frame_id: Option<i64>,
        what: String,
        source: MetricError,
    },
}

pub(crate) fn io_error(path: &Path, e: impl std::fmt::Display) -> BenchmarkError {
    BenchmarkError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// A benchmark's frames as read from disk.
#[derive(Debug, Clone, PartialEq)]
pub struct Benchmark {
    pub kind: BenchmarkKind,
    /// The evaluated frames, sequence by sequence in the layout's order, each sequence in its
    /// label file's order: predictions are aligned with this list.
    pub frames: Vec<Frame>,
    /// The labels left out, in reading order, with their reasons.
    pub skipped: Vec<Skipped>,
    /// Oddities that change nothing but deserve a look (e.g. files in an image folder that
    /// are not images but count in GlobalEgo's sorted listing, as they do in the original).
    pub warnings: Vec<String>,
}

impl Benchmark {
    /// Reads the benchmark from `root` in the standard layout ([`Layout::standard`]).
    pub fn open(kind: BenchmarkKind, root: &Path) -> Result<Benchmark, BenchmarkError> {
        let mut layout = Layout::standard(kind);
        if kind == BenchmarkKind::EgoWholeBodyTest {
            // The released set is the sequence one; the single-frame file is read when only
            // it is there.
            if let Some(found) = EGOWHOLEBODY_LABELS.iter().find(|f| root.join(f).is_file()) {
                layout.sequences[0].labels = PathBuf::from(found);
            }
        }
        Benchmark::open_layout(kind, root, &layout)
    }

    /// Reads the benchmark from the files `layout` names (relative ones under `root`).
    pub fn open_layout(
        kind: BenchmarkKind,
        root: &Path,
        layout: &Layout,
    ) -> Result<Benchmark, BenchmarkError> {
        let mut out = Benchmark {
            kind,
            frames: Vec::new(),
            skipped: Vec::new(),
            warnings: Vec::new(),
        };
        for spec in &layout.sequences {
            let resolve = |p: &Path| root.join(p);
            match kind {
                BenchmarkKind::SceneEgo | BenchmarkKind::SceneEgoHands => {
                    let sync = spec.sync.as_deref().ok_or_else(|| {
                        BenchmarkError::Layout(format!(
                            "{kind} sequence {} has no syn.json in its layout",
                            spec.name
                        ))
                    })?;
                    sceneego::read(
                        kind == BenchmarkKind::SceneEgoHands,
                        &spec.name,
                        &resolve(&spec.labels),
                        &resolve(sync),
                        &resolve(&spec.images),
                        &mut out,
                    )?;
                }
                BenchmarkKind::GlobalEgo => {
                    let (start, end) = spec.frames.ok_or_else(|| {
                        BenchmarkError::Layout(format!(
                            "globalego sequence {} has no frame range in its layout",
                            spec.name
                        ))
                    })?;
                    globalego::read(
                        &spec.name,
                        &resolve(&spec.labels),
                        &resolve(&spec.images),
                        start,
                        end,
                        &mut out,
                    )?;
                }
                BenchmarkKind::EgoWholeBodyTest => {
                    egowholebody::read(&resolve(&spec.labels), &resolve(&spec.images), &mut out)?;
                }
            }
        }
        Ok(out)
    }

    /// The sequences in the order their frames come.
    pub fn sequences(&self) -> Vec<&str> {
        let mut names: Vec<&str> = Vec::new();
        for f in &self.frames {
            if !names.contains(&f.sequence.as_str()) {
                names.push(&f.sequence);
            }
        }
        names
    }
}

#[cfg(test)]
mod tests;
