//! Joint sets of egomocap and the pose metrics of EgoWholeMocap's evaluation.
//!
//! - [`joints`]: body-15 in mo2cap2 order (reference-method §3.6), hand-21 in MANO order (§4.4.6)
//!   and the 57-joint whole body (body, then left hand, then right hand).
//! - [`metrics`]: MPJPE, PA-MPJPE, BA-MPJPE and the hand metrics of §6, per frame and per joint.
//!
//! Poses are slices of camera-frame points in metres (x right, y down, z forward).

pub mod joints;
pub mod metrics;
pub mod mocap;

pub use joints::{JointSet, BODY_JOINTS, HAND_JOINTS, WHOLE_BODY_JOINTS};
pub use metrics::{MetricError, SequenceMetrics, Similarity};

/// A 3D joint position in metres, camera frame.
pub type Joint = nalgebra::Vector3<f64>;
