//! The motion corpus: every recorded motion a user has, read once, as one versioned, compact
//! set that the renderer and the motion prior read (format version 1, docs/motion-corpus.md):
//!
//! ```text
//! CORPUS/manifest.json   format, version, frame rate, split seed; per clip its source file,
//!                        format, naming family, subject, licence, kind of motion, original
//!                        rate, scale check and split; near-duplicates and rejected files with
//!                        their reasons
//! CORPUS/tracks.npz      float32 per frame, all clips one after another (clip_start gives
//!                        where each begins): body (F, 15, 3) mo2cap2, head (F, 3),
//!                        head_rotation (F, 4) quaternion (w, x, y, z), head_forward, head_up
//!                        (F, 3), palm_normal, hand_axis (F, 2, 3) (left, right)
//! ```
//!
//! Positions are metres in each clip's own world frame, Y up, the clip's lowest ankle at
//! y = 0; every clip at [`CORPUS_FPS`]. The split is by subject: no person is in two splits.

mod build;
mod dedup;
mod kinds;
mod stats;

use std::path::{Path, PathBuf};

use egomocap_skeleton::mocap::body15::{BodyTrack, ScaleCheck};
use egomocap_skeleton::Joint;
use nalgebra::{Rotation3, UnitQuaternion};
use ndarray::{Array1, Array2, Array3};
use serde::{Deserialize, Serialize};

pub use build::{build, is_motion_file, BuildOptions};
pub use dedup::{clip_distance_deg, DUPLICATE_CORRELATION, DUPLICATE_DEG};
pub use kinds::{kind_of, KINDS};
pub use stats::{pose_embedding, ShoulderLine, Stats, Tally};

/// The corpus format's name in its manifest.
pub const FORMAT: &str = "egomocap-motion-corpus";
/// The corpus format version this code writes and reads.
pub const VERSION: u32 = 1;
/// Frames per second of every clip in a corpus.
pub const CORPUS_FPS: f64 = 30.0;

/// Which part of the corpus a clip belongs to (by subject).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Train,
    Validation,
    Test,
}

impl Split {
    /// All splits, in order.
    pub const ALL: [Split; 3] = [Split::Train, Split::Validation, Split::Test];

    /// Its name in the manifest and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Validation => "validation",
            Split::Test => "test",
        }
    }
}

impl std::str::FromStr for Split {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "train" => Ok(Split::Train),
            "validation" | "val" => Ok(Split::Validation),
            "test" => Ok(Split::Test),
            _ => Err(format!("unknown split {s:?}: train, validation or test")),
        }
    }
}

/// One clip of the corpus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clip {
    /// Unique name: the source path relative to its `--from` folder.
    pub id: String,
    /// The source file.
    pub source: PathBuf,
    /// `bvh`, `fbx`, `amc` or `deepmimic`.
    pub format: String,
    /// The naming family the skeleton was recognised as.
    pub family: String,
    /// The person (e.g. `CMU-07`, `ReActIdle-002`): the unit of the split.
    pub subject: String,
    /// Where the subject came from: `manifest` (a `*MANIFEST*.csv` beside the files),
    /// `cmu-file-name` (`NN_MM`), `folder`.
    pub subject_from: String,
    /// Licence, from the manifest or the licence files of its folder.
    pub licence: String,
    /// What the motion is (one of [`KINDS`]), from its description or file name.
    pub kind: String,
    /// The manifest's description, or the file stem.
    pub description: String,
    /// The file's own frame rate.
    pub original_fps: f64,
    /// Frames in the corpus (at [`CORPUS_FPS`]).
    pub frames: usize,
    /// How the length unit was judged.
    pub scale: ScaleCheck,
    pub split: Split,
    /// First frame in `tracks.npz`.
    pub start: usize,
    /// Leading rest-pose frames left out (a converter's T-pose before the motion), at the
    /// file's rate.
    #[serde(default)]
    pub trimmed_rest_frames: usize,
}

impl Clip {
    /// Duration in seconds.
    pub fn seconds(&self) -> f64 {
        self.frames as f64 / CORPUS_FPS
    }
}

/// A clip left out as a copy of another.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Duplicate {
    /// The source left out (relative id).
    pub id: String,
    /// The clip kept in its place.
    pub of: String,
    /// Mean angle between their bone directions, aligned in time, degrees.
    pub distance_deg: f64,
    /// Correlation of their frame-to-frame bone-direction changes at that alignment.
    #[serde(default)]
    pub change_correlation: f64,
}

/// A file that could not be used, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rejected {
    pub path: PathBuf,
    pub reason: String,
}

/// `manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub fps: f64,
    /// Seed of the subject split.
    pub split_seed: u64,
    /// Target shares of the minutes in validation and test.
    pub validation_share: f64,
    pub test_share: f64,
    /// The folders it was built from.
    pub sources: Vec<PathBuf>,
    pub clips: Vec<Clip>,
    pub duplicates: Vec<Duplicate>,
    pub rejected: Vec<Rejected>,
}

/// Why a corpus could not be built, read or written.
#[derive(Debug, thiserror::Error)]
pub enum CorpusError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

impl CorpusError {
    fn invalid(path: &Path, message: impl Into<String>) -> Self {
        CorpusError::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}

/// A corpus in memory: its manifest and every clip's track.
#[derive(Debug, Clone)]
pub struct Corpus {
    pub manifest: Manifest,
    /// Per clip of the manifest, in order.
    pub tracks: Vec<BodyTrack>,
}

fn to_f32(v: &Joint) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn from_f32(a: &[f32]) -> Joint {
    Joint::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

impl Corpus {
    /// The clips (with their tracks) of one split.
    pub fn split(&self, split: Split) -> impl Iterator<Item = (&Clip, &BodyTrack)> {
        self.manifest
            .clips
            .iter()
            .zip(&self.tracks)
            .filter(move |(c, _)| c.split == split)
    }

    /// Writes `DIR/manifest.json` and `DIR/tracks.npz`, each atomically (the tracks first,
    /// so a manifest always describes complete tracks).
    pub fn write(&self, dir: &Path) -> Result<(), CorpusError> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| CorpusError::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let n: usize = self.tracks.iter().map(|t| t.body.len()).sum();
        let mut body = Array3::<f32>::zeros((n, 15, 3));
        let mut head = Array2::<f32>::zeros((n, 3));
        let mut rot = Array2::<f32>::zeros((n, 4));
        let mut fwd = Array2::<f32>::zeros((n, 3));
        let mut up = Array2::<f32>::zeros((n, 3));
        let mut palm = Array3::<f32>::zeros((n, 2, 3));
        let mut axis = Array3::<f32>::zeros((n, 2, 3));
        let mut starts = Vec::with_capacity(self.tracks.len() + 1);
        let mut k = 0;
        for t in &self.tracks {
            starts.push(k as i64);
            for f in 0..t.body.len() {
                for j in 0..15 {
                    for (c, v) in to_f32(&t.body[f][j]).into_iter().enumerate() {
                        body[[k, j, c]] = v;
                    }
                }
                let q = UnitQuaternion::from_rotation_matrix(&t.head_orientation[f]);
                for (c, v) in [q.w, q.i, q.j, q.k].into_iter().enumerate() {
                    rot[[k, c]] = v as f32;
                }
                for (c, v) in to_f32(&t.head[f]).into_iter().enumerate() {
                    head[[k, c]] = v;
                }
                for (c, v) in to_f32(&t.head_forward[f]).into_iter().enumerate() {
                    fwd[[k, c]] = v;
                }
                for (c, v) in to_f32(&t.head_up[f]).into_iter().enumerate() {
                    up[[k, c]] = v;
                }
                for h in 0..2 {
                    for (c, v) in to_f32(&t.palm_normal[f][h]).into_iter().enumerate() {
                        palm[[k, h, c]] = v;
                    }
                    for (c, v) in to_f32(&t.hand_axis[f][h]).into_iter().enumerate() {
                        axis[[k, h, c]] = v;
                    }
                }
                k += 1;
            }
        }
        starts.push(k as i64);
        let tracks = dir.join("tracks.npz");
        crate::atomic::write_atomic(&tracks, |tmp| {
            let file = std::fs::File::create(tmp)?;
            let mut npz = ndarray_npy::NpzWriter::new_compressed(file);
            let e = |e: ndarray_npy::WriteNpzError| std::io::Error::other(e.to_string());
            npz.add_array("body", &body).map_err(e)?;
            npz.add_array("head", &head).map_err(e)?;
            npz.add_array("head_rotation", &rot).map_err(e)?;
            npz.add_array("head_forward", &fwd).map_err(e)?;
            npz.add_array("head_up", &up).map_err(e)?;
            npz.add_array("palm_normal", &palm).map_err(e)?;
            npz.add_array("hand_axis", &axis).map_err(e)?;
            npz.add_array("clip_start", &Array1::from(starts.clone()))
                .map_err(e)?;
            npz.finish().map_err(e)?;
            Ok(())
        })
        .map_err(io(&tracks))?;
        let manifest = dir.join("manifest.json");
        let text = serde_json::to_string_pretty(&self.manifest)
            .map_err(|e| CorpusError::invalid(&manifest, e.to_string()))?;
        crate::atomic::write_atomic(&manifest, |tmp| std::fs::write(tmp, text + "\n"))
            .map_err(io(&manifest))
    }

    /// Reads a corpus folder, checking its format, version and that the tracks and the
    /// manifest agree frame for frame.
    pub fn read(dir: &Path) -> Result<Self, CorpusError> {
        let mpath = dir.join("manifest.json");
        let text = std::fs::read_to_string(&mpath).map_err(|source| CorpusError::Io {
            path: mpath.clone(),
            source,
        })?;
        let manifest: Manifest = serde_json::from_str(&text)
            .map_err(|e| CorpusError::invalid(&mpath, format!("not a corpus manifest: {e}")))?;
        if manifest.format != FORMAT || manifest.version != VERSION {
            return Err(CorpusError::invalid(
                &mpath,
                format!(
                    "format {} version {}: this egomocap reads {FORMAT} version {VERSION}",
                    manifest.format, manifest.version
                ),
            ));
        }
        let tpath = dir.join("tracks.npz");
        let npz = egomocap_npy::Npz::open(&tpath)
            .map_err(|e| CorpusError::invalid(&tpath, e.to_string()))?;
        // Floats as NumPy saved them (float32, float64 or float16), held as float32.
        let arr3 = |name: &str| -> Result<Array3<f32>, CorpusError> {
            npz.array_f32(name, egomocap_npy::Finite::Allowed)
                .map_err(|e| CorpusError::invalid(&tpath, format!("{name}: {e}")))
        };
        let arr2 = |name: &str| -> Result<Array2<f32>, CorpusError> {
            npz.array_f32(name, egomocap_npy::Finite::Allowed)
                .map_err(|e| CorpusError::invalid(&tpath, format!("{name}: {e}")))
        };
        let body = arr3("body")?;
        let (head, rot, fwd, up) = (
            arr2("head")?,
            arr2("head_rotation")?,
            arr2("head_forward")?,
            arr2("head_up")?,
        );
        let (palm, axis) = (arr3("palm_normal")?, arr3("hand_axis")?);
        let starts: Array1<i64> = npz
            .array("clip_start")
            .map_err(|e| CorpusError::invalid(&tpath, format!("clip_start: {e}")))?;
        let n = body.shape()[0];
        let shapes_ok = body.shape() == [n, 15, 3]
            && head.shape() == [n, 3]
            && rot.shape() == [n, 4]
            && fwd.shape() == [n, 3]
            && up.shape() == [n, 3]
            && palm.shape() == [n, 2, 3]
            && axis.shape() == [n, 2, 3]
            && starts.len() == manifest.clips.len() + 1;
        if !shapes_ok {
            return Err(CorpusError::invalid(
                &tpath,
                format!(
                    "array shapes do not match {n} frames and the manifest's {} clips",
                    manifest.clips.len()
                ),
            ));
        }
        let mut tracks = Vec::with_capacity(manifest.clips.len());
        for (i, clip) in manifest.clips.iter().enumerate() {
            let (a, b) = (starts[i], starts[i + 1]);
            if a < 0
                || b < a
                || b as usize > n
                || a as usize != clip.start
                || (b - a) as usize != clip.frames
            {
                return Err(CorpusError::invalid(
                    &tpath,
                    format!(
                        "clip {} ({}): frames {a}..{b} do not match the manifest",
                        i, clip.id
                    ),
                ));
            }
            let range = a as usize..b as usize;
            let v3 = |a: &Array2<f32>, f: usize| from_f32(a.row(f).as_slice().expect("standard"));
            let mut t = BodyTrack {
                profile: "corpus",
                source: clip.id.clone(),
                fps: manifest.fps,
                body: Vec::with_capacity(clip.frames),
                head: Vec::new(),
                head_orientation: Vec::new(),
                head_forward: Vec::new(),
                head_up: Vec::new(),
                palm_normal: Vec::new(),
                hand_axis: Vec::new(),
            };
            for f in range {
                t.body.push(std::array::from_fn(|j| {
                    Joint::new(
                        body[[f, j, 0]] as f64,
                        body[[f, j, 1]] as f64,
                        body[[f, j, 2]] as f64,
                    )
                }));
                t.head.push(v3(&head, f));
                let q = nalgebra::Quaternion::new(
                    rot[[f, 0]] as f64,
                    rot[[f, 1]] as f64,
                    rot[[f, 2]] as f64,
                    rot[[f, 3]] as f64,
                );
                let r: Rotation3<f64> = UnitQuaternion::from_quaternion(q).to_rotation_matrix();
                t.head_orientation.push(r);
                t.head_forward.push(v3(&fwd, f));
                t.head_up.push(v3(&up, f));
                let pair = |a: &Array3<f32>| {
                    [0, 1].map(|h| {
                        Joint::new(
                            a[[f, h, 0]] as f64,
                            a[[f, h, 1]] as f64,
                            a[[f, h, 2]] as f64,
                        )
                    })
                };
                t.palm_normal.push(pair(&palm));
                t.hand_axis.push(pair(&axis));
            }
            if t.body
                .iter()
                .flatten()
                .any(|j| !j.iter().all(|v| v.is_finite()))
            {
                return Err(CorpusError::invalid(
                    &tpath,
                    format!("clip {}: a position is not finite", clip.id),
                ));
            }
            tracks.push(t);
        }
        Ok(Corpus { manifest, tracks })
    }
}
