//! Reading a synthetic dataset for training: random access to frames and windows of
//! consecutive frames, across sequences.

use std::path::{Path, PathBuf};

use crate::dataset::{read_meta, sequence_name, DatasetError, Meta, SequenceLabels};

/// An opened dataset: its meta data and every finished sequence's labels (held in memory; they
/// are small next to the images, ~10 KB per frame uncompressed).
#[derive(Debug, Clone)]
pub struct Dataset {
    pub root: PathBuf,
    pub meta: Meta,
    sequences: Vec<(PathBuf, SequenceLabels)>,
    /// What each sequence's `info.json` says it was made from.
    infos: Vec<SequenceInfo>,
    /// Cumulative frame counts: frame `g` lives in the sequence whose range contains it.
    starts: Vec<usize>,
    /// The opened folders whose `meta.json` plans more sequences than are finished.
    unfinished: Vec<Unfinished>,
}

/// A dataset folder opened before all its sequences were rendered (the generator writes
/// `meta.json` first and each sequence's `labels.npz` last): only the finished ones are read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unfinished {
    pub root: PathBuf,
    /// Sequences with their labels written.
    pub finished: usize,
    /// Sequences `meta.json` asks for.
    pub planned: usize,
}

impl std::fmt::Display for Unfinished {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} of its {} sequences are finished (still being rendered?); only those are read",
            self.root.display(),
            self.finished,
            self.planned
        )
    }
}

/// One frame: where its image is and its labels' row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameRef {
    /// Sequence position in the dataset (0-based, among finished sequences).
    pub sequence: usize,
    /// Frame within the sequence.
    pub frame: usize,
}

/// What a sequence was made from, as its `info.json` records it; empty where the file does not
/// exist (datasets written before it) or does not say.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
struct SequenceInfo {
    /// "motion": a mocap file's name or `procedural:<action>`.
    motion: Option<String>,
    /// "hands": the finger motion of the left and the right hand, `procedural` or a recorded
    /// clip's source.
    hands: Option<[String; 2]>,
}

/// Reads a sequence's `info.json`. A file that is not JSON, whose "motion" is not a string or
/// whose "hands" is not two strings, is an error naming it.
fn read_info(path: &Path) -> Result<SequenceInfo, DatasetError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(SequenceInfo::default()),
        Err(source) => {
            return Err(DatasetError::Io {
                path: path.to_path_buf(),
                source,
            })
        }
    };
    let invalid = |message: String| DatasetError::Invalid {
        path: path.to_path_buf(),
        message,
    };
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| invalid(format!("not JSON: {e}")))?;
    let motion = match v.get("motion") {
        None => None,
        Some(serde_json::Value::String(m)) => Some(m.clone()),
        Some(other) => return Err(invalid(format!("\"motion\" is {other}, not a string"))),
    };
    let hands = match v.get("hands") {
        None => None,
        Some(h) => {
            let pair = h.as_array().and_then(|a| match a.as_slice() {
                [serde_json::Value::String(l), serde_json::Value::String(r)] => {
                    Some([l.clone(), r.clone()])
                }
                _ => None,
            });
            Some(pair.ok_or_else(|| {
                invalid(format!("\"hands\" is {h}, not two strings (left, right)"))
            })?)
        }
    };
    Ok(SequenceInfo { motion, hands })
}

impl Dataset {
    /// Opens `root` (its `meta.json` and every finished sequence).
    pub fn open(root: impl AsRef<Path>) -> Result<Self, DatasetError> {
        let root = root.as_ref().to_path_buf();
        let meta = read_meta(&root)?;
        let mut sequences = Vec::new();
        let mut infos = Vec::new();
        let mut starts = vec![0];
        for i in 0..meta.settings.sequences {
            let dir = root.join(sequence_name(i));
            let labels_path = dir.join("labels.npz");
            if !labels_path.exists() {
                continue;
            }
            let labels = SequenceLabels::read(&labels_path)?;
            starts.push(starts.last().copied().unwrap_or(0) + labels.frames());
            infos.push(read_info(&dir.join("info.json"))?);
            sequences.push((dir, labels));
        }
        if sequences.is_empty() {
            return Err(DatasetError::Invalid {
                path: root,
                message: "no finished sequences".into(),
            });
        }
        let unfinished = (sequences.len() < meta.settings.sequences)
            .then(|| Unfinished {
                root: root.clone(),
                finished: sequences.len(),
                planned: meta.settings.sequences,
            })
            .into_iter()
            .collect();
        Ok(Dataset {
            root,
            meta,
            sequences,
            infos,
            starts,
            unfinished,
        })
    }

    /// Opens several datasets as one, sequences in the order given (e.g. a training set and a
    /// second one rendered with another seed). The frames must have one size and one camera;
    /// `meta` is the first dataset's, except that hand crops count only when every dataset has
    /// them at one size. An error names the folder that does not fit.
    pub fn open_all<P: AsRef<Path>>(roots: &[P]) -> Result<Self, DatasetError> {
        let (first, rest) = roots.split_first().ok_or_else(|| DatasetError::Invalid {
            path: PathBuf::new(),
            message: "no dataset folder given".into(),
        })?;
        let mut all = Dataset::open(first)?;
        for root in rest {
            let other = Dataset::open(root)?;
            if other.meta.settings.size != all.meta.settings.size {
                return Err(DatasetError::Invalid {
                    path: other.root,
                    message: format!(
                        "frames rendered at {:?}, but {} has {:?}",
                        other.meta.settings.size,
                        all.root.display(),
                        all.meta.settings.size
                    ),
                });
            }
            let (theirs, ours) = (other.camera(), all.camera());
            if theirs != ours {
                return Err(DatasetError::Invalid {
                    path: other.root,
                    message: format!(
                        "frames rendered through camera \"{}\", but {} was rendered through \
                         \"{}\": a network learns one lens, so train on one camera's frames",
                        theirs.name(),
                        all.root.display(),
                        ours.name()
                    ),
                });
            }
            let crop = |m: &Meta| m.settings.hand_crops.map(|c| c.size);
            if crop(&other.meta) != crop(&all.meta) {
                all.meta.settings.hand_crops = None;
            }
            let offset = all.len();
            all.starts
                .extend(other.starts[1..].iter().map(|s| s + offset));
            all.sequences.extend(other.sequences);
            all.infos.extend(other.infos);
            all.unfinished.extend(other.unfinished);
        }
        Ok(all)
    }

    /// The camera the frames were rendered through and the labels projected with
    /// (`settings.camera` of `meta.json`, else the built-in 01_12 calibration).
    pub fn camera(&self) -> egomocap_geometry::OcamCalib {
        self.meta.settings.render_camera()
    }

    /// Whether `val` can validate a network trained on these frames: rendered through the same
    /// camera, as a network learns one lens. The error names `val`'s folder and both cameras.
    pub fn check_validates(&self, val: &Dataset) -> Result<(), DatasetError> {
        let (ours, theirs) = (self.camera(), val.camera());
        if ours == theirs {
            return Ok(());
        }
        Err(DatasetError::Invalid {
            path: val.root.clone(),
            message: format!(
                "rendered through camera \"{}\", the training data {} through \"{}\": \
                 validate on frames of the lens the network learns",
                theirs.name(),
                self.root.display(),
                ours.name()
            ),
        })
    }

    /// Total frames.
    pub fn len(&self) -> usize {
        *self.starts.last().unwrap_or(&0)
    }

    /// Whether the dataset has no frames.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The opened folders that are not completely rendered; empty for complete datasets.
    /// Training on one is allowed but does not repeat once the folder is finished.
    pub fn unfinished(&self) -> &[Unfinished] {
        &self.unfinished
    }

    /// Number of finished sequences.
    pub fn sequences(&self) -> usize {
        self.sequences.len()
    }

    /// Frames of sequence `s`.
    pub fn sequence_len(&self, s: usize) -> usize {
        self.sequences[s].1.frames()
    }

    /// The `g`-th frame of the whole dataset (sequences in order); `None` past the end.
    pub fn frame(&self, g: usize) -> Option<FrameRef> {
        if g >= self.len() {
            return None;
        }
        let s = self.starts.partition_point(|&start| start <= g) - 1;
        Some(FrameRef {
            sequence: s,
            frame: g - self.starts[s],
        })
    }

    /// The image file of a frame.
    pub fn image_path(&self, f: FrameRef) -> PathBuf {
        self.sequences[f.sequence]
            .0
            .join("images")
            .join(format!("{:06}.jpg", f.frame))
    }

    /// The crop of a frame's left (`side` 0) or right (1) hand, when the dataset renders crops.
    pub fn hand_crop_path(&self, f: FrameRef, side: usize) -> PathBuf {
        self.sequences[f.sequence]
            .0
            .join("hands")
            .join(if side == 0 { "left" } else { "right" })
            .join(format!("{:06}.jpg", f.frame))
    }

    /// The motion source of sequence `s` as its `info.json` names it: a mocap file's name
    /// (`131_02.bvh`) or `procedural:<action>`; `None` when the sequence has no `info.json`.
    pub fn motion(&self, s: usize) -> Option<&str> {
        self.infos[s].motion.as_deref()
    }

    /// The finger motion of sequence `s`'s left (`side` 0) or right (1) hand as its
    /// `info.json` names it: `procedural` or a recorded clip's source
    /// (`../shared/data/hands/leap/gun.csv (Leap Motion)`); `None` when it does not say.
    pub fn hand_source(&self, s: usize, side: usize) -> Option<&str> {
        self.infos[s].hands.as_ref().map(|h| h[side].as_str())
    }

    /// The labels of a frame's sequence (index rows with `f.frame`).
    pub fn labels(&self, sequence: usize) -> &SequenceLabels {
        &self.sequences[sequence].1
    }

    /// Every window of `len` consecutive frames with the given `stride`, never crossing a
    /// sequence boundary: the first frame of each.
    pub fn windows(&self, len: usize, stride: usize) -> Vec<FrameRef> {
        let stride = stride.max(1);
        (0..self.sequences.len())
            .flat_map(|s| {
                let n = self.sequence_len(s);
                (0..n.saturating_sub(len.max(1)) + usize::from(n >= len.max(1)))
                    .step_by(stride)
                    .map(move |frame| FrameRef { sequence: s, frame })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{
        generate_sequence, ray_table, write_or_check_meta, write_sequence, MotionSource,
        RenderSize, SynthSettings,
    };
    use crate::test_data::deepmimic;

    #[test]
    fn a_sequence_motion_and_hands_are_read_from_its_info_and_a_bad_info_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("info.json");
        assert_eq!(read_info(&p).unwrap(), SequenceInfo::default());
        std::fs::write(
            &p,
            r#"{"motion": "procedural:wave", "sequence": 3, "hands": ["procedural", "gun.csv"]}"#,
        )
        .unwrap();
        let info = read_info(&p).unwrap();
        assert_eq!(info.motion.as_deref(), Some("procedural:wave"));
        assert_eq!(
            info.hands,
            Some(["procedural".to_string(), "gun.csv".to_string()])
        );
        std::fs::write(&p, r#"{"sequence": 3}"#).unwrap();
        assert_eq!(read_info(&p).unwrap(), SequenceInfo::default());
        for bad in [
            r#"{"motion": 7}"#,
            "{not json",
            r#"{"hands": ["procedural"]}"#,
            r#"{"hands": ["procedural", 2]}"#,
        ] {
            std::fs::write(&p, bad).unwrap();
            let err = read_info(&p).unwrap_err().to_string();
            assert!(err.contains("info.json"), "{bad}: {err}");
        }
    }

    #[test]
    fn frames_and_windows_index_across_sequences() {
        let s = SynthSettings {
            motions: vec!["jog".into()],
            procedural: 0.0,
            ..SynthSettings::procedural_only(3, 5, 1, 1, false)
        };
        let src = vec![MotionSource {
            name: "jog".into(),
            track: deepmimic("jog"),
        }];
        let dir = tempfile::tempdir().unwrap();
        write_or_check_meta(dir.path(), &s).unwrap();
        let rays = ray_table(&s).unwrap();
        // Sequence 1 is missing (an interrupted run): the reader skips it.
        for i in [0, 2] {
            let (imgs, labels, info) = generate_sequence(&s, &src, &[], &rays, i);
            write_sequence(dir.path(), i, &imgs, &labels, &info).unwrap();
        }
        let ds = Dataset::open(dir.path()).unwrap();
        assert_eq!(ds.sequences(), 2);
        // meta.json plans 3: the folder is reported as unfinished, naming it.
        assert_eq!(
            ds.unfinished(),
            &[Unfinished {
                root: dir.path().to_path_buf(),
                finished: 2,
                planned: 3
            }]
        );
        assert!(ds.unfinished()[0]
            .to_string()
            .contains(&format!("{}: 2 of its 3", dir.path().display())));
        // No hand takes given: both hands of every sequence move procedurally.
        assert_eq!(ds.hand_source(1, 0), Some("procedural"));
        assert_eq!(ds.hand_source(1, 1), Some("procedural"));
        assert_eq!(ds.len(), 10);
        assert_eq!(
            ds.frame(0),
            Some(FrameRef {
                sequence: 0,
                frame: 0
            })
        );
        assert_eq!(
            ds.frame(7),
            Some(FrameRef {
                sequence: 1,
                frame: 2
            })
        );
        assert_eq!(ds.frame(10), None);
        assert!(ds.image_path(ds.frame(9).unwrap()).exists());
        assert_eq!(ds.windows(3, 1).len(), 2 * 3);
        assert_eq!(ds.windows(5, 2).len(), 2);
        assert!(ds.windows(6, 1).is_empty());
        assert!(Dataset::open(dir.path().join("nothing")).is_err());
        // Each sequence's motion source comes from its info.json.
        assert_eq!(ds.motion(0), Some("jog"));
        assert_eq!(ds.motion(1), Some("jog"));

        // Two datasets as one: the second's sequences follow the first's.
        let both = Dataset::open_all(&[dir.path(), dir.path()]).unwrap();
        assert_eq!(both.sequences(), 4);
        assert_eq!(both.len(), 20);
        assert_eq!(
            both.frame(13),
            Some(FrameRef {
                sequence: 2,
                frame: 3
            })
        );
        assert_eq!(
            both.image_path(both.frame(13).unwrap()),
            ds.image_path(ds.frame(3).unwrap())
        );
        assert_eq!(both.windows(3, 1).len(), 4 * 3);
        // Another frame size is refused, naming the folder.
        let full = tempfile::tempdir().unwrap();
        let s_full = SynthSettings {
            size: RenderSize::Full,
            sequences: 1,
            frames: 1,
            ..s.clone()
        };
        write_or_check_meta(full.path(), &s_full).unwrap();
        let rays = ray_table(&s_full).unwrap();
        let (imgs, labels, info) = generate_sequence(&s_full, &src, &[], &rays, 0);
        write_sequence(full.path(), 0, &imgs, &labels, &info).unwrap();
        // A complete folder is not unfinished; the gapped one opened twice is listed twice.
        assert!(Dataset::open(full.path()).unwrap().unfinished().is_empty());
        assert_eq!(both.unfinished().len(), 2);
        let err = Dataset::open_all(&[dir.path(), full.path()])
            .unwrap_err()
            .to_string();
        assert!(err.contains(&full.path().display().to_string()), "{err}");
        assert!(Dataset::open_all::<&Path>(&[]).is_err());

        // Hand crops count only when every folder has them at one size.
        let crops = tempfile::tempdir().unwrap();
        let s_crops = SynthSettings {
            sequences: 1,
            frames: 1,
            hand_crops: Some(crate::hand_crops::HandCropSettings {
                size: 32,
                jitter: 0.0,
            }),
            ..s.clone()
        };
        write_or_check_meta(crops.path(), &s_crops).unwrap();
        let (imgs, labels, info) =
            generate_sequence(&s_crops, &src, &[], &ray_table(&s_crops).unwrap(), 0);
        write_sequence(crops.path(), 0, &imgs, &labels, &info).unwrap();
        let with = |dirs: &[&Path]| Dataset::open_all(dirs).unwrap().meta.settings.hand_crops;
        assert_eq!(
            with(&[crops.path(), crops.path()]).map(|c| c.size),
            Some(32)
        );
        assert_eq!(with(&[crops.path(), dir.path()]), None);
        assert_eq!(with(&[dir.path(), crops.path()]), None);
    }

    #[test]
    fn a_dataset_keeps_its_camera_and_refuses_to_mix_with_another() {
        let s = SynthSettings::procedural_only(1, 1, 3, 1, false);
        let builtin = egomocap_geometry::OcamCalib::builtin_01_12();
        let lens = builtin
            .with_principal_point(
                builtin.principal_point() + egomocap_geometry::Pixel::new(8.0, 4.0),
            )
            .unwrap()
            .with_stretch([1.001, 0.0005, -0.0003])
            .unwrap();
        let other = SynthSettings {
            camera: Some(lens.clone()),
            ..s.clone()
        };
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        for (dir, settings) in [(a.path(), &s), (b.path(), &other)] {
            write_or_check_meta(dir, settings).unwrap();
            let (imgs, labels, info) =
                generate_sequence(settings, &[], &[], &ray_table(settings).unwrap(), 0);
            write_sequence(dir, 0, &imgs, &labels, &info).unwrap();
        }
        let meta = std::fs::read_to_string(a.path().join("meta.json")).unwrap();
        assert!(!meta.contains("\"camera\""), "{meta}");
        assert!(meta.contains("(built in)"));
        let ours = Dataset::open(b.path()).unwrap();
        assert_eq!(ours.camera(), lens);
        assert_eq!(Dataset::open(a.path()).unwrap().camera(), builtin);
        let text = std::fs::read_to_string(b.path().join("meta.json")).unwrap();
        assert!(text.contains("(in settings.camera)"), "{text}");
        // Resuming with the same camera is fine, with another one refused.
        write_or_check_meta(b.path(), &other).unwrap();
        assert!(write_or_check_meta(b.path(), &s).is_err());
        let e = Dataset::open_all(&[a.path(), b.path()])
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains(&b.path().display().to_string()) && e.contains("camera"),
            "{e}"
        );
        assert_eq!(
            Dataset::open_all(&[b.path(), b.path()]).unwrap().camera(),
            lens
        );
    }
}
