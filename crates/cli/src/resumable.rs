//! The pipeline's resumable runs as the commands run them (shared by the commands; this
//! module imports none of them): a progress bar, and the messages of a resumption, a stop and
//! skipped frames.

use std::path::Path;

use anyhow::Result;
use egomocap_nets::posefile::Poses;
use egomocap_pipeline::resume::RunEnd;
use egomocap_pipeline::{FolderRun, Pipeline, PipelineError};
use ndarray::Array1;

use crate::args::PredictIoArgs;
use crate::bad_input;
use crate::progress::{bar, on_run_event, say_run_stopped};

/// What `predict` must see again to resume a run: every setting that changes its poses, and
/// the working folder, which gives relative paths (weights, calibration) their meaning (the
/// pipeline adds the frames).
pub fn run_key(command: &str, io: &PredictIoArgs, settings: &[&dyn std::fmt::Debug]) -> String {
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

/// Runs `pipeline` over the frames of `io.input` in batches of `batch` and writes `io.out`
/// resumably (`Pipeline::predict_resumably`): the parts done by an interrupted run of the same
/// `key` are kept, and with `--stop-after` it stops after that many input frames. Returns
/// every frame's poses, or `None` when it stopped.
pub fn predict(
    pipeline: &Pipeline,
    io: &PredictIoArgs,
    batch: usize,
    key: String,
) -> Result<Option<Poses>> {
    if let Some(fps) = io.fps.filter(|f| !(f.is_finite() && *f > 0.0)) {
        return Err(bad_input!("--fps {fps} must be a positive frame rate"));
    }
    let run = FolderRun {
        input: io.input.clone(),
        out: io.out.clone(),
        batch,
        skip_bad: io.skip_bad,
        stop_after: io.stop_after,
        fps: io.fps,
        key,
    };
    let pb = bar(0, "frames");
    let end = pipeline.predict_resumably(&run, &mut on_run_event(&pb));
    pb.finish_and_clear();
    let done = match end {
        Ok(RunEnd::Finished(done)) => done,
        Ok(RunEnd::Stopped { frames_done, dir }) => {
            say_run_stopped(frames_done, &dir, &io.out);
            return Ok(None);
        }
        Err(PipelineError::Unreadable(e)) => {
            return Err(bad_input!("{e} (--skip-bad skips such files)"))
        }
        Err(e) => return Err(e.into()),
    };
    for s in &done.skipped {
        eprintln!("skipped {s}");
    }
    if !done.skipped.is_empty() {
        eprintln!(
            "{} of {} frames unreadable: kept as placeholders (the nearest read frame's poses, \
             uncertainty 1, hands out of view), flagged 0 in `frame_valid` (docs/pose-file.md)",
            done.skipped.len(),
            done.frames
        );
    }
    Ok(Some(done.poses))
}

/// Says what `predict whole-body` wrote: the frames, how often each hand was in view, the
/// body network and the camera.
pub fn say_wrote_whole_body(out: &Path, poses: &Poses, pipeline: &Pipeline, camera_name: &str) {
    let seen = |a: &Option<Array1<f32>>| a.iter().flatten().filter(|&&p| p > 0.5).count();
    eprintln!(
        "wrote {} ({} frames; left hand in view in {}, right in {}; body model {}; camera {camera_name})",
        out.display(),
        poses.frames(),
        seen(&poses.left_hand_in_view),
        seen(&poses.right_hand_in_view),
        pipeline.body().config.name
    );
}
