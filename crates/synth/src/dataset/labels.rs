//! A sequence's labels: joints, keypoints, visibility, camera poses and hand crops (`labels.npz`).

use std::path::Path;

use egomocap_geometry::{FisheyeCamera, OcamCalib};
use egomocap_skeleton::Joint;
use ndarray::{Array2, Array3, ArrayD};

use super::{io_err, DatasetError};
use crate::hand_crops::{joints_in_crop, RenderedCrop};

/// Labels of one sequence, as stored in `labels.npz`.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceLabels {
    pub body: Array3<f32>,
    pub left_hand: Array3<f32>,
    pub right_hand: Array3<f32>,
    pub body_uv: Array3<f32>,
    pub left_hand_uv: Array3<f32>,
    pub right_hand_uv: Array3<f32>,
    pub body_visible: Array2<f32>,
    pub left_hand_visible: Array2<f32>,
    pub right_hand_visible: Array2<f32>,
    pub cam_to_world: Array3<f32>,
    /// Hand-crop geometry, when the dataset renders crops.
    pub crops: Option<CropLabels>,
}

/// Per frame and hand (`left_*`, `right_*` in `labels.npz`): the crop's box and frame, and the
/// hand in it. A frame without a box (no keypoint projects) has a zero box and rotation.
#[derive(Debug, Clone, PartialEq)]
pub struct CropLabels {
    /// `(F, 2, 3)`: box centre u, v and side, full-resolution pixels; `[f, 0]` left, `[f, 1]` right.
    pub boxes: Array3<f32>,
    /// `(F, 2, 3, 3)`: `R = [right | down | ray]`, crop frame → camera frame.
    pub rotation: ndarray::Array4<f32>,
    /// `(F, 2)`: half-extent h on the tangent plane at unit distance.
    pub half_extent: Array2<f32>,
    /// `(F, 2, 21, 3)`: the hand's joints relative to its wrist in the crop frame, `Rᵀ (p − p₀)`,
    /// metres.
    pub joints: ndarray::Array4<f32>,
}

impl CropLabels {
    pub(super) fn new(frames: usize) -> Self {
        CropLabels {
            boxes: Array3::zeros((frames, 2, 3)),
            rotation: ndarray::Array4::zeros((frames, 2, 3, 3)),
            half_extent: Array2::zeros((frames, 2)),
            joints: ndarray::Array4::zeros((frames, 2, 21, 3)),
        }
    }

    pub(super) fn set(&mut self, f: usize, side: usize, crop: &RenderedCrop, hand: &[Joint; 21]) {
        let b = &crop.hand_box;
        for (k, v) in [b.centre.x, b.centre.y, b.size].into_iter().enumerate() {
            self.boxes[[f, side, k]] = v as f32;
        }
        for r in 0..3 {
            for c in 0..3 {
                self.rotation[[f, side, r, c]] = crop.rotation[(r, c)] as f32;
            }
        }
        self.half_extent[[f, side]] = crop.half_extent as f32;
        for (j, p) in joints_in_crop(&crop.rotation, hand).iter().enumerate() {
            for k in 0..3 {
                self.joints[[f, side, j, k]] = p[k] as f32;
            }
        }
    }
}

impl SequenceLabels {
    pub(super) fn new(frames: usize) -> Self {
        SequenceLabels {
            body: Array3::zeros((frames, 15, 3)),
            left_hand: Array3::zeros((frames, 21, 3)),
            right_hand: Array3::zeros((frames, 21, 3)),
            body_uv: Array3::zeros((frames, 15, 2)),
            left_hand_uv: Array3::zeros((frames, 21, 2)),
            right_hand_uv: Array3::zeros((frames, 21, 2)),
            body_visible: Array2::zeros((frames, 15)),
            left_hand_visible: Array2::zeros((frames, 21)),
            right_hand_visible: Array2::zeros((frames, 21)),
            cam_to_world: Array3::zeros((frames, 4, 4)),
            crops: None,
        }
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.body.shape()[0]
    }

    fn named(&self) -> Vec<(&'static str, ArrayD<f32>)> {
        let mut v = vec![
            ("body", self.body.clone().into_dyn()),
            ("left_hand", self.left_hand.clone().into_dyn()),
            ("right_hand", self.right_hand.clone().into_dyn()),
            ("body_uv", self.body_uv.clone().into_dyn()),
            ("left_hand_uv", self.left_hand_uv.clone().into_dyn()),
            ("right_hand_uv", self.right_hand_uv.clone().into_dyn()),
            ("body_visible", self.body_visible.clone().into_dyn()),
            (
                "left_hand_visible",
                self.left_hand_visible.clone().into_dyn(),
            ),
            (
                "right_hand_visible",
                self.right_hand_visible.clone().into_dyn(),
            ),
            ("cam_to_world", self.cam_to_world.clone().into_dyn()),
        ];
        if let Some(c) = &self.crops {
            v.extend([
                ("crop_box", c.boxes.clone().into_dyn()),
                ("crop_rotation", c.rotation.clone().into_dyn()),
                ("crop_half_extent", c.half_extent.clone().into_dyn()),
                ("crop_joints", c.joints.clone().into_dyn()),
            ]);
        }
        v
    }

    /// Writes `labels.npz` (compressed).
    pub fn write(&self, path: &Path) -> Result<(), DatasetError> {
        let file = std::fs::File::create(path).map_err(io_err(path))?;
        let mut npz = ndarray_npy::NpzWriter::new_compressed(file);
        for (name, array) in self.named() {
            npz.add_array(name, &array)
                .map_err(|e| DatasetError::Invalid {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                })?;
        }
        npz.finish().map_err(|e| DatasetError::Invalid {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(())
    }

    /// Reads `labels.npz`; errors name the file and the array.
    pub fn read(path: &Path) -> Result<Self, DatasetError> {
        // Headers are checked against the bytes there before anything is allocated.
        let npz = egomocap_npy::Npz::open(path).map_err(|e| DatasetError::Invalid {
            path: path.to_path_buf(),
            message: e.message,
        })?;
        let has_crops = npz.has("crop_box");
        let get = |name: &str| -> Result<ArrayD<f32>, DatasetError> {
            npz.array::<f32, ndarray::IxDyn>(name)
                .map_err(|e| DatasetError::Invalid {
                    path: path.to_path_buf(),
                    message: format!("array {name}: {}", e.message),
                })
        };
        let a3 = |a: ArrayD<f32>, name: &str| {
            a.into_dimensionality::<ndarray::Ix3>()
                .map_err(|e| DatasetError::Invalid {
                    path: path.to_path_buf(),
                    message: format!("array {name}: {e}"),
                })
        };
        let a2 = |a: ArrayD<f32>, name: &str| {
            a.into_dimensionality::<ndarray::Ix2>()
                .map_err(|e| DatasetError::Invalid {
                    path: path.to_path_buf(),
                    message: format!("array {name}: {e}"),
                })
        };
        let crops = if has_crops {
            let a4 = |a: ArrayD<f32>, name: &str| {
                a.into_dimensionality::<ndarray::Ix4>()
                    .map_err(|e| DatasetError::Invalid {
                        path: path.to_path_buf(),
                        message: format!("array {name}: {e}"),
                    })
            };
            Some(CropLabels {
                boxes: a3(get("crop_box")?, "crop_box")?,
                rotation: a4(get("crop_rotation")?, "crop_rotation")?,
                half_extent: a2(get("crop_half_extent")?, "crop_half_extent")?,
                joints: a4(get("crop_joints")?, "crop_joints")?,
            })
        } else {
            None
        };
        Ok(SequenceLabels {
            body: a3(get("body")?, "body")?,
            left_hand: a3(get("left_hand")?, "left_hand")?,
            right_hand: a3(get("right_hand")?, "right_hand")?,
            body_uv: a3(get("body_uv")?, "body_uv")?,
            left_hand_uv: a3(get("left_hand_uv")?, "left_hand_uv")?,
            right_hand_uv: a3(get("right_hand_uv")?, "right_hand_uv")?,
            body_visible: a2(get("body_visible")?, "body_visible")?,
            left_hand_visible: a2(get("left_hand_visible")?, "left_hand_visible")?,
            right_hand_visible: a2(get("right_hand_visible")?, "right_hand_visible")?,
            cam_to_world: a3(get("cam_to_world")?, "cam_to_world")?,
            crops,
        })
    }
}

pub(super) fn fill_points<const J: usize>(
    arr: &mut Array3<f32>,
    uv: &mut Array3<f32>,
    vis: &mut Array2<f32>,
    f: usize,
    pts: &[Joint; J],
    seen: &[bool; J],
    cam: &OcamCalib,
) {
    for j in 0..J {
        for k in 0..3 {
            arr[[f, j, k]] = pts[j][k] as f32;
        }
        let (px, ok) = match cam.project(pts[j]) {
            Ok(px) => (px, true),
            Err(_) => (egomocap_geometry::Pixel::new(-1.0, -1.0), false),
        };
        uv[[f, j, 0]] = px.x as f32;
        uv[[f, j, 1]] = px.y as f32;
        vis[[f, j]] = f32::from(u8::from(ok && seen[j]));
    }
}
