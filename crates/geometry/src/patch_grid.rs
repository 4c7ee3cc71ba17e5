//! FisheyeViT's N×N grid of undistorted M×M patches (reference-method §2.2–2.3).

use crate::camera::{CameraError, FisheyeCamera};
use crate::tangent::TangentFrame;
use crate::{Pixel, Point3};
use nalgebra::Matrix3;

/// Shape of the patch grid. The defaults are the demo's: 16×16 patches of 16×16 samples, l = 0.2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatchGridSpec {
    /// N: patches per side.
    pub patches: usize,
    /// M: samples per patch side.
    pub patch_size: usize,
    /// l: half-extent of a patch on the tangent plane of the unit sphere (0.2 ⇒ ±11.31°).
    pub half_extent: f64,
}

impl Default for PatchGridSpec {
    fn default() -> Self {
        PatchGridSpec {
            patches: 16,
            patch_size: 16,
            half_extent: 0.2,
        }
    }
}

/// The sampling positions of every patch, in full-resolution pixels of the camera's image.
#[derive(Debug, Clone, PartialEq)]
pub struct PatchGrid {
    /// The shape this grid was built with.
    pub spec: PatchGridSpec,
    /// Image size `(width, height)` the pixels refer to.
    pub image_size: (u32, u32),
    /// `N²·M²` pixels, index `((n·M) + r)·M + k` for patch `n = j·N + i` (j = patch row),
    /// sample row `r`, sample column `k`.
    pub pixels: Vec<Pixel>,
    /// The tangent frame of each patch, index `n`.
    pub frames: Vec<TangentFrame>,
}

impl PatchGridSpec {
    /// Patch centre and "up" pixel for patch column `i`, row `j`: the centres split the central
    /// square of the image (side = the smaller dimension) into N×N cells; "up" is half a cell
    /// above the centre.
    pub fn centre_and_up(&self, image_size: (u32, u32), i: usize, j: usize) -> (Pixel, Pixel) {
        let (w, h) = (f64::from(image_size.0), f64::from(image_size.1));
        let side = w.min(h);
        let (ox, oy) = ((w - side) / 2.0, (h - side) / 2.0);
        let cell = side / self.patches as f64;
        let centre = Pixel::new(ox + cell * (i as f64 + 0.5), oy + cell * (j as f64 + 0.5));
        (centre, centre - Pixel::new(0.0, cell / 2.0))
    }

    /// Builds the grid for `camera`'s image.
    pub fn build<C: FisheyeCamera + ?Sized>(&self, camera: &C) -> Result<PatchGrid, CameraError> {
        if self.patches == 0 || self.patch_size == 0 {
            return Err(CameraError::DegenerateTangent(
                "the grid needs N ≥ 1 and M ≥ 1",
            ));
        }
        if !(self.half_extent.is_finite() && self.half_extent > 0.0) {
            return Err(CameraError::DegenerateTangent(
                "the half-extent l must be positive",
            ));
        }
        let size = camera.image_size();
        let n = self.patches;
        let m = self.patch_size;
        let mut pixels = Vec::with_capacity(n * n * m * m);
        let mut frames = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                let (centre, up) = self.centre_and_up(size, i, j);
                let (frame, _) = TangentFrame::from_centre_and_up(camera, centre, up)?;
                pixels.extend(frame.grid(camera, self.half_extent, m, m)?);
                frames.push(frame);
            }
        }
        Ok(PatchGrid {
            spec: *self,
            image_size: size,
            pixels,
            frames,
        })
    }
}

impl PatchGrid {
    /// The grid that shows the scene mirrored left–right (x → −x in the camera frame): every
    /// sample keeps its index, and reads the pixel that sees its ray mirrored. Tokens sampled
    /// with it are what the camera would see of the mirror image of the world, exactly and for
    /// any principal point, whereas flipping the image is only right for a camera whose
    /// principal point is on the image's vertical centre line (the 01_12 camera's is 25 px
    /// off). For test-time flip averaging. The frames stay the original grid's, so mirroring
    /// the result again gives the same grid, not the original.
    pub fn mirrored<C: FisheyeCamera + ?Sized>(
        &self,
        camera: &C,
    ) -> Result<PatchGrid, CameraError> {
        self.viewed_through(camera, &PatchGrid::mirror())
    }

    /// The grid of a virtual camera with the same lens whose rays are `view` times this
    /// camera's (`view` orthogonal, camera frame): every sample keeps its index and reads the
    /// pixel that sees `view · ray`. A joint the network finds at `q` in the virtual camera's
    /// frame is at `view · q` in this one. [`PatchGrid::mirrored`] is the reflection x → −x;
    /// a rotation about the optical axis (z) shows the scene as a camera rolled by that angle
    /// would, exactly for any principal point. The frames stay the original grid's.
    pub fn viewed_through<C: FisheyeCamera + ?Sized>(
        &self,
        camera: &C,
        view: &Matrix3<f64>,
    ) -> Result<PatchGrid, CameraError> {
        // From the tangent frames' rays, not by unprojecting the pixels: OCamCalib's two
        // polynomials are separate fits, so pixel → ray → pixel is up to 2 px off at the rim.
        let offsets =
            crate::tangent::linspace_symmetric(self.spec.half_extent, self.spec.patch_size);
        let mut pixels = Vec::with_capacity(self.pixels.len());
        for frame in &self.frames {
            for &s_down in &offsets {
                for &s_right in &offsets {
                    pixels.push(camera.project(view * frame.point(s_right, s_down))?);
                }
            }
        }
        Ok(PatchGrid {
            pixels,
            ..self.clone()
        })
    }

    /// The reflection x → −x (the world mirrored left–right), for
    /// [`PatchGrid::viewed_through`].
    pub fn mirror() -> Matrix3<f64> {
        Matrix3::from_diagonal(&Point3::new(-1.0, 1.0, 1.0))
    }

    /// The rotation by `angle` radians about the optical axis (z), for
    /// [`PatchGrid::viewed_through`]: x towards y (image right towards image down).
    pub fn roll(angle: f64) -> Matrix3<f64> {
        let (s, c) = angle.sin_cos();
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    }

    /// The pixels of patch `n` (row-major, M×M).
    pub fn patch(&self, n: usize) -> &[Pixel] {
        let mm = self.spec.patch_size * self.spec.patch_size;
        &self.pixels[n * mm..(n + 1) * mm]
    }

    /// How far apart each patch's neighbouring samples lie in the image: for every patch `n`,
    /// the mean distance in full-resolution pixels between horizontally and vertically
    /// adjacent samples. Against the network input's pixel size (the image's smaller side /
    /// the input side, 4 for 1024 → 256) it says whether a patch reads the input finer than
    /// its pixels (spacing below one input pixel) or skips over them (above one). One sample
    /// per side has no neighbour: 0.
    pub fn sample_spacing(&self) -> Vec<f64> {
        let m = self.spec.patch_size;
        (0..self.spec.patches * self.spec.patches)
            .map(|n| {
                let p = self.patch(n);
                let mut sum = 0.0;
                let mut count = 0usize;
                for r in 0..m {
                    for k in 0..m {
                        let here = p[r * m + k];
                        if k + 1 < m {
                            sum += (p[r * m + k + 1] - here).norm();
                            count += 1;
                        }
                        if r + 1 < m {
                            sum += (p[(r + 1) * m + k] - here).norm();
                            count += 1;
                        }
                    }
                }
                if count == 0 {
                    0.0
                } else {
                    sum / count as f64
                }
            })
            .collect()
    }

    /// The reference's normalised grid values (`patches_2d`, §2.3): `g = (p − image centre) /
    /// (side / 2)` per axis, where side is the smaller image dimension, so that the central square
    /// spans [−1, 1]. For 1280×1024: `g_x = (u − 640)/512`, `g_y = (v − 512)/512`.
    pub fn normalised(&self) -> Vec<Pixel> {
        let (w, h) = (f64::from(self.image_size.0), f64::from(self.image_size.1));
        let half = w.min(h) / 2.0;
        self.pixels
            .iter()
            .map(|p| Pixel::new((p.x - w / 2.0) / half, (p.y - h / 2.0) / half))
            .collect()
    }

    /// The positions at which the reference samples its square network input of `input_side`
    /// pixels: `grid_sample(align_corners=True)` reads index `(g + 1)/2·(input_side − 1)`.
    /// (This is ≈ 1 input pixel off the exact resize mapping; the networks were trained with it.)
    pub fn input_indices(&self, input_side: u32) -> Vec<Pixel> {
        let scale = (f64::from(input_side) - 1.0) / 2.0;
        self.normalised()
            .into_iter()
            .map(|g| (g + Pixel::new(1.0, 1.0)) * scale)
            .collect()
    }
}

#[cfg(test)]
mod tests;
