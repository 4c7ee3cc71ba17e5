//! Contact sheets of pose files drawn over the frames they were predicted from (`view`, and
//! `capture --sheet`; shared by the commands, this module imports none of them).

use std::path::{Path, PathBuf};

use anyhow::Result;
use egomocap_geometry::preprocess::Preprocess;
use egomocap_geometry::{FisheyeCamera, Pixel, Resampled};
use egomocap_nets::posefile::Poses;
use egomocap_pipeline::score::LabelledFrame;
use egomocap_skeleton::joints::{BODY_CHAINS, HAND_CHAINS};
use egomocap_skeleton::Joint;
use image::{Rgb, RgbImage};
use rayon::prelude::*;

use crate::args::ViewArgs;
use crate::bad_input;
use crate::side_view::SideView;

/// Each frame is drawn on the 256² network input enlarged this many times.
const ZOOM: u32 = 2;
const BODY: Rgb<u8> = Rgb([240, 40, 40]);
const BODY_BEFORE: Rgb<u8> = Rgb([150, 150, 150]);
const HAND: Rgb<u8> = Rgb([255, 150, 30]);
const HAND_OUT_OF_VIEW: Rgb<u8> = Rgb([110, 80, 50]);
const TRUE: Rgb<u8> = Rgb([40, 230, 60]);

/// What [`write`] wrote.
pub struct Written {
    /// Frames on the sheet.
    pub tiles: usize,
    /// How the frames' camera was chosen.
    pub camera_name: String,
    /// With `--each`: how many pictures went into the folder.
    pub each: Option<usize>,
}

/// Draws the pose file `args.pred` over its frames under `args.input` and writes the sheet
/// `args.out` (and with `args.each` every frame's picture).
pub fn write(args: &ViewArgs) -> Result<Written> {
    let poses = Poses::read(&args.pred).map_err(|e| bad_input!("{e}"))?;
    if poses.frames() == 0 {
        return Err(bad_input!("{}: no frames to draw", args.pred.display()));
    }
    let (camera, camera_name) =
        egomocap_pipeline::camera::frames_camera(args.calib.as_deref(), &args.input)?;
    let pre = Preprocess::for_image_size(camera.image_size())
        .ok_or_else(|| bad_input!("{camera_name}: taller than wide; no network input"))?;
    let input_camera =
        Resampled::new(camera, pre.input_transform()).map_err(|e| bad_input!("{e}"))?;
    // Every frame must be there before anything is drawn.
    let paths: Vec<PathBuf> = poses.frames.iter().map(|n| args.input.join(n)).collect();
    if let Some((name, _)) = poses
        .frames
        .iter()
        .zip(&paths)
        .find(|(_, path)| !path.is_file())
    {
        return Err(bad_input!(
            "{}: frame {name} is not in {} (give the folder `predict --input` read)",
            args.pred.display(),
            args.input.display()
        ));
    }
    let truth = match args.truth {
        false => None,
        true => {
            let ds = egomocap_synth::reader::Dataset::open(&args.input)
                .map_err(|e| bad_input!("--truth needs a synthetic dataset as --input: {e}"))?;
            let labels = egomocap_pipeline::score::labelled_frames(&poses, &ds, &args.input)
                .map_err(|e| bad_input!("{e}"))?;
            Some(labels)
        }
    };
    // One view per sequence (the file's frames sharing a folder, as `refine` groups them):
    // the camera sits still on the head within one, while a dataset's sequences each have a
    // mount of their own.
    let side: Option<Vec<(std::ops::Range<usize>, SideView)>> = args.side.then(|| {
        poses
            .sequences()
            .into_iter()
            .map(|range| {
                let bodies: Vec<[Joint; 15]> = range
                    .clone()
                    .map(|f| {
                        joints_of(&poses.body, f)
                            .try_into()
                            .expect("15 body joints")
                    })
                    .collect();
                (range, SideView::fit(&bodies, ZOOM * 256))
            })
            .collect()
    });
    let draw = |f: usize| -> Result<RgbImage> {
        // A placeholder for an unreadable image (`frame_valid` 0): its image is not read
        // again; a dark tile carries the placeholder's pose and says so.
        let input = if poses.is_valid(f) {
            egomocap_pipeline::frames::network_input(&paths[f])
                .map_err(|e| bad_input!("{e}"))?
                .input
        } else {
            RgbImage::from_pixel(256, 256, Rgb([45, 45, 45]))
        };
        let on_image = |j: &[Joint]| -> Vec<Option<Pixel>> {
            j.iter()
                .map(|p| {
                    input_camera
                        .project(*p)
                        .ok()
                        .map(|p| crate::draw::zoomed(p, ZOOM))
                })
                .collect()
        };
        let mut tile = crate::draw::zoom(&input, ZOOM);
        let truth = truth.as_ref().map(|t| &t[f]);
        draw_frame(&mut tile, &on_image, &poses, f, truth);
        crate::plot::label(&mut tile, 6, 6, &poses.frames[f]);
        if !poses.is_valid(f) {
            crate::plot::label(
                &mut tile,
                6,
                26,
                "unreadable image: the pose is a placeholder (frame_valid 0)",
            );
        }
        Ok(match &side {
            None => tile,
            Some(views) => {
                let (_, view) = views
                    .iter()
                    .find(|(range, _)| range.contains(&f))
                    .expect("the sequences cover every frame");
                let mut panel = view.panel();
                draw_frame(&mut panel, &|j| view.place_all(j), &poses, f, truth);
                crate::draw::grid(&[tile, panel], 2, 0, Rgb([20, 20, 20]))
            }
        })
    };
    let n = poses.frames();
    let tiles = (args.tiles as usize).min(n);
    let picked: Vec<usize> = (0..tiles).map(|i| i * n / tiles).collect();
    let pictures = picked
        .par_iter()
        .map(|&f| draw(f))
        .collect::<Result<Vec<_>>>()?;
    let columns = if side.is_some() { 2 } else { 4 };
    let sheet = crate::draw::grid(&pictures, tiles.min(columns) as u32, 4, Rgb([20, 20, 20]));
    let refined = if poses.body_input.is_some() {
        ", grey before refinement"
    } else {
        ""
    };
    let truth_said = if truth.is_some() {
        "; true green (hands labelled in view)"
    } else {
        ""
    };
    let side_said = if side.is_some() {
        "; beside each, seen from the side"
    } else {
        ""
    };
    let caption = format!(
        "{}: {tiles} of {n} frames; body red{refined}, hands orange (dark: flagged out of view){truth_said}{side_said}",
        args.pred.display()
    );
    crate::io::write_png(&args.out, &crate::plot::with_caption(&sheet, &[&caption]))?;
    let mut each = None;
    if let Some(dir) = &args.each {
        std::fs::create_dir_all(dir).map_err(|e| bad_input!("{}: {e}", dir.display()))?;
        let bar = indicatif::ProgressBar::new(n as u64);
        (0..n).into_par_iter().try_for_each(|f| -> Result<()> {
            let name = poses.frames[f].replace(['/', '\\'], "_");
            let name = Path::new(&name).with_extension("png");
            crate::io::write_png(&dir.join(name), &draw(f)?)?;
            bar.inc(1);
            Ok(())
        })?;
        bar.finish_and_clear();
        each = Some(n);
    }
    Ok(Written {
        tiles,
        camera_name,
        each,
    })
}

/// Frame `f`'s joints of a `(F, J, 3)` pose array, metres.
fn joints_of(a: &ndarray::Array3<f32>, f: usize) -> Vec<Joint> {
    a.slice(ndarray::s![f, .., ..])
        .outer_iter()
        .map(|j| Joint::new(f64::from(j[0]), f64::from(j[1]), f64::from(j[2])))
        .collect()
}

/// Draws frame `f` of `poses` onto `tile`, each joint where `place` puts it: the true
/// skeletons first when there are labels (hands only when labelled in view), then the body
/// before refinement when the file has it, the body, and both hands (dimmed when flagged out
/// of view).
fn draw_frame(
    tile: &mut RgbImage,
    place: &dyn Fn(&[Joint]) -> Vec<Option<Pixel>>,
    poses: &Poses,
    f: usize,
    truth: Option<&LabelledFrame>,
) {
    let mut sk = |j: &[Joint], chains: &[&[usize]], colour, bold| {
        crate::draw::skeleton_at(tile, &place(j), chains, colour, bold)
    };
    if let Some(t) = truth {
        sk(&t.body, &BODY_CHAINS, TRUE, true);
        for (hand, visible) in t.hands.iter().zip(t.visible) {
            if visible >= egomocap_synth::hand_crops::MIN_VISIBLE_JOINTS {
                sk(hand, &HAND_CHAINS, TRUE, false);
            }
        }
    }
    if let Some(before) = &poses.body_input {
        sk(&joints_of(before, f), &BODY_CHAINS, BODY_BEFORE, false);
    }
    sk(&joints_of(&poses.body, f), &BODY_CHAINS, BODY, true);
    for (hand, in_view) in [
        (&poses.left_hand, &poses.left_hand_in_view),
        (&poses.right_hand, &poses.right_hand_in_view),
    ] {
        if let Some(hand) = hand {
            let seen = in_view.as_ref().is_none_or(|v| v[f] > 0.5);
            let colour = if seen { HAND } else { HAND_OUT_OF_VIEW };
            sk(&joints_of(hand, f), &HAND_CHAINS, colour, false);
        }
    }
}
