//! The ray caster: rays precomputed per camera and image size, binned into 8×8-pixel tiles
//! whose ray cones cull the shapes a tile can see; nearest hit, Lambert + ambient shading,
//! one shadow ray per sample.
//!
//! Anti-aliasing is adaptive: every pixel first traces the ray through its centre; only pixels
//! whose 4-neighbours show another object, or a colour more than [`EDGE_LEVELS`] sRGB
//! levels away, trace their k×k sub-pixel rays. Elsewhere the k×k average would equal the
//! centre sample up to shading gradients well below one output level, so the picture matches
//! full supersampling at edges and costs about one ray per pixel in flat regions.

use egomocap_geometry::FisheyeCamera;
use egomocap_skeleton::Joint;
use rayon::prelude::*;

use super::primitives::{closest_on_segment, Hit};
use super::scene::{Scene, ShadowGrid};
use crate::appearance::Pattern;

/// Tile side in pixels: small tiles give narrow cones, so few shapes per tile.
const TILE: usize = 8;

/// Pixels whose neighbours differ by more than this many sRGB levels in any channel are
/// supersampled.
pub const EDGE_LEVELS: u8 = 10;

/// Pixel id of a centre ray outside the field of view.
const OUTSIDE: u32 = u32::MAX;
/// Pixel id of a centre ray that hits nothing.
const NOTHING: u32 = u32::MAX - 1;

/// Tiles per side of a group: a group's cone culls the scene once for its 4×4 tiles.
const GROUP: usize = 4;

/// A tile: its cone of rays (axis, cosine of the half-angle), its pixel indices and its group.
#[derive(Debug, Clone)]
struct Tile {
    axis: Joint,
    cos_half: f64,
    pixels: Vec<usize>,
    group: usize,
}

/// A cone of rays from the optical centre (unit axis, cosine of the half-angle).
#[derive(Debug, Clone, Copy)]
struct Cone {
    axis: Joint,
    cos_half: f64,
}

/// Camera rays for one image size and anti-aliasing level, grouped in tiles.
#[derive(Debug, Clone)]
pub struct RayTable {
    pub width: usize,
    pub height: usize,
    /// Sub-samples per pixel (k×k).
    pub samples: usize,
    /// The ray through each pixel's centre; `None` outside the calibrated field of view.
    centre: Vec<Option<Joint>>,
    /// Whether each pixel's centre ray exists (a byte per pixel: camera effects ask for every
    /// pixel of every frame, and `centre` holds 32 bytes per pixel).
    seen: Vec<bool>,
    /// `sub[pixel][sample]`, the k×k sub-pixel rays (empty when k = 1).
    sub: Vec<Vec<Option<Joint>>>,
    tiles: Vec<Tile>,
    /// Cones around groups of tiles, the first level of culling.
    groups: Vec<Cone>,
    /// Per band of `TILE` image rows: the range of its tiles in `tiles`.
    bands: Vec<std::ops::Range<usize>>,
}

impl RayTable {
    /// Rays of every pixel of `camera`'s image, `samples × samples` per pixel.
    pub fn new<C: FisheyeCamera + Sync>(camera: &C, samples: usize) -> Self {
        let (w, h) = camera.image_size();
        Self::from_fn(w as usize, h as usize, samples, |x, y| {
            camera
                .pixel_to_ray(egomocap_geometry::Pixel::new(x, y))
                .ok()
                .filter(|r| camera.sees_direction(*r))
        })
    }

    /// Rays of a `w × h` image from any pixel → ray map: `ray(x, y)` takes continuous pixel
    /// coordinates (pixel centres at integers) and returns a unit direction in the camera frame,
    /// or `None` where the image sees nothing. Used for fisheye images ([`RayTable::new`]) and
    /// for undistorted tangent-plane crops, which are rendered directly through their own rays.
    pub fn from_fn(
        w: usize,
        h: usize,
        samples: usize,
        ray: impl Fn(f64, f64) -> Option<Joint> + Sync,
    ) -> Self {
        let s = samples.max(1);
        let centre: Vec<Option<Joint>> = (0..w * h)
            .into_par_iter()
            .map(|i| ray((i % w) as f64, (i / w) as f64))
            .collect();
        let sub: Vec<Vec<Option<Joint>>> = if s == 1 {
            vec![Vec::new(); w * h]
        } else {
            (0..w * h)
                .into_par_iter()
                .map(|i| {
                    let (x, y) = ((i % w) as f64, (i / w) as f64);
                    (0..s * s)
                        .map(|k| {
                            ray(
                                x + ((k % s) as f64 + 0.5) / s as f64 - 0.5,
                                y + ((k / s) as f64 + 0.5) / s as f64 - 0.5,
                            )
                        })
                        .collect()
                })
                .collect()
        };
        let mut tiles = Vec::new();
        let mut bands = Vec::new();
        let groups_x = w.div_ceil(TILE * GROUP);
        for ty in (0..h).step_by(TILE) {
            let first = tiles.len();
            for tx in (0..w).step_by(TILE) {
                let pixels: Vec<usize> = (ty..(ty + TILE).min(h))
                    .flat_map(|y| (tx..(tx + TILE).min(w)).map(move |x| y * w + x))
                    .collect();
                let dirs: Vec<Joint> = pixels
                    .iter()
                    .flat_map(|&p| centre[p].iter().chain(sub[p].iter().flatten()).copied())
                    .collect();
                if dirs.is_empty() {
                    continue;
                }
                let axis = dirs.iter().sum::<Joint>().normalize();
                let cos_half = dirs.iter().map(|d| d.dot(&axis)).fold(1.0f64, f64::min);
                tiles.push(Tile {
                    axis,
                    cos_half,
                    pixels,
                    group: ty / (TILE * GROUP) * groups_x + tx / (TILE * GROUP),
                });
            }
            bands.push(first..tiles.len());
        }
        let groups = (0..groups_x * h.div_ceil(TILE * GROUP))
            .map(|g| {
                let members: Vec<&Tile> = tiles.iter().filter(|t| t.group == g).collect();
                let sum: Joint = members.iter().map(|t| t.axis).sum();
                let axis = sum.try_normalize(1e-12).unwrap_or(Joint::z());
                // Half-angle: the farthest member axis plus that member's own half-angle.
                let half = members
                    .iter()
                    .map(|t| {
                        t.axis.dot(&axis).clamp(-1.0, 1.0).acos()
                            + t.cos_half.clamp(-1.0, 1.0).acos()
                    })
                    .fold(0.0f64, f64::max);
                Cone {
                    axis,
                    cos_half: half.min(std::f64::consts::PI).cos(),
                }
            })
            .collect();
        RayTable {
            width: w,
            height: h,
            samples: s,
            seen: centre.iter().map(Option::is_some).collect(),
            centre,
            sub,
            tiles,
            groups,
            bands,
        }
    }
}

impl RayTable {
    /// Whether pixel `p` (row-major index) lies inside the calibrated field of view.
    pub fn inside(&self, p: usize) -> bool {
        self.seen.get(p).copied().unwrap_or(false)
    }

    /// The field's half-angle: the widest angle (radians) between the optical axis (+z) and
    /// a pixel's centre ray, 0 for a table that sees nothing.
    pub fn widest_angle(&self) -> f64 {
        self.centre
            .iter()
            .flatten()
            .map(|r| r.z.clamp(-1.0, 1.0).acos())
            .fold(0.0, f64::max)
    }

    /// The ray through pixel `p`'s centre (row-major index); `None` outside the field of view.
    pub fn centre_ray(&self, p: usize) -> Option<Joint> {
        self.centre.get(p).copied().flatten()
    }
}

/// A rendered frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    pub width: usize,
    pub height: usize,
    /// RGB, 8 bit, row-major.
    pub rgb: Vec<u8>,
    /// Part label at each pixel's centre.
    pub part: Vec<u8>,
    /// Distance to the optical centre along each pixel's centre ray, metres (0 = nothing).
    pub depth: Vec<f32>,
    /// Share of pixels that traced their sub-pixel rays (edges).
    pub supersampled: f32,
}

/// Whether a shape's bounding sphere can meet a tile's cone of rays from the origin: the angle
/// between the sphere's centre and the axis is at most the cone's half-angle plus the sphere's
/// angular radius (compared through cosines, no inverse trigonometry).
fn in_cone(centre: &Joint, radius: f64, axis: &Joint, cos_half: f64) -> bool {
    let d = centre.norm();
    if d <= radius {
        return true;
    }
    widened_cos(cos_half, radius / d).is_none_or(|limit| centre.dot(axis) / d >= limit)
}

/// The cosine of a cone's half-angle widened by an angular radius given by its sine,
/// cos(half + asin(sin_grow)), without inverse trigonometry; `None` when the sum reaches π and
/// every direction is inside (below π the cosine decreases monotonically).
fn widened_cos(cos_half: f64, sin_grow: f64) -> Option<f64> {
    let cos_half = cos_half.clamp(-1.0, 1.0);
    let sin_half = (1.0 - cos_half * cos_half).sqrt();
    let cos_grow = (1.0 - sin_grow * sin_grow).sqrt();
    (cos_half > -cos_grow).then_some(cos_half * cos_grow - sin_half * sin_grow)
}

/// Whether a capsule (segment a–b, `radius`) can meet a cone of rays from the origin: the
/// smallest angle between the axis and a direction to the segment, less the capsule's angular
/// radius seen from the segment's nearest point, is at most the cone's half-angle. Conservative
/// (a capsule point's direction is within that angular radius of a segment point's), and far
/// tighter than a bounding sphere for a long, thin shape.
fn capsule_in_cone(a: &Joint, b: &Joint, radius: f64, axis: &Joint, cos_half: f64) -> bool {
    let nearest = closest_on_segment(&Joint::zeros(), a, b).norm();
    if nearest <= radius {
        return true;
    }
    let Some(cos_limit) = widened_cos(cos_half, radius / nearest) else {
        return true;
    };
    // The direction to the segment closest to the axis, as the largest cosine.
    let (pa, pb) = (a.normalize(), b.normalize());
    let mut closest = pa.dot(axis).max(pb.dot(axis));
    // Inside the arc from â to b̂ it is the axis projected onto the arc's plane, when that
    // lies between the ends.
    if let Some(n) = pa.cross(&pb).try_normalize(1e-12) {
        if let Some(c) = (axis - n * axis.dot(&n)).try_normalize(1e-12) {
            if pa.cross(&c).dot(&n) >= 0.0 && c.cross(&pb).dot(&n) >= 0.0 {
                closest = closest.max(c.dot(axis));
            }
        }
    }
    closest >= cos_limit
}

/// A shape a tile's rays may hit: the lower bound of its hit distance, its index, and its
/// bounding sphere (`None` for unbounded shapes).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    near: f64,
    index: usize,
    sphere: Option<Bound>,
}

/// A candidate's bounding sphere with the terms every ray's test reuses.
#[derive(Debug, Clone, Copy)]
struct Bound {
    centre: Joint,
    /// |centre|², metres².
    centre2: f64,
    radius: f64,
    /// radius², metres².
    radius2: f64,
}

/// The nearest hit of a camera ray among `candidates`, sorted by their lower bounds. A ray
/// first meets each bounding sphere (a few multiplications), and the exact intersection runs
/// only when the sphere is hit nearer than the best hit so far.
/// Only hits nearer than `limit` (metres) count.
fn nearest_hit(
    scene: &Scene,
    dir: &Joint,
    candidates: &[Candidate],
    limit: f64,
) -> Option<(Hit, usize)> {
    let origin = Joint::zeros();
    let mut best: Option<(Hit, usize)> = None;
    for c in candidates {
        let best_t = best.map_or(limit, |(b, _)| b.t);
        if c.near > best_t {
            break;
        }
        if let Some(b) = c.sphere {
            // `radius` is exactly √radius² (a square root of a rounded square is the number).
            let along = b.centre.dot(dir);
            let miss2 = b.centre2 - along * along;
            if miss2 > b.radius2
                || along + b.radius < 0.0
                || along - (b.radius2 - miss2).sqrt() > best_t
            {
                continue;
            }
        }
        if let Some(h) = scene.objects[c.index].shape.intersect(&origin, dir) {
            if h.t < limit && best.is_none_or(|(b, j)| h.t < b.t || (h.t == b.t && c.index < j)) {
                best = Some((h, c.index));
            }
        }
    }
    best
}

/// How the light reached a traced sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Light {
    /// Facing the light, nothing in between.
    Lit,
    /// Facing the light behind a shadow caster.
    Shadowed,
    /// Facing away from the light (no shadow ray traced), or nothing hit.
    Away,
}

/// One traced sample: linear colour, object index, distance and how it was lit.
#[derive(Debug, Clone, Copy)]
struct Sample {
    colour: [f32; 3],
    object: usize,
    t: f64,
    light: Light,
}

/// One traced ray (`None` = nothing hit).
fn shade(
    scene: &Scene,
    shadows: &ShadowGrid,
    dir: &Joint,
    candidates: &[Candidate],
    limit: f64,
) -> Option<Sample> {
    let (hit, i) = nearest_hit(scene, dir, candidates, limit)?;
    Some(lit_sample(scene, shadows, dir, hit, i, None))
}

/// A sub-pixel ray of a pixel whose centre and 4-neighbour centre rays all hit `object`: it
/// meets only that object's surface (a surface the five rays around it all hit also covers
/// the rays between them, up to features thinner than a pixel, which the centre rays miss
/// anyway). `shadow`: the shadow state the five agree on, reused instead of a shadow ray.
/// Falls back to the full trace if the ray misses the object after all.
fn shade_on(
    scene: &Scene,
    shadows: &ShadowGrid,
    dir: &Joint,
    candidates: &[Candidate],
    object: usize,
    shadow: Option<bool>,
) -> Option<Sample> {
    match scene.objects[object].shape.intersect(&Joint::zeros(), dir) {
        Some(hit) => Some(lit_sample(scene, shadows, dir, hit, object, shadow)),
        None => shade(scene, shadows, dir, candidates, f64::INFINITY),
    }
}

/// Lambert + ambient shading of a hit on object `i`; `shadow` known beforehand or traced.
fn lit_sample(
    scene: &Scene,
    shadows: &ShadowGrid,
    dir: &Joint,
    hit: Hit,
    i: usize,
    shadow: Option<bool>,
) -> Sample {
    let obj = &scene.objects[i];
    let point = dir * hit.t;
    let albedo = obj.material.albedo(&point);
    let lambert = hit.normal.dot(&scene.light).max(0.0) as f32;
    let (lit, light) = if lambert > 0.0 {
        let dark = shadow
            .unwrap_or_else(|| shadows.in_shadow_except(scene, &(point + hit.normal * 1e-4), i));
        if dark {
            (0.0, Light::Shadowed)
        } else {
            (lambert, Light::Lit)
        }
    } else {
        (0.0, Light::Away)
    };
    let amount = scene.ambient + (1.0 - scene.ambient) * lit;
    Sample {
        colour: [albedo[0] * amount, albedo[1] * amount, albedo[2] * amount],
        object: i,
        t: hit.t,
        light,
    }
}

/// The nearest distance at which a ray of a tile's cone can hit an unbounded plane from the
/// origin, `None` when no ray can. A ray hits it only when it heads towards the plane
/// (`normal · dir` has the sign of `normal · point`) and then at `|normal · point| /
/// |normal · dir|`; the largest `|normal · dir|` over the cone is `cos(angle(normal, axis) − half)`.
fn plane_near(shape: &super::primitives::Shape, tile: Cone) -> Option<f64> {
    let super::primitives::Shape::Plane { point, normal } = shape else {
        return Some(f64::NEG_INFINITY);
    };
    let side = normal.dot(point);
    let n = if side >= 0.0 { *normal } else { -normal };
    let ang = n.dot(&tile.axis).clamp(-1.0, 1.0).acos();
    let half = tile.cos_half.clamp(-1.0, 1.0).acos();
    let closest = (ang - half).max(0.0);
    (closest < std::f64::consts::FRAC_PI_2).then(|| side.abs() / closest.cos() - 1e-9)
}

/// Shapes a cone's rays can meet among `from` (indices into the scene), nearest first, each
/// with the distance below which it cannot be hit (a ray stops once its hit is nearer).
fn cone_candidates(
    scene: &Scene,
    bounds: &[Option<(Joint, f64)>],
    capsules: &[Option<(Joint, Joint, f64)>],
    cone: Cone,
    from: impl Iterator<Item = usize>,
) -> Vec<Candidate> {
    let seen = |index: usize, c: &Joint, r: f64| {
        in_cone(c, r, &cone.axis, cone.cos_half)
            && match capsules[index] {
                // Only where the capsule is clearly tighter than the sphere (its test costs
                // a few square roots and cross products more).
                Some((a, b, rad)) if rad < 0.7 * r => {
                    capsule_in_cone(&a, &b, rad, &cone.axis, cone.cos_half)
                }
                _ => true,
            }
    };
    let mut c: Vec<Candidate> = from
        .filter_map(|index| match &bounds[index] {
            None => plane_near(&scene.objects[index].shape, cone).map(|near| Candidate {
                near,
                index,
                sphere: None,
            }),
            Some((c, r)) => seen(index, c, *r).then(|| Candidate {
                near: c.norm() - r,
                index,
                sphere: Some(Bound {
                    centre: *c,
                    centre2: c.norm_squared(),
                    radius: *r,
                    radius2: r * r,
                }),
            }),
        })
        .collect();
    c.sort_by(|a, b| a.near.total_cmp(&b.near).then(a.index.cmp(&b.index)));
    c
}

/// Renders `scene` with the rays of `table`.
pub fn render(scene: &Scene, table: &RayTable) -> Rendered {
    render_with(scene, table, Refine::Edges, None)
}

/// Renders `scene` with the rays of `table`, each pixel `p` only nearer than `limits[p]`
/// (metres; infinite = everything): a pixel whose centre ray hits nothing nearer shows
/// nothing (black, part 0, depth 0) and is not supersampled. For a surface drawn in front of
/// the scene afterwards (the mesh body) that covers such pixels whole.
pub fn render_behind(scene: &Scene, table: &RayTable, limits: &[f32]) -> Rendered {
    render_with(scene, table, Refine::Edges, Some(limits))
}

/// Which pixels trace their sub-pixel rays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Refine {
    /// Pixels at object or colour edges (the renderer).
    Edges,
    /// Every pixel (full supersampling, the reference the adaptive renderer is tested against).
    #[cfg_attr(not(test), allow(dead_code))]
    All,
}

fn render_with(
    scene: &Scene,
    table: &RayTable,
    refine: Refine,
    limits: Option<&[f32]>,
) -> Rendered {
    let limit = |p: usize| limits.map_or(f64::INFINITY, |l| f64::from(l[p]));
    let (w, h) = (table.width, table.height);
    let n = w * h;
    let shadows = ShadowGrid::new(scene);
    let srgb_table = srgb_table();
    let bounds: Vec<Option<(Joint, f64)>> =
        scene.objects.iter().map(|o| o.shape.bounds()).collect();
    let capsules: Vec<Option<(Joint, Joint, f64)>> = scene
        .objects
        .iter()
        .map(|o| o.shape.bounding_capsule())
        .collect();
    // Two levels of culling: groups of tiles against the whole scene, tiles against their
    // group's list.
    let group_candidates: Vec<Vec<Candidate>> = table
        .groups
        .par_iter()
        .map(|g| cone_candidates(scene, &bounds, &capsules, *g, 0..scene.seen()))
        .collect();
    let candidates: Vec<Vec<Candidate>> = table
        .tiles
        .par_iter()
        .map(|t| {
            let cone = Cone {
                axis: t.axis,
                cos_half: t.cos_half,
            };
            let from = group_candidates[t.group].iter().map(|c| c.index);
            cone_candidates(scene, &bounds, &capsules, cone, from)
        })
        .collect();
    let mut out = Rendered {
        width: w,
        height: h,
        rgb: vec![0; 3 * n],
        part: vec![0; n],
        depth: vec![0.0; n],
        supersampled: 0.0,
    };
    let mut id = vec![OUTSIDE; n];
    let mut light = vec![Light::Away; n];
    let band_len = TILE * w;
    // Pass 1: the centre ray of every pixel, band by band straight into the buffers.
    out.rgb
        .par_chunks_mut(3 * band_len)
        .zip(out.part.par_chunks_mut(band_len))
        .zip(out.depth.par_chunks_mut(band_len))
        .zip(id.par_chunks_mut(band_len))
        .zip(light.par_chunks_mut(band_len))
        .zip(&table.bands)
        .enumerate()
        .for_each(|(b, (((((rgb, part), depth), id), light), tiles))| {
            let base = b * band_len;
            for t in tiles.clone() {
                for &p in &table.tiles[t].pixels {
                    let Some(dir) = &table.centre[p] else {
                        continue;
                    };
                    let q = p - base;
                    match shade(scene, &shadows, dir, &candidates[t], limit(p)) {
                        None => id[q] = NOTHING,
                        Some(s) => {
                            id[q] = s.object as u32;
                            light[q] = s.light;
                            rgb[3 * q..3 * q + 3].copy_from_slice(&srgb3(srgb_table, s.colour));
                            part[q] = scene.objects[s.object].part as u8;
                            depth[q] = s.t as f32;
                        }
                    }
                }
            }
        });
    if table.samples == 1 {
        return out;
    }
    // Pass 2: supersample the pixels at object or colour edges. Each link between
    // 4-neighbours is compared once: bit 0 = an edge (colours differ, or the objects differ
    // and look different), bit 1 = they show different objects. `right[p]` links p and p + 1,
    // `down[p]` p and p + w.
    let centre_rgb = &out.rgb;
    // Band by band and row by row, no division per pixel: a row's right links compare it with
    // itself shifted by a pixel, a band's down links compare it with itself a row further.
    let mut right = vec![0u8; n];
    right
        .par_chunks_mut(band_len)
        .enumerate()
        .for_each(|(b, band)| {
            let mut scratch = Vec::new();
            for (r, row) in band.chunks_mut(w).enumerate() {
                let s = b * band_len + r * w;
                links_between(
                    scene,
                    [
                        &centre_rgb[3 * s..3 * (s + w - 1)],
                        &centre_rgb[3 * (s + 1)..3 * (s + w)],
                    ],
                    [&id[s..s + w - 1], &id[s + 1..s + w]],
                    &mut row[..w - 1],
                    &mut scratch,
                );
            }
        });
    let mut down = vec![0u8; n];
    down[..n - w]
        .par_chunks_mut(band_len)
        .enumerate()
        .for_each(|(b, band)| {
            let (s, len) = (b * band_len, band.len());
            links_between(
                scene,
                [
                    &centre_rgb[3 * s..3 * (s + len)],
                    &centre_rgb[3 * (s + w)..3 * (s + w + len)],
                ],
                [&id[s..s + len], &id[s + w..s + w + len]],
                band,
                &mut Vec::new(),
            );
        });
    // The links of each pixel to its 4-neighbours, OR-ed (an edge that only meets a pixel
    // diagonally also meets one of its 4-neighbours, so the cross finds it).
    let mut cross = vec![0u8; n];
    cross
        .par_chunks_mut(band_len)
        .enumerate()
        .for_each(|(b, band)| {
            for (r, row) in band.chunks_mut(w).enumerate() {
                let s = b * band_len + r * w;
                // Its own right and down links, its left neighbour's right link, and the down
                // link of the pixel above.
                for ((c, own_right), own_down) in
                    row.iter_mut().zip(&right[s..s + w]).zip(&down[s..s + w])
                {
                    *c = own_right | own_down;
                }
                for (c, left_right) in row[1..].iter_mut().zip(&right[s..s + w - 1]) {
                    *c |= left_right;
                }
                if s >= w {
                    for (c, above_down) in row.iter_mut().zip(&down[s - w..s]) {
                        *c |= above_down;
                    }
                }
            }
        });
    let neighbours = |p: usize| {
        let (x, y) = (p % w, p / w);
        [
            (x > 0).then(|| p - 1),
            (x + 1 < w).then(|| p + 1),
            (y > 0).then(|| p - w),
            (y + 1 < h).then(|| p + w),
        ]
    };
    let mut rgb = std::mem::take(&mut out.rgb);
    let refined: usize = rgb
        .par_chunks_mut(3 * band_len)
        .zip(&table.bands)
        .enumerate()
        .map(|(b, (rgb, tiles))| {
            let base = b * band_len;
            let mut count = 0;
            for t in tiles.clone() {
                for &p in &table.tiles[t].pixels {
                    let l = cross[p];
                    if (refine == Refine::Edges && l & 1 == 0)
                        || (id[p] == NOTHING && limit(p) < f64::INFINITY)
                    {
                        continue;
                    }
                    // A colour edge inside one object (textures, shadows): its sub-samples
                    // need only that object, and the shadow state if the five centre rays
                    // agree on it.
                    let within =
                        (refine == Refine::Edges && l & 2 == 0 && id[p] < NOTHING).then(|| {
                            let mut states = neighbours(p).into_iter().flatten().map(|q| light[q]);
                            let shadow = match light[p] {
                                Light::Lit if states.all(|s| s == Light::Lit) => Some(false),
                                Light::Shadowed if states.all(|s| s == Light::Shadowed) => {
                                    Some(true)
                                }
                                _ => None,
                            };
                            (id[p] as usize, shadow)
                        });
                    let rays = &table.sub[p];
                    let mut acc = [0.0f32; 3];
                    for dir in rays.iter().flatten() {
                        let sample = match within {
                            Some((object, shadow)) => {
                                shade_on(scene, &shadows, dir, &candidates[t], object, shadow)
                            }
                            None => shade(scene, &shadows, dir, &candidates[t], f64::INFINITY),
                        };
                        if let Some(s) = sample {
                            for (a, c) in acc.iter_mut().zip(s.colour) {
                                *a += c;
                            }
                        }
                    }
                    let inv = 1.0 / rays.len().max(1) as f32;
                    let q = p - base;
                    rgb[3 * q..3 * q + 3].copy_from_slice(&srgb3(
                        srgb_table,
                        [acc[0] * inv, acc[1] * inv, acc[2] * inv],
                    ));
                    count += 1;
                }
            }
            count
        })
        .sum();
    out.rgb = rgb;
    out.supersampled = refined as f32 / n.max(1) as f32;
    out
}

/// The links between the i-th centre rays of two runs of pixels A and B, for every i below
/// `out.len()`: `rgb[0]` / `id[0]` hold A's sRGB bytes and objects, `rgb[1]` / `id[1]` B's.
/// Bit 0 of `out[i]` = an edge (a channel differs by more than [`EDGE_LEVELS`], or the two
/// show different objects that look different), bit 1 = they show different objects. The
/// colour test runs over the runs' bytes first (into `scratch`), a loop the compiler
/// vectorises.
fn links_between(
    scene: &Scene,
    rgb: [&[u8]; 2],
    id: [&[u32]; 2],
    out: &mut [u8],
    scratch: &mut Vec<u8>,
) {
    let m = out.len();
    let (rgb_a, rgb_b) = (&rgb[0][..3 * m], &rgb[1][..3 * m]);
    scratch.clear();
    scratch.extend(
        rgb_a
            .iter()
            .zip(rgb_b)
            .map(|(a, b)| u8::from(a.abs_diff(*b) > EDGE_LEVELS)),
    );
    let objects = id[0][..m].iter().zip(&id[1][..m]);
    for ((l, e), (a, b)) in out.iter_mut().zip(scratch.chunks_exact(3)).zip(objects) {
        let colour_edge = e[0] | e[1] | e[2];
        *l = if a == b {
            colour_edge
        } else if seamless(scene, *a, *b) {
            2 | colour_edge
        } else {
            3
        };
    }
}

/// Whether two objects' surfaces meet without a visible edge: the same plain colour (the
/// body's primitives overlap, and its skin and clothes are solid colours). Where such a seam
/// runs between two centre rays whose colours agree, the sub-pixel rays see one surface or the
/// other with a colour between theirs, so the seam needs no supersampling.
fn seamless(scene: &Scene, a: u32, b: u32) -> bool {
    if a >= NOTHING || b >= NOTHING {
        return false;
    }
    let (ma, mb) = (
        &scene.objects[a as usize].material,
        &scene.objects[b as usize].material,
    );
    matches!(ma.pattern, Pattern::Solid)
        && matches!(mb.pattern, Pattern::Solid)
        && ma.colour == mb.colour
}

/// Entries of the linear → sRGB lookup table (linear steps of 1/4095).
pub(crate) const SRGB_STEPS: usize = 4096;

/// Linear [0, 1] → 8-bit sRGB through a table (the transfer curve per pixel was 12 % of the
/// render time). The table's step is finer than one output level everywhere above 0.01.
pub(crate) fn srgb_byte(v: f32) -> u8 {
    srgb_lookup(srgb_table(), v)
}

/// The table of [`srgb_byte`], built once; loops over pixels fetch it once (its first-use
/// check per lookup was 0.7 % of the generator's instructions).
pub(crate) fn srgb_table() -> &'static [u8; SRGB_STEPS] {
    static TABLE: std::sync::OnceLock<[u8; SRGB_STEPS]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|i| (srgb(i as f32 / (SRGB_STEPS - 1) as f32) * 255.0).round() as u8)
    })
}

/// [`srgb_byte`] through a table already fetched.
#[inline(always)]
pub(crate) fn srgb_lookup(table: &[u8; SRGB_STEPS], v: f32) -> u8 {
    // Through i32: one truncating conversion (an f32 → usize cast takes a sign fix-up).
    let i = (v.clamp(0.0, 1.0) * (SRGB_STEPS - 1) as f32 + 0.5) as i32 as usize;
    table[i.min(SRGB_STEPS - 1)]
}

/// [`srgb_byte`] of a colour's three channels (written out: `[f32; 3]::map` was not inlined
/// and took 3 % of the generator's time).
#[inline(always)]
fn srgb3(table: &[u8; SRGB_STEPS], c: [f32; 3]) -> [u8; 3] {
    [
        srgb_lookup(table, c[0]),
        srgb_lookup(table, c[1]),
        srgb_lookup(table, c[2]),
    ]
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
    use crate::appearance::Appearance;
    use crate::frame::frame_scene;
    use crate::motion::{ego_sequence, SequenceSetup};
    use crate::render::room::Room;
    use crate::test_data::cmu_walk;
    use egomocap_geometry::{ImageTransform, OcamCalib, Resampled};
    use rand::SeedableRng;

    fn typical_scenes() -> (Vec<Scene>, Resampled<OcamCalib>) {
        let track = cmu_walk();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let setup = SequenceSetup::sample(&mut rng, track.body.len(), track.fps, &[]);
        let look = Appearance::sample(&mut rng);
        let seq = ego_sequence(&track, &setup);
        let room = Room::sample(&mut rng, ([-2.0, -2.0], [2.0, 2.0]));
        let cam = Resampled::new(
            OcamCalib::builtin_01_12(),
            ImageTransform::crop((128, 0), (1024, 1024)).then_resize((128, 128)),
        )
        .unwrap();
        let scenes = [0, 450]
            .iter()
            .map(|&f| frame_scene(&seq[f], &setup.subject, &look, &room))
            .collect();
        (scenes, cam)
    }

    #[test]
    fn culled_centre_rays_find_the_same_surface_as_testing_every_object() {
        let (scenes, cam) = typical_scenes();
        let table = RayTable::new(&cam, 1);
        for scene in &scenes {
            let img = render(scene, &table);
            let mut body = 0;
            for (p, ray) in table.centre.iter().enumerate() {
                let (part, depth) = match ray.and_then(|d| scene.trace(&Joint::zeros(), &d)) {
                    Some((hit, i)) => (scene.objects[i].part as u8, hit.t as f32),
                    None => (0, 0.0),
                };
                assert_eq!(img.part[p], part, "pixel {p}");
                assert!((img.depth[p] - depth).abs() < 1e-6, "pixel {p}");
                body += usize::from((1..=14).contains(&part));
            }
            assert!(body > 500, "the scene shows the body: {body} pixels");
        }
    }

    #[test]
    fn adaptive_anti_aliasing_matches_supersampling_every_pixel() {
        let (scenes, cam) = typical_scenes();
        let table = RayTable::new(&cam, 3);
        for scene in &scenes {
            let fast = render(scene, &table);
            let full = render_with(scene, &table, Refine::All, None);
            assert!(fast.supersampled > 0.02 && fast.supersampled < 0.6);
            let diffs: Vec<u8> = fast
                .rgb
                .iter()
                .zip(&full.rgb)
                .map(|(a, b)| a.abs_diff(*b))
                .collect();
            let mean = diffs.iter().map(|&d| f64::from(d)).sum::<f64>() / diffs.len() as f64;
            let big = diffs.iter().filter(|&&d| d > 2 * EDGE_LEVELS).count();
            eprintln!(
                "supersampled {:.3}, mean {mean:.3} levels, {big} channels > {}",
                fast.supersampled,
                2 * EDGE_LEVELS
            );
            // Flat pixels keep their centre sample: off by shading gradients inside the pixel.
            assert!(mean < 0.05, "mean difference {mean} levels");
            assert!(
                big * 1000 < diffs.len(),
                "{big} of {} channels differ by more than {} levels",
                diffs.len(),
                2 * EDGE_LEVELS
            );
            assert_eq!(fast.part, full.part);
        }
    }

    /// The capsule–cone test never drops a capsule that a ray of the cone meets (rays sampled
    /// across the cone, hits by the exact intersection), and it drops thin shapes the
    /// bounding-sphere test keeps.
    #[test]
    fn capsule_cone_test_is_conservative_and_tight() {
        use crate::render::primitives::Shape;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        use rand::Rng;
        let mut kept = 0;
        for _ in 0..400 {
            let axis =
                Joint::new(rng.gen_range(-0.5..0.5), rng.gen_range(-0.5..0.5), 1.0).normalize();
            let half: f64 = rng.gen_range(0.005..0.15);
            let a = Joint::new(
                rng.gen_range(-0.6..0.6),
                rng.gen_range(-0.6..0.6),
                rng.gen_range(0.3..2.0),
            );
            let b = a + Joint::new(
                rng.gen_range(-0.5..0.5),
                rng.gen_range(-0.5..0.5),
                rng.gen_range(-0.5..0.5),
            );
            let radius = rng.gen_range(0.01..0.08);
            let shape = Shape::Capsule { a, b, radius };
            let inside = capsule_in_cone(&a, &b, radius, &axis, half.cos());
            kept += usize::from(inside);
            // Rays across the cone: the axis turned by up to the half-angle.
            let side = axis.cross(&Joint::x()).normalize();
            let up = axis.cross(&side);
            for i in 0..24 {
                for k in 1..=6 {
                    let (phi, ang) = (
                        std::f64::consts::TAU * i as f64 / 24.0,
                        half * k as f64 / 6.0,
                    );
                    let dir = (axis * ang.cos() + (side * phi.cos() + up * phi.sin()) * ang.sin())
                        .normalize();
                    if shape.intersect(&Joint::zeros(), &dir).is_some() {
                        assert!(inside, "{a:?} {b:?} {radius}: a ray of the cone hits it");
                    }
                }
            }
        }
        assert!(
            kept > 10 && kept < 390,
            "{kept} of 400 kept: the test sees both cases"
        );
        // A table leg beside a narrow cone: its bounding sphere reaches into the cone.
        let (a, b) = (Joint::new(0.3, -0.4, 1.0), Joint::new(0.3, 0.4, 1.0));
        let axis = Joint::z();
        let cos_half = 0.1f64.cos();
        assert!(in_cone(&((a + b) / 2.0), 0.42, &axis, cos_half));
        assert!(!capsule_in_cone(&a, &b, 0.02, &axis, cos_half));
        // A bar across the cone: only its middle comes near the axis (both ends are ~0.46 rad
        // away, the middle 0.05).
        let (a, b) = (Joint::new(-0.5, 0.05, 1.0), Joint::new(0.5, 0.05, 1.0));
        assert!(capsule_in_cone(&a, &b, 0.01, &axis, 0.055f64.cos()));
        assert!(!capsule_in_cone(&a, &b, 0.01, &axis, 0.03f64.cos()));
    }

    #[test]
    fn only_plain_surfaces_of_one_colour_meet_without_an_edge() {
        use crate::render::primitives::Shape;
        use crate::render::scene::{Material, Object, Part};
        let object = |material: Material| Object {
            shape: Shape::Sphere {
                centre: Joint::new(0.0, 0.0, 2.0),
                radius: 0.1,
            },
            material,
            part: Part::Scene,
            casts_shadow: true,
        };
        let mut striped = Material::solid([0.5, 0.4, 0.3]);
        striped.pattern = Pattern::Stripes {
            period: 0.1,
            colour: [0.1; 3],
        };
        let scene = Scene {
            objects: vec![
                object(Material::solid([0.5, 0.4, 0.3])),
                object(Material::solid([0.5, 0.4, 0.3])),
                object(Material::solid([0.5, 0.4, 0.31])),
                object(striped),
                object(striped),
            ],
            light: Joint::new(0.0, -1.0, 0.0),
            ambient: 0.3,
            shadow_only: 0,
        };
        assert!(seamless(&scene, 0, 1));
        assert!(!seamless(&scene, 0, 2), "another colour");
        assert!(!seamless(&scene, 3, 4), "a pattern has edges of its own");
        assert!(!seamless(&scene, 0, NOTHING));
        assert!(!seamless(&scene, OUTSIDE, 0));
    }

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
