//! Small TFLite files built here with the `flatbuffers` crate's builder, run through the
//! reader and the rebuilt network, against values worked out by hand in the comments.

use burn::tensor::{Device, Tensor, TensorData};
use egomocap_tflite::model::{BuiltinOp, Options, Padding, TensorType};
use egomocap_tflite::{GraphNet, Model, TfliteError};
use flatbuffers::{FlatBufferBuilder, TableFinishedWIPOffset, WIPOffset};
use half::f16;

/// The vtable slot of schema field number `id`.
fn slot(id: u16) -> u16 {
    4 + 2 * id
}

/// A tensor of the test graph.
struct T {
    shape: Vec<i32>,
    /// TensorType code: 0 FLOAT32, 1 FLOAT16, 2 INT32.
    dtype: i8,
    data: Vec<u8>,
}

fn act(shape: &[i32]) -> T {
    T {
        shape: shape.to_vec(),
        dtype: 0,
        data: Vec::new(),
    }
}

fn f32s(shape: &[i32], v: &[f32]) -> T {
    T {
        shape: shape.to_vec(),
        dtype: 0,
        data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}

fn f16s(shape: &[i32], v: &[f32]) -> T {
    T {
        shape: shape.to_vec(),
        dtype: 1,
        data: v
            .iter()
            .flat_map(|&x| f16::from_f32(x).to_le_bytes())
            .collect(),
    }
}

fn i32s(shape: &[i32], v: &[i32]) -> T {
    T {
        shape: shape.to_vec(),
        dtype: 2,
        data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}

/// An operator option table: `(union type, [(field id, kind, value)])`.
#[derive(Clone)]
enum Field {
    I8(u16, i8),
    I32(u16, i32),
}

struct Op {
    /// Index into the operator codes.
    code: u32,
    inputs: Vec<i32>,
    outputs: Vec<i32>,
    options: Option<(u8, Vec<Field>)>,
}

/// Operator code as `(deprecated_builtin_code, builtin_code)`, `None` leaving a field out.
type Code = (Option<i8>, Option<i32>);

/// A TFLite file with one subgraph.
fn build(codes: &[Code], tensors: &[T], ops: &[Op], inputs: &[i32], outputs: &[i32]) -> Vec<u8> {
    build_named(codes, tensors, &[], ops, inputs, outputs)
}

/// [`build`] with tensor `i` named `names[k].1` where `names[k].0 == i` (else `t{i}`).
fn build_named(
    codes: &[Code],
    tensors: &[T],
    names: &[(usize, &str)],
    ops: &[Op],
    inputs: &[i32],
    outputs: &[i32],
) -> Vec<u8> {
    let mut b = FlatBufferBuilder::new();
    // Buffer 0 is the empty sentinel; tensor i uses buffer i + 1.
    let mut buffers = vec![{
        let s = b.start_table();
        b.end_table(s)
    }];
    for t in tensors {
        let data = (!t.data.is_empty()).then(|| b.create_vector(&t.data));
        let s = b.start_table();
        if let Some(d) = data {
            b.push_slot_always(slot(0), d);
        }
        buffers.push(b.end_table(s));
    }
    let mut tensor_tables = Vec::new();
    for (i, t) in tensors.iter().enumerate() {
        let shape = b.create_vector(&t.shape);
        let name = match names.iter().find(|(k, _)| *k == i) {
            Some((_, n)) => b.create_string(n),
            None => b.create_string(&format!("t{i}")),
        };
        let s = b.start_table();
        b.push_slot_always(slot(0), shape);
        b.push_slot::<i8>(slot(1), t.dtype, 0);
        b.push_slot::<u32>(slot(2), i as u32 + 1, 0);
        b.push_slot_always(slot(3), name);
        tensor_tables.push(b.end_table(s));
    }
    let mut op_tables = Vec::new();
    for op in ops {
        let options: Option<(u8, WIPOffset<TableFinishedWIPOffset>)> =
            op.options.as_ref().map(|(kind, fields)| {
                let s = b.start_table();
                for f in fields {
                    match *f {
                        Field::I8(id, v) => b.push_slot_always::<i8>(slot(id), v),
                        Field::I32(id, v) => b.push_slot_always::<i32>(slot(id), v),
                    }
                }
                (*kind, b.end_table(s))
            });
        let ins = b.create_vector(&op.inputs);
        let outs = b.create_vector(&op.outputs);
        let s = b.start_table();
        b.push_slot::<u32>(slot(0), op.code, 0);
        b.push_slot_always(slot(1), ins);
        b.push_slot_always(slot(2), outs);
        if let Some((kind, table)) = options {
            b.push_slot_always::<u8>(slot(3), kind);
            b.push_slot_always(slot(4), table);
        }
        op_tables.push(b.end_table(s));
    }
    let tensor_vec = b.create_vector(&tensor_tables);
    let op_vec = b.create_vector(&op_tables);
    let in_vec = b.create_vector(inputs);
    let out_vec = b.create_vector(outputs);
    let name = b.create_string("main");
    let s = b.start_table();
    b.push_slot_always(slot(0), tensor_vec);
    b.push_slot_always(slot(1), in_vec);
    b.push_slot_always(slot(2), out_vec);
    b.push_slot_always(slot(3), op_vec);
    b.push_slot_always(slot(4), name);
    let subgraph = b.end_table(s);
    let mut code_tables = Vec::new();
    for &(deprecated, builtin) in codes {
        let s = b.start_table();
        if let Some(d) = deprecated {
            b.push_slot_always::<i8>(slot(0), d);
        }
        b.push_slot::<i32>(slot(2), 1, 1);
        if let Some(c) = builtin {
            b.push_slot_always::<i32>(slot(3), c);
        }
        code_tables.push(b.end_table(s));
    }
    let codes_vec = b.create_vector(&code_tables);
    let subgraphs = b.create_vector(&[subgraph]);
    let buffer_vec = b.create_vector(&buffers);
    let desc = b.create_string("egomocap test graph");
    let s = b.start_table();
    b.push_slot::<u32>(slot(0), 3, 0);
    b.push_slot_always(slot(1), codes_vec);
    b.push_slot_always(slot(2), subgraphs);
    b.push_slot_always(slot(3), desc);
    b.push_slot_always(slot(4), buffer_vec);
    let root = b.end_table(s);
    b.finish(root, Some("TFL3"));
    b.finished_data().to_vec()
}

// BuiltinOptions union codes and the option fields used (schema.fbs).
const CONV_OPTS: u8 = 1;
const DW_OPTS: u8 = 2;
const FC_OPTS: u8 = 8;
const ADD_OPTS: u8 = 11;
const REDUCER_OPTS: u8 = 27;

/// Conv2DOptions / DepthwiseConv2DOptions fields: SAME padding, stride, fused activation.
fn conv_opts(stride: i32, activation: i8) -> Vec<Field> {
    vec![
        Field::I8(0, 0),
        Field::I32(1, stride),
        Field::I32(2, stride),
        Field::I8(3, activation),
    ]
}

fn dw_opts(stride: i32, multiplier: i32) -> Vec<Field> {
    vec![
        Field::I8(0, 0),
        Field::I32(1, stride),
        Field::I32(2, stride),
        Field::I32(3, multiplier),
        Field::I8(4, 0),
    ]
}

/// Runs a graph on an NHWC input given as a flat vector.
fn run(bytes: Vec<u8>, nhwc: [usize; 4], input: Vec<f32>) -> Vec<Vec<f32>> {
    let model = Model::from_bytes(bytes, "test.tflite").unwrap();
    let device = Device::default();
    let net = GraphNet::from_tflite(&model, &device).unwrap();
    let [n, h, w, c] = nhwc;
    let x = Tensor::<4>::from_data(TensorData::new(input, [n, h, w, c]), &device);
    net.forward(x.permute([0, 3, 1, 2]))
        .unwrap()
        .into_iter()
        .map(|t| t.into_data().try_to_vec::<f32>().unwrap())
        .collect()
}

fn close(got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= 1e-5 * w.abs().max(1.0),
            "{got:?} vs {want:?}"
        );
    }
}

/// The 4×4 ramp 0..15, one channel.
fn ramp(n: usize) -> Vec<f32> {
    (0..n).map(|v| v as f32).collect()
}

/// Conv 3×3 stride 2 SAME on 4×4, then conv 1×1 with RELU6.
fn stride2_conv_graph() -> Vec<u8> {
    let tensors = [
        act(&[1, 4, 4, 1]),
        f32s(&[1, 3, 3, 1], &[1.0; 9]),
        f32s(&[1], &[0.5]),
        act(&[1, 2, 2, 1]),
        f32s(&[1, 1, 1, 1], &[0.1]),
        f32s(&[1], &[-4.0]),
        act(&[1, 2, 2, 1]),
    ];
    let ops = [
        Op {
            code: 0,
            inputs: vec![0, 1, 2],
            outputs: vec![3],
            options: Some((CONV_OPTS, conv_opts(2, 0))),
        },
        Op {
            code: 0,
            inputs: vec![3, 4, 5],
            outputs: vec![6],
            options: Some((CONV_OPTS, conv_opts(1, 3))),
        },
    ];
    // CONV_2D in the old field only, as files before schema 3a have it.
    build(&[(Some(3), None)], &tensors, &ops, &[0], &[3, 6])
}

#[test]
fn stride_2_same_padding_pads_bottom_right() {
    // SAME with stride 2 on 4 pixels: 2 outputs, total padding (2−1)·2 + 3 − 4 = 1, all of
    // it after. Output (0,0) sums rows 0–2 × cols 0–2 of the ramp: 0+1+2+4+5+6+8+9+10 = 45;
    // (0,1) rows 0–2 × cols 2–3: 2+3+6+7+10+11 = 39; (1,0) rows 2–3 × cols 0–2:
    // 8+9+10+12+13+14 = 66; (1,1) rows 2–3 × cols 2–3: 10+11+14+15 = 50; each + 0.5 bias.
    // (Padding one on each side instead would give (0,0) = 0+1+4+5 = 10.)
    // The 1×1 layer: 0.1·x − 4 clamped to [0, 6]: 0.55, 0 (from −0.05), 2.65, 1.05.
    let out = run(stride2_conv_graph(), [1, 4, 4, 1], ramp(16));
    close(&out[0], &[45.5, 39.5, 66.5, 50.5]);
    close(&out[1], &[0.55, 0.0, 2.65, 1.05]);
}

#[test]
fn conv_kernel_layout_is_ohwi() {
    // Kernel 3×3 with a single 1 at row 0, column 2 (OHWI index [0, 0, 2, 0]): output (i, j)
    // reads input (i − 1, j + 1), zero outside. On the 3×3 ramp [[0,1,2],[3,4,5],[6,7,8]]:
    // [[0,0,0],[1,2,0],[4,5,0]]. A kernel read as OWHI would pick (i + 1, j − 1) instead.
    let mut k = [0.0; 9];
    k[2] = 1.0;
    // Then a 1×1 conv of 1 → 3 channels checks the O axis: weights [2, 3, 4] give
    // channels (2x, 3x, 4x), interleaved in NHWC order.
    let tensors = [
        act(&[1, 3, 3, 1]),
        f32s(&[1, 3, 3, 1], &k),
        act(&[1, 3, 3, 1]),
        f32s(&[3, 1, 1, 1], &[2.0, 3.0, 4.0]),
        act(&[1, 3, 3, 3]),
    ];
    let ops = [
        Op {
            code: 0,
            inputs: vec![0, 1, -1],
            outputs: vec![2],
            options: Some((CONV_OPTS, conv_opts(1, 0))),
        },
        Op {
            code: 0,
            inputs: vec![2, 3, -1],
            outputs: vec![4],
            options: Some((CONV_OPTS, conv_opts(1, 0))),
        },
    ];
    let bytes = build(&[(Some(3), Some(3))], &tensors, &ops, &[0], &[2, 4]);
    let out = run(bytes, [1, 3, 3, 1], ramp(9));
    let shifted = [0.0, 0.0, 0.0, 1.0, 2.0, 0.0, 4.0, 5.0, 0.0];
    close(&out[0], &shifted);
    let widened: Vec<f32> = shifted
        .iter()
        .flat_map(|&v| [2.0 * v, 3.0 * v, 4.0 * v])
        .collect();
    close(&out[1], &widened);
}

#[test]
fn depthwise_channels_and_multiplier() {
    // Input 3×3×2: channel 0 the ramp 0..8, channel 1 all ones. Depth multiplier 2, so
    // output channel 2c + m reads input channel c. Kernels (HW, last axis = output channel):
    // out 0: centre 1 (copy of channel 0); out 1: row 0 col 2 (shift as in the conv test);
    // out 2: all ones (on the ones: 4 at corners, 6 at edges, 9 in the centre);
    // out 3: centre −1 (−1 everywhere).
    let mut k = vec![0.0; 9 * 4];
    k[4 * 4] = 1.0;
    k[2 * 4 + 1] = 1.0;
    for i in 0..9 {
        k[i * 4 + 2] = 1.0;
    }
    k[4 * 4 + 3] = -1.0;
    let input: Vec<f32> = (0..9).flat_map(|v| [v as f32, 1.0]).collect();
    let tensors = [
        act(&[1, 3, 3, 2]),
        f32s(&[1, 3, 3, 4], &k),
        f32s(&[4], &[0.0; 4]),
        act(&[1, 3, 3, 4]),
    ];
    let ops = [Op {
        code: 0,
        inputs: vec![0, 1, 2],
        outputs: vec![3],
        options: Some((DW_OPTS, dw_opts(1, 2))),
    }];
    // DEPTHWISE_CONV_2D in the new field only.
    let bytes = build(&[(None, Some(4))], &tensors, &ops, &[0], &[3]);
    let out = run(bytes, [1, 3, 3, 2], input);
    let shifted = [0.0, 0.0, 0.0, 1.0, 2.0, 0.0, 4.0, 5.0, 0.0];
    let counts = [4.0, 6.0, 4.0, 6.0, 9.0, 6.0, 4.0, 6.0, 4.0];
    let want: Vec<f32> = (0..9)
        .flat_map(|i| [i as f32, shifted[i], counts[i], -1.0])
        .collect();
    close(&out[0], &want);
}

#[test]
fn depthwise_stride_2_pads_like_conv() {
    // The stride-2 case of the conv test, as a depthwise layer (multiplier 1): 45, 39, 66, 50.
    let tensors = [
        act(&[1, 4, 4, 1]),
        f32s(&[1, 3, 3, 1], &[1.0; 9]),
        f32s(&[1], &[0.0]),
        act(&[1, 2, 2, 1]),
    ];
    let ops = [Op {
        code: 0,
        inputs: vec![0, 1, 2],
        outputs: vec![3],
        options: Some((DW_OPTS, dw_opts(2, 1))),
    }];
    let bytes = build(&[(Some(4), Some(4))], &tensors, &ops, &[0], &[3]);
    close(
        &run(bytes, [1, 4, 4, 1], ramp(16))[0],
        &[45.0, 39.0, 66.0, 50.0],
    );
}

/// ADD (x + x), MEAN over H and W, FULLY_CONNECTED with float16 weights through
/// DEQUANTIZE, LOGISTIC; and a FULLY_CONNECTED straight on the 4-D sum.
fn head_graph() -> Vec<u8> {
    let tensors = [
        act(&[1, 2, 2, 2]),                                  // 0 input
        act(&[1, 2, 2, 2]),                                  // 1 x + x
        i32s(&[2], &[1, 2]),                                 // 2 axes
        act(&[1, 2]),                                        // 3 mean
        f16s(&[3, 2], &[1.0, 0.0, 0.0, 0.125, 1.0, -0.125]), // 4 fc weights, f16
        act(&[3, 2]),                                        // 5 dequantized
        f32s(&[3], &[0.0, -6.25, 1.0]),                      // 6 fc bias
        act(&[1, 3]),                                        // 7 fc
        act(&[1, 3]),                                        // 8 sigmoid
        f32s(&[2, 8], &one_hots(&[1, 2], 8)),                // 9 picks NHWC 1 and 2
        act(&[1, 2]),                                        // 10 fc on the map
    ];
    let ops = [
        Op {
            code: 0,
            inputs: vec![0, 0],
            outputs: vec![1],
            options: Some((ADD_OPTS, vec![Field::I8(0, 0)])),
        },
        Op {
            code: 1,
            inputs: vec![1, 2],
            outputs: vec![3],
            options: Some((REDUCER_OPTS, vec![Field::I8(0, 0)])),
        },
        Op {
            code: 2,
            inputs: vec![4],
            outputs: vec![5],
            options: None,
        },
        Op {
            code: 3,
            inputs: vec![3, 5, 6],
            outputs: vec![7],
            options: Some((FC_OPTS, vec![Field::I8(0, 0)])),
        },
        Op {
            code: 4,
            inputs: vec![7],
            outputs: vec![8],
            options: None,
        },
        Op {
            code: 3,
            inputs: vec![1, 9, -1],
            outputs: vec![10],
            options: Some((FC_OPTS, vec![Field::I8(0, 0)])),
        },
    ];
    let codes = [
        (Some(0), Some(0)),
        (Some(40), Some(40)),
        (Some(6), Some(6)),
        (Some(9), Some(9)),
        (Some(14), Some(14)),
    ];
    build(&codes, &tensors, &ops, &[0], &[7, 8, 10])
}

fn one_hots(at: &[usize], width: usize) -> Vec<f32> {
    let mut v = vec![0.0; at.len() * width];
    for (r, &c) in at.iter().enumerate() {
        v[r * width + c] = 1.0;
    }
    v
}

#[test]
fn add_mean_fully_connected_logistic() {
    // Input NHWC 2×2×2: channel 0 = 1, 2, 3, 4 and channel 1 = 10, 20, 30, 40 over the
    // pixels. x + x doubles it; the spatial mean is (5, 50). FC rows (1, 0), (0, 0.125),
    // (1, −0.125) — exact in float16 — with bias (0, −6.25, 1): 5, 0, −0.25. Sigmoids:
    // 1 / (1 + e^−5) = 0.9933071, 0.5, 1 / (1 + e^0.25) = 0.4378235.
    // The FC on the 4-D sum flattens NHWC: element 1 is pixel (0,0) channel 1 = 20, element
    // 2 is pixel (0,1) channel 0 = 4 (NCHW order would give 4 and 6).
    let input = vec![1.0, 10.0, 2.0, 20.0, 3.0, 30.0, 4.0, 40.0];
    let out = run(head_graph(), [1, 2, 2, 2], input);
    close(&out[0], &[5.0, 0.0, -0.25]);
    close(&out[1], &[0.993_307_1, 0.5, 0.437_823_5]);
    close(&out[2], &[20.0, 4.0]);
}

#[test]
fn batches_run_independently() {
    // Two crops in one batch give what each gives alone.
    let a = vec![1.0, 10.0, 2.0, 20.0, 3.0, 30.0, 4.0, 40.0];
    let b: Vec<f32> = a.iter().map(|v| v * -0.5).collect();
    let both: Vec<f32> = a.iter().chain(&b).copied().collect();
    let together = run(head_graph(), [2, 2, 2, 2], both);
    let alone_a = run(head_graph(), [1, 2, 2, 2], a);
    let alone_b = run(head_graph(), [1, 2, 2, 2], b);
    for k in 0..3 {
        let joined: Vec<f32> = alone_a[k].iter().chain(&alone_b[k]).copied().collect();
        close(&together[k], &joined);
    }
}

#[test]
fn reader_reports_the_graph() {
    let model = Model::from_bytes(head_graph(), "head.tflite").unwrap();
    assert_eq!(model.version, 3);
    assert_eq!(model.description.as_deref(), Some("egomocap test graph"));
    let sub = model.main().unwrap();
    assert_eq!(sub.name.as_deref(), Some("main"));
    assert_eq!(sub.tensors.len(), 11);
    assert_eq!(sub.tensors[4].dtype, TensorType::Float16);
    assert_eq!(sub.tensors[2].dtype, TensorType::Int32);
    assert_eq!(sub.tensors[9].shape, vec![2, 8]);
    assert_eq!(sub.tensors[9].name, "t9");
    assert_eq!(
        model.tensor_f32(&sub.tensors[4]).unwrap(),
        vec![1.0, 0.0, 0.0, 0.125, 1.0, -0.125]
    );
    let names: Vec<String> = sub.operators.iter().map(|o| o.builtin.name()).collect();
    assert_eq!(
        names,
        [
            "ADD",
            "MEAN",
            "DEQUANTIZE",
            "FULLY_CONNECTED",
            "LOGISTIC",
            "FULLY_CONNECTED"
        ]
    );
    assert_eq!(sub.operators[1].options, Options::Reducer(false));
    assert_eq!(
        (sub.inputs.clone(), sub.outputs.clone()),
        (vec![0], vec![7, 8, 10])
    );

    let conv = Model::from_bytes(stride2_conv_graph(), "conv.tflite").unwrap();
    let op = &conv.main().unwrap().operators[1];
    assert_eq!(op.builtin, BuiltinOp::CONV_2D);
    let Options::Conv2D(o) = op.options else {
        panic!("{op:?}")
    };
    assert_eq!(o.padding, Padding::Same);
    assert_eq!(o.stride, [1, 1]);
    // Dilation is absent from the file: the schema's default 1.
    assert_eq!(o.dilation, [1, 1]);
}

#[test]
fn extended_operator_codes_and_unsupported_ops() {
    // GELU (150) needs the i32 field; the old i8 one holds the placeholder 127.
    let tensors = [act(&[1, 2, 2, 1]), act(&[1, 2, 2, 1])];
    let ops = [Op {
        code: 0,
        inputs: vec![0],
        outputs: vec![1],
        options: None,
    }];
    let bytes = build(&[(Some(127), Some(150))], &tensors, &ops, &[0], &[1]);
    let model = Model::from_bytes(bytes, "gelu.tflite").unwrap();
    assert_eq!(model.main().unwrap().operators[0].builtin, BuiltinOp(150));
    let err = GraphNet::from_tflite(&model, &Device::default()).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("gelu.tflite") && text.contains("BUILTIN_150") && text.contains("byte"),
        "{text}"
    );
}

/// Every prefix and many single-byte corruptions of `bytes` parse to a model or an error
/// with an offset inside the file — never a panic; a model that parses either rebuilds or
/// is refused.
fn survives_damage(bytes: &[u8], step: usize) {
    let device = Device::default();
    let check = |data: Vec<u8>, what: &str| {
        let len = data.len();
        match Model::from_bytes(data, "damaged.tflite") {
            Err(TfliteError::Malformed { offset, .. }) => {
                assert!(offset <= len, "{what}: offset {offset} of {len}")
            }
            Err(e) => panic!("{what}: {e}"),
            Ok(model) => {
                let _ = GraphNet::from_tflite(&model, &device);
            }
        }
    };
    for len in (0..bytes.len()).step_by(step) {
        check(bytes[..len].to_vec(), &format!("prefix {len}"));
    }
    for pos in (0..bytes.len()).step_by(step) {
        for flip in [0x01u8, 0x80, 0xff] {
            let mut data = bytes.to_vec();
            data[pos] ^= flip;
            check(data, &format!("byte {pos} ^ {flip:#x}"));
        }
    }
}

#[test]
fn damaged_files_give_errors_not_panics() {
    survives_damage(&head_graph(), 1);
    survives_damage(&stride2_conv_graph(), 1);
}

#[test]
fn truncation_is_reported_with_its_offset() {
    let bytes = head_graph();
    let mut truncated_errors = 0;
    for len in 0..bytes.len() {
        if let Err(e) = Model::from_bytes(bytes[..len].to_vec(), "cut.tflite") {
            let text = e.to_string();
            assert!(text.starts_with("cut.tflite: byte "), "{text}");
            truncated_errors += 1;
        }
    }
    // The root table and most data sit near the end of a flatbuffer: nearly every cut
    // breaks it (the builder writes back to front).
    assert!(
        truncated_errors > bytes.len() * 9 / 10,
        "{truncated_errors}"
    );
}

#[test]
fn huge_counts_are_refused_before_allocating() {
    // The weights' shape [2, 8] is stored as count 2, then 2 and 8; claim 2^32 − 16 dims.
    let mut bytes = head_graph();
    let pattern: Vec<u8> = [2u32, 2, 8].iter().flat_map(|v| v.to_le_bytes()).collect();
    let at = bytes
        .windows(pattern.len())
        .position(|w| w == pattern)
        .expect("shape vector in the file");
    bytes[at..at + 4].copy_from_slice(&0xffff_fff0u32.to_le_bytes());
    let err = Model::from_bytes(bytes, "huge.tflite").unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains(&format!("byte {at}:")) && text.contains("do not fit"),
        "{text}"
    );
}

#[test]
fn not_a_tflite_file() {
    let err = Model::from_bytes(b"{\"json\": true}".to_vec(), "x.json").unwrap_err();
    assert!(err.to_string().contains("TFL3"), "{err}");
    let err = Model::from_bytes(Vec::new(), "empty").unwrap_err();
    assert!(err.to_string().starts_with("empty: byte 0"), "{err}");
}

#[test]
fn wrong_input_shape_is_an_error() {
    let model = Model::from_bytes(head_graph(), "head.tflite").unwrap();
    let device = Device::default();
    let net = GraphNet::from_tflite(&model, &device).unwrap();
    let x = Tensor::<4>::zeros([1, 2, 3, 2], &device);
    assert!(matches!(
        net.forward(x),
        Err(TfliteError::InputShape { .. })
    ));
}

#[test]
fn export_round_trips_and_refuses_bad_plans() {
    let model = Model::from_bytes(stride2_conv_graph(), "conv.tflite").unwrap();
    let device = Device::default();
    let net = GraphNet::from_tflite(&model, &device).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (config, weights) = (dir.path().join("p.json"), dir.path().join("w.safetensors"));
    net.save(&config, &weights).unwrap();
    let loaded = GraphNet::load(&config, &weights, &device).unwrap();
    let x = Tensor::<4>::from_data(TensorData::new(ramp(16), [1, 1, 4, 4]), &device);
    let out = loaded.forward(x).unwrap();
    let first = out[0].clone().into_data().try_to_vec::<f32>().unwrap();
    close(&first, &[45.5, 39.5, 66.5, 50.5]);

    // A plan whose step reads a tensor nothing computed is refused at load.
    let text = std::fs::read_to_string(&config).unwrap();
    let mut plan: egomocap_tflite::Plan = serde_json::from_str(&text).unwrap();
    if let egomocap_tflite::plan::Step::Conv { input, .. } = &mut plan.steps[1] {
        *input = 5;
    }
    std::fs::write(&config, serde_json::to_string(&plan).unwrap()).unwrap();
    let err = GraphNet::load(&config, &weights, &device).unwrap_err();
    assert!(err.to_string().contains("not computed"), "{err}");
}

/// A graph shaped like MediaPipe's hand landmark network (input `[1, 224, 224, 3]`, outputs
/// `Identity` 63, `Identity_1` 1, `Identity_2` 1, `Identity_3` 63, float16 weights) but tiny:
/// the mean colour through four fully connected layers. Committed as
/// `tests/fixtures/tiny-hand-landmark.tflite` for `egomocap import mediapipe-hands`' tests.
fn tiny_hand_graph() -> Vec<u8> {
    // Weights k/8 and biases k/4: exact in float16.
    let w = |rows: usize, seed: usize| -> Vec<f32> {
        (0..rows * 3)
            .map(|i| ((i * 7 + seed * 3) % 17) as f32 / 8.0 - 1.0)
            .collect()
    };
    let b = |rows: usize, seed: usize| -> Vec<f32> {
        (0..rows)
            .map(|i| ((i + seed) % 9) as f32 / 4.0 - 1.0)
            .collect()
    };
    let mut tensors = vec![act(&[1, 224, 224, 3]), i32s(&[2], &[1, 2]), act(&[1, 3])];
    let mut ops = vec![Op {
        code: 0,
        inputs: vec![0, 1],
        outputs: vec![2],
        options: Some((REDUCER_OPTS, vec![Field::I8(0, 0)])),
    }];
    let mut outputs = Vec::new();
    for (k, rows) in [63usize, 1, 1, 63].into_iter().enumerate() {
        let at = tensors.len() as i32;
        let rows_i = rows as i32;
        tensors.push(f16s(&[rows_i, 3], &w(rows, k)));
        tensors.push(act(&[rows_i, 3]));
        tensors.push(f32s(&[rows_i], &b(rows, k)));
        tensors.push(act(&[1, rows_i]));
        ops.push(Op {
            code: 1,
            inputs: vec![at],
            outputs: vec![at + 1],
            options: None,
        });
        ops.push(Op {
            code: 2,
            inputs: vec![2, at + 1, at + 2],
            outputs: vec![at + 3],
            options: Some((FC_OPTS, vec![Field::I8(0, 0)])),
        });
        if rows == 1 {
            tensors.push(act(&[1, 1]));
            ops.push(Op {
                code: 3,
                inputs: vec![at + 3],
                outputs: vec![at + 4],
                options: None,
            });
            outputs.push(at + 4);
        } else {
            outputs.push(at + 3);
        }
    }
    let names: Vec<(usize, &str)> = outputs
        .iter()
        .zip(["Identity", "Identity_1", "Identity_2", "Identity_3"])
        .map(|(&t, n)| (t as usize, n))
        .collect();
    let codes = [
        (Some(40), Some(40)),
        (Some(6), Some(6)),
        (Some(9), Some(9)),
        (Some(14), Some(14)),
    ];
    build_named(&codes, &tensors, &names, &ops, &[0], &outputs)
}

#[test]
fn the_tiny_hand_fixture_is_the_builders_and_runs_as_the_hand_network() {
    let bytes = tiny_hand_graph();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/tiny-hand-landmark.tflite");
    if std::env::var_os("EGOMOCAP_BLESS").is_some() {
        std::fs::write(&path, &bytes).unwrap();
    }
    let committed = std::fs::read(&path).expect("tests/fixtures/tiny-hand-landmark.tflite");
    assert_eq!(committed, bytes, "rewrite it with EGOMOCAP_BLESS=1");
    let model = Model::from_bytes(bytes, "tiny.tflite").unwrap();
    let device = Device::default();
    let net = egomocap_tflite::HandLandmarkNet::from_graph(
        GraphNet::from_tflite(&model, &device).unwrap(),
    )
    .unwrap();
    // A uniform crop of colour (0.25, 0.5, 1): the mean is that colour, so the presence is
    // sigmoid(w · (0.25, 0.5, 1) + b) with the weights of the second layer, worked out here.
    let x = Tensor::<4>::ones([1, 3, 224, 224], &device)
        * Tensor::<1>::from_data(TensorData::new(vec![0.25f32, 0.5, 1.0], [3]), &device)
            .reshape([1, 3, 1, 1]);
    let out = net.forward(x).unwrap();
    let w: Vec<f32> = (0..3)
        .map(|i| ((i * 7 + 3) % 17) as f32 / 8.0 - 1.0)
        .collect();
    // Bias row 0 of output 1: ((0 + 1) mod 9)/4 − 1.
    let z = 0.25 * w[0] + 0.5 * w[1] + w[2] + 0.25 - 1.0;
    let p = out.presence.into_data().try_to_vec::<f32>().unwrap()[0];
    close(&[p], &[1.0 / (1.0 + (-z).exp())]);
    // And float16 storage of its weights round-trips; a graph with 0.1 in it is refused.
    let dir = tempfile::tempdir().unwrap();
    let (c, wt) = (dir.path().join("p.json"), dir.path().join("w.safetensors"));
    net.graph
        .save_as(&c, &wt, egomocap_tflite::WeightStorage::F16)
        .unwrap();
    GraphNet::load(&c, &wt, &device).unwrap();
    let conv = GraphNet::from_tflite(
        &Model::from_bytes(stride2_conv_graph(), "conv.tflite").unwrap(),
        &device,
    )
    .unwrap();
    let err = conv
        .save_as(&c, &wt, egomocap_tflite::WeightStorage::F16)
        .unwrap_err();
    assert!(err.to_string().contains("convs.1.weight"), "{err}");
}
