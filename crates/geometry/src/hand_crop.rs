//! Undistorted hand crops (reference-method §4.3): a tangent-plane patch around a detected hand.

use crate::camera::{CameraError, FisheyeCamera};
use crate::tangent::TangentFrame;
use crate::Pixel;

/// The enlargement of the keypoint box used by the reference (`enlarge_scale`).
pub const HAND_BOX_ENLARGE: f64 = 1.3;

/// A square hand box in full-resolution pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandBox {
    /// Box centre `(u, v)`, pixels.
    pub centre: Pixel,
    /// Side length, pixels.
    pub size: f64,
}

impl HandBox {
    /// The box of a set of 2D keypoints: centre = midpoint of their bounding box, side =
    /// `enlarge · max(width, height)`. `None` if there are no finite keypoints.
    pub fn from_keypoints(keypoints: &[Pixel], enlarge: f64) -> Option<Self> {
        let finite: Vec<&Pixel> = keypoints
            .iter()
            .filter(|p| p.iter().all(|c| c.is_finite()))
            .collect();
        if finite.is_empty() {
            return None;
        }
        let (mut lo, mut hi) = (*finite[0], *finite[0]);
        for p in &finite[1..] {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let extent = hi - lo;
        Some(HandBox {
            centre: (lo + hi) / 2.0,
            size: enlarge * extent.x.max(extent.y),
        })
    }
}

/// A tangent-plane crop: its frame, half-extent and the full-resolution pixel of every crop pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct HandCrop {
    /// `R = [right | down | ray]`: rotates crop-frame vectors into the camera frame.
    pub frame: TangentFrame,
    /// Half-extent h on the tangent plane (unit sphere units): the ray to the top edge of the box.
    pub half_extent: f64,
    /// Output side in pixels.
    pub size: usize,
    /// `size²` pixels, row-major: index `r·size + k`.
    pub pixels: Vec<Pixel>,
}

impl HandCrop {
    /// The crop of `hand_box` with `size × size` output pixels (256 in the reference).
    pub fn new<C: FisheyeCamera + ?Sized>(
        camera: &C,
        hand_box: &HandBox,
        size: usize,
    ) -> Result<Self, CameraError> {
        if size == 0 {
            return Err(CameraError::DegenerateTangent("the crop size must be ≥ 1"));
        }
        if !(hand_box.size.is_finite() && hand_box.size > 0.0) {
            return Err(CameraError::DegenerateTangent("the hand box has zero size"));
        }
        let up = hand_box.centre - Pixel::new(0.0, hand_box.size / 2.0);
        let (frame, half_extent) = TangentFrame::from_centre_and_up(camera, hand_box.centre, up)?;
        let pixels = frame.grid(camera, half_extent, size, size)?;
        Ok(HandCrop {
            frame,
            half_extent,
            size,
            pixels,
        })
    }
}
