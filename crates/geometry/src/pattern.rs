//! Test worlds rendered through a camera model: textured planes, ray cast per pixel through the
//! camera's unprojection, so the lens distortion in the image is exact. Used by the `undistort`
//! demo and by tests that check that tangent-plane patches undo the distortion.

use image::RgbImage;
use rayon::prelude::*;

use crate::camera::FisheyeCamera;
use crate::Point3;

/// How a plane is coloured, as a function of its in-plane coordinates `(a, b)` in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Texture {
    /// Squares of `size` metres alternating between two colours.
    Checker { size: f64, colours: [[u8; 3]; 2] },
    /// `colours[0]` where `a < 0`, `colours[1]` where `a ≥ 0`: one straight edge, blended
    /// linearly over `softness` metres across it (0 = hard edge).
    Edge {
        colours: [[u8; 3]; 2],
        softness: f64,
    },
}

/// A textured plane through `origin`, spanned by the orthonormal in-plane axes `axis_a`, `axis_b`
/// (camera frame, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub origin: Point3,
    pub axis_a: Point3,
    pub axis_b: Point3,
    pub texture: Texture,
}

impl Plane {
    fn hit(&self, ray: &Point3) -> Option<(f64, [u8; 3])> {
        let normal = self.axis_a.cross(&self.axis_b);
        let denom = normal.dot(ray);
        if denom.abs() < 1e-12 {
            return None;
        }
        let t = normal.dot(&self.origin) / denom;
        if t <= 0.0 {
            return None;
        }
        let rel = ray * t - self.origin;
        let (a, b) = (rel.dot(&self.axis_a), rel.dot(&self.axis_b));
        let colour = match self.texture {
            Texture::Checker { size, colours } => {
                let parity = ((a / size).floor() + (b / size).floor()).rem_euclid(2.0);
                colours[usize::from(parity >= 1.0)]
            }
            Texture::Edge { colours, softness } => {
                let t = if softness > 0.0 {
                    (a / softness + 0.5).clamp(0.0, 1.0)
                } else {
                    f64::from(u8::from(a >= 0.0))
                };
                let mix = |c: usize| {
                    (f64::from(colours[0][c]) * (1.0 - t) + f64::from(colours[1][c]) * t).round()
                        as u8
                };
                [mix(0), mix(1), mix(2)]
            }
        };
        Some((t, colour))
    }
}

/// A set of planes; the nearest hit along a ray wins, no hit is black.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    pub planes: Vec<Plane>,
}

impl Scene {
    /// A 4 m × 4 m × 3 m room of checkered walls around a camera that looks down at the floor
    /// 1.6 m below (camera z = down, the head-mounted view), so every part of the fisheye image
    /// sees a straight-edged pattern.
    pub fn checker_room() -> Self {
        let x = Point3::x();
        let y = Point3::y();
        let z = Point3::z();
        let colours = |i: u8| -> [[u8; 3]; 2] {
            let palette = [
                [[235, 235, 235], [40, 40, 40]],
                [[230, 90, 70], [40, 40, 110]],
                [[90, 200, 90], [60, 30, 30]],
                [[240, 200, 60], [30, 60, 90]],
                [[90, 170, 240], [90, 40, 20]],
                [[210, 120, 220], [20, 70, 40]],
            ];
            palette[usize::from(i) % palette.len()]
        };
        let checker = |i| Texture::Checker {
            size: 0.25,
            colours: colours(i),
        };
        Scene {
            planes: vec![
                // floor (z = +1.6 is 1.6 m along the optical axis, which points down)
                Plane {
                    origin: z * 1.6,
                    axis_a: x,
                    axis_b: y,
                    texture: checker(0),
                },
                // ceiling
                Plane {
                    origin: -z * 1.4,
                    axis_a: x,
                    axis_b: y,
                    texture: checker(1),
                },
                // walls
                Plane {
                    origin: x * 2.0,
                    axis_a: y,
                    axis_b: z,
                    texture: checker(2),
                },
                Plane {
                    origin: -x * 2.0,
                    axis_a: y,
                    axis_b: z,
                    texture: checker(3),
                },
                Plane {
                    origin: y * 2.0,
                    axis_a: x,
                    axis_b: z,
                    texture: checker(4),
                },
                Plane {
                    origin: -y * 2.0,
                    axis_a: x,
                    axis_b: z,
                    texture: checker(5),
                },
            ],
        }
    }

    /// The colour seen along a ray from the optical centre.
    pub fn shade(&self, ray: &Point3) -> [u8; 3] {
        self.planes
            .iter()
            .filter_map(|p| p.hit(ray))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or([0, 0, 0], |(_, c)| c)
    }

    /// Renders the scene through `camera` with `samples × samples` rays per pixel (box filter).
    /// Pixels whose rays leave the calibrated field of view are black, as on a real sensor.
    pub fn render<C: FisheyeCamera + Sync + ?Sized>(&self, camera: &C, samples: u32) -> RgbImage {
        let (w, h) = camera.image_size();
        let s = samples.max(1);
        let rows: Vec<Vec<u8>> = (0..h)
            .into_par_iter()
            .map(|v| {
                let mut row = Vec::with_capacity(w as usize * 3);
                for u in 0..w {
                    let mut acc = [0u32; 3];
                    for sy in 0..s {
                        for sx in 0..s {
                            let px = crate::Pixel::new(
                                f64::from(u) + (f64::from(sx) + 0.5) / f64::from(s) - 0.5,
                                f64::from(v) + (f64::from(sy) + 0.5) / f64::from(s) - 0.5,
                            );
                            let colour = match camera.pixel_to_ray(px) {
                                Ok(ray) if camera.sees_direction(ray) => self.shade(&ray),
                                _ => [0, 0, 0],
                            };
                            for (a, c) in acc.iter_mut().zip(colour) {
                                *a += u32::from(c);
                            }
                        }
                    }
                    let n = s * s;
                    row.extend(acc.iter().map(|a| ((a + n / 2) / n) as u8));
                }
                row
            })
            .collect();
        RgbImage::from_raw(w, h, rows.concat()).expect("rows have the image's width")
    }
}
