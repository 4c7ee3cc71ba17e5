//! MediaPipe's hand landmark network in the hands stage (issue 52): the crop it expects, cut
//! through an undistorted view of the fisheye frame, and its metric landmarks turned into the
//! camera frame.
//!
//! MediaPipe feeds its landmark network a square crop of a pinhole image, rotated so that the
//! hand points up, and gets the crop from 21 hand keypoints (the previous frame's landmarks,
//! in its tracking loop) by the rule of its `hand_landmark_landmarks_to_roi` graph: the palm's
//! 12 keypoints ([`PALM_KEYPOINTS`]), the direction from the wrist to a palm point
//! ([`palm_direction`]) as "up", their bounding box in that rotated frame, shifted 0.1 of its
//! height towards the fingers and its longer side scaled by 2 ([`ROI_SCALE`], [`ROI_SHIFT`]).
//!
//! Here the keypoints are egomocap's detector's (same 21-joint order as MediaPipe's) or, in
//! the second pass, the first pass's own landmarks. The fisheye frame is not a pinhole image,
//! so the rule is applied on the tangent plane at the keypoints' box centre (an undistorted
//! view), and the crop is then cut on the tangent plane at the crop's own centre, turned about
//! that ray so that the hand is upright: a pinhole camera looking at the hand, whose frame
//! `[right | down | ray]` takes the network's world landmarks (x right, y down, z away from
//! the camera, as the crop shows them) into the fisheye camera frame.

use egomocap_geometry::{FisheyeCamera, HandBox, HandCrop, Pixel, Point3, TangentFrame};
use egomocap_skeleton::Joint;
use nalgebra::{Matrix3, Vector2};

/// The side of the network's input crop, pixels.
pub const CROP_SIDE: usize = 224;

/// The keypoints MediaPipe's landmarks-to-crop rule uses (hand-21 order): the wrist, the
/// thumb's CMC, MCP and IP, and each finger's MCP and PIP.
pub const PALM_KEYPOINTS: [usize; 12] = [0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18];

/// The crop's side over the longer side of the palm keypoints' rotated bounding box.
pub const ROI_SCALE: f64 = 2.0;

/// The shift of the crop's centre along its own "down" axis, in heights of that box: negative,
/// so towards the fingers.
pub const ROI_SHIFT: f64 = -0.1;

/// Whether the handedness output (`Identity_2`) is high for a right hand in an unmirrored
/// image (a camera's own view, as egomocap's frames are); measured on held-out rendered frames
/// (docs/mediapipe-hands.md, "Handedness").
pub const HIGH_SCORE_IS_RIGHT: bool = false;

/// The probability that a crop with handedness `score` shows the side asked for (`left`).
pub fn side_probability(score: f32, left: bool) -> f32 {
    if left == HIGH_SCORE_IS_RIGHT {
        1.0 - score
    } else {
        score
    }
}

/// One hand's crop for the landmark network.
#[derive(Debug, Clone, PartialEq)]
pub struct MediapipeCrop {
    /// The crop's pinhole view: `ray` through its centre, `down` from the wrist towards
    /// the fingers' opposite (the hand points along −down), `right` completing the frame.
    pub frame: TangentFrame,
    /// The crop's side on that tangent plane (unit-sphere units).
    pub side: f64,
}

/// The "up" of a hand on a plane: from the wrist to the midpoint of the middle finger's MCP
/// and the mean of the index's and ring finger's MCPs (MediaPipe's rule). `None` when the
/// two coincide.
pub fn palm_direction(points: &[Vector2<f64>; 21]) -> Option<Vector2<f64>> {
    let across = (points[5] + points[13]) / 2.0;
    let target = (across + points[9]) / 2.0;
    let d = target - points[0];
    let n = d.norm();
    (n > 1e-12 && n.is_finite()).then(|| d / n)
}

/// MediaPipe's crop rule on a plane: `(centre, up, side)` from 21 keypoints in a plane's
/// coordinates (x right, y down): `up` the unit [`palm_direction`], `side` [`ROI_SCALE`] ×
/// the longer side of the [`PALM_KEYPOINTS`]' bounding box in the frame whose y axis is
/// −`up`, `centre` that box's centre shifted by [`ROI_SHIFT`] of its height along −`up`.
pub fn roi_on_plane(points: &[Vector2<f64>; 21]) -> Option<(Vector2<f64>, Vector2<f64>, f64)> {
    let up = palm_direction(points)?;
    // The rotated frame's axes: y = −up, x = y turned −90° (so that (x, y) keep the plane's
    // orientation: for up = (0, −1), x = (1, 0)).
    let ey = -up;
    let ex = Vector2::new(ey.y, -ey.x);
    let (mut lo, mut hi) = (
        Vector2::repeat(f64::INFINITY),
        Vector2::repeat(f64::NEG_INFINITY),
    );
    for &k in &PALM_KEYPOINTS {
        let q = Vector2::new(points[k].dot(&ex), points[k].dot(&ey));
        lo = lo.inf(&q);
        hi = hi.sup(&q);
    }
    let (mid, size) = ((lo + hi) / 2.0, hi - lo);
    let centre = ex * mid.x + ey * (mid.y + ROI_SHIFT * size.y);
    let side = ROI_SCALE * size.x.max(size.y);
    (side > 0.0 && side.is_finite()).then_some((centre, up, side))
}

impl MediapipeCrop {
    /// The crop of a hand from its 21 keypoints (full-resolution pixels of `camera`): MediaPipe's
    /// rule ([`roi_on_plane`]) on the tangent plane at the keypoints' box centre, the crop
    /// re-centred on its own ray. `None` when the keypoints give no crop (not finite, all on
    /// one point, outside the lens model, or a crop wider than the plane can hold).
    pub fn from_keypoints<C: FisheyeCamera + ?Sized>(
        camera: &C,
        keypoints: &[Pixel; 21],
    ) -> Option<MediapipeCrop> {
        let b = HandBox::from_keypoints(keypoints, 1.0)?;
        if keypoints.iter().any(|k| !k.iter().all(|c| c.is_finite())) {
            return None;
        }
        // The plane at the box centre, upright in the image (as egomocap's hand crops).
        let size = b.size.max(1.0);
        let (plane, _) = TangentFrame::from_centre_and_up(
            camera,
            b.centre,
            b.centre - Pixel::new(0.0, size / 2.0),
        )
        .ok()?;
        let mut on_plane = [Vector2::zeros(); 21];
        for (p, k) in on_plane.iter_mut().zip(keypoints) {
            *p = plane_coordinates(&plane, &camera.pixel_to_ray(*k).ok()?)?;
        }
        let (centre, up, side) = roi_on_plane(&on_plane)?;
        MediapipeCrop::on_plane(&plane, centre, up, side)
    }

    /// The crop whose centre, up direction and side are given on `plane` (its coordinates:
    /// along `right` and `down`): re-centred on the tangent plane at the centre's ray, its
    /// `down` the plane's −`up` made perpendicular to that ray, its side scaled by the
    /// ratio of the two planes' distances at the centre.
    pub fn on_plane(
        plane: &TangentFrame,
        centre: Vector2<f64>,
        up: Vector2<f64>,
        side: f64,
    ) -> Option<MediapipeCrop> {
        let point = plane.point(centre.x, centre.y);
        let distance = point.norm();
        let ray = point / distance;
        let down_on_plane = -(plane.right * up.x + plane.down * up.y);
        let down = down_on_plane - ray * ray.dot(&down_on_plane);
        let n = down.norm();
        if !(n > 1e-9 && side.is_finite() && side > 0.0) {
            return None;
        }
        let down = down / n;
        let right = down.cross(&ray);
        Some(MediapipeCrop {
            frame: TangentFrame { right, down, ray },
            side: side / distance,
        })
    }

    /// `[right | down | ray]`: crop-frame vectors (the network's world landmarks) into the
    /// camera frame.
    pub fn rotation(&self) -> Matrix3<f64> {
        self.frame.rotation()
    }

    /// The tangent-plane offsets of crop pixel position `(x, y)` (crop pixels, 0..224, pixel
    /// centres at +0.5, as MediaPipe's crop maps its rectangle's edges to the tensor's).
    fn offsets(&self, x: f64, y: f64) -> (f64, f64) {
        let s = self.side / CROP_SIDE as f64;
        (
            (x - CROP_SIDE as f64 / 2.0) * s,
            (y - CROP_SIDE as f64 / 2.0) * s,
        )
    }

    /// The camera-frame ray (not normalised) of crop position `(x, y)` in crop pixels.
    pub fn ray_of(&self, x: f64, y: f64) -> Point3 {
        let (a, b) = self.offsets(x, y);
        self.frame.point(a, b)
    }

    /// The full-resolution pixel of crop position `(x, y)` (crop pixels).
    pub fn pixel_of<C: FisheyeCamera + ?Sized>(&self, camera: &C, x: f64, y: f64) -> Option<Pixel> {
        camera.project(self.ray_of(x, y)).ok()
    }

    /// The crop as a [`HandCrop`] of `CROP_SIDE`² pixels (their full-resolution positions,
    /// row-major, pixel centres), to sample with [`HandCrop::sample`].
    pub fn hand_crop<C: FisheyeCamera + ?Sized>(&self, camera: &C) -> Option<HandCrop> {
        let mut pixels = Vec::with_capacity(CROP_SIDE * CROP_SIDE);
        for r in 0..CROP_SIDE {
            for k in 0..CROP_SIDE {
                pixels.push(self.pixel_of(camera, k as f64 + 0.5, r as f64 + 0.5)?);
            }
        }
        Some(HandCrop {
            frame: self.frame,
            half_extent: self.side / 2.0,
            size: CROP_SIDE,
            pixels,
        })
    }

    /// The wrist-relative joints in the camera frame (metres) of the network's world
    /// landmarks (metres, crop frame).
    pub fn local_joints(&self, world: &[[f32; 3]; 21]) -> [Joint; 21] {
        let r = self.rotation();
        let v = |j: usize| Joint::new(world[j][0].into(), world[j][1].into(), world[j][2].into());
        let wrist = v(0);
        std::array::from_fn(|j| r * (v(j) - wrist))
    }

    /// The full-resolution pixels of the network's 2D landmarks (crop pixels; their depth is
    /// not used); `None` for a landmark that leaves the lens model.
    pub fn landmark_pixels<C: FisheyeCamera + ?Sized>(
        &self,
        camera: &C,
        landmarks: &[[f32; 3]; 21],
    ) -> [Option<Pixel>; 21] {
        landmarks.map(|l| self.pixel_of(camera, l[0].into(), l[1].into()))
    }
}

/// The coordinates on `plane` (along `right`, `down`) where `ray` meets it; `None` for a
/// ray at 90° or more from the plane's.
fn plane_coordinates(plane: &TangentFrame, ray: &Point3) -> Option<Vector2<f64>> {
    let along = ray.dot(&plane.ray);
    if along.is_nan() || along <= 1e-9 {
        return None;
    }
    let p = ray / along - plane.ray;
    Some(Vector2::new(p.dot(&plane.right), p.dot(&plane.down)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use egomocap_geometry::OcamCalib;

    /// A hand shape on a plane, upright (fingers towards −y), wrist at the origin: the palm
    /// keypoints span x ∈ [−2, 2], y ∈ [−6, 0]; the finger tips reach y = −10.
    fn upright_hand() -> [Vector2<f64>; 21] {
        let mut p = [Vector2::zeros(); 21];
        // Thumb (1–4) on the left, fingers (5–20) from x = −1.5 to 2 in steps.
        let thumb = [(-2.0, -1.0), (-2.0, -2.0), (-2.0, -3.0), (-2.0, -4.0)];
        for (k, &(x, y)) in thumb.iter().enumerate() {
            p[1 + k] = Vector2::new(x, y);
        }
        for f in 0..4 {
            let x = -1.0 + f as f64;
            for s in 0..4 {
                // MCP at y = −4, PIP −6, DIP −8, tip −10; the pinky (f = 3) reaches x = 2.
                let xx = if f == 3 { 2.0 } else { x };
                p[5 + 4 * f + s] = Vector2::new(xx, -4.0 - 2.0 * s as f64);
            }
        }
        p
    }

    #[test]
    fn the_crop_rule_of_an_upright_hand_is_worked_out_by_hand() {
        let p = upright_hand();
        let (centre, up, side) = roi_on_plane(&p).unwrap();
        // Palm point: index MCP (−1, −4), ring (1, −4) → (0, −4); with the middle (0, −4): (0, −4).
        assert!((up - Vector2::new(0.0, -1.0)).norm() < 1e-12, "{up}");
        // Palm keypoints: x from −2 (thumb) to 2 (pinky), y from −6 (PIPs) to 0 (wrist): box
        // 4 × 6, centre (0, −3), shifted 0.1 · 6 towards the fingers: (0, −3.6); side 2 · 6.
        assert!(
            (centre - Vector2::new(0.0, -3.6)).norm() < 1e-12,
            "{centre}"
        );
        assert!((side - 12.0).abs() < 1e-12);
    }

    #[test]
    fn the_crop_rule_turns_and_scales_with_the_hand() {
        // The same hand turned by 50° and scaled by 0.3 and moved: the crop follows exactly.
        let (a, s, t) = (50f64.to_radians(), 0.3, Vector2::new(0.7, -0.2));
        let rot = nalgebra::Rotation2::new(a);
        let p = upright_hand().map(|q| rot * q * s + t);
        let (centre, up, side) = roi_on_plane(&p).unwrap();
        assert!((up - rot * Vector2::new(0.0, -1.0)).norm() < 1e-12);
        assert!((centre - (rot * Vector2::new(0.0, -3.6) * s + t)).norm() < 1e-12);
        assert!((side - 12.0 * s).abs() < 1e-12);
        // Degenerate: all keypoints on one point.
        assert!(roi_on_plane(&[Vector2::new(1.0, 1.0); 21]).is_none());
    }

    #[test]
    fn the_crop_sees_the_hand_upright_through_the_fisheye() {
        let camera = OcamCalib::builtin_01_12();
        // A hand 0.4 m in front of the camera, down and to the left, its fingers pointing
        // along a known 3D direction in the plane facing the camera.
        let centre = Point3::new(-0.15, 0.2, 0.4);
        let ray = centre.normalize();
        let fingers = Point3::new(0.6, -0.8, 0.0);
        let fingers = (fingers - ray * ray.dot(&fingers)).normalize();
        let across = fingers.cross(&ray).normalize();
        let hand = upright_hand();
        // Keypoint (x, y) of the shape sits at centre + 1 cm · (x · across − y · fingers).
        let points: Vec<Point3> = hand
            .iter()
            .map(|q| centre + (across * q.x - fingers * q.y) * 0.01)
            .collect();
        let keypoints: [Pixel; 21] = std::array::from_fn(|j| camera.project(points[j]).unwrap());
        let crop = MediapipeCrop::from_keypoints(&camera, &keypoints).unwrap();
        let r = crop.rotation();
        assert!((r.transpose() * r - Matrix3::identity()).abs().max() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        // The crop's "up" (−down) is the fingers' direction seen from the camera; its ray
        // points at the crop centre: shape point (0, −3.6), i.e. 3.6 cm from the wrist
        // towards the fingers.
        let want_centre = (centre + fingers * 0.036).normalize();
        assert!(
            (crop.frame.ray - want_centre).norm() < 2e-3,
            "{:?}",
            crop.frame.ray
        );
        let up = -crop.frame.down;
        // The fingers' direction as the crop's plane sees it: made perpendicular to the
        // crop's ray, which is 3.6 cm (about 4°) off the hand centre's.
        let seen = (fingers - want_centre * want_centre.dot(&fingers)).normalize();
        assert!(
            up.dot(&seen) > 0.999,
            "{up:?} vs {seen:?}: {}",
            up.dot(&seen)
        );
        // Its side: 12 cm at 0.4 m distance → 0.12 / |centre| on the unit plane (to the
        // perspective's first order).
        let want_side = 0.12 / (centre + fingers * 0.036).norm();
        assert!(
            (crop.side / want_side - 1.0).abs() < 0.02,
            "{} vs {want_side}",
            crop.side
        );
        // Every keypoint lands in the crop where a pinhole camera with that frame puts it:
        // x = 112 + 224 · (p·right / p·ray) / side, and the finger tips above the wrist.
        let in_crop = |p: &Point3| {
            let c = r.transpose() * p;
            Vector2::new(
                112.0 + 224.0 * c.x / c.z / crop.side,
                112.0 + 224.0 * c.y / c.z / crop.side,
            )
        };
        let wrist = in_crop(&points[0]);
        let tip = in_crop(&points[12]);
        assert!(
            tip.y < wrist.y - 50.0 && (tip.x - wrist.x).abs() < 5.0,
            "{wrist} {tip}"
        );
        for (j, p) in points.iter().enumerate() {
            let q = in_crop(p);
            // The palm is inside the crop (this shape's long fingers reach past its top).
            if PALM_KEYPOINTS.contains(&j) {
                assert!(
                    q.x > 0.0 && q.x < 224.0 && q.y > 0.0 && q.y < 224.0,
                    "{j}: {q}"
                );
            }
            // And the crop's own pixel of that position projects back onto the keypoint.
            let px = crop.pixel_of(&camera, q.x, q.y).unwrap();
            assert!((px - camera.project(*p).unwrap()).norm() < 1e-6);
        }
    }

    #[test]
    fn world_landmarks_turn_into_the_camera_frame_about_the_wrist() {
        let camera = OcamCalib::builtin_01_12();
        let keypoints: [Pixel; 21] = std::array::from_fn(|j| {
            Pixel::new(500.0 + 3.0 * (j % 5) as f64, 700.0 - 4.0 * (j / 5) as f64)
        });
        let crop = MediapipeCrop::from_keypoints(&camera, &keypoints).unwrap();
        // A landmark 5 cm "up" in the crop (−y) of the wrist, another 2 cm away from the camera.
        let mut world = [[0.0f32; 3]; 21];
        world[0] = [0.01, 0.02, 0.0];
        world[9] = [0.01, -0.03, 0.0];
        world[4] = [0.01, 0.02, 0.02];
        let local = crop.local_joints(&world);
        assert!(local[0].norm() < 1e-12);
        assert!((local[9] - (-crop.frame.down * 0.05)).norm() < 1e-7);
        assert!((local[4] - crop.frame.ray * 0.02).norm() < 1e-7);
        // Joints 1.. that were at the wrist's place are at 0 too.
        assert!(
            (local[1] - Joint::new(0.0, 0.0, 0.0) + crop.rotation() * Joint::new(0.01, 0.02, 0.0))
                .norm()
                < 1e-7
        );
    }
}
