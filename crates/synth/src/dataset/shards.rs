//! Whole datasets: the finished sequences of a folder, their labels summarised, and shards
//! rendered apart merged into one folder.

use std::path::{Path, PathBuf};

use egomocap_skeleton::joints::BODY_NAMES;
use serde_json::json;

use super::{
    io_err, read_meta, sequence_done, sequence_name, DatasetError, Meta, SequenceLabels,
    BUILTIN_CALIBRATION,
};

/// The finished sequences of a dataset (those with their labels written); none is an error.
pub fn finished_sequences(dir: &Path) -> Result<Vec<PathBuf>, DatasetError> {
    let meta = read_meta(dir)?;
    let seqs: Vec<PathBuf> = (0..meta.settings.sequences)
        .map(|i| dir.join(sequence_name(i)))
        .filter(|p| p.join("labels.npz").exists())
        .collect();
    if seqs.is_empty() {
        return Err(DatasetError::Invalid {
            path: dir.to_path_buf(),
            message: "no finished sequences".into(),
        });
    }
    Ok(seqs)
}

/// A dataset's labels summarised as JSON: sequences, frames, camera, how often each body joint
/// and each hand is visible, each body joint's distance from the camera (metres).
pub fn label_stats(dir: &Path) -> Result<serde_json::Value, DatasetError> {
    let camera = read_meta(dir)?
        .settings
        .camera
        .map(|c| c.name().to_string());
    let seqs = finished_sequences(dir)?;
    let mut frames = 0usize;
    let mut vis_body = [0.0f64; 15];
    let (mut vis_left, mut vis_right) = (0.0f64, 0.0f64);
    let mut dist = [(f64::MAX, 0.0f64, f64::MIN); 15];
    for s in &seqs {
        let l = SequenceLabels::read(&s.join("labels.npz"))?;
        for f in 0..l.frames() {
            frames += 1;
            for j in 0..15 {
                vis_body[j] += f64::from(l.body_visible[[f, j]]);
                let d = (0..3)
                    .map(|k| f64::from(l.body[[f, j, k]]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                dist[j] = (dist[j].0.min(d), dist[j].1 + d, dist[j].2.max(d));
            }
            vis_left += (0..21)
                .map(|j| f64::from(l.left_hand_visible[[f, j]]))
                .sum::<f64>()
                / 21.0;
            vis_right += (0..21)
                .map(|j| f64::from(l.right_hand_visible[[f, j]]))
                .sum::<f64>()
                / 21.0;
        }
    }
    let n = frames as f64;
    let per_joint: Vec<_> = (0..15)
        .map(|j| json!({"joint": BODY_NAMES[j], "visible": vis_body[j] / n, "distance_m": {"min": dist[j].0, "mean": dist[j].1 / n, "max": dist[j].2}}))
        .collect();
    let camera = camera.unwrap_or_else(|| BUILTIN_CALIBRATION.into());
    Ok(
        json!({"sequences": seqs.len(), "frames": frames, "camera": camera, "left_hand_visible": vis_left / n, "right_hand_visible": vis_right / n, "body": per_joint}),
    )
}

/// Shards of one dataset rendered apart (`synth --only`) merged: copies every shard's
/// sequences into `out`, after checking that all shards have one `meta.json` (the same
/// settings) and that no sequence is in two of them; sequences no shard has are an error
/// after the copy. Returns the sequences copied (those already in `out` are kept).
pub fn merge_shards(shards: &[PathBuf], out: &Path) -> Result<usize, DatasetError> {
    let Some(first_shard) = shards.first() else {
        return Err(DatasetError::Shards("no shard to merge".into()));
    };
    let meta = |d: &Path| -> Result<Vec<u8>, DatasetError> {
        std::fs::read(d.join("meta.json")).map_err(|e| DatasetError::Invalid {
            path: d.to_path_buf(),
            message: format!("not a dataset (meta.json: {e})"),
        })
    };
    let first = meta(first_shard)?;
    for s in &shards[1..] {
        if meta(s)? != first {
            return Err(DatasetError::Shards(format!(
                "{} and {} were rendered with different settings (their meta.json differ)",
                first_shard.display(),
                s.display()
            )));
        }
    }
    let settings: Meta = serde_json::from_slice(&first).map_err(|e| DatasetError::Invalid {
        path: first_shard.to_path_buf(),
        message: format!("meta.json: {e}"),
    })?;
    let total = settings.settings.sequences;
    if out.join("meta.json").exists() && meta(out)? != first {
        return Err(DatasetError::Invalid {
            path: out.to_path_buf(),
            message: "already a dataset with other settings".into(),
        });
    }
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let meta_path = out.join("meta.json");
    egomocap_data::atomic::write_atomic(&meta_path, |t| std::fs::write(t, &first))
        .map_err(io_err(&meta_path))?;
    let mut from = vec![None::<&Path>; total];
    for s in shards {
        for (i, slot) in from.iter_mut().enumerate() {
            if sequence_done(s, i) {
                if let Some(other) = slot {
                    return Err(DatasetError::Shards(format!(
                        "sequence {i} is in both {} and {}",
                        other.display(),
                        s.display()
                    )));
                }
                *slot = Some(s);
            }
        }
    }
    let mut copied = 0;
    for (i, src) in from.iter().enumerate() {
        let Some(src) = src else { continue };
        if sequence_done(out, i) {
            continue;
        }
        let name = sequence_name(i);
        let tmp = out.join(format!(".{name}.merge"));
        let _ = std::fs::remove_dir_all(&tmp);
        copy_tree(&src.join(&name), &tmp).map_err(io_err(&tmp))?;
        std::fs::rename(&tmp, out.join(&name)).map_err(io_err(&tmp))?;
        copied += 1;
    }
    let missing: Vec<usize> = (0..total).filter(|&i| !sequence_done(out, i)).collect();
    if !missing.is_empty() {
        return Err(DatasetError::Shards(format!(
            "{} of {total} sequences are in no shard (first: {}); merged {copied} sequences from {} shards into {out:?}",
            missing.len(),
            missing[0],
            shards.len()
        )));
    }
    Ok(copied)
}

fn copy_tree(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    let mut entries: Vec<_> = std::fs::read_dir(from)?.collect::<std::io::Result<_>>()?;
    entries.sort_by_key(|e| e.path());
    for e in entries {
        let p = e.path();
        let target = to.join(e.file_name());
        if p.is_dir() {
            copy_tree(&p, &target)?;
        } else {
            std::fs::copy(&p, &target)?;
        }
    }
    Ok(())
}
