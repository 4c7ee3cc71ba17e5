//! egomocap's joint labels from the rig: body-15 (mo2cap2 order) and two hand-21 (MANO order),
//! in metres in egomocap's world.
//!
//! Joints chosen (bone heads unless said):
//! - neck = `neck01` head (the base of the neck, between the clavicles);
//! - shoulder = `upperarm01` head, elbow = `lowerarm01` head, wrist = `wrist` head;
//! - hip = `upperleg01` head, knee = `lowerleg01` head, ankle = `foot` head;
//! - foot (the ball) = the mean of the heads of the five toes' first bones `toe1-1` … `toe5-1`
//!   (the metatarsophalangeal joints);
//! - hand: wrist = `wrist` head; finger *k* (thumb = `finger1`, index = `finger2`, middle =
//!   `finger3`, ring = `finger4`, pinky = `finger5`) joints 1–3 = heads of `finger{k}-1` …
//!   `finger{k}-3`, tip = tail of `finger{k}-3`.
//!
//! Right is `.R` (x < 0 in MakeHuman's axes), left `.L`.
//!
//! World conversion: egomocap's world is metres, +Y up, floor at y = 0. MakeHuman's axes are
//! also right-handed with +Y up, so the axes are kept (the body faces +Z, its left is +X) and
//! `p_world = 0.1 · (x, y − ground_y, z)_mh`, with `ground_y` the sole height of the rest mesh
//! (its lowest skin vertex), so that a subject standing at rest has its soles on the floor.

use crate::error::{Error, Result};
use crate::rig::Rig;
use crate::skinning::PosedSkeleton;
use egomocap_skeleton::joints::{BODY_JOINTS, HAND_JOINTS};
use nalgebra::Vector3;

/// Where a label is on the posed skeleton.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LabelPoint {
    /// The head of a bone.
    Head(usize),
    /// The tail of a bone.
    Tail(usize),
    /// The mean of some bones' heads.
    MeanOfHeads(Vec<usize>),
}

/// The bones behind each label.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelMap {
    /// Body-15, mo2cap2 order ([`egomocap_skeleton::joints::BODY_NAMES`]).
    pub body: Vec<LabelPoint>,
    /// Left hand-21, MANO order ([`egomocap_skeleton::joints::HAND_NAMES`]).
    pub left_hand: Vec<LabelPoint>,
    /// Right hand-21.
    pub right_hand: Vec<LabelPoint>,
}

/// Labels in egomocap's world: metres, +Y up, floor at y = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Labels {
    /// Body-15, mo2cap2 order.
    pub body: [Vector3<f64>; BODY_JOINTS],
    /// Left hand-21, MANO order; joint 0 is body joint 6 (left wrist).
    pub left_hand: [Vector3<f64>; HAND_JOINTS],
    /// Right hand-21; joint 0 is body joint 3 (right wrist).
    pub right_hand: [Vector3<f64>; HAND_JOINTS],
}

/// A MakeHuman point (decimetres) in egomocap's world (metres, floor at y = 0, axes kept).
pub fn mh_to_world_m(p: Vector3<f64>, ground_y_dm: f64) -> Vector3<f64> {
    0.1 * Vector3::new(p.x, p.y - ground_y_dm, p.z)
}

impl LabelMap {
    /// Finds the label bones in `rig`.
    pub fn new(rig: &Rig) -> Result<LabelMap> {
        let bone = |name: String, what: &str| {
            rig.bone(&name).ok_or_else(|| Error::MissingBone {
                bone: name,
                what: what.to_string(),
            })
        };
        let head = |name: String, what: &str| bone(name, what).map(LabelPoint::Head);
        let body_side = |s: &str| -> Result<Vec<LabelPoint>> {
            Ok(vec![
                head(format!("upperarm01.{s}"), "the shoulder")?,
                head(format!("lowerarm01.{s}"), "the elbow")?,
                head(format!("wrist.{s}"), "the wrist")?,
            ])
        };
        let leg_side = |s: &str| -> Result<Vec<LabelPoint>> {
            let toes = (1..=5)
                .map(|k| bone(format!("toe{k}-1.{s}"), "the ball of the foot"))
                .collect::<Result<Vec<_>>>()?;
            Ok(vec![
                head(format!("upperleg01.{s}"), "the hip")?,
                head(format!("lowerleg01.{s}"), "the knee")?,
                head(format!("foot.{s}"), "the ankle")?,
                LabelPoint::MeanOfHeads(toes),
            ])
        };
        let hand = |s: &str| -> Result<Vec<LabelPoint>> {
            let mut h = vec![head(format!("wrist.{s}"), "the hand's wrist")?];
            for k in 1..=5 {
                for j in 1..=3 {
                    h.push(head(format!("finger{k}-{j}.{s}"), "a finger joint")?);
                }
                h.push(LabelPoint::Tail(bone(
                    format!("finger{k}-3.{s}"),
                    "a fingertip",
                )?));
            }
            Ok(h)
        };
        let mut body = vec![head("neck01".into(), "the neck")?];
        body.extend(body_side("R")?);
        body.extend(body_side("L")?);
        body.extend(leg_side("R")?);
        body.extend(leg_side("L")?);
        Ok(LabelMap {
            body,
            left_hand: hand("L")?,
            right_hand: hand("R")?,
        })
    }

    fn point(p: &LabelPoint, posed: &PosedSkeleton) -> Vector3<f64> {
        match p {
            LabelPoint::Head(b) => posed.heads[*b],
            LabelPoint::Tail(b) => posed.tails[*b],
            LabelPoint::MeanOfHeads(bs) => {
                bs.iter().map(|&b| posed.heads[b]).sum::<Vector3<f64>>() / bs.len() as f64
            }
        }
    }

    /// The labels of a posed skeleton (MakeHuman decimetres) in egomocap's world (metres, the
    /// floor at `ground_y_dm` in MakeHuman's Y).
    pub fn labels(&self, posed: &PosedSkeleton, ground_y_dm: f64) -> Labels {
        let w = |p: &LabelPoint| mh_to_world_m(Self::point(p, posed), ground_y_dm);
        Labels {
            body: std::array::from_fn(|i| w(&self.body[i])),
            left_hand: std::array::from_fn(|i| w(&self.left_hand[i])),
            right_hand: std::array::from_fn(|i| w(&self.right_hand[i])),
        }
    }
}
