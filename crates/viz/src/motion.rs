//! A motion as the head-mounted camera sees it: retargeted onto a sampled subject, each frame
//! drawn as its skeleton through the fisheye lens or ray-traced in a sampled room.

use egomocap_geometry::{FisheyeCamera, ImageTransform, OcamCalib, Pixel, Resampled};
use egomocap_skeleton::joints::{BODY_CHAINS, HAND_CHAINS};
use egomocap_skeleton::mocap::body15::BodyTrack;
use egomocap_skeleton::Joint;
use egomocap_synth::appearance::Appearance;
use egomocap_synth::frame::{frame_scene, render_frame};
use egomocap_synth::motion::{ego_sequence, floor_area, EgoFrame, SequenceSetup};
use egomocap_synth::render::raycast::RayTable;
use egomocap_synth::render::room::Room;
use image::{Rgb, RgbImage};
use rand::SeedableRng;

use crate::draw;
use crate::error::{Result, VizError};

/// A motion's contact sheet ([`motion_sheet`]).
pub struct MotionSheet {
    pub image: RgbImage,
    /// Frames drawn, of the retargeted sequence's.
    pub drawn: usize,
    pub frames: usize,
    /// The sampled subject's height, metres.
    pub subject_height: f64,
}

/// Retargets `track` onto a subject drawn from `seed` and draws a contact sheet of `frames`
/// evenly spaced frames as the head-mounted camera `cam` sees them: skeleton lines, or
/// ray-traced with `render`.
pub fn motion_sheet(
    track: &BodyTrack,
    frames: u32,
    seed: u64,
    render: bool,
    cam: &OcamCalib,
) -> Result<MotionSheet> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let setup = SequenceSetup::sample(&mut rng, track.body.len(), track.fps, &[]);
    let seq = ego_sequence(track, &setup);
    let n = frames as usize;
    let picks: Vec<usize> = (0..n)
        .map(|i| i * (seq.len().max(1) - 1) / (n.max(2) - 1).max(1))
        .collect();
    let tiles: Vec<RgbImage> = if render {
        let look = Appearance::sample(&mut rng);
        let area = floor_area(&seq);
        let room = Room::sample(&mut rng, area);
        let (w, h) = cam.image_size();
        let small = Resampled::new(cam.clone(), ImageTransform::resize((w, h), (w / 3, h / 3)))
            .map_err(|e| VizError::Failed(e.to_string()))?;
        let rays = RayTable::new(&small, 2);
        picks
            .iter()
            .map(|&f| {
                let scene = frame_scene(&seq[f], &setup.subject, &look, &room);
                let r = render_frame(&scene, &rays);
                RgbImage::from_raw(r.width as u32, r.height as u32, r.rgb)
                    .expect("sized by the ray table")
            })
            .collect()
    } else {
        picks.iter().map(|&f| frame_tile(cam, &seq[f])).collect()
    };
    Ok(MotionSheet {
        image: draw::contact_sheet(&tiles, 4, Rgb([20, 20, 20])),
        drawn: picks.len(),
        frames: seq.len(),
        subject_height: setup.subject.height,
    })
}

/// One frame as the fisheye camera sees its skeleton: bones sampled along their length and
/// projected, so they curve as the lens curves them. 1280×1024 drawn, shown at a third.
fn frame_tile(cam: &OcamCalib, frame: &EgoFrame) -> RgbImage {
    let (w, h) = cam.image_size();
    let mut img = RgbImage::from_pixel(w, h, Rgb([0, 0, 0]));
    let c = cam.principal_point();
    let r = cam.valid_radius();
    for (x, y, p) in img.enumerate_pixels_mut() {
        if (Pixel::new(f64::from(x), f64::from(y)) - c).norm() <= r {
            p.0 = [38, 38, 44];
        }
    }
    let bone = |img: &mut RgbImage, a: Joint, b: Joint, colour: Rgb<u8>| {
        let pts: Vec<Pixel> = (0..=16)
            .map(|k| a + (b - a) * (f64::from(k) / 16.0))
            .filter(|p| cam.sees_direction(*p))
            .filter_map(|p| cam.project(p).ok())
            .collect();
        for d in [-1.0, 0.0, 1.0] {
            let shifted: Vec<Pixel> = pts.iter().map(|p| p + Pixel::new(d, 0.0)).collect();
            draw::polyline(img, &shifted, colour);
            let shifted: Vec<Pixel> = pts.iter().map(|p| p + Pixel::new(0.0, d)).collect();
            draw::polyline(img, &shifted, colour);
        }
    };
    let body_colour = |chain: usize| match chain {
        0 | 2 => Rgb([235, 90, 70]),
        1 | 3 => Rgb([80, 140, 245]),
        _ => Rgb([90, 210, 110]),
    };
    for (i, chain) in BODY_CHAINS.iter().enumerate() {
        for s in chain.windows(2) {
            bone(&mut img, frame.body[s[0]], frame.body[s[1]], body_colour(i));
        }
    }
    for (hand, colour) in [
        (&frame.left_hand, Rgb([90, 230, 230])),
        (&frame.right_hand, Rgb([250, 170, 60])),
    ] {
        for chain in HAND_CHAINS {
            for s in chain.windows(2) {
                bone(&mut img, hand[s[0]], hand[s[1]], colour);
            }
        }
    }
    for p in frame.body.iter().filter(|p| cam.sees_direction(**p)) {
        if let Ok(px) = cam.project(*p) {
            draw::dot(&mut img, px, 6, Rgb([250, 250, 250]));
        }
    }
    image::imageops::resize(&img, w / 3, h / 3, image::imageops::FilterType::Triangle)
}
