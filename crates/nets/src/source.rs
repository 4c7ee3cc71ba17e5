//! Where the body network's training frames come from: egomocap's own synthetic datasets, or
//! EgoWholeBody as its authors released it (reference-method §7), or several of them as one.
//!
//! `train body --data DIR` reads an egomocap dataset, `--data egowholebody:ROOT` the
//! EgoWholeBody training labels under ROOT ([`DataSource`]).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use egomocap_data::benchmark::{read_training, SkipReason, Skipped};
use egomocap_geometry::{FisheyeCamera, OcamCalib};
use egomocap_skeleton::Joint;
use egomocap_synth::reader::Dataset;

use crate::config::JOINTS;

/// Why an input could not be made.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error("{path}: {message}")]
    Image { path: PathBuf, message: String },
    #[error("{0}")]
    Dataset(String),
}

/// The labelled pixels `(15 × 2)` of frame `g`.
pub fn frame_uv(ds: &Dataset, g: usize) -> Result<[f32; 30], DataError> {
    let r = ds
        .frame(g)
        .ok_or_else(|| DataError::Dataset(format!("frame {g} is not in the dataset")))?;
    let labels = ds.labels(r.sequence);
    Ok(std::array::from_fn(|q| {
        labels.body_uv[[r.frame, q / 2, q % 2]]
    }))
}

/// Frame `g` of a dataset: its image and its 15 labelled body joints (camera frame, metres).
pub fn frame_joints(ds: &Dataset, g: usize) -> Result<(PathBuf, Vec<Joint>), DataError> {
    let (image, j) = frame_sample(ds, g)?;
    let joints = (0..JOINTS)
        .map(|k| Joint::new(j[3 * k].into(), j[3 * k + 1].into(), j[3 * k + 2].into()))
        .collect();
    Ok((image, joints))
}

/// Frame `g` of a dataset: its image and its 15 body joints.
pub fn frame_sample(ds: &Dataset, g: usize) -> Result<(PathBuf, [f32; 45]), DataError> {
    let r = ds
        .frame(g)
        .ok_or_else(|| DataError::Dataset(format!("frame {g} is not in the dataset")))?;
    let labels = ds.labels(r.sequence);
    let mut j = [0.0f32; 45];
    for k in 0..JOINTS {
        for c in 0..3 {
            j[3 * k + c] = labels.body[[r.frame, k, c]];
        }
    }
    Ok((ds.image_path(r), j))
}

/// Labelled training frames, numbered `0..len()`.
pub trait TrainingSource: Send + Sync {
    /// Frames.
    fn len(&self) -> usize;
    /// Whether there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Frame `g`: its image and its 15 body joints, mo2cap2 order, flat `(15 × 3)`, camera
    /// frame (x right, y down, z forward), metres.
    fn sample(&self, g: usize) -> Result<(PathBuf, [f32; 45]), DataError>;
    /// Frame `g`'s joints in the full-resolution (1280×1024) image, flat `(15 × 2)`, pixels.
    fn uv(&self, g: usize) -> Result<[f32; 30], DataError>;
    /// The camera every frame was taken through.
    fn camera(&self) -> OcamCalib;
    /// The source in messages: its folder.
    fn describe(&self) -> String;
    /// What deserves a warning before training: unfinished sequences, frames left out.
    fn warnings(&self) -> Vec<String>;
}

impl TrainingSource for Dataset {
    fn len(&self) -> usize {
        Dataset::len(self)
    }
    fn sample(&self, g: usize) -> Result<(PathBuf, [f32; 45]), DataError> {
        frame_sample(self, g)
    }
    fn uv(&self, g: usize) -> Result<[f32; 30], DataError> {
        frame_uv(self, g)
    }
    fn camera(&self) -> OcamCalib {
        Dataset::camera(self)
    }
    fn describe(&self) -> String {
        self.root.display().to_string()
    }
    fn warnings(&self) -> Vec<String> {
        self.unfinished().iter().map(|u| u.to_string()).collect()
    }
}

/// EgoWholeBody's training set: the labels `egomocap_data::benchmark::read_training` reads,
/// the entries without an image left out (and listed in [`TrainingSource::warnings`]).
#[derive(Debug, Clone)]
pub struct EgoWholeBody {
    root: PathBuf,
    labels: PathBuf,
    /// Image, joints, pixels.
    frames: Vec<(PathBuf, [f32; 45], [f32; 30])>,
    skipped: Vec<Skipped>,
    camera: OcamCalib,
}

impl EgoWholeBody {
    /// Reads the labels under `root` (the folder their image paths start from, or a label
    /// file). The renders were made through `camera` (EgoWholeMocap's: the built-in 01_12
    /// calibration); each joint's pixel is its projection through it.
    pub fn open(root: &Path, camera: OcamCalib) -> Result<EgoWholeBody, DataError> {
        let set = read_training(root).map_err(|e| DataError::Dataset(e.to_string()))?;
        let mut frames = Vec::with_capacity(set.frames.len());
        for (i, f) in set.frames.iter().enumerate() {
            let mut joints = [0f32; 45];
            let mut uv = [0f32; 30];
            for (k, q) in f.body.iter().enumerate().take(JOINTS) {
                for c in 0..3 {
                    joints[3 * k + c] = q[c] as f32;
                }
                let p = camera.project(*q).map_err(|e| {
                    DataError::Dataset(format!(
                        "{}: frame {i} ({}): joint {k} has no pixel: {e}",
                        set.labels.display(),
                        f.image.display()
                    ))
                })?;
                uv[2 * k] = p.x as f32;
                uv[2 * k + 1] = p.y as f32;
            }
            frames.push((f.image.clone(), joints, uv));
        }
        Ok(EgoWholeBody {
            root: root.to_path_buf(),
            labels: set.labels,
            frames,
            skipped: set.skipped,
            camera,
        })
    }

    /// The entries left out (their image is not there), in the label file's order.
    pub fn skipped(&self) -> &[Skipped] {
        &self.skipped
    }

    fn frame(&self, g: usize) -> Result<&(PathBuf, [f32; 45], [f32; 30]), DataError> {
        self.frames.get(g).ok_or_else(|| {
            DataError::Dataset(format!(
                "frame {g} is not in {} ({} frames)",
                self.labels.display(),
                self.frames.len()
            ))
        })
    }
}

impl TrainingSource for EgoWholeBody {
    fn len(&self) -> usize {
        self.frames.len()
    }
    fn sample(&self, g: usize) -> Result<(PathBuf, [f32; 45]), DataError> {
        self.frame(g).map(|(p, j, _)| (p.clone(), *j))
    }
    fn uv(&self, g: usize) -> Result<[f32; 30], DataError> {
        self.frame(g).map(|(_, _, uv)| *uv)
    }
    fn camera(&self) -> OcamCalib {
        self.camera.clone()
    }
    fn describe(&self) -> String {
        format!("egowholebody:{}", self.root.display())
    }
    fn warnings(&self) -> Vec<String> {
        if self.skipped.is_empty() {
            return Vec::new();
        }
        let mut out = vec![format!(
            "{}: {} of {} entries left out, their image missing:",
            self.labels.display(),
            self.skipped.len(),
            self.skipped.len() + self.frames.len()
        )];
        for s in &self.skipped {
            if let SkipReason::MissingImage { image } = &s.reason {
                out.push(format!(
                    "  entry {} ({} frame {}): no {}",
                    s.entry,
                    s.sequence,
                    s.frame_id,
                    image.display()
                ));
            }
        }
        out
    }
}

/// Several sources as one, their frames one after another.
pub struct Union {
    parts: Vec<Arc<dyn TrainingSource>>,
    /// Frames before each part.
    starts: Vec<usize>,
}

impl Union {
    /// `parts` as one source; they must share one camera (the network learns one lens).
    pub fn new(parts: Vec<Arc<dyn TrainingSource>>) -> Result<Union, DataError> {
        if let Some(first) = parts.first() {
            let camera = first.camera();
            if let Some(other) = parts.iter().find(|p| p.camera() != camera) {
                return Err(DataError::Dataset(format!(
                    "{} is of camera \"{}\", {} of \"{}\": train on frames of one lens",
                    other.describe(),
                    other.camera().name(),
                    first.describe(),
                    camera.name()
                )));
            }
        }
        let mut starts = Vec::with_capacity(parts.len());
        let mut n = 0;
        for p in &parts {
            starts.push(n);
            n += p.len();
        }
        Ok(Union { parts, starts })
    }

    fn locate(&self, g: usize) -> Result<(&dyn TrainingSource, usize), DataError> {
        let i = self.starts.partition_point(|&s| s <= g).saturating_sub(1);
        match self.parts.get(i) {
            Some(p) if g - self.starts[i] < p.len() => Ok((p.as_ref(), g - self.starts[i])),
            _ => Err(DataError::Dataset(format!(
                "frame {g} is not in the training data ({} frames)",
                self.len()
            ))),
        }
    }
}

impl TrainingSource for Union {
    fn len(&self) -> usize {
        self.parts.iter().map(|p| p.len()).sum()
    }
    fn sample(&self, g: usize) -> Result<(PathBuf, [f32; 45]), DataError> {
        let (p, i) = self.locate(g)?;
        p.sample(i)
    }
    fn uv(&self, g: usize) -> Result<[f32; 30], DataError> {
        let (p, i) = self.locate(g)?;
        p.uv(i)
    }
    fn camera(&self) -> OcamCalib {
        self.parts
            .first()
            .map_or_else(OcamCalib::builtin_01_12, |p| p.camera())
    }
    fn describe(&self) -> String {
        let names: Vec<String> = self.parts.iter().map(|p| p.describe()).collect();
        names.join(" + ")
    }
    fn warnings(&self) -> Vec<String> {
        self.parts.iter().flat_map(|p| p.warnings()).collect()
    }
}

/// A `--data` argument: an egomocap dataset folder, or `egowholebody:ROOT`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum DataSource {
    /// A synthetic dataset (`egomocap synth`).
    Egomocap(PathBuf),
    /// EgoWholeBody's training labels under this folder (or this label file).
    EgoWholeBody(PathBuf),
}

impl std::str::FromStr for DataSource {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.strip_prefix("egowholebody:") {
            Some("") => Err("egowholebody: needs the set's folder, egowholebody:ROOT".into()),
            Some(root) => Ok(DataSource::EgoWholeBody(PathBuf::from(root))),
            None => Ok(DataSource::Egomocap(PathBuf::from(s))),
        }
    }
}

impl std::fmt::Display for DataSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DataSource::Egomocap(p) => write!(f, "{}", p.display()),
            DataSource::EgoWholeBody(p) => write!(f, "egowholebody:{}", p.display()),
        }
    }
}

/// The sources as one: the egomocap folders as one dataset (`Dataset::open_all`, as before),
/// each EgoWholeBody set after them.
pub fn open_sources(sources: &[DataSource]) -> Result<Arc<dyn TrainingSource>, DataError> {
    let own: Vec<PathBuf> = sources
        .iter()
        .filter_map(|s| match s {
            DataSource::Egomocap(p) => Some(p.clone()),
            DataSource::EgoWholeBody(_) => None,
        })
        .collect();
    let mut parts: Vec<Arc<dyn TrainingSource>> = Vec::new();
    if !own.is_empty() {
        let ds = Dataset::open_all(&own).map_err(|e| DataError::Dataset(e.to_string()))?;
        parts.push(Arc::new(ds));
    }
    for s in sources {
        if let DataSource::EgoWholeBody(root) = s {
            parts.push(Arc::new(EgoWholeBody::open(
                root,
                OcamCalib::builtin_01_12(),
            )?));
        }
    }
    match parts.len() {
        1 => Ok(parts.pop().expect("one part")),
        _ => Ok(Arc::new(Union::new(parts)?)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_arguments_name_their_kind() {
        assert_eq!(
            "egowholebody:/data/EgoWholeBody".parse::<DataSource>(),
            Ok(DataSource::EgoWholeBody("/data/EgoWholeBody".into()))
        );
        assert_eq!(
            "runs/data".parse::<DataSource>(),
            Ok(DataSource::Egomocap("runs/data".into()))
        );
        assert!("egowholebody:".parse::<DataSource>().is_err());
        assert_eq!(
            DataSource::EgoWholeBody("x".into()).to_string(),
            "egowholebody:x"
        );
    }
}
