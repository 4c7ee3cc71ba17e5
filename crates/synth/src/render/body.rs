//! The body's surface: capsules for limbs and fingers, ellipsoids for head, torso and palms,
//! sized by the subject and coloured by its appearance. World frame.

use egomocap_skeleton::Joint;
use nalgebra::{Matrix3, Rotation3};

use super::primitives::Shape;
use super::scene::{Material, Object, Part};
use crate::appearance::{Appearance, Bottom};
use crate::retarget::BodyPose;
use crate::Subject;

fn frame_from(x: Joint, y: Joint) -> Rotation3<f64> {
    let x = x.try_normalize(1e-12).unwrap_or(Joint::x());
    let y = (y - x * y.dot(&x))
        .try_normalize(1e-12)
        .unwrap_or_else(|| x.cross(&Joint::z()).normalize());
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, x.cross(&y)]))
}

fn obj(shape: Shape, material: Material, part: Part) -> Object {
    Object {
        shape,
        material,
        part,
        casts_shadow: true,
    }
}

/// The body's objects for one frame (world frame).
pub fn body_objects(
    pose: &BodyPose,
    hands: &[[Joint; 21]; 2],
    s: &Subject,
    look: &Appearance,
) -> Vec<Object> {
    let h = s.height;
    let g = s.girth;
    let b = &pose.body;
    let skin = Material::solid(look.skin);
    let up = (b[0] - pose.pelvis)
        .try_normalize(1e-12)
        .unwrap_or(Joint::y());
    let lateral = b[4] - b[1];
    let torso_frame = frame_from(lateral, up);
    let shirt = Material {
        colour: look.shirt,
        pattern: look.shirt_pattern,
        axes: [up, lateral.normalize()],
    };
    let bottom = Material::solid(look.bottom_colour);
    let mut out = Vec::with_capacity(64);

    // Head: skull and face around a centre above and in front of the skull base; hair on top.
    let f = pose.head_forward;
    let hu = (pose.head_up - f * pose.head_up.dot(&f))
        .try_normalize(1e-12)
        .unwrap_or(Joint::y());
    let head_centre = pose.head + hu * (0.05 * h) + f * (0.005 * h);
    let head_rot = frame_from(f.cross(&hu), hu);
    out.push(obj(
        Shape::Ellipsoid {
            centre: head_centre,
            rotation: head_rot,
            radii: Joint::new(0.047 * h, 0.065 * h, 0.057 * h),
        },
        skin,
        Part::Head,
    ));
    out.push(obj(
        Shape::Ellipsoid {
            centre: head_centre + hu * (0.012 * h) - f * (0.012 * h),
            rotation: head_rot,
            radii: Joint::new(
                0.05 * h,
                if look.long_hair { 0.072 } else { 0.062 } * h,
                0.055 * h,
            ),
        },
        Material::solid(look.hair),
        Part::Head,
    ));
    out.push(obj(
        Shape::Capsule {
            a: b[0],
            b: pose.head + hu * (0.01 * h),
            radius: 0.028 * h * g.sqrt(),
        },
        skin,
        Part::Head,
    ));

    // Torso: chest, belly, pelvis.
    let lerp = |t: f64| pose.pelvis + (b[0] - pose.pelvis) * t;
    let torso_len = (b[0] - pose.pelvis).norm();
    out.push(obj(
        Shape::Ellipsoid {
            centre: lerp(0.72),
            rotation: torso_frame,
            radii: Joint::new(0.1 * h * g, 0.2 * torso_len, 0.058 * h * g),
        },
        shirt,
        Part::Torso,
    ));
    out.push(obj(
        Shape::Ellipsoid {
            centre: lerp(0.38),
            rotation: torso_frame,
            radii: Joint::new(0.088 * h * g, 0.25 * torso_len, 0.06 * h * g),
        },
        shirt,
        Part::Torso,
    ));
    out.push(obj(
        Shape::Ellipsoid {
            centre: lerp(0.05),
            rotation: torso_frame,
            radii: Joint::new(0.095 * h * g, 0.12 * torso_len, 0.062 * h * g),
        },
        bottom,
        Part::Torso,
    ));
    for &shoulder in &[1usize, 4] {
        out.push(obj(
            Shape::Sphere {
                centre: b[shoulder],
                radius: 0.03 * h * g,
            },
            shirt,
            Part::Torso,
        ));
    }

    // Arms.
    let sleeve = if look.long_sleeves { shirt } else { skin };
    for (sh, el, wr, upper, fore) in [
        (1, 2, 3, Part::RightUpperArm, Part::RightForearm),
        (4, 5, 6, Part::LeftUpperArm, Part::LeftForearm),
    ] {
        out.push(obj(
            Shape::Capsule {
                a: b[sh],
                b: b[el],
                radius: 0.026 * h * g,
            },
            shirt,
            upper,
        ));
        out.push(obj(
            Shape::Capsule {
                a: b[el],
                b: b[wr],
                radius: 0.02 * h * g,
            },
            sleeve,
            fore,
        ));
    }

    // Legs.
    let (thigh_mat, shin_mat) = match look.bottom {
        Bottom::Trousers => (bottom, bottom),
        Bottom::Shorts | Bottom::Skirt => (bottom, skin),
    };
    for (hip, knee, ankle, toe, parts) in [
        (
            7,
            8,
            9,
            10,
            [Part::RightThigh, Part::RightShin, Part::RightFoot],
        ),
        (
            11,
            12,
            13,
            14,
            [Part::LeftThigh, Part::LeftShin, Part::LeftFoot],
        ),
    ] {
        out.push(obj(
            Shape::Capsule {
                a: b[hip],
                b: b[knee],
                radius: 0.045 * h * g,
            },
            thigh_mat,
            parts[0],
        ));
        out.push(obj(
            Shape::Capsule {
                a: b[knee],
                b: b[ankle],
                radius: 0.031 * h * g,
            },
            shin_mat,
            parts[1],
        ));
        let sole = -Joint::y() * (s.ankle_height * 0.45);
        out.push(obj(
            Shape::Capsule {
                a: b[ankle] + sole,
                b: b[toe] + sole * 0.3,
                radius: 0.024 * h,
            },
            Material::solid(look.shoes),
            parts[2],
        ));
    }
    if look.bottom == Bottom::Skirt {
        let hem = (b[8] + b[12]) / 2.0 * 0.6 + pose.pelvis * 0.4;
        out.push(obj(
            Shape::Capsule {
                a: pose.pelvis,
                b: hem,
                radius: 0.12 * h * g,
            },
            bottom,
            Part::Torso,
        ));
    }

    // Hands: a palm and 15 phalanges each.
    for (hand, part) in [(&hands[0], Part::LeftHand), (&hands[1], Part::RightHand)] {
        let l = s.hand_length;
        let knuckles = (hand[5] + hand[17]) / 2.0;
        let palm_centre = (hand[0] + knuckles) / 2.0;
        let across = hand[5] - hand[17];
        let rot = frame_from(knuckles - hand[0], across);
        out.push(obj(
            Shape::Ellipsoid {
                centre: palm_centre,
                rotation: rot,
                radii: Joint::new(0.27 * l, 0.22 * l, 0.07 * l),
            },
            skin,
            part,
        ));
        for finger in 0..5 {
            let r = if finger == 0 { 0.05 * l } else { 0.043 * l };
            for k in 0..3 {
                let (a, c) = (hand[1 + 4 * finger + k], hand[2 + 4 * finger + k]);
                out.push(obj(
                    Shape::Capsule {
                        a,
                        b: c,
                        radius: r * (1.0 - 0.1 * k as f64),
                    },
                    skin,
                    part,
                ));
            }
        }
    }
    out
}
