//! Analytic ray–primitive intersections. Rays start at `origin` with a unit `dir`; every
//! function returns the nearest hit distance `t > T_MIN` and the unit outward normal there.

use egomocap_skeleton::Joint;
use nalgebra::Rotation3;

/// Hits closer than this (metres) are ignored, so shadow rays do not hit their own surface.
pub const T_MIN: f64 = 1e-5;

/// A surface the renderer can hit.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Sphere {
        centre: Joint,
        radius: f64,
    },
    /// All points within `radius` of the segment a–b.
    Capsule {
        a: Joint,
        b: Joint,
        radius: f64,
    },
    /// `rotation` maps the ellipsoid's axes to the world; `radii` along those axes.
    Ellipsoid {
        centre: Joint,
        rotation: Rotation3<f64>,
        radii: Joint,
    },
    /// An oriented box: `rotation` maps its axes to the world, `half` extents along them.
    Cuboid {
        centre: Joint,
        rotation: Rotation3<f64>,
        half: Joint,
    },
    /// The half-space below a plane through `point` with outward `normal` (floors, walls).
    Plane {
        point: Joint,
        normal: Joint,
    },
}

/// A hit: distance along the ray and outward unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub t: f64,
    pub normal: Joint,
}

impl Shape {
    /// Centre and radius of a sphere containing the shape; `None` for unbounded planes.
    pub fn bounds(&self) -> Option<(Joint, f64)> {
        match self {
            Shape::Sphere { centre, radius } => Some((*centre, *radius)),
            Shape::Capsule { a, b, radius } => Some(((a + b) / 2.0, (a - b).norm() / 2.0 + radius)),
            Shape::Ellipsoid { centre, radii, .. } => Some((*centre, radii.max())),
            Shape::Cuboid { centre, half, .. } => Some((*centre, half.norm())),
            Shape::Plane { .. } => None,
        }
    }

    /// Half the width of the shape's projection onto the unit direction `e` (its support
    /// function; every bounded shape here is symmetric about its [`Shape::bounds`] centre),
    /// metres; `None` for unbounded planes. Never more than the bounding radius, and much less
    /// for flat boxes, long capsules and flat ellipsoids seen edge-on.
    pub fn extent_along(&self, e: &Joint) -> Option<f64> {
        match self {
            Shape::Sphere { radius, .. } => Some(*radius),
            Shape::Capsule { a, b, radius } => Some((b - a).dot(e).abs() / 2.0 + radius),
            Shape::Ellipsoid {
                rotation, radii, ..
            } => {
                let l = rotation.inverse_transform_vector(e);
                Some(l.component_mul(radii).norm())
            }
            Shape::Cuboid { rotation, half, .. } => {
                let l = rotation.inverse_transform_vector(e);
                Some(l.abs().dot(half))
            }
            Shape::Plane { .. } => None,
        }
    }

    /// A capsule containing the shape (segment ends and radius, metres): tighter than
    /// [`Shape::bounds`] for long shapes — a limb, a table leg, a shelf board. The segment runs
    /// along the shape's longest axis; its radius covers the cross-section. `None` for planes.
    pub fn bounding_capsule(&self) -> Option<(Joint, Joint, f64)> {
        match self {
            Shape::Sphere { centre, radius } => Some((*centre, *centre, *radius)),
            Shape::Capsule { a, b, radius } => Some((*a, *b, *radius)),
            Shape::Ellipsoid {
                centre,
                rotation,
                radii: size,
            }
            | Shape::Cuboid {
                centre,
                rotation,
                half: size,
            } => {
                // The segment along the longest axis; the other two give the radius: inside
                // an ellipsoid x₂² + x₃² ≤ max(r₂, r₃)², inside a box the half-diagonal of the
                // cross-section.
                let m = rotation.matrix();
                let k = (0..3)
                    .max_by(|&i, &j| size[i].total_cmp(&size[j]))
                    .unwrap_or(0);
                let u = m.column(k).into_owned() * size[k];
                let (a, b) = (size[(k + 1) % 3], size[(k + 2) % 3]);
                let radius = if matches!(self, Shape::Cuboid { .. }) {
                    a.hypot(b)
                } else {
                    a.max(b)
                };
                Some((centre - u, centre + u, radius))
            }
            Shape::Plane { .. } => None,
        }
    }

    /// Whether a point lies inside the solid (on its surface counts as inside).
    pub fn contains(&self, p: &Joint) -> bool {
        match self {
            Shape::Sphere { centre, radius } => (p - centre).norm() <= *radius,
            Shape::Capsule { a, b, radius } => (p - closest_on_segment(p, a, b)).norm() <= *radius,
            Shape::Ellipsoid {
                centre,
                rotation,
                radii,
            } => {
                (rotation.inverse() * (p - centre))
                    .component_div(radii)
                    .norm()
                    <= 1.0
            }
            Shape::Cuboid {
                centre,
                rotation,
                half,
            } => {
                let l = rotation.inverse() * (p - centre);
                (0..3).all(|k| l[k].abs() <= half[k])
            }
            Shape::Plane { point, normal } => normal.dot(&(p - point)) <= 0.0,
        }
    }

    /// Nearest intersection beyond [`T_MIN`].
    pub fn intersect(&self, origin: &Joint, dir: &Joint) -> Option<Hit> {
        match self {
            Shape::Sphere { centre, radius } => sphere(origin, dir, centre, *radius),
            Shape::Capsule { a, b, radius } => capsule(origin, dir, a, b, *radius),
            Shape::Ellipsoid {
                centre,
                rotation,
                radii,
            } => {
                // In the ellipsoid's frame, scaled to a unit sphere (Rᵀ v without forming Rᵀ).
                let o = rotation
                    .inverse_transform_vector(&(origin - centre))
                    .component_div(radii);
                let d = rotation.inverse_transform_vector(dir).component_div(radii);
                let (a, b, c) = (d.dot(&d), o.dot(&d), o.dot(&o) - 1.0);
                let t = nearest_root(a, b, c)?;
                let local = o + d * t;
                let normal = (rotation * local.component_div(radii)).normalize();
                Some(Hit { t, normal })
            }
            Shape::Cuboid {
                centre,
                rotation,
                half,
            } => {
                let o = rotation.inverse_transform_vector(&(origin - centre));
                let d = rotation.inverse_transform_vector(dir);
                let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
                let (mut axis0, mut axis1) = (0, 0);
                for k in 0..3 {
                    if d[k].abs() < 1e-15 {
                        if o[k].abs() > half[k] {
                            return None;
                        }
                        continue;
                    }
                    let (mut a, mut b) = ((-half[k] - o[k]) / d[k], (half[k] - o[k]) / d[k]);
                    if a > b {
                        std::mem::swap(&mut a, &mut b);
                    }
                    if a > t0 {
                        t0 = a;
                        axis0 = k;
                    }
                    if b < t1 {
                        t1 = b;
                        axis1 = k;
                    }
                }
                if t0 > t1 || t1 <= T_MIN {
                    return None;
                }
                let (t, axis) = if t0 > T_MIN { (t0, axis0) } else { (t1, axis1) };
                let p = o + d * t;
                let mut n = Joint::zeros();
                n[axis] = p[axis].signum();
                Some(Hit {
                    t,
                    normal: rotation * n,
                })
            }
            Shape::Plane { point, normal } => {
                let denom = normal.dot(dir);
                if denom.abs() < 1e-12 {
                    return None;
                }
                let t = normal.dot(&(point - origin)) / denom;
                (t > T_MIN).then_some(Hit { t, normal: *normal })
            }
        }
    }
}

/// The point of the segment a–b nearest to `p` (`a` when the segment has no length).
pub(crate) fn closest_on_segment(p: &Joint, a: &Joint, b: &Joint) -> Joint {
    let ab = b - a;
    let len2 = ab.norm_squared();
    if len2 > 0.0 {
        a + ab * ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        *a
    }
}

/// Smallest root > T_MIN of `a t² + 2 b t + c = 0`.
fn nearest_root(a: f64, b: f64, c: f64) -> Option<f64> {
    let disc = b * b - a * c;
    if disc < 0.0 || a <= 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let t0 = (-b - s) / a;
    let t1 = (-b + s) / a;
    if t0 > T_MIN {
        Some(t0)
    } else if t1 > T_MIN {
        Some(t1)
    } else {
        None
    }
}

fn sphere(origin: &Joint, dir: &Joint, centre: &Joint, radius: f64) -> Option<Hit> {
    let oc = origin - centre;
    let t = nearest_root(dir.dot(dir), oc.dot(dir), oc.dot(&oc) - radius * radius)?;
    Some(Hit {
        t,
        normal: (origin + dir * t - centre) / radius,
    })
}

/// Ray–capsule intersection. Most rays that reach this test start outside the capsule's
/// infinite cylinder (camera rays, and shadow rays from other surfaces); for them the
/// cylinder's quadratic is formed from dot products with the unnormalised axis (no square
/// root or division until a hit is certain), and only the one end cap on the side where the
/// ray enters the cylinder can be the first hit; likewise for rays from inside the cylinder
/// beyond one end. Rays from inside the capsule, along its axis or entering the cylinder
/// behind their origin take [`capsule_general`].
fn capsule(origin: &Joint, dir: &Joint, a: &Joint, b: &Joint, radius: f64) -> Option<Hit> {
    let ba = b - a;
    let oa = origin - a;
    let baba = ba.norm_squared();
    let bard = ba.dot(dir);
    let baoa = ba.dot(&oa);
    let rdoa = dir.dot(&oa);
    let oaoa = oa.norm_squared();
    let r2 = radius * radius;
    // baba × (the cylinder quadratic in t): qa t² + 2 qb t + qc with the perpendicular parts.
    let qa = baba * dir.norm_squared() - bard * bard;
    let qb = baba * rdoa - baoa * bard;
    let qc = baba * (oaoa - r2) - baoa * baoa;
    if baba <= 1e-18 || qa <= 1e-18 * baba {
        return capsule_general(origin, dir, a, b, radius);
    }
    if qc <= 0.0 {
        // Inside the infinite cylinder beyond one end and outside that end's sphere (shadow
        // rays from one limb along another): every point of the capsule lies inside the
        // cylinder, which the ray only leaves, and the slab between the ends inside it lies
        // inside the capsule, so the first hit can only be on the near end's sphere.
        if baoa < 0.0 && oaoa > r2 {
            return sphere(origin, dir, a, radius);
        }
        if baoa > baba && (origin - b).norm_squared() > r2 {
            return sphere(origin, dir, b, radius);
        }
        return capsule_general(origin, dir, a, b, radius);
    }
    let h = qb * qb - qa * qc;
    if h < 0.0 {
        // The capsule lies inside its infinite cylinder, which the ray misses.
        return None;
    }
    let t = (-qb - h.sqrt()) / qa;
    if t <= 0.0 {
        // From outside the cylinder both roots have one sign: it lies behind the ray.
        return None;
    }
    if t <= T_MIN {
        return capsule_general(origin, dir, a, b, radius);
    }
    // Axial position of the entry point, in units of |ba|².
    let y = baoa + t * bard;
    if (0.0..=baba).contains(&y) {
        let p = origin + dir * t;
        return Some(Hit {
            t,
            normal: (p - (a + ba * (y / baba))) / radius,
        });
    }
    // Entering the cylinder beyond one end, the ray can meet the capsule first only in that
    // end's sphere: to reach the other end inside the cylinder it passes the segment's slab,
    // which lies inside the capsule.
    sphere(origin, dir, if y < 0.0 { a } else { b }, radius)
}

/// Ray–capsule intersection for any ray (also from inside the capsule or its cylinder): the
/// cylinder's side within the segment and both end spheres, the nearest hit beyond [`T_MIN`].
fn capsule_general(origin: &Joint, dir: &Joint, a: &Joint, b: &Joint, radius: f64) -> Option<Hit> {
    let axis = b - a;
    let len2 = axis.norm_squared();
    let mut best: Option<Hit> = None;
    let mut keep = |h: Option<Hit>| {
        if let Some(h) = h {
            if best.is_none_or(|b| h.t < b.t) {
                best = Some(h);
            }
        }
    };
    if len2 > 1e-18 {
        // The cylinder side: the ray's component orthogonal to the axis.
        let len = len2.sqrt();
        let u = axis / len;
        let oa = origin - a;
        let d_perp = dir - u * dir.dot(&u);
        let o_perp = oa - u * oa.dot(&u);
        let (qa, qb, qc) = (
            d_perp.dot(&d_perp),
            o_perp.dot(&d_perp),
            o_perp.dot(&o_perp) - radius * radius,
        );
        if qa > 1e-18 {
            // The whole capsule lies inside the infinite cylinder: a ray that misses the
            // cylinder misses the capsule.
            if qb * qb - qa * qc < 0.0 {
                return None;
            }
            if let Some(t) = nearest_root(qa, qb, qc) {
                let p = origin + dir * t;
                let s = (p - a).dot(&u);
                if (0.0..=len).contains(&s) {
                    let side = Hit {
                        t,
                        normal: (p - (a + u * s)) / radius,
                    };
                    // Entering the cylinder from outside at the segment is entering the capsule.
                    if qc > 0.0 {
                        return Some(side);
                    }
                    keep(Some(side));
                }
            }
        }
        // The far root may also be on the side when the near one is outside the segment; the
        // end caps cover every other case.
    }
    keep(sphere(origin, dir, a, radius));
    keep(sphere(origin, dir, b, radius));
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn shapes() -> Vec<Shape> {
        let r = Rotation3::from_euler_angles(0.3, -0.5, 0.9);
        vec![
            Shape::Sphere {
                centre: Joint::new(0.1, -0.2, 2.0),
                radius: 0.3,
            },
            Shape::Capsule {
                a: Joint::new(-0.3, 0.0, 1.5),
                b: Joint::new(0.4, 0.2, 2.2),
                radius: 0.15,
            },
            Shape::Ellipsoid {
                centre: Joint::new(0.0, 0.1, 1.8),
                rotation: r,
                radii: Joint::new(0.4, 0.2, 0.1),
            },
            Shape::Cuboid {
                centre: Joint::new(0.0, 0.0, 2.0),
                rotation: r,
                half: Joint::new(0.3, 0.2, 0.4),
            },
            Shape::Plane {
                point: Joint::new(0.0, 1.0, 0.0),
                normal: Joint::new(0.0, -1.0, 0.0),
            },
        ]
    }

    /// The fast capsule test and the general one find the same hit (or none).
    fn same_capsule_hit(
        origin: &Joint,
        dir: &Joint,
        a: &Joint,
        b: &Joint,
        r: f64,
    ) -> Result<(), TestCaseError> {
        match (
            capsule(origin, dir, a, b, r),
            capsule_general(origin, dir, a, b, r),
        ) {
            (None, None) => {}
            (Some(f), Some(g)) => {
                prop_assert!((f.t - g.t).abs() < 1e-9, "t {} against {}", f.t, g.t);
                prop_assert!(
                    (f.normal - g.normal).norm() < 1e-6,
                    "{:?} against {:?}",
                    f.normal,
                    g.normal
                );
            }
            (f, g) => prop_assert!(false, "fast {:?}, general {:?}", f, g),
        }
        Ok(())
    }

    /// Points of each bounded shape's surface (a dense sample), for checks of its extents.
    fn surface_samples(shape: &Shape) -> Vec<Joint> {
        let mut out = Vec::new();
        for i in 0..=40 {
            for j in 0..80 {
                let (th, ph) = (
                    std::f64::consts::PI * i as f64 / 40.0,
                    std::f64::consts::TAU * j as f64 / 80.0,
                );
                let u = Joint::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
                match shape {
                    Shape::Sphere { centre, radius } => out.push(centre + u * *radius),
                    Shape::Capsule { a, b, radius } => {
                        out.push(a + u * *radius);
                        out.push(b + u * *radius);
                    }
                    Shape::Ellipsoid {
                        centre,
                        rotation,
                        radii,
                    } => out.push(centre + rotation * u.component_mul(radii)),
                    Shape::Cuboid {
                        centre,
                        rotation,
                        half,
                    } => {
                        // The corners and points on the faces.
                        let corner = Joint::new(
                            if j % 2 == 0 { 1.0 } else { -1.0 },
                            if j % 4 < 2 { 1.0 } else { -1.0 },
                            if j % 8 < 4 { 1.0 } else { -1.0 },
                        );
                        out.push(centre + rotation * corner.component_mul(half));
                        let face = u / u.abs().max();
                        out.push(centre + rotation * face.component_mul(half));
                    }
                    Shape::Plane { .. } => {}
                }
            }
        }
        out
    }

    #[test]
    fn extents_are_the_widest_projection_of_the_surface() {
        let dirs = [
            Joint::x(),
            Joint::new(0.3, -0.8, 0.5).normalize(),
            Joint::new(-0.9, 0.1, 0.4).normalize(),
        ];
        for shape in shapes() {
            let Some((c, r)) = shape.bounds() else {
                assert!(shape.extent_along(&Joint::x()).is_none());
                continue;
            };
            let points = surface_samples(&shape);
            for e in &dirs {
                let ext = shape.extent_along(e).unwrap();
                let widest = points
                    .iter()
                    .map(|p| (p - c).dot(e).abs())
                    .fold(0.0f64, f64::max);
                assert!(ext <= r + 1e-12, "{shape:?}: beyond the bounding radius");
                assert!(widest <= ext + 1e-9, "{shape:?}: a point projects beyond");
                // The sample is dense: its widest point comes within 1 % of the extent.
                assert!(widest >= 0.99 * ext, "{shape:?}: {widest} of {ext}");
            }
        }
    }

    proptest! {
        /// Points inside each shape (rejection-sampled in its bounding sphere) lie inside its
        /// bounding capsule.
        #[test]
        fn bounding_capsules_contain_the_shape(q in prop::array::uniform3(-1.0f64..1.0)) {
            for shape in shapes() {
                let (Some((c, r)), Some((a, b, rad))) = (shape.bounds(), shape.bounding_capsule())
                else {
                    continue;
                };
                prop_assert!(rad <= r + 1e-12);
                let p = c + Joint::from(q) * r;
                if shape.contains(&p) {
                    prop_assert!((p - closest_on_segment(&p, &a, &b)).norm() <= rad + 1e-9, "{:?} at {:?}", shape, p);
                }
            }
        }
    }

    proptest! {
        /// The hit lies on the surface: just before it the ray is outside, just after inside; and
        /// a ray that misses never enters the shape (checked by sampling along it).
        #[test]
        fn hits_are_on_the_surface_and_misses_miss(dx in -0.5f64..0.5, dy in -0.5f64..0.5) {
            let origin = Joint::zeros();
            let dir = Joint::new(dx, dy, 1.0).normalize();
            for shape in shapes() {
                match shape.intersect(&origin, &dir) {
                    Some(h) => {
                        prop_assert!(!shape.contains(&(origin + dir * (h.t - 1e-6))), "{:?}: before the hit is inside", shape);
                        prop_assert!(shape.contains(&(origin + dir * (h.t + 1e-6))), "{:?}: after the hit is outside", shape);
                        prop_assert!((h.normal.norm() - 1.0).abs() < 1e-9);
                        prop_assert!(h.normal.dot(&dir) < 0.0, "{:?}: the normal faces the ray", shape);
                    }
                    None => {
                        for k in 0..4000 {
                            let p = origin + dir * (k as f64 * 0.001);
                            prop_assert!(!shape.contains(&p), "{:?}: missed but enters at {}", shape, k);
                        }
                    }
                }
            }
        }

        /// The fast capsule test against the general one, for rays from anywhere (inside the
        /// capsule, inside its cylinder, outside) in any direction.
        #[test]
        fn capsule_fast_path_agrees_with_the_general_test(
            o in prop::array::uniform3(-0.6f64..0.6),
            d in prop::array::uniform3(-1.0f64..1.0),
            r in 0.01f64..0.2,
        ) {
            let dir = Joint::from(d);
            prop_assume!(dir.norm() > 1e-3);
            let dir = dir.normalize();
            let origin = Joint::from(o);
            let (a, b) = (Joint::new(-0.2, 0.1, 0.05), Joint::new(0.25, -0.15, 0.3));
            same_capsule_hit(&origin, &dir, &a, &b, r)?;
        }

        /// The same from origins near the axis line: inside the capsule, inside its cylinder
        /// beyond either end, or just outside the cylinder.
        #[test]
        fn capsule_fast_path_agrees_from_near_the_axis(
            along in -1.5f64..2.5,
            off in 0.0f64..1.3,
            spin in 0.0f64..std::f64::consts::TAU,
            d in prop::array::uniform3(-1.0f64..1.0),
        ) {
            let dir = Joint::from(d);
            prop_assume!(dir.norm() > 1e-3);
            let dir = dir.normalize();
            let (a, b, r) = (Joint::new(-0.2, 0.1, 0.05), Joint::new(0.25, -0.15, 0.3), 0.08);
            let u = (b - a).normalize();
            let p1 = u.cross(&Joint::z()).normalize();
            let p2 = u.cross(&p1);
            let origin = a + (b - a) * along + (p1 * spin.cos() + p2 * spin.sin()) * (off * r);
            same_capsule_hit(&origin, &dir, &a, &b, r)?;
        }

        #[test]
        fn bounds_contain_the_shape(dx in -0.5f64..0.5, dy in -0.5f64..0.5) {
            let dir = Joint::new(dx, dy, 1.0).normalize();
            for shape in shapes() {
                if let (Some((c, r)), Some(h)) = (shape.bounds(), shape.intersect(&Joint::zeros(), &dir)) {
                    prop_assert!((dir * h.t - c).norm() <= r + 1e-9);
                }
            }
        }
    }
}
