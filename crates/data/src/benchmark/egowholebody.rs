//! EgoWholeBody's synthetic test set (`RenderpeopleMixamoHandTestDataset`; reference-method §7):
//! one pickle `{'metainfo', 'data_list': [ {img_path, seg_path, depth_path,
//! mo2cap2_local_joints (15, 3)?, renderpeople_local_joints (73, 3)?, ...} ]}` whose image
//! paths, `<identity>/<motion>/img/<id>.jpg`, are relative to the folder the pickle is in.

use std::path::{Path, PathBuf};

use egomocap_pickle::Value;

use super::labels::{self, At};
use super::{Benchmark, BenchmarkError, Frame, Hands, SkipReason, Skipped};

/// Joints of the renderpeople skeleton (`keypoints_mapping/renderpeople.py` order).
const RENDERPEOPLE_JOINTS: usize = 73;

/// Body-15 (mo2cap2 order) from the 73 renderpeople joints by name: neck, upperarm_r,
/// lowerarm_r, hand_r, upperarm_l, lowerarm_l, hand_l, upperleg_r, lowerleg_r, foot_r, ball_r,
/// upperleg_l, lowerleg_l, foot_l, ball_l (§3.6: mo2cap2's ankle is renderpeople's `foot_*`,
/// its foot the `ball_*`). Used when an entry has no `mo2cap2_local_joints`.
const RENDERPEOPLE_BODY15: [usize; 15] = [14, 19, 21, 23, 18, 20, 22, 2, 5, 8, 11, 1, 4, 7, 10];

/// The left hand in MANO order (wrist, thumb, index, middle, ring, pinky; 1–3 then the end):
/// hand_l 22, thumb 49–52, index 33–36, middle 37–40, ring 45–48, pinky 41–44. The file lists
/// the fingers index, middle, pinky, ring, thumb; the original slices `[22] + 33:53` as they
/// are and so compares other fingers than MANO's (reference-method §9.10). Here they are
/// put in MANO's order by name.
const RENDERPEOPLE_LEFT_HAND: [usize; 21] = [
    22, 49, 50, 51, 52, 33, 34, 35, 36, 37, 38, 39, 40, 45, 46, 47, 48, 41, 42, 43, 44,
];
/// The right hand likewise: hand_r 23, then 20 on from the left hand's fingers.
const RENDERPEOPLE_RIGHT_HAND: [usize; 21] = [
    23, 69, 70, 71, 72, 53, 54, 55, 56, 57, 58, 59, 60, 65, 66, 67, 68, 61, 62, 63, 64,
];

/// The path's components after Python's `os.path.normpath` (`.` and empty ones dropped, `..`
/// taking back the one before).
fn normalised_components(path: &str) -> Vec<&str> {
    let mut out: Vec<&str> = Vec::new();
    for c in path.split(['/', '\\']) {
        match c {
            "" | "." => {}
            ".." if out.last().is_some_and(|l| *l != "..") => {
                out.pop();
            }
            _ => out.push(c),
        }
    }
    out
}

/// Appends the set's frames to `out`. The original evaluates every entry: nothing is skipped.
pub(super) fn read(
    labels_path: &Path,
    images: &Path,
    out: &mut Benchmark,
) -> Result<(), BenchmarkError> {
    let tree = egomocap_pickle::load(labels_path)?;
    let file = At::file(labels_path);
    let list = labels::field(&tree, "data_list", file)?;
    let entries =
        match list {
            Value::List(items) | Value::Tuple(items) => items,
            Value::Dict(_) => return Err(file.field("data_list").error(
                "a dict of identities and motions: that is the training set's new label format, \
                 not the test set's flat list",
            )),
            other => {
                return Err(file.field("data_list").error(format!(
                    "expected a list of frames, found a {}",
                    other.kind()
                )))
            }
        };
    for (entry, item) in entries.iter().enumerate() {
        out.frames.push(frame_of(item, file.entry(entry), images)?);
    }
    Ok(())
}

/// One label entry as a frame; its image is `images` joined with its `img_path`.
fn frame_of(item: &Value, at: At, images: &Path) -> Result<Frame, BenchmarkError> {
    let img = labels::string(labels::field(item, "img_path", at)?, at.field("img_path"))?;
    let parts = normalised_components(img);
    if parts.len() < 4 {
        return Err(at.field("img_path").error(format!(
            "{img:?} is not <identity>/<motion>/img/<id>.jpg: the sequence name needs its 4th- and 3rd-last components"
        )));
    }
    let sequence = format!("{}_{}", parts[parts.len() - 4], parts[parts.len() - 3]);
    let stem = parts[parts.len() - 1]
        .rsplit_once('.')
        .map_or(parts[parts.len() - 1], |(s, _)| s);
    let id: i64 = stem.trim().parse().map_err(|_| {
        at.field("img_path")
            .error(format!("image name {stem:?} is not an integer frame id"))
    })?;
    // Renders keep every fifth frame, numbered 1, 6, 11, ...: the converter asserts
    // i == (id − 1)/5 for the i-th kept frame.
    if id < 1 || (id - 1) % 5 != 0 {
        return Err(at.field("img_path").error(format!(
            "image id {id} is not one of EgoWholeBody's every-fifth-frame ids 1, 6, 11, ..."
        )));
    }

    let rp = item.get("renderpeople_local_joints");
    let rp_points = match rp {
        Some(v) => Some(labels::points(
            v,
            RENDERPEOPLE_JOINTS,
            at.field("renderpeople_local_joints"),
        )?),
        None => None,
    };
    let body = match (item.get("mo2cap2_local_joints"), &rp_points) {
        (Some(v), _) => labels::points(v, 15, at.field("mo2cap2_local_joints"))?,
        (None, Some(all)) => labels::pick(all, &RENDERPEOPLE_BODY15),
        (None, None) => {
            return Err(
                at.error("neither `mo2cap2_local_joints` nor `renderpeople_local_joints`: no body")
            )
        }
    };
    let hands = rp_points.map(|all| Hands {
        left: labels::pick(&all, &RENDERPEOPLE_LEFT_HAND),
        right: labels::pick(&all, &RENDERPEOPLE_RIGHT_HAND),
    });
    Ok(Frame {
        sequence,
        frame_id: id,
        image_index: (id - 1) / 5,
        image: images.join(img),
        body,
        hands,
    })
}

/// A dict key for messages: a string as it is, anything else as its kind.
fn key_name(key: &Value) -> String {
    match key {
        Value::Str(s) => format!("{s:?}"),
        other => format!("(a {})", other.kind()),
    }
}

/// EgoWholeBody's training label files, the first that exists is read: the new format
/// (`data_list` a dict of identities, each a dict of motions, each a list of frames; it has
/// the renderpeople joints, hence the hands) and the old one (a flat list with
/// `mo2cap2_local_joints`; reference-method §7).
pub const TRAINING_LABELS: [&str; 2] = [
    "renderpeople_mixamo_labels.pkl",
    "renderpeople_mixamo_labels_old.pkl",
];

/// EgoWholeBody's training set as read ([`read_training`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    /// The label file read.
    pub labels: PathBuf,
    /// The frames with an image, in the file's order (identities, motions, frames).
    pub frames: Vec<Frame>,
    /// The entries whose image is not there (`missing-image`), in order. The original does
    /// not check (it fails when it reaches one); a partly downloaded set trains on the rest.
    pub skipped: Vec<Skipped>,
}

/// Reads EgoWholeBody's training labels: `root` is the folder the label file's image paths
/// are relative to (the original's `img_prefix`) holding one of [`TRAINING_LABELS`], or a
/// label file itself (its images relative to its folder). The entries are numbered in the
/// order the original flattens them (identities, then motions, then frames).
pub fn read_training(root: &Path) -> Result<TrainingSet, BenchmarkError> {
    let (labels_path, images) = if root.is_file() {
        let dir = root.parent().unwrap_or(Path::new("."));
        (root.to_path_buf(), dir.to_path_buf())
    } else {
        let found = TRAINING_LABELS
            .iter()
            .map(|f| root.join(f))
            .find(|p| p.is_file())
            .ok_or_else(|| BenchmarkError::Io {
                path: root.to_path_buf(),
                message: format!(
                    "no EgoWholeBody training labels here ({})",
                    TRAINING_LABELS.join(" or ")
                ),
            })?;
        (found, root.to_path_buf())
    };
    let tree = egomocap_pickle::load(&labels_path)?;
    let file = At::file(&labels_path);
    let list = labels::field(&tree, "data_list", file)?;
    let mut items: Vec<&Value> = Vec::new();
    match list {
        Value::List(v) | Value::Tuple(v) => items.extend(v),
        Value::Dict(identities) => {
            for (identity, motions) in identities {
                let Value::Dict(motions) = motions else {
                    return Err(file.field("data_list").error(format!(
                        "identity {} holds a {}, not a dict of motions",
                        key_name(identity),
                        motions.kind()
                    )));
                };
                for (motion, frames) in motions {
                    match frames {
                        Value::List(v) | Value::Tuple(v) => items.extend(v),
                        other => {
                            return Err(file.field("data_list").error(format!(
                                "identity {}, motion {} holds a {}, not a list of frames",
                                key_name(identity),
                                key_name(motion),
                                other.kind()
                            )))
                        }
                    }
                }
            }
        }
        other => {
            return Err(file.field("data_list").error(format!(
                "expected a list of frames or a dict of identities, found a {}",
                other.kind()
            )))
        }
    }
    let mut out = TrainingSet {
        labels: labels_path.clone(),
        frames: Vec::new(),
        skipped: Vec::new(),
    };
    for (entry, item) in items.into_iter().enumerate() {
        let frame = frame_of(item, file.entry(entry), &images)?;
        if frame.image.is_file() {
            out.frames.push(frame);
        } else {
            out.skipped.push(Skipped {
                sequence: frame.sequence,
                entry,
                frame_id: frame.frame_id,
                reason: SkipReason::MissingImage { image: frame.image },
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normpath_like_python() {
        // os.path.normpath("a//b/./c/../img/6.jpg") == "a/b/img/6.jpg"
        assert_eq!(
            normalised_components("a//b/./c/../img/6.jpg"),
            ["a", "b", "img", "6.jpg"]
        );
    }

    #[test]
    fn hand_tables_are_permutations_of_each_hand() {
        let mut l = RENDERPEOPLE_LEFT_HAND.to_vec();
        l.sort_unstable();
        let want: Vec<usize> = std::iter::once(22).chain(33..53).collect();
        assert_eq!(l, want);
        let mut r = RENDERPEOPLE_RIGHT_HAND.to_vec();
        r.sort_unstable();
        let want: Vec<usize> = std::iter::once(23).chain(53..73).collect();
        assert_eq!(r, want);
    }
}
