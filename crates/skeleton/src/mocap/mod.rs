//! Motion-capture readers: BVH (any skeleton, CMU's two naming flavours recognised), ASF/AMC,
//! DeepMimic clips and Leap Motion hand CSVs. Every reader produces world-space joint positions in
//! metres in the source's own world frame (Y up for all the formats here), frame by frame.
//! [`body15`] then picks the mo2cap2 body joints out of a recognised skeleton.

pub mod amc;
pub mod body15;
pub mod bvh;
pub mod bvh_export;
pub mod deepmimic;
pub mod fbx;
pub mod leap;
pub mod naming;

use std::path::{Path, PathBuf};

use nalgebra::Rotation3;

use crate::Joint;

/// Why a motion file could not be read; names the file and, where it helps, the line.
#[derive(Debug, thiserror::Error)]
#[error("{}{}: {message}", .path.display(), .line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct MocapError {
    /// The file (or a name for in-memory text).
    pub path: PathBuf,
    /// 1-based line number, where known.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl MocapError {
    pub(crate) fn new(path: &Path, line: Option<usize>, message: impl Into<String>) -> Self {
        MocapError {
            path: path.to_path_buf(),
            line,
            message: message.into(),
        }
    }
}

pub(crate) fn read_text(path: &Path) -> Result<String, MocapError> {
    std::fs::read_to_string(path)
        .map_err(|e| MocapError::new(path, None, format!("cannot read: {e}")))
}

/// A motion as world-space joint positions: a named tree of joints and, per frame, every joint's
/// position (metres) and orientation in the source's world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMotion {
    /// Where it came from (file name and format), for labels.
    pub source: String,
    /// Joint names, in file order.
    pub names: Vec<String>,
    /// Parent of each joint (`None` for the root); parents precede children.
    pub parents: Vec<Option<usize>>,
    /// Frames per second.
    pub fps: f64,
    /// `positions[frame][joint]`, metres.
    pub positions: Vec<Vec<Joint>>,
    /// `orientations[frame][joint]`: each joint's frame in world coordinates.
    pub orientations: Vec<Vec<Rotation3<f64>>>,
    /// Joint positions with every rotation at zero (the skeleton's rest pose), metres. In this
    /// pose every joint's frame is the world frame, which tells what a joint's local axes mean.
    pub rest: Vec<Joint>,
}

impl JointMotion {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.positions.len()
    }

    /// Index of a joint by name, ignoring ASCII case and any `prefix:` namespace (Mixamo's
    /// `mixamorig:`).
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names
            .iter()
            .position(|n| strip_namespace(n).eq_ignore_ascii_case(name))
    }

    /// Duration in seconds.
    pub fn duration(&self) -> f64 {
        self.frames() as f64 / self.fps
    }
}

fn strip_namespace(name: &str) -> &str {
    name.rsplit(':').next().unwrap_or(name)
}

/// Elemental rotation about a principal axis (0 = x, 1 = y, 2 = z) by `degrees`.
pub(crate) fn axis_rotation(axis: usize, degrees: f64) -> Rotation3<f64> {
    let a = degrees.to_radians();
    match axis {
        0 => Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), a),
        1 => Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), a),
        _ => Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), a),
    }
}

#[cfg(test)]
mod tests;

/// Options of [`load_motion`].
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// BVH units; `None` guesses from the skeleton's height.
    pub bvh_metres_per_unit: Option<f64>,
    /// The ASF skeleton of an AMC file; default: `<subject>.asf` beside it (`01_01.amc` → `01.asf`).
    pub asf: Option<PathBuf>,
    /// The DeepMimic character of a clip; default: `char_humanoid3d.txt` beside it.
    pub character: Option<PathBuf>,
    /// Frame rate of an AMC file (not stored in it); default 120 (CMU).
    pub amc_fps: Option<f64>,
}

/// Reads a motion file of any supported format, told apart by its extension: `.bvh`, `.fbx`
/// (binary FBX 7.x skeleton animation), `.amc`
/// (with its `.asf`), or `.txt` / `.json` DeepMimic clips (with their character file).
pub fn load_motion(path: &Path, options: &LoadOptions) -> Result<JointMotion, MocapError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    match ext.as_str() {
        "bvh" => {
            let units = options
                .bvh_metres_per_unit
                .map_or(bvh::BvhUnits::Auto, bvh::BvhUnits::Scale);
            Ok(bvh::Bvh::from_path(path)?.to_motion(units, &format!("{name} (BVH)")))
        }
        // An FBX file's length unit is guessed like a BVH file's, and the BVH scale, when
        // given, forces it (metres per unit of the bones' own translations).
        "fbx" => fbx::read_motion(
            path,
            options
                .bvh_metres_per_unit
                .map_or(fbx::FbxUnits::Auto, fbx::FbxUnits::Scale),
        ),
        "amc" => {
            let asf = match &options.asf {
                Some(p) => p.clone(),
                None => {
                    let stem = path
                        .file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default();
                    let subject = stem.split('_').next().unwrap_or(&stem).to_string();
                    path.with_file_name(format!("{subject}.asf"))
                }
            };
            if !asf.exists() {
                return Err(MocapError::new(
                    path,
                    None,
                    format!(
                        "its skeleton {} does not exist (pass the .asf explicitly)",
                        asf.display()
                    ),
                ));
            }
            amc::Asf::from_path(&asf)?.read_amc(path, options.amc_fps.unwrap_or(120.0))
        }
        "txt" | "json" => {
            let character = options
                .character
                .clone()
                .unwrap_or_else(|| path.with_file_name("char_humanoid3d.txt"));
            if !character.exists() {
                return Err(MocapError::new(
                    path,
                    None,
                    format!(
                        "its DeepMimic character {} does not exist (pass it explicitly)",
                        character.display()
                    ),
                ));
            }
            deepmimic::Character::from_path(&character)?.read_motion(path)
        }
        _ => Err(MocapError::new(
            path,
            None,
            "unknown motion format: expected .bvh, .fbx, .amc (+ .asf) or a DeepMimic .txt clip",
        )),
    }
}
