//! The Kannala–Brandt model of OpenCV's `cv::fisheye`, with its own small JSON format:
//!
//! ```json
//! { "model": "kannala-brandt", "name": "my-cam", "size": [1280, 1024],
//!   "fx": 310.5, "fy": 310.2, "cx": 640.1, "cy": 511.7,
//!   "k": [0.02, -0.01, 0.003, -0.0004], "max_angle_deg": 95.0 }
//! ```
//!
//! `k` are OpenCV's distortion coefficients `D = (k1, k2, k3, k4)`; `max_angle_deg` (optional) is the
//! half field of view the calibration covers.
//!
//! Unlike OpenCV, which normalises by z and so mirrors points behind the camera onto the front,
//! the angle from the axis is computed with `atan2(r, z)`, so lenses wider than 180° work.

use std::path::Path;

use serde::Deserialize;

use super::ocam::image_size_from;
use super::{
    check_finite_pixel, check_finite_point, error, finite_or_overflow, on_axis, CalibrationError,
    CameraError, FisheyeCamera,
};
use crate::{Pixel, Point3};

/// OpenCV fisheye (Kannala–Brandt, equidistant with 4 odd-power terms) camera.
#[derive(Debug, Clone, PartialEq)]
pub struct KannalaBrandt {
    name: String,
    size: (u32, u32),
    focal: (f64, f64),
    centre: Pixel,
    k: [f64; 4],
    max_angle: f64,
    /// θ_d at `max_monotonic`: distorted radii beyond it have no ray.
    max_theta_d: f64,
    /// Largest θ (radians) up to which θ_d(θ) is increasing, at most π.
    max_monotonic: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawKb {
    model: String,
    #[serde(default)]
    name: Option<String>,
    size: [f64; 2],
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    k: [f64; 4],
    #[serde(default)]
    max_angle_deg: Option<f64>,
}

impl KannalaBrandt {
    /// Builds a model. `focal = (fx, fy)` and `centre = (cx, cy)` in pixels, `k = (k1..k4)`;
    /// `max_angle` (radians from the axis) defaults to where θ_d(θ) stops increasing, at most π.
    pub fn new(
        name: impl Into<String>,
        size: (u32, u32),
        focal: (f64, f64),
        centre: Pixel,
        k: [f64; 4],
        max_angle: Option<f64>,
    ) -> Result<Self, CalibrationError> {
        let finite_positive = |v: f64| v.is_finite() && v > 0.0;
        if !finite_positive(focal.0) {
            return Err(CalibrationError::field("fx", "must be a positive number"));
        }
        if !finite_positive(focal.1) {
            return Err(CalibrationError::field("fy", "must be a positive number"));
        }
        if !centre.x.is_finite() {
            return Err(CalibrationError::field("cx", "must be a finite number"));
        }
        if !centre.y.is_finite() {
            return Err(CalibrationError::field("cy", "must be a finite number"));
        }
        if let Some(i) = k.iter().position(|c| !c.is_finite()) {
            return Err(CalibrationError::field(
                format!("k[{i}]"),
                "is not a finite number",
            ));
        }
        let mut camera = KannalaBrandt {
            name: name.into(),
            size,
            focal,
            centre,
            k,
            max_angle: 0.0,
            max_theta_d: 0.0,
            max_monotonic: 0.0,
        };
        camera.max_monotonic = camera.find_monotonic_limit();
        if camera.max_monotonic <= 0.0 {
            return Err(CalibrationError::field(
                "k",
                "θ_d(θ) decreases right from the optical axis",
            ));
        }
        camera.max_theta_d = camera.theta_d(camera.max_monotonic);
        camera.max_angle = match max_angle {
            None => camera.max_monotonic,
            Some(a) if a.is_finite() && a > 0.0 && a <= camera.max_monotonic + 1e-12 => a,
            Some(a) => {
                return Err(CalibrationError::field(
                    "max_angle_deg",
                    format!(
                    "{:.3}° must lie in (0, {:.3}°], where the distortion polynomial is increasing",
                    a.to_degrees(),
                    camera.max_monotonic.to_degrees()
                ),
                ))
            }
        };
        Ok(camera)
    }

    /// Parses the JSON format described in the module documentation.
    pub fn from_json_str(text: &str) -> Result<Self, CalibrationError> {
        Self::from_raw(error::parse_str::<RawKb>(text)?)
    }

    /// Reads a JSON calibration file; errors name the file and the field.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, CalibrationError> {
        let path = path.as_ref();
        Self::from_json_str(&error::read_text(path)?).map_err(|e| e.with_path(path))
    }

    pub(super) fn from_json_value(value: serde_json::Value) -> Result<Self, CalibrationError> {
        Self::from_raw(error::parse_value::<RawKb>(value)?)
    }

    fn from_raw(raw: RawKb) -> Result<Self, CalibrationError> {
        if raw.model != "kannala-brandt" {
            return Err(CalibrationError::field(
                "model",
                format!("expected \"kannala-brandt\", got {:?}", raw.model),
            ));
        }
        let size = image_size_from(raw.size)?;
        Self::new(
            raw.name.unwrap_or_default(),
            size,
            (raw.fx, raw.fy),
            Pixel::new(raw.cx, raw.cy),
            raw.k,
            raw.max_angle_deg.map(f64::to_radians),
        )
    }

    /// The calibration's name (may be empty).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Distorted angle θ_d = θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸), radians.
    pub fn theta_d(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        let [k1, k2, k3, k4] = self.k;
        theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
    }

    fn theta_d_derivative(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        let [k1, k2, k3, k4] = self.k;
        1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))
    }

    /// First θ in (0, π] where the derivative of θ_d turns non-positive (bisection on a 1e-4 rad
    /// scan), or π.
    fn find_monotonic_limit(&self) -> f64 {
        const STEP: f64 = 1e-4;
        let steps = (std::f64::consts::PI / STEP) as usize;
        for k in 0..=steps {
            let theta = k as f64 * STEP;
            if self.theta_d_derivative(theta) <= 0.0 {
                let (mut lo, mut hi) = (theta - STEP, theta);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if self.theta_d_derivative(mid) > 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                return lo.max(0.0);
            }
        }
        std::f64::consts::PI
    }

    /// Inverse of θ_d on [0, max_monotonic]: safeguarded Newton iteration inside a bracket.
    fn theta_from_distorted(&self, theta_d: f64) -> Result<f64, CameraError> {
        if theta_d > self.max_theta_d {
            return Err(CameraError::OutsideLensRange {
                radius_px: theta_d,
                max_px: self.max_theta_d,
            });
        }
        let (mut lo, mut hi) = (0.0, self.max_monotonic);
        let mut theta = theta_d.clamp(lo, hi);
        for _ in 0..100 {
            let f = self.theta_d(theta) - theta_d;
            if f.abs() <= 1e-15 * theta_d.max(1.0) {
                break;
            }
            if f > 0.0 {
                hi = theta;
            } else {
                lo = theta;
            }
            let next = theta - f / self.theta_d_derivative(theta);
            theta = if next > lo && next < hi {
                next
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo < 1e-16 {
                break;
            }
        }
        Ok(theta)
    }
}

impl FisheyeCamera for KannalaBrandt {
    fn image_size(&self) -> (u32, u32) {
        self.size
    }

    fn principal_point(&self) -> Pixel {
        self.centre
    }

    fn project(&self, point: Point3) -> Result<Pixel, CameraError> {
        check_finite_point(&point)?;
        let r = point.xy().norm();
        if r == 0.0 {
            return on_axis(point.z, self.centre);
        }
        let theta_d = self.theta_d(r.atan2(point.z));
        let pixel = Pixel::new(
            self.focal.0 * theta_d * point.x / r + self.centre.x,
            self.focal.1 * theta_d * point.y / r + self.centre.y,
        );
        finite_or_overflow(pixel)
    }

    fn pixel_to_ray(&self, pixel: Pixel) -> Result<Point3, CameraError> {
        check_finite_pixel(&pixel)?;
        let mx = (pixel.x - self.centre.x) / self.focal.0;
        let my = (pixel.y - self.centre.y) / self.focal.1;
        let theta_d = mx.hypot(my);
        if theta_d == 0.0 {
            return Ok(Point3::new(0.0, 0.0, 1.0));
        }
        let theta = self.theta_from_distorted(theta_d)?;
        let s = theta.sin() / theta_d;
        Ok(Point3::new(mx * s, my * s, theta.cos()))
    }

    fn max_angle(&self) -> f64 {
        self.max_angle
    }
}
