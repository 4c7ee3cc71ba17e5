//! What `predict` has done of a long input, kept beside the pose file it is writing
//! (`OUT.partial/`), so that the same command run again after an interruption (Ctrl-C, a
//! session's end, `--stop-after`) goes on after the last saved batch instead of starting over.
//!
//! `OUT.partial/progress.json` holds the command's settings (its key), how many input frames
//! are done and the frames skipped as unreadable; `part-NNNNN.npz` hold the poses, each a pose
//! file of consecutive frames. Both are written atomically, the parts before the progress
//! that counts them, so an interruption at any point loses at most the frames since the last
//! save. The finished pose file is the parts joined: the same bytes as an uninterrupted run.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use egomocap_nets::posefile::Poses;
use serde::{Deserialize, Serialize};

use crate::bad_input;

/// Frames gathered before the part is saved: a few seconds of `predict whole-body`.
const SAVE_EVERY_FRAMES: usize = 256;

#[derive(Debug, Serialize, Deserialize, PartialEq)]
struct Progress {
    /// The command and every setting that changes its poses.
    key: String,
    /// Input frames done (written or skipped as unreadable).
    frames_done: usize,
    /// Parts saved: `part-00000.npz` … .
    parts: usize,
    /// Unreadable inputs skipped (`--skip-bad`), with why.
    skipped: Vec<String>,
}

/// The poses of a `predict` run so far.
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
                .with_context(|| format!("reading {}", progress.display()))?;
            let saved: Progress = serde_json::from_str(&text)
                .map_err(|e| bad_input!("{}: {e}", progress.display()))?;
            if saved.key != key {
                return Err(bad_input!(
                    "{} holds the part of a run with other inputs or settings; run the same \
                     command to finish it, or remove the folder to start over",
                    dir.display()
                ));
            }
            eprintln!(
                "resuming after {} input frames ({} saved parts in {})",
                saved.frames_done,
                saved.parts,
                dir.display()
            );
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

    /// Input frames already done by an earlier run: the next run starts after them.
    pub fn frames_done(&self) -> usize {
        self.saved.frames_done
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
        std::fs::create_dir_all(&self.dir)
            .with_context(|| format!("creating {}", self.dir.display()))?;
        let mut next = Progress {
            key: self.saved.key.clone(),
            frames_done: self.pending_done,
            parts: self.saved.parts,
            skipped: self.saved.skipped.clone(),
        };
        if !self.pending.is_empty() {
            let part = Poses::concat(&self.pending).map_err(anyhow::Error::msg)?;
            part.write(&self.part_path(next.parts))?;
            next.parts += 1;
        }
        next.skipped.append(&mut self.pending_skipped);
        let path = self.dir.join("progress.json");
        crate::io::write_atomic(&path, |tmp| {
            std::fs::write(tmp, serde_json::to_string_pretty(&next)?)?;
            Ok(())
        })?;
        self.saved = next;
        self.pending.clear();
        Ok(())
    }

    fn part_path(&self, i: usize) -> PathBuf {
        self.dir.join(format!("part-{i:05}.npz"))
    }

    /// Stops on request (`--stop-after`): what is pending is saved for the next run.
    pub fn stop(mut self) -> Result<()> {
        self.save()?;
        eprintln!(
            "stopped after {} input frames, saved in {}; the same command without --stop-after finishes {}",
            self.saved.frames_done,
            self.dir.display(),
            self.out.display()
        );
        Ok(())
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
            .map(|i| Poses::read(&self.part_path(i)).map_err(anyhow::Error::from))
            .collect::<Result<Vec<_>>>()?;
        parts.append(&mut self.pending);
        let mut skipped = self.saved.skipped;
        skipped.append(&mut self.pending_skipped);
        if parts.is_empty() {
            return Err(bad_input!("no readable frame; nothing written"));
        }
        let mut poses = Poses::concat(&parts).map_err(anyhow::Error::msg)?;
        if let Some(all) = all.filter(|_| !skipped.is_empty()) {
            poses = poses
                .with_unreadable(all)
                .map_err(|e| anyhow::anyhow!("{}: {e}", self.out.display()))?;
        }
        poses.write(&self.out)?;
        if self.dir.exists() {
            std::fs::remove_dir_all(&self.dir)
                .with_context(|| format!("removing {}", self.dir.display()))?;
        }
        Ok((poses, skipped))
    }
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
}
