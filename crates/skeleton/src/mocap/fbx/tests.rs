//! FBX reader tests: files written here by a small writer (parsing, compression, sampling, the
//! transform formula, damaged input), then every real FBX file in ../shared/data/mocap.

use std::path::{Path, PathBuf};

use super::binary::{parse, Node, Property};
use super::*;
use crate::mocap::bvh::{Bvh, BvhUnits, CMU_UNIT_M};

// ---------------------------------------------------------------------------------------------
// A binary FBX writer for the tests: the format as the module documentation describes it.

const HEADER: &[u8] = b"Kaydara FBX Binary  \0\x1a\0";
/// What the writer puts after the top-level null record; the reader does not look at it.
const FOOTER: &[u8] = &[0xfa; 16];

fn write_file(version: u32, nodes: &[Node], compress: bool) -> Vec<u8> {
    let mut out = HEADER.to_vec();
    out.extend(version.to_le_bytes());
    let wide = version >= 7500;
    for n in nodes {
        write_node(&mut out, n, wide, compress);
    }
    out.extend(vec![0; if wide { 25 } else { 13 }]);
    out.extend(FOOTER);
    out
}

fn put(out: &mut Vec<u8>, v: u64, wide: bool) {
    if wide {
        out.extend(v.to_le_bytes());
    } else {
        out.extend((v as u32).to_le_bytes());
    }
}

fn write_node(out: &mut Vec<u8>, n: &Node, wide: bool, compress: bool) {
    let start = out.len();
    let field = if wide { 8 } else { 4 };
    put(out, 0, wide);
    put(out, n.properties.len() as u64, wide);
    put(out, 0, wide);
    out.push(n.name.len() as u8);
    out.extend(n.name.as_bytes());
    let props_start = out.len();
    for p in &n.properties {
        write_property(out, p, compress);
    }
    let prop_bytes = (out.len() - props_start) as u64;
    if !n.children.is_empty() {
        for c in &n.children {
            write_node(out, c, wide, compress);
        }
        out.extend(vec![0; 3 * field + 1]);
    }
    let end = out.len() as u64;
    let mut header = Vec::new();
    put(&mut header, end, wide);
    put(&mut header, n.properties.len() as u64, wide);
    put(&mut header, prop_bytes, wide);
    out[start..start + 3 * field].copy_from_slice(&header);
}

fn write_array(out: &mut Vec<u8>, code: u8, count: usize, raw: Vec<u8>, compress: bool) {
    out.push(code);
    out.extend((count as u32).to_le_bytes());
    let data = if compress {
        miniz_oxide::deflate::compress_to_vec_zlib(&raw, 6)
    } else {
        raw
    };
    out.extend(u32::from(compress).to_le_bytes());
    out.extend((data.len() as u32).to_le_bytes());
    out.extend(data);
}

fn write_property(out: &mut Vec<u8>, p: &Property, compress: bool) {
    match p {
        Property::Bool(v) => out.extend([b'C', u8::from(*v)]),
        Property::I16(v) => {
            out.push(b'Y');
            out.extend(v.to_le_bytes());
        }
        Property::I32(v) => {
            out.push(b'I');
            out.extend(v.to_le_bytes());
        }
        Property::I64(v) => {
            out.push(b'L');
            out.extend(v.to_le_bytes());
        }
        Property::F32(v) => {
            out.push(b'F');
            out.extend(v.to_le_bytes());
        }
        Property::F64(v) => {
            out.push(b'D');
            out.extend(v.to_le_bytes());
        }
        Property::String(s) => {
            out.push(b'S');
            out.extend((s.len() as u32).to_le_bytes());
            out.extend(s.as_bytes());
        }
        Property::Raw(r) => {
            out.push(b'R');
            out.extend((r.len() as u32).to_le_bytes());
            out.extend(r);
        }
        Property::F32Array(v) => {
            let raw = v.iter().flat_map(|x| x.to_le_bytes()).collect();
            write_array(out, b'f', v.len(), raw, compress);
        }
        Property::F64Array(v) => {
            let raw = v.iter().flat_map(|x| x.to_le_bytes()).collect();
            write_array(out, b'd', v.len(), raw, compress);
        }
        Property::I32Array(v) => {
            let raw = v.iter().flat_map(|x| x.to_le_bytes()).collect();
            write_array(out, b'i', v.len(), raw, compress);
        }
        Property::I64Array(v) => {
            let raw = v.iter().flat_map(|x| x.to_le_bytes()).collect();
            write_array(out, b'l', v.len(), raw, compress);
        }
        Property::BoolArray(v) => {
            let raw = v.iter().map(|&b| u8::from(b)).collect();
            write_array(out, b'b', v.len(), raw, compress);
        }
    }
}

fn node(name: &str, properties: Vec<Property>, children: Vec<Node>) -> Node {
    Node {
        name: name.to_string(),
        properties,
        children,
        offset: 0,
    }
}

fn s(text: &str) -> Property {
    Property::String(text.to_string())
}

/// Offsets set to 0, to compare a parsed tree with the one written.
fn strip(mut n: Node) -> Node {
    n.offset = 0;
    n.children = n.children.into_iter().map(strip).collect();
    n
}

// --- scene building blocks ---

/// A `Properties70` block of `P` records with numeric values.
fn p70(entries: &[(&str, &[f64])]) -> Node {
    node(
        "Properties70",
        vec![],
        entries
            .iter()
            .map(|(name, values)| {
                let mut props = vec![s(name), s(""), s(""), s("A")];
                props.extend(values.iter().map(|&v| Property::F64(v)));
                node("P", props, vec![])
            })
            .collect(),
    )
}

fn model(id: i64, name: &str, kind: &str, props: &[(&str, &[f64])]) -> Node {
    node(
        "Model",
        vec![
            Property::I64(id),
            s(&format!("{name}\0\u{1}Model")),
            s(kind),
        ],
        vec![p70(props)],
    )
}

/// A curve node whose `d|X d|Y d|Z` defaults (what a channel without a curve holds) are `d`.
fn curve_node(id: i64, letter: &str, d: [f64; 3]) -> Node {
    node(
        "AnimationCurveNode",
        vec![
            Property::I64(id),
            s(&format!("{letter}\0\u{1}AnimCurveNode")),
            s(""),
        ],
        vec![p70(&[("d|X", &[d[0]]), ("d|Y", &[d[1]]), ("d|Z", &[d[2]])])],
    )
}

fn curve(id: i64, seconds: &[f64], values: &[f32]) -> Node {
    let ticks = seconds
        .iter()
        .map(|t| (t * TICKS_PER_SECOND).round() as i64)
        .collect();
    node(
        "AnimationCurve",
        vec![Property::I64(id), s("\0\u{1}AnimCurve"), s("")],
        vec![
            node("Default", vec![Property::F64(0.0)], vec![]),
            node("KeyTime", vec![Property::I64Array(ticks)], vec![]),
            node(
                "KeyValueFloat",
                vec![Property::F32Array(values.to_vec())],
                vec![],
            ),
        ],
    )
}

fn oo(child: i64, parent: i64) -> Node {
    node(
        "C",
        vec![s("OO"), Property::I64(child), Property::I64(parent)],
        vec![],
    )
}

fn op(child: i64, parent: i64, property: &str) -> Node {
    node(
        "C",
        vec![
            s("OP"),
            Property::I64(child),
            Property::I64(parent),
            s(property),
        ],
        vec![],
    )
}

fn document(settings: &[(&str, &[f64])], objects: Vec<Node>, connections: Vec<Node>) -> Vec<Node> {
    vec![
        node("GlobalSettings", vec![], vec![p70(settings)]),
        node("Objects", vec![], objects),
        node("Connections", vec![], connections),
    ]
}

/// Three chains at 4 fps over one second, each checking one part of the transform formula:
/// - hips → arm → hand → hand_end (a `Null` below a bone): a translation curve, a pre-rotation
///   and a single-key rotation curve;
/// - root2 → tip2: rotation order ZYX and a scale of 2;
/// - pivot → pivot_tip: rotation offset and pivot, scaling offset and pivot;
/// - body: a `Mesh`, which is not a joint.
fn test_scene() -> Vec<Node> {
    let objects = vec![
        model(1, "hips", "LimbNode", &[]),
        model(
            2,
            "arm",
            "LimbNode",
            &[
                ("Lcl Translation", &[0.0, 10.0, 0.0]),
                ("PreRotation", &[0.0, 0.0, 90.0]),
            ],
        ),
        model(
            3,
            "hand",
            "LimbNode",
            &[("Lcl Translation", &[0.0, 5.0, 0.0])],
        ),
        model(
            10,
            "root2",
            "Root",
            &[
                ("Lcl Translation", &[100.0, 0.0, 0.0]),
                ("Lcl Rotation", &[90.0, 0.0, 90.0]),
                ("Lcl Scaling", &[2.0, 2.0, 2.0]),
                ("RotationOrder", &[5.0]),
            ],
        ),
        model(
            11,
            "tip2",
            "LimbNode",
            &[("Lcl Translation", &[0.0, 5.0, 0.0])],
        ),
        model(
            20,
            "pivot",
            "LimbNode",
            &[
                ("Lcl Translation", &[0.0, 0.0, 50.0]),
                ("Lcl Rotation", &[0.0, 0.0, 90.0]),
                ("Lcl Scaling", &[3.0, 3.0, 3.0]),
                ("RotationOffset", &[1.0, 0.0, 0.0]),
                ("RotationPivot", &[0.0, 2.0, 0.0]),
                ("ScalingOffset", &[0.0, 0.0, 1.0]),
                ("ScalingPivot", &[0.0, 1.0, 0.0]),
            ],
        ),
        model(
            21,
            "pivot_tip",
            "LimbNode",
            &[("Lcl Translation", &[0.0, 1.0, 0.0])],
        ),
        model(30, "body", "Mesh", &[]),
        model(
            40,
            "hand_end",
            "Null",
            &[("Lcl Translation", &[0.0, 1.0, 0.0])],
        ),
        curve_node(100, "T", [0.0; 3]),
        curve(101, &[0.0, 1.0], &[0.0, 10.0]),
        curve_node(200, "R", [0.0; 3]),
        curve(201, &[0.5], &[90.0]),
    ];
    let connections = vec![
        oo(1, 0),
        oo(2, 1),
        oo(3, 2),
        oo(10, 0),
        oo(11, 10),
        oo(20, 0),
        oo(21, 20),
        oo(30, 0),
        oo(40, 3),
        op(100, 1, "Lcl Translation"),
        op(101, 100, "d|X"),
        op(200, 2, "Lcl Rotation"),
        op(201, 200, "d|X"),
    ];
    document(
        &[("TimeMode", &[14.0]), ("CustomFrameRate", &[4.0])],
        objects,
        connections,
    )
}

fn close(a: Joint, b: [f64; 3]) -> bool {
    (a - Joint::from(b)).norm() < 1e-9
}

// ---------------------------------------------------------------------------------------------
// The node tree.

#[test]
fn every_property_type_reads_back_in_7400_and_7500_plain_and_zlib() {
    let tree = vec![node(
        "Top",
        vec![
            Property::Bool(true),
            Property::I16(-2),
            Property::I32(-70_000),
            Property::I64(1 << 40),
            Property::F32(1.5),
            Property::F64(-2.25),
            s("name\0\u{1}Class"),
            Property::Raw(vec![0, 255, 7]),
        ],
        vec![
            node(
                "Arrays",
                vec![
                    Property::F32Array(vec![1.0, -2.5, 3.25]),
                    Property::F64Array(vec![0.1, 1e300]),
                    Property::I32Array(vec![-1, 2, 3, 4]),
                    Property::I64Array(vec![i64::MIN, 0, i64::MAX]),
                    Property::BoolArray(vec![true, false, true]),
                ],
                vec![node("Leaf", vec![], vec![])],
            ),
            node("Empty", vec![Property::F64Array(vec![])], vec![]),
        ],
    )];
    for version in [7400, 7500] {
        for compress in [false, true] {
            let bytes = write_file(version, &tree, compress);
            let doc = parse(Path::new("t.fbx"), &bytes).unwrap();
            assert_eq!(doc.version, version);
            let got: Vec<Node> = doc.nodes.into_iter().map(strip).collect();
            assert_eq!(got, tree, "version {version}, zlib {compress}");
        }
    }
    // The offsets are where the records start: the first right after the 27-byte header.
    let doc = parse(Path::new("t.fbx"), &write_file(7400, &tree, false)).unwrap();
    assert_eq!(doc.nodes[0].offset, 27);
}

#[test]
fn a_zlib_array_really_is_compressed_in_the_file_written() {
    // Guards the test above: a writer that ignored `compress` would make it vacuous.
    let tree = vec![node("A", vec![Property::F64Array(vec![0.0; 1000])], vec![])];
    let plain = write_file(7400, &tree, false);
    let zlib = write_file(7400, &tree, true);
    assert!(
        plain.len() > 8000 && zlib.len() < 200,
        "{} {}",
        plain.len(),
        zlib.len()
    );
}

// ---------------------------------------------------------------------------------------------
// Sampling and the transform formula, against values worked out by hand in the comments.

#[test]
fn curves_are_sampled_linearly_at_the_file_rate() {
    let bytes = write_file(7400, &test_scene(), true);
    let m = parse_motion(Path::new("scene.fbx"), &bytes, FbxUnits::Scale(1.0)).unwrap();
    assert_eq!(m.fps, 4.0);
    assert_eq!(
        m.names,
        [
            "hips",
            "arm",
            "hand",
            "hand_end",
            "root2",
            "tip2",
            "pivot",
            "pivot_tip"
        ]
    );
    assert_eq!(
        m.parents,
        [
            None,
            Some(0),
            Some(1),
            Some(2),
            None,
            Some(4),
            None,
            Some(6)
        ]
    );
    // Keys at 0 s (x = 0) and 1 s (x = 10), sampled at 4 fps: 5 frames, x = 0, 2.5, …, 10.
    assert_eq!(m.frames(), 5);
    for (f, x) in [0.0, 2.5, 5.0, 7.5, 10.0].into_iter().enumerate() {
        assert!(
            close(m.positions[f][0], [x, 0.0, 0.0]),
            "frame {f}: {:?}",
            m.positions[f][0]
        );
        // arm: hips + (0, 10, 0).
        assert!(close(m.positions[f][1], [x, 10.0, 0.0]));
        // hand: arm + Rpre·R·(0, 5, 0) with Rpre = Rz(90°), R = Rx(90°) (one key: constant).
        // Rx takes (0, 5, 0) to (0, 0, 5), which Rz keeps; the other order would give
        // (−5, 0, 0).
        assert!(
            close(m.positions[f][2], [x, 10.0, 5.0]),
            "{:?}",
            m.positions[f][2]
        );
        // hand_end: hand + the same rotation of (0, 1, 0).
        assert!(close(m.positions[f][3], [x, 10.0, 6.0]));
    }
}

#[test]
fn the_transform_formula_with_order_pivots_offsets_and_scale() {
    let bytes = write_file(7400, &test_scene(), false);
    let m = parse_motion(Path::new("scene.fbx"), &bytes, FbxUnits::Scale(1.0)).unwrap();
    let f = &m.positions[2];
    // root2 at (100, 0, 0); RotationOrder 5 (ZYX: z first) ⇒ R = Rx(90°)·Rz(90°); scale 2.
    // tip2 = (100, 0, 0) + R·2·(0, 5, 0): Rz takes (0, 10, 0) to (−10, 0, 0), Rx keeps it.
    assert!(close(f[4], [100.0, 0.0, 0.0]));
    assert!(close(f[5], [90.0, 0.0, 0.0]), "tip2 {:?}", f[5]);
    // pivot: T · Roff · Rp · R · Rp⁻¹ · Soff · Sp · S · Sp⁻¹ applied to the origin, right to
    // left: Sp⁻¹ (0, −1, 0), S (0, −3, 0), Sp (0, −2, 0), Soff (0, −2, 1), Rp⁻¹ (0, −4, 1),
    // R = Rz(90°) (4, 0, 1), Rp (4, 2, 1), Roff (5, 2, 1), T (5, 2, 51).
    assert!(close(f[6], [5.0, 2.0, 51.0]), "pivot {:?}", f[6]);
    // pivot_tip, (0, 1, 0) in pivot's frame: (0, 0, 0), (0, 0, 0), (0, 1, 0), (0, 1, 1),
    // (0, −1, 1), (1, 0, 1), (1, 2, 1), (2, 2, 1), (2, 2, 51).
    assert!(close(f[7], [2.0, 2.0, 51.0]), "pivot_tip {:?}", f[7]);
}

#[test]
fn rest_is_the_static_pose_and_orientations_are_relative_to_it() {
    let bytes = write_file(7500, &test_scene(), true);
    let m = parse_motion(Path::new("scene.fbx"), &bytes, FbxUnits::Scale(1.0)).unwrap();
    // Rest: no curves, arm's Lcl Rotation 0, so hand = arm + Rz(90°)·(0, 5, 0) = (−5, 10, 0).
    assert!(close(m.rest[1], [0.0, 10.0, 0.0]));
    assert!(close(m.rest[2], [-5.0, 10.0, 0.0]), "{:?}", m.rest[2]);
    // Animated, arm's world rotation is Rz·Rx against Rz at rest: Rz·Rx·Rz⁻¹, a quarter turn
    // about Rz·x = y, which takes z to x.
    let o = m.orientations[1][1];
    assert!(
        close(o * Joint::z(), [1.0, 0.0, 0.0]),
        "{:?}",
        o * Joint::z()
    );
    // The reason for the convention: bone vectors are the rest ones turned by the parent.
    for f in 0..m.frames() {
        for (j, p) in m.parents.iter().enumerate() {
            if let Some(p) = *p {
                let want = m.orientations[f][p] * (m.rest[j] - m.rest[p]);
                assert!(
                    (m.positions[f][j] - m.positions[f][p] - want).norm() < 1e-9,
                    "frame {f}, joint {}",
                    m.names[j]
                );
            }
        }
    }
}

/// A Z-up file in centimetres whose bones sit under an armature scaled by 10: hips at (1, 2,
/// 3) and top at (1, 2, 173) in skeleton units, (10, 20, 30) and (10, 20, 1730) in the file.
fn z_up_scene() -> Vec<Node> {
    document(
        &[
            ("UpAxis", &[2.0]),
            ("UpAxisSign", &[1.0]),
            ("FrontAxis", &[1.0]),
            ("FrontAxisSign", &[-1.0]),
            ("CoordAxis", &[0.0]),
            ("CoordAxisSign", &[1.0]),
            ("UnitScaleFactor", &[100.0]),
            ("TimeMode", &[6.0]),
        ],
        vec![
            model(
                1,
                "Armature",
                "Null",
                &[("Lcl Scaling", &[10.0, 10.0, 10.0])],
            ),
            model(
                2,
                "hips",
                "LimbNode",
                &[("Lcl Translation", &[1.0, 2.0, 3.0])],
            ),
            model(
                3,
                "top",
                "LimbNode",
                &[("Lcl Translation", &[0.0, 0.0, 170.0])],
            ),
            curve_node(100, "T", [1.0, 2.0, 3.0]),
            curve(101, &[0.0], &[1.0]),
        ],
        vec![
            oo(1, 0),
            oo(2, 1),
            oo(3, 2),
            op(100, 2, "Lcl Translation"),
            op(101, 100, "d|X"),
        ],
    )
}

#[test]
fn axes_map_to_y_up_and_units_follow_the_skeleton_height() {
    let bytes = write_file(7400, &z_up_scene(), false);
    let read = |units| parse_motion(Path::new("zup.fbx"), &bytes, units).unwrap();
    let m = read(FbxUnits::Auto);
    // TimeMode 6 is 30 fps; one key, one frame; the armature is no joint.
    assert_eq!((m.fps, m.frames()), (30.0, 1));
    assert_eq!(m.names, ["hips", "top"]);
    // Output (x, y, z) = (file x, file z, −file y). The skeleton is 170 units tall, so
    // centimetres: 0.01 m per skeleton unit, 0.001 m per file unit.
    assert!(
        close(m.positions[0][0], [0.01, 0.03, -0.02]),
        "{:?}",
        m.positions[0][0]
    );
    assert!(
        close(m.positions[0][1], [0.01, 1.73, -0.02]),
        "{:?}",
        m.positions[0][1]
    );
    // The header's UnitScaleFactor 100: a metre per file unit.
    assert!(close(
        read(FbxUnits::Declared).positions[0][1],
        [10.0, 1730.0, -20.0]
    ));
    // A forced 0.02 m per skeleton unit.
    assert!(close(
        read(FbxUnits::Scale(0.02)).positions[0][1],
        [0.02, 3.46, -0.04]
    ));
}

#[test]
fn a_file_without_curves_is_no_animation() {
    let mut scene = z_up_scene();
    scene[2].children.retain(|c| c.properties[0] != s("OP"));
    let bytes = write_file(7400, &scene, false);
    let err = parse_motion(Path::new("rest.fbx"), &bytes, FbxUnits::Auto).unwrap_err();
    assert!(
        err.to_string().starts_with("rest.fbx: no animation"),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------------
// Damaged input: errors that name the file and the byte, never a panic.

fn parse_err(bytes: &[u8]) -> String {
    parse_motion(Path::new("bad.fbx"), bytes, FbxUnits::Auto)
        .unwrap_err()
        .to_string()
}

/// The header of a 7.4 file, then one node record `A` starting at byte 27 whose properties
/// start at byte 27 + 13 + 1 = 41: `props` (`count` of them), no children.
fn one_node(count: u32, props: &[u8]) -> Vec<u8> {
    let mut out = HEADER.to_vec();
    out.extend(7400u32.to_le_bytes());
    let end = 27 + 13 + 1 + props.len() as u32;
    out.extend(end.to_le_bytes());
    out.extend(count.to_le_bytes());
    out.extend((props.len() as u32).to_le_bytes());
    out.push(1);
    out.push(b'A');
    out.extend(props);
    out.extend([0; 13]);
    out
}

fn array_header(code: u8, count: u32, encoding: u32, stored: u32) -> Vec<u8> {
    let mut out = vec![code];
    for v in [count, encoding, stored] {
        out.extend(v.to_le_bytes());
    }
    out
}

#[test]
fn the_byte_helper_builds_a_file_the_reader_accepts() {
    // Guards the damaged-input tests below: their files differ from this one only in the
    // damage.
    let mut props = array_header(b'd', 1, 0, 8);
    props.extend(2.5f64.to_le_bytes());
    let doc = parse(Path::new("ok.fbx"), &one_node(1, &props)).unwrap();
    assert_eq!(doc.nodes[0].properties, [Property::F64Array(vec![2.5])]);
}

#[test]
fn every_truncation_is_an_error_naming_a_byte() {
    let bytes = write_file(7400, &test_scene(), true);
    for len in 0..bytes.len() - FOOTER.len() {
        let err = parse_err(&bytes[..len]);
        assert!(err.starts_with("bad.fbx: byte "), "cut at {len}: {err}");
    }
}

#[test]
fn bad_lengths_and_counts_name_their_byte() {
    // A huge plain array: 4 Gi doubles declared, 8 bytes stored.
    let mut props = array_header(b'd', u32::MAX, 0, 8);
    props.extend([0; 8]);
    let err = parse_err(&one_node(1, &props));
    assert!(
        err.starts_with("bad.fbx: byte 41: array of 4294967295"),
        "{err}"
    );
    // A huge zlib array: 4 Gi doubles from 10 bytes is past deflate's 1032:1.
    let mut props = array_header(b'd', u32::MAX, 1, 10);
    props.extend([0; 10]);
    let err = parse_err(&one_node(1, &props));
    assert!(
        err.contains("byte 41: zlib array") && err.contains("more than deflate"),
        "{err}"
    );
    // Stored length beyond the record.
    let props = array_header(b'f', 2, 0, 1000);
    let err = parse_err(&one_node(1, &props));
    assert!(
        err.contains("byte 54: array data: 1000 bytes needed"),
        "{err}"
    );
    // A string longer than what is left.
    let mut props = vec![b'S'];
    props.extend(500u32.to_le_bytes());
    props.extend(b"abc");
    assert!(parse_err(&one_node(1, &props)).contains("byte 46: string: 500 bytes needed"));
    // More properties declared than the list holds.
    let props = [b'I', 1, 0, 0, 0];
    let err = parse_err(&one_node(3, &props));
    assert!(
        err.contains("byte 46: node \"A\": 3 properties declared"),
        "{err}"
    );
    // An unknown type code.
    assert!(parse_err(&one_node(1, b"Q1234")).contains("byte 41: unknown property type 'Q'"));
    // A record whose end lies past the file.
    let mut bytes = one_node(0, &[]);
    bytes[27..31].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(parse_err(&bytes).starts_with("bad.fbx: byte 27: node record says it ends"));
    // An array encoding other than 0 and 1.
    let props = array_header(b'i', 0, 7, 0);
    assert!(parse_err(&one_node(1, &props)).contains("byte 41: array encoding 7"));
}

#[test]
fn bad_zlib_data_names_its_byte() {
    // Garbage where zlib data should be: the data starts after the 13-byte array header.
    let mut props = array_header(b'f', 4, 1, 6);
    props.extend([1, 2, 3, 4, 5, 6]);
    let err = parse_err(&one_node(1, &props));
    assert!(
        err.contains("byte 54: zlib array of 4 elements: bad compressed data"),
        "{err}"
    );
    // Valid zlib that holds fewer bytes than declared.
    let data = miniz_oxide::deflate::compress_to_vec_zlib(&[0; 8], 6);
    let mut props = array_header(b'f', 4, 1, data.len() as u32);
    props.extend(&data);
    let err = parse_err(&one_node(1, &props));
    assert!(
        err.contains("byte 54: zlib array declares 4 × 4 bytes, decompresses to 8"),
        "{err}"
    );
    // And more than declared.
    let data = miniz_oxide::deflate::compress_to_vec_zlib(&[0; 64], 6);
    let mut props = array_header(b'f', 4, 1, data.len() as u32);
    props.extend(&data);
    assert!(parse_err(&one_node(1, &props)).contains("byte 54: zlib array of 4 elements"));
}

#[test]
fn other_damage_is_an_error_too() {
    assert!(parse_err(b"; FBX 7.4.0 project file").starts_with("bad.fbx: byte 0: an ASCII FBX"));
    assert!(parse_err(b"").starts_with("bad.fbx: byte 0: not a binary FBX"));
    let mut v6 = HEADER.to_vec();
    v6.extend(6100u32.to_le_bytes());
    assert!(parse_err(&v6).contains("byte 23: FBX version 6100"));
    // Nesting deep enough to overflow a recursive reader's stack, were it unbounded.
    let mut deep = node("N", vec![], vec![]);
    for _ in 0..200 {
        deep = node("N", vec![], vec![deep]);
    }
    let err = parse_err(&write_file(7400, &[deep], false));
    assert!(err.contains("nested deeper than 64"), "{err}");
    // A parent cycle.
    let mut scene = test_scene();
    scene[2].children.push(oo(1, 3));
    scene[2]
        .children
        .retain(|c| c.properties[1..] != [Property::I64(1), Property::I64(0)]);
    let err = parse_err(&write_file(7400, &scene, false));
    assert!(
        err.contains("is its own ancestor") && err.contains("byte "),
        "{err}"
    );
    // Keys out of time order.
    let mut scene = test_scene();
    let objects = &mut scene[1].children;
    let i = objects
        .iter()
        .position(|n| n.properties[0] == Property::I64(101))
        .unwrap();
    objects[i] = curve(101, &[1.0, 0.0], &[0.0, 10.0]);
    let err = parse_err(&write_file(7400, &scene, false));
    assert!(err.contains("key 1 comes before key 0"), "{err}");
    // Key times spanning millennia: more frames than the reader will sample.
    let mut scene = test_scene();
    let objects = &mut scene[1].children;
    objects[i] = curve(101, &[0.0, 1e11], &[0.0, 10.0]);
    let err = parse_err(&write_file(7400, &scene, false));
    assert!(err.contains("more than this reader's limit"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// The real files of ../shared/data/mocap.

fn data(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    assert!(
        p.exists(),
        "this test needs the shared mocap data at {p:?} (see ../shared/data/DATA.md)"
    );
    p
}

fn fbx_files() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for dir in [
        "mocap/cmu-fbx/isaacgym",
        "mocap/cmu-fbx/keijiro-unity",
        "mocap/converted-from-accad",
    ] {
        for e in std::fs::read_dir(data(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "fbx") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn is_foot(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    ["foot", "toe", "ball"].iter().any(|k| n.contains(k))
}

#[test]
fn every_shared_fbx_file_reads_as_a_rigid_standing_person() {
    let files = fbx_files();
    // DATA.md: 6 IsaacGym takes, 6 Keijiro takes + Base.fbx, 2 converted ACCAD takes.
    assert_eq!(files.len(), 15, "{files:?}");
    let mut read = 0;
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let result = super::super::load_motion(path, &Default::default());
        if name == "Base.fbx" {
            let err = result.unwrap_err().to_string();
            assert!(err.contains("no animation"), "{err}");
            continue;
        }
        let m = result.unwrap_or_else(|e| panic!("{e}"));
        read += 1;
        assert_eq!(m.source, format!("{name} (FBX)"));
        let want_fps = if name.contains("_cmu") { 120.0 } else { 30.0 };
        assert_eq!(m.fps, want_fps, "{name}");
        assert!(m.frames() > 100, "{name}: {} frames", m.frames());
        // Standing in the first frames: the lowest joint a foot or toe, or within 3 cm of
        // the lowest of those; and 1.4–2.1 m from the lowest to the highest joint in the first
        // (the IsaacGym takes' first frame is a T-pose; walking with bent knees, 07_01 then
        // measures 1.37 m joint to joint).
        for f in 0..3 {
            let ys: Vec<f64> = m.positions[f].iter().map(|p| p.y).collect();
            let lo = ys.iter().copied().fold(f64::MAX, f64::min);
            let hi = ys.iter().copied().fold(f64::MIN, f64::max);
            if f == 0 {
                assert!(
                    (1.4..2.1).contains(&(hi - lo)),
                    "{name}: {} m tall",
                    hi - lo
                );
            }
            let feet = (0..ys.len())
                .filter(|&j| is_foot(&m.names[j]))
                .map(|j| ys[j])
                .fold(f64::MAX, f64::min);
            assert!(
                feet - lo < 0.03,
                "{name} frame {f}: feet {feet} m, lowest {lo} m"
            );
        }
        // Rigid bones: every joint keeps its distance to its parent within 1 mm, except the
        // roots' children, whose translation curves may move them.
        for (j, p) in m.parents.iter().enumerate() {
            let Some(p) = *p else { continue };
            let l: Vec<f64> = m.positions.iter().map(|f| (f[j] - f[p]).norm()).collect();
            let lo = l.iter().copied().fold(f64::MAX, f64::min);
            let hi = l.iter().copied().fold(f64::MIN, f64::max);
            assert!(
                hi - lo < 1e-3,
                "{name}: bone {} → {} varies {lo}..{hi} m",
                m.names[p],
                m.names[j]
            );
        }
    }
    assert_eq!(read, 14);
}

#[test]
fn cmu_01_01_fbx_and_bvh_agree() {
    let fbx = read_motion(data("mocap/cmu-fbx/isaacgym/01_01_cmu.fbx"), FbxUnits::Auto).unwrap();
    let bvh = Bvh::from_path(data("mocap/cmu/01_01.bvh"))
        .unwrap()
        .to_motion(BvhUnits::Auto, "01_01");
    // Same rate, same frames (the FBX was made from this BVH, first frame included), same
    // unit once guessed: CMU's.
    assert_eq!((fbx.fps, fbx.frames()), (bvh.fps.round(), bvh.frames()));
    let scale = read_motion(
        data("mocap/cmu-fbx/isaacgym/01_01_cmu.fbx"),
        FbxUnits::Scale(CMU_UNIT_M),
    )
    .unwrap();
    assert_eq!(scale.positions, fbx.positions);
    // `load_motion`'s forced scale reaches the FBX reader as metres per skeleton unit.
    let options = crate::mocap::LoadOptions {
        bvh_metres_per_unit: Some(2.0 * CMU_UNIT_M),
        ..Default::default()
    };
    let doubled =
        crate::mocap::load_motion(&data("mocap/cmu-fbx/isaacgym/01_01_cmu.fbx"), &options).unwrap();
    assert!((doubled.positions[9][3] - fbx.positions[9][3] * 2.0).norm() < 1e-12);
    // Frame 0 of both is a T-pose the conversions put first, not the same one: compare the
    // take, frames 1 on. The FBX keeps 34 of the BVH's 38 joints' names (it renames the LFingers/RFingers end
    // bones LeftHandIndex1/RightHandIndex1). Compare the shared ones relative to the hips.
    let pairs: Vec<(usize, usize)> = bvh
        .names
        .iter()
        .enumerate()
        .filter_map(|(j, n)| fbx.index_of(n).map(|k| (j, k)))
        .collect();
    assert_eq!(pairs.len(), 34);
    let (mut worst, mut sum, mut count, mut hips): (f64, f64, usize, f64) = (0.0, 0.0, 0, 0.0);
    for (a, b) in fbx.positions.iter().zip(&bvh.positions).skip(1) {
        hips = hips.max((a[0] - b[0]).norm());
        for &(j, k) in &pairs {
            let e = ((a[k] - a[0]) - (b[j] - b[0])).norm();
            worst = worst.max(e);
            sum += e;
            count += 1;
        }
    }
    let mean = sum / count as f64;
    eprintln!(
        "01_01 FBX vs BVH over {} frames: hips {:.3} mm; joints relative to the hips: mean \
         {:.3} mm, worst {:.3} mm",
        fbx.frames() - 1,
        hips * 1e3,
        mean * 1e3,
        worst * 1e3
    );
    // Not closer: Blender's exporter thinned the keys (72 curves keep 92–2752 of 2752)
    // where linear interpolation stayed within its tolerance, which the FBX carries as is.
    assert!(hips < 6e-3, "hips differ by {hips} m");
    assert!(
        mean < 1e-3 && worst < 6e-3,
        "mean {mean} m, worst {worst} m"
    );
}

#[test]
fn isaacgym_headers_declare_centimetres_that_are_not() {
    // DATA.md: UnitScaleFactor 1 (cm) over CMU-unit bones in an armature scaled by 100; the
    // header taken at its word makes a person tens of metres tall.
    let m = read_motion(
        data("mocap/cmu-fbx/isaacgym/07_01_cmu.fbx"),
        FbxUnits::Declared,
    )
    .unwrap();
    let ys: Vec<f64> = m.positions[0].iter().map(|p| p.y).collect();
    let h =
        ys.iter().copied().fold(f64::MIN, f64::max) - ys.iter().copied().fold(f64::MAX, f64::min);
    assert!((20.0..40.0).contains(&h), "{h} m");
}

#[test]
fn the_z_up_and_y_up_blender_exports_of_one_take_agree() {
    let dir = "mocap/converted-from-accad";
    let ue = read_motion(
        data(&format!("{dir}/Male1_A5_PickUpBox_ue_zup.fbx")),
        FbxUnits::Auto,
    )
    .unwrap();
    let mixamo = read_motion(
        data(&format!("{dir}/Male1_A5_PickUpBox_mixamorig.fbx")),
        FbxUnits::Auto,
    )
    .unwrap();
    assert_eq!(ue.parents, mixamo.parents);
    assert_eq!(
        (ue.names[0].as_str(), mixamo.names[0].as_str()),
        ("pelvis", "mixamorig:Hips")
    );
    assert_eq!(ue.frames(), mixamo.frames());
    let mut worst: f64 = 0.0;
    for (a, b) in ue.positions.iter().zip(&mixamo.positions) {
        for (p, q) in a.iter().zip(b) {
            worst = worst.max((p - q).norm());
        }
    }
    eprintln!(
        "PickUpBox Z-up vs Y-up FBX: worst joint {:.4} mm",
        worst * 1e3
    );
    assert!(worst < 1e-4, "worst {worst} m");
    // And the same as the BVH they were exported from, frame for frame (Blender numbers the
    // BVH's first frame 2, and its keys start there). The hips where Blender put them: at the
    // root's position channels, which hold the whole position in this file (the BVH reader
    // tells that from the channels staying near the OFFSET, −11.2, 106.7, 4.1 cm).
    let bvh = Bvh::from_path(data(&format!("{dir}/Male1_A5_PickUpBox_mixamorig.bvh")))
        .unwrap()
        .to_motion(BvhUnits::Auto, "bvh");
    // Blender leaves out the BVH's 5 end sites; the other 22 joints are the FBX's.
    assert_eq!((bvh.frames(), bvh.names.len()), (mixamo.frames(), 22 + 5));
    let (mut hips, mut worst): (f64, f64) = (0.0, 0.0);
    for (a, b) in mixamo.positions.iter().zip(&bvh.positions) {
        hips = hips.max((a[0] - b[0]).norm());
        for (k, n) in mixamo.names.iter().enumerate() {
            let bare = n.rsplit(':').next().unwrap();
            let j = bvh
                .index_of(bare)
                .unwrap_or_else(|| panic!("{n} not in the BVH"));
            worst = worst.max(((a[k] - a[0]) - (b[j] - b[0])).norm());
        }
    }
    eprintln!(
        "PickUpBox FBX vs BVH: hips {:.4} mm, joints relative to the hips {:.4} mm",
        hips * 1e3,
        worst * 1e3
    );
    assert!(hips < 1e-4, "FBX vs BVH: hips {hips} m");
    assert!(worst < 1e-3, "FBX vs BVH: worst {worst} m");
}
