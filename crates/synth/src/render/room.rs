//! Rooms: a floor, walls, furniture (tables, chairs, shelves, boxes) and clutter with procedural
//! colours, and the light. World frame, Y up, floor at y = 0, metres.
//!
//! Furniture stands outside the floor area the motion covers, so it never cuts through the
//! body; the props a motion needs (a seat to sit on, a desk to type at) are placed from the
//! retargeted poses as [`Fixture`]s and may be as close as the pose allows.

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
    /// How busy the room is.
    pub style: RoomStyle,
}

/// How much stands in a room.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoomStyle {
    /// Plain floor and walls, no furniture besides what the motion needs.
    Studio,
    /// A few pieces of furniture.
    Furnished,
    /// Many pieces, with small clutter on the floor and on tables.
    Cluttered,
}

/// A prop placed for the motion, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fixture {
    /// A chair or stool whose seat top is at `top` (x, height, z), the sitter facing `facing`
    /// (horizontal unit vector).
    Seat { top: Joint, facing: Joint },
    /// A desk whose front edge's middle is at `edge` (x, top height, z), extending along
    /// `facing` away from the person.
    Desk { edge: Joint, facing: Joint },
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

/// A random surface material whose pattern runs along `axes`.
fn material<R: Rng>(rng: &mut R, lo: f32, hi: f32, axes: [Joint; 2]) -> Material {
    Material {
        colour: colour(rng, lo, hi),
        pattern: pattern(rng),
        axes,
    }
}

/// Builds furniture out of boxes in a local frame: origin on the floor, `facing` = local +z.
struct Builder {
    origin: Joint,
    rotation: Rotation3<f64>,
    objects: Vec<Object>,
}

impl Builder {
    fn new(origin: Joint, facing: Joint) -> Self {
        let f = Joint::new(facing.x, 0.0, facing.z)
            .try_normalize(1e-9)
            .unwrap_or(Joint::z());
        let yaw = f.x.atan2(f.z);
        Builder {
            origin,
            rotation: Rotation3::from_axis_angle(&Joint::y_axis(), yaw),
            objects: Vec::new(),
        }
    }

    /// A box with local centre `c` and half extents `half`.
    fn cuboid(&mut self, c: Joint, half: Joint, material: Material) {
        self.objects.push(Object {
            shape: Shape::Cuboid {
                centre: self.origin + self.rotation * c,
                rotation: self.rotation,
                half,
            },
            material,
            part: Part::Scene,
            casts_shadow: true,
        });
    }

    /// A sphere at local `c` (mugs, balls, plant pots).
    fn sphere(&mut self, c: Joint, radius: f64, material: Material) {
        self.objects.push(Object {
            shape: Shape::Sphere {
                centre: self.origin + self.rotation * c,
                radius,
            },
            material,
            part: Part::Scene,
            casts_shadow: true,
        });
    }
}

/// Four legs under a rectangle of half size (`hx`, `hz`) reaching height `h`.
fn legs(b: &mut Builder, hx: f64, hz: f64, h: f64, thick: f64, m: Material) {
    for (sx, sz) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
        b.cuboid(
            Joint::new(sx * (hx - thick), h / 2.0, sz * (hz - thick)),
            Joint::new(thick, h / 2.0, thick),
            m,
        );
    }
}

/// Small things on a surface at height `top` spanning local x in ±`hx` and z in `zs`.
fn clutter<R: Rng>(rng: &mut R, b: &mut Builder, hx: f64, zs: (f64, f64), top: f64) {
    if zs.0 >= zs.1 {
        return;
    }
    for _ in 0..rng.gen_range(1..=4) {
        let (x, z) = (
            rng.gen_range(-hx * 0.85..hx * 0.85),
            rng.gen_range(zs.0..zs.1),
        );
        let m = material(rng, 0.05, 0.95, [Joint::x(), Joint::y()]);
        if rng.gen_bool(0.6) {
            // Books, boxes, a monitor.
            let half = Joint::new(
                rng.gen_range(0.04..0.2),
                rng.gen_range(0.01..0.15),
                rng.gen_range(0.04..0.15),
            );
            b.cuboid(Joint::new(x, top + half.y, z), half, m);
        } else {
            let r = rng.gen_range(0.03..0.07);
            b.sphere(Joint::new(x, top + r, z), r, m);
        }
    }
}

fn table<R: Rng>(rng: &mut R, b: &mut Builder, items: bool) {
    let (hx, hz) = (rng.gen_range(0.35..0.8), rng.gen_range(0.3..0.5));
    let h = rng.gen_range(0.68..0.78);
    let wood = material(rng, 0.15, 0.8, [Joint::x(), Joint::z()]);
    b.cuboid(
        Joint::new(0.0, h - 0.02, 0.0),
        Joint::new(hx, 0.02, hz),
        wood,
    );
    legs(b, hx, hz, h - 0.04, 0.025, wood);
    if items {
        clutter(rng, b, hx, (-hz * 0.85, hz * 0.85), h);
    }
}

fn chair<R: Rng>(rng: &mut R, b: &mut Builder, seat: f64, back: bool) {
    let m = material(rng, 0.1, 0.85, [Joint::x(), Joint::z()]);
    let half = rng.gen_range(0.19..0.24);
    b.cuboid(
        Joint::new(0.0, seat - 0.025, 0.0),
        Joint::new(half, 0.025, half),
        m,
    );
    legs(b, half, half, seat - 0.05, 0.02, m);
    if back {
        let h = rng.gen_range(0.35..0.5);
        b.cuboid(
            Joint::new(0.0, seat + h / 2.0, -half + 0.015),
            Joint::new(half, h / 2.0, 0.015),
            m,
        );
    }
}

fn shelf<R: Rng>(rng: &mut R, b: &mut Builder) {
    let (hx, hz, h) = (
        rng.gen_range(0.3..0.7),
        rng.gen_range(0.15..0.25),
        rng.gen_range(0.8..2.0),
    );
    let m = material(rng, 0.1, 0.85, [Joint::x(), Joint::y()]);
    for sx in [-1.0, 1.0] {
        b.cuboid(
            Joint::new(sx * (hx - 0.01), h / 2.0, 0.0),
            Joint::new(0.01, h / 2.0, hz),
            m,
        );
    }
    b.cuboid(
        Joint::new(0.0, h / 2.0, -hz + 0.005),
        Joint::new(hx, h / 2.0, 0.005),
        m,
    );
    let boards = ((h / 0.4) as usize).max(2);
    for k in 0..=boards {
        let y = 0.01 + (h - 0.02) * k as f64 / boards as f64;
        b.cuboid(Joint::new(0.0, y, 0.0), Joint::new(hx, 0.01, hz), m);
        if k < boards && rng.gen_bool(0.7) {
            clutter(rng, b, hx, (-hz * 0.85, hz * 0.85), y + 0.01);
        }
    }
}

fn crate_box<R: Rng>(rng: &mut R, b: &mut Builder) {
    let half = Joint::new(
        rng.gen_range(0.15..0.6),
        rng.gen_range(0.1..0.55),
        rng.gen_range(0.15..0.6),
    );
    let m = material(rng, 0.1, 0.9, [Joint::x(), Joint::y()]);
    b.cuboid(Joint::new(0.0, half.y, 0.0), half, m);
}

/// Moves a piece of furniture straight away from `centre` until every bounding sphere of it is
/// at least `clear` from `centre` horizontally.
fn push_out(objects: &mut [Object], centre: Joint, clear: f64) {
    let flat = |p: Joint| Joint::new(p.x - centre.x, 0.0, p.z - centre.z);
    let spheres: Vec<(Joint, f64)> = objects.iter().filter_map(|o| o.shape.bounds()).collect();
    let Some(mid) = spheres
        .iter()
        .map(|(c, _)| flat(*c))
        .sum::<Joint>()
        .try_normalize(1e-9)
    else {
        return;
    };
    let deficit = spheres
        .iter()
        .map(|(c, r)| clear + r - flat(*c).dot(&mid))
        .fold(0.0f64, f64::max);
    if deficit > 0.0 {
        let shift = nalgebra::Isometry3::translation(mid.x * deficit, 0.0, mid.z * deficit);
        for o in objects.iter_mut() {
            o.shape = super::scene::transform_shape(&o.shape, &shift);
        }
    }
}

impl Room {
    /// A random room around `area` (the extent of the motion on the floor, min and max xz) with
    /// no fixtures.
    pub fn sample<R: Rng>(rng: &mut R, area: ([f64; 2], [f64; 2])) -> Self {
        Room::sample_with(rng, area, &[])
    }

    /// A random room: floor and four walls 2–5 m from the centre of `area`; a studio (20 %),
    /// furnished (0–6 pieces, 55 %) or cluttered (6–12 pieces and floor clutter, 25 %) outside
    /// `area`; the `fixtures` the motion needs; a light from 30–75° above the horizon.
    pub fn sample_with<R: Rng>(
        rng: &mut R,
        area: ([f64; 2], [f64; 2]),
        fixtures: &[Fixture],
    ) -> Self {
        let (lo, hi) = area;
        let centre = Joint::new((lo[0] + hi[0]) / 2.0, 0.0, (lo[1] + hi[1]) / 2.0);
        let style = match rng.gen_range(0.0..1.0) {
            x if x < 0.2 => RoomStyle::Studio,
            x if x < 0.75 => RoomStyle::Furnished,
            _ => RoomStyle::Cluttered,
        };
        let plain = |m: Material| {
            if style == RoomStyle::Studio {
                Material::solid(m.colour)
            } else {
                m
            }
        };
        let mut objects = Vec::new();
        let (x, z) = (Joint::x(), Joint::z());
        let floor = material(rng, 0.15, 0.8, [x, z]);
        objects.push(Object {
            shape: Shape::Plane {
                point: Joint::zeros(),
                normal: Joint::y(),
            },
            material: plain(floor),
            part: Part::Scene,
            casts_shadow: false,
        });
        let half = [(hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0];
        for (normal, extent) in [(-x, half[0]), (x, half[0]), (-z, half[1]), (z, half[1])] {
            let d = extent + rng.gen_range(2.0..5.0);
            let along = Joint::y().cross(&normal);
            let wall = material(rng, 0.3, 0.95, [along, Joint::y()]);
            objects.push(Object {
                shape: Shape::Plane {
                    point: centre - normal * d,
                    normal,
                },
                material: plain(wall),
                part: Part::Scene,
                casts_shadow: false,
            });
        }
        let pieces = match style {
            RoomStyle::Studio => 0,
            RoomStyle::Furnished => rng.gen_range(0..=6),
            RoomStyle::Cluttered => rng.gen_range(6..=12),
        };
        // Everything in the area is within `radius` of its centre; furniture keeps `clear`.
        let radius = half[0].hypot(half[1]);
        let clear = radius + 0.25;
        for _ in 0..pieces {
            let angle = rng.gen_range(0.0..std::f64::consts::TAU);
            let dist = radius + rng.gen_range(0.8..2.2);
            let at = centre + Joint::new(angle.cos(), 0.0, angle.sin()) * dist;
            // Most furniture faces the middle of the room, give or take.
            let facing = (centre - at).normalize();
            let turn = Rotation3::from_axis_angle(&Joint::y_axis(), rng.gen_range(-0.6..0.6));
            let mut b = Builder::new(at, turn * facing);
            match rng.gen_range(0..4) {
                0 => {
                    let items = rng.gen_bool(0.6);
                    table(rng, &mut b, items)
                }
                1 => {
                    let seat = rng.gen_range(0.42..0.5);
                    let back = rng.gen_bool(0.7);
                    chair(rng, &mut b, seat, back)
                }
                2 => shelf(rng, &mut b),
                _ => crate_box(rng, &mut b),
            }
            push_out(&mut b.objects, centre, clear);
            objects.extend(b.objects);
        }
        if style == RoomStyle::Cluttered {
            // Small things on the floor just outside the motion's reach, where they can hide
            // a foot from the camera.
            for _ in 0..rng.gen_range(2..=6) {
                let angle = rng.gen_range(0.0..std::f64::consts::TAU);
                let at = centre
                    + Joint::new(angle.cos(), 0.0, angle.sin()) * (clear + rng.gen_range(0.1..0.5));
                let mut b = Builder::new(at, Joint::z());
                clutter(rng, &mut b, 0.15, (-0.15, 0.15), 0.0);
                push_out(&mut b.objects, centre, clear);
                objects.extend(b.objects);
            }
        }
        for fixture in fixtures {
            match *fixture {
                Fixture::Seat { top, facing } => {
                    let mut b = Builder::new(Joint::new(top.x, 0.0, top.z), facing);
                    let back = rng.gen_bool(0.6);
                    chair(rng, &mut b, top.y, back);
                    objects.extend(b.objects);
                }
                Fixture::Desk { edge, facing } => {
                    let (hx, hz) = (rng.gen_range(0.5..0.8), rng.gen_range(0.3..0.45));
                    let mut b = Builder::new(Joint::new(edge.x, 0.0, edge.z), facing);
                    let top = edge.y;
                    let wood = material(rng, 0.15, 0.8, [Joint::x(), Joint::z()]);
                    b.cuboid(
                        Joint::new(0.0, top - 0.02, hz),
                        Joint::new(hx, 0.02, hz),
                        wood,
                    );
                    // Legs at the far corners and well to the sides, clear of the knees.
                    for (sx, sz) in [(-1.0, 0.05), (1.0, 0.05), (-1.0, 1.9), (1.0, 1.9)] {
                        b.cuboid(
                            Joint::new(sx * (hx - 0.03), (top - 0.04) / 2.0, sz * hz),
                            Joint::new(0.025, (top - 0.04) / 2.0, 0.025),
                            wood,
                        );
                    }
                    // A keyboard or a laptop under the hands.
                    let kb = material(rng, 0.03, 0.6, [Joint::x(), Joint::z()]);
                    b.cuboid(
                        Joint::new(0.0, top + 0.01, 0.17),
                        Joint::new(rng.gen_range(0.18..0.24), 0.01, 0.08),
                        kb,
                    );
                    if rng.gen_bool(0.7) {
                        clutter(rng, &mut b, hx, (0.35, 2.0 * hz * 0.92), top);
                    }
                    objects.extend(b.objects);
                }
            }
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
            style,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Whether a point is inside any piece of furniture (anything but the floor and walls).
    fn inside_furniture(room: &Room, p: &Joint) -> bool {
        room.objects
            .iter()
            .any(|o| o.shape.bounds().is_some() && o.shape.contains(p))
    }

    #[test]
    fn furniture_stays_out_of_the_motion_area_and_stands_on_the_floor() {
        let area = ([-0.8, -0.5], [0.6, 0.9]);
        let mut styles = std::collections::HashSet::new();
        for seed in 0..40 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let room = Room::sample(&mut rng, area);
            styles.insert(format!("{:?}", room.style));
            for x in (0..=14).map(|i| -0.8 + 0.1 * i as f64) {
                for z in (0..=14).map(|i| -0.5 + 0.1 * i as f64) {
                    for y in [0.05, 0.5, 1.0, 1.5] {
                        assert!(
                            !inside_furniture(&room, &Joint::new(x, y, z)),
                            "seed {seed}: furniture at ({x}, {y}, {z})"
                        );
                    }
                }
            }
            for o in &room.objects {
                if let Some((c, r)) = o.shape.bounds() {
                    assert!(c.y + r > 0.0 && c.y - r < 2.6, "seed {seed}: {:?}", o.shape);
                }
            }
        }
        assert_eq!(
            styles.len(),
            3,
            "studio, furnished and cluttered rooms: {styles:?}"
        );
    }

    #[test]
    fn fixtures_put_a_seat_top_and_a_desk_top_where_asked() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let seat = Joint::new(0.3, 0.47, -0.2);
        let edge = Joint::new(0.3, 0.72, 0.3);
        let facing = Joint::z();
        let room = Room::sample_with(
            &mut rng,
            ([-0.5, -0.5], [0.5, 0.5]),
            &[
                Fixture::Seat { top: seat, facing },
                Fixture::Desk { edge, facing },
            ],
        );
        // Just below the seat top there is a seat, just above it nothing.
        assert!(inside_furniture(&room, &(seat - Joint::y() * 0.01)));
        assert!(!inside_furniture(&room, &(seat + Joint::y() * 0.01)));
        // The desk top starts at its front edge.
        let on_desk = edge + facing * 0.3;
        assert!(inside_furniture(&room, &(on_desk - Joint::y() * 0.01)));
        assert!(!inside_furniture(
            &room,
            &(edge - facing * 0.05 - Joint::y() * 0.01)
        ));
    }
}
