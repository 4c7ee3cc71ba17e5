//! What a prediction or refinement has done of a long input, kept beside the pose file it is
//! writing (`OUT.partial/`), so that the same run started again after an interruption (Ctrl-C,
//! a session's end, a requested stop) goes on after the last saved batch instead of starting
//! over.
//!
//! `OUT.partial/progress.json` holds the run's settings (its key), how many input frames
//! are done and the frames skipped as unreadable; `part-NNNNN.npz` hold the poses, each a pose
//! file of consecutive frames. Both are written atomically, the parts before the progress
//! that counts them, so an interruption at any point loses at most the frames since the last
//! save. The finished pose file is the parts joined: the same bytes as an uninterrupted run.

use std::path::{Path, PathBuf};

use egomocap_nets::posefile::Poses;
use serde::{Deserialize, Serialize};

use crate::error::{bad_input, PipelineError};

type Result<T> = std::result::Result<T, PipelineError>;

/// Frames gathered before the part is saved: a few seconds of the whole-body pipeline.
const SAVE_EVERY_FRAMES: usize = 256;

#[derive(Debug, Serialize, Deserialize, PartialEq)]
struct Progress {
    /// The run and every setting that changes its poses.
    key: String,
    /// Input frames done (written or skipped as unreadable).
    frames_done: usize,
    /// Parts saved: `part-00000.npz` … .
    parts: usize,
    /// Unreadable inputs skipped, with why.
    skipped: Vec<String>,
}

/// The poses of a resumable run so far.
pub struct PartialPoses {
    /// The pose file being written.
    out: PathBuf,
    dir: PathBuf,
    saved: Progress,
    pending: Vec<Poses>,
    pending_done: usize,
    pending_skipped: Vec<String>,
}

/// The folder where the part of `out` done so far is kept.
pub fn partial_dir(out: &Path) -> PathBuf {
    let mut name = out.as_os_str().to_owned();
    name.push(".partial");
    PathBuf::from(name)
}

impl PartialPoses {
    /// Starts a run writing `out`, or resumes the one whose parts are beside it. Parts left
    /// by a run with another `key` are refused (other settings would mix two runs' poses).
    pub fn open(out: &Path, key: String) -> Result<Self> {
        let dir = partial_dir(out);
        let progress = dir.join("progress.json");
        let saved = if progress.exists() {
            let text = std::fs::read_to_string(&progress)
                .map_err(|e| PipelineError::reading(&progress, e))?;
            let saved: Progress = serde_json::from_str(&text)
                .map_err(|e| bad_input!("{}: {e}", progress.display()))?;
            if saved.key != key {
                return Err(bad_input!(
                    "{} holds the part of a run with other inputs or settings; run the same \
                     command to finish it, or remove the folder to start over",
                    dir.display()
                ));
            }
            saved
        } else {
            Progress {
                key,
                frames_done: 0,
                parts: 0,
                skipped: Vec::new(),
            }
        };
        Ok(PartialPoses {
            out: out.to_path_buf(),
            dir,
            saved,
            pending: Vec::new(),
            pending_done: 0,
            pending_skipped: Vec::new(),
        })
    }

    /// Input frames already done (by an earlier run, when just opened): the run goes on after
    /// them.
    pub fn frames_done(&self) -> usize {
        self.saved.frames_done
    }

    /// The parts saved so far.
    pub fn saved_parts(&self) -> usize {
        self.saved.parts
    }

    /// The folder the parts are kept in ([`partial_dir`] of the pose file).
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Adds the poses of one batch (`None` when every frame of it was skipped), the input
    /// frames done once it is counted, and the frames it skipped; saves a part now and then.
    pub fn push(
        &mut self,
        poses: Option<Poses>,
        frames_done: usize,
        skipped: Vec<String>,
    ) -> Result<()> {
        self.pending.extend(poses);
        self.pending_done = frames_done;
        self.pending_skipped.extend(skipped);
        let pending: usize = self.pending.iter().map(Poses::frames).sum();
        if pending >= SAVE_EVERY_FRAMES {
            self.save()?;
        }
        Ok(())
    }

    /// Saves what is pending as the next part, then the progress that counts it.
    fn save(&mut self) -> Result<()> {
        if self.pending_done <= self.saved.frames_done {
            return Ok(());
        }
        std::fs::create_dir_all(&self.dir).map_err(|source| PipelineError::Io {
            what: "creating",
            path: self.dir.clone(),
            source,
        })?;
        let mut next = Progress {
            key: self.saved.key.clone(),
            frames_done: self.pending_done,
            parts: self.saved.parts,
            skipped: self.saved.skipped.clone(),
        };
        if !self.pending.is_empty() {
            let part = Poses::concat(&self.pending).map_err(PipelineError::Failed)?;
            part.write(&self.part_path(next.parts))
                .map_err(PipelineError::Write)?;
            next.parts += 1;
        }
        next.skipped.append(&mut self.pending_skipped);
        let path = self.dir.join("progress.json");
        let text = serde_json::to_string_pretty(&next).expect("progress serialises");
        egomocap_data::atomic::write_atomic(&path, |tmp| std::fs::write(tmp, &text)).map_err(
            |source| PipelineError::Io {
                what: "writing",
                path: path.clone(),
                source,
            },
        )?;
        self.saved = next;
        self.pending.clear();
        Ok(())
    }

    fn part_path(&self, i: usize) -> PathBuf {
        self.dir.join(format!("part-{i:05}.npz"))
    }

    /// Stops on request: what is pending is saved for the next run. Returns the input frames
    /// done and saved.
    pub fn stop(mut self) -> Result<usize> {
        self.save()?;
        Ok(self.saved.frames_done)
    }

    /// Writes the pose file: every frame's poses in input order, the saved parts and what is
    /// pending joined; then removes the parts. Returns the poses and the frames skipped; an
    /// error when no frame could be read.
    ///
    /// With `all`, the names of every input frame in order, a frame skipped as unreadable is
    /// kept in the file as a placeholder flagged in `frame_valid` ([`Poses::with_unreadable`]),
    /// so the timeline keeps every frame.
    pub fn finish(mut self, all: Option<&[String]>) -> Result<(Poses, Vec<String>)> {
        let mut parts = (0..self.saved.parts)
            .map(|i| {
                Poses::read(&self.part_path(i)).map_err(|e| PipelineError::Failed(e.to_string()))
            })
            .collect::<Result<Vec<_>>>()?;
        parts.append(&mut self.pending);
        let mut skipped = self.saved.skipped;
        skipped.append(&mut self.pending_skipped);
        if parts.is_empty() {
            return Err(bad_input!("no readable frame; nothing written"));
        }
        let mut poses = Poses::concat(&parts).map_err(PipelineError::Failed)?;
        if let Some(all) = all.filter(|_| !skipped.is_empty()) {
            poses = poses
                .with_unreadable(all)
                .map_err(|e| PipelineError::Failed(format!("{}: {e}", self.out.display())))?;
        }
        poses.write(&self.out).map_err(PipelineError::Write)?;
        if self.dir.exists() {
            std::fs::remove_dir_all(&self.dir).map_err(|source| PipelineError::Io {
                what: "removing",
                path: self.dir.clone(),
                source,
            })?;
        }
        Ok((poses, skipped))
    }
}

/// What a resumable run tells its caller as it goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEvent<'a> {
    /// The run goes on after the `frames_done` input frames an earlier run saved in `parts`
    /// parts in `dir`.
    Resumed {
        frames_done: usize,
        parts: usize,
        dir: &'a Path,
    },
    /// `done` of the `total` input frames are done.
    Progress { done: usize, total: usize },
}

/// How a resumable run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunEnd<T> {
    /// Every input frame is done: the pose file is written.
    Finished(T),
    /// Stopped on request after `frames_done` input frames, saved in `dir` for the next run.
    Stopped { frames_done: usize, dir: PathBuf },
}

/// The frame names in order as `count first … last fnv1a64`, for a resume key: FNV-1a over
/// every name, written out here because the standard library's hasher may change between
/// Rust releases and the key is compared with one saved by an earlier run.
pub fn names_digest(names: &[String]) -> String {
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
/// run makes the key differ, so that one pose file never mixes two networks' poses.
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

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array2, Array3};

    fn frames(from: usize, n: usize) -> Poses {
        Poses::body_only(
            Array3::from_shape_fn((n, 15, 3), |(i, j, c)| ((from + i) * 45 + j * 3 + c) as f32),
            Array2::zeros((n, 15)),
            (from..from + n).map(|i| format!("{i:06}.png")).collect(),
        )
    }

    #[test]
    fn an_interrupted_run_resumes_after_its_last_save_and_joins_the_same_poses() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("poses.npz");
        let mut run = PartialPoses::open(&out, "key".into()).unwrap();
        assert_eq!(run.frames_done(), 0);
        // 200 frames pending: below the save size, nothing on disk yet.
        run.push(Some(frames(0, 200)), 201, vec!["bad.png: broken".into()])
            .unwrap();
        assert!(!partial_dir(&out).exists());
        // Past it: one part and the progress that counts it.
        run.push(Some(frames(201, 100)), 301, vec![]).unwrap();
        assert!(partial_dir(&out).join("part-00000.npz").exists());
        // These frames are lost with the run (not saved) ...
        run.push(Some(frames(301, 10)), 311, vec![]).unwrap();
        drop(run);
        // ... and done again by the next, which starts after the saved ones.
        let mut again = PartialPoses::open(&out, "key".into()).unwrap();
        assert_eq!(again.frames_done(), 301);
        again.push(Some(frames(301, 19)), 320, vec![]).unwrap();
        again.push(None, 330, vec!["x.png: empty".into()]).unwrap();
        again.save().unwrap();
        // Other settings are refused, naming the folder.
        let e = PartialPoses::open(&out, "other".into()).err().unwrap();
        assert!(e.to_string().contains("poses.npz.partial"), "{e}");
        let (poses, skipped) = PartialPoses::open(&out, "key".into())
            .unwrap()
            .finish(None)
            .unwrap();
        let whole = Poses::concat(&[frames(0, 200), frames(201, 119)]).unwrap();
        assert_eq!(poses, whole);
        assert_eq!(Poses::read(&out).unwrap(), whole);
        assert_eq!(skipped, ["bad.png: broken", "x.png: empty"]);
        assert!(!partial_dir(&out).exists());
        // Nothing readable at all is an error.
        let empty = PartialPoses::open(&out, "key".into()).unwrap();
        assert!(empty.finish(None).is_err());
    }

    #[test]
    fn the_frames_digest_changes_with_a_frame_added_or_reordered() {
        let v = |n: &[&str]| n.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let d = |n: &[&str]| names_digest(&v(n));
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
