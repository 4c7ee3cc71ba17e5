//! Scoring the whole hands stage — detector, crops cut around the detected keypoints, hand-pose
//! network, attachment at the body network's wrists — against a synthetic dataset's labels,
//! on the hands labelled in view (≥ 7 of 21 joints visible).

use egomocap_geometry::{HandBox, Pixel, HAND_BOX_ENLARGE};
use egomocap_nets::data::{read_network_frame, DataError};
use egomocap_nets::predict::BodyModel;
use egomocap_skeleton::metrics::{joint_errors, pa_joint_errors};
use egomocap_skeleton::Joint;
use egomocap_synth::hand_crops::in_view;
use egomocap_synth::reader::Dataset;
use rayon::prelude::*;
use serde::Serialize;

use crate::hands::{CropSource, HandPrediction, HandStage, InViewSource, WRISTS};
use egomocap_nets::hands::HAND_JOINTS;
use egomocap_nets::uncertainty::{median, spearman};

/// Errors of one hand (or both) over the hands labelled in view, millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StageScores {
    /// Hands labelled in view.
    pub hands: usize,
    /// Root-aligned MPJPE over the 20 non-wrist joints (the wrist's error is 0 by construction).
    pub mpjpe_mm: f64,
    /// Root-aligned MPJPE as the reference computes it (§6): over all 21 joints, the wrist's 0
    /// included (= 20/21 of `mpjpe_mm`).
    pub mpjpe_reference_mm: f64,
    /// After a similarity (Procrustes, with scale) alignment of the 21 joints.
    pub pa_mpjpe_mm: f64,
    /// Camera-frame MPJPE of the 21 joints attached at the body network's wrists: what a user
    /// gets, the body's wrist error included. (Attached at the true wrists it would be
    /// `mpjpe_reference_mm`.)
    pub absolute_mpjpe_mm: f64,
}

/// Evaluation of the hands stage.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageEvaluation {
    pub frames: usize,
    pub left: StageScores,
    pub right: StageScores,
    pub all: StageScores,
    /// Spearman rank correlation of each non-wrist joint's uncertainty with its root-aligned
    /// error.
    pub uncertainty_spearman: Option<f64>,
    /// The crops' boxes against the §4.3 box of the true keypoints (× 1.3), over the hands in
    /// view that got a crop; `None` when none did.
    pub crop_boxes: Option<BoxScores>,
    /// The in-view flags over every hand of the frames, in view or not.
    pub in_view: InViewScores,
    /// The errors by the finger motion that drove the hand (the sequences' `info.json`
    /// "hands": `procedural`, a recorded clip's file name, or `unknown`), sorted by name:
    /// which hand poses the network generalises to.
    pub by_hand_source: Vec<SourceScores>,
    /// The errors and in-view flags by how close the hand comes to the camera (its nearest
    /// true joint's distance from the optical centre): hands a few centimetres from the lens
    /// are large, cut by the image circle and strongly distorted (docs/hands.md, "Hands at the
    /// lens").
    pub by_camera_distance: Vec<DistanceScores>,
    /// Whether every crop was cut from the calibrated-size frames (a `--size full` dataset) rather
    /// than from the 256² network inputs.
    pub crops_from_frames: bool,
    /// MediaPipe's landmark network only: its handedness on the hands labelled in view
    /// (`[left, right]`), `None` for a stage without it.
    pub handedness: Option<[HandednessScores; 2]>,
}

/// The handedness output of MediaPipe's landmark network on one side's hands labelled in view.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct HandednessScores {
    /// Hands labelled in view that got a crop.
    pub hands: usize,
    /// Mean probability given to the true side.
    pub mean_side_probability: f64,
    /// Share with that probability above 0.5.
    pub correct: f64,
}

/// Upper ends (metres, exclusive) of the camera-distance groups of
/// [`StageEvaluation::by_camera_distance`]; the last group is open.
pub const CAMERA_DISTANCE_GROUPS_M: [f64; 2] = [0.15, 0.3];

/// The hands whose nearest true joint is `min_m` to `max_m` from the camera.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DistanceScores {
    /// Metres, inclusive.
    pub min_m: f64,
    /// Metres, exclusive; `None` for the open last group.
    pub max_m: Option<f64>,
    /// Errors over the group's hands labelled in view.
    #[serde(flatten)]
    pub scores: StageScores,
    /// All the group's hands, in view or not.
    pub all_hands: usize,
    /// Share of them whose reported in-view flag is right.
    pub in_view_right: f64,
}

/// The group of [`CAMERA_DISTANCE_GROUPS_M`] a hand whose nearest joint is `d` metres from
/// the camera falls in.
fn distance_group(d: f64) -> usize {
    CAMERA_DISTANCE_GROUPS_M
        .iter()
        .position(|&top| d < top)
        .unwrap_or(CAMERA_DISTANCE_GROUPS_M.len())
}

/// [`StageScores`] of the hands one finger-motion source drove, both sides pooled.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SourceScores {
    /// `procedural`, a recorded clip's file name and format (`gun.csv (Leap Motion)`), or
    /// `unknown`.
    pub source: String,
    #[serde(flatten)]
    pub scores: StageScores,
}

/// A hand source as [`SourceScores`] names it: a recorded clip's path shortened to its file
/// name.
fn source_name(recorded: Option<&str>) -> String {
    match recorded {
        None => "unknown".into(),
        Some(s) => s.rsplit('/').next().unwrap_or(s).to_string(),
    }
}

/// Shares of all hands (in view and hidden) whose in-view probability is on the right side of
/// 0.5 (label: ≥ 7 of 21 joints visible).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InViewScores {
    pub hands: usize,
    /// Of them, labelled in view.
    pub labelled_in_view: usize,
    /// The detector's flag.
    pub detector: f64,
    /// The crop's presence head, where the hand-pose network has one (the detector's flag for
    /// hands without a crop, as `InViewSource::Crop`).
    pub crop: Option<f64>,
    /// The mean of both.
    pub mean: Option<f64>,
    /// The flag the stage reports (its `InViewSource`).
    pub reported: f64,
    /// The same by the hand's visible joints: 0, 1–3, 4–6, 7–10, 11–15, 16–21.
    pub by_visible_joints: Vec<FlagBucket>,
}

/// Upper ends of the visible-joint groups of [`InViewScores::by_visible_joints`].
const VISIBLE_GROUPS: [usize; 6] = [0, 3, 6, 10, 15, 21];

/// The in-view flags of the hands with `min..=max` visible joints: shares flagged in view.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlagBucket {
    pub min_visible: usize,
    pub max_visible: usize,
    pub hands: usize,
    pub detector_flagged: f64,
    pub crop_flagged: Option<f64>,
    pub reported_flagged: f64,
}

/// Counts of right in-view flags.
#[derive(Default)]
struct FlagCounts {
    hands: usize,
    labelled: usize,
    detector: usize,
    crop: usize,
    mean: usize,
    reported: usize,
    has_crop_head: bool,
    /// Per visible-joint group: hands, flagged in view by the detector, the crop, the report.
    groups: [[usize; 4]; 6],
}

impl FlagCounts {
    fn add(&mut self, p: &HandPrediction, visible_joints: usize) {
        let labelled_in_view = visible_joints >= egomocap_synth::hand_crops::MIN_VISIBLE_JOINTS;
        let right = |prob: f32| (prob > 0.5) == labelled_in_view;
        let g = VISIBLE_GROUPS
            .iter()
            .position(|&top| visible_joints <= top)
            .unwrap_or(VISIBLE_GROUPS.len() - 1);
        let crop = InViewSource::Crop.combine(p.in_view_detector, p.in_view_crop);
        for (k, flagged) in [true, p.in_view_detector > 0.5, crop > 0.5, p.in_view > 0.5]
            .into_iter()
            .enumerate()
        {
            self.groups[g][k] += usize::from(flagged);
        }
        self.hands += 1;
        self.labelled += usize::from(labelled_in_view);
        self.detector += usize::from(right(p.in_view_detector));
        self.reported += usize::from(right(p.in_view));
        self.has_crop_head |= p.in_view_crop.is_some();
        for (count, source) in [
            (&mut self.crop, InViewSource::Crop),
            (&mut self.mean, InViewSource::Mean),
        ] {
            *count += usize::from(right(source.combine(p.in_view_detector, p.in_view_crop)));
        }
    }

    fn scores(&self) -> InViewScores {
        let share = |k: usize| k as f64 / self.hands.max(1) as f64;
        let by_visible_joints = self
            .groups
            .iter()
            .enumerate()
            .map(|(g, c)| {
                let of = |k: usize| c[k] as f64 / c[0].max(1) as f64;
                FlagBucket {
                    min_visible: if g == 0 { 0 } else { VISIBLE_GROUPS[g - 1] + 1 },
                    max_visible: VISIBLE_GROUPS[g],
                    hands: c[0],
                    detector_flagged: of(1),
                    crop_flagged: self.has_crop_head.then(|| of(2)),
                    reported_flagged: of(3),
                }
            })
            .collect();
        InViewScores {
            by_visible_joints,
            hands: self.hands,
            labelled_in_view: self.labelled,
            detector: share(self.detector),
            crop: self.has_crop_head.then(|| share(self.crop)),
            mean: self.has_crop_head.then(|| share(self.mean)),
            reported: share(self.reported),
        }
    }
}

/// How the crop boxes of the hands in view compare with the §4.3 box of their true 2D
/// keypoints (bounding square × [`HAND_BOX_ENLARGE`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoxScores {
    /// Hands compared.
    pub hands: usize,
    /// Median of the crop box's side over the true box's.
    pub size_ratio_median: f64,
    /// Robust standard deviation (1.4826 × the median absolute deviation) of the log of that
    /// ratio.
    pub log_size_ratio_sd: f64,
    /// Robust standard deviation of the centre's offset per axis (x and y pooled), in true box
    /// sides.
    pub centre_offset_sd: f64,
    /// Median distance of the centres, in true box sides.
    pub centre_distance_median: f64,
    /// Share of crop boxes whose side is within 20 % of the true one's and whose centre is
    /// within 0.2 true sides of the true centre.
    pub close_share: f64,
}

/// A hand's 21 true 2D keypoints in one frame of a label array (F, 21, 2), calibrated pixels.
fn keypoints_at(uv: &ndarray::Array3<f32>, frame: usize) -> [Pixel; HAND_JOINTS] {
    std::array::from_fn(|j| Pixel::new(f64::from(uv[[frame, j, 0]]), f64::from(uv[[frame, j, 1]])))
}

/// Robust standard deviation: 1.4826 × the median absolute deviation from the median.
fn robust_sd(v: &[f64]) -> f64 {
    let m = median(v);
    let dev: Vec<f64> = v.iter().map(|x| (x - m).abs()).collect();
    1.4826 * median(&dev)
}

/// Per hand: (log of the side ratio, centre offset x and y in true sides); see [`BoxScores`].
fn box_scores(pairs: &[(HandBox, HandBox)]) -> Option<BoxScores> {
    if pairs.is_empty() {
        return None;
    }
    let log_ratio: Vec<f64> = pairs.iter().map(|(c, t)| (c.size / t.size).ln()).collect();
    let offsets: Vec<f64> = pairs
        .iter()
        .flat_map(|(c, t)| {
            let d = (c.centre - t.centre) / t.size;
            [d.x, d.y]
        })
        .collect();
    let dist: Vec<f64> = pairs
        .iter()
        .map(|(c, t)| (c.centre - t.centre).norm() / t.size)
        .collect();
    let close = pairs
        .iter()
        .filter(|(c, t)| {
            (c.size / t.size - 1.0).abs() <= 0.2 && (c.centre - t.centre).norm() <= 0.2 * t.size
        })
        .count();
    Some(BoxScores {
        hands: pairs.len(),
        size_ratio_median: median(&log_ratio).exp(),
        log_size_ratio_sd: robust_sd(&log_ratio),
        centre_offset_sd: robust_sd(&offsets),
        centre_distance_median: median(&dist),
        close_share: close as f64 / pairs.len() as f64,
    })
}

/// Sums of per-hand errors (millimetres) over `n` hands: root-aligned over the 20 non-wrist
/// joints, PA over 21, absolute over 21; [`StageScores`] are their means.
#[derive(Default, Clone)]
pub(crate) struct Sums {
    pub(crate) n: usize,
    pub(crate) root: f64,
    pub(crate) pa: f64,
    pub(crate) abs: f64,
}

impl Sums {
    pub(crate) fn add(&mut self, other: &Sums) {
        self.n += other.n;
        self.root += other.root;
        self.pa += other.pa;
        self.abs += other.abs;
    }

    /// Adds one hand: its 21 joints relative to its wrist (`local`) and attached at the body's
    /// wrist (`joints`), camera frame, against the true ones. Returns the root-aligned error
    /// of each joint, metres (the wrist's is 0).
    pub(crate) fn add_hand(
        &mut self,
        local: &[Joint],
        joints: &[Joint],
        truth: &[Joint],
    ) -> Vec<f64> {
        let rel_truth: Vec<Joint> = truth.iter().map(|j| j - truth[0]).collect();
        let root = joint_errors(local, &rel_truth);
        let mean_mm = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64 * 1000.0;
        self.n += 1;
        self.root += root[1..].iter().sum::<f64>() / 20.0 * 1000.0;
        self.pa += mean_mm(&pa_joint_errors(local, &rel_truth));
        self.abs += mean_mm(&joint_errors(joints, truth));
        root
    }

    pub(crate) fn scores(&self) -> StageScores {
        let m = |v: f64| {
            if self.n > 0 {
                v / self.n as f64
            } else {
                f64::NAN
            }
        };
        StageScores {
            hands: self.n,
            mpjpe_mm: m(self.root),
            mpjpe_reference_mm: m(self.root) * 20.0 / 21.0,
            pa_mpjpe_mm: m(self.pa),
            absolute_mpjpe_mm: m(self.abs),
        }
    }
}

/// Runs the body network and the hands stage on `frames` of `ds` (in batches of `batch`) and
/// scores the hands labelled in view. The crops are cut where `predict whole-body` cuts them:
/// from the 1280×1024 frames of a `--size full` dataset, from the 256² renders otherwise
/// ([`StageEvaluation::crops_from_frames`]). With `oracle`, the
/// crops are cut around the true 2D keypoints instead of the detected ones.
pub fn evaluate_stage(
    stage: &HandStage,
    body: &BodyModel,
    ds: &Dataset,
    frames: &[usize],
    batch: usize,
    oracle: bool,
    progress: &dyn Fn(usize),
) -> Result<StageEvaluation, DataError> {
    let mut sums = [Sums::default(), Sums::default()];
    let mut by_source: std::collections::BTreeMap<String, Sums> = Default::default();
    // Per camera-distance group: the in-view hands' sums, all hands, right flags.
    let mut by_distance =
        vec![(Sums::default(), 0usize, 0usize); CAMERA_DISTANCE_GROUPS_M.len() + 1];
    let (mut unc, mut err) = (Vec::new(), Vec::new());
    let mut boxes = Vec::new();
    let mut flags = FlagCounts::default();
    let mut done = 0;
    let mut crops_from_frames = !frames.is_empty();
    // Per side: hands, summed probability of the true side, right calls.
    let mut sides = [(0usize, 0.0f64, 0usize); 2];
    for chunk in frames.chunks(batch.max(1)) {
        let refs: Vec<_> = chunk
            .iter()
            .map(|&g| {
                ds.frame(g)
                    .ok_or_else(|| DataError::Dataset(format!("frame {g} is not in the dataset")))
            })
            .collect::<Result<_, _>>()?;
        let read = refs
            .par_iter()
            .map(|r| read_network_frame(&ds.image_path(*r)))
            .collect::<Result<Vec<_>, _>>()?;
        let (inputs, calibrated): (Vec<_>, Vec<_>) =
            read.into_iter().map(|f| (f.input, f.calibrated)).unzip();
        let calibrated: Option<Vec<_>> = calibrated.into_iter().collect();
        let source = stage.crop_source(calibrated.as_deref());
        crops_from_frames &= matches!(source, CropSource::Calibrated(_));
        let preds = body.predict_images(&inputs);
        let wrists: Vec<[Joint; 2]> = preds.iter().map(|p| WRISTS.map(|w| p.joints[w])).collect();
        let hands = if oracle {
            let keypoints: Vec<[[Pixel; HAND_JOINTS]; 2]> = refs
                .iter()
                .map(|r| {
                    let l = ds.labels(r.sequence);
                    [&l.left_hand_uv, &l.right_hand_uv].map(|uv| keypoints_at(uv, r.frame))
                })
                .collect();
            stage.run_with_keypoints(&inputs, source, &wrists, &keypoints)
        } else {
            stage.run(&inputs, source, &wrists)
        }
        .map_err(|e| DataError::Dataset(e.to_string()))?;
        for (r, frame) in refs.iter().zip(&hands) {
            let labels = ds.labels(r.sequence);
            for (h, (gt, vis, uv)) in [
                (
                    &labels.left_hand,
                    &labels.left_hand_visible,
                    &labels.left_hand_uv,
                ),
                (
                    &labels.right_hand,
                    &labels.right_hand_visible,
                    &labels.right_hand_uv,
                ),
            ]
            .into_iter()
            .enumerate()
            {
                let row = vis.row(r.frame).to_vec();
                let labelled = in_view(&row);
                flags.add(&frame[h], row.iter().filter(|&&v| v > 0.5).count());
                let truth: Vec<Joint> = (0..HAND_JOINTS)
                    .map(|j| {
                        Joint::new(
                            f64::from(gt[[r.frame, j, 0]]),
                            f64::from(gt[[r.frame, j, 1]]),
                            f64::from(gt[[r.frame, j, 2]]),
                        )
                    })
                    .collect();
                let nearest = truth.iter().map(|j| j.norm()).fold(f64::INFINITY, f64::min);
                let group = distance_group(nearest);
                by_distance[group].1 += 1;
                by_distance[group].2 += usize::from((frame[h].in_view > 0.5) == labelled);
                if !labelled {
                    continue;
                }
                if let Some(p) = frame[h].handedness {
                    sides[h].0 += 1;
                    sides[h].1 += f64::from(p);
                    sides[h].2 += usize::from(p > 0.5);
                }
                let mut one = Sums::default();
                score(&frame[h], &truth, &mut one, &mut unc, &mut err);
                sums[h].add(&one);
                by_distance[group].0.add(&one);
                by_source
                    .entry(source_name(ds.hand_source(r.sequence, h)))
                    .or_default()
                    .add(&one);
                if let (Some(c), Some(t)) = (
                    frame[h].crop.as_ref(),
                    HandBox::from_keypoints(&keypoints_at(uv, r.frame), HAND_BOX_ENLARGE),
                ) {
                    if t.size > 0.0 {
                        boxes.push((c.hand_box, t));
                    }
                }
            }
        }
        done += chunk.len();
        progress(done);
    }
    let mut all = sums[0].clone();
    all.add(&sums[1]);
    let handedness = (stage.uses_mediapipe()).then(|| {
        sides.map(|(n, p, right)| HandednessScores {
            hands: n,
            mean_side_probability: p / n.max(1) as f64,
            correct: right as f64 / n.max(1) as f64,
        })
    });
    Ok(StageEvaluation {
        handedness,
        crops_from_frames,
        by_hand_source: by_source
            .into_iter()
            .map(|(source, s)| SourceScores {
                source,
                scores: s.scores(),
            })
            .collect(),
        by_camera_distance: by_distance
            .iter()
            .enumerate()
            .map(|(g, (sums, hands, right))| DistanceScores {
                min_m: if g == 0 {
                    0.0
                } else {
                    CAMERA_DISTANCE_GROUPS_M[g - 1]
                },
                max_m: CAMERA_DISTANCE_GROUPS_M.get(g).copied(),
                scores: sums.scores(),
                all_hands: *hands,
                in_view_right: *right as f64 / (*hands).max(1) as f64,
            })
            .collect(),
        frames: frames.len(),
        left: sums[0].scores(),
        right: sums[1].scores(),
        all: all.scores(),
        uncertainty_spearman: spearman(&unc, &err),
        crop_boxes: box_scores(&boxes),
        in_view: flags.scores(),
    })
}

fn score(
    pred: &HandPrediction,
    truth: &[Joint],
    sums: &mut Sums,
    unc: &mut Vec<f64>,
    err: &mut Vec<f64>,
) {
    let root = sums.add_hand(&pred.local, &pred.joints, truth);
    unc.extend(pred.uncertainty[1..].iter().map(|&u| f64::from(u)));
    err.extend_from_slice(&root[1..]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_distance_groups_split_at_15_and_30_cm() {
        assert_eq!(distance_group(0.0), 0);
        assert_eq!(distance_group(0.149), 0);
        assert_eq!(distance_group(0.15), 1);
        assert_eq!(distance_group(0.299), 1);
        assert_eq!(distance_group(0.3), 2);
        assert_eq!(distance_group(f64::INFINITY), 2);
    }

    fn hand(local: [Joint; 21], wrist: Joint) -> HandPrediction {
        HandPrediction {
            keypoints: [Pixel::zeros(); 21],
            keypoint_spread_px: [0.0; 21],
            in_view: 1.0,
            in_view_detector: 1.0,
            in_view_crop: None,
            handedness: None,
            crop: None,
            local,
            joints: local.map(|l| l + wrist),
            uncertainty: [0.5; 21],
        }
    }

    #[test]
    fn scores_separate_the_wrist_error_from_the_hands_own() {
        // The true hand: joints along x, 1 cm apart, wrist at (0, 0, 0.5).
        let wrist = Joint::new(0.0, 0.0, 0.5);
        let truth: Vec<Joint> = (0..21)
            .map(|j| wrist + Joint::new(0.01 * j as f64, 0.0, 0.0))
            .collect();
        let local: [Joint; 21] = std::array::from_fn(|j| truth[j] - truth[0]);
        // A perfect hand attached at a body wrist 3 cm off.
        let p = hand(local, wrist + Joint::new(0.0, 0.03, 0.0));
        let (mut s, mut u, mut e) = (Sums::default(), Vec::new(), Vec::new());
        score(&p, &truth, &mut s, &mut u, &mut e);
        let r = s.scores();
        assert!(r.mpjpe_mm.abs() < 1e-9 && r.pa_mpjpe_mm.abs() < 1e-6);
        assert!((r.absolute_mpjpe_mm - 30.0).abs() < 1e-9);
        // Every joint but the wrist shifted 2 cm along z: root-aligned 20 mm over the 20
        // joints, the reference's mean over 21 is 20·20/21; Procrustes moves the whole hand and
        // leaves less.
        let mut longer = local;
        for l in longer.iter_mut().skip(1) {
            *l += Joint::new(0.0, 0.0, 0.02);
        }
        let (mut s, mut u, mut e) = (Sums::default(), Vec::new(), Vec::new());
        score(&hand(longer, wrist), &truth, &mut s, &mut u, &mut e);
        let r = s.scores();
        assert!((r.mpjpe_mm - 20.0).abs() < 1e-9);
        assert!((r.mpjpe_reference_mm - 20.0 * 20.0 / 21.0).abs() < 1e-9);
        assert!(r.pa_mpjpe_mm < r.mpjpe_mm);
        assert_eq!(e.len(), 20);
    }

    #[test]
    fn box_scores_measure_size_ratios_and_centre_offsets_in_true_sides() {
        let b = |x: f64, y: f64, size: f64| HandBox {
            centre: Pixel::new(x, y),
            size,
        };
        // True boxes of side 100; crops: one exact, one half the size, one twice the size,
        // one exact in size but 30 px to the right.
        let pairs = [
            (b(500.0, 400.0, 100.0), b(500.0, 400.0, 100.0)),
            (b(500.0, 400.0, 50.0), b(500.0, 400.0, 100.0)),
            (b(500.0, 400.0, 200.0), b(500.0, 400.0, 100.0)),
            (b(530.0, 400.0, 100.0), b(500.0, 400.0, 100.0)),
        ];
        let s = box_scores(&pairs).unwrap();
        assert_eq!(s.hands, 4);
        // log ratios 0, −ln 2, ln 2, 0: median 0, ratio 1; deviations 0, ln 2, ln 2, 0: MAD ln 2 / 2.
        assert!((s.size_ratio_median - 1.0).abs() < 1e-12);
        assert!((s.log_size_ratio_sd - 1.4826 * 2f64.ln() / 2.0).abs() < 1e-12);
        // Offsets (x, y) pooled: seven 0 and one 0.3: MAD 0.
        assert_eq!(s.centre_offset_sd, 0.0);
        // Distances 0, 0, 0, 0.3: median 0.
        assert_eq!(s.centre_distance_median, 0.0);
        // Close: the exact one only (0.3 sides is too far, half and double too different).
        assert!((s.close_share - 0.25).abs() < 1e-12);
        assert!(box_scores(&[]).is_none());
    }
}
