//! Skinning and labels on the real rig; expectations computed by hand (Rodrigues rotations about
//! axes rebuilt here from the joints), not by the crate's kinematics.

mod common;
use common::model;
use egomocap_bodymodel::{Pose, Shape, Subject};
use egomocap_skeleton::joints::{BODY_NAMES, HAND_NAMES};
use nalgebra::{UnitQuaternion, Vector3};

/// Rotation of `v` by `angle` about the unit `axis` through `origin` (Rodrigues).
fn rodrigues(
    v: Vector3<f64>,
    origin: Vector3<f64>,
    axis: Vector3<f64>,
    angle: f64,
) -> Vector3<f64> {
    let p = v - origin;
    let (s, c) = angle.sin_cos();
    origin + p * c + axis.cross(&p) * s + axis * axis.dot(&p) * (1.0 - c)
}

/// The rest X axis of `bone` rebuilt from its joints: the roll plane's normal, made
/// perpendicular to the bone.
fn rest_x(sub: &Subject, bone: usize) -> Vector3<f64> {
    let b = &model().rig.bones[bone];
    let j = &sub.skeleton.joints;
    let y = (j[b.tail] - j[b.head]).normalize();
    let [p1, p2, p3] = b.plane.map(|p| j[p]);
    let n = (p3 - p2)
        .normalize()
        .cross(&(p2 - p1).normalize())
        .normalize();
    (n - n.dot(&y) * y).normalize()
}

fn subject() -> Subject {
    model()
        .subject(&Shape {
            gender: 0.9,
            age: 0.6,
            muscle: 0.6,
            height: 0.55,
            ..Shape::default()
        })
        .unwrap()
}

/// Summed weight of vertex `v` on the bones of `ancestor`'s subtree.
fn subtree_weight(v: usize, ancestor: usize) -> f64 {
    let m = model();
    m.weights
        .of(v)
        .filter(|&(b, _)| m.rig.is_in_subtree(b, ancestor))
        .map(|(_, w)| w)
        .sum()
}

#[test]
fn identity_pose_reproduces_the_rest_mesh() {
    let m = model();
    let sub = subject();
    let posed = m.pose(&sub, &Pose::identity(m.rig.bones.len())).unwrap();
    let worst = posed
        .vertices
        .iter()
        .zip(&sub.vertices)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-12, "{worst}");
    for (i, b) in m.rig.bones.iter().enumerate() {
        assert!((posed.skeleton.heads[i] - sub.skeleton.joints[b.head]).norm() < 1e-12);
        assert!((posed.skeleton.tails[i] - sub.skeleton.joints[b.tail]).norm() < 1e-12);
    }
}

#[test]
fn one_bone_moves_only_its_subtree_as_a_hand_computed_blend() {
    let m = model();
    let sub = subject();
    let b = m.rig.bone("lowerarm01.L").unwrap();
    let angle = 0.7;
    let mut pose = Pose::identity(m.rig.bones.len());
    pose.rotations[b] = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), angle);
    let posed = m.pose(&sub, &pose).unwrap();
    let (head, axis) = (sub.skeleton.joints[m.rig.bones[b].head], rest_x(&sub, b));
    let (mut moved, mut weighted) = (0, 0);
    for (v, (&p, &x)) in posed.vertices.iter().zip(&sub.vertices).enumerate() {
        let s = subtree_weight(v, b);
        // Every bone of the subtree moves rigidly with `b`, so the blend has two terms.
        let want = (1.0 - s) * x + s * rodrigues(x, head, axis, angle);
        assert!((p - want).norm() < 1e-9, "vertex {v}: {p} vs {want}");
        if s == 0.0 {
            // Unmoved up to rounding (the unmoved bones' P·B⁻¹ is the identity to ~1e-15).
            assert!(
                (p - x).norm() < 1e-12,
                "vertex {v} has no weight under lowerarm01.L but moved"
            );
        } else {
            weighted += 1;
            moved += usize::from((p - x).norm() > 1e-6);
        }
    }
    assert!(
        weighted > 500 && moved as f64 > 0.99 * weighted as f64,
        "{moved}/{weighted}"
    );
    // The joints: the bone's own head stays, the wrist swings about the elbow axis.
    let w = m.rig.bone("wrist.L").unwrap();
    let wrist = sub.skeleton.joints[m.rig.bones[w].head];
    assert!((posed.skeleton.heads[b] - head).norm() < 1e-12);
    assert!((posed.skeleton.heads[w] - rodrigues(wrist, head, axis, angle)).norm() < 1e-9);
    let other = m.rig.bone("wrist.R").unwrap();
    assert!(
        (posed.skeleton.heads[other] - sub.skeleton.joints[m.rig.bones[other].head]).norm() < 1e-12
    );
}

#[test]
fn two_chained_bones_compose_by_hand() {
    let m = model();
    let sub = subject();
    let (ua, la) = (
        m.rig.bone("upperarm01.R").unwrap(),
        m.rig.bone("lowerarm01.R").unwrap(),
    );
    let (a1, a2) = (-0.5, 0.9);
    let mut pose = Pose::identity(m.rig.bones.len());
    pose.rotations[ua] = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a1);
    pose.rotations[la] = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a2);
    pose.root_translation = Vector3::new(0.3, -0.2, 1.0);
    let posed = m.pose(&sub, &pose).unwrap();
    let t = pose.root_translation;
    let (h1, x1) = (sub.skeleton.joints[m.rig.bones[ua].head], rest_x(&sub, ua));
    let (h2, x2) = (sub.skeleton.joints[m.rig.bones[la].head], rest_x(&sub, la));
    let m1 = |v: Vector3<f64>| rodrigues(v, h1, x1, a1);
    // The forearm's axis and elbow are carried by the upper arm first.
    let (h2m, x2m) = (m1(h2), m1(h2 + x2) - m1(h2));
    let m2 = |v: Vector3<f64>| rodrigues(m1(v), h2m, x2m.normalize(), a2);
    // About 40 arm vertices from most to least forearm weight, and three elsewhere.
    let mut arm: Vec<usize> = (0..sub.vertices.len())
        .filter(|&v| subtree_weight(v, ua) > 0.0)
        .collect();
    arm.sort_by(|&a, &b| subtree_weight(b, la).total_cmp(&subtree_weight(a, la)));
    let mut check: Vec<usize> = arm.iter().step_by(arm.len() / 40).copied().collect();
    check.extend([0, 5134, 13379]);
    for v in check {
        let x = sub.vertices[v];
        let (s1, s2) = (subtree_weight(v, ua), subtree_weight(v, la));
        let want = (1.0 - s1) * x + (s1 - s2) * m1(x) + s2 * m2(x) + t;
        assert!((posed.vertices[v] - want).norm() < 1e-9, "vertex {v}");
    }
}

#[test]
fn rigid_root_rotation_rotates_everything() {
    let m = model();
    let sub = subject();
    let mut pose = Pose::identity(m.rig.bones.len());
    let q = UnitQuaternion::from_euler_angles(0.3, -1.1, 0.4);
    pose.rotations[0] = q;
    pose.root_translation = Vector3::new(2.0, 0.5, -1.0);
    let posed = m.pose(&sub, &pose).unwrap();
    // In mesh axes the root's rotation is B q Bᵀ with B the root's rest rotation, whose X is
    // rebuilt from the joints; Y is along the root bone, Z = X × Y.
    let b = &m.rig.bones[0];
    let j = &sub.skeleton.joints;
    let y = (j[b.tail] - j[b.head]).normalize();
    let x = rest_x(&sub, 0);
    let rest = nalgebra::Matrix3::from_columns(&[x, y, x.cross(&y)]);
    let r = rest * q.to_rotation_matrix().matrix() * rest.transpose();
    let h = j[b.head];
    for (v, (&p, &x0)) in posed.vertices.iter().zip(&sub.vertices).enumerate() {
        let want = h + r * (x0 - h) + pose.root_translation;
        assert!((p - want).norm() < 1e-9, "vertex {v}");
    }
    for (i, bone) in m.rig.bones.iter().enumerate() {
        let want = h + r * (j[bone.tail] - h) + pose.root_translation;
        assert!(
            (posed.skeleton.tails[i] - want).norm() < 1e-9,
            "{}",
            bone.name
        );
    }
}

#[test]
fn pose_of_the_wrong_length_is_an_error() {
    let m = model();
    let e = m
        .pose(&subject(), &Pose::identity(3))
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 rotations") && e.contains("163 bones"), "{e}");
}

#[test]
fn labels_at_rest_are_anatomical_and_in_metres() {
    let m = model();
    let sub = m
        .subject(&Shape {
            gender: 1.0,
            ..Shape::default()
        })
        .unwrap();
    let posed = m.pose(&sub, &Pose::identity(m.rig.bones.len())).unwrap();
    let l = m.labels(&sub, &posed.skeleton);
    assert_eq!(BODY_NAMES.len(), l.body.len());
    assert_eq!(HAND_NAMES.len(), l.left_hand.len());
    let idx = |n: &str| BODY_NAMES.iter().position(|x| *x == n).unwrap();
    // Sides: the body's left is +X (DATA.md).
    for (i, n) in BODY_NAMES.iter().enumerate() {
        if n.starts_with("right") {
            assert!(l.body[i].x < -0.05, "{n} {}", l.body[i]);
        } else if n.starts_with("left") {
            assert!(l.body[i].x > 0.05, "{n} {}", l.body[i]);
        } else {
            assert!(l.body[i].x.abs() < 1e-6, "{n}");
        }
    }
    for side in ["left", "right"] {
        let y = |j: &str| l.body[idx(&format!("{side}_{j}"))].y;
        // A pose: each joint lower than the one above it; the floor at y = 0.
        assert!(l.body[idx("neck")].y > y("shoulder") - 0.05);
        assert!(y("shoulder") > y("elbow") && y("elbow") > y("wrist"));
        assert!(y("hip") > y("knee") && y("knee") > y("ankle") && y("ankle") > y("foot"));
        assert!(
            y("foot") > 0.0 && y("foot") < 0.06 && y("ankle") < 0.12,
            "{}",
            y("ankle")
        );
        // The ball is in front of the ankle (the body faces +Z).
        assert!(
            l.body[idx(&format!("{side}_foot"))].z > l.body[idx(&format!("{side}_ankle"))].z + 0.08
        );
    }
    // A 173 cm man: neck 1.4–1.55 m up, hips 0.85–1.0 m (anthropometric tables).
    assert!((1.40..1.55).contains(&l.body[0].y), "{}", l.body[0].y);
    assert!((0.85..1.0).contains(&l.body[idx("left_hip")].y));
    for (hand, wrist) in [(&l.left_hand, 6), (&l.right_hand, 3)] {
        assert_eq!(hand[0], l.body[wrist]);
        // Hand length (wrist to middle fingertip) of an adult man: about 19 cm.
        let len = (hand[12] - hand[0]).norm();
        assert!((0.16..0.22).contains(&len), "{len}");
        // Each finger's joints run outwards from the wrist.
        for f in 0..5 {
            let d: Vec<f64> = (1..=4)
                .map(|k| (hand[4 * f + k] - hand[0]).norm())
                .collect();
            assert!(d.windows(2).all(|w| w[1] > w[0]), "finger {f}: {d:?}");
        }
    }
    // Labels follow the root translation: 1 dm in MakeHuman is 0.1 m in the world.
    let mut pose = Pose::identity(m.rig.bones.len());
    pose.root_translation = Vector3::new(1.0, 2.0, -3.0);
    let moved = m.labels(&sub, &m.pose(&sub, &pose).unwrap().skeleton);
    for (a, b) in moved.body.iter().zip(&l.body) {
        assert!((a - b - Vector3::new(0.1, 0.2, -0.3)).norm() < 1e-12);
    }
}
