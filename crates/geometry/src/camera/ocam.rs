//! The OCamCalib / Scaramuzza polynomial model, as the EgoWholeMocap code evaluates it
//! (reference-method §1.2–1.3). From the EgoWholeMocap JSON only `cx`, `cy` and the two
//! polynomials are used; `fx`, `fy` and the affine stretch `c, d, e` of the file are read past,
//! as in the original. The OCamCalib toolbox's own `calib_results.txt` (`ocam_txt`) carries the
//! stretch too, and it is applied ([`OcamCalib::with_stretch`]).

use std::path::Path;

use serde::Deserialize;

use super::{
    check_finite_pixel, check_finite_point, error, finite_or_overflow, on_axis, CalibrationError,
    CameraError, FisheyeCamera,
};
use crate::{Pixel, Point3};

/// Scaramuzza fisheye model with separate image→ray (C2W) and ray→image (W2C) polynomials.
#[derive(Debug, Clone, PartialEq)]
pub struct OcamCalib {
    name: String,
    size: (u32, u32),
    centre: Pixel,
    c2w: Vec<f64>,
    w2c: Vec<f64>,
    valid_radius: f64,
    max_angle: f64,
    /// OCamCalib's affine stretch `(c, d, e)`; `(1, 0, 0)` = none.
    stretch: [f64; 3],
}

/// No affine stretch: `(c, d, e) = (1, 0, 0)`.
pub const NO_STRETCH: [f64; 3] = [1.0, 0.0, 0.0];

#[derive(Deserialize)]
struct RawOcam {
    #[serde(default)]
    name: Option<String>,
    size: [f64; 2],
    intrinsic: Vec<Vec<f64>>,
    #[serde(rename = "polynomialC2W")]
    c2w: Vec<f64>,
    #[serde(rename = "polynomialW2C")]
    w2c: Vec<f64>,
    #[serde(rename = "imageCircleRadius", default)]
    image_circle_radius: Option<f64>,
}

impl OcamCalib {
    /// Builds a model from its parts.
    ///
    /// - `size`: image `(width, height)` in pixels;
    /// - `centre`: principal point `(cx, cy)` in pixels;
    /// - `c2w`: coefficients of ρ^0, ρ^1, … giving `zc(ρ)` (ray = `(u − cx, v − cy, −zc)`); `c2w[0]`
    ///   must be negative so that the centre pixel looks forward;
    /// - `w2c`: coefficients of θ^0, θ^1, … giving the image radius ρ(θ) in pixels, where θ is the
    ///   ray's elevation below the image plane (−π/2 on the optical axis);
    /// - `circle_radius`: image radius (pixels from the principal point) that the calibration
    ///   covers; `None` = half the smaller image side. It is shortened to where either
    ///   polynomial stops being monotonic.
    pub fn new(
        name: impl Into<String>,
        size: (u32, u32),
        centre: Pixel,
        c2w: Vec<f64>,
        w2c: Vec<f64>,
        circle_radius: Option<f64>,
    ) -> Result<Self, CalibrationError> {
        if size.0 == 0 || size.1 == 0 {
            return Err(CalibrationError::field(
                "size",
                "width and height must be positive",
            ));
        }
        if !centre.iter().all(|c| c.is_finite()) {
            return Err(CalibrationError::field(
                "intrinsic",
                "cx and cy must be finite numbers",
            ));
        }
        check_poly("polynomialC2W", &c2w)?;
        check_poly("polynomialW2C", &w2c)?;
        if c2w[0] >= 0.0 {
            return Err(CalibrationError::field(
                "polynomialC2W",
                format!(
                    "the constant term must be negative (OCamCalib cameras look down −z), got {}",
                    c2w[0]
                ),
            ));
        }
        let requested = match circle_radius {
            Some(r) if r.is_finite() && r > 0.0 => r,
            Some(r) => {
                return Err(CalibrationError::field(
                    "imageCircleRadius",
                    format!("must be a positive number, got {r}"),
                ))
            }
            None => f64::from(size.0.min(size.1)) / 2.0,
        };
        let mut camera = OcamCalib {
            name: name.into(),
            size,
            centre,
            c2w,
            w2c,
            valid_radius: requested,
            max_angle: 0.0,
            stretch: NO_STRETCH,
        };
        camera.valid_radius = camera.monotonic_radius(requested);
        if camera.valid_radius <= 0.0 {
            return Err(CalibrationError::field(
                "polynomialC2W",
                "the lens polynomials are not monotonic near the image centre",
            ));
        }
        camera.max_angle = camera.angle_at_radius(camera.valid_radius);
        Ok(camera)
    }

    /// The head-mounted camera of SceneEgo / EgoPW / GlobalEgoMocap and of every reference
    /// configuration (`fisheye.calibration_01_12.json`, 1280×1024), built in so that the binary
    /// works without the file. A test checks it against the shared file.
    pub fn builtin_01_12() -> Self {
        Self::new(
            "new_calibration",
            (1280, 1024),
            Pixel::new(614.668874, 527.479001),
            vec![
                -291.630265369031,
                0.0,
                0.000939403451257915,
                1.43256517403295e-06,
                -3.96336085821908e-09,
                7.18976101563156e-12,
                4.60670380923631e-15,
            ],
            vec![
                432.369530, 215.266504, -44.714138, 36.138109, 19.152423, -19.063185, 10.143698,
                15.609481, -9.845174, -4.933322, 5.333398, 0.984883, -1.098085, 0.171683, 0.203421,
            ],
            Some(512.0),
        )
        .expect("the built-in calibration is valid")
    }

    /// Parses the JSON calibration format of reference-method §1.1.
    pub fn from_json_str(text: &str) -> Result<Self, CalibrationError> {
        Self::from_raw(error::parse_str::<RawOcam>(text)?)
    }

    /// Reads a JSON calibration file; errors name the file and the field.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, CalibrationError> {
        let path = path.as_ref();
        Self::from_json_str(&error::read_text(path)?).map_err(|e| e.with_path(path))
    }

    pub(super) fn from_json_value(value: serde_json::Value) -> Result<Self, CalibrationError> {
        Self::from_raw(error::parse_value::<RawOcam>(value)?)
    }

    fn from_raw(raw: RawOcam) -> Result<Self, CalibrationError> {
        let size = image_size_from(raw.size)?;
        let cx = raw.intrinsic.first().and_then(|row| row.get(2)).copied();
        let cy = raw.intrinsic.get(1).and_then(|row| row.get(2)).copied();
        let (Some(cx), Some(cy)) = (cx, cy) else {
            return Err(CalibrationError::field(
                "intrinsic",
                "expected a matrix with cx at [0][2] and cy at [1][2]",
            ));
        };
        Self::new(
            raw.name.unwrap_or_default(),
            size,
            Pixel::new(cx, cy),
            raw.c2w,
            raw.w2c,
            raw.image_circle_radius,
        )
    }

    /// The calibration's name (`"name"` in the file; may be empty).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The principal point (distortion centre), full-resolution pixels.
    pub fn principal_point(&self) -> Pixel {
        self.centre
    }

    /// The same lens with its principal point moved to `centre` (full-resolution pixels), e.g.
    /// onto the image's centre line to make a camera that is mirror-symmetric. Errors if
    /// `centre` is not finite.
    pub fn with_principal_point(&self, centre: Pixel) -> Result<Self, CalibrationError> {
        Self::new(
            format!("{} (principal point moved)", self.name),
            self.size,
            centre,
            self.c2w.clone(),
            self.w2c.clone(),
            Some(self.valid_radius),
        )?
        .with_stretch(self.stretch)
    }

    /// The same lens seen through OCamCalib's affine stretch `(c, d, e)` (the toolbox's
    /// `ocam_model.c, d, e`): a sensor point `(x, y)` on the lens's ideal circle is imaged at
    /// pixel `(u, v) = (cx + x + e·y, cy + d·x + c·y)` — the toolbox's
    /// `(row, column) = [c d; e 1]·(x_row, y_column) + (xc, yc)` with rows and columns in this
    /// crate's order. `(1, 0, 0)` is no stretch and gives exactly the unstretched model. Errors
    /// if a value is not finite or the stretch does not keep the image's handedness
    /// (`c − d·e ≤ 0`).
    pub fn with_stretch(mut self, stretch: [f64; 3]) -> Result<Self, CalibrationError> {
        let [c, d, e] = stretch;
        if !stretch.iter().all(|v| v.is_finite()) {
            return Err(CalibrationError::field(
                "affine",
                format!("c, d, e must be finite numbers, got {c}, {d}, {e}"),
            ));
        }
        if c - d * e <= 0.0 {
            return Err(CalibrationError::field(
                "affine",
                format!(
                    "c − d·e must be positive (the stretch would mirror the image), got c = {c}, \
                     d = {d}, e = {e}"
                ),
            ));
        }
        self.stretch = stretch;
        Ok(self)
    }

    /// OCamCalib's affine stretch `(c, d, e)` ([`OcamCalib::with_stretch`]); `(1, 0, 0)` = none.
    pub fn stretch(&self) -> [f64; 3] {
        self.stretch
    }

    /// A pixel's offset from the principal point → the point on the lens's ideal circle.
    fn unstretch(&self, x: f64, y: f64) -> (f64, f64) {
        if self.stretch == NO_STRETCH {
            return (x, y);
        }
        let [c, d, e] = self.stretch;
        let det = c - d * e;
        ((c * x - e * y) / det, (y - d * x) / det)
    }

    /// The inverse of [`Self::unstretch`].
    fn stretch_point(&self, x: f64, y: f64) -> (f64, f64) {
        let [c, d, e] = self.stretch;
        (x + e * y, d * x + c * y)
    }

    /// Coefficients of the image→ray polynomial, ascending powers of ρ.
    pub fn c2w(&self) -> &[f64] {
        &self.c2w
    }

    /// Coefficients of the ray→image polynomial, ascending powers of θ.
    pub fn w2c(&self) -> &[f64] {
        &self.w2c
    }

    /// Radius (pixels from the principal point) inside which the calibration is trusted.
    pub fn valid_radius(&self) -> f64 {
        self.valid_radius
    }

    /// `zc(ρ)` of reference-method §1.2: Σ C2W[i]·ρ^i.
    fn zc(&self, rho: f64) -> f64 {
        self.c2w.iter().rev().fold(0.0, |acc, &c| acc * rho + c)
    }

    /// Image radius ρ(θ) of §1.3 step 3, with the running power the reference uses.
    fn rho(&self, theta: f64) -> f64 {
        let mut power = 1.0;
        let mut sum = 0.0;
        for &c in &self.w2c {
            sum += c * power;
            power *= theta;
        }
        sum
    }

    /// Angle (radians) from the optical axis of the ray seen at image radius `rho` (pixels).
    pub fn angle_at_radius(&self, rho: f64) -> f64 {
        rho.atan2(-self.zc(rho))
    }

    /// Largest radius ≤ `limit` over which both polynomials are increasing, so that every radius
    /// has exactly one ray and every ray one radius. Sampled every 0.25 px (coarser for radii
    /// beyond 25 000 px, so that absurd files cannot stall the parser).
    fn monotonic_radius(&self, limit: f64) -> f64 {
        const MAX_STEPS: f64 = 100_000.0;
        let steps = (limit / 0.25).ceil().min(MAX_STEPS) as usize;
        let step = limit / steps as f64;
        let mut prev_angle = self.angle_at_radius(0.0);
        let mut prev_rho = self.rho(prev_angle - std::f64::consts::FRAC_PI_2);
        for k in 1..=steps {
            let r = (k as f64 * step).min(limit);
            let angle = self.angle_at_radius(r);
            let rho = self.rho(angle - std::f64::consts::FRAC_PI_2);
            if !(angle > prev_angle && rho > prev_rho) {
                return (k - 1) as f64 * step;
            }
            prev_angle = angle;
            prev_rho = rho;
        }
        limit
    }
}

fn check_poly(field: &str, coeffs: &[f64]) -> Result<(), CalibrationError> {
    if coeffs.is_empty() {
        return Err(CalibrationError::field(
            field,
            "needs at least one coefficient",
        ));
    }
    if let Some(i) = coeffs.iter().position(|c| !c.is_finite()) {
        return Err(CalibrationError::field(
            format!("{field}[{i}]"),
            "is not a finite number",
        ));
    }
    Ok(())
}

pub(super) fn image_size_from(size: [f64; 2]) -> Result<(u32, u32), CalibrationError> {
    let ok = |x: f64| x.is_finite() && x >= 1.0 && x.fract() == 0.0 && x <= f64::from(u32::MAX);
    if !(ok(size[0]) && ok(size[1])) {
        return Err(CalibrationError::field(
            "size",
            format!(
                "expected [width, height] in whole pixels, got [{}, {}]",
                size[0], size[1]
            ),
        ));
    }
    Ok((size[0] as u32, size[1] as u32))
}

impl FisheyeCamera for OcamCalib {
    fn image_size(&self) -> (u32, u32) {
        self.size
    }

    fn principal_point(&self) -> Pixel {
        self.centre
    }

    fn project(&self, point: Point3) -> Result<Pixel, CameraError> {
        check_finite_point(&point)?;
        let n = point.xy().norm();
        if n == 0.0 {
            // The reference raises here. On the forward axis the limit of the formula is the
            // principal point (W2C(−π/2) is 0.0067 px for 01_12, in no defined direction).
            return on_axis(point.z, self.centre);
        }
        let theta = (-point.z / n).atan();
        let rho = self.rho(theta);
        let (x, y) = self.stretch_point(point.x / n * rho, point.y / n * rho);
        let pixel = Pixel::new(x + self.centre.x, y + self.centre.y);
        finite_or_overflow(pixel)
    }

    fn pixel_to_ray(&self, pixel: Pixel) -> Result<Point3, CameraError> {
        check_finite_pixel(&pixel)?;
        let (x, y) = self.unstretch(pixel.x - self.centre.x, pixel.y - self.centre.y);
        let rho = x.hypot(y);
        let ray = Point3::new(x, y, -self.zc(rho));
        let norm = ray.norm();
        if !(norm.is_finite() && norm > 0.0) {
            // Only reachable for absurd pixels (|ρ| ~ 1e50) where the polynomial overflows.
            return Err(CameraError::OutsideLensRange {
                radius_px: rho,
                max_px: self.valid_radius,
            });
        }
        Ok(ray / norm)
    }

    fn max_angle(&self) -> f64 {
        self.max_angle
    }
}
