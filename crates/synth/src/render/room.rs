//! Rooms: a floor, walls and props with procedural colours, and the light. World frame, Y up.

use egomocap_skeleton::Joint;
use nalgebra::Rotation3;
use rand::Rng;

use super::primitives::Shape;
use super::scene::{Material, Object, Part};
use crate::appearance::{Colour, Pattern};

/// A room around the origin of the world (where the mocap happens).
#[derive(Debug, Clone, PartialEq)]
pub struct Room {
    pub objects: Vec<Object>,
    /// Unit direction towards the light, world frame.
    pub light: Joint,
    pub ambient: f32,
}

fn colour<R: Rng>(rng: &mut R, lo: f32, hi: f32) -> Colour {
    let base = rng.gen_range(lo..hi);
    [
        base * rng.gen_range(0.8..1.2),
        base * rng.gen_range(0.8..1.2),
        base * rng.gen_range(0.8..1.2),
    ]
}

fn pattern<R: Rng>(rng: &mut R) -> Pattern {
    match rng.gen_range(0..3) {
        0 => Pattern::Checks {
            size: rng.gen_range(0.2..0.8),
            colour: colour(rng, 0.1, 0.9),
        },
        1 => Pattern::Stripes {
            period: rng.gen_range(0.1..0.5),
            colour: colour(rng, 0.1, 0.9),
        },
        _ => Pattern::Solid,
    }
}

impl Room {
    /// A random room: floor and four walls 2–5 m from the centre of `area` (the extent of the
    /// motion on the floor, min and max xz), 0–6 boxes and tables outside `area`, a light from
    /// 30–75° above the horizon.
    pub fn sample<R: Rng>(rng: &mut R, area: ([f64; 2], [f64; 2])) -> Self {
        let (lo, hi) = area;
        let centre = Joint::new((lo[0] + hi[0]) / 2.0, 0.0, (lo[1] + hi[1]) / 2.0);
        let mut objects = Vec::new();
        let x = Joint::x();
        let z = Joint::z();
        objects.push(Object {
            shape: Shape::Plane {
                point: Joint::zeros(),
                normal: Joint::y(),
            },
            material: Material {
                colour: colour(rng, 0.15, 0.8),
                pattern: pattern(rng),
                axes: [x, z],
            },
            part: Part::Scene,
            casts_shadow: false,
        });
        let half = [(hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0];
        for (normal, extent) in [(-x, half[0]), (x, half[0]), (-z, half[1]), (z, half[1])] {
            let d = extent + rng.gen_range(2.0..5.0);
            let along = Joint::y().cross(&normal);
            objects.push(Object {
                shape: Shape::Plane {
                    point: centre - normal * d,
                    normal,
                },
                material: Material {
                    colour: colour(rng, 0.3, 0.95),
                    pattern: pattern(rng),
                    axes: [along, Joint::y()],
                },
                part: Part::Scene,
                casts_shadow: false,
            });
        }
        for _ in 0..rng.gen_range(0..=6) {
            let angle = rng.gen_range(0.0..std::f64::consts::TAU);
            let dist = half[0].max(half[1]) + rng.gen_range(0.8..2.0);
            let size = Joint::new(
                rng.gen_range(0.15..0.6),
                rng.gen_range(0.2..0.55),
                rng.gen_range(0.15..0.6),
            );
            let pos = centre
                + Joint::new(angle.cos(), 0.0, angle.sin()) * dist
                + Joint::new(0.0, size.y, 0.0);
            objects.push(Object {
                shape: Shape::Cuboid {
                    centre: pos,
                    rotation: Rotation3::from_axis_angle(&Joint::y_axis(), rng.gen_range(0.0..3.0)),
                    half: size,
                },
                material: Material {
                    colour: colour(rng, 0.1, 0.9),
                    pattern: pattern(rng),
                    axes: [x, Joint::y()],
                },
                part: Part::Scene,
                casts_shadow: true,
            });
        }
        let elevation = rng.gen_range(30.0f64..75.0).to_radians();
        let azimuth = rng.gen_range(0.0..std::f64::consts::TAU);
        Room {
            objects,
            light: Joint::new(
                elevation.cos() * azimuth.cos(),
                elevation.sin(),
                elevation.cos() * azimuth.sin(),
            ),
            ambient: rng.gen_range(0.25..0.5),
        }
    }
}
