//! Geometry of a head-mounted fisheye camera, as EgoWholeMocap uses it.
//!
//! Conventions used everywhere in this crate (reference-method §1.4):
//! - camera frame: +x = image right, +y = image down, +z = optical axis (forward); metres;
//! - "depth" or "distance" = Euclidean distance to the optical centre, not the z coordinate;
//! - pixel `(u, v)`: `u` is the column, `v` the row, integers are pixel centres (OpenCV convention).
//!
//! The pieces follow the data flow of FisheyeViT: a [`camera`] model maps pixels to rays and back,
//! [`patch_grid`] and [`hand_crop`] build tangent-plane sampling grids from it, [`sampling`] applies a
//! grid to an image, and [`preprocess`] prepares images exactly as the reference network expects.

pub mod camera;
pub mod hand_crop;
pub mod image_ops;
pub mod patch_grid;
pub mod pattern;
pub mod preprocess;
pub mod sampling;
pub mod tangent;

pub use camera::{
    load_camera, AnyCamera, CalibrationError, CameraError, FisheyeCamera, ImageTransform,
    KannalaBrandt, OcamCalib, OcamRecord, Resampled, NO_STRETCH,
};
pub use hand_crop::{HandBox, HandCrop, HAND_BOX_ENLARGE};
pub use patch_grid::{PatchGrid, PatchGridSpec};
pub use tangent::TangentFrame;

/// A pixel position `(u, v)` = (column, row) in pixels; integer values are pixel centres.
pub type Pixel = nalgebra::Vector2<f64>;
/// A 3D point or direction in the camera frame (x right, y down, z forward), metres.
pub type Point3 = nalgebra::Vector3<f64>;
