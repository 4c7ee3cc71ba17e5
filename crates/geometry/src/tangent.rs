//! Tangent planes of the unit sphere: the gnomonic projection behind FisheyeViT's undistorted
//! patches and the hand crops (reference-method §2.3, §4.3).

use nalgebra::Matrix3;

use crate::camera::{CameraError, FisheyeCamera};
use crate::{Pixel, Point3};

/// An orthonormal frame on the unit sphere: `ray` is the tangent point (a unit ray in the camera
/// frame), `right` and `down` span the tangent plane so that the patch's image is upright.
///
/// `[right | down | ray]` is a rotation (determinant +1) from the patch frame to the camera frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentFrame {
    /// Unit vector along the patch's columns (image right), camera frame.
    pub right: Point3,
    /// Unit vector along the patch's rows (image down), camera frame.
    pub down: Point3,
    /// Unit ray through the tangent point (the patch centre), camera frame.
    pub ray: Point3,
}

impl TangentFrame {
    /// The frame at the ray of `centre`, oriented so that `up` (another pixel, usually straight
    /// above the centre) lies in the direction −down. Also returns `|up|`: the tangent-plane
    /// distance from the centre to where the ray of `up` meets the plane (unit sphere units).
    ///
    /// This is `_generate_patch_coordinates` of the reference: `q = (c·c)/(a·c)·a`, `up = q − c`,
    /// `right = normalize(c × up)`, `down = normalize(−up)`.
    pub fn from_centre_and_up<C: FisheyeCamera + ?Sized>(
        camera: &C,
        centre: Pixel,
        up: Pixel,
    ) -> Result<(Self, f64), CameraError> {
        let c = camera.pixel_to_ray(centre)?;
        let a = camera.pixel_to_ray(up)?;
        let ac = a.dot(&c);
        // Written so that a NaN dot product also takes the error branch.
        if ac.is_nan() || ac <= 1e-12 {
            return Err(CameraError::DegenerateTangent(
                "the up pixel's ray is 90° or more from the centre's",
            ));
        }
        let q = a * (c.dot(&c) / ac);
        let up_vec = q - c;
        let h = up_vec.norm();
        let right = c.cross(&up_vec);
        let right_norm = right.norm();
        if !(h > 1e-15 && right_norm > 1e-15) {
            return Err(CameraError::DegenerateTangent(
                "the centre and up pixels see the same ray",
            ));
        }
        let frame = TangentFrame {
            right: right / right_norm,
            down: -up_vec / h,
            ray: c,
        };
        Ok((frame, h))
    }

    /// `[right | down | ray]` as columns: maps patch-frame vectors to the camera frame.
    pub fn rotation(&self) -> Matrix3<f64> {
        Matrix3::from_columns(&[self.right, self.down, self.ray])
    }

    /// The point of the tangent plane at offsets `(s_right, s_down)` (unit-sphere units).
    pub fn point(&self, s_right: f64, s_down: f64) -> Point3 {
        self.ray + self.right * s_right + self.down * s_down
    }

    /// Projects a `rows × cols` grid spanning ±`half_extent` (inclusive, linspace-like) in both
    /// directions of the tangent plane. Returned row-major: index `r·cols + k` is row `r`
    /// (along `down`), column `k` (along `right`), as full-resolution pixels of `camera`.
    pub fn grid<C: FisheyeCamera + ?Sized>(
        &self,
        camera: &C,
        half_extent: f64,
        rows: usize,
        cols: usize,
    ) -> Result<Vec<Pixel>, CameraError> {
        let offsets_r = linspace_symmetric(half_extent, rows);
        let offsets_c = linspace_symmetric(half_extent, cols);
        let mut out = Vec::with_capacity(rows * cols);
        for &sr in &offsets_r {
            for &sc in &offsets_c {
                out.push(camera.project(self.point(sc, sr))?);
            }
        }
        Ok(out)
    }
}

/// `(m/(M−1) − 0.5)·2·l` for m = 0..M−1: from −l to +l inclusive (a single sample sits at 0).
pub fn linspace_symmetric(half_extent: f64, count: usize) -> Vec<f64> {
    if count == 1 {
        return vec![0.0];
    }
    let last = (count - 1) as f64;
    (0..count)
        .map(|m| (m as f64 / last - 0.5) * 2.0 * half_extent)
        .collect()
}
