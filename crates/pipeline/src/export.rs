//! Pose files as files other tools open (docs/export.md): a BVH skeleton with rotations
//! (`egomocap_skeleton::mocap::bvh_export`), a CSV row per frame, or JSON. Coordinates are
//! metres; the axes are the pose file's camera frame (x right, y down, z forward) or, with
//! [`Axes::YUp`] and always in a BVH, x the wearer's left, y up, z forward.

use std::path::Path;

use egomocap_nets::posefile::Poses;
use egomocap_skeleton::joints::{BODY_NAMES, HAND_NAMES, WHOLE_BODY_JOINTS};
use egomocap_skeleton::mocap::bvh_export::{
    self, BvhExport, ExportError, ExportOptions, LengthUnit,
};
use egomocap_skeleton::Joint;
use ndarray::{Array2, Array3};

use crate::error::{bad_input, PipelineError};

/// The rate assumed for a pose file that records none (the motion prior's, as the refinement
/// assumes).
pub const DEFAULT_FPS: f64 = 30.0;

/// The JSON schema's name and version (docs/export.md).
pub const JSON_FORMAT: &str = "egomocap-poses";
pub const JSON_VERSION: u32 = 1;

/// The axes coordinates are written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axes {
    /// The camera frame: x right, y down, z forward.
    Camera,
    /// x the wearer's left, y up, z forward: `(−x, −y, z)` of the camera frame.
    YUp,
}

fn joint(a: &Array3<f32>, f: usize, j: usize) -> Joint {
    Joint::new(
        f64::from(a[[f, j, 0]]),
        f64::from(a[[f, j, 1]]),
        f64::from(a[[f, j, 2]]),
    )
}

/// The pose file's body (and with `hands` both hands, left then right) fitted with a BVH
/// skeleton of constant bone lengths at `fps` frames/s, in `unit`; an unusable frame is
/// refused naming `source` and the frame.
pub fn bvh(
    poses: &Poses,
    hands: Option<(&Array3<f32>, &Array3<f32>)>,
    fps: f64,
    unit: LengthUnit,
    source: &Path,
) -> Result<BvhExport, PipelineError> {
    let options = ExportOptions {
        unit,
        ..ExportOptions::camera_frame(fps)
    };
    let f = poses.frames();
    match hands {
        Some((l, r)) => {
            let whole: Vec<[Joint; WHOLE_BODY_JOINTS]> = (0..f)
                .map(|i| {
                    std::array::from_fn(|j| match j {
                        0..15 => joint(&poses.body, i, j),
                        15..36 => joint(l, i, j - 15),
                        _ => joint(r, i, j - 36),
                    })
                })
                .collect();
            bvh_export::fit(&whole, &options)
        }
        None => {
            let body: Vec<[Joint; 15]> = (0..f)
                .map(|i| std::array::from_fn(|j| joint(&poses.body, i, j)))
                .collect();
            bvh_export::fit_body(&body, &options)
        }
    }
    .map_err(|e| match &e {
        ExportError::Frame { frame, .. } => bad_input!(
            "{}: {e} (frame {frame} is {:?})",
            source.display(),
            poses.frames.get(*frame).map_or("?", String::as_str)
        ),
        _ => bad_input!("{}: {e}", source.display()),
    })
}

/// A coordinate in the chosen axes: the camera frame's, or `(−x, −y, z)` for y-up.
fn axis(v: f32, c: usize, axes: Axes) -> f32 {
    match (axes, c) {
        (Axes::YUp, 0 | 1) => -v,
        _ => v,
    }
}

/// The named parts a CSV or JSON holds: (part, joint names, joints, uncertainties).
type Part<'a> = (
    &'static str,
    &'static [&'static str],
    &'a Array3<f32>,
    Option<&'a Array2<f32>>,
);

fn parts(poses: &Poses, hands: bool) -> Vec<Part<'_>> {
    let mut v: Vec<Part<'_>> = vec![(
        "body",
        &BODY_NAMES,
        &poses.body,
        Some(&poses.body_uncertainty),
    )];
    if hands {
        for (name, h, u) in [
            ("left_hand", &poses.left_hand, &poses.left_hand_uncertainty),
            (
                "right_hand",
                &poses.right_hand,
                &poses.right_hand_uncertainty,
            ),
        ] {
            if let Some(h) = h {
                v.push((name, &HAND_NAMES, h, u.as_ref()));
            }
        }
    }
    v
}

/// The hands' in-view probabilities that are written (with their hands).
fn in_view(poses: &Poses, hands: bool) -> Vec<(&'static str, &ndarray::Array1<f32>)> {
    if !hands {
        return vec![];
    }
    [
        ("left_hand", &poses.left_hand, &poses.left_hand_in_view),
        ("right_hand", &poses.right_hand, &poses.right_hand_in_view),
    ]
    .into_iter()
    .filter(|(_, h, _)| h.is_some())
    .filter_map(|(n, _, v)| v.as_ref().map(|v| (n, v)))
    .collect()
}

/// A number as the CSV writes it: 6 decimals (a micrometre in metres), no negative zero.
fn num(v: f64) -> String {
    let s = format!("{v:.6}");
    if s.trim_start_matches('-')
        .bytes()
        .all(|b| b == b'0' || b == b'.')
    {
        "0.000000".into()
    } else {
        s
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180).
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The CSV (docs/export.md): a header row, then one row per frame: `frame`, `time_s`,
/// `image`, `frame_valid` (when the file flags unreadable frames), each joint's `x,y,z`
/// (`body.neck.x`, …, `left_hand.wrist.x`, …), each joint's uncertainty
/// (`body_uncertainty.neck`, …) and each hand's in-view probability. 6 decimals.
pub fn csv(poses: &Poses, hands: bool, fps: f64, axes: Axes) -> String {
    let parts = parts(poses, hands);
    let views = in_view(poses, hands);
    let flags = poses.frame_valid.is_some();
    let mut head: Vec<String> = ["frame", "time_s", "image"].map(String::from).to_vec();
    if flags {
        head.push("frame_valid".into());
    }
    for (part, names, _, _) in &parts {
        for n in *names {
            for c in ["x", "y", "z"] {
                head.push(format!("{part}.{n}.{c}"));
            }
        }
    }
    for (part, names, _, u) in &parts {
        if u.is_some() {
            head.extend(names.iter().map(|n| format!("{part}_uncertainty.{n}")));
        }
    }
    head.extend(views.iter().map(|(n, _)| format!("{n}_in_view")));
    let mut out = head.join(",");
    out.push('\n');
    for f in 0..poses.frames() {
        let mut row = vec![f.to_string(), num(f as f64 / fps), field(&poses.frames[f])];
        if flags {
            row.push(if poses.is_valid(f) { "1" } else { "0" }.into());
        }
        for (_, names, a, _) in &parts {
            for j in 0..names.len() {
                for c in 0..3 {
                    row.push(num(f64::from(axis(a[[f, j, c]], c, axes))));
                }
            }
        }
        for (_, names, _, u) in &parts {
            if let Some(u) = u {
                row.extend((0..names.len()).map(|j| num(f64::from(u[[f, j]]))));
            }
        }
        row.extend(views.iter().map(|(_, v)| num(f64::from(v[f]))));
        out += &row.join(",");
        out.push('\n');
    }
    out
}

/// A float32 as JSON: its shortest decimal form (so that reading it back as float32 gives the
/// same number), not the float64 it widens to.
fn jnum(v: f32) -> serde_json::Value {
    let shortest: f64 = v.to_string().parse().unwrap_or(f64::from(v));
    serde_json::Number::from_f64(shortest).map_or(serde_json::Value::Null, Into::into)
}

/// The JSON (docs/export.md, "JSON"): the schema's name and version, units, axes, rate,
/// joint names per part, and one object per frame.
pub fn json(
    poses: &Poses,
    hands: bool,
    fps: f64,
    fps_from: &str,
    axes: Axes,
    source: &Path,
) -> serde_json::Value {
    use serde_json::{json, Map, Value};
    let parts = parts(poses, hands);
    let views = in_view(poses, hands);
    let mut joints = Map::new();
    for (part, names, _, _) in &parts {
        joints.insert((*part).into(), json!(names));
    }
    let frames: Vec<Value> = (0..poses.frames())
        .map(|f| {
            let mut m = Map::new();
            m.insert("index".into(), json!(f));
            m.insert("time_s".into(), json!(f as f64 / fps));
            m.insert("image".into(), json!(poses.frames[f]));
            m.insert("valid".into(), json!(poses.is_valid(f)));
            for (part, names, a, u) in &parts {
                let xyz: Vec<Value> = (0..names.len())
                    .map(|j| {
                        Value::Array((0..3).map(|c| jnum(axis(a[[f, j, c]], c, axes))).collect())
                    })
                    .collect();
                m.insert((*part).into(), Value::Array(xyz));
                if let Some(u) = u {
                    let us: Vec<Value> = (0..names.len()).map(|j| jnum(u[[f, j]])).collect();
                    m.insert(format!("{part}_uncertainty"), Value::Array(us));
                }
            }
            for (n, v) in &views {
                m.insert(format!("{n}_in_view"), jnum(v[f]));
            }
            Value::Object(m)
        })
        .collect();
    json!({
        "format": JSON_FORMAT,
        "version": JSON_VERSION,
        "source": source.display().to_string(),
        "units": "metres",
        "axes": match axes { Axes::Camera => "camera", Axes::YUp => "y-up" },
        "axes_description": match axes {
            Axes::Camera => "x right, y down, z forward (the head-mounted camera's frame)",
            Axes::YUp => "x the wearer's left, y up, z forward: (-x, -y, z) of the camera frame",
        },
        "fps": fps,
        "fps_from": fps_from,
        "frame_count": poses.frames(),
        "joints": joints,
        "frames": frames,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_only_when_needed_and_numbers_have_six_decimals() {
        assert_eq!(field("000001.png"), "000001.png");
        assert_eq!(field("a,b.png"), "\"a,b.png\"");
        assert_eq!(field("say \"hi\".png"), "\"say \"\"hi\"\".png\"");
        assert_eq!(num(-0.0000001), "0.000000");
        assert_eq!(num(1.25), "1.250000");
        assert_eq!(num(-0.5), "-0.500000");
        assert_eq!(jnum(0.1), serde_json::json!(0.1));
    }
}
