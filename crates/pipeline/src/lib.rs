//! The whole-body pipeline of egomocap (the paper's figure 2, left to right): the body
//! network's joints (`egomocap-nets`), then the hands stage — detector, undistorted hand
//! crops, 3D hand pose, joints rotated into the camera frame at the body's wrists — giving the
//! whole body that the motion prior refines. `evaluate` scores the hands stage as it runs;
//! `score` scores any pose file against a synthetic dataset's labels.

pub mod evaluate;
pub mod hands;
pub mod hands_mediapipe;
pub mod score;

pub use hands::{CropSource, HandPrediction, HandStage, HandsError};
