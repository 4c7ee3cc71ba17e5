//! A loaded hand-pose network: from a run or model folder, its weights file, a checkpoint, or
//! the model shipped in the binary (`models/hand-pose-small/`, cfg `shipped_hand_pose`).

use std::path::{Path, PathBuf};

use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::Device;

use super::pose_net::{HandPoseConfig, HandPoseNet};
use super::train::load_hand_weights;
use crate::train::TrainError;

#[cfg(shipped_hand_pose)]
const SHIPPED: Option<(&str, &[u8])> = Some((
    include_str!("../../../../models/hand-pose-small/config.json"),
    include_bytes!("../../../../models/hand-pose-small/model.safetensors"),
));
#[cfg(not(shipped_hand_pose))]
const SHIPPED: Option<(&str, &[u8])> = None;

/// A hand-pose network ready to run.
pub struct HandPoseModel {
    pub config: HandPoseConfig,
    pub net: HandPoseNet,
    pub device: Device,
}

impl HandPoseModel {
    /// The model shipped in the binary; an error when this build has none.
    pub fn shipped() -> Result<Self, TrainError> {
        let (config, bytes) = SHIPPED.ok_or_else(|| {
            TrainError::Invalid(
                "this build ships no hand-pose model (models/hand-pose-small/ was missing); pass --hand-weights".into(),
            )
        })?;
        let config: HandPoseConfig = serde_json::from_str(config)
            .map_err(|e| TrainError::Invalid(format!("embedded hand-pose config: {e}")))?;
        let device = Device::flex();
        let mut net = HandPoseNet::new(&config, &device);
        let mut store = SafetensorsStore::from_bytes(Some(bytes.to_vec()));
        net.load_from(&mut store)
            .map_err(|e| TrainError::Invalid(format!("embedded hand-pose weights: {e}")))?;
        Ok(HandPoseModel {
            config,
            net,
            device,
        })
    }

    /// A run or model folder (`config.json` with `model.safetensors`, else the run's latest
    /// `checkpoint/model.bpk`), or a weights file with `config.json` beside it (or, for a
    /// checkpoint's `model.bpk`, in the run folder above it).
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        let (config_path, weights): (PathBuf, PathBuf) = if path.is_dir() {
            let w = path.join("model.safetensors");
            let w = if w.exists() {
                w
            } else {
                path.join("checkpoint").join("model.bpk")
            };
            (path.join("config.json"), w)
        } else {
            let dir = path.parent().unwrap_or(Path::new("."));
            let beside = dir.join("config.json");
            let cfg = if !beside.exists() && dir.file_name().is_some_and(|n| n == "checkpoint") {
                dir.parent().unwrap_or(Path::new(".")).join("config.json")
            } else {
                beside
            };
            (cfg, path.to_path_buf())
        };
        let text = std::fs::read_to_string(&config_path).map_err(|e| TrainError::Io {
            path: config_path.clone(),
            message: e.to_string(),
        })?;
        let config: HandPoseConfig = serde_json::from_str(&text).map_err(|e| TrainError::Io {
            path: config_path.clone(),
            message: e.to_string(),
        })?;
        config.check().map_err(|e| TrainError::Io {
            path: config_path,
            message: e,
        })?;
        if !weights.exists() {
            return Err(TrainError::Io {
                path: weights,
                message: "no such weights (train the run further or export it)".into(),
            });
        }
        let device = Device::flex();
        let net = load_hand_weights(&config, &weights, &device)?;
        Ok(HandPoseModel {
            config,
            net,
            device,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::save_weights;
    use burn::tensor::{Distribution, Tensor};

    fn tiny() -> HandPoseConfig {
        HandPoseConfig::preset("tiny").unwrap()
    }

    #[test]
    fn a_saved_run_loads_from_its_folder_or_its_weights_with_the_same_outputs() {
        let dir = tempfile::tempdir().unwrap();
        let c = tiny();
        let dev = Device::flex();
        let net = HandPoseNet::new(&c, &dev);
        std::fs::write(
            dir.path().join("config.json"),
            serde_json::to_string(&c).unwrap(),
        )
        .unwrap();
        let w = dir.path().join("model.safetensors");
        save_weights(&net, &w).unwrap();
        let x = Tensor::<4>::random([2, 3, 32, 32], Distribution::Normal(0.0, 1.0), &dev);
        let want = net.forward(x.clone()).joints.into_data();
        for path in [dir.path().to_path_buf(), w] {
            let m = HandPoseModel::load(&path).unwrap();
            assert_eq!(m.config, c);
            assert_eq!(m.net.forward(x.clone()).joints.into_data(), want);
        }
        // A folder without weights: the error names the missing file.
        std::fs::remove_file(dir.path().join("model.safetensors")).unwrap();
        let e = HandPoseModel::load(dir.path()).err().unwrap().to_string();
        assert!(e.contains("model.bpk"), "{e}");
    }

    #[test]
    fn the_shipped_model_is_the_small_preset_or_its_absence_says_so() {
        match HandPoseModel::shipped() {
            Ok(m) => assert_eq!(m.config, HandPoseConfig::preset("small").unwrap()),
            Err(e) => assert!(e.to_string().contains("--hand-weights"), "{e}"),
        }
    }
}
