//! A side view of the skeletons: what an overlay on the fisheye image cannot show, how far
//! along its ray each joint is. Orthographic, upright and with the wearer's forward to the right,
//! the camera at a fixed place, so that panels of one sequence compare at a glance.

use egomocap_geometry::Pixel;
use egomocap_skeleton::Joint;
use image::{Rgb, RgbImage};

/// The panel covers this many metres on each side: the camera sits [`ABOVE`] below its top and
/// [`BEHIND`] from its left, which leaves a standing adult and their reach inside.
const EXTENT_M: f64 = 2.3;
/// Metres of panel above the camera.
const ABOVE: f64 = 0.35;
/// Metres of panel behind the camera.
const BEHIND: f64 = 1.0;
/// Grid spacing, metres.
const GRID_M: f64 = 0.5;
const BACKGROUND: Rgb<u8> = Rgb([28, 28, 28]);
const GRID: Rgb<u8> = Rgb([52, 52, 52]);
const AXES: Rgb<u8> = Rgb([78, 78, 78]);
const CAMERA: Rgb<u8> = Rgb([235, 235, 235]);

// Body-15 joints (mo2cap2 order) the view is fitted to.
const NECK: usize = 0;
const FEET: [(usize, usize); 2] = [(9, 10), (13, 14)]; // (ankle, toe), right then left

/// An orthographic view of camera-frame points (metres) onto a square panel of `size` pixels:
/// horizontal = the wearer's forward, vertical = up, both fitted to a file's bodies.
#[derive(Debug, Clone, PartialEq)]
pub struct SideView {
    /// Unit vector, camera frame: the wearer's forward (right on the panel).
    pub forward: Joint,
    /// Unit vector, camera frame: up (up on the panel).
    pub up: Joint,
    size: u32,
}

impl SideView {
    /// Up is the mean direction from the ankles' midpoint to the neck over `bodies` (body-15,
    /// camera frame), forward the mean ankle-to-toe direction made perpendicular to it. One
    /// view for a whole sequence: the camera sits still on the head, so the wearer's crouches
    /// and bows show as such instead of being turned upright. Without a usable body (every joint at
    /// one point) the camera's −z is up and its −y forward, how a head-mounted camera looking
    /// down at its wearer usually sits.
    pub fn fit(bodies: &[[Joint; 15]], size: u32) -> Self {
        let mut up = Joint::zeros();
        let mut foot = Joint::zeros();
        for b in bodies {
            let ankles = (b[FEET[0].0] + b[FEET[1].0]) / 2.0;
            if let Some(u) = (b[NECK] - ankles).try_normalize(1e-9) {
                up += u;
            }
            for (ankle, toe) in FEET {
                foot += b[toe] - b[ankle];
            }
        }
        let up = up.try_normalize(1e-9).unwrap_or(-Joint::z());
        let forward = (foot - up * foot.dot(&up))
            .try_normalize(1e-9)
            .or_else(|| (-Joint::y() - up * -up.y).try_normalize(1e-9))
            .unwrap_or(Joint::x());
        SideView { forward, up, size }
    }

    fn px_per_m(&self) -> f64 {
        f64::from(self.size) / EXTENT_M
    }

    /// Where camera-frame point `p` (metres) lands on the panel.
    pub fn place(&self, p: &Joint) -> Pixel {
        let s = self.px_per_m();
        Pixel::new(
            (p.dot(&self.forward) + BEHIND) * s,
            (ABOVE - p.dot(&self.up)) * s,
        )
    }

    /// [`Self::place`] of each joint; a non-finite one is not drawn.
    pub fn place_all(&self, joints: &[Joint]) -> Vec<Option<Pixel>> {
        joints
            .iter()
            .map(|j| Some(self.place(j)).filter(|p| p.iter().all(|c| c.is_finite())))
            .collect()
    }

    /// The empty panel: a grid every half metre, brighter through the camera, and the camera
    /// itself with a quarter metre of its optical axis.
    pub fn panel(&self) -> RgbImage {
        let mut img = RgbImage::from_pixel(self.size, self.size, BACKGROUND);
        let s = self.px_per_m();
        let n = (EXTENT_M / GRID_M).ceil() as i32;
        let camera = self.place(&Joint::zeros());
        let end = f64::from(self.size);
        for k in -n..=n {
            let d = f64::from(k) * GRID_M * s;
            let colour = if k == 0 { AXES } else { GRID };
            let (x, y) = (camera.x + d, camera.y + d);
            crate::draw::polyline(&mut img, &[Pixel::new(x, 0.0), Pixel::new(x, end)], colour);
            crate::draw::polyline(&mut img, &[Pixel::new(0.0, y), Pixel::new(end, y)], colour);
        }
        let axis = self.place(&(Joint::z() * 0.25));
        crate::draw::polyline(&mut img, &[camera, axis], CAMERA);
        crate::draw::dot(&mut img, camera, 3, CAMERA);
        crate::chart::label(
            &mut img,
            6,
            self.size as i32 - 30,
            "side view: forward ->, up; 0.5 m grid",
        );
        img
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A body standing 1.6 m tall below a camera pitched `pitch` radians forward-down about its
    /// x axis: built upright in a frame with up = +Y, forward = +Z, then turned into the camera
    /// frame. Also returns the rotation's images of up and forward.
    fn standing(pitch: f64) -> ([Joint; 15], Joint, Joint) {
        // World (x right, Y up, Z forward) → camera (x right, y down, z forward), pitched down.
        let (c, s) = (pitch.cos(), pitch.sin());
        let to_cam = |p: Joint| {
            let down = Joint::new(p.x, -p.y, p.z);
            Joint::new(down.x, c * down.y - s * down.z, s * down.y + c * down.z)
        };
        let mut b = [Joint::zeros(); 15];
        let w = |x: f64, y: f64, z: f64| Joint::new(x, y, z);
        let world = [
            w(0.0, -0.2, -0.1),   // neck
            w(0.2, -0.25, -0.1),  // right shoulder
            w(0.25, -0.5, -0.1),  // right elbow
            w(0.25, -0.75, 0.0),  // right wrist
            w(-0.2, -0.25, -0.1), // left shoulder
            w(-0.25, -0.5, -0.1),
            w(-0.25, -0.75, 0.0),
            w(0.1, -0.8, -0.1), // right hip
            w(0.1, -1.25, -0.1),
            w(0.1, -1.7, -0.1), // right ankle
            w(0.1, -1.75, 0.1), // right toe
            w(-0.1, -0.8, -0.1),
            w(-0.1, -1.25, -0.1),
            w(-0.1, -1.7, -0.1),
            w(-0.1, -1.75, 0.1),
        ];
        for (j, p) in b.iter_mut().zip(world) {
            *j = to_cam(p);
        }
        let (up, fwd) = (to_cam(Joint::y()), to_cam(Joint::z()));
        (b, up, fwd)
    }

    #[test]
    fn a_standing_body_is_upright_with_its_toes_forward_whatever_the_pitch() {
        for pitch in [0.0f64, 0.6, 1.2] {
            let (body, up, fwd) = standing(pitch);
            let view = SideView::fit(&[body], 460);
            // The neck is straight above the ankles, the toes straight ahead of them.
            assert!(
                (view.up - up).norm() < 1e-9,
                "pitch {pitch}: up {:?}",
                view.up
            );
            assert!((view.forward - fwd).norm() < 1e-9, "pitch {pitch}");
            assert!(view.forward.dot(&view.up).abs() < 1e-9);
            let px = |j: usize| view.place(&body[j]);
            // 200 px per metre: the camera at (200, 70), the neck above the ankles by 1.5 m,
            // the toes 0.2 m ahead of the ankles.
            let camera = view.place(&Joint::zeros());
            assert!((camera - Pixel::new(200.0, 70.0)).norm() < 1e-9);
            assert!(
                (px(9).y - px(0).y - 300.0).abs() < 1.0,
                "{:?}",
                px(9) - px(0)
            );
            assert!(
                (px(10).x - px(9).x - 40.0).abs() < 1.0,
                "{:?}",
                px(10) - px(9)
            );
            // The ankle 1.7 m below the camera, near the panel's foot (2.3 m tall in all).
            assert!((px(9).y - 70.0 - 340.0).abs() < 1.0);
        }
    }

    #[test]
    fn a_crouch_in_a_file_of_standing_frames_stays_a_crouch() {
        let (stand, up, _) = standing(0.9);
        let mut crouch = stand;
        for j in [0, 1, 2, 3, 4, 5, 6, 7, 11] {
            crouch[j] -= up * 0.5;
        }
        let view = SideView::fit(&[stand, stand, stand, crouch], 460);
        // The fit keeps the standing frames' up; the crouch's neck is 100 px lower.
        assert!((view.up - up).norm() < 1e-9);
        let drop = view.place(&crouch[0]).y - view.place(&stand[0]).y;
        assert!((drop - 100.0).abs() < 1e-6, "{drop}");
    }

    #[test]
    fn no_usable_body_falls_back_to_the_camera_axes() {
        let view = SideView::fit(&[[Joint::zeros(); 15]], 100);
        assert_eq!(view.up, -Joint::z());
        assert_eq!(view.forward, -Joint::y());
        let nan = Joint::new(f64::NAN, 0.0, 0.0);
        assert_eq!(view.place_all(&[nan, Joint::zeros()])[0], None);
        assert!(view.place_all(&[Joint::zeros()])[0].is_some());
        let panel = view.panel();
        assert_eq!(panel.dimensions(), (100, 100));
        // The camera is drawn where it is placed.
        let c = view.place(&Joint::zeros());
        assert_eq!(panel.get_pixel(c.x as u32, c.y as u32), &CAMERA);
    }
}
