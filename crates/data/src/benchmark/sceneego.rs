//! SceneEgo's test sequences (`MocapStudioDataset`, `MocapStudioHandDataset`; reference-method
//! §7): a list of studio frames per sequence, synchronised to the egocentric video by `syn.json`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::labels::{self, At};
use super::{io_error, Benchmark, BenchmarkError, Frame, Hands, SkipReason, Skipped};

/// The body label file of a sequence.
pub(super) const BODY_LABELS: &str = "local_pose_gt.pkl";
/// The whole-body label file of a sequence (69 studio joints).
pub(super) const HAND_LABELS: &str = "local_pose_gt_with_hand.pkl";

/// Joints of the studio skeleton (69, in the capture system's order) in the file's
/// `ego_pose_gt`.
const STUDIO_JOINTS: usize = 69;

/// Body-15 (mo2cap2 order) picked from the 69 studio joints by name, as the reference's
/// `dset_to_body_model(dset='studio')` maps them: Neck, RightArm, RightForeArm, RightHand,
/// LeftArm, LeftForeArm, LeftHand, RightUpLeg, RightLeg, RightFoot, RightToeBase, LeftUpLeg,
/// LeftLeg, LeftFoot, LeftToeBase. (The studio's `*Shoulder` joints are the collar bones.)
const STUDIO_BODY15: [usize; 15] = [6, 35, 36, 37, 10, 11, 12, 64, 65, 66, 67, 59, 60, 61, 62];
/// The left hand in MANO order: LeftHand (wrist) at 12, then Thumb1–3 and its end, Index,
/// Middle, Ring, Pinky (each 1–3 and end): the studio already lists them in MANO's order.
const STUDIO_LEFT_HAND: std::ops::Range<usize> = 12..33;
/// The right hand likewise, RightHand at 37.
const STUDIO_RIGHT_HAND: std::ops::Range<usize> = 37..58;

/// A sequence's `syn.json`: the egocentric frame `ego` shows the studio frame `ext`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SyncPoint {
    pub ego: i64,
    pub ext: i64,
}

impl SyncPoint {
    /// Reads `syn.json`; both fields must be integers.
    pub fn read(path: &Path) -> Result<SyncPoint, BenchmarkError> {
        let text = std::fs::read_to_string(path).map_err(|e| io_error(path, e))?;
        let json: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| BenchmarkError::Sync {
                path: path.to_path_buf(),
                problem: format!("not JSON: {e}"),
            })?;
        let get = |key: &str| -> Result<i64, BenchmarkError> {
            let v = json.get(key).ok_or_else(|| BenchmarkError::Sync {
                path: path.to_path_buf(),
                problem: format!("no field `{key}`"),
            })?;
            v.as_i64().ok_or_else(|| BenchmarkError::Sync {
                path: path.to_path_buf(),
                problem: format!("field `{key}` is {v}, not an integer frame number"),
            })
        };
        Ok(SyncPoint {
            ego: get("ego")?,
            ext: get("ext")?,
        })
    }
}

/// The egocentric frame that shows studio frame `ext_id`, or `None` before the sync point:
/// `ego_id = d + ego + ⌊d/1000⌋ + [d mod 1000 > 500]` with `d = ext_id − ext`.
///
/// The last two terms are the original's correction of a clock drift: the egocentric camera
/// gains one frame every 1000 studio frames, rounded to the nearest.
pub fn ego_id(ext_id: i64, sync: SyncPoint) -> Option<i64> {
    let d = ext_id.checked_sub(sync.ext)?;
    if d < 0 {
        return None;
    }
    // d ≥ 0, so `/` and `%` are Python's floor division and modulo here.
    let drift = d / 1000 + i64::from(d % 1000 > 500);
    d.checked_add(sync.ego)?.checked_add(drift)
}

/// Appends one sequence's frames and skipped labels to `out`.
pub(super) fn read(
    hands: bool,
    sequence: &str,
    labels_path: &Path,
    sync_path: &Path,
    images: &Path,
    out: &mut Benchmark,
) -> Result<(), BenchmarkError> {
    // The original opens syn.json before the labels; so does this, so a sequence missing both
    // names the same file.
    let sync = SyncPoint::read(sync_path)?;
    let tree = egomocap_pickle::load(labels_path)?;
    let file = At::file(labels_path);
    let entries = labels::seq(&tree, file)?;
    for (entry, item) in entries.iter().enumerate() {
        let at = file.entry(entry);
        let ext_id = labels::int(labels::field(item, "ext_id", at)?, at.field("ext_id"))?;
        let pose = labels::field(item, "ego_pose_gt", at)?;
        let skip = |reason| Skipped {
            sequence: sequence.to_owned(),
            entry,
            frame_id: ext_id,
            reason,
        };
        // The original's order of checks: a missing pose first, then the sync point, then
        // the image.
        if matches!(pose, egomocap_pickle::Value::None) {
            out.skipped.push(skip(SkipReason::NoPose));
            continue;
        }
        let Some(image_index) = ego_id(ext_id, sync) else {
            out.skipped
                .push(skip(SkipReason::BeforeSync { ext: sync.ext }));
            continue;
        };
        let image = images.join(format!("img_{image_index:06}.jpg"));
        if !image.exists() {
            out.skipped.push(skip(SkipReason::MissingImage { image }));
            continue;
        }
        let at_pose = at.field("ego_pose_gt");
        let (body, hands) = if hands {
            let all = labels::points(pose, STUDIO_JOINTS, at_pose)?;
            let hands = Hands {
                left: all[STUDIO_LEFT_HAND].to_vec(),
                right: all[STUDIO_RIGHT_HAND].to_vec(),
            };
            (labels::pick(&all, &STUDIO_BODY15), Some(hands))
        } else {
            (labels::points(pose, 15, at_pose)?, None)
        };
        out.frames.push(Frame {
            sequence: sequence.to_owned(),
            frame_id: ext_id,
            image_index,
            image,
            body,
            hands,
        });
    }
    Ok(())
}
