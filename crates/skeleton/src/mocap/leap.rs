//! Leap Motion hand-tracking CSVs (leapjs-playback takes, ../shared/data/hands/leap).
//!
//! One row per hand per frame: `frame, timestamp_us, hand_type (left|right), palm_x/y/z`, then for
//! each finger (thumb, index, middle, ring, pinky) the points `carp, mcp, pip, dip, tip` as xyz in
//! millimetres (Leap frame: y up, origin at the device). Mapping to the 21-joint MANO hand:
//! - wrist ([`LeapWrist::Metacarpal`], the default): behind the middle knuckle, towards the mean
//!   of the `carp` points where the take has them, else towards the palm point, at
//!   [`WRIST_TO_KNUCKLE`] × the middle finger's length. (The older `2·palm − middle_mcp`,
//!   [`LeapWrist::PalmDoubled`], assumed the palm point halfway between wrist and knuckle;
//!   Leap's lies 20–22 mm from the knuckle in most takes, which put the wrist only about 42 mm
//!   behind it.)
//! - each finger: `mcp, pip, dip, tip` (for the thumb Leap's `mcp` is the CMC region, so the
//!   thumb's four joints are CMC, MCP, IP, tip as MANO's thumb1..3 + tip).

use std::path::Path;

use super::{read_text, MocapError};
use crate::joints::HAND_JOINTS;
use crate::Joint;

/// Which hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    Left,
    Right,
}

/// One tracked hand in one frame, MANO order, metres in the Leap frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LeapHand {
    /// Leap frame id.
    pub frame: u64,
    /// Capture time, microseconds.
    pub timestamp_us: u64,
    pub side: Side,
    pub joints: [Joint; HAND_JOINTS],
}

/// A whole take.
#[derive(Debug, Clone, PartialEq)]
pub struct LeapTake {
    pub source: String,
    /// Rows in file order.
    pub hands: Vec<LeapHand>,
}

const FINGERS: [&str; 5] = ["thumb", "index", "middle", "ring", "pinky"];

/// Distance from the middle knuckle (MCP) back to the wrist, in lengths of the middle finger
/// (MCP → tip): the middle metacarpal and the carpal row together. 0.88 is the procedural hand's
/// proportion (egomocap-synth `hand`: knuckle at 0.45, finger 0.51 of the hand length), so that
/// recorded and procedural hands share one palm; the take with carpal points
/// (pinch-57fps.csv) has its metacarpal alone at 0.77.
pub const WRIST_TO_KNUCKLE: f64 = 0.88;

/// The middle finger's length, knuckle (MCP) → tip, of 21 MANO-order joints (metres).
pub fn middle_finger_length(joints: &[Joint; HAND_JOINTS]) -> f64 {
    (10..13).map(|k| (joints[k] - joints[k - 1]).norm()).sum()
}

/// Where a take's wrist is put (the CSVs have none).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LeapWrist {
    /// [`WRIST_TO_KNUCKLE`] × the middle finger behind the middle knuckle, towards the carpal
    /// points (or the palm point where the take has none).
    #[default]
    Metacarpal,
    /// The mean of the carpal points, else `2·palm − middle_mcp`: the placement of datasets
    /// rendered before 2026-12-21, kept to reproduce them.
    PalmDoubled,
}

impl LeapTake {
    /// Reads a take, the wrist placed as [`LeapWrist::Metacarpal`].
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, MocapError> {
        Self::from_path_with(path, LeapWrist::default())
    }

    /// Reads a take with the given wrist placement.
    pub fn from_path_with(path: impl AsRef<Path>, wrist: LeapWrist) -> Result<Self, MocapError> {
        let path = path.as_ref();
        Self::parse_with(path, &read_text(path)?, wrist)
    }

    /// Parses CSV text (wrist as [`LeapWrist::Metacarpal`]); `path` only names the source in
    /// errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self, MocapError> {
        Self::parse_with(path, text, LeapWrist::default())
    }

    /// Parses CSV text with the given wrist placement.
    pub fn parse_with(path: &Path, text: &str, wrist: LeapWrist) -> Result<Self, MocapError> {
        let mut lines = text.lines().enumerate();
        let (_, header) = lines
            .next()
            .ok_or_else(|| MocapError::new(path, Some(1), "empty file"))?;
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let col = |name: &str| -> Result<usize, MocapError> {
            cols.iter()
                .position(|c| *c == name)
                .ok_or_else(|| MocapError::new(path, Some(1), format!("no column {name:?}")))
        };
        let frame_c = col("frame")?;
        let time_c = col("timestamp_us")?;
        let side_c = col("hand_type")?;
        let xyz = |name: &str| -> Result<[usize; 3], MocapError> {
            Ok([
                col(&format!("{name}_x"))?,
                col(&format!("{name}_y"))?,
                col(&format!("{name}_z"))?,
            ])
        };
        let palm = xyz("palm")?;
        let mut finger_cols = Vec::new();
        for f in FINGERS {
            let mut pts = Vec::new();
            for p in ["carp", "mcp", "pip", "dip", "tip"] {
                pts.push(xyz(&format!("{f}_{p}"))?);
            }
            finger_cols.push(pts);
        }
        let mut hands = Vec::new();
        for (i, line) in lines {
            let ln = i + 1;
            if line.trim().is_empty() {
                continue;
            }
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            let err = |m: String| MocapError::new(path, Some(ln), m);
            let get = |c: usize| -> Option<f64> {
                cells
                    .get(c)
                    .and_then(|s| s.parse::<f64>().ok())
                    .filter(|v| v.is_finite())
            };
            let point = |c: [usize; 3]| -> Option<Joint> {
                Some(Joint::new(get(c[0])?, get(c[1])?, get(c[2])?) * 0.001)
            };
            let side = match cells.get(side_c).copied() {
                Some("left") => Side::Left,
                Some("right") => Side::Right,
                other => {
                    return Err(err(format!(
                        "hand_type {other:?} is neither left nor right"
                    )))
                }
            };
            let frame = cells
                .get(frame_c)
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| err("bad frame".into()))?;
            let timestamp_us = cells
                .get(time_c)
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| err("bad timestamp_us".into()))?;
            let palm_p = point(palm).ok_or_else(|| err("missing palm position".into()))?;
            let mut joints = [Joint::zeros(); HAND_JOINTS];
            let mut carps = Vec::new();
            for (f, pts) in finger_cols.iter().enumerate() {
                if let Some(c) = point(pts[0]) {
                    carps.push(c);
                }
                for k in 0..4 {
                    joints[1 + 4 * f + k] = point(pts[1 + k]).ok_or_else(|| {
                        err(format!(
                            "missing {}_{}",
                            FINGERS[f],
                            ["mcp", "pip", "dip", "tip"][k]
                        ))
                    })?;
                }
            }
            let carp_mean =
                (!carps.is_empty()).then(|| carps.iter().sum::<Joint>() / carps.len() as f64);
            joints[0] = match (wrist, carp_mean) {
                (LeapWrist::PalmDoubled, Some(c)) => c,
                (LeapWrist::PalmDoubled, None) => palm_p * 2.0 - joints[9],
                (LeapWrist::Metacarpal, towards) => {
                    let knuckle = joints[9];
                    let back = (towards.unwrap_or(palm_p) - knuckle)
                        .try_normalize(1e-9)
                        .ok_or_else(|| {
                            err("the palm (or carpal) point is at the middle knuckle: no direction for the wrist".into())
                        })?;
                    knuckle + back * (WRIST_TO_KNUCKLE * middle_finger_length(&joints))
                }
            };
            hands.push(LeapHand {
                frame,
                timestamp_us,
                side,
                joints,
            });
        }
        if hands.is_empty() {
            return Err(MocapError::new(path, None, "no hand rows"));
        }
        Ok(LeapTake {
            source: format!("{} (Leap Motion)", path.display()),
            hands,
        })
    }

    /// The frames of one hand, in order.
    pub fn side(&self, side: Side) -> Vec<&LeapHand> {
        self.hands.iter().filter(|h| h.side == side).collect()
    }

    /// Frame rate of one hand's rows, from the median timestamp step; `None` with fewer than 2 rows.
    pub fn fps(&self, side: Side) -> Option<f64> {
        let rows = self.side(side);
        let mut steps: Vec<f64> = rows
            .windows(2)
            .map(|w| w[1].timestamp_us as f64 - w[0].timestamp_us as f64)
            .filter(|d| *d > 0.0)
            .collect();
        if steps.is_empty() {
            return None;
        }
        steps.sort_by(f64::total_cmp);
        Some(1e6 / steps[steps.len() / 2])
    }
}
