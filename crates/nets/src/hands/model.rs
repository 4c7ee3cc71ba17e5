//! Loaded hand networks — the 3D hand-pose network and the hand detector — from a run or model
//! folder, its weights file, a checkpoint, or the models shipped in the binary
//! (`crate::shipped`).

use std::path::Path;

use burn::module::Module;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::Device;
use serde::de::DeserializeOwned;

use super::detector::{HandDetectorConfig, HandDetectorNet};
use super::pose_net::{HandPoseConfig, HandPoseNet};
use crate::shipped::{Role, Shipped};
use crate::train::{existing_run_files, load_into, TrainError};

/// A hand-pose network ready to run.
pub struct HandPoseModel {
    pub config: HandPoseConfig,
    pub net: HandPoseNet,
    pub device: Device,
}

/// A hand detector ready to run.
pub struct HandDetectorModel {
    pub config: HandDetectorConfig,
    pub net: HandDetectorNet,
    pub device: Device,
}

/// Reads a network from `path` ([`existing_run_files`] finds its two files): its
/// configuration, checked, and weights.
fn load_run<C: DeserializeOwned, M: Module + ModuleSnapshot>(
    path: &Path,
    check: impl Fn(&C) -> Result<(), String>,
    build: impl Fn(&C, &Device) -> M,
) -> Result<(C, M, Device), TrainError> {
    let (config_path, weights) = existing_run_files(path, None)?;
    let at = |message: String| TrainError::Io {
        path: config_path.clone(),
        message,
    };
    let text = std::fs::read_to_string(&config_path).map_err(|e| at(e.to_string()))?;
    let config: C = serde_json::from_str(&text).map_err(|e| at(e.to_string()))?;
    check(&config).map_err(at)?;
    let device = crate::compute::device();
    let net = load_into(build(&config, &device), &weights)?;
    Ok((config, net, device))
}

/// Builds a network from an embedded configuration and safetensors weights.
fn load_embedded<C: DeserializeOwned, M: Module + ModuleSnapshot>(
    role: Role,
    what: &str,
    flag: &str,
    build: impl Fn(&C, &Device) -> M,
) -> Result<(C, M, Device), TrainError> {
    let Shipped {
        config,
        weights: bytes,
        ..
    } = role.shipped().ok_or_else(|| {
        TrainError::Invalid(format!(
            "this build ships no {what} ({}/ was missing); pass {flag}",
            role.folder()
        ))
    })?;
    let config: C = serde_json::from_str(config)
        .map_err(|e| TrainError::Invalid(format!("embedded {what} config: {e}")))?;
    let device = crate::compute::device();
    let mut net = build(&config, &device);
    let mut store = SafetensorsStore::from_bytes(Some(bytes.to_vec()));
    net.load_from(&mut store)
        .map_err(|e| TrainError::Invalid(format!("embedded {what} weights: {e}")))?;
    Ok((config, net, device))
}

impl HandPoseModel {
    /// The model shipped in the binary; an error when this build has none.
    pub fn shipped() -> Result<Self, TrainError> {
        let (config, net, device) = load_embedded(
            Role::HandPose,
            "hand-pose",
            "--hand-weights",
            HandPoseNet::new,
        )?;
        Ok(HandPoseModel {
            config,
            net,
            device,
        })
    }

    /// A run or model folder, or a weights file (see the module documentation).
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        let (config, net, device) = load_run(path, HandPoseConfig::check, HandPoseNet::new)?;
        Ok(HandPoseModel {
            config,
            net,
            device,
        })
    }
}

impl HandDetectorModel {
    /// The detector shipped in the binary; an error when this build has none.
    pub fn shipped() -> Result<Self, TrainError> {
        let (config, net, device) = load_embedded(
            Role::HandDetector,
            "hand-detector",
            "--detector-weights",
            HandDetectorNet::new,
        )?;
        Ok(HandDetectorModel {
            config,
            net,
            device,
        })
    }

    /// A run or model folder, or a weights file (see the module documentation).
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        let (config, net, device) =
            load_run(path, HandDetectorConfig::check, HandDetectorNet::new)?;
        Ok(HandDetectorModel {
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

    #[test]
    fn a_saved_run_loads_from_its_folder_or_its_weights_with_the_same_outputs() {
        // Both heads: the pixel-aligned one adds optional submodules to the file.
        for name in ["tiny", "tiny-aligned"] {
            saved_run_round_trip(HandPoseConfig::preset(name).unwrap());
        }
    }

    fn saved_run_round_trip(c: HandPoseConfig) {
        let dir = tempfile::tempdir().unwrap();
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
        let h = Tensor::<1>::from_data(burn::tensor::TensorData::new(vec![0.3f32, 0.2], [2]), &dev);
        let want = net.forward(x.clone(), h.clone()).joints.into_data();
        for path in [dir.path().to_path_buf(), w] {
            let m = HandPoseModel::load(&path).unwrap();
            assert_eq!(m.config, c);
            assert_eq!(m.net.forward(x.clone(), h.clone()).joints.into_data(), want);
        }
        // A folder without weights: the error names the missing file.
        std::fs::remove_file(dir.path().join("model.safetensors")).unwrap();
        let e = HandPoseModel::load(dir.path()).err().unwrap().to_string();
        assert!(e.contains("model.bpk"), "{e}");
    }

    #[test]
    fn a_detector_run_loads_from_its_folder_with_the_same_outputs() {
        let dir = tempfile::tempdir().unwrap();
        let c = HandDetectorConfig::preset("tiny").unwrap();
        let dev = Device::flex();
        let net = HandDetectorNet::new(&c, &dev);
        std::fs::write(
            dir.path().join("config.json"),
            serde_json::to_string(&c).unwrap(),
        )
        .unwrap();
        save_weights(&net, &dir.path().join("model.safetensors")).unwrap();
        let x = Tensor::<4>::random([1, 3, 256, 256], Distribution::Normal(0.0, 1.0), &dev);
        let want = net.forward(x.clone()).keypoints.into_data();
        let m = HandDetectorModel::load(dir.path()).unwrap();
        assert_eq!(m.net.forward(x).keypoints.into_data(), want);
        // A configuration that does not check is refused with its file's name.
        std::fs::write(
            dir.path().join("config.json"),
            r#"{"stem":4,"stages":[8],"head":8,"heatmap_side":48}"#,
        )
        .unwrap();
        let e = HandDetectorModel::load(dir.path())
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("config.json") && e.contains("heatmap_side"),
            "{e}"
        );
    }

    #[test]
    fn the_shipped_models_are_the_small_presets_or_their_absence_says_so() {
        match HandDetectorModel::shipped() {
            Ok(m) => {
                // The weights carry the box enlargement chosen for them (docs/hands.md): the
                // detector's boxes come out small, so it exceeds the original's 1.3.
                let mut small = HandDetectorConfig::preset("small").unwrap();
                small.box_enlarge = m.config.box_enlarge;
                assert_eq!(m.config, small);
                let e = m
                    .config
                    .box_enlarge
                    .expect("the shipped detector's box_enlarge");
                assert!(e > egomocap_geometry::HAND_BOX_ENLARGE, "{e}");
            }
            Err(e) => assert!(e.to_string().contains("--detector-weights"), "{e}"),
        }
        match HandPoseModel::shipped() {
            Ok(m) => {
                // The small preset with the presence head it gained in its seventh stage.
                let mut small = HandPoseConfig::preset("small").unwrap();
                small.presence = true;
                assert_eq!(m.config, small);
            }
            Err(e) => assert!(e.to_string().contains("--hand-weights"), "{e}"),
        }
    }
}
