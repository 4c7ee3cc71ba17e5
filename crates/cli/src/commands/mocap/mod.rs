//! `egomocap mocap info | view | corpus`: motion files, how they look from the head-mounted
//! camera, and all of them as one corpus.

mod corpus;

use anyhow::Result;
use egomocap_geometry::{FisheyeCamera, ImageTransform, OcamCalib, Pixel, Resampled};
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
use serde_json::json;

use crate::args::{MocapCommand, MotionArgs};
use crate::{draw, io};

pub fn run(cmd: MocapCommand) -> Result<()> {
    match cmd {
        MocapCommand::Corpus { cmd } => corpus::run(cmd),
        MocapCommand::Info { motion } => {
            let m = load(&motion)?;
            let body = body_track(&m, &motion);
            let profile = body.as_ref().map(|b| b.0.profile.to_string()).ok();
            let scale = body.as_ref().ok().map(|b| b.1);
            let unrecognised = body.as_ref().err().map(|e| e.to_string());
            let info = json!({
                "source": m.source,
                "frames": m.frames(),
                "fps": m.fps,
                "duration_s": m.duration(),
                "joints": m.names,
                "body_profile": profile,
                "scale_check": scale,
                "unrecognised": unrecognised,
            });
            println!("{}", serde_json::to_string_pretty(&info)?);
            Ok(())
        }
        MocapCommand::View {
            motion,
            out,
            frames,
            seed,
            render,
            calib,
        } => {
            let cam = match &calib {
                Some(path) => super::body::load_ocam(path)?,
                None => OcamCalib::builtin_01_12(),
            };
            view(&motion, &out, frames, seed, render, &cam)
        }
    }
}

/// Retargets `motion` onto a seeded subject and writes a contact sheet of `frames` evenly
/// spaced frames as the head-mounted camera `cam` sees them: skeleton lines, or ray-traced
/// with `render`.
pub fn view(
    motion: &MotionArgs,
    out: &std::path::Path,
    frames: u32,
    seed: u64,
    render: bool,
    cam: &OcamCalib,
) -> Result<()> {
    let m = load(motion)?;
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
fn body_track(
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

fn load(args: &MotionArgs) -> Result<JointMotion> {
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
