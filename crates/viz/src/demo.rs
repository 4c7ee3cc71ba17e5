//! `egomocap demo`'s pictures: the whole pipeline with the shipped models, nothing to download. First a
//! checkered room through the fisheye lens and what FisheyeViT sees of it (the undistorted patch
//! mosaic, the patch grid on the fisheye image); then a short procedural synthetic sequence
//! through the body network, the hands stage and the motion prior, each drawn predicted against
//! true and scored (MPJPE, PA-MPJPE, the refinement's change).

use std::path::Path;

use egomocap_geometry::pattern::Scene;
use egomocap_geometry::PatchGridSpec;
use egomocap_skeleton::mocap::body15::{check_scale, extract_with};
use egomocap_skeleton::mocap::{load_motion, LoadOptions};
use image::{Rgb, RgbImage};

use crate::draw;
use crate::undistort::{Camera, PatchSource};

/// Any stage's error: the demo chains the renderer, the pipeline and the pictures, and stops
/// at the first that fails with that stage's own error.
pub type DemoResult<T> = Result<T, Box<dyn std::error::Error + Send + Sync>>;

/// Where the demo's lines go: `out` the pictures and numbers it wrote (stdout of `egomocap
/// demo`), `note` what it does meanwhile (stderr).
pub struct Say<'a> {
    pub out: &'a dyn Fn(&str),
    pub note: &'a dyn Fn(&str),
}

impl Say<'_> {
    fn out(&self, line: &str) {
        (self.out)(line)
    }
    fn note(&self, line: &str) {
        (self.note)(line)
    }
}

/// Writes a PNG through a temporary file beside it, renamed into place.
fn save_png(path: &Path, image: &RgbImage) -> DemoResult<()> {
    egomocap_data::atomic::write_atomic(path, |tmp| {
        image
            .save_with_format(tmp, image::ImageFormat::Png)
            .map_err(std::io::Error::other)
    })?;
    Ok(())
}

/// Writes pretty JSON through a temporary file beside it, renamed into place.
fn save_json(path: &Path, value: &serde_json::Value) -> DemoResult<()> {
    let text = serde_json::to_string_pretty(value)?;
    egomocap_data::atomic::write_atomic(path, |tmp| std::fs::write(tmp, &text))?;
    Ok(())
}

/// Patches (column, row) spread over the image circle for the detail sheet: centre, middle ring, rim.
const DETAIL_PICKS: [(usize, usize); 16] = [
    (2, 2),
    (6, 1),
    (9, 1),
    (13, 2),
    (1, 6),
    (6, 6),
    (9, 6),
    (14, 6),
    (1, 9),
    (6, 9),
    (9, 9),
    (14, 9),
    (2, 13),
    (6, 14),
    (9, 14),
    (13, 13),
];

/// Writes the demo's pictures and metrics into `out`: the checkered room through `cam` (`samples`²
/// rays per pixel), what FisheyeViT sees of it, the synthetic subject jogging when the motion
/// file `jog` is given, then the shipped networks and prior on a short procedural sequence.
/// `say` hears each line the demo has to say.
pub fn run(
    out: &Path,
    cam: &Camera,
    samples: u32,
    jog: Option<&Path>,
    say: &Say,
) -> DemoResult<()> {
    let fisheye = Scene::checker_room().render(cam, samples);
    let spec = PatchGridSpec {
        patches: 16,
        patch_size: 16,
        half_extent: 0.2,
    };
    let grid = spec.build(cam)?;
    let pre = crate::undistort::preprocess_for(cam)?;
    let masked = pre.crop_circle(&fisheye)?;
    let files = [
        ("fisheye.png", fisheye.clone(), "the rendered fisheye image"),
        (
            "patches_network.png",
            draw::zoom(
                &crate::undistort::mosaic(&pre, &masked, &grid, PatchSource::Network),
                3,
            ),
            "the 16×16 undistorted patches the network sees (256² input, 3× zoom)",
        ),
        (
            "patches_full.png",
            draw::zoom(
                &crate::undistort::mosaic(&pre, &masked, &grid, PatchSource::Full),
                3,
            ),
            "the same patches sampled from the full-resolution image (3× zoom)",
        ),
        (
            "patches_detail.png",
            crate::undistort::detail_sheet(cam, &masked, &grid, &DETAIL_PICKS, 128)?,
            "16 patches across the image at 128² samples: every edge is straight",
        ),
        (
            "patch_grid_overlay.png",
            crate::undistort::overlay(cam, &pre, &fisheye, &grid),
            "every patch's outline on the fisheye image",
        ),
    ];
    for (name, img, what) in &files {
        let path = out.join(name);
        save_png(&path, img)?;
        say.out(&format!("{:<40} {what}", path.display()));
    }
    say.out("Straight checker edges stay straight inside every patch: the tangent-plane sampling undoes the lens distortion.");
    // The synthetic data generator, if the shared mocap is beside the repository.
    if let Some(jog) = jog {
        let path = out.join("synthetic_jog.png");
        let m = load_motion(jog, &LoadOptions::default())?;
        let mut track = extract_with(&m, None)?;
        check_scale(&mut track);
        let cam = egomocap_geometry::OcamCalib::builtin_01_12();
        let sheet = crate::motion::motion_sheet(&track, 6, 0, true, &cam)?;
        save_png(&path, &sheet.image)?;
        say.note(&format!(
            "wrote {path:?}: {} of {} frames, subject {:.2} m, profile {}",
            sheet.drawn, sheet.frames, sheet.subject_height, track.profile
        ));
        say.out(&format!(
            "{:<40} a synthetic subject jogging, ray-traced from the head-mounted camera",
            path.display()
        ));
    } else {
        say.out("(../shared/data/mocap not found: skipping the synthetic-data picture)");
    }
    body_network(out, say)?;
    Ok(())
}

/// Renders a short synthetic sequence (procedural actions: no mocap files needed), runs the
/// shipped body network on it and draws predicted (red) against true (green) skeletons.
/// `body_side_view.png`: four of the body tiles, each beside its side view (fitted to every
/// predicted body of its sequence), the depth along the rays that the overlay cannot show.
fn side_view(
    say: &Say,
    out: &std::path::Path,
    tiles: &[image::RgbImage],
    pred: &[Vec<egomocap_skeleton::Joint>],
    truth: &[Vec<egomocap_skeleton::Joint>],
    sequences: &[(
        Vec<egomocap_nets::predict::Prediction>,
        Vec<Vec<egomocap_skeleton::Joint>>,
    )],
) -> DemoResult<()> {
    // One view per sequence, as `view --side` fits them: each has its own mount.
    let views: Vec<crate::side_view::SideView> = sequences
        .iter()
        .map(|(preds, _)| {
            let bodies: Vec<[egomocap_skeleton::Joint; 15]> =
                preds.iter().map(|p| p.joints).collect();
            crate::side_view::SideView::fit(&bodies, 512)
        })
        .collect();
    if views.is_empty() {
        return Ok(());
    }
    let per_sequence = (tiles.len() / views.len()).max(1);
    let chains = &egomocap_skeleton::joints::BODY_CHAINS;
    let pairs: Vec<image::RgbImage> = (0..tiles.len())
        .step_by(3)
        .map(|i| {
            let view = &views[(i / per_sequence).min(views.len() - 1)];
            let mut panel = view.panel();
            for (pose, colour) in [
                (&truth[i], Rgb([40, 230, 60])),
                (&pred[i], Rgb([240, 40, 40])),
            ] {
                draw::skeleton_at(&mut panel, &view.place_all(pose), chains, colour, true);
            }
            draw::grid(&[tiles[i].clone(), panel], 2, 0, Rgb([20, 20, 20]))
        })
        .collect();
    let sheet = draw::grid(&pairs, 2, 4, Rgb([20, 20, 20]));
    let caption = "the same frames seen from the side (upright, forward to the right, 0.5 m grid, \
                   the camera white): green true, red predicted";
    let path = out.join("body_side_view.png");
    save_png(&path, &crate::chart::with_caption(&sheet, &[caption]))?;
    say.out(&format!(
        "{:<40} {} of them beside their side view: the depth along each ray",
        path.display(),
        pairs.len()
    ));
    Ok(())
}

fn body_network(out: &std::path::Path, say: &Say) -> DemoResult<()> {
    use egomocap_skeleton::metrics::{SequenceMetrics, SkeletonKind};
    use egomocap_synth::dataset::{generate_sequence, ray_table, SynthSettings};
    // The shipped networks and prior, as `capture` runs them.
    let pipeline = match egomocap_pipeline::Pipeline::shipped() {
        Ok(p) => p,
        Err(e) => {
            say.out(&format!("(skipping the networks: {e})"));
            return Ok(());
        }
    };
    let model = pipeline.body();
    let settings = SynthSettings::procedural_only(3, 60, 2024, 2, true);
    let rays = ray_table(&settings)?;
    let input_cam = network_input_camera()?;
    let (mut tiles, mut pred, mut truth) = (Vec::new(), Vec::new(), Vec::new());
    // Frames with both hands in view, for the hands below.
    let mut hand_frames: Vec<HandFrame> = Vec::new();
    // Whole sequences, for the refinement below.
    let mut sequences: Vec<(
        Vec<egomocap_nets::predict::Prediction>,
        Vec<Vec<egomocap_skeleton::Joint>>,
    )> = Vec::new();
    for s in 0..settings.sequences {
        let (images, labels, _) = generate_sequence(&settings, &[], &[], &rays, s);
        let rgb: Vec<image::RgbImage> = images.iter().map(|i| i.rgb.clone()).collect();
        let preds = model.predict_images(&rgb);
        let gts: Vec<Vec<egomocap_skeleton::Joint>> = (0..images.len())
            .map(|f| {
                (0..15)
                    .map(|j| {
                        egomocap_skeleton::Joint::new(
                            labels.body[[f, j, 0]].into(),
                            labels.body[[f, j, 1]].into(),
                            labels.body[[f, j, 2]].into(),
                        )
                    })
                    .collect()
            })
            .collect();
        for f in (0..images.len()).step_by(5) {
            let seen =
                |v: &ndarray::Array2<f32>| egomocap_synth::hand_crops::in_view(&v.row(f).to_vec());
            if seen(&labels.left_hand_visible) && seen(&labels.right_hand_visible) {
                let hand = |a: &ndarray::Array3<f32>| -> [egomocap_skeleton::Joint; 21] {
                    std::array::from_fn(|j| {
                        egomocap_skeleton::Joint::new(
                            a[[f, j, 0]].into(),
                            a[[f, j, 1]].into(),
                            a[[f, j, 2]].into(),
                        )
                    })
                };
                hand_frames.push(HandFrame {
                    image: rgb[f].clone(),
                    truth: [hand(&labels.left_hand), hand(&labels.right_hand)],
                });
            }
        }
        let picks: Vec<usize> = (0..4).map(|k| k * (images.len() - 1) / 3).collect();
        for &f in &picks {
            let (img, p, gt) = (&rgb[f], &preds[f], &gts[f]);
            let mut tile = draw::zoom(img, 2);
            for (pose, colour) in [
                (&gt[..], Rgb([40, 230, 60])),
                (&p.joints[..], Rgb([240, 40, 40])),
            ] {
                let chains = &egomocap_skeleton::joints::BODY_CHAINS;
                draw::skeleton(&mut tile, &input_cam, 2, pose, chains, colour, true);
            }
            let mm = p
                .joints
                .iter()
                .zip(gt)
                .map(|(a, b)| (a - b).norm())
                .sum::<f64>()
                / 15.0
                * 1000.0;
            crate::chart::label(&mut tile, 6, 6, &format!("frame {f}: {mm:.0} mm"));
            tiles.push(tile);
            pred.push(p.joints.to_vec());
            truth.push(gt.clone());
        }
        sequences.push((preds, gts));
    }
    let m = SequenceMetrics::evaluate(&pred, &truth, SkeletonKind::Body)?;
    let path = out.join("body_prediction.png");
    let caption = [
        format!(
            "the shipped body network ({}) on {} synthetic frames: green true, red predicted",
            model.config.name,
            tiles.len()
        ),
        format!(
            "MPJPE {:.1} mm, PA-MPJPE {:.1} mm; per frame: its MPJPE (mm)",
            m.mpjpe * 1000.0,
            m.pa_mpjpe * 1000.0
        ),
    ];
    let sheet = draw::contact_sheet(&tiles, 4, Rgb([20, 20, 20]));
    let lines: Vec<&str> = caption.iter().map(String::as_str).collect();
    save_png(&path, &crate::chart::with_caption(&sheet, &lines))?;
    say.out(&format!(
        "{:<40} the shipped body network ({}) on {} synthetic frames: red predicted, green true",
        path.display(),
        model.config.name,
        tiles.len()
    ));
    side_view(say, out, &tiles, &pred, &truth, &sequences)?;
    let metrics = serde_json::json!({
        "frames": m.frames,
        "mpjpe_mm": m.mpjpe * 1000.0,
        "pa_mpjpe_mm": m.pa_mpjpe * 1000.0,
        "ba_mpjpe_mm": m.ba_mpjpe.map(|v| v * 1000.0),
    });
    let mpath = out.join("body_metrics.json");
    save_json(&mpath, &metrics)?;
    say.out(&format!(
        "{:<40} MPJPE {:.1} mm, PA-MPJPE {:.1} mm on those frames",
        mpath.display(),
        m.mpjpe * 1000.0,
        m.pa_mpjpe * 1000.0
    ));
    if let Some(stage) = pipeline.hands() {
        hands(say, out, model, stage, &hand_frames)?;
    }
    if let Some(prior) = pipeline.prior() {
        refinement(say, out, prior, &sequences)?;
    }
    Ok(())
}

/// The built-in 01_12 camera as the 256² network input sees it (§1.5's crop and resize).
fn network_input_camera() -> DemoResult<egomocap_geometry::Resampled<egomocap_geometry::OcamCalib>>
{
    let pre = egomocap_geometry::preprocess::Preprocess::default();
    Ok(egomocap_geometry::Resampled::new(
        egomocap_geometry::OcamCalib::builtin_01_12(),
        pre.input_transform(),
    )?)
}

/// A demo frame with both hands in view: the 256² image and the true hands (camera frame).
struct HandFrame {
    image: image::RgbImage,
    truth: [[egomocap_skeleton::Joint; 21]; 2],
}

/// Runs the shipped hands stage (detector, crops, hand pose, at the body network's wrists) on
/// up to 8 demo frames with both hands in view and draws each frame's hands (red predicted,
/// green true, yellow the crop boxes) beside the two crops the hand-pose network saw.
fn hands(
    say: &Say,
    out: &std::path::Path,
    body: &egomocap_nets::predict::BodyModel,
    stage: &egomocap_pipeline::HandStage,
    frames: &[HandFrame],
) -> DemoResult<()> {
    use egomocap_pipeline::hands::{CropSource, WRISTS};
    use egomocap_skeleton::metrics::{joint_errors, pa_joint_errors};
    if frames.is_empty() {
        say.out("(no demo frame had both hands in view: skipping the hands)");
        return Ok(());
    }
    let step = frames.len().div_ceil(8);
    let picks: Vec<&HandFrame> = frames.iter().step_by(step).take(8).collect();
    let inputs: Vec<image::RgbImage> = picks.iter().map(|f| f.image.clone()).collect();
    let wrists: Vec<[egomocap_skeleton::Joint; 2]> = body
        .predict_images(&inputs)
        .iter()
        .map(|p| WRISTS.map(|w| p.joints[w]))
        .collect();
    let preds = stage.run(&inputs, CropSource::Input, &wrists)?;
    let cam = egomocap_geometry::OcamCalib::builtin_01_12();
    let input_cam = network_input_camera()?;
    // Calibrated pixel → the 2× zoomed 256² input.
    let to_tile = |u: egomocap_geometry::Pixel| draw::zoomed(input_cam.transform.forward(u), 2);
    let (mut tiles, mut root, mut pa, mut abs, mut seen) = (Vec::new(), 0.0, 0.0, 0.0, 0);
    for (f, hands) in picks.iter().zip(&preds) {
        let mut tile = draw::zoom(&f.image, 2);
        let mut crops = Vec::new();
        for (h, hand) in hands.iter().enumerate() {
            seen += usize::from(hand.in_view > 0.5);
            let truth = &f.truth[h];
            // The hand as predicted, at the true wrist (its own error) and at the body
            // network's wrist (what the pose file holds).
            let at_true: [egomocap_skeleton::Joint; 21] = hand.local.map(|l| l + truth[0]);
            for (pose, colour) in [
                (truth, Rgb([40, 230, 60])),
                (&at_true, Rgb([255, 150, 30])),
                (&hand.joints, Rgb([240, 40, 40])),
            ] {
                let chains = &egomocap_skeleton::joints::HAND_CHAINS;
                draw::skeleton(&mut tile, &input_cam, 2, pose, chains, colour, false);
            }
            if let Some(c) = &hand.crop {
                let (b, r) = (c.hand_box.centre, c.hand_box.size / 2.0);
                let corners = [(-r, -r), (r, -r), (r, r), (-r, r), (-r, -r)]
                    .map(|(dx, dy)| to_tile(egomocap_geometry::Pixel::new(b.x + dx, b.y + dy)));
                draw::polyline(&mut tile, &corners, Rgb([250, 220, 40]));
                let crop = egomocap_geometry::HandCrop::new(&cam, &c.hand_box, 128)?;
                let px = stage.crop_pixels(&crop, &f.image, true);
                crops.push(image::RgbImage::from_raw(128, 128, px).expect("128² RGB"));
            }
            let rel: Vec<egomocap_skeleton::Joint> = truth.iter().map(|j| j - truth[0]).collect();
            let e = joint_errors(&hand.local, &rel);
            root += e[1..].iter().sum::<f64>() / 20.0;
            pa += pa_joint_errors(&hand.local, &rel).iter().sum::<f64>() / 21.0;
            abs += joint_errors(&hand.joints, truth).iter().sum::<f64>() / 21.0;
        }
        // The frame (512²) with its two crops stacked on the right (2 × 128² scaled to 256²).
        let mut sheet = image::RgbImage::from_pixel(512 + 256, 512, Rgb([20, 20, 20]));
        image::imageops::overlay(&mut sheet, &tile, 0, 0);
        for (k, c) in crops.iter().enumerate() {
            image::imageops::overlay(&mut sheet, &draw::zoom(c, 2), 512, 256 * k as i64);
        }
        tiles.push(sheet);
    }
    let n = (2 * picks.len()) as f64;
    let path = out.join("hands_prediction.png");
    let sheet = draw::contact_sheet(&tiles, 2, Rgb([20, 20, 20]));
    let caption = [
        "the shipped hands stage: green true, orange predicted at the true wrist,",
        "red predicted at the body network's wrist, yellow the crop boxes;",
        "right of each frame its two crops (left hand above)",
    ];
    save_png(&path, &crate::chart::with_caption(&sheet, &caption))?;
    say.out(&format!(
        "{:<40} the shipped hands stage on {} synthetic frames: green true, orange predicted at the true wrist, red at the body network's wrist, yellow the crop boxes; right, the crops (left hand first)",
        path.display(),
        picks.len()
    ));
    let metrics = serde_json::json!({
        "frames": picks.len(),
        "hands": 2 * picks.len(),
        "hands_flagged_in_view": seen,
        "root_aligned_mpjpe_mm": root / n * 1000.0,
        "pa_mpjpe_mm": pa / n * 1000.0,
        "absolute_mpjpe_mm": abs / n * 1000.0,
        "note": "hands labelled in view; root-aligned over the 20 non-wrist joints; absolute = attached at the body network's wrists",
    });
    let mpath = out.join("hands_metrics.json");
    save_json(&mpath, &metrics)?;
    say.out(&format!(
        "{:<40} hand MPJPE {:.1} mm root-aligned, {:.1} mm PA, {:.1} mm at the body's wrists",
        mpath.display(),
        root / n * 1000.0,
        pa / n * 1000.0,
        abs / n * 1000.0
    ));
    Ok(())
}

/// Refines the demo's predicted sequences with the shipped motion prior and plots the body
/// error per frame before and after.
fn refinement(
    say: &Say,
    out: &std::path::Path,
    prior: &egomocap_nets::prior::PriorModel,
    sequences: &[(
        Vec<egomocap_nets::predict::Prediction>,
        Vec<Vec<egomocap_skeleton::Joint>>,
    )],
) -> DemoResult<()> {
    use egomocap_nets::prior::features::WHOLE;
    use egomocap_nets::prior::{Observation, RefineSettings};
    let err = |a: &[f32; 3], b: &egomocap_skeleton::Joint| {
        ((f64::from(a[0]) - b.x).powi(2)
            + (f64::from(a[1]) - b.y).powi(2)
            + (f64::from(a[2]) - b.z).powi(2))
        .sqrt()
    };
    let (mut before, mut after) = (Vec::new(), Vec::new());
    for (i, (preds, gts)) in sequences.iter().enumerate() {
        let ob = Observation {
            poses: preds
                .iter()
                .map(|p| {
                    let mut q = [[0f32; 3]; WHOLE];
                    for (j, v) in p.joints.iter().enumerate() {
                        q[j] = [v.x as f32, v.y as f32, v.z as f32];
                    }
                    q
                })
                .collect(),
            uncertainty: preds
                .iter()
                .map(|p| {
                    let mut u = [1f32; WHOLE];
                    u[..15].copy_from_slice(&p.uncertainty);
                    u
                })
                .collect(),
            hands_missing: true,
        };
        let refined = egomocap_nets::prior::refine::refine(
            prior,
            &ob,
            &RefineSettings {
                seed: i as u64,
                ..RefineSettings::recommended()
            },
        );
        for ((o, r), gt) in ob.poses.iter().zip(&refined).zip(gts) {
            before.push((0..15).map(|j| err(&o[j], &gt[j])).sum::<f64>() / 15.0 * 1000.0);
            after.push((0..15).map(|j| err(&r[j], &gt[j])).sum::<f64>() / 15.0 * 1000.0);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let path = out.join("refinement.png");
    let per_frame = |v: &[f64]| -> Vec<(f64, f64)> {
        v.iter().enumerate().map(|(i, e)| (i as f64, *e)).collect()
    };
    let (label_before, label_after) = (
        format!("body network, mean {:.1} mm", mean(&before)),
        format!("refined, mean {:.1} mm", mean(&after)),
    );
    // The sequences are drawn one after another; the label says where one ends, since a jump
    // in the error there is a new motion, not the prior.
    let lengths: Vec<String> = sequences.iter().map(|(p, _)| p.len().to_string()).collect();
    let x_label = format!(
        "frame ({} sequences of {} frames, one after another)",
        sequences.len(),
        lengths.join(" + ")
    );
    let chart = crate::chart::Chart {
        title: "body error per frame, before and after the motion prior",
        x_label: &x_label,
        y_label: "MPJPE (mm)",
        y_scale: crate::chart::Scale::Linear,
        log_floor: 1.0,
        series: vec![
            crate::chart::Series {
                label: &label_before,
                points: per_frame(&before),
                colour: Rgb([240, 40, 40]),
                mark: crate::chart::Mark::Line,
            },
            crate::chart::Series {
                label: &label_after,
                points: per_frame(&after),
                colour: Rgb([30, 90, 200]),
                mark: crate::chart::Mark::Line,
            },
        ],
    };
    save_png(&path, &chart.render())?;
    say.out(&format!(
        "{:<40} body MPJPE per frame of {} frames: red the body network ({:.1} mm), blue refined by the shipped prior ({:.1} mm)",
        path.display(),
        before.len(),
        mean(&before),
        mean(&after)
    ));
    let mpath = out.join("refinement_metrics.json");
    save_json(
        &mpath,
        &serde_json::json!({
            "frames": before.len(),
            "input_mpjpe_mm": mean(&before),
            "refined_mpjpe_mm": mean(&after),
        }),
    )?;
    Ok(())
}
