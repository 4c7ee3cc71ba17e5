//! Frames in: the frames of an input folder in order, each read as the body network's input,
//! in batches, with their rate.
//!
//! An input folder is a synthetic dataset (its `meta.json` names its frames) or a folder of
//! images, read in name order with digit runs as numbers (`2.png` before `10.png`). Each frame
//! is read as a 256² network input; a frame of the calibration's size (1280×1024) is also kept
//! as it is, for the hand crops.

use std::path::{Path, PathBuf};

use egomocap_nets::data::{network_frame, NetworkFrame};
use egomocap_synth::reader::Dataset;
use rayon::prelude::*;

use crate::error::{bad_input, PipelineError};

/// One frame of an input folder: its image file and its name in the pose file (the path below
/// the folder).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputFrame {
    pub path: PathBuf,
    pub name: String,
}

/// The frames of `input` — a synthetic dataset folder (its frames in order, named by their
/// path below it) or a folder of images (in name order, [`image_files`]).
pub fn input_frames(input: &Path) -> Result<Vec<InputFrame>, PipelineError> {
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
                let path = ds.image_path(f);
                let name = path
                    .strip_prefix(input)
                    .unwrap_or(&path)
                    .display()
                    .to_string();
                InputFrame { path, name }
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
        .map(|path| {
            let name = path
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .to_string();
            InputFrame { path, name }
        })
        .collect())
}

/// Image files of a folder in frame order: names sorted with their digit runs read as numbers,
/// so that `2.png` comes before `10.png` (frames numbered without leading zeros, as many
/// exporters write them, would otherwise be refined over time out of order).
pub fn image_files(dir: &Path) -> Result<Vec<PathBuf>, PipelineError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| PipelineError::reading(dir, e))?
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

/// A batch of frames: names (as written to the pose file), 256² network inputs, and the
/// calibrated-size images when every frame of the batch had one.
pub struct FrameBatch {
    pub names: Vec<String>,
    pub inputs: Vec<image::RgbImage>,
    pub calibrated: Option<Vec<image::RgbImage>>,
}

impl FrameBatch {
    /// Frames read by [`network_input`] (or `egomocap_nets::data::network_frame`), named.
    pub fn of(names: Vec<String>, mut frames: Vec<NetworkFrame>) -> Self {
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
pub struct BatchRead {
    /// The readable frames (`None` when every one was skipped).
    pub frames: Option<FrameBatch>,
    /// Input frames done once this batch is counted, readable or not.
    pub frames_done: usize,
    /// The inputs it skipped as unreadable (with `skip_bad`), each with why.
    pub skipped: Vec<String>,
}

/// Reads the frames `all` (of [`input_frames`]) after the first `start`, in batches of
/// `batch` (decoded in parallel), and hands each to `run`, which returns whether to go on. An
/// unreadable image stops it with [`PipelineError::Unreadable`] naming the file, or, with
/// `skip_bad`, is skipped and named in its batch's `skipped`. Returns whether every frame was read (not stopped by
/// `run`; asked to stop at the last frame is no stop).
pub fn for_each_batch<E: From<PipelineError>>(
    all: &[InputFrame],
    batch: usize,
    skip_bad: bool,
    start: usize,
    mut run: impl FnMut(BatchRead) -> Result<bool, E>,
) -> Result<bool, E> {
    let mut done = start;
    for chunk in all.get(start..).unwrap_or_default().chunks(batch.max(1)) {
        let read: Vec<_> = chunk.par_iter().map(|f| network_input(&f.path)).collect();
        let (mut frames, mut names, mut skipped) = (Vec::new(), Vec::new(), Vec::new());
        for (f, r) in chunk.iter().zip(read) {
            match r {
                Ok(frame) => {
                    frames.push(frame);
                    names.push(f.name.clone());
                }
                Err(e) if skip_bad => skipped.push(e),
                Err(e) => return Err(PipelineError::Unreadable(e).into()),
            }
        }
        done += chunk.len();
        let go_on = run(BatchRead {
            frames: (!frames.is_empty()).then(|| FrameBatch::of(names, frames)),
            frames_done: done,
            skipped,
        })?;
        if !go_on && done < all.len() {
            return Ok(false);
        }
    }
    Ok(true)
}

/// The frame rate of the frames of `input`, frames/s: `given`, else a synthetic dataset's
/// (its meta.json), else unknown (`None`).
pub fn frames_fps(input: &Path, given: Option<f64>) -> Result<Option<f32>, PipelineError> {
    if let Some(fps) = given {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(bad_input!(
                "frame rate {fps}: must be a positive number of frames/s"
            ));
        }
        return Ok(Some(fps as f32));
    }
    if !input.join("meta.json").exists() {
        return Ok(None);
    }
    let meta = egomocap_synth::dataset::read_meta(input).map_err(|e| bad_input!("{e}"))?;
    Ok(Some(meta.settings.fps as f32))
}

/// Whether `part` is `all` with some names left out (as skipping unreadable frames leaves
/// them out), order kept.
pub fn in_order(part: &[String], all: &[String]) -> bool {
    let mut rest = all.iter();
    part.iter().all(|p| rest.any(|a| a == p))
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn skipped_frames_keep_the_order() {
        let all: Vec<String> = ["a", "b", "c", "d"].map(String::from).to_vec();
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        assert!(in_order(&s(&["a", "c", "d"]), &all));
        assert!(in_order(&all, &all));
        assert!(!in_order(&s(&["c", "a"]), &all));
        assert!(!in_order(&s(&["a", "e"]), &all));
    }

    #[test]
    fn a_video_file_or_a_missing_folder_is_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let video = dir.path().join("walk.mp4");
        std::fs::write(&video, b"not really a video").unwrap();
        let e = input_frames(&video).unwrap_err();
        assert!(
            e.is_bad_input() && e.to_string().contains("frames/%06d.png"),
            "{e}"
        );
        let e = input_frames(&dir.path().join("none")).unwrap_err();
        assert!(e.to_string().contains("none: not a folder"), "{e}");
        let e = input_frames(dir.path()).unwrap_err();
        assert!(e.to_string().contains("no .jpg/.png images"), "{e}");
    }

    #[test]
    fn unreadable_frames_stop_the_batches_unless_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let frames: Vec<InputFrame> = ["a.png", "b.png", "c.png"]
            .iter()
            .map(|n| {
                let path = dir.path().join(n);
                std::fs::write(&path, b"not a png").unwrap();
                InputFrame {
                    path,
                    name: n.to_string(),
                }
            })
            .collect();
        let e = for_each_batch::<PipelineError>(&frames, 2, false, 0, |_| Ok(true)).unwrap_err();
        assert!(
            matches!(&e, PipelineError::Unreadable(m) if m.contains("a.png")),
            "{e}"
        );
        assert!(e.is_bad_input());
        let mut seen = Vec::new();
        let all = for_each_batch::<PipelineError>(&frames, 2, true, 1, |b| {
            assert!(b.frames.is_none());
            seen.push((b.frames_done, b.skipped.len()));
            Ok(true)
        })
        .unwrap();
        // Started after the first frame: b and c in one batch of two.
        assert!(all);
        assert_eq!(seen, [(3, 2)]);
        // Asked to stop before the end: not every frame was read.
        let all = for_each_batch::<PipelineError>(&frames, 1, true, 0, |_| Ok(false)).unwrap();
        assert!(!all);
    }
}
