//! Rasterising a triangle mesh through a fisheye camera, with a depth buffer, and compositing it
//! over the ray-cast room.
//!
//! Each vertex is projected with the camera model (the same one the ray table inverts), and
//! each triangle is filled with straight edges between its projected corners: the skin's
//! triangles are a centimetre or two across, a few pixels at 256², where the lens's curvature
//! inside one triangle is far below a pixel. Depth is the distance to the optical centre (the
//! ray caster's and the labels' convention, metres), interpolated linearly in the image.
//! Triangles facing away from the optical centre, with a corner within 2 cm of it, or with a
//! corner outside the calibrated field of view are dropped (the fisheye sees beyond 180°, so
//! "behind the image plane" is no criterion). Anti-aliasing: `samples × samples` sub-samples per
//! pixel at the ray table's sub-pixel positions; each is composited with the room's colour and
//! distance at its pixel, and the pixel's colour is their mean in linear light.

use egomocap_skeleton::Joint;
use rayon::prelude::*;

use crate::appearance::{Colour, Pattern};
use crate::render::raycast::{srgb_lookup, srgb_table, Rendered};
use crate::render::scene::{parity, Part};

/// No triangle at a sub-sample.
const NONE: u32 = u32::MAX;

/// A mesh to draw, camera frame.
#[derive(Debug, Clone, Copy)]
pub struct Surface<'a> {
    /// Vertex positions, camera frame (x right, y down, z forward), metres.
    pub vertices: &'a [Joint],
    /// Outward-facing triangles (counter-clockwise seen from outside) over `vertices`.
    pub triangles: &'a [[u32; 3]],
    /// Part label per triangle.
    pub triangle_part: &'a [Part],
    /// Per triangle, up to three `(index into materials, bound)`: the pixel takes the first
    /// whose bound its interpolated `band_coord` is below (an infinite first bound: the whole
    /// triangle has that material).
    pub triangle_bands: &'a [[(u8, f32); 3]],
    /// Per vertex, the coordinate the bands are cut along (ignored where the first bound is
    /// infinite).
    pub band_coord: &'a [f32],
    /// Albedo (linear RGB) and pattern per material.
    pub materials: &'a [(Colour, Pattern)],
    /// Per vertex, the pattern's coordinates on the surface (metres).
    pub pattern_uv: &'a [[f32; 2]],
    /// Unit direction towards the light, camera frame.
    pub light: Joint,
    /// Share of ambient light, 0..1.
    pub ambient: f32,
}

/// A rasterised mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshImage {
    pub width: usize,
    pub height: usize,
    /// Sub-samples per pixel along each axis.
    pub samples: usize,
    /// Per sub-sample of the `(samples·width) × (samples·height)` grid (row-major): distance to
    /// the optical centre, metres; infinite where the mesh is not.
    pub sub_depth: Vec<f32>,
    /// Per pixel: the lit colour of its nearest sub-sample, linear RGB (shaded once per pixel).
    pub colour: Vec<[f32; 3]>,
    /// Per pixel: the nearest of its sub-samples' distances (infinite: none).
    pub depth: Vec<f32>,
    /// Per pixel: the part of that nearest sub-sample ([`Part::Background`] where none).
    pub part: Vec<u8>,
    /// Per pixel: how many of its sub-samples show the mesh.
    pub coverage: Vec<u8>,
}

impl MeshImage {
    /// Per pixel, how far the room needs tracing: the farthest of its sub-samples' distances
    /// where the mesh covers all of them (nothing behind can show), else infinite.
    pub fn limits(&self) -> Vec<f32> {
        let (w, k) = (self.width, self.samples);
        let gw = w * k;
        (0..self.width * self.height)
            .map(|p| {
                if usize::from(self.coverage[p]) < k * k {
                    return f32::INFINITY;
                }
                let (x, y) = (p % w, p / w);
                let mut far = 0f32;
                for sy in 0..k {
                    for sx in 0..k {
                        far = far.max(self.sub_depth[(y * k + sy) * gw + x * k + sx]);
                    }
                }
                far
            })
            .collect()
    }
}

/// The albedo of a pattern at surface coordinates `(a, b)` (metres): stripes across `a`, checks
/// over both, as [`crate::render::scene::Material::albedo`] does in space.
pub fn pattern_albedo(colour: Colour, pattern: Pattern, a: f64, b: f64) -> Colour {
    match pattern {
        Pattern::Solid => colour,
        Pattern::Stripes { period, colour: c } => {
            if parity(a / period) == 0 {
                colour
            } else {
                c
            }
        }
        Pattern::Checks { size, colour: c } => {
            if parity(a / size) == parity(b / size) {
                colour
            } else {
                c
            }
        }
    }
}

/// Per-vertex unit normals (area-weighted face normals; outward for outward triangles).
pub fn vertex_normals(vertices: &[Joint], triangles: &[[u32; 3]]) -> Vec<Joint> {
    let mut n = vec![Joint::zeros(); vertices.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        let f = (b - a).cross(&(c - a));
        for &i in t {
            n[i as usize] += f;
        }
    }
    for v in &mut n {
        *v = v.try_normalize(1e-20).unwrap_or(Joint::z());
    }
    n
}

/// A triangle ready to fill: its corners in sub-sample coordinates with their distances, and
/// its box of sub-samples (inclusive).
#[derive(Debug, Clone, Copy)]
struct Setup {
    index: u32,
    corners: [[f32; 3]; 3],
    inv_area: f32,
    x: (usize, usize),
    y: (usize, usize),
}

/// Rows of the sub-sample grid per band filled by one task.
const BAND_ROWS: usize = 32;

/// Rasterises `surface` into a `width × height` image with `samples²` sub-samples per pixel.
/// `project` maps a camera-frame point to continuous pixel coordinates (pixel centres at
/// integers), `None` outside the calibrated field of view. Bands of rows are filled in
/// parallel, each drawing the triangles in their order, so the result does not depend on the
/// thread count.
pub fn rasterise(
    surface: &Surface,
    project: impl Fn(&Joint) -> Option<[f64; 2]> + Sync,
    width: usize,
    height: usize,
    samples: usize,
) -> MeshImage {
    let k = samples.max(1);
    let (gw, gh) = (width * k, height * k);
    // Corners in sub-sample coordinates: sub-sample i of the grid sits at pixel
    // (i + 0.5) / k − 0.5, so pixel x is at k·(x + 0.5) − 0.5.
    let kf = k as f64;
    let projected: Vec<Option<[f32; 3]>> = surface
        .vertices
        .par_iter()
        .map(|v| {
            let d = v.norm();
            if d < 0.02 {
                return None;
            }
            let [x, y] = project(v)?;
            Some([
                (kf * (x + 0.5) - 0.5) as f32,
                (kf * (y + 0.5) - 0.5) as f32,
                d as f32,
            ])
        })
        .collect();
    let max_box = (gw * gh / 4) as f32;
    let setups: Vec<Setup> = surface
        .triangles
        .par_iter()
        .enumerate()
        .filter_map(|(ti, t)| {
            let [ia, ib, ic] = t.map(|i| i as usize);
            let (a, b, c) = (projected[ia]?, projected[ib]?, projected[ic]?);
            let (va, vb, vc) = (
                surface.vertices[ia],
                surface.vertices[ib],
                surface.vertices[ic],
            );
            // Facing the optical centre: (0 − a) · n > 0.
            if (vb - va).cross(&(vc - va)).dot(&va) >= 0.0 {
                return None;
            }
            let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            if area.abs() < 1e-12 {
                return None;
            }
            let lo_x = a[0].min(b[0]).min(c[0]).ceil().max(0.0);
            let hi_x = a[0].max(b[0]).max(c[0]).floor().min(gw as f32 - 1.0);
            let lo_y = a[1].min(b[1]).min(c[1]).ceil().max(0.0);
            let hi_y = a[1].max(b[1]).max(c[1]).floor().min(gh as f32 - 1.0);
            if lo_x > hi_x || lo_y > hi_y || (hi_x - lo_x + 1.0) * (hi_y - lo_y + 1.0) > max_box {
                return None;
            }
            Some(Setup {
                index: ti as u32,
                corners: [a, b, c],
                inv_area: 1.0 / area,
                x: (lo_x as usize, hi_x as usize),
                y: (lo_y as usize, hi_y as usize),
            })
        })
        .collect();
    let mut zbuf = vec![f32::INFINITY; gw * gh];
    let mut tri = vec![NONE; gw * gh];
    let mut bary = vec![[0f32; 2]; gw * gh];
    let band = BAND_ROWS * gw;
    zbuf.par_chunks_mut(band)
        .zip(tri.par_chunks_mut(band))
        .zip(bary.par_chunks_mut(band))
        .enumerate()
        .for_each(|(bi, ((zbuf, tri), bary))| {
            let (y0, y1) = (bi * BAND_ROWS, ((bi + 1) * BAND_ROWS).min(gh) - 1);
            for s in setups.iter().filter(|s| s.y.0 <= y1 && s.y.1 >= y0) {
                let [a, b, c] = s.corners;
                // Barycentric weights of b and c are linear in x: stepped along each row.
                let (db, dc) = ((c[1] - a[1]) * s.inv_area, -(b[1] - a[1]) * s.inv_area);
                for y in s.y.0.max(y0)..=s.y.1.min(y1) {
                    let py = y as f32;
                    let row = (y - y0) * gw;
                    let px0 = s.x.0 as f32;
                    let mut wb =
                        ((px0 - a[0]) * (c[1] - a[1]) - (py - a[1]) * (c[0] - a[0])) * s.inv_area;
                    let mut wc =
                        ((b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px0 - a[0])) * s.inv_area;
                    let mut entered = false;
                    for x in s.x.0..=s.x.1 {
                        let (ub, uc) = (wb, wc);
                        wb += db;
                        wc += dc;
                        let wa = 1.0 - ub - uc;
                        if wa < -1e-6 || ub < -1e-6 || uc < -1e-6 {
                            // A triangle's row is one run of samples.
                            if entered {
                                break;
                            }
                            continue;
                        }
                        entered = true;
                        let (wb, wc) = (ub, uc);
                        let z = wa * a[2] + wb * b[2] + wc * c[2];
                        let i = row + x;
                        if z < zbuf[i] {
                            zbuf[i] = z;
                            tri[i] = s.index;
                            bary[i] = [wb, wc];
                        }
                    }
                }
            }
        });
    // Per pixel: coverage and the nearest sub-sample, which is shaded once for the pixel
    // (as multisampling does: the sub-samples only decide coverage and depth).
    let normals = vertex_normals(surface.vertices, surface.triangles);
    let light = surface.light;
    let shade = |t: u32, [wb, wc]: [f32; 2]| -> [f32; 3] {
        let [ia, ib, ic] = surface.triangles[t as usize].map(|v| v as usize);
        let wa = 1.0 - wb - wc;
        let (wa, wb, wc) = (f64::from(wa), f64::from(wb), f64::from(wc));
        let n = (normals[ia] * wa + normals[ib] * wb + normals[ic] * wc)
            .try_normalize(1e-12)
            .unwrap_or(Joint::z());
        let uv = |k: usize| {
            f64::from(surface.pattern_uv[ia][k]) * wa
                + f64::from(surface.pattern_uv[ib][k]) * wb
                + f64::from(surface.pattern_uv[ic][k]) * wc
        };
        let bands = &surface.triangle_bands[t as usize];
        let material = if bands[0].1 == f32::INFINITY {
            bands[0].0
        } else {
            let c = surface.band_coord[ia] * wa as f32
                + surface.band_coord[ib] * wb as f32
                + surface.band_coord[ic] * wc as f32;
            bands.iter().find(|b| c < b.1).map_or(bands[2].0, |b| b.0)
        };
        let (base, pattern) = surface.materials[material as usize];
        let albedo = pattern_albedo(base, pattern, uv(0), uv(1));
        let lambert = n.dot(&light).max(0.0) as f32;
        let amount = surface.ambient + (1.0 - surface.ambient) * lambert;
        [albedo[0] * amount, albedo[1] * amount, albedo[2] * amount]
    };
    let mut depth = vec![f32::INFINITY; width * height];
    let mut part = vec![Part::Background as u8; width * height];
    let mut coverage = vec![0u8; width * height];
    let mut colour = vec![[0f32; 3]; width * height];
    depth
        .par_chunks_mut(width)
        .zip(part.par_chunks_mut(width))
        .zip(coverage.par_chunks_mut(width))
        .zip(colour.par_chunks_mut(width))
        .enumerate()
        .for_each(|(y, (((depth, part), coverage), colour))| {
            for x in 0..width {
                let mut nearest = None;
                for sy in 0..k {
                    for sx in 0..k {
                        let i = (y * k + sy) * gw + x * k + sx;
                        if tri[i] == NONE {
                            continue;
                        }
                        coverage[x] += 1;
                        if zbuf[i] < depth[x] {
                            depth[x] = zbuf[i];
                            nearest = Some(i);
                        }
                    }
                }
                if let Some(i) = nearest {
                    part[x] = surface.triangle_part[tri[i] as usize] as u8;
                    colour[x] = shade(tri[i], bary[i]);
                }
            }
        });
    MeshImage {
        width,
        height,
        samples: k,
        sub_depth: zbuf,
        colour,
        depth,
        part,
        coverage,
    }
}

/// sRGB byte → linear value.
fn linear_table() -> &'static [f32; 256] {
    static TABLE: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|i| {
            let v = i as f32 / 255.0;
            if v <= 0.040_45 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        })
    })
}

/// Draws `mesh` over the ray-cast `room` (same size): at each pixel inside the field of view
/// (`inside`), each sub-sample shows the mesh where it is nearer than the room's surface at the
/// pixel, else the room; the pixel's colour is their mean in linear light. The pixel's part
/// and distance become the mesh's where at least half of its sub-samples show it nearer.
pub fn composite(room: &mut Rendered, mesh: &MeshImage, inside: impl Fn(usize) -> bool) {
    let (w, h, k) = (mesh.width, mesh.height, mesh.samples);
    assert_eq!(
        (room.width, room.height),
        (w, h),
        "composite of unequal sizes"
    );
    let lin = linear_table();
    let srgb = srgb_table();
    let gw = w * k;
    let share = 1.0 / (k * k) as f32;
    for y in 0..h {
        for x in 0..w {
            let p = y * w + x;
            if mesh.coverage[p] == 0 || !inside(p) {
                continue;
            }
            let room_d = if room.depth[p] > 0.0 {
                room.depth[p]
            } else {
                f32::INFINITY
            };
            let rc = [0, 1, 2].map(|c| lin[room.rgb[3 * p + c] as usize]);
            let mut sum = [0f32; 3];
            let mut nearer = 0;
            for sy in 0..k {
                for sx in 0..k {
                    let i = (y * k + sy) * gw + x * k + sx;
                    let c = if mesh.sub_depth[i] < room_d {
                        nearer += 1;
                        mesh.colour[p]
                    } else {
                        rc
                    };
                    for (s, v) in sum.iter_mut().zip(c) {
                        *s += v;
                    }
                }
            }
            if nearer == 0 {
                continue;
            }
            for (out, v) in room.rgb[3 * p..3 * p + 3].iter_mut().zip(sum) {
                *out = srgb_lookup(srgb, v * share);
            }
            if 2 * nearer >= k * k && mesh.depth[p] < room_d {
                room.part[p] = mesh.part[p];
                room.depth[p] = mesh.depth[p];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square of two triangles facing the camera at 1 m, seen through a pinhole of focal
    /// length 100 px centred on a 64² image: it covers exactly the pixels the square's corners
    /// project around, at 1 m, its part and its colour lit head-on.
    #[test]
    fn a_square_facing_the_camera_fills_its_projection() {
        let v = [
            Joint::new(-0.1, -0.1, 1.0),
            Joint::new(0.1, -0.1, 1.0),
            Joint::new(0.1, 0.1, 1.0),
            Joint::new(-0.1, 0.1, 1.0),
        ];
        // Counter-clockwise seen from the camera (at the origin, looking along +z, y down):
        // the normal must point towards −z.
        let tris = [[0u32, 2, 1], [0, 3, 2]];
        assert!((v[2] - v[0]).cross(&(v[1] - v[0])).z < 0.0);
        let surface = Surface {
            vertices: &v,
            triangles: &tris,
            triangle_part: &[Part::Torso, Part::Torso],
            triangle_bands: &[[(0, f32::INFINITY); 3]; 2],
            band_coord: &[f32::NAN; 4],
            materials: &[([0.5, 0.25, 1.0], Pattern::Solid)],
            pattern_uv: &[[0.0; 2]; 4],
            light: -Joint::z(),
            ambient: 0.2,
        };
        let project = |p: &Joint| Some([31.5 + 100.0 * p.x / p.z, 31.5 + 100.0 * p.y / p.z]);
        let img = rasterise(&surface, project, 64, 64, 1);
        // Corners at 31.5 ± 10: pixel centres 22..=41 inside.
        for y in 0..64 {
            for x in 0..64 {
                let p = y * 64 + x;
                let want = (22..=41).contains(&x) && (22..=41).contains(&y);
                assert_eq!(img.coverage[p] > 0, want, "pixel ({x}, {y})");
                if want {
                    assert_eq!(img.part[p], Part::Torso as u8);
                    // Depth interpolated between corner distances √1.02 and 1 (centre 1 m).
                    assert!((1.0..=1.0101).contains(&img.depth[p]), "{}", img.depth[p]);
                    let c = img.colour[p];
                    assert!(
                        (c[0] - 0.5).abs() < 1e-4 && (c[2] - 1.0).abs() < 1e-4,
                        "{c:?}"
                    );
                }
            }
        }
        // Seen from behind (winding reversed) nothing is drawn.
        let back = [[0u32, 1, 2], [0, 2, 3]];
        let img = rasterise(
            &Surface {
                triangles: &back,
                ..surface
            },
            project,
            64,
            64,
            2,
        );
        assert!(img.coverage.iter().all(|&c| c == 0));
    }

    /// A cut along the vertices' coordinate is made per pixel: 0 at the square's left edge, 1
    /// at its right, bands (red below 0.5, green above) split it down the middle.
    #[test]
    fn bands_cut_a_triangle_per_pixel_along_the_coordinate() {
        let v = [
            Joint::new(-0.1, -0.1, 1.0),
            Joint::new(0.1, -0.1, 1.0),
            Joint::new(0.1, 0.1, 1.0),
            Joint::new(-0.1, 0.1, 1.0),
        ];
        let bands = [(0, 0.5), (1, f32::INFINITY), (1, f32::INFINITY)];
        let surface = Surface {
            vertices: &v,
            triangles: &[[0, 2, 1], [0, 3, 2]],
            triangle_part: &[Part::Torso, Part::Torso],
            triangle_bands: &[bands, bands],
            band_coord: &[0.0, 1.0, 1.0, 0.0],
            materials: &[
                ([1.0, 0.0, 0.0], Pattern::Solid),
                ([0.0, 1.0, 0.0], Pattern::Solid),
            ],
            pattern_uv: &[[0.0; 2]; 4],
            light: -Joint::z(),
            ambient: 1.0,
        };
        let project = |p: &Joint| Some([31.5 + 100.0 * p.x / p.z, 31.5 + 100.0 * p.y / p.z]);
        let img = rasterise(&surface, project, 64, 64, 1);
        for y in 22..=41 {
            for x in 22..=41 {
                let c = img.colour[y * 64 + x];
                // Pixel centre x is at coordinate (x − 21.5) / 20.
                let want = if (x as f32 - 21.5) / 20.0 < 0.5 { 0 } else { 1 };
                assert_eq!(c[want], 1.0, "pixel ({x}, {y}): {c:?}");
                assert_eq!(c[1 - want], 0.0, "pixel ({x}, {y}): {c:?}");
            }
        }
    }

    /// Nearer triangles win the depth test whatever the drawing order; the composite shows
    /// the mesh only where it is nearer than the room.
    #[test]
    fn the_depth_test_keeps_the_nearest_surface_and_the_room_in_front_hides_the_mesh() {
        let quad = |z: f64| {
            [
                Joint::new(-0.1 * z, -0.1 * z, z),
                Joint::new(0.1 * z, -0.1 * z, z),
                Joint::new(0.1 * z, 0.1 * z, z),
                Joint::new(-0.1 * z, 0.1 * z, z),
            ]
        };
        let mut v = quad(2.0).to_vec();
        v.extend(quad(1.0));
        let tris = [[0u32, 2, 1], [0, 3, 2], [4, 6, 5], [4, 7, 6]];
        let surface = Surface {
            vertices: &v,
            triangles: &tris,
            triangle_part: &[Part::Torso, Part::Torso, Part::Head, Part::Head],
            triangle_bands: &[
                [(0, f32::INFINITY); 3],
                [(0, f32::INFINITY); 3],
                [(1, f32::INFINITY); 3],
                [(1, f32::INFINITY); 3],
            ],
            band_coord: &[f32::NAN; 8],
            materials: &[
                ([1.0, 0.0, 0.0], Pattern::Solid),
                ([0.0, 1.0, 0.0], Pattern::Solid),
            ],
            pattern_uv: &[[0.0; 2]; 8],
            light: -Joint::z(),
            ambient: 1.0,
        };
        let project = |p: &Joint| Some([15.5 + 50.0 * p.x / p.z, 15.5 + 50.0 * p.y / p.z]);
        let img = rasterise(&surface, project, 32, 32, 1);
        let centre = 16 * 32 + 16;
        assert_eq!(img.part[centre], Part::Head as u8);
        assert!((img.depth[centre] - 1.0).abs() < 0.01);
        // A room wall at 0.5 m in the left half, at 3 m in the right half.
        let mut room = Rendered {
            width: 32,
            height: 32,
            rgb: vec![0; 3 * 32 * 32],
            part: vec![Part::Scene as u8; 32 * 32],
            depth: (0..32 * 32)
                .map(|p| if p % 32 < 16 { 0.5 } else { 3.0 })
                .collect(),
            supersampled: 0.0,
        };
        composite(&mut room, &img, |_| true);
        let (left, right) = (16 * 32 + 12, 16 * 32 + 18);
        assert_eq!(room.part[left], Part::Scene as u8);
        assert_eq!(&room.rgb[3 * left..3 * left + 3], &[0, 0, 0]);
        assert_eq!(room.part[right], Part::Head as u8);
        assert_eq!(&room.rgb[3 * right..3 * right + 3], &[0, 255, 0]);
    }
}
