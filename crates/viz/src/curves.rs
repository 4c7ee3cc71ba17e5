//! Training runs' logs as loss curves (shared by the commands; this module imports none of
//! them): each run's training and validation values, runs trained in stages one after
//! another, several runs compared in one picture.

use std::path::{Path, PathBuf};

use egomocap_nets::train::read_log;
use image::{Rgb, RgbImage};

use crate::error::{bad_input, Result, VizError};

/// A training log that could not be read (not the input's fault: the run wrote it).
fn unreadable(e: impl std::fmt::Display) -> VizError {
    VizError::Failed(e.to_string())
}

/// Points `(step, value)` of a loss curve.
pub type Curve = Vec<(f64, f64)>;

/// What a run's log measures: it decides the curve's axis and names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogKind {
    /// Body or hand-pose network: millimetres.
    Millimetres,
    /// Hand detector: keypoint pixels.
    Detector,
    /// Motion prior: normalised loss.
    Prior,
}

impl LogKind {
    /// Title, axis and series names of its curve.
    pub fn text(self) -> CurveText<'static> {
        match self {
            LogKind::Millimetres => CurveText::MM,
            LogKind::Detector => CurveText {
                title: "hand detector training",
                y: "keypoint error, px at 1280×1024 (log scale)",
                train: "training error, per step",
                val: "validation error",
            },
            LogKind::Prior => CurveText {
                title: "motion prior training",
                y: "loss, normalised units (log scale)",
                train: "training loss, per step",
                val: "validation loss",
            },
        }
    }
}

/// Which network a millimetre log trained, from its run's `config.json` (a hand-pose
/// configuration has a crop size, the body network's an input).
pub fn mm_network(run: &std::path::Path) -> &'static str {
    // A log file kept apart from its run (a model card's `logs/stageN.jsonl`): the
    // configuration beside it or one folder up.
    let candidates: Vec<std::path::PathBuf> = if run.is_file() {
        run.ancestors()
            .skip(1)
            .take(2)
            .map(|d| d.join("config.json"))
            .collect()
    } else {
        vec![run.join("config.json")]
    };
    let config = candidates
        .iter()
        .find_map(|c| std::fs::read_to_string(c).ok())
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    match config {
        Some(c) if c.get("crop").is_some() => "hand-pose network training",
        Some(c) if c.get("input").is_some() => "body network training",
        _ => CurveText::MM.title,
    }
}

/// The loss curve of runs of one network trained one after the other ([`staged_log`]): its
/// title, the picture, and the last step.
pub fn staged_curve(runs: &[PathBuf]) -> Result<(String, RgbImage, f64)> {
    let (kind, train, val) = staged_log(runs)?;
    let text = kind.text();
    let network = match kind {
        LogKind::Millimetres => mm_network(&runs[0]),
        _ => text.title,
    };
    let title = match runs.len() {
        1 => network.to_string(),
        n => format!("{network} in {n} stages"),
    };
    let floor = if kind == LogKind::Prior { 1e-3 } else { 1.0 };
    let text = CurveText {
        title: &title,
        ..text
    };
    let img = loss_curve(&train, &val, floor, text);
    let steps = train.last().map_or(0.0, |p| p.0);
    Ok((title, img, steps))
}

/// One log's points: step, training value, validation value.
type LogPoints = Vec<(u64, Option<f64>, Option<f64>)>;

/// A run's log as curve points, and what it measures (the first kind whose training values
/// it has); `None` when it has no training values of any kind.
fn log_points(run: &std::path::Path) -> Result<Option<(LogKind, LogPoints)>> {
    let has_train = |p: &LogPoints| p.iter().any(|e| e.1.is_some());
    let mm: LogPoints = read_log(run)
        .map_err(unreadable)?
        .iter()
        .map(|e| (e.step, e.loss_mm, e.val_mpjpe_mm))
        .collect();
    if has_train(&mm) {
        return Ok(Some((LogKind::Millimetres, mm)));
    }
    if let Ok(log) = egomocap_nets::hands::detector_train::read_detector_log(run) {
        let px: LogPoints = log
            .iter()
            .map(|e| (e.step, e.keypoint_px, e.val_keypoint_px))
            .collect();
        if has_train(&px) {
            return Ok(Some((LogKind::Detector, px)));
        }
    }
    if let Ok(log) = egomocap_nets::prior::train::read_prior_log(run) {
        let loss: LogPoints = log.iter().map(|e| (e.step, e.loss, e.val_loss)).collect();
        if has_train(&loss) {
            return Ok(Some((LogKind::Prior, loss)));
        }
    }
    Ok(None)
}

/// The training and validation values `(step, value)` of runs of one kind trained one after
/// the other: each run's steps are shifted to follow the last step of the run before.
pub fn staged_log(runs: &[std::path::PathBuf]) -> Result<(LogKind, Curve, Curve)> {
    let (kind, logs) = logs_of_one_network(runs)?;
    let (mut train, mut val) = (Vec::new(), Vec::new());
    for (step, t, v) in one_after_another(&logs) {
        let at = step as f64;
        train.extend(t.map(|l| (at, l)));
        val.extend(v.map(|l| (at, l)));
    }
    Ok((kind, train, val))
}

/// The points of stages trained one after the other, each stage's steps shifted to follow
/// the last step of the one before.
fn one_after_another(stages: &[LogPoints]) -> LogPoints {
    let mut out = Vec::new();
    let mut offset = 0u64;
    for points in stages {
        out.extend(points.iter().map(|&(step, t, v)| (offset + step, t, v)));
        offset += points.iter().map(|e| e.0).max().unwrap_or(0);
    }
    out
}

/// One curve of `train curve --compare`: its name and its stages' logs. `arg` is a run
/// folder (or log file), named by itself, or `NAME=STAGE,STAGE,…`: a run trained in stages
/// (each a run folder or log file), drawn as one curve named NAME. An existing path is always
/// taken as it is.
fn compared_run(arg: &std::path::Path) -> Result<(String, Vec<std::path::PathBuf>)> {
    let named_by_itself = || {
        arg.file_name().map_or_else(
            || arg.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    let text = arg.to_string_lossy();
    // The last '=' separates, so that a name may hold one ("l=0.1"); the stages may not.
    match text.rsplit_once('=') {
        Some((name, stages)) if !arg.exists() => {
            if name.is_empty() {
                return Err(bad_input!("{text}: the curve's name before '=' is empty"));
            }
            let stages: Vec<std::path::PathBuf> = stages
                .split(',')
                .filter(|s| !s.is_empty())
                .map(std::path::PathBuf::from)
                .collect();
            if stages.is_empty() {
                return Err(bad_input!("{text}: no stages after '{name}='"));
            }
            Ok((name.to_string(), stages))
        }
        _ => Ok((named_by_itself(), vec![arg.to_path_buf()])),
    }
}

/// Every run's log points, and their kind: each log must have training values, and all of
/// one kind (a log that differs is named).
fn logs_of_one_network(runs: &[std::path::PathBuf]) -> Result<(LogKind, Vec<LogPoints>)> {
    let mut kind: Option<LogKind> = None;
    let mut logs = Vec::with_capacity(runs.len());
    for run in runs {
        let log = egomocap_nets::train::log_path(run);
        if !log.is_file() {
            return Err(bad_input!(
                "{}: not a training run (it has no log.jsonl) nor a log file",
                run.display()
            ));
        }
        let Some((k, points)) = log_points(run)? else {
            return Err(bad_input!(
                "{}: the log has no training losses (not a body, hand-pose, hand-detector or prior run)",
                log.display()
            ));
        };
        if let Some(first) = kind.filter(|first| *first != k) {
            return Err(bad_input!(
                "{}: a {k:?} log among {first:?} ones; the runs must all be of one network",
                log.display()
            ));
        }
        kind = Some(k);
        logs.push(points);
    }
    let kind = kind.ok_or_else(|| bad_input!("no run given"))?;
    Ok((kind, logs))
}

/// Several runs of one kind of network as one picture, for an ablation: each run's running
/// mean of its training loss (a line) and its validation values (dots) in a colour of its
/// own, named by the run's folder — or, for a run given as `NAME=STAGE,STAGE,…`, its stages
/// one after another, named NAME. Returns the picture's title and the picture.
pub fn compared_curves(runs: &[std::path::PathBuf]) -> Result<(String, RgbImage)> {
    use crate::chart::{Chart, Mark, Scale, Series};
    const COLOURS: [Rgb<u8>; 6] = [
        Rgb([30, 90, 200]),
        Rgb([220, 90, 20]),
        Rgb([40, 150, 60]),
        Rgb([150, 60, 170]),
        Rgb([120, 120, 120]),
        Rgb([200, 40, 90]),
    ];
    if runs.len() > COLOURS.len() {
        return Err(bad_input!(
            "--compare draws at most {} runs, got {}",
            COLOURS.len(),
            runs.len()
        ));
    }
    let compared: Vec<(String, Vec<std::path::PathBuf>)> = runs
        .iter()
        .map(|r| compared_run(r))
        .collect::<Result<_>>()?;
    let all_stages: Vec<std::path::PathBuf> = compared
        .iter()
        .flat_map(|(_, s)| s.iter().cloned())
        .collect();
    let (kind, stage_logs) = logs_of_one_network(&all_stages)?;
    let mut stage_logs = stage_logs.into_iter();
    let logs: Vec<LogPoints> = compared
        .iter()
        .map(|(_, stages)| {
            let mine: Vec<LogPoints> = stage_logs.by_ref().take(stages.len()).collect();
            one_after_another(&mine)
        })
        .collect();
    let text = kind.text();
    let train_name = text.train.trim_end_matches(", per step");
    // Per run: its labels, the running mean of its training values, its validation values.
    let mut drawn: Vec<(String, String, Curve, Curve)> = Vec::new();
    for ((name, _), points) in compared.iter().zip(&logs) {
        let train: Curve = points
            .iter()
            .filter_map(|&(s, t, _)| t.map(|l| (s as f64, l)))
            .collect();
        let val: Curve = points
            .iter()
            .filter_map(|&(s, _, v)| v.map(|l| (s as f64, l)))
            .collect();
        let (smooth, win) = running_mean(&train);
        let train_label = format!("{name}: {train_name}, running mean of {win} steps");
        let val_label = if val.is_empty() {
            String::new()
        } else {
            format!("{name}: {}", text.val)
        };
        drawn.push((train_label, val_label, smooth, val));
    }
    let network = match kind {
        LogKind::Millimetres => mm_network(&all_stages[0]),
        _ => text.title,
    };
    let title = format!("{network}: {} runs compared", runs.len());
    let series = drawn
        .iter()
        .zip(COLOURS)
        .flat_map(|((train_label, val_label, smooth, val), colour)| {
            [
                Series {
                    label: train_label,
                    points: smooth.clone(),
                    colour,
                    mark: Mark::Line,
                },
                Series {
                    label: val_label,
                    points: val.clone(),
                    colour,
                    mark: Mark::Dots,
                },
            ]
        })
        .collect();
    let img = Chart {
        title: &title,
        x_label: "step",
        y_label: text.y,
        y_scale: Scale::Log,
        log_floor: if kind == LogKind::Prior { 1e-3 } else { 1.0 },
        series,
    }
    .render();
    Ok((title, img))
}

/// The running mean of a curve over a window of a fiftieth of its points (at least one),
/// each mean placed at its window's last step; returns the means and the steps a window
/// spans (a log written every k-th step spans k times its points).
fn running_mean(points: &[(f64, f64)]) -> (Curve, usize) {
    let win = (points.len() / 50).max(1);
    let means = points
        .windows(win)
        .map(|ws| {
            let l = ws.iter().map(|p| p.1).sum::<f64>() / ws.len() as f64;
            (ws[ws.len() - 1].0, l)
        })
        .collect();
    let gap = match (points.first(), points.last()) {
        (Some(a), Some(b)) if points.len() > 1 => (b.0 - a.0) / (points.len() - 1) as f64,
        _ => 1.0,
    };
    (means, (win as f64 * gap).round().max(1.0) as usize)
}

/// The log of a body or hand-pose run (training loss and validation MPJPE, millimetres) as a
/// picture titled `title`.
pub fn mm_loss_curve(run: &Path, title: &str) -> Result<RgbImage> {
    let log = read_log(run).map_err(unreadable)?;
    let train: Vec<(f64, f64)> = log
        .iter()
        .filter_map(|e| e.loss_mm.map(|l| (e.step as f64, l)))
        .collect();
    let val: Vec<(f64, f64)> = log
        .iter()
        .filter_map(|e| e.val_mpjpe_mm.map(|l| (e.step as f64, l)))
        .collect();
    let text = CurveText {
        title,
        ..CurveText::MM
    };
    Ok(loss_curve(&train, &val, 1.0, text))
}

/// What a loss curve shows: its title, the y axis and the two series' names.
#[derive(Debug, Clone, Copy)]
pub struct CurveText<'a> {
    pub title: &'a str,
    pub y: &'a str,
    pub train: &'a str,
    pub val: &'a str,
}

impl CurveText<'static> {
    /// A body or hand-pose run, millimetres.
    pub const MM: CurveText<'static> = CurveText {
        title: "training",
        y: "mm (log scale)",
        train: "training loss, per step",
        val: "validation MPJPE",
    };
}

/// A loss-curve picture: training loss per step (grey, and its running mean in blue) and the
/// validation values (orange dots), on a log scale (values below `floor` drawn at it) against
/// steps, with labelled axes and a legend.
pub fn loss_curve(
    train: &[(f64, f64)],
    val: &[(f64, f64)],
    floor: f64,
    text: CurveText,
) -> RgbImage {
    use crate::chart::{Chart, Mark, Scale, Series};
    let (smooth, win) = running_mean(train);
    let mean_label = format!("running mean of {win} steps");
    Chart {
        title: text.title,
        x_label: "step",
        y_label: text.y,
        y_scale: Scale::Log,
        log_floor: floor,
        series: vec![
            Series {
                label: text.train,
                points: train.to_vec(),
                colour: Rgb([190, 190, 190]),
                mark: Mark::Line,
            },
            Series {
                label: &mean_label,
                points: smooth,
                colour: Rgb([30, 90, 200]),
                mark: Mark::Line,
            },
            Series {
                label: if val.is_empty() { "" } else { text.val },
                points: val.to_vec(),
                colour: Rgb([230, 120, 20]),
                mark: Mark::Dots,
            },
        ],
    }
    .render()
}

/// The log of a detector run: training keypoint error per step and the validation keypoint
/// error, calibrated pixels on a log scale.
pub fn detector_loss_curve(run: &Path) -> Result<RgbImage> {
    let log = egomocap_nets::hands::detector_train::read_detector_log(run).map_err(unreadable)?;
    let train: Vec<(f64, f64)> = log
        .iter()
        .filter_map(|e| e.keypoint_px.map(|v| (e.step as f64, v)))
        .collect();
    let val: Vec<(f64, f64)> = log
        .iter()
        .filter_map(|e| e.val_keypoint_px.map(|v| (e.step as f64, v)))
        .collect();
    Ok(loss_curve(&train, &val, 1.0, LogKind::Detector.text()))
}

/// The log of a prior run: training loss per step, validation loss dots.
pub fn prior_loss_curve(run: &Path) -> Result<RgbImage> {
    let log = egomocap_nets::prior::train::read_prior_log(run).map_err(unreadable)?;
    let train: Vec<(f64, f64)> = log
        .iter()
        .filter_map(|e| e.loss.map(|l| (e.step as f64, l)))
        .collect();
    let val: Vec<(f64, f64)> = log
        .iter()
        .filter_map(|e| e.val_loss.map(|l| (e.step as f64, l)))
        .collect();
    Ok(loss_curve(&train, &val, 1e-3, LogKind::Prior.text()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_running_mean_reports_the_steps_its_window_spans() {
        // 100 values logged every 10th step: windows of 2 values, 20 steps.
        let every_tenth: Vec<(f64, f64)> = (1..=100).map(|i| (10.0 * i as f64, i as f64)).collect();
        let (means, span) = running_mean(&every_tenth);
        assert_eq!(span, 20);
        assert_eq!(means.len(), 99);
        assert_eq!(means[0], (20.0, 1.5));
        // One value per step: the window is its own span.
        let each: Vec<(f64, f64)> = (1..=500).map(|i| (i as f64, 1.0)).collect();
        assert_eq!(running_mean(&each).1, 10);
    }

    #[test]
    fn compared_runs_get_a_colour_each_and_must_be_of_one_network() {
        let dir = tempfile::tempdir().unwrap();
        let run = |name: &str, text: String| {
            let r = dir.path().join(name);
            std::fs::create_dir_all(&r).unwrap();
            std::fs::write(r.join("log.jsonl"), text).unwrap();
            r
        };
        let body_log = |start: f64| {
            let mut t: String = (1..=100)
                .map(|s| {
                    format!(
                        "{{\"step\":{s},\"loss_mm\":{},\"elapsed_s\":1.0}}\n",
                        start / s as f64
                    )
                })
                .collect();
            t.push_str("{\"step\":100,\"val_mpjpe_mm\":90.0,\"elapsed_s\":2.0}\n");
            t
        };
        let (a, b) = (
            run("fisheye", body_log(400.0)),
            run("plain", body_log(300.0)),
        );
        let (title, img) = compared_curves(&[a.clone(), b]).unwrap();
        assert!(title.contains("2 runs compared"), "{title}");
        // Both runs are drawn, each in its own colour: the first two of the palette.
        let has = |c: [u8; 3]| img.pixels().any(|p| p.0 == c);
        assert!(has([30, 90, 200]) && has([220, 90, 20]));
        assert!(!has([40, 150, 60]), "a third colour for two runs");
        let c = run(
            "detector",
            "{\"step\":1,\"loss\":2.5,\"keypoint_px\":16.0,\"elapsed_s\":1.0}\n".into(),
        );
        let e = compared_curves(&[a.clone(), c]).unwrap_err().to_string();
        assert!(
            e.contains("detector/log.jsonl") && e.contains("one network"),
            "{e}"
        );
        let e = compared_curves(&vec![a; 7]).unwrap_err().to_string();
        assert!(e.contains("at most 6"), "{e}");
    }

    #[test]
    fn a_run_trained_in_stages_is_compared_as_one_curve_of_its_stages() {
        let dir = tempfile::tempdir().unwrap();
        let log = |steps: u64, loss: f64| -> String {
            (1..=steps)
                .map(|s| format!("{{\"step\":{s},\"loss_mm\":{loss},\"elapsed_s\":1.0}}\n"))
                .collect()
        };
        // A model card's layout: the configuration, and the stages' logs kept apart.
        let card = dir.path().join("card");
        std::fs::create_dir_all(card.join("logs")).unwrap();
        std::fs::write(card.join("config.json"), "{\"input\": 256}").unwrap();
        std::fs::write(card.join("logs/stage1.jsonl"), log(100, 300.0)).unwrap();
        std::fs::write(card.join("logs/stage2.jsonl"), log(50, 200.0)).unwrap();
        let other = dir.path().join("plain");
        std::fs::create_dir_all(&other).unwrap();
        std::fs::write(other.join("log.jsonl"), log(150, 250.0)).unwrap();
        let staged = format!(
            "fisheye={},{}",
            card.join("logs/stage1.jsonl").display(),
            card.join("logs/stage2.jsonl").display()
        );
        let (name, stages) = compared_run(std::path::Path::new(&staged)).unwrap();
        assert_eq!(name, "fisheye");
        assert_eq!(stages.len(), 2);
        // The last '=' separates: a name may hold one.
        let with_equals = format!("l=0.1 {staged}");
        let (name, _) = compared_run(std::path::Path::new(&with_equals)).unwrap();
        assert_eq!(name, "l=0.1 fisheye");
        let (name, stages) = compared_run(&other).unwrap();
        assert_eq!((name.as_str(), stages), ("plain", vec![other.clone()]));
        // Two curves, the network named from the configuration one folder above the logs.
        let (title, img) = compared_curves(&[staged.clone().into(), other.clone()]).unwrap();
        assert_eq!(title, "body network training: 2 runs compared");
        let has = |c: [u8; 3]| img.pixels().any(|p| p.0 == c);
        assert!(has([30, 90, 200]) && has([220, 90, 20]));
        assert!(!has([40, 150, 60]), "a stage drawn as a run of its own");
        // The second stage's steps follow the first's last.
        let points =
            |n: u64, v: f64| -> LogPoints { (1..=n).map(|s| (s, Some(v), None)).collect() };
        let both = one_after_another(&[points(100, 3.0), points(50, 2.0)]);
        assert_eq!(both.len(), 150);
        assert_eq!(both[99], (100, Some(3.0), None));
        assert_eq!(both[100], (101, Some(2.0), None));
        assert_eq!(both[149], (150, Some(2.0), None));
        // Bad specifications name what is wrong.
        let err = |spec: &str| compared_curves(&[spec.into()]).unwrap_err().to_string();
        assert!(
            err("=a").contains("name before '=' is empty"),
            "{}",
            err("=a")
        );
        assert!(err("x=").contains("no stages"), "{}", err("x="));
        let missing = dir.path().join("missing");
        let e = err(&format!("x={}", missing.display()));
        assert!(
            e.contains("missing") && e.contains("not a training run"),
            "{e}"
        );
    }

    #[test]
    fn staged_logs_follow_each_other_by_kind_and_a_log_without_losses_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b, c) = (
            dir.path().join("a"),
            dir.path().join("b"),
            dir.path().join("c"),
        );
        for (run, text) in [
            (
                &a,
                "{\"step\":1,\"loss_mm\":300.0,\"elapsed_s\":1.0}\n{\"step\":2,\"loss_mm\":250.0,\"elapsed_s\":2.0}\n{\"step\":2,\"val_mpjpe_mm\":260.0,\"elapsed_s\":3.0}\n",
            ),
            (
                &b,
                "{\"step\":1,\"loss_mm\":200.0,\"elapsed_s\":1.0}\n{\"step\":1,\"val_mpjpe_mm\":210.0,\"elapsed_s\":2.0}\n",
            ),
            (&c, "{\"step\":1,\"loss\":2.5,\"keypoint_px\":16.0,\"elapsed_s\":1.0}\n"),
        ] {
            std::fs::create_dir_all(run).unwrap();
            std::fs::write(run.join("log.jsonl"), text).unwrap();
        }
        let (kind, train, val) = staged_log(&[a.clone(), b]).unwrap();
        assert_eq!(kind, LogKind::Millimetres);
        assert_eq!(train, vec![(1.0, 300.0), (2.0, 250.0), (3.0, 200.0)]);
        assert_eq!(val, vec![(2.0, 260.0), (3.0, 210.0)]);
        // A detector log is drawn in pixels, but not as a stage of a body run.
        let (kind, train, _) = staged_log(std::slice::from_ref(&c)).unwrap();
        assert_eq!((kind, train), (LogKind::Detector, vec![(1.0, 16.0)]));
        let e = staged_log(&[a, c]).unwrap_err().to_string();
        assert!(
            e.contains("c/log.jsonl") && e.contains("one network"),
            "{e}"
        );
        // A log without any training value is refused by name.
        let d = dir.path().join("d");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("log.jsonl"), "{\"step\":1,\"elapsed_s\":1.0}\n").unwrap();
        let e = staged_log(&[d]).unwrap_err().to_string();
        assert!(
            e.contains("d/log.jsonl") && e.contains("no training losses"),
            "{e}"
        );
        // A folder without a log is not a run: bad input, named.
        let empty = dir.path().join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        let e = staged_log(std::slice::from_ref(&empty)).unwrap_err();
        assert!(e.is_bad_input());
        assert!(e.to_string().contains("empty: not a training run"), "{e}");
    }
}
