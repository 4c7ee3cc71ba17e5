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
                if (a / period).floor().rem_euclid(2.0) < 1.0 {
                    self.colour
                } else {
                    colour
                }
            }
            Pattern::Checks { size, colour } => {
                if ((a / size).floor() + (b / size).floor()).rem_euclid(2.0) < 1.0 {
                    self.colour
                } else {
                    colour
                }
            }
        }
    }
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
}

impl Scene {
    /// The nearest hit along a ray among `candidates` (indices into `objects`).
    pub fn trace<'a>(
        &'a self,
        origin: &Joint,
        dir: &Joint,
        candidates: impl Iterator<Item = &'a usize>,
    ) -> Option<(Hit, usize)> {
        let mut best: Option<(Hit, usize)> = None;
        for &i in candidates {
            let obj = &self.objects[i];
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
