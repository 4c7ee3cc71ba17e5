//! Pictures of the lens and of motions (shared by the commands; this module imports none of
//! them): FisheyeViT's undistorted patches, their outlines on the fisheye image, and a motion
//! retargeted onto a subject as the head-mounted camera sees it.

use anyhow::Result;
use egomocap_geometry::preprocess::{Preprocess, IMAGENET_MEAN, IMAGENET_STD};
use egomocap_geometry::sampling::{rgb_samples_to_image, BilinearPlan};
use egomocap_geometry::{
    FisheyeCamera, ImageTransform, OcamCalib, PatchGrid, Pixel, Resampled, TangentFrame,
};
use egomocap_skeleton::joints::{BODY_CHAINS, HAND_CHAINS};
use egomocap_skeleton::mocap::body15::{check_scale, extract_with, BodyTrack, JointMap};
use egomocap_skeleton::mocap::{load_motion, JointMotion, LoadOptions};
use egomocap_skeleton::Joint;
use egomocap_synth::appearance::Appearance;
use egomocap_synth::frame::{frame_scene, render_frame};
use egomocap_synth::motion::{ego_sequence, floor_area, EgoFrame, SequenceSetup};
use egomocap_synth::render::raycast::RayTable;
use egomocap_synth::render::room::Room;
use image::{Rgb, RgbImage};
use rand::SeedableRng;

use crate::args::{MotionArgs, PatchSource};
use crate::bad_input;
use crate::draw;
use crate::io::{self, Camera};

/// The reference preprocessing for the camera's image size.
pub fn preprocess_for(cam: &Camera) -> Result<Preprocess> {
    let size = cam.image_size();
    Preprocess::for_image_size(size).ok_or_else(|| {
        bad_input!(
            "the camera's image is {}×{}: FisheyeViT needs images at least as wide as tall",
            size.0,
            size.1
        )
    })
}

/// The N×N mosaic of M×M patches: patch n = j·N + i at column i, row j.
pub fn mosaic(
    pre: &Preprocess,
    masked: &RgbImage,
    grid: &PatchGrid,
    source: PatchSource,
) -> RgbImage {
    let (n, m) = (grid.spec.patches, grid.spec.patch_size);
    let samples: Vec<[f32; 3]> = match source {
        PatchSource::Full => BilinearPlan::new(
            &grid.pixels,
            masked.width() as usize,
            masked.height() as usize,
        )
        .sample_rgb(masked),
        PatchSource::Network => {
            // Exactly what the network sees: the normalised 256² input sampled at the reference's
            // indices, zero padding in normalised space (the ImageNet mean colour), shown as RGB.
            let input = pre.normalise(&pre.crop_and_resize(masked));
            let side = pre.input_side as usize;
            let plan = BilinearPlan::new(&grid.input_indices(pre.input_side), side, side);
            let patches = plan.sample_planar_grouped(&input, m * m);
            (0..grid.pixels.len())
                .map(|idx| {
                    let (patch, s) = (idx / (m * m), idx % (m * m));
                    std::array::from_fn(|c| {
                        let v = patches[(patch * 3 + c) * m * m + s];
                        (v * IMAGENET_STD[c] + IMAGENET_MEAN[c]) * 255.0
                    })
                })
                .collect()
        }
    };
    let side = (n * m) as u32;
    let mut layout = vec![[0.0f32; 3]; samples.len()];
    for (idx, s) in samples.iter().enumerate() {
        let (patch, r, k) = (idx / (m * m), (idx / m) % m, idx % m);
        let (i, j) = (patch % n, patch / n);
        layout[(j * m + r) * n * m + i * m + k] = *s;
    }
    rgb_samples_to_image(&layout, side, side)
}

/// The fisheye image with every patch centre, the outline of every second patch in each
/// direction, and the disc mask's rim.
pub fn overlay(cam: &Camera, pre: &Preprocess, image: &RgbImage, grid: &PatchGrid) -> RgbImage {
    let (w, h) = cam.image_size();
    let mut img = if image.dimensions() == (w, h) {
        image.clone()
    } else {
        egomocap_geometry::image_ops::resize_bilinear(image, w, h)
    };
    // Dim the picture so the outlines stand out.
    for p in img.pixels_mut() {
        for c in p.0.iter_mut() {
            *c = (u16::from(*c) * 3 / 5) as u8;
        }
    }
    let rim: Vec<Pixel> = (0..=360)
        .map(|d| {
            let a = f64::from(d).to_radians();
            let (cx, cy) = pre.mask_centre;
            Pixel::new(
                cx as f64 + pre.mask_radius as f64 * a.cos(),
                cy as f64 + pre.mask_radius as f64 * a.sin(),
            )
        })
        .collect();
    draw::polyline(&mut img, &rim, Rgb([128, 128, 128]));
    let (n, m) = (grid.spec.patches, grid.spec.patch_size);
    for patch in 0..n * n {
        let (i, j) = (patch % n, patch / n);
        let (centre, _) = grid.spec.centre_and_up((w, h), i, j);
        let colour = draw::hue(i as f64 / n as f64 * 0.85 + if j % 2 == 0 { 0.0 } else { 0.07 });
        draw::dot(&mut img, centre, 2, colour);
        // Neighbouring patches overlap (±11.3° each, 12° apart for the paper's grid): outline
        // every second patch in each direction so that the outlines stay readable.
        if i % 2 == 1 || j % 2 == 1 {
            continue;
        }
        let px = grid.patch(patch);
        let at = |r: usize, k: usize| px[r * m + k];
        let mut outline: Vec<Pixel> = (0..m).map(|k| at(0, k)).collect();
        outline.extend((0..m).map(|r| at(r, m - 1)));
        outline.extend((0..m).rev().map(|k| at(m - 1, k)));
        outline.extend((0..m).rev().map(|r| at(r, 0)));
        draw::polyline(&mut img, &outline, colour);
    }
    img
}

/// A contact sheet of selected patches (`(i, j)` = patch column, row) of `grid`'s shape, each
/// sampled at `side × side` from the full-resolution image, so straight edges can be inspected.
pub fn detail_sheet(
    cam: &Camera,
    masked: &RgbImage,
    grid: &PatchGrid,
    picks: &[(usize, usize)],
    side: usize,
) -> Result<RgbImage> {
    let mut tiles = Vec::with_capacity(picks.len());
    for &(i, j) in picks {
        let (centre, up) = grid.spec.centre_and_up(cam.image_size(), i, j);
        let (frame, _) = TangentFrame::from_centre_and_up(cam, centre, up)
            .map_err(|e| bad_input!("patch ({i}, {j}): {e}"))?;
        let pixels = frame
            .grid(cam, grid.spec.half_extent, side, side)
            .map_err(|e| bad_input!("patch ({i}, {j}): {e}"))?;
        let samples = BilinearPlan::new(&pixels, masked.width() as usize, masked.height() as usize)
            .sample_rgb(masked);
        tiles.push(rgb_samples_to_image(&samples, side as u32, side as u32));
    }
    Ok(draw::contact_sheet(&tiles, 6, Rgb([40, 40, 40])))
}

/// Retargets `motion` onto a seeded subject and writes a contact sheet of `frames` evenly
/// spaced frames as the head-mounted camera `cam` sees them: skeleton lines, or ray-traced
/// with `render`.
pub fn motion_sheet(
    motion: &MotionArgs,
    out: &std::path::Path,
    frames: u32,
    seed: u64,
    render: bool,
    cam: &OcamCalib,
) -> Result<()> {
    let m = load_motion_args(motion)?;
    let (track, _) = body_track(&m, motion)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let setup = SequenceSetup::sample(&mut rng, track.body.len(), track.fps, &[]);
    let seq = ego_sequence(&track, &setup);
    let n = frames as usize;
    let picks: Vec<usize> = (0..n)
        .map(|i| i * (seq.len().max(1) - 1) / (n.max(2) - 1).max(1))
        .collect();
    let tiles: Vec<RgbImage> = if render {
        let look = Appearance::sample(&mut rng);
        let area = floor_area(&seq);
        let room = Room::sample(&mut rng, area);
        let (w, h) = cam.image_size();
        let small = Resampled::new(cam.clone(), ImageTransform::resize((w, h), (w / 3, h / 3)))?;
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
    io::write_png(out, &draw::contact_sheet(&tiles, 4, Rgb([20, 20, 20])))?;
    eprintln!(
        "wrote {out:?}: {} of {} frames, subject {:.2} m, profile {}",
        picks.len(),
        seq.len(),
        setup.subject.height,
        track.profile
    );
    Ok(())
}

/// Body-15 of a motion (with the user's joint map, if any), its unit checked.
pub fn body_track(
    m: &JointMotion,
    args: &MotionArgs,
) -> Result<(BodyTrack, egomocap_skeleton::mocap::body15::ScaleCheck)> {
    let map = match &args.joint_map {
        Some(p) => Some(JointMap::from_path(p)?),
        None => None,
    };
    let mut track = extract_with(m, map.as_ref())?;
    let check = if args.bvh_scale.is_some() {
        egomocap_skeleton::mocap::body15::ScaleCheck::AsRead {
            body_m: egomocap_skeleton::mocap::body15::body_length(&track),
        }
    } else {
        check_scale(&mut track)
    };
    Ok((track, check))
}

pub fn load_motion_args(args: &MotionArgs) -> Result<JointMotion> {
    let opts = LoadOptions {
        bvh_metres_per_unit: args.bvh_scale,
        asf: args.asf.clone(),
        character: args.character.clone(),
        amc_fps: None,
    };
    Ok(load_motion(&args.file, &opts)?)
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
