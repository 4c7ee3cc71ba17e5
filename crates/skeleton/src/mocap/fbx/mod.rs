//! Binary FBX 7.x skeleton animation (7.4 with 32-bit node offsets, 7.5 with 64-bit ones).
//!
//! What is read: the `Model` objects of type `LimbNode`, `Limb` or `Root` (the bones; a `Null`
//! below a bone counts too), their parent links (`C "OO"` connections), their
//! `Properties70` (`Lcl Translation/Rotation/Scaling`, `PreRotation`, `PostRotation`,
//! `RotationOrder`, `RotationOffset`, `RotationPivot`, `ScalingOffset`, `ScalingPivot`, with the
//! `FbxNode` property template for what a model leaves out), and the animation curves on
//! `Lcl Translation/Rotation/Scaling` (`AnimationCurveNode` with `d|X d|Y d|Z`, each an
//! `AnimationCurve` of `KeyTime` ticks and `KeyValueFloat`, linked by `C "OP"`). Models above
//! the skeleton (Blender's armature object, a `Null`) are not joints but their transforms apply.
//!
//! Conventions:
//! - Local transform, as the FBX SDK documents it (column vectors):
//!   `T · Roff · Rp · Rpre · R · Rpost⁻¹ · Rp⁻¹ · Soff · Sp · S · Sp⁻¹`, world = parent's world
//!   · local. Angles are degrees. `RotationOrder` 0–5 = XYZ, XZY, YZX, YXZ, ZXY, ZYX, the first
//!   letter applied first (XYZ ⇒ `R = Rz·Ry·Rx`, the same as a BVH `Zrotation Yrotation
//!   Xrotation` joint); 6 (spheric XYZ) is read as XYZ. Pre- and post-rotations are always XYZ.
//!   `InheritType` is not honoured: scales compose as plain matrices, which is what every
//!   inherit type gives for the uniform scales these files have.
//! - Curves are sampled at the file's frame rate (`GlobalSettings` `TimeMode`, or
//!   `CustomFrameRate` for mode 14) from the earliest key to the latest, linearly between keys
//!   and holding the end values outside them; tangents and step flags are ignored, which is
//!   exact for the baked curves (a key every frame) that motion capture exports write.
//! - Only the first animation stack is read, and in it the first layer that animates a bone.
//! - Output world: Y up. The file's `UpAxis`, `FrontAxis` and `CoordAxis` (with signs) map to
//!   output Y, Z and X, so a Z-up file comes out Y-up.
//! - `rest` is the pose of the models' own (un-animated) property values, which exporters
//!   write as the skeleton's rest pose; `orientations` are relative to it, so in `rest` every
//!   joint's frame is the world frame, as [`JointMotion`] asks.
//! - Units: see [`FbxUnits`].

pub mod binary;

#[cfg(test)]
mod tests;

use std::collections::{HashMap, HashSet};
use std::path::Path;

use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};

use self::binary::{Document, Node, Property};
use super::bvh::guess_units;
use super::{axis_rotation, JointMotion, MocapError};
use crate::Joint;

/// FBX time unit: ticks per second.
pub const TICKS_PER_SECOND: f64 = 46_186_158_000.0;

/// Upper bound on frames × models sampled from one file (at most about 770 MB of output), so
/// that a damaged key time cannot ask for an unbounded motion; IsaacGym's 39 models at 120 fps
/// fit 29 minutes.
const MAX_SAMPLES: usize = 8 << 20;

/// How to turn FBX lengths into metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FbxUnits {
    /// Judge from the rest pose's height in skeleton units with [`guess_units`], as for BVH.
    /// The header's `UnitScaleFactor` is not trusted: DATA.md's IsaacGym files declare
    /// centimetres while their bones are CMU units under an armature scaled by 100.
    Auto,
    /// Trust the header: `UnitScaleFactor` centimetres per world unit.
    Declared,
    /// Metres per skeleton unit: the unit of the bones' own `Lcl Translation`, before any
    /// scale of the models above the skeleton (0.056444 for the IsaacGym CMU files).
    Scale(f64),
}

/// Reads an FBX file's skeleton animation; see the module documentation for what is read.
pub fn read_motion(path: impl AsRef<Path>, units: FbxUnits) -> Result<JointMotion, MocapError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path)
        .map_err(|e| MocapError::new(path, None, format!("cannot read: {e}")))?;
    parse_motion(path, &bytes, units)
}

/// Parses FBX bytes into a motion; `path` names the source in errors and in `source`.
pub fn parse_motion(path: &Path, bytes: &[u8], units: FbxUnits) -> Result<JointMotion, MocapError> {
    let doc = binary::parse(path, bytes)?;
    let scene = Scene::build(path, &doc)?;
    scene.motion(units)
}

fn err_at(path: &Path, offset: usize, message: impl std::fmt::Display) -> MocapError {
    MocapError::new(path, None, format!("byte {offset}: {message}"))
}

/// A `Properties70` block: name → (numeric values, offset of its `P` record).
#[derive(Debug, Clone, Default)]
struct Props(HashMap<String, (Vec<f64>, usize)>);

impl Props {
    fn read(node: Option<&Node>) -> Props {
        let mut out = Props::default();
        if let Some(p70) = node.and_then(|n| n.child("Properties70")) {
            out.merge(p70);
        }
        out
    }

    /// Adds the `P` records of a `Properties70` node, replacing earlier ones of the same name.
    fn merge(&mut self, p70: &Node) {
        for p in p70.children_named("P") {
            let Some(name) = p.properties.first().and_then(Property::as_str) else {
                continue;
            };
            // A `P` record is name, type, label, flags, then its values.
            let values = p.properties.iter().skip(4).filter_map(Property::as_f64);
            self.0
                .insert(name.to_string(), (values.collect(), p.offset));
        }
    }

    fn number(&self, name: &str) -> Option<f64> {
        self.0.get(name).and_then(|(v, _)| v.first().copied())
    }

    fn vec3(&self, path: &Path, name: &str, default: f64) -> Result<Vector3<f64>, MocapError> {
        match self.0.get(name) {
            None => Ok(Vector3::repeat(default)),
            Some((v, _)) if v.len() >= 3 && v[..3].iter().all(|x| x.is_finite()) => {
                Ok(Vector3::new(v[0], v[1], v[2]))
            }
            Some((v, at)) => Err(err_at(
                path,
                *at,
                format!("property {name:?}: expected 3 finite numbers, found {v:?}"),
            )),
        }
    }
}

/// The name of an object from its second property, `name\0\x01class`.
fn object_name(node: &Node) -> String {
    let full = node
        .properties
        .get(1)
        .and_then(Property::as_str)
        .unwrap_or("");
    full.split("\0\u{1}").next().unwrap_or("").to_string()
}

fn object_id(path: &Path, node: &Node) -> Result<i64, MocapError> {
    node.properties
        .first()
        .and_then(Property::as_i64)
        .ok_or_else(|| {
            err_at(
                path,
                node.offset,
                format!("{} without an integer id", node.name),
            )
        })
}

/// The static transform parameters of one model.
#[derive(Debug, Clone)]
struct Model {
    name: String,
    kind: String,
    offset: usize,
    parent: Option<usize>,
    /// `Lcl Translation`, `Lcl Rotation` (degrees), `Lcl Scaling`.
    trs: [Vector3<f64>; 3],
    rotation_offset: Vector3<f64>,
    rotation_pivot: Vector3<f64>,
    pre: Rotation3<f64>,
    post_inverse: Rotation3<f64>,
    scaling_offset: Vector3<f64>,
    scaling_pivot: Vector3<f64>,
    /// Axes of `Lcl Rotation` in the order applied (XYZ ⇒ [0, 1, 2]).
    order: [usize; 3],
    /// The animation of `trs`: per component, a curve index or a constant.
    anim: [Option<[Channel; 3]>; 3],
}

#[derive(Debug, Clone, Copy)]
enum Channel {
    Curve(usize),
    Constant(f64),
}

#[derive(Debug, Clone)]
struct Curve {
    times: Vec<i64>,
    values: Vec<f64>,
    default: f64,
}

impl Curve {
    /// The value at `t` ticks: linear between keys, the end values outside them.
    fn sample(&self, t: f64) -> f64 {
        let i = self.times.partition_point(|&k| k as f64 <= t);
        if self.times.is_empty() {
            self.default
        } else if i == 0 {
            self.values[0]
        } else if i == self.times.len() {
            self.values[i - 1]
        } else {
            let (t0, t1) = (self.times[i - 1] as f64, self.times[i] as f64);
            let a = (t - t0) / (t1 - t0);
            self.values[i - 1] + a * (self.values[i] - self.values[i - 1])
        }
    }
}

/// What of a file the motion needs.
#[derive(Debug)]
struct Scene<'a> {
    path: &'a Path,
    models: Vec<Model>,
    curves: Vec<Curve>,
    /// Models in an order where parents precede children.
    order: Vec<usize>,
    /// Output world from file world: rows are the file's coord, up and front axes.
    axes: Matrix3<f64>,
    /// `UnitScaleFactor`: centimetres per file unit.
    unit_cm: f64,
    fps: f64,
    /// Ticks between frames.
    period: f64,
}

/// Frames per second of a `TimeMode` value (FBX SDK `EMode`), `None` for custom (14) and
/// unknown modes.
fn time_mode_fps(mode: i64) -> Option<f64> {
    Some(match mode {
        1 => 120.0,
        2 => 100.0,
        3 => 60.0,
        4 => 50.0,
        5 => 48.0,
        6 | 7 => 30.0,
        8 | 9 => 30_000.0 / 1001.0,
        10 => 25.0,
        11 => 24.0,
        12 => 1000.0,
        13 => 24_000.0 / 1001.0,
        15 => 96.0,
        16 => 72.0,
        17 => 60_000.0 / 1001.0,
        18 => 120_000.0 / 1001.0,
        _ => return None,
    })
}

fn euler(order: [usize; 3], degrees: &Vector3<f64>) -> Rotation3<f64> {
    // The first axis of the order acts first on a column vector, so it stands rightmost.
    axis_rotation(order[2], degrees[order[2]])
        * axis_rotation(order[1], degrees[order[1]])
        * axis_rotation(order[0], degrees[order[0]])
}

fn translation(v: &Vector3<f64>) -> Matrix4<f64> {
    Matrix4::new_translation(v)
}

fn rotation(r: &Rotation3<f64>) -> Matrix4<f64> {
    r.to_homogeneous()
}

impl<'a> Scene<'a> {
    fn build(path: &'a Path, doc: &Document) -> Result<Scene<'a>, MocapError> {
        let objects = doc
            .node("Objects")
            .ok_or_else(|| MocapError::new(path, None, "no Objects section"))?;
        let settings = doc.node("GlobalSettings");
        let global = Props::read(settings);
        let settings_at = settings.map_or(0, |n| n.offset);

        let axes = axes(path, &global, settings_at)?;
        let unit_cm = global.number("UnitScaleFactor").unwrap_or(1.0);
        let mode = global.number("TimeMode").unwrap_or(0.0) as i64;
        let declared = match time_mode_fps(mode) {
            Some(f) => f,
            None => global.number("CustomFrameRate").unwrap_or(-1.0),
        };
        if !(declared.is_finite() && declared > 0.0 && declared <= 10_000.0) {
            return Err(err_at(
                path,
                settings_at,
                format!("GlobalSettings: TimeMode {mode} with CustomFrameRate {declared}: no usable frame rate"),
            ));
        }
        // Blender writes 30 fps as 30.0000304 (a single-precision ratio); keys are sampled at
        // that exact rate so they are hit, and the rate is reported as the whole number meant.
        let fps = if (declared - declared.round()).abs() < 1e-5 * declared {
            declared.round()
        } else {
            declared
        };

        // The `FbxNode` template's values stand for whatever a model leaves out.
        let mut template = Props::default();
        if let Some(defs) = doc.node("Definitions") {
            for t in defs.children_named("ObjectType") {
                if t.properties.first().and_then(Property::as_str) == Some("Model") {
                    for pt in t.children_named("PropertyTemplate") {
                        if let Some(p70) = pt.child("Properties70") {
                            template.merge(p70);
                        }
                    }
                }
            }
        }

        let mut models = Vec::new();
        let mut model_ids: HashMap<i64, usize> = HashMap::new();
        let mut curves = Vec::new();
        let mut curve_ids: HashMap<i64, usize> = HashMap::new();
        // Curve node id → (offset, d|X d|Y d|Z defaults).
        let mut curve_nodes: HashMap<i64, (usize, [f64; 3])> = HashMap::new();
        let mut layer_ids: HashSet<i64> = HashSet::new();
        // In file order: the first stack is the one read.
        let mut stack_ids: Vec<i64> = Vec::new();
        for node in &objects.children {
            match node.name.as_str() {
                "Model" => {
                    let id = object_id(path, node)?;
                    let mut props = template.clone();
                    if let Some(p70) = node.child("Properties70") {
                        props.merge(p70);
                    }
                    let order_code = props.number("RotationOrder").unwrap_or(0.0);
                    let order = match order_code as i64 {
                        0 | 6 => [0, 1, 2],
                        1 => [0, 2, 1],
                        2 => [1, 2, 0],
                        3 => [1, 0, 2],
                        4 => [2, 0, 1],
                        5 => [2, 1, 0],
                        _ => {
                            let at = props.0.get("RotationOrder").map_or(node.offset, |p| p.1);
                            return Err(err_at(
                                path,
                                at,
                                format!("RotationOrder {order_code}: expected 0–6"),
                            ));
                        }
                    };
                    let xyz = [0, 1, 2];
                    model_ids.insert(id, models.len());
                    models.push(Model {
                        name: object_name(node),
                        kind: node
                            .properties
                            .get(2)
                            .and_then(Property::as_str)
                            .unwrap_or("")
                            .to_string(),
                        offset: node.offset,
                        parent: None,
                        trs: [
                            props.vec3(path, "Lcl Translation", 0.0)?,
                            props.vec3(path, "Lcl Rotation", 0.0)?,
                            props.vec3(path, "Lcl Scaling", 1.0)?,
                        ],
                        rotation_offset: props.vec3(path, "RotationOffset", 0.0)?,
                        rotation_pivot: props.vec3(path, "RotationPivot", 0.0)?,
                        pre: euler(xyz, &props.vec3(path, "PreRotation", 0.0)?),
                        post_inverse: euler(xyz, &props.vec3(path, "PostRotation", 0.0)?).inverse(),
                        scaling_offset: props.vec3(path, "ScalingOffset", 0.0)?,
                        scaling_pivot: props.vec3(path, "ScalingPivot", 0.0)?,
                        order,
                        anim: [None; 3],
                    });
                }
                "AnimationCurve" => {
                    let id = object_id(path, node)?;
                    curve_ids.insert(id, curves.len());
                    curves.push(read_curve(path, node)?);
                }
                "AnimationCurveNode" => {
                    let id = object_id(path, node)?;
                    let p = Props::read(Some(node));
                    let d = ["d|X", "d|Y", "d|Z"].map(|c| p.number(c).unwrap_or(0.0));
                    curve_nodes.insert(id, (node.offset, d));
                }
                "AnimationLayer" => {
                    layer_ids.insert(object_id(path, node)?);
                }
                "AnimationStack" => stack_ids.push(object_id(path, node)?),
                _ => {}
            }
        }

        // Connections: parents of models, curves of curve nodes, curve nodes of model
        // properties, layers of curve nodes and stacks of layers.
        let mut node_curves: HashMap<i64, [Option<usize>; 3]> = HashMap::new();
        // (curve node, model, property 0–2), in file order.
        let mut bindings: Vec<(i64, usize, usize)> = Vec::new();
        let mut layer_of: HashMap<i64, i64> = HashMap::new();
        let mut layers_of_stack: HashMap<i64, Vec<i64>> = HashMap::new();
        if let Some(conns) = doc.node("Connections") {
            for c in conns.children_named("C") {
                let bad = || {
                    err_at(
                        path,
                        c.offset,
                        "connection C: expected a kind string and two integer ids",
                    )
                };
                let kind = c
                    .properties
                    .first()
                    .and_then(Property::as_str)
                    .ok_or_else(bad)?;
                let child = c
                    .properties
                    .get(1)
                    .and_then(Property::as_i64)
                    .ok_or_else(bad)?;
                let parent = c
                    .properties
                    .get(2)
                    .and_then(Property::as_i64)
                    .ok_or_else(bad)?;
                let prop = c.properties.get(3).and_then(Property::as_str);
                match (kind, prop) {
                    ("OO", _) => {
                        if let (Some(&m), Some(&p)) =
                            (model_ids.get(&child), model_ids.get(&parent))
                        {
                            if models[m].parent.is_none() && m != p {
                                models[m].parent = Some(p);
                            }
                        } else if curve_nodes.contains_key(&child) && layer_ids.contains(&parent) {
                            layer_of.entry(child).or_insert(parent);
                        } else if layer_ids.contains(&child) && stack_ids.first() == Some(&parent) {
                            layers_of_stack.entry(parent).or_default().push(child);
                        }
                    }
                    ("OP", Some(p)) => {
                        if let (Some(&k), true) =
                            (curve_ids.get(&child), curve_nodes.contains_key(&parent))
                        {
                            let axis = match p {
                                "d|X" => 0,
                                "d|Y" => 1,
                                "d|Z" => 2,
                                _ => continue,
                            };
                            node_curves.entry(parent).or_default()[axis] = Some(k);
                        } else if let (true, Some(&m)) =
                            (curve_nodes.contains_key(&child), model_ids.get(&parent))
                        {
                            let which = match p {
                                "Lcl Translation" => 0,
                                "Lcl Rotation" => 1,
                                "Lcl Scaling" => 2,
                                _ => continue,
                            };
                            bindings.push((child, m, which));
                        }
                    }
                    _ => {}
                }
            }
        }

        let order = topological(path, &models)?;
        let (_, carries) = joint_set(&models, &order);
        bindings.retain(|&(_, m, _)| carries[m]);

        // Keep one layer: the first of the first stack that animates a bone. Files without
        // stacks or layers keep every binding.
        let layered: Vec<i64> = stack_ids
            .first()
            .and_then(|s| layers_of_stack.get(s))
            .cloned()
            .unwrap_or_default();
        let animating: HashSet<i64> = bindings
            .iter()
            .filter_map(|(n, _, _)| layer_of.get(n).copied())
            .collect();
        if let Some(layer) = layered.iter().find(|l| animating.contains(l)) {
            bindings.retain(|(n, _, _)| layer_of.get(n) == Some(layer));
        }
        for &(cn, m, which) in &bindings {
            if models[m].anim[which].is_some() {
                continue;
            }
            let (_, defaults) = curve_nodes[&cn];
            let linked = node_curves.get(&cn).copied().unwrap_or_default();
            models[m].anim[which] = Some(std::array::from_fn(|axis| match linked[axis] {
                Some(k) if !curves[k].times.is_empty() => Channel::Curve(k),
                Some(k) => Channel::Constant(curves[k].default),
                None => Channel::Constant(defaults[axis]),
            }));
        }

        Ok(Scene {
            path,
            models,
            curves,
            order,
            axes,
            unit_cm,
            fps,
            period: TICKS_PER_SECOND / declared,
        })
    }

    /// The model's local matrix with `trs` replaced by the animated values at `t` (ticks), or
    /// the static ones for `None`.
    fn local(&self, m: &Model, t: Option<f64>) -> Matrix4<f64> {
        let trs: [Vector3<f64>; 3] = std::array::from_fn(|i| match (t, &m.anim[i]) {
            (Some(t), Some(ch)) => Vector3::from_fn(|axis, _| match ch[axis] {
                Channel::Curve(k) => self.curves[k].sample(t),
                Channel::Constant(v) => v,
            }),
            _ => m.trs[i],
        });
        let r = euler(m.order, &trs[1]);
        translation(&trs[0])
            * translation(&m.rotation_offset)
            * translation(&m.rotation_pivot)
            * rotation(&(m.pre * r * m.post_inverse))
            * translation(&-m.rotation_pivot)
            * translation(&m.scaling_offset)
            * translation(&m.scaling_pivot)
            * Matrix4::new_nonuniform_scaling(&trs[2])
            * translation(&-m.scaling_pivot)
    }

    fn world(&self, t: Option<f64>) -> Vec<Matrix4<f64>> {
        let mut w = vec![Matrix4::identity(); self.models.len()];
        for &m in &self.order {
            let local = self.local(&self.models[m], t);
            w[m] = match self.models[m].parent {
                Some(p) => w[p] * local,
                None => local,
            };
        }
        w
    }

    fn motion(&self, units: FbxUnits) -> Result<JointMotion, MocapError> {
        let (is_joint, _) = joint_set(&self.models, &self.order);
        let joints: Vec<usize> = self
            .order
            .iter()
            .copied()
            .filter(|&m| is_joint[m])
            .collect();
        if joints.is_empty() {
            return Err(MocapError::new(
                self.path,
                None,
                "no skeleton: no Model of type LimbNode, Limb or Root",
            ));
        }
        let index: HashMap<usize, usize> =
            joints.iter().enumerate().map(|(i, &m)| (m, i)).collect();
        let parents: Vec<Option<usize>> = joints
            .iter()
            .map(|&m| {
                let mut p = self.models[m].parent;
                while let Some(q) = p {
                    if let Some(&i) = index.get(&q) {
                        return Some(i);
                    }
                    p = self.models[q].parent;
                }
                None
            })
            .collect();

        // Key range over the curves that move a joint.
        let used: Vec<usize> = self
            .models
            .iter()
            .flat_map(|m| m.anim.iter().flatten().flatten())
            .filter_map(|c| match c {
                Channel::Curve(k) => Some(*k),
                Channel::Constant(_) => None,
            })
            .collect();
        let Some(first) = used.iter().map(|&k| self.curves[k].times[0]).min() else {
            return Err(MocapError::new(
                self.path,
                None,
                "no animation: no keyed curve moves a bone (a rest pose or a model file)",
            ));
        };
        let last = used
            .iter()
            .filter_map(|&k| self.curves[k].times.last().copied())
            .max()
            .unwrap_or(first);
        let span = (i128::from(last) - i128::from(first)) as f64;
        let frames = (span / self.period + 0.5).floor() + 1.0;
        if frames * self.models.len() as f64 > MAX_SAMPLES as f64 {
            return Err(MocapError::new(
                self.path,
                None,
                format!(
                    "keys span {:.1} s: {frames} frames × {} models is more than this reader's \
                     limit of {MAX_SAMPLES} samples",
                    span / TICKS_PER_SECOND,
                    self.models.len()
                ),
            ));
        }
        let frames = frames as usize;

        let rest_world = self.world(None);
        // The skeleton's own unit: the scale of whatever carries the first root bone.
        let carrier = self.models[joints[0]]
            .parent
            .map_or(Matrix4::identity(), |p| rest_world[p]);
        let k = carrier.fixed_view::<3, 3>(0, 0).determinant().abs().cbrt();
        if !(k.is_finite() && k > 0.0) {
            return Err(err_at(
                self.path,
                self.models[joints[0]].offset,
                format!("the skeleton's parent has a degenerate scale ({k})"),
            ));
        }
        let position = |w: &Matrix4<f64>| self.axes * Vector3::new(w[(0, 3)], w[(1, 3)], w[(2, 3)]);
        let rest_file: Vec<Joint> = joints.iter().map(|&m| position(&rest_world[m])).collect();
        let metres_per_world = match units {
            FbxUnits::Declared => self.unit_cm / 100.0,
            FbxUnits::Scale(s) => s / k,
            FbxUnits::Auto => {
                // The stored pose need not stand (85_04.fbx keeps a crouch from its break
                // dance, which by its height reads as inches), nor need the first frame, so
                // the taller of the two is the height that `guess_units` judges.
                let first_world = self.world(Some(first as f64));
                let first_frame: Vec<Joint> =
                    joints.iter().map(|&m| position(&first_world[m])).collect();
                let h = y_extent(&rest_file).max(y_extent(&first_frame)) / k;
                guess_units(&[Joint::zeros(), Joint::new(0.0, h, 0.0)]) / k
            }
        };
        let rest_rotation: Vec<Rotation3<f64>> = joints
            .iter()
            .map(|&m| orthonormal(&rest_world[m]))
            .collect();

        let mut positions = Vec::with_capacity(frames);
        let mut orientations = Vec::with_capacity(frames);
        let axes = Rotation3::from_matrix_unchecked(self.axes);
        for f in 0..frames {
            let t = first as f64 + f as f64 * self.period;
            let world = self.world(Some(t));
            positions.push(
                joints
                    .iter()
                    .map(|&m| position(&world[m]) * metres_per_world)
                    .collect(),
            );
            orientations.push(
                joints
                    .iter()
                    .zip(&rest_rotation)
                    .map(|(&m, rest)| {
                        axes * orthonormal(&world[m]) * rest.inverse() * axes.inverse()
                    })
                    .collect(),
            );
        }
        let name = self
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(JointMotion {
            source: format!("{name} (FBX)"),
            names: joints
                .iter()
                .map(|&m| self.models[m].name.clone())
                .collect(),
            parents,
            fps: self.fps,
            positions,
            orientations,
            rest: rest_file
                .into_iter()
                .map(|p| p * metres_per_world)
                .collect(),
        })
    }
}

fn y_extent(points: &[Joint]) -> f64 {
    let (lo, hi) = points.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p.y), hi.max(p.y))
    });
    (hi - lo).max(0.0)
}

/// The rotation of an affine matrix's linear part, scale removed (Gram–Schmidt on its
/// columns; exact for rotation times scale, the only kind these skeletons have).
fn orthonormal(m: &Matrix4<f64>) -> Rotation3<f64> {
    let l = m.fixed_view::<3, 3>(0, 0);
    let x = l.column(0).normalize();
    let y = l.column(1) - x * x.dot(&l.column(1));
    let y = y.normalize();
    let z = x.cross(&y);
    let r = Matrix3::from_columns(&[x, y, z]);
    if r.iter().all(|v| v.is_finite()) {
        Rotation3::from_matrix_unchecked(r)
    } else {
        Rotation3::identity()
    }
}

/// Which models are joints (bones, and `Null`s below a bone), and which carry a joint (are a
/// joint or an ancestor of one); `order` puts parents first, so one pass each way suffices.
fn joint_set(models: &[Model], order: &[usize]) -> (Vec<bool>, Vec<bool>) {
    let bone = |m: &Model| matches!(m.kind.as_str(), "LimbNode" | "Limb" | "Root");
    let mut below_bone = vec![false; models.len()];
    let mut joint = vec![false; models.len()];
    for &m in order {
        if let Some(p) = models[m].parent {
            below_bone[m] = below_bone[p] || bone(&models[p]);
        }
        joint[m] = bone(&models[m]) || (below_bone[m] && models[m].kind == "Null");
    }
    let mut carries = joint.clone();
    for &m in order.iter().rev() {
        if let (true, Some(p)) = (carries[m], models[m].parent) {
            carries[p] = true;
        }
    }
    (joint, carries)
}

/// Models ordered so that parents precede children, siblings in file order.
fn topological(path: &Path, models: &[Model]) -> Result<Vec<usize>, MocapError> {
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); models.len()];
    let mut roots = Vec::new();
    for (i, m) in models.iter().enumerate() {
        match m.parent {
            Some(p) => children[p].push(i),
            None => roots.push(i),
        }
    }
    let mut order = Vec::with_capacity(models.len());
    let mut stack: Vec<usize> = roots.into_iter().rev().collect();
    while let Some(i) = stack.pop() {
        order.push(i);
        stack.extend(children[i].iter().rev());
    }
    if order.len() != models.len() {
        let mut seen = vec![false; models.len()];
        for &i in &order {
            seen[i] = true;
        }
        let stuck = seen.iter().position(|s| !s).unwrap_or_default();
        return Err(err_at(
            path,
            models[stuck].offset,
            format!(
                "Model {:?} is its own ancestor (a parent cycle)",
                models[stuck].name
            ),
        ));
    }
    Ok(order)
}

/// The output-from-file axis matrix of `GlobalSettings`: rows are the file's coord, up and
/// front axes with their signs, which become output X, Y and Z.
fn axes(path: &Path, global: &Props, at: usize) -> Result<Matrix3<f64>, MocapError> {
    let axis = |name: &str, default: f64| -> Result<usize, MocapError> {
        let v = global.number(name).unwrap_or(default);
        if [0.0, 1.0, 2.0].contains(&v) {
            Ok(v as usize)
        } else {
            Err(err_at(
                path,
                at,
                format!("GlobalSettings {name} {v}: expected 0, 1 or 2"),
            ))
        }
    };
    let sign = |name: &str| -> f64 {
        if global.number(name).unwrap_or(1.0) < 0.0 {
            -1.0
        } else {
            1.0
        }
    };
    let (coord, up, front) = (
        axis("CoordAxis", 0.0)?,
        axis("UpAxis", 1.0)?,
        axis("FrontAxis", 2.0)?,
    );
    if coord == up || up == front || coord == front {
        return Err(err_at(
            path,
            at,
            format!(
                "GlobalSettings: CoordAxis {coord}, UpAxis {up}, FrontAxis {front} must differ"
            ),
        ));
    }
    let mut m = Matrix3::zeros();
    m[(0, coord)] = sign("CoordAxisSign");
    m[(1, up)] = sign("UpAxisSign");
    m[(2, front)] = sign("FrontAxisSign");
    Ok(m)
}

fn read_curve(path: &Path, node: &Node) -> Result<Curve, MocapError> {
    let default = node
        .child("Default")
        .and_then(|d| d.properties.first())
        .and_then(Property::as_f64)
        .unwrap_or(0.0);
    let times: Vec<i64> = match node.child("KeyTime").and_then(|n| n.properties.first()) {
        Some(Property::I64Array(t)) => t.clone(),
        _ => Vec::new(),
    };
    let values: Vec<f64> = match node
        .child("KeyValueFloat")
        .and_then(|n| n.properties.first())
    {
        Some(Property::F32Array(v)) => v.iter().map(|&x| f64::from(x)).collect(),
        Some(Property::F64Array(v)) => v.clone(),
        _ => Vec::new(),
    };
    if times.len() != values.len() {
        return Err(err_at(
            path,
            node.offset,
            format!(
                "AnimationCurve {:?}: {} key times but {} values",
                object_id(path, node)?,
                times.len(),
                values.len()
            ),
        ));
    }
    if let Some(w) = times.windows(2).position(|w| w[1] < w[0]) {
        return Err(err_at(
            path,
            node.offset,
            format!("AnimationCurve: key {} comes before key {w} in time", w + 1),
        ));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(err_at(
            path,
            node.offset,
            format!("AnimationCurve: key {i} is {}", values[i]),
        ));
    }
    Ok(Curve {
        times,
        values,
        default,
    })
}
