//! `egomocap eval body` and `egomocap predict body`: the body network on frames.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use egomocap_geometry::{load_camera, AnyCamera, OcamCalib};
use egomocap_nets::data::{network_frame, NetworkFrame};
use egomocap_nets::posefile::Poses;
use egomocap_nets::predict::{evaluate, predict_dataset, to_poses, BodyModel, Prediction};
use egomocap_pipeline::hands::{HandPrediction, HandStage, WRISTS};
use egomocap_skeleton::metrics::SkeletonKind;
use egomocap_skeleton::Joint;
use egomocap_synth::reader::Dataset;
use ndarray::{Array1, Array2, Array3};
use rayon::prelude::*;
use serde_json::json;

use super::partial::PartialPoses;
use crate::args::{
    BodyWeightsArgs, EvalBodyArgs, PredictBodyArgs, PredictIoArgs, PredictWholeBodyArgs,
};
use crate::bad_input;

/// The requested model: `--weights` (with its run's configuration, or `--config`), or the
/// shipped one.
pub fn load_model(args: &BodyWeightsArgs) -> Result<BodyModel> {
    if args.batch == 0 {
        return Err(bad_input!("--batch must be at least 1"));
    }
    let model = match &args.weights {
        Some(w) => {
            if !w.exists() {
                return Err(bad_input!(
                    "--weights {}: no such file or folder",
                    w.display()
                ));
            }
            BodyModel::load(w, args.config.as_deref()).map_err(|e| bad_input!("{e}"))?
        }
        None => BodyModel::shipped()?,
    };
    model
        .with_flip_test(args.flip_test)
        .map_err(|e| bad_input!("--flip-test: {e}"))?
        .with_roll_test(args.roll_test)
        .map_err(|e| bad_input!("--roll-test: {e}"))
}

/// An OCamCalib calibration file (EgoWholeMocap JSON or the toolbox's `calib_results.txt`);
/// a Kannala–Brandt one is refused, as the networks unproject through the OCamCalib model.
pub fn load_ocam(path: &Path) -> Result<OcamCalib> {
    match load_camera(path).map_err(|e| bad_input!("{e}"))? {
        AnyCamera::Ocam(c) => Ok(c),
        AnyCamera::KannalaBrandt(_) => Err(bad_input!(
            "{}: a Kannala–Brandt calibration; the networks unproject through the OCamCalib \
             model they were trained with — pass an OCamCalib file",
            path.display()
        )),
    }
}

/// The camera the frames of `input` come from, and how it was chosen: `--calib`, else the
/// camera a synthetic dataset's `meta.json` carries (`settings.camera`) or names
/// (`calibration`), else the built-in 01_12 camera.
pub fn frames_camera(calib: Option<&Path>, input: &Path) -> Result<(OcamCalib, String)> {
    frames_camera_or(calib, input, None)
}

/// [`frames_camera`], with `model`'s training camera ([`BodyModel::camera`] before
/// [`BodyModel::with_camera`]) instead of the built-in one where neither `--calib` nor the
/// frames' `meta.json` says.
pub fn frames_camera_for(
    calib: Option<&Path>,
    input: &Path,
    model: &BodyModel,
) -> Result<(OcamCalib, String)> {
    let own = model.camera();
    let fallback = (*own != OcamCalib::builtin_01_12()).then(|| {
        (
            own.clone(),
            format!(
                "\"{}\", which model {} was trained with",
                own.name(),
                model.config.name
            ),
        )
    });
    frames_camera_or(calib, input, fallback)
}

/// Says on stderr when the frames' camera is not the one `model` was trained with: it runs
/// through theirs, and scores somewhat worse than on its own lens.
pub(super) fn note_other_lens(model: &BodyModel, frames: &OcamCalib) {
    let own = model.camera();
    let named = |c: &OcamCalib| match *c == OcamCalib::builtin_01_12() {
        true => "the built-in 01_12 camera".to_string(),
        false => format!("camera \"{}\"", c.name()),
    };
    if own != frames {
        eprintln!(
            "note: model {} was trained on frames of {} and runs through {} here; expect \
             somewhat larger errors than on its own lens (docs/geometry.md, \"How far the \
             shipped networks carry to another lens\")",
            model.config.name,
            named(own),
            named(frames)
        );
    }
}

fn frames_camera_or(
    calib: Option<&Path>,
    input: &Path,
    fallback: Option<(OcamCalib, String)>,
) -> Result<(OcamCalib, String)> {
    let load = load_ocam;
    if let Some(path) = calib {
        return Ok((load(path)?, path.display().to_string()));
    }
    let meta = input.join("meta.json");
    if meta.exists() {
        let text = std::fs::read_to_string(&meta)
            .with_context(|| format!("reading {}", meta.display()))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| bad_input!("{}: {e}", meta.display()))?;
        if let Some(camera) = value.get("settings").and_then(|s| s.get("camera")) {
            let camera: OcamCalib = serde_json::from_value(camera.clone())
                .map_err(|e| bad_input!("{}: field settings.camera: {e}", meta.display()))?;
            let name = format!("{} (from {})", camera.name(), meta.display());
            return Ok((camera, name));
        }
        match value.get("calibration").and_then(|c| c.as_str()) {
            None => {}
            Some(name) if name.ends_with("(built in)") => {}
            Some(name) => {
                let path = Path::new(name);
                let path = if path.is_absolute() {
                    path.to_path_buf()
                } else {
                    input.join(path)
                };
                if !path.exists() {
                    return Err(bad_input!(
                        "{}: field calibration names \"{name}\", which is not at {}; pass --calib",
                        meta.display(),
                        path.display()
                    ));
                }
                return Ok((
                    load(&path)?,
                    format!("{} (from {})", path.display(), meta.display()),
                ));
            }
        }
    }
    Ok(fallback.unwrap_or_else(|| {
        (
            OcamCalib::builtin_01_12(),
            "built-in fisheye.calibration_01_12.json".into(),
        )
    }))
}

fn bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {what} ({{per_sec}}, eta {{eta}})"
        ))
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar
}

pub fn eval(args: &EvalBodyArgs) -> Result<()> {
    let ds = Dataset::open(&args.data).map_err(|e| bad_input!("{e}"))?;
    let model = load_model(&args.model)?
        .with_camera(&ds.camera())
        .map_err(|e| bad_input!("{}: {e}", args.data.display()))?;
    if ds.is_empty() {
        return Err(bad_input!(
            "{}: the dataset has no frames",
            args.data.display()
        ));
    }
    let n = ds.len();
    let count = args.frames.unwrap_or(n).clamp(1, n);
    let frames: Vec<usize> = (0..count).map(|i| i * n / count).collect();
    let pb = bar(frames.len() as u64, "frames");
    let preds = predict_dataset(&model, &ds, &frames, args.model.batch, &|d| {
        pb.set_position(d as u64)
    })?;
    pb.finish_and_clear();
    let ev = evaluate(&ds, &frames, &preds)?;
    let unc = json!({
        "spearman_spread": ev.spearman_spread,
        "spearman_reference_hm": ev.spearman_reference,
        "note": "Spearman correlation between each joint's error and its uncertainty (the reference value negated); higher is better",
    });
    if let Some(path) = &args.sheet {
        write_sheet(path, &args.data, &ds, &frames, &preds)?;
        eprintln!("{}: each motion's median and worst frame", path.display());
    }
    let mm = super::eval::mm;
    if args.json {
        let mut v = super::eval::to_json(&ev.metrics, SkeletonKind::Body);
        v["uncertainty"] = unc;
        v["model"] = json!(model.config.name);
        v["flip_test"] = json!(model.flip_test());
        v["roll_test_degrees"] = json!(model.roll_test());
        let (ray, visibility) = splits_mm(&ev);
        v["ray"] = json!(ray);
        v["visibility"] = json!(visibility);
        v["by_motion"] = ev
            .by_motion
            .iter()
            .map(|m| {
                json!({
                    "motion": m.motion,
                    "sequences": m.sequences,
                    "frames": m.metrics.frames,
                    "mpjpe_mm": mm(m.metrics.mpjpe),
                    "pa_mpjpe_mm": mm(m.metrics.pa_mpjpe),
                })
            })
            .collect();
        println!("{}", serde_json::to_string(&v)?);
    } else {
        print!("{}", super::eval::table(&ev.metrics, SkeletonKind::Body));
        let f = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.3}"));
        println!(
            "uncertainty vs. error (Spearman): spread {}, reference HM {}",
            f(ev.spearman_spread),
            f(ev.spearman_reference)
        );
        let (ray, visibility) = splits_mm(&ev);
        println!("{}", ray.describe(&visibility));
        println!(
            "\n  {:<32}{:>6}{:>8}{:>9}{:>10}",
            "motion", "seqs", "frames", "MPJPE", "PA-MPJPE"
        );
        for m in &ev.by_motion {
            println!(
                "  {:<32}{:>6}{:>8}{:>9.1}{:>10.1}",
                m.motion,
                m.sequences,
                m.metrics.frames,
                mm(m.metrics.mpjpe),
                mm(m.metrics.pa_mpjpe)
            );
        }
    }
    Ok(())
}

/// Image files of a folder in frame order: names sorted with their digit runs read as numbers,
/// so that `2.png` comes before `10.png` (frames numbered without leading zeros, as many
/// exporters write them, would otherwise be refined over time out of order).
fn image_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png"))
        })
        .collect();
    alphanumeric_sort::sort_path_slice(&mut files);
    Ok(files)
}

/// A file as the network input (`egomocap_nets::data::network_frame`); errors name it.
pub fn network_input(path: &Path) -> Result<NetworkFrame, String> {
    let rgb = egomocap_nets::data::read_rgb(path).map_err(|e| e.to_string())?;
    network_frame(rgb).map_err(|e| format!("{}: {e}", path.display()))
}

/// A batch of frames: names (as written to the pose file), inputs, and the calibrated images
/// when every frame of the batch had one.
pub struct FrameBatch {
    pub names: Vec<String>,
    pub inputs: Vec<image::RgbImage>,
    pub calibrated: Option<Vec<image::RgbImage>>,
}

impl FrameBatch {
    fn of(names: Vec<String>, mut frames: Vec<NetworkFrame>) -> Self {
        let calibrated = frames.iter().all(|f| f.calibrated.is_some()).then(|| {
            frames
                .iter_mut()
                .filter_map(|f| f.calibrated.take())
                .collect()
        });
        FrameBatch {
            names,
            inputs: frames.into_iter().map(|f| f.input).collect(),
            calibrated,
        }
    }
}

/// What [`for_each_batch`] hands on after each batch.
pub(super) struct BatchRead {
    /// The readable frames (`None` when every one was skipped).
    pub(super) frames: Option<FrameBatch>,
    /// Input frames done once this batch is counted, readable or not.
    pub(super) frames_done: usize,
    /// The inputs it skipped as unreadable (`--skip-bad`), with why.
    pub(super) skipped: Vec<String>,
}

/// The frames of `input` — a synthetic dataset folder (its frames in order, named by their
/// path below it) or a folder of images (in name order) — as (path, name) pairs.
pub(super) fn input_frames(input: &Path) -> Result<Vec<(PathBuf, String)>> {
    if input.is_file() {
        // A video or one image: egomocap reads a folder of frames.
        return Err(bad_input!(
            "{}: a file, not a folder of frames; for a video, extract its frames first \
             (`mkdir frames && ffmpeg -i {} frames/%06d.png`) and give the folder",
            input.display(),
            input.display()
        ));
    }
    if !input.is_dir() {
        return Err(bad_input!("{}: not a folder", input.display()));
    }
    if input.join("meta.json").exists() {
        let ds = Dataset::open(input).map_err(|e| bad_input!("{e}"))?;
        return Ok((0..ds.len())
            .filter_map(|g| ds.frame(g))
            .map(|f| {
                let p = ds.image_path(f);
                let name = p.strip_prefix(input).unwrap_or(&p).display().to_string();
                (p, name)
            })
            .collect());
    }
    let files = image_files(input)?;
    if files.is_empty() {
        return Err(bad_input!(
            "{}: no .jpg/.png images and no meta.json",
            input.display()
        ));
    }
    Ok(files
        .into_iter()
        .map(|f| {
            let name = f
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .to_string();
            (f, name)
        })
        .collect())
}

/// Reads the frames `all` (of [`input_frames`]) after the first `start` in batches of `batch` and hands each
/// to `run`, which returns whether to go on. An unreadable image stops it with an error
/// naming the file, or, with `skip_bad`, is skipped and named in its batch's `skipped`.
/// Returns whether every frame was read (not stopped by `run`).
pub(super) fn for_each_batch(
    all: &[(PathBuf, String)],
    batch: usize,
    skip_bad: bool,
    start: usize,
    mut run: impl FnMut(BatchRead) -> Result<bool>,
) -> Result<bool> {
    let pb = bar(all.len() as u64, "frames");
    pb.set_position(start.min(all.len()) as u64);
    let mut done = start;
    for chunk in all.get(start..).unwrap_or_default().chunks(batch) {
        let read: Vec<_> = chunk.par_iter().map(|(p, _)| network_input(p)).collect();
        let (mut frames, mut names, mut skipped) = (Vec::new(), Vec::new(), Vec::new());
        for ((_, name), r) in chunk.iter().zip(read) {
            match r {
                Ok(f) => {
                    frames.push(f);
                    names.push(name.clone());
                }
                Err(e) if skip_bad => skipped.push(e),
                Err(e) => return Err(bad_input!("{e} (--skip-bad skips such files)")),
            }
        }
        done += chunk.len();
        let go_on = run(BatchRead {
            frames: (!frames.is_empty()).then(|| FrameBatch::of(names, frames)),
            frames_done: done,
            skipped,
        })?;
        pb.set_position(done as u64);
        // Asked to stop at the last frame is no stop: the run is complete.
        if !go_on && done < all.len() {
            pb.finish_and_clear();
            return Ok(false);
        }
    }
    pb.finish_and_clear();
    Ok(true)
}

/// Runs `predict` over the frames of `io.input` in batches of `batch` — `poses_of` turns a
/// batch into its poses — and writes `io.out` resumably (commands/partial.rs): the parts done
/// by an interrupted run of the same `key` are kept, and with `--stop-after` it stops after
/// that many input frames. Returns every frame's poses, or `None` when it stopped.
fn predict_resumably(
    io: &PredictIoArgs,
    batch: usize,
    key: String,
    mut poses_of: impl FnMut(FrameBatch) -> Result<Poses>,
) -> Result<Option<Poses>> {
    let frames = input_frames(&io.input)?;
    let names: Vec<String> = frames.iter().map(|(_, name)| name.clone()).collect();
    // The frames in their order belong to the key: a frame added to the folder, or another
    // order, would shift every frame after the part already done.
    let key = format!("{key}\nframes {}\nfps {:?}", names_digest(&names), io.fps);
    let fps = frames_fps(io)?;
    let mut partial = PartialPoses::open(&io.out, key)?;
    let finished = for_each_batch(&frames, batch, io.skip_bad, partial.frames_done(), |b| {
        let poses = b
            .frames
            .map(&mut poses_of)
            .transpose()?
            .map(|p| Poses { fps, ..p });
        partial.push(poses, b.frames_done, b.skipped)?;
        Ok(io.stop_after.is_none_or(|n| (b.frames_done as u64) < n))
    })?;
    if !finished {
        partial.stop()?;
        return Ok(None);
    }
    let (poses, skipped) = partial.finish(Some(&names))?;
    for s in &skipped {
        eprintln!("skipped {s}");
    }
    if !skipped.is_empty() {
        eprintln!(
            "{} of {} frames unreadable: kept as placeholders (the nearest read frame's poses, \
             uncertainty 1, hands out of view), flagged 0 in `frame_valid` (docs/pose-file.md)",
            skipped.len(),
            names.len()
        );
    }
    Ok(Some(poses))
}

/// The frame rate to record in the pose file: `--fps`, else a synthetic dataset's (its
/// meta.json only).
fn frames_fps(io: &PredictIoArgs) -> Result<Option<f32>> {
    if let Some(fps) = io.fps {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(bad_input!("--fps {fps} must be a positive frame rate"));
        }
        return Ok(Some(fps as f32));
    }
    if !io.input.join("meta.json").exists() {
        return Ok(None);
    }
    let meta = egomocap_synth::dataset::read_meta(&io.input).map_err(|e| bad_input!("{e}"))?;
    Ok(Some(meta.settings.fps as f32))
}

/// What `predict` must see again to resume a run: every setting that changes its poses, and
/// the working folder, which gives relative paths (weights, calibration) their meaning
/// ([`predict_resumably`] adds the frames).
fn run_key(command: &str, io: &PredictIoArgs, settings: &[&dyn std::fmt::Debug]) -> String {
    let input = io.input.canonicalize().unwrap_or_else(|_| io.input.clone());
    let mut key = format!(
        "{command} {}\ncalibration {:?}\nin {:?}",
        input.display(),
        io.calib,
        std::env::current_dir().ok()
    );
    for s in settings {
        key.push_str(&format!("\n{s:?}"));
    }
    key
}

/// The frame names in order as `count first … last fnv1a64`: FNV-1a over every name, written
/// out here because the standard library's hasher may change between Rust releases and the key
/// is compared with one saved by an earlier run.
fn names_digest(names: &[String]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for name in names {
        for b in name.bytes().chain([0]) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!(
        "{} {} … {} {h:016x}",
        names.len(),
        names.first().map_or("", String::as_str),
        names.last().map_or("", String::as_str)
    )
}

/// The weights files a run reads — each as its resolved path, length and modification time —
/// for its resume key: a run folder's checkpoint, or a file, that changed since an interrupted
/// `predict` makes the key differ, so that one pose file never mixes two networks' poses.
pub fn weights_stamp(paths: &[Option<&Path>]) -> String {
    let stamp = |p: &Path| {
        let (_, w) = egomocap_nets::checkpoint::run_files(p);
        let meta = std::fs::metadata(&w).ok();
        let modified = meta.as_ref().and_then(|m| m.modified().ok());
        format!("{} {:?} {modified:?}", w.display(), meta.map(|m| m.len()))
    };
    let stamps: Vec<String> = paths.iter().flatten().map(|p| stamp(p)).collect();
    stamps.join("\n")
}

pub fn predict(args: &PredictBodyArgs) -> Result<()> {
    let model = load_model(&args.model)?;
    let (camera, camera_name) =
        frames_camera_for(args.io.calib.as_deref(), &args.io.input, &model)?;
    note_other_lens(&model, &camera);
    let model = model
        .with_camera(&camera)
        .map_err(|e| bad_input!("{camera_name}: {e}"))?;
    let stamp = weights_stamp(&[args.model.weights.as_deref()]);
    let key = run_key("predict body", &args.io, &[&args.model, &stamp]);
    let poses = predict_resumably(&args.io, args.model.batch, key, |b| {
        Ok(to_poses(&model.predict_images(&b.inputs), b.names))
    })?;
    let Some(poses) = poses else { return Ok(()) };
    if args.io.json {
        println!("{}", serde_json::to_string(&poses.to_json())?);
    }
    eprintln!(
        "wrote {} ({} frames, model {}, camera {camera_name})",
        args.io.out.display(),
        poses.frames(),
        model.config.name
    );
    Ok(())
}

pub fn predict_whole_body(args: &PredictWholeBodyArgs) -> Result<()> {
    let model = load_model(&args.model)?;
    let (camera, camera_name) =
        frames_camera_for(args.io.calib.as_deref(), &args.io.input, &model)?;
    note_other_lens(&model, &camera);
    let model = model
        .with_camera(&camera)
        .map_err(|e| bad_input!("{camera_name}: {e}"))?;
    let stage = super::hands::hand_stage(&args.hands, &args.detector)?
        .with_camera(camera)
        .map_err(|e| bad_input!("{camera_name}: {e}"))?;
    let stamp = weights_stamp(&[
        args.model.weights.as_deref(),
        args.hands.hand_weights.as_deref(),
        args.detector.detector_weights.as_deref(),
    ]);
    let key = run_key(
        "predict whole-body",
        &args.io,
        &[&args.model, &args.hands, &args.detector, &stamp],
    );
    let poses = predict_resumably(&args.io, args.model.batch, key, |b| {
        whole_body_poses(&model, &stage, b)
    })?;
    let Some(poses) = poses else { return Ok(()) };
    if args.io.json {
        println!("{}", serde_json::to_string(&poses.to_json())?);
    }
    let seen = |a: &Option<Array1<f32>>| a.iter().flatten().filter(|&&p| p > 0.5).count();
    eprintln!(
        "wrote {} ({} frames; left hand in view in {}, right in {}; body model {}; camera {camera_name})",
        args.io.out.display(),
        poses.frames(),
        seen(&poses.left_hand_in_view),
        seen(&poses.right_hand_in_view),
        model.config.name
    );
    Ok(())
}

/// One batch through the body network and then the hand stage at its wrists: the whole-body
/// poses, named as the batch names its frames.
pub fn whole_body_poses(model: &BodyModel, stage: &HandStage, b: FrameBatch) -> Result<Poses> {
    let body = model.predict_images(&b.inputs);
    let wrists: Vec<[Joint; 2]> = body.iter().map(|p| WRISTS.map(|w| p.joints[w])).collect();
    let source = stage.crop_source(b.calibrated.as_deref());
    let hands = stage
        .run(&b.inputs, source, &wrists)
        .map_err(|e| bad_input!("{e}"))?;
    let mut poses = to_poses(&body, b.names);
    add_hands(&mut poses, &hands);
    Ok(poses)
}

/// The hands stage's results as the pose file's hand arrays.
pub fn add_hands(poses: &mut Poses, hands: &[[HandPrediction; 2]]) {
    let f = hands.len();
    let arrays = |h: usize| {
        (
            Array3::from_shape_fn((f, 21, 3), |(i, j, c)| hands[i][h].joints[j][c] as f32),
            Array2::from_shape_fn((f, 21), |(i, j)| hands[i][h].uncertainty[j]),
            Array1::from_shape_fn(f, |i| hands[i][h].in_view),
            Array3::from_shape_fn((f, 21, 2), |(i, j, c)| hands[i][h].keypoints[j][c] as f32),
        )
    };
    let (joints, unc, seen, uv) = arrays(0);
    poses.left_hand = Some(joints);
    poses.left_hand_uncertainty = Some(unc);
    poses.left_hand_in_view = Some(seen);
    poses.left_hand_uv = Some(uv);
    let (joints, unc, seen, uv) = arrays(1);
    poses.right_hand = Some(joints);
    poses.right_hand_uncertainty = Some(unc);
    poses.right_hand_in_view = Some(seen);
    poses.right_hand_uv = Some(uv);
}

/// Writes `path`: for each motion source, its median-error and its worst frame (two motions
/// per row), the network input enlarged 2× with the true (green) and predicted (red)
/// skeletons, labelled with the motion, the frame and its MPJPE.
fn write_sheet(
    path: &Path,
    data: &Path,
    ds: &Dataset,
    frames: &[usize],
    preds: &[Prediction],
) -> Result<()> {
    use egomocap_geometry::preprocess::Preprocess;
    use egomocap_geometry::{FisheyeCamera, Resampled};
    use egomocap_nets::data::{frame_joints, read_network_input};
    use egomocap_skeleton::joints::BODY_CHAINS;
    use image::Rgb;
    let (cam, _) = frames_camera(None, data)?;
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
            crate::plot::label(
                &mut tile,
                6,
                6,
                &format!("{motion}, {what}: {:.0} mm", e * 1e3),
            );
            crate::plot::label(&mut tile, 6, 480, &name);
            tiles.push(tile);
        }
    }
    let sheet = crate::draw::grid(&tiles, tiles.len().min(4) as u32, 4, Rgb([20, 20, 20]));
    let caption = format!(
        "{}: each motion's median-error and worst frame of {} evaluated; green true, red predicted",
        data.display(),
        frames.len()
    );
    crate::io::write_png(path, &crate::plot::with_caption(&sheet, &[&caption]))
}

/// The evaluation's error splits in millimetres, as `eval poses` reports them.
fn splits_mm(
    ev: &egomocap_nets::predict::BodyEvaluation,
) -> (
    egomocap_pipeline::score::RaySplit,
    egomocap_pipeline::score::VisibilitySplit,
) {
    (ev.ray.into(), ev.visibility.into())
}

#[cfg(test)]
mod tests {
    use super::image_files;

    #[test]
    fn frames_numbered_without_leading_zeros_come_in_frame_order() {
        let dir = tempfile::tempdir().unwrap();
        for name in [
            "10.png",
            "2.png",
            "1.png",
            "notes.txt",
            "frame_9.JPG",
            "frame_11.jpg",
            "0.jpeg",
        ] {
            std::fs::write(dir.path().join(name), b"").unwrap();
        }
        let names: Vec<String> = image_files(dir.path())
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "0.jpeg",
                "1.png",
                "2.png",
                "10.png",
                "frame_9.JPG",
                "frame_11.jpg"
            ]
        );
    }

    #[test]
    fn the_frames_digest_changes_with_a_frame_added_or_reordered() {
        let v = |n: &[&str]| n.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let d = |n: &[&str]| super::names_digest(&v(n));
        // FNV-1a 64 of the empty input is its offset basis.
        assert_eq!(d(&[]), "0  …  cbf29ce484222325");
        // FNV-1a 64 of the one byte 0 (the separator after an empty name), by hand:
        // (basis ^ 0) · prime mod 2^64.
        let one = 0xcbf2_9ce4_8422_2325u64.wrapping_mul(0x0000_0100_0000_01b3);
        assert_eq!(d(&[""]), format!("1  …  {one:016x}"));
        let base = d(&["1.png", "2.png", "10.png"]);
        assert!(base.starts_with("3 1.png … 10.png "), "{base}");
        assert_ne!(base, d(&["1.png", "10.png", "2.png"]));
        assert_ne!(base, d(&["1.png", "2.png", "3.png", "10.png"]));
        // The separator keeps ["ab", "c"] apart from ["a", "bc"].
        assert_ne!(d(&["ab", "c"]), d(&["a", "bc"]));
        assert_eq!(base, d(&["1.png", "2.png", "10.png"]));
    }
}
