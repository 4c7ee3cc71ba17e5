//! Fisheye camera models behind one trait.
//!
//! Two models are provided: [`OcamCalib`] (the Scaramuzza polynomial model of the EgoWholeMocap
//! calibration files and of the OCamCalib toolbox's `calib_results.txt`) and [`KannalaBrandt`] (OpenCV's `cv::fisheye` model). [`Resampled`] adapts
//! any model to a cropped and/or resized image without touching the calibration file.

mod any;
mod error;
mod kannala_brandt;
mod ocam;
mod ocam_record;
mod ocam_txt;
mod resampled;

pub use any::{load_camera, AnyCamera};
pub use error::{CalibrationError, CameraError};
pub use kannala_brandt::KannalaBrandt;
pub use ocam::{OcamCalib, NO_STRETCH};
pub use ocam_record::OcamRecord;
pub use resampled::{ImageTransform, Resampled};

use crate::{Pixel, Point3};

/// A central camera with a radially symmetric lens: every pixel sees along one ray through the
/// optical centre.
///
/// All functions are total on finite input: they return a value or a [`CameraError`], never panic
/// and never return NaN. [`project`](Self::project) and [`pixel_to_ray`](Self::pixel_to_ray)
/// extrapolate the lens model beyond the calibrated field of view, because the reference method's
/// patch grids reach there (reference-method §2.3: 3.3 % of the grid values lie outside the image);
/// use the `*_checked` variants or the validity queries where extrapolation is not wanted.
pub trait FisheyeCamera {
    /// Image size `(width, height)` in pixels.
    fn image_size(&self) -> (u32, u32);

    /// Principal point `(cx, cy)` in pixels: where the optical axis meets the image.
    fn principal_point(&self) -> Pixel;

    /// Projects a camera-frame point (metres) to a pixel.
    ///
    /// Errors: non-finite input ([`CameraError::NonFinite`]), the optical centre itself
    /// ([`CameraError::ZeroVector`]), and points on the backward optical axis, whose image
    /// direction is undefined ([`CameraError::BackwardAxis`]). A point exactly on the forward
    /// axis projects to the image of the axis.
    fn project(&self, point: Point3) -> Result<Pixel, CameraError>;

    /// The unit ray (camera frame) seen by a pixel. May point behind the image plane (z < 0):
    /// fisheye lenses see more than 180°.
    fn pixel_to_ray(&self, pixel: Pixel) -> Result<Point3, CameraError>;

    /// Largest angle from the optical axis (radians) inside the calibrated field of view.
    fn max_angle(&self) -> f64;

    /// A pixel plus its distance to the optical centre (metres, not the z coordinate) to a
    /// camera-frame point.
    fn unproject(&self, pixel: Pixel, distance: f64) -> Result<Point3, CameraError> {
        if !distance.is_finite() {
            return Err(CameraError::NonFinite);
        }
        if distance < 0.0 {
            return Err(CameraError::NegativeDistance(distance));
        }
        Ok(self.pixel_to_ray(pixel)? * distance)
    }

    /// Projects a point and returns its distance to the optical centre too, in metres.
    fn project_with_distance(&self, point: Point3) -> Result<(Pixel, f64), CameraError> {
        Ok((self.project(point)?, point.norm()))
    }

    /// Whether a direction lies inside the calibrated field of view.
    fn sees_direction(&self, point: Point3) -> bool {
        angle_from_axis(point).is_some_and(|a| a <= self.max_angle())
    }

    /// Whether a pixel lies inside the image rectangle and its ray inside the calibrated field of view.
    fn is_pixel_valid(&self, pixel: Pixel) -> bool {
        let (w, h) = self.image_size();
        let inside = pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x <= f64::from(w) - 0.5
            && pixel.y <= f64::from(h) - 0.5;
        inside
            && self
                .pixel_to_ray(pixel)
                .is_ok_and(|r| self.sees_direction(r))
    }

    /// Like [`project`](Self::project), but a point outside the calibrated field of view is an error.
    fn project_checked(&self, point: Point3) -> Result<Pixel, CameraError> {
        let pixel = self.project(point)?;
        let angle = angle_from_axis(point).ok_or(CameraError::ZeroVector)?;
        if angle > self.max_angle() {
            return Err(CameraError::OutsideFieldOfView {
                angle_deg: angle.to_degrees(),
                max_deg: self.max_angle().to_degrees(),
            });
        }
        Ok(pixel)
    }

    /// Like [`unproject`](Self::unproject), but a pixel whose ray lies outside the calibrated field
    /// of view is an error.
    fn unproject_checked(&self, pixel: Pixel, distance: f64) -> Result<Point3, CameraError> {
        let point = self.unproject(pixel, distance)?;
        let ray = self.pixel_to_ray(pixel)?;
        let angle = angle_from_axis(ray).ok_or(CameraError::ZeroVector)?;
        if angle > self.max_angle() {
            return Err(CameraError::OutsideFieldOfView {
                angle_deg: angle.to_degrees(),
                max_deg: self.max_angle().to_degrees(),
            });
        }
        Ok(point)
    }
}

/// Angle (radians, 0..π) between a direction and the optical axis +z; `None` for a zero or
/// non-finite vector.
pub fn angle_from_axis(direction: Point3) -> Option<f64> {
    if !direction.iter().all(|c| c.is_finite()) {
        return None;
    }
    let n = direction.xy().norm();
    if n == 0.0 && direction.z == 0.0 {
        return None;
    }
    Some(n.atan2(direction.z))
}

/// Projection of a point with x = y = 0: the image of the axis in front, undefined behind.
fn on_axis(z: f64, principal_point: Pixel) -> Result<Pixel, CameraError> {
    if z > 0.0 {
        Ok(principal_point)
    } else if z < 0.0 {
        Err(CameraError::BackwardAxis)
    } else {
        Err(CameraError::ZeroVector)
    }
}

/// A projected pixel, unless the lens polynomial overflowed.
fn finite_or_overflow(pixel: Pixel) -> Result<Pixel, CameraError> {
    if pixel.iter().all(|c| c.is_finite()) {
        Ok(pixel)
    } else {
        Err(CameraError::Overflow)
    }
}

fn check_finite_point(point: &Point3) -> Result<(), CameraError> {
    if point.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(CameraError::NonFinite)
    }
}

fn check_finite_pixel(pixel: &Pixel) -> Result<(), CameraError> {
    if pixel.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(CameraError::NonFinite)
    }
}

#[cfg(test)]
pub(crate) mod test_support;
#[cfg(test)]
mod tests;
