//! Scoring a pose file — what `egomocap predict` or `egomocap refine` wrote — against a
//! synthetic dataset's labels: the body's MPJPE, PA-MPJPE, BA-MPJPE and acceleration error
//! (and those of the body before refinement, when the file keeps it), the hands labelled in
//! view as [`crate::evaluate`] scores the hands stage (root-aligned, PA, at the body's wrists),
//! and the in-view flags. Millimetres throughout.

use std::collections::HashMap;
use std::ops::Range;
use std::path::Path;

use egomocap_nets::hands::HAND_JOINTS;
use egomocap_nets::posefile::Poses;
use egomocap_skeleton::metrics::{SequenceMetrics, SkeletonKind};
use egomocap_skeleton::Joint;
use egomocap_synth::hand_crops::MIN_VISIBLE_JOINTS;
use egomocap_synth::reader::Dataset;
use ndarray::{Array2, Array3};
use serde::Serialize;

use crate::evaluate::{StageScores, Sums};

/// The body's joints in the body-15 order.
const BODY: usize = 15;

/// One frame of a pose file paired with its labels, metres, camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelledFrame {
    /// The frame's sequence in the dataset and its index there.
    pub sequence: usize,
    pub frame: usize,
    pub body: [Joint; BODY],
    /// Left, then right hand, MANO order.
    pub hands: [[Joint; HAND_JOINTS]; 2],
    /// Visible joints of each hand (inside the image circle and not hidden).
    pub visible: [usize; 2],
    /// Whether each body joint is visible (inside the image circle and not hidden).
    pub body_visible: [bool; BODY],
    /// The sequence's motion source (`info.json`'s "motion": `131_02.bvh`,
    /// `procedural:<action>`), `unknown` where it names none.
    pub motion: String,
}

/// Why a pose file could not be scored.
#[derive(Debug, thiserror::Error)]
pub enum ScoreError {
    /// A frame of the pose file that the dataset does not hold.
    #[error(
        "frame {index} ({name}) is not in {dataset} (a pose file predicted from a dataset's \
         folder names its frames seq_00000/images/000000.jpg, ...)"
    )]
    UnknownFrame {
        index: usize,
        name: String,
        dataset: String,
    },
    #[error("nothing to score: the pose file has no frames")]
    Empty,
}

/// The labels of every frame of `poses`, matched by name: a pose file names its frames by
/// their image's path below the dataset's folder `root` (`seq_000/images/000012.jpg`), as
/// `egomocap predict` writes them for a dataset.
pub fn labelled_frames(
    poses: &Poses,
    ds: &Dataset,
    root: &Path,
) -> Result<Vec<LabelledFrame>, ScoreError> {
    let mut index = HashMap::with_capacity(ds.len());
    for g in 0..ds.len() {
        let Some(fr) = ds.frame(g) else { break };
        let p = ds.image_path(fr);
        index.insert(p.strip_prefix(root).unwrap_or(&p).display().to_string(), fr);
    }
    let visible = |v: &Array2<f32>, f: usize| (0..HAND_JOINTS).filter(|&j| v[[f, j]] > 0.5).count();
    poses
        .frames
        .iter()
        .enumerate()
        .map(|(index_in_file, name)| {
            let fr = index.get(name).ok_or_else(|| ScoreError::UnknownFrame {
                index: index_in_file,
                name: name.clone(),
                dataset: root.display().to_string(),
            })?;
            let l = ds.labels(fr.sequence);
            let f = fr.frame;
            Ok(LabelledFrame {
                sequence: fr.sequence,
                frame: f,
                body: std::array::from_fn(|j| joint_at(&l.body, f, j)),
                hands: [
                    std::array::from_fn(|j| joint_at(&l.left_hand, f, j)),
                    std::array::from_fn(|j| joint_at(&l.right_hand, f, j)),
                ],
                visible: [
                    visible(&l.left_hand_visible, f),
                    visible(&l.right_hand_visible, f),
                ],
                body_visible: std::array::from_fn(|j| l.body_visible[[f, j]] > 0.5),
                motion: ds.motion(fr.sequence).unwrap_or("unknown").to_string(),
            })
        })
        .collect()
}

/// Body errors over every frame, millimetres.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BodyScores {
    pub mpjpe_mm: f64,
    pub pa_mpjpe_mm: f64,
    pub ba_mpjpe_mm: f64,
    /// ‖Δ²pred − Δ²true‖ per joint over the frames whose neighbours in the file are the
    /// dataset's neighbouring frames, mm/frame²: the jitter that refinement removes. `None`
    /// when no such three frames follow each other.
    pub accel_error_mm: Option<f64>,
    /// MPJPE per joint, body-15 order.
    pub per_joint_mpjpe_mm: Vec<f64>,
    /// Each joint's error split along its true ray (the distance from the camera) and
    /// across it (where it is in the image).
    pub ray: RaySplit,
    /// The joints labelled visible against those hidden (occluded or outside the circle).
    pub visibility: VisibilitySplit,
}

/// Errors along and across each joint's true ray from the camera, millimetres, over every
/// joint of every frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RaySplit {
    /// Mean |e · r|: how far off the distance from the camera is.
    pub along_mm: f64,
    /// Mean |e − (e · r) r|: how far off the direction is, in metres at the joint.
    pub across_mm: f64,
    /// Mean e · r: negative when the joints are placed too close to the camera.
    pub along_bias_mm: f64,
    /// Σ (e · r)² / Σ |e|²: the share of the squared error that is distance.
    pub along_share: f64,
}

/// MPJPE of the joints labelled visible and of those hidden.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VisibilitySplit {
    pub visible_joints: usize,
    /// `None` when no joint is visible.
    pub visible_mpjpe_mm: Option<f64>,
    pub hidden_joints: usize,
    /// `None` when no joint is hidden.
    pub hidden_mpjpe_mm: Option<f64>,
}

impl From<egomocap_skeleton::metrics::RaySplit> for RaySplit {
    /// The skeleton crate's split (metres) in millimetres.
    fn from(r: egomocap_skeleton::metrics::RaySplit) -> Self {
        RaySplit {
            along_mm: r.along * 1000.0,
            across_mm: r.across * 1000.0,
            along_bias_mm: r.along_bias * 1000.0,
            along_share: r.along_share,
        }
    }
}

impl From<egomocap_skeleton::metrics::VisibilitySplit> for VisibilitySplit {
    /// The skeleton crate's split (metres) in millimetres.
    fn from(v: egomocap_skeleton::metrics::VisibilitySplit) -> Self {
        VisibilitySplit {
            visible_joints: v.visible_joints,
            visible_mpjpe_mm: v.visible_mpjpe.map(|m| m * 1000.0),
            hidden_joints: v.hidden_joints,
            hidden_mpjpe_mm: v.hidden_mpjpe.map(|m| m * 1000.0),
        }
    }
}

impl RaySplit {
    /// One line for a report: both splits, millimetres.
    pub fn describe(&self, v: &VisibilitySplit) -> String {
        let opt = |x: Option<f64>| x.map_or("—".into(), |x| format!("{x:.2}"));
        format!(
            "body error along / across each joint's ray: {:.2} / {:.2} mm (along: bias {:+.2} mm, \
             {:.0} % of the squared error); visible joints {} mm ({} of them), hidden {} mm ({})",
            self.along_mm,
            self.across_mm,
            self.along_bias_mm,
            100.0 * self.along_share,
            opt(v.visible_mpjpe_mm),
            v.visible_joints,
            opt(v.hidden_mpjpe_mm),
            v.hidden_joints,
        )
    }
}

/// [`RaySplit`] and [`VisibilitySplit`] of `pred` against `truth`'s bodies, millimetres.
fn splits(pred: &[Vec<Joint>], truth: &[LabelledFrame]) -> (RaySplit, VisibilitySplit) {
    let gt: Vec<Vec<Joint>> = truth.iter().map(|t| t.body.to_vec()).collect();
    let visible: Vec<Vec<bool>> = truth.iter().map(|t| t.body_visible.to_vec()).collect();
    (
        egomocap_skeleton::metrics::ray_split(pred, &gt).into(),
        egomocap_skeleton::metrics::visibility_split(pred, &gt, &visible).into(),
    )
}

/// The in-view flags (`*_hand_in_view` > 0.5) against the labels (≥ 7 of 21 joints visible),
/// over every hand of the frames.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlagScores {
    pub hands: usize,
    pub labelled_in_view: usize,
    /// Share of the hands whose flag is right.
    pub right_share: f64,
    /// Hidden hands flagged in view.
    pub false_alarms: usize,
    /// Hands in view flagged hidden.
    pub missed: usize,
}

/// The hands labelled in view, as `egomocap eval hands --part stage` scores them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandScores {
    pub left: StageScores,
    pub right: StageScores,
    pub all: StageScores,
    /// `None` when the file has no in-view flags.
    pub in_view: Option<FlagScores>,
}

/// The body's errors over the frames of one motion source.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MotionScores {
    pub motion: String,
    pub sequences: usize,
    pub frames: usize,
    pub mpjpe_mm: f64,
    pub pa_mpjpe_mm: f64,
    /// The body before refinement, for a refined file.
    pub input_mpjpe_mm: Option<f64>,
}

/// A pose file scored against its dataset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseScores {
    pub frames: usize,
    pub sequences: usize,
    pub body: BodyScores,
    /// The body before refinement (a refined file's `body_input`), scored the same way.
    pub body_input: Option<BodyScores>,
    /// `None` when the file has no hands.
    pub hands: Option<HandScores>,
    /// The body by motion source, sorted by name: which motions it gets right.
    pub by_motion: Vec<MotionScores>,
}

/// Scores `poses` against `truth`, its frames' labels in the same order ([`labelled_frames`]).
pub fn score(poses: &Poses, truth: &[LabelledFrame]) -> Result<PoseScores, ScoreError> {
    assert_eq!(poses.frames(), truth.len(), "one label per frame");
    if truth.is_empty() {
        return Err(ScoreError::Empty);
    }
    let sequences = poses.sequences();
    let gt: Vec<Vec<Joint>> = truth.iter().map(|t| t.body.to_vec()).collect();
    let pred = frames_of(&poses.body);
    let input = poses.body_input.as_ref().map(frames_of);
    let body = body_scores(&pred, &gt, truth, &sequences);
    let body_input = input
        .as_ref()
        .map(|b| body_scores(b, &gt, truth, &sequences));
    let hands = match (&poses.left_hand, &poses.right_hand) {
        (Some(l), Some(r)) => Some(hand_scores(poses, [l, r], truth)),
        _ => None,
    };
    Ok(PoseScores {
        frames: truth.len(),
        sequences: sequences.len(),
        body,
        body_input,
        hands,
        by_motion: by_motion(&pred, input.as_deref(), &gt, truth),
    })
}

/// The body's scores by motion source; `pred`, `input` and `gt` hold every frame's joints.
fn by_motion(
    pred: &[Vec<Joint>],
    input: Option<&[Vec<Joint>]>,
    gt: &[Vec<Joint>],
    truth: &[LabelledFrame],
) -> Vec<MotionScores> {
    use std::collections::{BTreeMap, BTreeSet};
    let mut groups: BTreeMap<&str, (BTreeSet<usize>, Vec<usize>)> = BTreeMap::new();
    for (f, t) in truth.iter().enumerate() {
        let g = groups.entry(&t.motion).or_default();
        g.0.insert(t.sequence);
        g.1.push(f);
    }
    let metrics = |frames: &[Vec<Joint>], rows: &[usize]| {
        let pick = |all: &[Vec<Joint>]| rows.iter().map(|&f| all[f].clone()).collect::<Vec<_>>();
        SequenceMetrics::evaluate(&pick(frames), &pick(gt), SkeletonKind::Body)
            .expect("finite poses of one shape")
    };
    groups
        .into_iter()
        .map(|(motion, (seqs, rows))| {
            let m = metrics(pred, &rows);
            MotionScores {
                motion: motion.to_string(),
                sequences: seqs.len(),
                frames: rows.len(),
                mpjpe_mm: m.mpjpe * 1000.0,
                pa_mpjpe_mm: m.pa_mpjpe * 1000.0,
                input_mpjpe_mm: input.map(|b| metrics(b, &rows).mpjpe * 1000.0),
            }
        })
        .collect()
}

/// Joint `j` of frame `f` of an (F, J, 3) array, metres.
fn joint_at(a: &Array3<f32>, f: usize, j: usize) -> Joint {
    Joint::new(
        a[[f, j, 0]].into(),
        a[[f, j, 1]].into(),
        a[[f, j, 2]].into(),
    )
}

fn joints_at(a: &Array3<f32>, f: usize) -> Vec<Joint> {
    (0..a.shape()[1]).map(|j| joint_at(a, f, j)).collect()
}

/// Every frame's joints of an (F, J, 3) array.
fn frames_of(a: &Array3<f32>) -> Vec<Vec<Joint>> {
    (0..a.shape()[0]).map(|f| joints_at(a, f)).collect()
}

/// Per body joint: `after − 2 at + before`, metres per frame².
fn second_difference(before: &[Joint], at: &[Joint], after: &[Joint]) -> [Joint; BODY] {
    std::array::from_fn(|j| after[j] - 2.0 * at[j] + before[j])
}

fn body_scores(
    pred: &[Vec<Joint>],
    gt: &[Vec<Joint>],
    truth: &[LabelledFrame],
    seqs: &[Range<usize>],
) -> BodyScores {
    // The pose file's joints are finite (checked when read) and so are the labels.
    let m =
        SequenceMetrics::evaluate(pred, gt, SkeletonKind::Body).expect("finite poses of one shape");
    let (mut accel, mut n) = (0.0, 0usize);
    for r in seqs {
        for i in r.start + 1..r.end.saturating_sub(1) {
            let (a, b, c) = (&truth[i - 1], &truth[i], &truth[i + 1]);
            let follows = |x: &LabelledFrame, y: &LabelledFrame| {
                x.sequence == y.sequence && x.frame + 1 == y.frame
            };
            if !(follows(a, b) && follows(b, c)) {
                continue;
            }
            let predicted = second_difference(&pred[i - 1], &pred[i], &pred[i + 1]);
            let true_ = second_difference(&a.body, &b.body, &c.body);
            for (dp, dt) in predicted.iter().zip(&true_) {
                accel += (dp - dt).norm();
                n += 1;
            }
        }
    }
    let (ray, visibility) = splits(pred, truth);
    BodyScores {
        ray,
        visibility,
        mpjpe_mm: m.mpjpe * 1000.0,
        pa_mpjpe_mm: m.pa_mpjpe * 1000.0,
        ba_mpjpe_mm: m.ba_mpjpe.expect("a body's BA-MPJPE") * 1000.0,
        accel_error_mm: (n > 0).then(|| accel / n as f64 * 1000.0),
        per_joint_mpjpe_mm: m.per_joint_mpjpe.iter().map(|e| e * 1000.0).collect(),
    }
}

fn hand_scores(poses: &Poses, hands: [&Array3<f32>; 2], truth: &[LabelledFrame]) -> HandScores {
    let flags = match (&poses.left_hand_in_view, &poses.right_hand_in_view) {
        (Some(l), Some(r)) => Some([l, r]),
        _ => None,
    };
    let mut sums = [Sums::default(), Sums::default()];
    let (mut right, mut alarms, mut missed, mut labelled) = (0usize, 0usize, 0usize, 0usize);
    for (f, t) in truth.iter().enumerate() {
        for side in 0..2 {
            let in_view = t.visible[side] >= MIN_VISIBLE_JOINTS;
            labelled += usize::from(in_view);
            if let Some(flags) = flags {
                let flagged = flags[side][f] > 0.5;
                right += usize::from(flagged == in_view);
                alarms += usize::from(flagged && !in_view);
                missed += usize::from(!flagged && in_view);
            }
            if !in_view {
                continue;
            }
            let pred = joints_at(hands[side], f);
            let local: Vec<Joint> = pred.iter().map(|j| j - pred[0]).collect();
            sums[side].add_hand(&local, &pred, &t.hands[side]);
        }
    }
    let mut both = sums[0].clone();
    both.add(&sums[1]);
    let hands_total = 2 * truth.len();
    HandScores {
        left: sums[0].scores(),
        right: sums[1].scores(),
        all: both.scores(),
        in_view: flags.map(|_| FlagScores {
            hands: hands_total,
            labelled_in_view: labelled,
            right_share: right as f64 / hands_total as f64,
            false_alarms: alarms,
            missed,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array1;

    /// Two sequences of `frames` frames each: a body and two hands moving along x, both
    /// hands in view in every frame but the first's right one.
    fn truth(frames: usize) -> Vec<LabelledFrame> {
        (0..2 * frames)
            .map(|g| {
                let (s, f) = (g / frames, g % frames);
                let x = 0.01 * (f * f) as f64; // accelerating: Δ² = 0.02 m/frame²
                let body = std::array::from_fn(|j| Joint::new(x + 0.05 * j as f64, 0.3, 1.0));
                let hand = |side: f64| -> [Joint; HAND_JOINTS] {
                    std::array::from_fn(|j| {
                        Joint::new(side * 0.2 + 0.01 * j as f64, 0.4 + 0.003 * j as f64, 0.5)
                    })
                };
                LabelledFrame {
                    sequence: s,
                    frame: f,
                    body,
                    hands: [hand(-1.0), hand(1.0)],
                    visible: [21, if g == 0 { 3 } else { 21 }],
                    // The legs (joints 7–14) hidden.
                    body_visible: std::array::from_fn(|j| j < 7),
                    motion: ["jog.txt", "walk.bvh"][s].to_string(),
                }
            })
            .collect()
    }

    fn poses_of(t: &[LabelledFrame], body_shift: [f64; 3], hand_shift: [f64; 3]) -> Poses {
        let frames: Vec<String> = t
            .iter()
            .map(|l| format!("seq_{:03}/images/{:06}.jpg", l.sequence, l.frame))
            .collect();
        let body = Array3::from_shape_fn((t.len(), 15, 3), |(f, j, c)| {
            (t[f].body[j][c] + body_shift[c]) as f32
        });
        let mut p = Poses::body_only(body, Array2::from_elem((t.len(), 15), 0.2), frames);
        let hand = |side: usize| {
            Array3::from_shape_fn((t.len(), 21, 3), |(f, j, c)| {
                (t[f].hands[side][j][c] + hand_shift[c]) as f32
            })
        };
        p.left_hand = Some(hand(0));
        p.right_hand = Some(hand(1));
        p.left_hand_uncertainty = Some(Array2::from_elem((t.len(), 21), 0.1));
        p.right_hand_uncertainty = Some(Array2::from_elem((t.len(), 21), 0.1));
        p
    }

    #[test]
    fn a_shifted_body_and_hands_score_their_shift_and_nothing_else() {
        let t = truth(5);
        // 3-4-12 mm: 13 mm long.
        let p = poses_of(&t, [0.003, 0.004, 0.012], [0.0, 0.0, 0.02]);
        let s = score(&p, &t).unwrap();
        assert_eq!((s.frames, s.sequences), (10, 2));
        assert!((s.body.mpjpe_mm - 13.0).abs() < 1e-3, "{:?}", s.body);
        assert!(s.body.pa_mpjpe_mm < 1e-3 && s.body.ba_mpjpe_mm < 1e-3);
        // A constant shift has no acceleration error.
        assert!(s.body.accel_error_mm.unwrap() < 1e-3);
        assert!(s.body_input.is_none());
        let h = s.hands.unwrap();
        // 10 left hands and 9 right ones in view.
        assert_eq!((h.left.hands, h.right.hands, h.all.hands), (10, 9, 19));
        assert!(h.all.mpjpe_mm < 1e-3 && h.all.pa_mpjpe_mm < 1e-3);
        assert!((h.all.absolute_mpjpe_mm - 20.0).abs() < 1e-3);
        assert!(h.in_view.is_none());
    }

    #[test]
    fn errors_split_along_and_across_the_rays_and_by_visibility() {
        let t = truth(3);
        let mut p = poses_of(&t, [0.0; 3], [0.0; 3]);
        // Every joint 20 mm further along its ray; the visible ones (0–6) also 30 mm across.
        for (f, l) in t.iter().enumerate() {
            for j in 0..15 {
                let r = l.body[j].normalize();
                let across = r.cross(&Joint::x()).normalize();
                let e = r * 0.02 + if j < 7 { across * 0.03 } else { Joint::zeros() };
                for c in 0..3 {
                    p.body[[f, j, c]] = (l.body[j][c] + e[c]) as f32;
                }
            }
        }
        let b = score(&p, &t).unwrap().body;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-2;
        assert!(
            close(b.ray.along_mm, 20.0) && close(b.ray.along_bias_mm, 20.0),
            "{:?}",
            b.ray
        );
        assert!(close(b.ray.across_mm, 30.0 * 7.0 / 15.0), "{:?}", b.ray);
        // Squared: 15 × 400 along of 8 × 400 + 7 × (400 + 900).
        assert!(
            (b.ray.along_share - 6000.0 / 12300.0).abs() < 1e-4,
            "{:?}",
            b.ray
        );
        let v = &b.visibility;
        assert_eq!((v.visible_joints, v.hidden_joints), (6 * 7, 6 * 8));
        assert!(close(v.visible_mpjpe_mm.unwrap(), 1300f64.sqrt()), "{v:?}");
        assert!(close(v.hidden_mpjpe_mm.unwrap(), 20.0), "{v:?}");
        // Joints too near the camera: a negative bias.
        let near = poses_of(&t, [0.0; 3], [0.0; 3]);
        let mut near = near;
        for (f, l) in t.iter().enumerate() {
            for j in 0..15 {
                for c in 0..3 {
                    near.body[[f, j, c]] = (l.body[j][c] * 0.98) as f32;
                }
            }
        }
        let b = score(&near, &t).unwrap().body;
        assert!(b.ray.along_bias_mm < 0.0 && close(b.ray.along_bias_mm, -b.ray.along_mm));
        assert!(b.ray.across_mm < 1e-2 && (b.ray.along_share - 1.0).abs() < 1e-4);
    }

    #[test]
    fn jitter_shows_in_the_acceleration_error_and_the_input_is_scored_too() {
        let t = truth(4);
        let mut p = poses_of(&t, [0.0; 3], [0.0; 3]);
        p.body_input = Some(p.body.clone());
        // Frame 1 of the first sequence 10 mm off in x: the second difference centred on
        // frame 1 (frames 0, 1, 2) is off by 2 × 10 mm, the one on frame 2 (1, 2, 3) by 10.
        for j in 0..15 {
            p.body[[1, j, 0]] += 0.01;
        }
        let s = score(&p, &t).unwrap();
        // Stencils: 2 per 4-frame sequence, 4 in all, each over 15 joints.
        let want = (20.0 + 10.0) / 4.0;
        let accel = s.body.accel_error_mm.unwrap();
        assert!((accel - want).abs() < 1e-3, "{accel} vs {want}");
        assert!((s.body.mpjpe_mm - 10.0 / 8.0).abs() < 1e-3);
        let input = s.body_input.unwrap();
        assert!(input.mpjpe_mm < 1e-3 && input.accel_error_mm.unwrap() < 1e-3);
        // By motion: the shifted frame is the first sequence's, one of its four.
        let m = &s.by_motion;
        assert_eq!(m.len(), 2);
        assert_eq!(
            (m[0].motion.as_str(), m[0].frames, m[0].sequences),
            ("jog.txt", 4, 1)
        );
        assert!((m[0].mpjpe_mm - 10.0 / 4.0).abs() < 1e-3, "{m:?}");
        assert!(m[1].mpjpe_mm < 1e-3 && m[0].input_mpjpe_mm.unwrap() < 1e-3);
    }

    #[test]
    fn frames_that_do_not_follow_each_other_are_left_out_of_the_acceleration() {
        let mut t = truth(3);
        // Every second frame of the dataset: no three neighbours.
        for (i, l) in t.iter_mut().enumerate() {
            l.frame = 2 * (i % 3);
        }
        let p = poses_of(&t, [0.0; 3], [0.0; 3]);
        assert_eq!(score(&p, &t).unwrap().body.accel_error_mm, None);
    }

    #[test]
    fn in_view_flags_are_counted_against_the_labels() {
        let t = truth(2);
        let mut p = poses_of(&t, [0.0; 3], [0.0; 3]);
        // Left: all flagged in view (right); right: the hidden one flagged in view (a false
        // alarm) and one in view flagged hidden (missed).
        p.left_hand_in_view = Some(Array1::from_elem(4, 0.9));
        p.right_hand_in_view = Some(Array1::from_vec(vec![0.8, 0.2, 0.7, 0.6]));
        let f = score(&p, &t).unwrap().hands.unwrap().in_view.unwrap();
        assert_eq!((f.hands, f.labelled_in_view), (8, 7));
        assert_eq!((f.false_alarms, f.missed), (1, 1));
        assert!((f.right_share - 6.0 / 8.0).abs() < 1e-12);
    }

    #[test]
    fn a_wrong_finger_pose_counts_root_aligned_and_the_wrist_does_not() {
        let t = truth(2);
        let mut p = poses_of(&t, [0.0; 3], [0.0; 3]);
        let left = p.left_hand.as_mut().unwrap();
        // The left fingertip (joint 20) 21 mm off in every frame: the root-aligned mean over
        // the 20 non-wrist joints is 21 / 20 mm, the reference's over 21 is 1 mm.
        for f in 0..4 {
            left[[f, 20, 2]] += 0.021;
        }
        let h = score(&p, &t).unwrap().hands.unwrap();
        assert!((h.left.mpjpe_mm - 21.0 / 20.0).abs() < 1e-3, "{:?}", h.left);
        assert!((h.left.mpjpe_reference_mm - 1.0).abs() < 1e-3);
        assert!((h.left.absolute_mpjpe_mm - 1.0).abs() < 1e-3);
        assert!(h.right.mpjpe_mm < 1e-3);
    }
}
