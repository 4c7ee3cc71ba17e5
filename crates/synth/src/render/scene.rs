//! What the renderer draws: shapes with materials and part labels, one shadow-casting
//! directional light and ambient light. Everything in the camera frame.

use egomocap_skeleton::Joint;
use nalgebra::Isometry3;

use super::primitives::{Hit, Shape};
use crate::appearance::{Colour, Pattern};

/// Segmentation labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Part {
    Background = 0,
    Head = 1,
    Torso = 2,
    RightUpperArm = 3,
    RightForearm = 4,
    LeftUpperArm = 5,
    LeftForearm = 6,
    RightThigh = 7,
    RightShin = 8,
    RightFoot = 9,
    LeftThigh = 10,
    LeftShin = 11,
    LeftFoot = 12,
    LeftHand = 13,
    RightHand = 14,
    Scene = 15,
}

/// Surface colour and pattern; the pattern's coordinates come from the hit point projected on
/// `axes` (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    pub colour: Colour,
    pub pattern: Pattern,
    /// Two orthonormal directions spanning the pattern, camera frame.
    pub axes: [Joint; 2],
}

impl Material {
    /// A plain colour.
    pub fn solid(colour: Colour) -> Self {
        Material {
            colour,
            pattern: Pattern::Solid,
            axes: [Joint::x(), Joint::y()],
        }
    }

    /// The albedo at a camera-frame point.
    pub fn albedo(&self, p: &Joint) -> Colour {
        let (a, b) = (p.dot(&self.axes[0]), p.dot(&self.axes[1]));
        match self.pattern {
            Pattern::Solid => self.colour,
            Pattern::Stripes { period, colour } => {
                if parity(a / period) == 0 {
                    self.colour
                } else {
                    colour
                }
            }
            Pattern::Checks { size, colour } => {
                if parity(a / size) == parity(b / size) {
                    self.colour
                } else {
                    colour
                }
            }
        }
    }
}

/// Parity of `floor(x)` (0 or 1), for stripes and checks: an integer test instead of a
/// floating-point remainder. Patterns live within a few hundred metres, far inside `i64`.
pub(crate) fn parity(x: f64) -> i64 {
    // floor without a libm call (the portable x86-64 target has no rounding instruction).
    let i = x as i64;
    (i - i64::from(x < i as f64)) & 1
}

/// A shape with its material and label.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    pub shape: Shape,
    pub material: Material,
    pub part: Part,
    /// Whether it can cast shadows (walls and floors do not, to save shadow rays).
    pub casts_shadow: bool,
}

/// A frame's scene in the camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub objects: Vec<Object>,
    /// Unit direction *towards* the light, camera frame.
    pub light: Joint,
    /// Share of ambient light, 0..1.
    pub ambient: f32,
    /// How many objects at the end of `objects` only cast shadows: camera rays and
    /// [`Scene::trace`] do not see them (the mesh body's capsule stand-ins, whose shadows
    /// fall on the room).
    pub shadow_only: usize,
}

impl Scene {
    /// How many objects (from the first) camera rays see.
    pub fn seen(&self) -> usize {
        self.objects.len() - self.shadow_only.min(self.objects.len())
    }

    /// The nearest hit along a ray among all objects: the hit and the object's index.
    pub fn trace(&self, origin: &Joint, dir: &Joint) -> Option<(Hit, usize)> {
        let mut best: Option<(Hit, usize)> = None;
        for (i, obj) in self.objects.iter().enumerate().take(self.seen()) {
            if let Some((c, r)) = obj.shape.bounds() {
                // A ray that misses the bounding sphere misses the shape (the test costs a
                // few multiplications; labels trace 57 rays per frame through every object).
                let oc = c - origin;
                let along = oc.dot(dir);
                if along < -r || (oc - dir * along).norm_squared() > r * r {
                    continue;
                }
            }
            if let Some(h) = obj.shape.intersect(origin, dir) {
                if best.is_none_or(|(b, _)| h.t < b.t) {
                    best = Some((h, i));
                }
            }
        }
        best
    }

    /// Whether anything that casts shadows lies between `p` and the light.
    pub fn in_shadow(&self, p: &Joint, shadow_casters: &[usize]) -> bool {
        shadow_casters.iter().any(|&i| {
            let shape = &self.objects[i].shape;
            if let Some((c, r)) = shape.bounds() {
                // Skip casters whose bounding sphere the shadow ray cannot reach.
                let oc = c - p;
                let along = oc.dot(&self.light);
                if along < -r || (oc - self.light * along).norm_squared() > r * r {
                    return false;
                }
            }
            shape.intersect(p, &self.light).is_some()
        })
    }
}

/// Moves a world-frame shape into the camera frame (`to_cam` = world → camera).
pub fn transform_shape(shape: &Shape, to_cam: &Isometry3<f64>) -> Shape {
    let p = |v: &Joint| to_cam.transform_point(&(*v).into()).coords;
    let v = |d: &Joint| to_cam.transform_vector(d);
    let r = to_cam.rotation.to_rotation_matrix();
    match shape {
        Shape::Sphere { centre, radius } => Shape::Sphere {
            centre: p(centre),
            radius: *radius,
        },
        Shape::Capsule { a, b, radius } => Shape::Capsule {
            a: p(a),
            b: p(b),
            radius: *radius,
        },
        Shape::Ellipsoid {
            centre,
            rotation,
            radii,
        } => Shape::Ellipsoid {
            centre: p(centre),
            rotation: r * rotation,
            radii: *radii,
        },
        Shape::Cuboid {
            centre,
            rotation,
            half,
        } => Shape::Cuboid {
            centre: p(centre),
            rotation: r * rotation,
            half: *half,
        },
        Shape::Plane { point, normal } => Shape::Plane {
            point: p(point),
            normal: v(normal),
        },
    }
}

/// Shadow casters binned on a grid in the plane orthogonal to the light, so a shadow ray only
/// tests the casters whose shadows it can be in: each caster fills the cells of its shadow's
/// rectangle on the grid that its bounding capsule's stadium-shaped shadow also reaches, and a
/// ray then meets its bounding sphere before the exact test.
#[derive(Debug, Clone)]
pub struct ShadowGrid {
    light: Joint,
    e1: Joint,
    e2: Joint,
    origin: [f64; 2],
    cell: f64,
    size: usize,
    /// The casters binned per cell, cell after cell (one allocation instead of one per cell,
    /// which took 3 % of the generator's time): cell `c` holds
    /// `items[starts[c]..starts[c + 1]]`.
    starts: Vec<u32>,
    items: Vec<u32>,
    /// Per object: position of its bounding sphere's far end along the light.
    reach: Vec<f64>,
    /// Per object: bounding sphere centre and squared radius (zero for unbounded ones).
    spheres: Vec<(Joint, f64)>,
    /// Casters without bounds (tested by every ray).
    unbounded: Vec<usize>,
}

impl ShadowGrid {
    const SIZE: usize = 96;

    /// Bins the shadow-casting objects of `scene`.
    pub fn new(scene: &Scene) -> Self {
        let light = scene.light;
        let e1 = light
            .cross(&if light.x.abs() < 0.9 {
                Joint::x()
            } else {
                Joint::y()
            })
            .normalize();
        let e2 = light.cross(&e1);
        let mut discs = Vec::new();
        let mut unbounded = Vec::new();
        let mut reach = vec![f64::INFINITY; scene.objects.len()];
        let mut spheres = vec![(Joint::zeros(), 0.0); scene.objects.len()];
        for (i, o) in scene
            .objects
            .iter()
            .enumerate()
            .filter(|(_, o)| o.casts_shadow)
        {
            match o.shape.bounds() {
                Some((c, r)) => {
                    reach[i] = c.dot(&light) + r;
                    spheres[i] = (c, r * r);
                    // The shadow of the shape's bounding capsule is a stadium, much narrower
                    // than the bounding disc for a limb, a table leg or a board: binned by it
                    // too, a cell holds the shape only near its long axis.
                    let stadium = o.shape.bounding_capsule().map(|(a, b, radius)| {
                        ([a.dot(&e1), a.dot(&e2)], [b.dot(&e1), b.dot(&e2)], radius)
                    });
                    // The shadow's rectangle on the grid: the shape's own extents along the
                    // grid's axes (a table top's is far narrower than its bounding disc).
                    let half = [e1, e2].map(|e| o.shape.extent_along(&e).unwrap_or(r));
                    discs.push((i, [c.dot(&e1), c.dot(&e2)], half, stadium));
                }
                None => unbounded.push(i),
            }
        }
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for (_, p, half, _) in &discs {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k] - half[k]);
                hi[k] = hi[k].max(p[k] + half[k]);
            }
        }
        let size = Self::SIZE;
        let cell = ((hi[0] - lo[0]).max(hi[1] - lo[1]) / size as f64).max(1e-6);
        let cell_range = |p: &[f64; 2], half: &[f64; 2], k: usize| {
            let a = (((p[k] - half[k] - lo[k]) / cell).floor().max(0.0) as usize).min(size - 1);
            let b = (((p[k] + half[k] - lo[k]) / cell).floor().max(0.0) as usize).min(size - 1);
            a..=b
        };
        // Whether cell (x, y) can hold a shadow ray through a caster's stadium: its centre
        // within the radius plus half the cell's diagonal of the projected axis.
        let half_diagonal = cell * std::f64::consts::FRAC_1_SQRT_2;
        let covers = |stadium: &Option<([f64; 2], [f64; 2], f64)>, x: usize, y: usize| {
            let Some((a, b, r)) = stadium else {
                return true;
            };
            let q = [
                lo[0] + (x as f64 + 0.5) * cell,
                lo[1] + (y as f64 + 0.5) * cell,
            ];
            let ab = [b[0] - a[0], b[1] - a[1]];
            let aq = [q[0] - a[0], q[1] - a[1]];
            let len2 = ab[0] * ab[0] + ab[1] * ab[1];
            let s = if len2 > 0.0 {
                ((aq[0] * ab[0] + aq[1] * ab[1]) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (dx, dy) = (aq[0] - ab[0] * s, aq[1] - ab[1] * s);
            let reach = r + half_diagonal;
            dx * dx + dy * dy <= reach * reach
        };
        // Counting pass, prefix sums, then the fill in the same order as the discs.
        let mut starts = vec![0u32; size * size + 1];
        for (_, p, half, stadium) in &discs {
            for y in cell_range(p, half, 1) {
                for x in cell_range(p, half, 0) {
                    if covers(stadium, x, y) {
                        starts[y * size + x + 1] += 1;
                    }
                }
            }
        }
        for c in 0..size * size {
            starts[c + 1] += starts[c];
        }
        let mut fill: Vec<u32> = starts[..size * size].to_vec();
        let mut items = vec![0u32; starts[size * size] as usize];
        for (i, p, half, stadium) in &discs {
            for y in cell_range(p, half, 1) {
                for x in cell_range(p, half, 0) {
                    if !covers(stadium, x, y) {
                        continue;
                    }
                    let slot = &mut fill[y * size + x];
                    items[*slot as usize] = *i as u32;
                    *slot += 1;
                }
            }
        }
        ShadowGrid {
            light,
            e1,
            e2,
            origin: lo,
            cell,
            size,
            starts,
            items,
            reach,
            spheres,
            unbounded,
        }
    }

    /// Whether a shadow-casting object lies between `p` and the light.
    pub fn in_shadow(&self, scene: &Scene, p: &Joint) -> bool {
        self.in_shadow_except(scene, p, usize::MAX)
    }

    /// [`Self::in_shadow`] ignoring object `own`: every shape is convex, so a point of its
    /// surface that faces the light cannot be shadowed by the shape itself.
    pub fn in_shadow_except(&self, scene: &Scene, p: &Joint, own: usize) -> bool {
        let hit =
            |i: &usize| *i != own && scene.objects[*i].shape.intersect(p, &self.light).is_some();
        if self.unbounded.iter().any(hit) {
            return true;
        }
        let (x, y) = (
            (p.dot(&self.e1) - self.origin[0]) / self.cell,
            (p.dot(&self.e2) - self.origin[1]) / self.cell,
        );
        if x < 0.0 || y < 0.0 || x >= self.size as f64 || y >= self.size as f64 {
            return false;
        }
        let along = p.dot(&self.light);
        let c = y as usize * self.size + x as usize;
        self.items[self.starts[c] as usize..self.starts[c + 1] as usize]
            .iter()
            .map(|&i| i as usize)
            .filter(|&i| {
                // The shadow ray must pass through the caster's bounding sphere.
                let (c, r2) = self.spheres[i];
                let oc = c - p;
                let t = oc.dot(&self.light);
                self.reach[i] > along && (oc - self.light * t).norm_squared() <= r2
            })
            .any(|i| hit(&i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::primitives::Shape;
    use rand::{Rng, SeedableRng};

    #[test]
    fn shadow_grid_agrees_with_testing_every_caster() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut objects = Vec::new();
        for _ in 0..40 {
            let c = Joint::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(0.5..2.5),
            );
            let turn = nalgebra::Rotation3::from_euler_angles(
                rng.gen_range(-3.0..3.0),
                rng.gen_range(-3.0..3.0),
                rng.gen_range(-3.0..3.0),
            );
            let kind = rng.gen_range(0..4);
            let shape = if kind == 0 {
                Shape::Sphere {
                    centre: c,
                    radius: rng.gen_range(0.02..0.2),
                }
            } else if kind == 1 {
                // Flat boxes (table tops, shelves) and long thin ellipsoids: their shadows are
                // much narrower than their bounding discs.
                Shape::Cuboid {
                    centre: c,
                    rotation: turn,
                    half: Joint::new(
                        rng.gen_range(0.05..0.4),
                        rng.gen_range(0.01..0.05),
                        rng.gen_range(0.05..0.3),
                    ),
                }
            } else if kind == 2 {
                Shape::Ellipsoid {
                    centre: c,
                    rotation: turn,
                    radii: Joint::new(
                        rng.gen_range(0.05..0.3),
                        rng.gen_range(0.01..0.05),
                        rng.gen_range(0.02..0.1),
                    ),
                }
            } else {
                Shape::Capsule {
                    a: c,
                    b: c + Joint::new(rng.gen_range(-0.3..0.3), rng.gen_range(-0.3..0.3), 0.1),
                    radius: 0.05,
                }
            };
            objects.push(Object {
                shape,
                material: Material::solid([0.5; 3]),
                part: Part::Scene,
                casts_shadow: rng.gen_bool(0.8),
            });
        }
        let scene = Scene {
            objects,
            light: Joint::new(0.3, -0.8, -0.5).normalize(),
            ambient: 0.3,
            shadow_only: 0,
        };
        let grid = ShadowGrid::new(&scene);
        let casters: Vec<usize> = (0..scene.objects.len())
            .filter(|&i| scene.objects[i].casts_shadow)
            .collect();
        let mut shadowed = 0;
        for _ in 0..5000 {
            let p = Joint::new(
                rng.gen_range(-1.5..1.5),
                rng.gen_range(-1.5..1.5),
                rng.gen_range(0.3..3.0),
            );
            let a = grid.in_shadow(&scene, &p);
            assert_eq!(a, scene.in_shadow(&p, &casters), "at {p:?}");
            shadowed += usize::from(a);
        }
        assert!(shadowed > 100, "the test sees shadows: {shadowed}");
    }
}
