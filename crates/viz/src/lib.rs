//! Pictures of egomocap's results, for the command line's outputs and anyone's reports:
//! [`chart`]s with labelled axes and legends (text in an embedded font, no system font needed),
//! [`curves`] of training runs' logs, skeletons drawn through the fisheye lens ([`draw`]),
//! [`side_view`]s of the depth along the rays, contact [`sheet`]s of pose files over their
//! frames, FisheyeViT's [`undistort`]ed patches, and [`motion`]s as the head-mounted camera
//! sees them, previews of synthetic [`dataset`]s; the [`demo`]'s pictures of the whole
//! pipeline.
//!
//! Positions are in the camera frame, metres; pixels are of the image drawn on.

pub mod chart;
pub mod curves;
pub mod dataset;
pub mod demo;
pub mod draw;
pub mod error;
pub mod motion;
pub mod sheet;
pub mod side_view;
pub mod undistort;

pub use error::VizError;
