//! Contact sheets of a pose file drawn over the frames it was predicted from: each frame's
//! 256² network input enlarged, the body (and, refined, the body before refinement), both
//! hands (dimmed when flagged out of view) and, for a synthetic dataset, the true skeletons;
//! optionally beside each frame its side view. Positions are the pose file's: camera frame,
//! metres.

use std::ops::Range;
use std::path::{Path, PathBuf};

use egomocap_geometry::preprocess::Preprocess;
use egomocap_geometry::{FisheyeCamera, OcamCalib, Pixel, Resampled};
use egomocap_nets::posefile::Poses;
use egomocap_nets::predict::Prediction;
use egomocap_pipeline::score::LabelledFrame;
use egomocap_skeleton::joints::{BODY_CHAINS, HAND_CHAINS};
use egomocap_skeleton::Joint;
use egomocap_synth::reader::Dataset;
use image::{Rgb, RgbImage};
use rayon::prelude::*;

use crate::error::{bad_input, Result};
use crate::side_view::SideView;

/// Each frame is drawn on the 256² network input enlarged this many times.
const ZOOM: u32 = 2;
const BODY: Rgb<u8> = Rgb([240, 40, 40]);
const BODY_BEFORE: Rgb<u8> = Rgb([150, 150, 150]);
const HAND: Rgb<u8> = Rgb([255, 150, 30]);
const HAND_OUT_OF_VIEW: Rgb<u8> = Rgb([110, 80, 50]);
const TRUE: Rgb<u8> = Rgb([40, 230, 60]);

/// A pose file ready to be drawn over its frames.
pub struct PoseSheet<'a> {
    poses: &'a Poses,
    /// The frames' images, one per pose-file frame.
    paths: Vec<PathBuf>,
    input_camera: Resampled<OcamCalib>,
    truth: Option<Vec<LabelledFrame>>,
    /// One side view per sequence of the file, with its frames.
    side: Option<Vec<(Range<usize>, SideView)>>,
}

impl<'a> PoseSheet<'a> {
    /// `poses` (read from `pred`, named in messages) over the frames below `input` seen by
    /// `camera` (`egomocap_pipeline::camera::frames_camera`, named `camera_name`); with
    /// `truth` the labels of a synthetic dataset `input` too, with `side` each frame's side
    /// view. Every frame must be there.
    pub fn new(
        poses: &'a Poses,
        pred: &Path,
        input: &Path,
        (camera, camera_name): (OcamCalib, &str),
        truth: bool,
        side: bool,
    ) -> Result<Self> {
        if poses.frames() == 0 {
            return Err(bad_input!("{}: no frames to draw", pred.display()));
        }
        let pre = Preprocess::for_image_size(camera.image_size())
            .ok_or_else(|| bad_input!("{camera_name}: taller than wide; no network input"))?;
        let input_camera =
            Resampled::new(camera, pre.input_transform()).map_err(|e| bad_input!("{e}"))?;
        let paths: Vec<PathBuf> = poses.frames.iter().map(|n| input.join(n)).collect();
        if let Some((name, _)) = poses
            .frames
            .iter()
            .zip(&paths)
            .find(|(_, path)| !path.is_file())
        {
            return Err(bad_input!(
                "{}: frame {name} is not in {} (give the folder `predict --input` read)",
                pred.display(),
                input.display()
            ));
        }
        let truth = match truth {
            false => None,
            true => {
                let ds = egomocap_synth::reader::Dataset::open(input)
                    .map_err(|e| bad_input!("--truth needs a synthetic dataset as --input: {e}"))?;
                let labels = egomocap_pipeline::score::labelled_frames(poses, &ds, input)
                    .map_err(|e| bad_input!("{e}"))?;
                Some(labels)
            }
        };
        // One view per sequence (the file's frames sharing a folder, as `refine` groups them):
        // the camera sits still on the head within one, while a dataset's sequences each have
        // a mount of their own.
        let side = side.then(|| {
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
        Ok(PoseSheet {
            poses,
            paths,
            input_camera,
            truth,
            side,
        })
    }

    /// Frame `f`'s picture (beside its side view when asked for). A placeholder for an
    /// unreadable image (`frame_valid` 0) is not read again: a dark tile carries its pose and
    /// says so.
    pub fn picture(&self, f: usize) -> Result<RgbImage> {
        let poses = self.poses;
        let input = if poses.is_valid(f) {
            egomocap_pipeline::frames::network_input(&self.paths[f])
                .map_err(|e| bad_input!("{e}"))?
                .input
        } else {
            RgbImage::from_pixel(256, 256, Rgb([45, 45, 45]))
        };
        let on_image = |j: &[Joint]| -> Vec<Option<Pixel>> {
            j.iter()
                .map(|p| {
                    self.input_camera
                        .project(*p)
                        .ok()
                        .map(|p| crate::draw::zoomed(p, ZOOM))
                })
                .collect()
        };
        let mut tile = crate::draw::zoom(&input, ZOOM);
        let truth = self.truth.as_ref().map(|t| &t[f]);
        draw_frame(&mut tile, &on_image, poses, f, truth);
        crate::chart::label(&mut tile, 6, 6, &poses.frames[f]);
        if !poses.is_valid(f) {
            crate::chart::label(
                &mut tile,
                6,
                26,
                "unreadable image: the pose is a placeholder (frame_valid 0)",
            );
        }
        Ok(match &self.side {
            None => tile,
            Some(views) => {
                let (_, view) = views
                    .iter()
                    .find(|(range, _)| range.contains(&f))
                    .expect("the sequences cover every frame");
                let mut panel = view.panel();
                draw_frame(&mut panel, &|j| view.place_all(j), poses, f, truth);
                crate::draw::grid(&[tile, panel], 2, 0, Rgb([20, 20, 20]))
            }
        })
    }

    /// The sheet of `tiles` evenly spaced frames (at most every frame), captioned with `pred`
    /// and what the colours mean; returns it and the frames drawn.
    pub fn sheet(&self, tiles: usize, pred: &Path) -> Result<(RgbImage, usize)> {
        let n = self.poses.frames();
        let tiles = tiles.min(n);
        let picked: Vec<usize> = (0..tiles).map(|i| i * n / tiles).collect();
        let pictures = picked
            .par_iter()
            .map(|&f| self.picture(f))
            .collect::<Result<Vec<_>>>()?;
        let columns = if self.side.is_some() { 2 } else { 4 };
        let sheet = crate::draw::grid(&pictures, tiles.min(columns) as u32, 4, Rgb([20, 20, 20]));
        let refined = if self.poses.body_input.is_some() {
            ", grey before refinement"
        } else {
            ""
        };
        let truth_said = if self.truth.is_some() {
            "; true green (hands labelled in view)"
        } else {
            ""
        };
        let side_said = if self.side.is_some() {
            "; beside each, seen from the side"
        } else {
            ""
        };
        let caption = format!(
            "{}: {tiles} of {n} frames; body red{refined}, hands orange (dark: flagged out of view){truth_said}{side_said}",
            pred.display()
        );
        Ok((crate::chart::with_caption(&sheet, &[&caption]), tiles))
    }
}

/// The body network's predictions `preds` of the frames `frames` of the dataset `ds` (in
/// `data`) drawn: for each motion source, its median-error and its worst frame (two motions
/// per row), the network input enlarged 2× with the true (green) and predicted (red)
/// skeletons, labelled with the motion, the frame and its MPJPE.
pub fn median_and_worst(
    data: &Path,
    ds: &Dataset,
    frames: &[usize],
    preds: &[Prediction],
) -> Result<RgbImage> {
    use egomocap_geometry::preprocess::Preprocess;
    use egomocap_geometry::{FisheyeCamera, Resampled};
    use egomocap_nets::data::{frame_joints, read_network_input};
    use egomocap_skeleton::joints::BODY_CHAINS;
    use image::Rgb;
    let (cam, _) = egomocap_pipeline::camera::frames_camera(None, data)?;
    let pre = Preprocess::for_image_size(cam.image_size()).ok_or_else(|| {
        bad_input!(
            "{}: the dataset's camera is taller than wide; no network input",
            data.display()
        )
    })?;
    let input_cam = Resampled::new(cam, pre.input_transform()).map_err(|e| bad_input!("{e}"))?;
    let truth = |g: usize| frame_joints(ds, g).map_err(|e| bad_input!("{e}"));
    // motion -> (frame MPJPE in metres, index into `frames`)
    let mut groups: std::collections::BTreeMap<String, Vec<(f64, usize)>> = Default::default();
    for (i, (&g, p)) in frames.iter().zip(preds).enumerate() {
        let (_, gt) = truth(g)?;
        let e = egomocap_skeleton::metrics::joint_errors(&p.joints, &gt)
            .iter()
            .sum::<f64>()
            / 15.0;
        let seq = ds.frame(g).map_or(0, |r| r.sequence);
        let motion = ds.motion(seq).unwrap_or("unknown").to_string();
        groups.entry(motion).or_default().push((e, i));
    }
    let mut tiles = Vec::new();
    for (motion, mut rows) in groups {
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        let picks = [
            ("median", rows[rows.len() / 2]),
            ("worst", rows[rows.len() - 1]),
        ];
        for (what, (e, i)) in picks {
            let (image, gt) = truth(frames[i])?;
            let input = read_network_input(&image).map_err(|e| bad_input!("{e}"))?;
            let mut tile = crate::draw::zoom(&input, 2);
            for (pose, colour) in [
                (&gt[..], Rgb([40, 230, 60])),
                (&preds[i].joints[..], Rgb([240, 40, 40])),
            ] {
                crate::draw::skeleton(&mut tile, &input_cam, 2, pose, &BODY_CHAINS, colour, true);
            }
            let name = image
                .strip_prefix(data)
                .unwrap_or(&image)
                .display()
                .to_string();
            crate::chart::label(
                &mut tile,
                6,
                6,
                &format!("{motion}, {what}: {:.0} mm", e * 1e3),
            );
            crate::chart::label(&mut tile, 6, 480, &name);
            tiles.push(tile);
        }
    }
    let sheet = crate::draw::grid(&tiles, tiles.len().min(4) as u32, 4, Rgb([20, 20, 20]));
    let caption = format!(
        "{}: each motion's median-error and worst frame of {} evaluated; green true, red predicted",
        data.display(),
        frames.len()
    );
    Ok(crate::chart::with_caption(&sheet, &[&caption]))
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
