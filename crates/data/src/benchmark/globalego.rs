//! GlobalEgoMocap's test sequences (`GlobalEgoTestDataset`; reference-method §7): a list of
//! body-15 poses whose entry 0 is frame `start`, and a folder of images of which the
//! natural-sorted listing's `start..end` are the evaluated frames.

use std::path::Path;

use super::labels::{self, At};
use super::natsort::natural_cmp;
use super::{io_error, Benchmark, BenchmarkError, Frame, SkipReason, Skipped};

/// Appends one sequence's frames (and the frames past its last image) to `out`.
pub(super) fn read(
    sequence: &str,
    labels_path: &Path,
    images: &Path,
    start: i64,
    end: i64,
    out: &mut Benchmark,
) -> Result<(), BenchmarkError> {
    if start < 0 || end < start {
        return Err(BenchmarkError::Layout(format!(
            "globalego sequence {sequence}: frame range {start}..{end} is not a range of frames"
        )));
    }
    let tree = egomocap_pickle::load(labels_path)?;
    let file = At::file(labels_path);
    let poses = labels::seq(&tree, file)?;
    let wanted = (end - start) as usize;
    if poses.len() < wanted {
        // The original indexes entries 0..end−start and fails on a shorter list.
        return Err(file.error(format!(
            "{sequence} evaluates frames {start}..{end} ({wanted} poses from entry 0) but the list holds {}",
            poses.len()
        )));
    }

    // `os.listdir` lists every entry, image or not; the original natural-sorts them all and
    // slices, so anything else in the folder shifts the frames. Kept, and reported.
    let mut names = Vec::new();
    for e in std::fs::read_dir(images).map_err(|e| io_error(images, e))? {
        let e = e.map_err(|e| io_error(images, e))?;
        names.push(e.file_name().to_string_lossy().into_owned());
    }
    names.sort_by(|a, b| natural_cmp(a, b));
    let odd: Vec<&String> = names
        .iter()
        .filter(|n| {
            let l = n.to_ascii_lowercase();
            !(l.ends_with(".jpg") || l.ends_with(".png"))
        })
        .collect();
    if !odd.is_empty() {
        out.warnings.push(format!(
            "globalego {sequence}: {} holds {} entries that are not .jpg/.png images ({}); they count in the sorted listing, as in the original",
            images.display(),
            odd.len(),
            odd.iter().take(5).map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
        ));
    }

    for (entry, pose) in poses.iter().take(wanted).enumerate() {
        let frame = start + entry as i64;
        let Some(name) = names.get(frame as usize) else {
            out.skipped.push(Skipped {
                sequence: sequence.to_owned(),
                entry,
                frame_id: frame,
                reason: SkipReason::PastLastImage {
                    images: names.len(),
                },
            });
            continue;
        };
        let body = labels::points(pose, 15, file.entry(entry))?;
        out.frames.push(Frame {
            sequence: sequence.to_owned(),
            frame_id: frame,
            image_index: frame,
            image: images.join(name),
            body,
            hands: None,
        });
    }
    Ok(())
}
