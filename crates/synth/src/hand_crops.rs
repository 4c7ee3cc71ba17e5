//! Undistorted hand crops (reference-method §4.3) rendered directly through their own rays.
//!
//! The original cuts each hand's crop out of the 1280×1024 image by bilinear sampling. The
//! generator knows the scene, so it traces the crop's tangent-plane rays instead: the same
//! picture an ideal full-resolution render would give, without resampling blur, and far cheaper
//! than rendering the full image. The box comes from the true 2D keypoints, shifted and scaled
//! at random as a detector's box would be, so that the hand-pose network learns to cope with
//! imperfect boxes.

use egomocap_geometry::{FisheyeCamera, HandBox, Pixel, TangentFrame, HAND_BOX_ENLARGE};
use egomocap_skeleton::Joint;
use nalgebra::Matrix3;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::render::raycast::{render, RayTable, Rendered};
use crate::render::scene::Scene;

/// A hand counts as in view when at least this many of its 21 joints are visible (inside the
/// image circle and not hidden): a third of the hand, enough to see its pose.
pub const MIN_VISIBLE_JOINTS: usize = 7;

/// Whether a hand is in view, from its per-joint visibility (1 = visible).
pub fn in_view(visible: &[f32]) -> bool {
    visible.iter().filter(|&&v| v > 0.5).count() >= MIN_VISIBLE_JOINTS
}

/// Hand-crop options of the generator (stored in `meta.json`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandCropSettings {
    /// Crop side, pixels (the original: 256).
    pub size: usize,
    /// Detector-like box error: the centre moves by up to `jitter` box sides in each axis and
    /// the side is scaled by a factor in 1 ± `jitter` (0 = the exact keypoint box).
    pub jitter: f64,
}

impl Default for HandCropSettings {
    fn default() -> Self {
        HandCropSettings {
            size: 64,
            jitter: 0.1,
        }
    }
}

/// A rendered crop and its geometry.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedCrop {
    /// `size × size` RGB; black where the crop leaves the image circle.
    pub rgb: image::RgbImage,
    /// The box the crop was cut from, full-resolution pixels.
    pub hand_box: HandBox,
    /// `R = [right | down | ray]`: crop-frame vectors → camera frame.
    pub rotation: Matrix3<f64>,
    /// Half-extent h of the crop on the tangent plane at unit distance.
    pub half_extent: f64,
}

/// The box of a hand's 2D keypoints (full-resolution pixels, enlarged 1.3 as the original),
/// jittered by `jitter` (see [`HandCropSettings::jitter`]). `None` without finite keypoints.
pub fn jittered_box<R: Rng>(keypoints: &[Pixel], jitter: f64, rng: &mut R) -> Option<HandBox> {
    let b = HandBox::from_keypoints(keypoints, HAND_BOX_ENLARGE)?;
    if jitter <= 0.0 {
        return Some(b);
    }
    let shift = Pixel::new(
        rng.gen_range(-jitter..=jitter),
        rng.gen_range(-jitter..=jitter),
    ) * b.size;
    Some(HandBox {
        centre: b.centre + shift,
        size: b.size * rng.gen_range(1.0 - jitter..=1.0 + jitter),
    })
}

/// How a training crop's box strays from the true keypoints' box (enlarged 1.3), the way a
/// detector's box does.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum BoxJitter {
    /// Uniform: the centre moves by up to `share` box sides per axis, the side is scaled
    /// within 1 ± `share` ([`jittered_box`]; the generator's rendered crops).
    Uniform { share: f64 },
    /// Gaussian, the shape of the detector's measured box errors (docs/hands.md): the centre
    /// moves by N(0, `centre_sd`²) box sides per axis, the side is scaled by exp(N(0,
    /// `log_scale_sd`²)); both draws are clamped to 3 standard deviations.
    Gaussian { centre_sd: f64, log_scale_sd: f64 },
}

impl BoxJitter {
    /// The jittered box of `keypoints` (full-resolution pixels); `None` without finite ones.
    pub fn apply<R: Rng>(&self, keypoints: &[Pixel], rng: &mut R) -> Option<HandBox> {
        match *self {
            BoxJitter::Uniform { share } => jittered_box(keypoints, share, rng),
            BoxJitter::Gaussian {
                centre_sd,
                log_scale_sd,
            } => {
                let b = HandBox::from_keypoints(keypoints, HAND_BOX_ENLARGE)?;
                let mut normal = |sd: f64| (standard_normal(rng) * sd).clamp(-3.0 * sd, 3.0 * sd);
                let shift = Pixel::new(normal(centre_sd), normal(centre_sd)) * b.size;
                let scale = normal(log_scale_sd).exp();
                Some(HandBox {
                    centre: b.centre + shift,
                    size: b.size * scale,
                })
            }
        }
    }
}

/// One N(0, 1) draw (Box–Muller: two uniforms, the cosine branch).
fn standard_normal<R: Rng>(rng: &mut R) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>(); // (0, 1]: ln is finite
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The crop's frame, half-extent and rays: pixel `(x, y)` of a `size²` crop looks along
/// `c + s(x)·right + s(y)·down` with `s(m) = (m/(size−1) − 0.5)·2h`, exactly the grid of
/// [`egomocap_geometry::HandCrop`]; rays the camera cannot see are empty (black).
pub fn crop_rays<C: FisheyeCamera + Sync>(
    camera: &C,
    hand_box: &HandBox,
    size: usize,
    samples: usize,
) -> Option<(RayTable, TangentFrame, f64)> {
    if size < 2 || !(hand_box.size.is_finite() && hand_box.size > 0.0) {
        return None;
    }
    let up = hand_box.centre - Pixel::new(0.0, hand_box.size / 2.0);
    let (frame, h) = TangentFrame::from_centre_and_up(camera, hand_box.centre, up).ok()?;
    let last = (size - 1) as f64;
    let table = RayTable::from_fn(size, size, samples, |x, y| {
        let s = |m: f64| (m / last - 0.5) * 2.0 * h;
        let ray: Joint = frame.point(s(x), s(y)).normalize();
        camera.sees_direction(ray).then_some(ray)
    });
    Some((table, frame, h))
}

/// Renders one hand crop of `scene` (camera frame) around `keypoints`. `None` when no box can
/// be formed or its centre lies outside the camera's calibrated field.
pub fn render_crop<C: FisheyeCamera + Sync, R: Rng>(
    scene: &Scene,
    camera: &C,
    keypoints: &[Pixel],
    settings: &HandCropSettings,
    samples: usize,
    rng: &mut R,
) -> Option<(RenderedCrop, RayTable)> {
    render_crop_by(camera, keypoints, settings, samples, rng, |table, _| {
        render(scene, table)
    })
}

/// [`render_crop`] with the picture drawn by `draw`, given the crop's rays and its projection
/// (a camera-frame point → continuous crop pixel coordinates, `None` behind the tangent plane's
/// centre or outside the camera's field of view): for the mesh body, which is rasterised
/// rather than ray cast. The box draws from `rng` as [`render_crop`]'s does.
pub fn render_crop_by<C: FisheyeCamera + Sync, R: Rng>(
    camera: &C,
    keypoints: &[Pixel],
    settings: &HandCropSettings,
    samples: usize,
    rng: &mut R,
    draw: impl FnOnce(&RayTable, &(dyn Fn(&Joint) -> Option<[f64; 2]> + Sync)) -> Rendered,
) -> Option<(RenderedCrop, RayTable)> {
    let hand_box = jittered_box(keypoints, settings.jitter, rng)?;
    let (table, frame, h) = crop_rays(camera, &hand_box, settings.size, samples)?;
    let r_t = frame.rotation().transpose();
    let last = (settings.size - 1) as f64;
    // The inverse of the crop's rays: tangent-plane offsets s = q.xy / q.z of q = Rᵀ p, and
    // pixel m = (s / 2h + 0.5)·(size − 1).
    let project = |p: &Joint| -> Option<[f64; 2]> {
        let q = r_t * p;
        if q.z <= 1e-9 || !camera.sees_direction(*p) {
            return None;
        }
        let m = |s: f64| (s / (2.0 * h) + 0.5) * last;
        Some([m(q.x / q.z), m(q.y / q.z)])
    };
    let r = draw(&table, &project);
    let rgb = image::RgbImage::from_raw(r.width as u32, r.height as u32, r.rgb)
        .expect("sized by the ray table");
    Some((
        RenderedCrop {
            rgb,
            hand_box,
            rotation: frame.rotation(),
            half_extent: h,
        },
        table,
    ))
}

/// The hand's joints relative to its wrist (joint 0), in the crop frame: `Rᵀ (p − p₀)`, metres.
pub fn joints_in_crop(rotation: &Matrix3<f64>, hand: &[Joint; 21]) -> [Joint; 21] {
    std::array::from_fn(|j| rotation.transpose() * (hand[j] - hand[0]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use egomocap_geometry::{HandCrop, OcamCalib};
    use rand::SeedableRng;

    #[test]
    fn crop_rays_see_the_reference_crop_pixels() {
        // The reference crop of §4.3 (01_12, centre (400, 700), side 100, 256²): its printed
        // pixels (0,0) → (353.958, 640.331), (0,255) → (446.992, 656.705),
        // (128,128) → (400.198, 700.226), and every pixel of the geometry crate's HandCrop grid.
        let cam = OcamCalib::builtin_01_12();
        let b = HandBox {
            centre: Pixel::new(400.0, 700.0),
            size: 100.0,
        };
        let (table, frame, h) = crop_rays(&cam, &b, 256, 1).unwrap();
        assert!((h - 0.159312).abs() < 1e-6, "h = {h}");
        let seen =
            |r: usize, k: usize| cam.project(table.centre_ray(r * 256 + k).unwrap()).unwrap();
        for (r, k, u, v) in [
            (0, 0, 353.958, 640.331),
            (0, 255, 446.992, 656.705),
            (128, 128, 400.198, 700.226),
        ] {
            let p = seen(r, k);
            assert!(
                (p.x - u).abs() < 1e-3 && (p.y - v).abs() < 1e-3,
                "({r},{k}): {p}"
            );
        }
        let crop = HandCrop::new(&cam, &b, 256).unwrap();
        for i in (0..256 * 256).step_by(97) {
            let p = seen(i / 256, i % 256);
            assert!(
                (p - crop.pixels[i]).norm() < 1e-6,
                "pixel {i}: {p} vs {}",
                crop.pixels[i]
            );
        }
        assert!((frame.rotation().determinant() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn boxes_move_and_scale_within_the_jitter() {
        let kp: Vec<Pixel> = vec![Pixel::new(300.0, 400.0), Pixel::new(400.0, 480.0)];
        let exact = HandBox::from_keypoints(&kp, HAND_BOX_ENLARGE).unwrap();
        assert_eq!(exact.size, 130.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut moved = 0;
        for _ in 0..200 {
            let b = jittered_box(&kp, 0.1, &mut rng).unwrap();
            let d = b.centre - exact.centre;
            assert!(d.x.abs() <= 13.0 + 1e-9 && d.y.abs() <= 13.0 + 1e-9, "{d}");
            assert!(
                (117.0 - 1e-9..=143.0 + 1e-9).contains(&b.size),
                "{}",
                b.size
            );
            moved += usize::from(d.norm() > 1.0);
        }
        assert!(moved > 150);
        assert_eq!(jittered_box(&kp, 0.0, &mut rng), Some(exact));
        assert_eq!(jittered_box(&[], 0.1, &mut rng), None);
    }

    #[test]
    fn gaussian_box_errors_have_the_asked_spread_and_stay_within_three_sd() {
        let kp: Vec<Pixel> = vec![Pixel::new(300.0, 400.0), Pixel::new(400.0, 480.0)];
        let exact = HandBox::from_keypoints(&kp, HAND_BOX_ENLARGE).unwrap();
        let jitter = BoxJitter::Gaussian {
            centre_sd: 0.15,
            log_scale_sd: 0.35,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 20_000;
        let (mut sx, mut sxx, mut sl, mut sll) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..n {
            let b = jitter.apply(&kp, &mut rng).unwrap();
            let dx = (b.centre.x - exact.centre.x) / exact.size;
            let l = (b.size / exact.size).ln();
            assert!(
                dx.abs() <= 0.45 + 1e-12 && l.abs() <= 1.05 + 1e-12,
                "{dx} {l}"
            );
            sx += dx;
            sxx += dx * dx;
            sl += l;
            sll += l * l;
        }
        let nf = n as f64;
        // A standard deviation estimated from 20,000 draws is within ~1 % of the truth; the
        // 3σ clamp removes 0.27 % of the mass and shrinks it by ~1.5 %.
        let sd_x = (sxx / nf - (sx / nf).powi(2)).sqrt();
        let sd_l = (sll / nf - (sl / nf).powi(2)).sqrt();
        assert!((sd_x - 0.15).abs() < 0.006, "{sd_x}");
        assert!((sd_l - 0.35).abs() < 0.014, "{sd_l}");
        assert!((sx / nf).abs() < 0.005 && (sl / nf).abs() < 0.01);
        let uniform = BoxJitter::Uniform { share: 0.1 };
        let mut a = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut b = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        assert_eq!(uniform.apply(&kp, &mut a), jittered_box(&kp, 0.1, &mut b));
        assert_eq!(jitter.apply(&[], &mut a), None);
    }

    #[test]
    fn joints_in_the_crop_frame_rotate_back_to_the_camera_frame() {
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        let hand: [Joint; 21] = std::array::from_fn(|j| {
            Joint::new(0.1 + 0.01 * j as f64, -0.2, 0.5 + 0.003 * j as f64)
        });
        let local = joints_in_crop(&r, &hand);
        assert_eq!(local[0], Joint::zeros());
        for j in 0..21 {
            let back = r * local[j] + hand[0];
            assert!((back - hand[j]).norm() < 1e-12);
        }
    }

    #[test]
    fn a_hand_needs_seven_visible_joints_to_be_in_view() {
        let mut v = [0f32; 21];
        for x in v.iter_mut().take(6) {
            *x = 1.0;
        }
        assert!(!in_view(&v));
        v[20] = 1.0;
        assert!(in_view(&v));
    }
}
