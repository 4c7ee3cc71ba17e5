//! The ray caster: rays precomputed per camera and image size, binned into 16×16-pixel tiles
//! whose ray cones cull the shapes a tile can see; nearest hit, Lambert + ambient shading,
//! one shadow ray per sample.

use egomocap_geometry::FisheyeCamera;
use egomocap_skeleton::Joint;
use rayon::prelude::*;

use super::scene::{Part, Scene, ShadowGrid};

const TILE: usize = 16;

/// Camera rays for one image size and anti-aliasing level, grouped in tiles.
#[derive(Debug, Clone)]
pub struct RayTable {
    pub width: usize,
    pub height: usize,
    /// Sub-samples per pixel (k×k).
    pub samples: usize,
    /// `rays[pixel][sample]`; `None` outside the calibrated field of view.
    rays: Vec<Vec<Option<Joint>>>,
    /// Per tile: cone axis, cosine of its half-angle, pixel indices.
    tiles: Vec<(Joint, f64, Vec<usize>)>,
}

impl RayTable {
    /// Rays of every pixel of `camera`'s image, `samples × samples` per pixel.
    pub fn new<C: FisheyeCamera + Sync>(camera: &C, samples: usize) -> Self {
        let (w, h) = camera.image_size();
        let (w, h) = (w as usize, h as usize);
        let s = samples.max(1);
        let rays: Vec<Vec<Option<Joint>>> = (0..w * h)
            .into_par_iter()
            .map(|i| {
                let (x, y) = ((i % w) as f64, (i / w) as f64);
                (0..s * s)
                    .map(|k| {
                        let px = egomocap_geometry::Pixel::new(
                            x + ((k % s) as f64 + 0.5) / s as f64 - 0.5,
                            y + ((k / s) as f64 + 0.5) / s as f64 - 0.5,
                        );
                        camera
                            .pixel_to_ray(px)
                            .ok()
                            .filter(|r| camera.sees_direction(*r))
                    })
                    .collect()
            })
            .collect();
        let mut tiles = Vec::new();
        for ty in (0..h).step_by(TILE) {
            for tx in (0..w).step_by(TILE) {
                let pixels: Vec<usize> = (ty..(ty + TILE).min(h))
                    .flat_map(|y| (tx..(tx + TILE).min(w)).map(move |x| y * w + x))
                    .collect();
                let dirs: Vec<Joint> = pixels
                    .iter()
                    .flat_map(|&p| rays[p].iter().flatten().copied())
                    .collect();
                if dirs.is_empty() {
                    continue;
                }
                let axis = dirs.iter().sum::<Joint>().normalize();
                let cos = dirs.iter().map(|d| d.dot(&axis)).fold(1.0f64, f64::min);
                tiles.push((axis, cos, pixels));
            }
        }
        RayTable {
            width: w,
            height: h,
            samples: s,
            rays,
            tiles,
        }
    }
}

/// A rendered frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    pub width: usize,
    pub height: usize,
    /// RGB, 8 bit, row-major.
    pub rgb: Vec<u8>,
    /// Part label of each pixel's centre-most sample.
    pub part: Vec<u8>,
    /// Distance to the optical centre of each pixel's first sample, metres (0 = nothing).
    pub depth: Vec<f32>,
}

/// Whether a shape's bounding sphere can meet a tile's cone of rays from the origin.
fn in_cone(centre: &Joint, radius: f64, axis: &Joint, cos_half: f64) -> bool {
    let d = centre.norm();
    if d <= radius {
        return true;
    }
    let ang_centre = (centre.dot(axis) / d).clamp(-1.0, 1.0).acos();
    let ang_sphere = (radius / d).asin();
    ang_centre - ang_sphere <= cos_half.clamp(-1.0, 1.0).acos()
}

/// The nearest hit of a camera ray among `candidates` = (lower bound of the hit distance,
/// object), sorted by the bound.
fn nearest_hit(
    scene: &Scene,
    dir: &Joint,
    candidates: &[(f64, usize)],
) -> Option<(super::primitives::Hit, usize)> {
    let origin = Joint::zeros();
    let mut best: Option<(super::primitives::Hit, usize)> = None;
    for &(near, i) in candidates {
        if best.is_some_and(|(b, _)| near > b.t) {
            break;
        }
        if let Some(h) = scene.objects[i].shape.intersect(&origin, dir) {
            if best.is_none_or(|(b, j)| h.t < b.t || (h.t == b.t && i < j)) {
                best = Some((h, i));
            }
        }
    }
    best
}

/// Renders `scene` with the rays of `table`.
pub fn render(scene: &Scene, table: &RayTable) -> Rendered {
    let n = table.width * table.height;
    let shadows = ShadowGrid::new(scene);
    let bounds: Vec<Option<(Joint, f64)>> =
        scene.objects.iter().map(|o| o.shape.bounds()).collect();
    let shadows = &shadows;
    let shaded: Vec<(usize, [u8; 3], u8, f32)> = table
        .tiles
        .par_iter()
        .flat_map_iter(|(axis, cos, pixels)| {
            // Unbounded shapes (floors, walls) first, then the rest nearest first, each with the
            // distance below which it cannot be hit: a ray stops once its hit is nearer.
            let mut candidates: Vec<(f64, usize)> = (0..scene.objects.len())
                .filter_map(|i| match bounds[i] {
                    None => Some((f64::NEG_INFINITY, i)),
                    Some((c, r)) => in_cone(&c, r, axis, *cos).then(|| (c.norm() - r, i)),
                })
                .collect();
            candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            pixels.iter().map(move |&p| {
                let mut acc = [0.0f32; 3];
                let mut part = Part::Background as u8;
                let mut depth = 0.0f32;
                let samples = &table.rays[p];
                for (k, ray) in samples.iter().enumerate() {
                    let Some(dir) = ray else { continue };
                    if let Some((hit, i)) = nearest_hit(scene, dir, &candidates) {
                        let obj = &scene.objects[i];
                        let point = dir * hit.t;
                        let albedo = obj.material.albedo(&point);
                        let lambert = hit.normal.dot(&scene.light).max(0.0) as f32;
                        let lit = if lambert > 0.0
                            && shadows.in_shadow(scene, &(point + hit.normal * 1e-4))
                        {
                            0.0
                        } else {
                            lambert
                        };
                        let light = scene.ambient + (1.0 - scene.ambient) * lit;
                        for c in 0..3 {
                            acc[c] += albedo[c] * light;
                        }
                        if k == samples.len() / 2 || part == Part::Background as u8 {
                            part = obj.part as u8;
                            depth = hit.t as f32;
                        }
                    }
                }
                let inv = 1.0 / samples.len().max(1) as f32;
                let rgb = acc.map(|v| srgb_byte(v * inv));
                (p, rgb, part, depth)
            })
        })
        .collect();
    let mut out = Rendered {
        width: table.width,
        height: table.height,
        rgb: vec![0; 3 * n],
        part: vec![0; n],
        depth: vec![0.0; n],
    };
    for (p, rgb, part, depth) in shaded {
        out.rgb[3 * p..3 * p + 3].copy_from_slice(&rgb);
        out.part[p] = part;
        out.depth[p] = depth;
    }
    out
}

/// Entries of the linear → sRGB lookup table (linear steps of 1/4095).
const SRGB_STEPS: usize = 4096;

/// Linear [0, 1] → 8-bit sRGB through a table (the transfer curve per pixel was 12 % of the
/// render time). The table's step is finer than one output level everywhere above 0.01.
fn srgb_byte(v: f32) -> u8 {
    static TABLE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        (0..SRGB_STEPS)
            .map(|i| (srgb(i as f32 / (SRGB_STEPS - 1) as f32) * 255.0).round() as u8)
            .collect()
    });
    let i = (v.clamp(0.0, 1.0) * (SRGB_STEPS - 1) as f32 + 0.5) as usize;
    table[i.min(SRGB_STEPS - 1)]
}

/// Linear → sRGB transfer.
fn srgb(v: f32) -> f32 {
    let v = v.clamp(0.0, 1.0);
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_table_is_within_one_level_of_the_curve() {
        for k in 0..=10_000 {
            let v = k as f32 / 10_000.0;
            let exact = (srgb(v) * 255.0).round() as i32;
            assert!((i32::from(srgb_byte(v)) - exact).abs() <= 1, "{v}");
        }
        assert_eq!(srgb_byte(0.0), 0);
        assert_eq!(srgb_byte(1.0), 255);
        assert_eq!(srgb_byte(2.0), 255);
    }
}
