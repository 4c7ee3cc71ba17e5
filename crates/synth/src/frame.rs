//! One synthetic frame: the scene in the camera frame, its rendering and its labels.

use egomocap_geometry::FisheyeCamera;
use egomocap_skeleton::Joint;

use crate::appearance::Appearance;
use crate::motion::EgoFrame;
use crate::render::body::body_objects;
use crate::render::raycast::{render, RayTable, Rendered};
use crate::render::room::Room;
use crate::render::scene::{transform_shape, Object, Part, Scene};
use crate::Subject;

/// The frame's scene (body + room) in the camera frame.
pub fn frame_scene(frame: &EgoFrame, subject: &Subject, look: &Appearance, room: &Room) -> Scene {
    let mut objects: Vec<Object> = body_objects(&frame.world, &frame.world_hands, subject, look);
    objects.extend(room.objects.iter().cloned());
    in_camera_frame(frame, room, objects, 0)
}

/// World-frame objects of `frame` as a camera-frame scene lit by `room`; the last
/// `shadow_only` objects cast shadows without being seen.
fn in_camera_frame(
    frame: &EgoFrame,
    room: &Room,
    mut objects: Vec<Object>,
    shadow_only: usize,
) -> Scene {
    let to_cam = frame.cam_to_world.inverse();
    for o in &mut objects {
        o.shape = transform_shape(&o.shape, &to_cam);
        o.material.axes = o.material.axes.map(|a| to_cam.transform_vector(&a));
    }
    Scene {
        objects,
        light: to_cam.transform_vector(&room.light),
        ambient: room.ambient,
        shadow_only,
    }
}

/// The frame's room (camera frame) without a body to see: what the mesh body is composited
/// over. The capsule body of `subject` on the frame's (relabelled) joints is there as
/// shadow casters only, so the person's shadow falls on the floor and furniture.
pub fn room_scene(frame: &EgoFrame, subject: &Subject, look: &Appearance, room: &Room) -> Scene {
    let mut objects: Vec<Object> = room.objects.clone();
    let casters = body_objects(&frame.world, &frame.world_hands, subject, look);
    let shadow_only = casters.len();
    objects.extend(casters);
    in_camera_frame(frame, room, objects, shadow_only)
}

/// Body parts a joint's own surface may belong to, for the visibility test.
pub(crate) fn own_parts(joint: usize) -> &'static [Part] {
    use Part::*;
    match joint {
        0 => &[Torso, Head],
        1 => &[Torso, RightUpperArm],
        2 => &[RightUpperArm, RightForearm],
        3 => &[RightForearm, RightHand],
        4 => &[Torso, LeftUpperArm],
        5 => &[LeftUpperArm, LeftForearm],
        6 => &[LeftForearm, LeftHand],
        7 => &[Torso, RightThigh],
        8 => &[RightThigh, RightShin],
        9 => &[RightShin, RightFoot],
        10 => &[RightFoot],
        11 => &[Torso, LeftThigh],
        12 => &[LeftThigh, LeftShin],
        13 => &[LeftShin, LeftFoot],
        _ => &[LeftFoot],
    }
}

/// Whether a joint (camera frame) is seen: inside the field of view, and the first surface
/// along its ray is one of `parts` no more than `depth_tol` metres in front of it.
fn visible<C: FisheyeCamera>(
    scene: &Scene,
    camera: &C,
    p: &Joint,
    parts: &[Part],
    depth_tol: f64,
) -> bool {
    if !camera.sees_direction(*p) {
        return false;
    }
    let dist = p.norm();
    let dir = p / dist;
    match scene.trace(&Joint::zeros(), &dir) {
        None => true,
        Some((hit, i)) => {
            hit.t >= dist - 1e-6
                || (parts.contains(&scene.objects[i].part) && dist - hit.t <= depth_tol)
        }
    }
}

/// Visibility of body-15 and both hands (left, right), in that order.
pub fn visibility<C: FisheyeCamera>(
    scene: &Scene,
    camera: &C,
    frame: &EgoFrame,
    subject: &Subject,
) -> ([bool; 15], [bool; 21], [bool; 21]) {
    let limb_tol = 0.1 * subject.height * subject.girth;
    let body =
        std::array::from_fn(|j| visible(scene, camera, &frame.body[j], own_parts(j), limb_tol));
    let hand_tol = 0.03;
    let left = std::array::from_fn(|j| {
        visible(
            scene,
            camera,
            &frame.left_hand[j],
            &[Part::LeftHand],
            hand_tol,
        )
    });
    let right = std::array::from_fn(|j| {
        visible(
            scene,
            camera,
            &frame.right_hand[j],
            &[Part::RightHand],
            hand_tol,
        )
    });
    (body, left, right)
}

/// Visibility of body-15 and both hands (left, right) with the mesh body: a joint is seen when
/// it is inside the field of view, no room surface along its ray is nearer (`room`, traced as
/// [`visibility`] does), and the mesh at its pixel of the render (`project`: camera frame →
/// the render's pixels) is either farther or one of the joint's parts no more than the
/// tolerance in front of it (the same tolerances as the capsule body's: 0.1 × height for the
/// body, 3 cm for the hands). A joint outside the render is judged by the room alone.
pub fn visibility_mesh<C: FisheyeCamera>(
    room: &Scene,
    camera: &C,
    frame: &EgoFrame,
    subject: &Subject,
    mesh: &crate::mesh::raster::MeshImage,
    project: impl Fn(&Joint) -> Option<[f64; 2]>,
) -> ([bool; 15], [bool; 21], [bool; 21]) {
    let seen = |p: &Joint, parts: &[Part], tol: f64| {
        // The room has no body parts, so this is the room's test alone.
        if !visible(room, camera, p, &[], 0.0) {
            return false;
        }
        let Some([x, y]) = project(p) else {
            return true;
        };
        let (x, y) = (x.round(), y.round());
        if x < 0.0 || y < 0.0 || x >= mesh.width as f64 || y >= mesh.height as f64 {
            return true;
        }
        let i = y as usize * mesh.width + x as usize;
        let (dist, d) = (p.norm(), f64::from(mesh.depth[i]));
        d >= dist - 1e-6 || (parts.iter().any(|q| *q as u8 == mesh.part[i]) && dist - d <= tol)
    };
    let limb_tol = 0.1 * subject.height * subject.girth;
    let body = std::array::from_fn(|j| seen(&frame.body[j], own_parts(j), limb_tol));
    let left = std::array::from_fn(|j| seen(&frame.left_hand[j], &[Part::LeftHand], 0.03));
    let right = std::array::from_fn(|j| seen(&frame.right_hand[j], &[Part::RightHand], 0.03));
    (body, left, right)
}

/// Renders a frame's scene with precomputed rays.
pub fn render_frame(scene: &Scene, rays: &RayTable) -> Rendered {
    render(scene, rays)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{ego_sequence, SequenceSetup};
    use crate::test_data::cmu_walk;
    use egomocap_geometry::{ImageTransform, OcamCalib, Resampled};
    use rand::SeedableRng;

    #[test]
    fn rendered_frames_show_the_body_where_its_visible_joints_project() {
        let track = cmu_walk();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let setup = SequenceSetup::sample(&mut rng, track.body.len(), track.fps, &[]);
        let look = Appearance::sample(&mut rng);
        let seq = ego_sequence(&track, &setup);
        let room = Room::sample(&mut rng, ([-3.0, -3.0], [3.0, 3.0]));
        let full = OcamCalib::builtin_01_12();
        let cam = Resampled::new(
            full.clone(),
            ImageTransform::crop((128, 0), (1024, 1024)).then_resize((256, 256)),
        )
        .unwrap();
        let rays = RayTable::new(&cam, 1);
        let mut checked = 0;
        let mut hidden = 0;
        for f in [0, 300, 600, 900] {
            let scene = frame_scene(&seq[f], &setup.subject, &look, &room);
            let img = render_frame(&scene, &rays);
            let body_pixels = img.part.iter().filter(|&&p| (1..=14).contains(&p)).count();
            assert!(
                body_pixels > 2000,
                "frame {f}: only {body_pixels} body pixels"
            );
            let (vis, _, _) = visibility(&scene, &full, &seq[f], &setup.subject);
            for (j, _) in vis.iter().enumerate().filter(|(_, v)| **v) {
                let px = cam.project(seq[f].body[j]).unwrap();
                let (x, y) = (px.x.round() as i64, px.y.round() as i64);
                if x < 1 || y < 1 || x >= 255 || y >= 255 {
                    continue;
                }
                // Within a pixel of the projection the segmentation shows one of the joint's parts.
                let near: Vec<u8> = (-1..=1)
                    .flat_map(|dy| (-1..=1).map(move |dx| ((y + dy) * 256 + x + dx) as usize))
                    .map(|i| img.part[i])
                    .collect();
                let parts = own_parts(j);
                assert!(
                    near.iter().any(|p| parts.iter().any(|q| *q as u8 == *p)),
                    "frame {f} joint {j}: parts {near:?}"
                );
                checked += 1;
            }
            // Hidden joints inside the field of view are really behind something: the rendered
            // depth along their pixel is nearer than the joint.
            for (j, _) in vis.iter().enumerate().filter(|(_, v)| !**v) {
                let p = seq[f].body[j];
                let Ok(px) = cam.project(p) else { continue };
                let (x, y) = (px.x.round() as i64, px.y.round() as i64);
                if !full.sees_direction(p) || x < 1 || y < 1 || x >= 255 || y >= 255 {
                    continue;
                }
                let nearest = (-1..=1)
                    .flat_map(|dy| (-1..=1).map(move |dx| ((y + dy) * 256 + x + dx) as usize))
                    .map(|i| img.depth[i])
                    .filter(|d| *d > 0.0)
                    .fold(f32::MAX, f32::min);
                assert!(
                    f64::from(nearest) < p.norm() - 0.01,
                    "frame {f} joint {j}: hidden, but the surface at its pixel is {nearest} m away and the joint {} m",
                    p.norm()
                );
                hidden += 1;
            }
        }
        assert!(checked > 20, "only {checked} visible joints checked");
        assert!(hidden > 0, "no hidden joint checked");
    }
}
