//! The hand networks (reference-method §4): the 3D hand-pose network on undistorted hand
//! crops, its training data from synthetic datasets rendered with `--hand-crops`, training and
//! evaluation.

pub mod crops;
pub mod detector;
pub mod detector_train;
pub mod in_view_calibration;
pub mod model;
pub mod pose_net;
pub mod train;

pub use detector::{HandDetectorConfig, HandDetectorNet, HandDetectorOut};
pub use pose_net::{HandPoseConfig, HandPoseNet, HandPoseOut, HAND_JOINTS};
