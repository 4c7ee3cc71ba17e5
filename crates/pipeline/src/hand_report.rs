//! The hands' evaluations as text tables and JSON (`egomocap eval hands`): the hand-pose
//! network on rendered crops, the detector, and the whole stage. Errors in millimetres,
//! keypoints in pixels of the 1280×1024 calibrated image.

use egomocap_nets::hands::detector_train::DetectorEvaluation;
use egomocap_nets::hands::in_view_calibration::InViewCalibration;
use egomocap_nets::hands::train::HandPoseEvaluation;
use egomocap_skeleton::joints::HAND_NAMES;

use crate::evaluate::StageEvaluation;

/// The detector's evaluation as a table (`eval hands --part detector`): per hand the hands in
/// view, the keypoint error (calibrated pixels), the in-view flags; `calibration` is the
/// detector's in-view calibration, `secs` the time it took.
pub fn detector_table(
    e: &DetectorEvaluation,
    calibration: Option<&InViewCalibration>,
    secs: f64,
) -> String {
    let mut text = String::new();
    text += &format!(
        "hand detector on {} frames ({:.1} frames/s)\n",
        e.frames,
        e.frames as f64 / secs
    );
    text += "hand     in view   keypoint error px (mean / median hand)   in-view correct   missed   false alarms\n";
    for (name, h) in [("left", &e.left), ("right", &e.right), ("both", &e.all)] {
        text += &format!(
            "{name:<8} {:>7}   {:>16.1} / {:<20.1}   {:>14.1} %   {:>6}   {:>12}\n",
            h.in_view,
            h.keypoint_px,
            h.median_hand_px,
            100.0 * h.in_view_accuracy,
            h.missed,
            h.false_alarms
        );
    }
    text += "(pixels of the 1280×1024 calibrated image)\n";
    text += &match calibration {
        Some(c) => format!(
            "in-view probabilities calibrated on {}; Brier score {:.4}\n",
            c.fitted_on, e.all.in_view_brier
        ),
        None => format!(
            "in-view probabilities: the plain sigmoid (no calibration); Brier score {:.4}\n",
            e.all.in_view_brier
        ),
    };
    text += "in-view flag by visible joints (both hands; in view = 7 or more):";
    for b in &e.all.by_visible_joints {
        text += &format!(
            "  {}: {} hands, {:.0} % flagged",
            b.joints,
            b.hands,
            100.0 * b.flagged_in_view
        );
    }
    text += "\n\n";
    text
}

/// How the hands stage ran, for [`stage_table`]'s heading.
#[derive(Debug, Clone, Copy)]
pub struct StageRun {
    pub oracle_keypoints: bool,
    /// The crop boxes' enlargement.
    pub enlarge: f64,
    pub mediapipe: bool,
    /// The turn test, degrees (0: off).
    pub turn_test: f64,
    /// The second pass's enlargement, if any.
    pub recrop: Option<f64>,
    /// Seconds the stage took with the body network.
    pub secs: f64,
}

/// The whole hands stage's evaluation as a table (`eval hands --part stage`): the errors per
/// hand (mm), by finger motion and by distance from the camera, the uncertainty's ranking,
/// the crop boxes and the in-view flags.
pub fn stage_table(e: &StageEvaluation, run: &StageRun) -> String {
    let StageRun {
        oracle_keypoints,
        enlarge,
        mediapipe,
        turn_test,
        recrop,
        secs,
    } = *run;
    let mut text = String::new();
    text += &format!(
        "whole hands stage (body network, {}, boxes × {enlarge}, crops from the {}, {}{}{}) on {} frames, {secs:.0} s\n",
        if oracle_keypoints { "true 2D keypoints" } else { "detector" },
        if e.crops_from_frames { "1280×1024 frames" } else { "256² input" },
        if mediapipe { "MediaPipe's hand landmarks on its upright crops" } else { "hand pose" },
        match turn_test {
            t if t > 0.0 => format!(" averaged over turns of 0 and ±{t}°"),
            _ => String::new(),
        },
        match recrop {
            Some(f) => format!(
                ", then re-cut between the detected boxes and the projected hands × {f}"
            ),
            None => String::new(),
        },
        e.frames
    );
    text += "hand     in view   MPJPE root-aligned mm (20 joints / §6's 21)   PA-MPJPE mm   absolute MPJPE mm (at the body's wrists)\n";
    for (name, h) in [("left", &e.left), ("right", &e.right), ("both", &e.all)] {
        text += &format!(
            "{name:<8} {:>7}   {:>20.1} / {:<20.1}   {:>11.1}   {:>10.1}\n",
            h.hands,
            Mm(h.mpjpe_mm),
            Mm(h.mpjpe_reference_mm),
            Mm(h.pa_mpjpe_mm),
            Mm(h.absolute_mpjpe_mm),
        );
    }
    if e.by_hand_source.len() > 1 {
        text += "by finger motion (both hands):\n";
        for s in &e.by_hand_source {
            let h = &s.scores;
            text += &format!(
                "  {:<34} {:>5} hands   {:>6.1} / {:<6.1}   {:>11.1}   {:>10.1}\n",
                s.source,
                h.hands,
                Mm(h.mpjpe_mm),
                Mm(h.mpjpe_reference_mm),
                Mm(h.pa_mpjpe_mm),
                Mm(h.absolute_mpjpe_mm)
            );
        }
    }
    text += "by distance of the nearest joint from the camera (both hands; in-view flag over all hands):\n";
    for d in &e.by_camera_distance {
        let h = &d.scores;
        let range = match d.max_m {
            Some(top) => format!("{:.0}–{:.0} cm", 100.0 * d.min_m, 100.0 * top),
            None => format!("≥ {:.0} cm", 100.0 * d.min_m),
        };
        let right = match d.all_hands {
            0 => "—".to_string(),
            n => format!("{:.1} % of {n}", 100.0 * d.in_view_right),
        };
        text += &format!(
            "  {range:<34} {:>5} hands   {:>6.1} / {:<6.1}   {:>11.1}   {:>10.1}   in view right {right}\n",
            h.hands,
            Mm(h.mpjpe_mm),
            Mm(h.mpjpe_reference_mm),
            Mm(h.pa_mpjpe_mm),
            Mm(h.absolute_mpjpe_mm),
        );
    }
    if let Some(r) = e.uncertainty_spearman {
        text += &format!("hand uncertainty vs root-aligned error, Spearman: {r:.3}\n");
    }
    if let Some(sides) = &e.handedness {
        for (name, s) in ["left", "right"].iter().zip(sides) {
            text += &format!(
                "MediaPipe handedness, {name} hands in view: {} hands, mean probability of the true side {:.3}, {:.1} % called right\n",
                s.hands,
                s.mean_side_probability,
                100.0 * s.correct
            );
        }
    }
    text += &format!(
        "time per frame (whole stage with the body network, this machine): {:.0} ms\n",
        1000.0 * secs / e.frames.max(1) as f64
    );
    if let Some(b) = e.crop_boxes {
        text += &format!(
            "crop boxes against the true keypoints' boxes (× {}), {} hands: side × {:.2} (median; log-ratio sd {:.2}), centre {:.2} sides off (median; sd per axis {:.2}); {:.1} % within 20 % in side and 0.2 sides in centre\n",
            egomocap_geometry::HAND_BOX_ENLARGE,
            b.hands,
            b.size_ratio_median,
            b.log_size_ratio_sd,
            b.centre_distance_median,
            b.centre_offset_sd,
            100.0 * b.close_share
        );
    }
    let f = &e.in_view;
    let pct = |v: Option<f64>| v.map_or("—".into(), |v| format!("{:.1} %", 100.0 * v));
    text += &format!(
        "in-view flag right for {} of {} hands ({} labelled in view): detector {}, crop's presence head {}, mean of both {}\n",
        pct(Some(f.reported)),
        f.hands,
        f.labelled_in_view,
        pct(Some(f.detector)),
        pct(f.crop),
        pct(f.mean)
    );
    text += "flagged in view, by visible joints (label: ≥ 7):";
    for b in &f.by_visible_joints {
        text += &format!(
            "  {}–{}: {} hands, detector {}, crop {};",
            b.min_visible,
            b.max_visible,
            b.hands,
            pct(Some(b.detector_flagged)),
            pct(b.crop_flagged)
        );
    }
    text += "\n";
    text
}

/// The hand-pose network's evaluation on rendered crops as JSON (`secs`: the time it took).
pub fn pose_json(e: &HandPoseEvaluation, secs: f64) -> serde_json::Value {
    let side = |s: &egomocap_nets::hands::train::HandScores| {
        serde_json::json!({
            "crops": s.crops,
            "mpjpe_mm": s.mpjpe_mm,
            "pa_mpjpe_mm": s.pa_mpjpe_mm,
        })
    };
    serde_json::json!({
        "left": side(&e.left),
        "right": side(&e.right),
        "mpjpe_mm": e.all.mpjpe_mm,
        "pa_mpjpe_mm": e.all.pa_mpjpe_mm,
        "crops": e.all.crops,
        "per_joint_mm": HAND_NAMES.iter().zip(&e.per_joint_mm).map(|(n, v)| (n.to_string(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
        "uncertainty_spearman": e.uncertainty_spearman,
        "seconds": secs,
    })
}

/// The hand-pose network's evaluation on rendered crops as a table, millimetres.
pub fn pose_table(e: &HandPoseEvaluation) -> String {
    let mut s = String::new();
    s += "hand     crops   MPJPE (root-aligned) mm   PA-MPJPE mm\n";
    for (name, h) in [("left", &e.left), ("right", &e.right), ("both", &e.all)] {
        s += &format!(
            "{name:<8} {:>5}   {:>24.1}   {:>11.1}\n",
            h.crops, h.mpjpe_mm, h.pa_mpjpe_mm
        );
    }
    s += "per joint (mm):";
    for (n, v) in HAND_NAMES.iter().zip(&e.per_joint_mm).skip(1) {
        s += &format!(" {n} {v:.1}");
    }
    s += "\n";
    if let Some(r) = e.uncertainty_spearman {
        s += &format!("uncertainty (softmax spread) vs error, Spearman: {r:.3}\n");
    }
    s
}

/// Millimetres in a table: the number at the column's precision and width, or "—" for a
/// group without hands (whose mean is NaN).
pub struct Mm(pub f64);

impl std::fmt::Display for Mm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.is_finite() {
            std::fmt::Display::fmt(&self.0, f)
        } else {
            f.pad("—")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Mm;

    #[test]
    fn table_millimetres_keep_their_column_and_show_a_dash_for_no_hands() {
        assert_eq!(format!("[{:>6.1}]", Mm(14.64)), "[  14.6]");
        assert_eq!(format!("[{:<6.1}]", Mm(3.0)), "[3.0   ]");
        assert_eq!(format!("[{:>6.1}]", Mm(f64::NAN)), "[     —]");
        assert_eq!(format!("[{:<6.1}]", Mm(f64::NAN)), "[—     ]");
    }
}
