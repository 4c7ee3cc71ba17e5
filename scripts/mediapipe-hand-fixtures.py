#!/usr/bin/env python3
"""Reference outputs of MediaPipe's hand landmark network for egomocap-tflite's parity test.

Runs `hand_landmark_full.tflite` (from the `mediapipe` 0.10.14 wheel, Apache-2.0) in a TFLite
interpreter on three deterministic 224x224 crops and writes, under
crates/tflite/tests/fixtures/:

  hand-inputs.npz        the crops as uint8 HWC RGB (`noise`, `gradient`, `blob`); the network
                         input is `uint8 / 255` in float32, computed the same way in Rust
  hand-reference.json    per crop: all four outputs from TFLite's reference kernels
                         (BUILTIN_REF) and from its default CPU path (XNNPACK), and samples of
                         a few intermediate tensors (reference kernels)
  hand-graph.json        the graph as the interpreter and the `tflite` package read it
                         (operators, their options, tensor names, shapes and types), so the
                         Rust reader is checked against readers it shares no code with

Usage: python3 scripts/mediapipe-hand-fixtures.py [--model-dir DIR]

DIR (default $EGOMOCAP_MEDIAPIPE_DIR, else /work/dl) must hold hand_landmark_full.tflite;
with --fetch the script downloads the wheel with pip and extracts the .tflite files there.
Missing Python packages are installed into a private virtual environment
($EGOMOCAP_MEDIAPIPE_VENV, default /tmp/egomocap-mediapipe-venv) and the script re-runs itself
in it, so the user's Python is left alone.
"""

import argparse
import hashlib
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FIXTURES = REPO / "crates" / "tflite" / "tests" / "fixtures"
WHEEL = "mediapipe==0.10.14"
MODEL = "hand_landmark_full.tflite"
# The interpreters tried, newest first: each is the same TFLite runtime under another name.
INTERPRETERS = ["ai-edge-litert", "tflite-runtime", "tensorflow"]
VENV = Path(os.environ.get("EGOMOCAP_MEDIAPIPE_VENV", "/tmp/egomocap-mediapipe-venv"))
# Intermediate tensors sampled per crop: this many evenly spaced values of each, so the
# fixtures stay small while a wrong layout (NHWC against NCHW) or padding still shows.
SAMPLES = 256


def have_packages():
    try:
        import numpy  # noqa: F401
        import tflite  # noqa: F401
    except ImportError:
        return False
    return load_interpreter() is not None


def load_interpreter():
    """The Interpreter class and its op-resolver enum of the first runtime that imports."""
    try:
        from ai_edge_litert import interpreter as m

        return m.Interpreter, m.OpResolverType
    except ImportError:
        pass
    try:
        from tflite_runtime import interpreter as m

        return m.Interpreter, m.OpResolverType
    except ImportError:
        pass
    try:
        import tensorflow as tf

        return tf.lite.Interpreter, tf.lite.experimental.OpResolverType
    except ImportError:
        return None


def bootstrap():
    """Re-runs this script in a private venv that has numpy, tflite and an interpreter."""
    if Path(sys.prefix).resolve() == VENV.resolve():
        sys.exit("the private venv still lacks numpy, tflite or a TFLite interpreter")
    python = VENV / "bin" / "python"
    if not python.exists():
        subprocess.check_call([sys.executable, "-m", "venv", str(VENV)])
    pip = [str(python), "-m", "pip", "install", "--quiet"]
    subprocess.check_call(pip + ["numpy", "tflite"])
    for name in INTERPRETERS:
        if subprocess.call(pip + [name]) == 0:
            print(f"installed {name}", file=sys.stderr)
            break
    else:
        sys.exit(f"none of {INTERPRETERS} installs for this Python")
    os.execv(str(python), [str(python), __file__] + sys.argv[1:])


def fetch(model_dir):
    """Downloads the mediapipe wheel and extracts its hand and palm .tflite files."""
    model_dir.mkdir(parents=True, exist_ok=True)
    subprocess.check_call(
        [sys.executable, "-m", "pip", "download", WHEEL, "--no-deps", "--only-binary=:all:",
         "--python-version", "3.11", "--platform", "manylinux_2_17_x86_64", "-d", str(model_dir)]
    )
    wheel = next(model_dir.glob("mediapipe-0.10.14-*.whl"))
    with zipfile.ZipFile(wheel) as z:
        for name in z.namelist():
            if name.endswith(".tflite") and ("hand_landmark" in name or "palm_detection" in name):
                (model_dir / Path(name).name).write_bytes(z.read(name))


def crops():
    """Three deterministic 224x224 RGB crops, uint8 HWC."""
    import numpy as np

    side = 224
    noise = np.random.default_rng(52).integers(0, 256, size=(side, side, 3), dtype=np.uint8)

    y, x = np.mgrid[0:side, 0:side].astype(np.float64)
    gradient = np.stack([x / (side - 1), y / (side - 1), (x + y) / (2 * (side - 1))], axis=-1)
    gradient = np.round(gradient * 255).astype(np.uint8)

    # A hand-like blob on a dark background: a palm ellipse and five finger capsules with soft
    # edges, so the network sees something closer to its training data than noise.
    def capsule(ax, ay, bx, by, r):
        px, py = x - ax, y - ay
        dx, dy = bx - ax, by - ay
        t = np.clip((px * dx + py * dy) / (dx * dx + dy * dy), 0, 1)
        d = np.hypot(px - t * dx, py - t * dy)
        return np.clip((r - d) / 3 + 0.5, 0, 1)

    palm = np.clip((1 - np.hypot((x - 112) / 48, (y - 140) / 56)) * 12 + 0.5, 0, 1)
    fingers = [
        (80, 130, 40, 95, 12),
        (95, 100, 85, 30, 10),
        (112, 96, 112, 20, 10),
        (128, 100, 140, 32, 10),
        (142, 110, 165, 55, 9),
    ]
    mask = palm
    for f in fingers:
        mask = np.maximum(mask, capsule(*f))
    shade = 0.75 + 0.25 * (1 - y / side)
    skin = np.array([224, 172, 140], dtype=np.float64)
    back = np.array([30, 40, 55], dtype=np.float64)
    blob = mask[..., None] * skin * shade[..., None] + (1 - mask[..., None]) * back
    blob = np.round(blob).astype(np.uint8)
    return {"noise": noise, "gradient": gradient, "blob": blob}


def to_input(image):
    import numpy as np

    # float32 division, the same operation the Rust test performs on each byte.
    return (image.astype(np.float32) / np.float32(255.0))[None]


def run(interpreter, image):
    interpreter.set_tensor(interpreter.get_input_details()[0]["index"], to_input(image))
    interpreter.invoke()
    return {
        d["name"]: interpreter.get_tensor(d["index"]).reshape(-1).tolist()
        for d in interpreter.get_output_details()
    }


def sampled(values):
    import numpy as np

    flat = values.reshape(-1)
    idx = np.unique(np.linspace(0, flat.size - 1, min(SAMPLES, flat.size)).astype(np.int64))
    return {"flat_index": idx.tolist(), "values": flat[idx].astype(np.float64).tolist()}


def graph_summary(path, interpreter):
    """Operators, options and tensors as two independent readers see them."""
    import tflite

    data = path.read_bytes()
    model = tflite.Model.GetRootAsModel(data, 0)
    sub = model.Subgraphs(0)
    names = {v: k for k, v in tflite.BuiltinOperator.__dict__.items() if not k.startswith("_")}
    pad = {tflite.Padding.SAME: "same", tflite.Padding.VALID: "valid"}
    ops = []
    for i in range(sub.OperatorsLength()):
        op = sub.Operators(i)
        code = model.OperatorCodes(op.OpcodeIndex())
        builtin = max(code.BuiltinCode(), code.DeprecatedBuiltinCode())
        entry = {
            "op": names[builtin],
            "inputs": op.InputsAsNumpy().tolist(),
            "outputs": op.OutputsAsNumpy().tolist(),
        }
        table = op.BuiltinOptions()
        if builtin == tflite.BuiltinOperator.CONV_2D:
            o = tflite.Conv2DOptions()
            o.Init(table.Bytes, table.Pos)
            entry.update(padding=pad[o.Padding()], stride=[o.StrideH(), o.StrideW()],
                         dilation=[o.DilationHFactor(), o.DilationWFactor()],
                         activation=o.FusedActivationFunction())
        elif builtin == tflite.BuiltinOperator.DEPTHWISE_CONV_2D:
            o = tflite.DepthwiseConv2DOptions()
            o.Init(table.Bytes, table.Pos)
            entry.update(padding=pad[o.Padding()], stride=[o.StrideH(), o.StrideW()],
                         dilation=[o.DilationHFactor(), o.DilationWFactor()],
                         depth_multiplier=o.DepthMultiplier(),
                         activation=o.FusedActivationFunction())
        elif builtin == tflite.BuiltinOperator.ADD:
            o = tflite.AddOptions()
            o.Init(table.Bytes, table.Pos)
            entry.update(activation=o.FusedActivationFunction())
        elif builtin == tflite.BuiltinOperator.FULLY_CONNECTED:
            o = tflite.FullyConnectedOptions()
            o.Init(table.Bytes, table.Pos)
            entry.update(activation=o.FusedActivationFunction(), keep_num_dims=o.KeepNumDims())
        elif builtin == tflite.BuiltinOperator.MEAN:
            o = tflite.ReducerOptions()
            o.Init(table.Bytes, table.Pos)
            entry.update(keep_dims=o.KeepDims())
        ops.append(entry)
    types = {v: k for k, v in tflite.TensorType.__dict__.items() if not k.startswith("_")}
    tensors = []
    for i in range(sub.TensorsLength()):
        t = sub.Tensors(i)
        tensors.append({
            "name": t.Name().decode(),
            "shape": t.ShapeAsNumpy().tolist() if t.ShapeLength() else [],
            "type": types[t.Type()],
            "buffer": t.Buffer(),
            "buffer_bytes": model.Buffers(t.Buffer()).DataLength(),
        })
    # The interpreter's own view of the same graph, as a cross-check of the `tflite` package.
    # (It appends scratch tensors of its own after the file's, hence the index look-up.)
    details = {d["index"]: d for d in interpreter.get_tensor_details()}
    for i, t in enumerate(tensors):
        d = details[i]
        assert d["name"] == t["name"] and d["shape"].tolist() == t["shape"], (d, t)
    return {
        "version": model.Version(),
        "description": model.Description().decode(),
        "operator_codes": [
            {"deprecated_builtin_code": model.OperatorCodes(i).DeprecatedBuiltinCode(),
             "builtin_code": model.OperatorCodes(i).BuiltinCode(),
             "version": model.OperatorCodes(i).Version()}
            for i in range(model.OperatorCodesLength())
        ],
        "inputs": sub.InputsAsNumpy().tolist(),
        "outputs": sub.OutputsAsNumpy().tolist(),
        "operators": ops,
        "tensors": tensors,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model-dir", type=Path,
                        default=Path(os.environ.get("EGOMOCAP_MEDIAPIPE_DIR", "/work/dl")))
    parser.add_argument("--fetch", action="store_true", help="download the wheel first")
    args = parser.parse_args()
    if not have_packages():
        bootstrap()
    import numpy as np

    if args.fetch:
        fetch(args.model_dir)
    path = args.model_dir / MODEL
    if not path.exists():
        sys.exit(f"{path} is missing: run with --fetch, or see docs/mediapipe-hands.md")
    Interpreter, Resolver = load_interpreter()

    reference = Interpreter(model_path=str(path),
                            experimental_op_resolver_type=Resolver.BUILTIN_REF,
                            experimental_preserve_all_tensors=True)
    reference.allocate_tensors()
    default = Interpreter(model_path=str(path))
    default.allocate_tensors()

    graph = graph_summary(path, reference)
    ops = graph["operators"]
    # Intermediates: the first convolution (stride 2, asymmetric SAME padding), the first
    # depthwise convolution, the first and last residual ADD, and the pooled features.
    first = lambda name: next(o for o in ops if o["op"] == name)["outputs"][0]  # noqa: E731
    last = lambda name: [o for o in ops if o["op"] == name][-1]["outputs"][0]  # noqa: E731
    traced = [first("CONV_2D"), first("DEPTHWISE_CONV_2D"), first("ADD"), last("ADD"),
              first("MEAN")]

    images = crops()
    FIXTURES.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(FIXTURES / "hand-inputs.npz", **images)
    out = {
        "model": MODEL,
        "model_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "input": "uint8 HWC RGB from hand-inputs.npz, as float32 value / 255, NHWC (1,224,224,3)",
        "crops": {},
    }
    for name, image in images.items():
        ref = run(reference, image)
        inter = {}
        for t in traced:
            values = reference.get_tensor(t)
            inter[graph["tensors"][t]["name"]] = {
                "tensor": t, "shape_nhwc": list(values.shape), **sampled(values)}
        out["crops"][name] = {
            "reference_kernels": ref,
            "default_kernels": run(default, image),
            "intermediates": inter,
        }
    (FIXTURES / "hand-reference.json").write_text(json.dumps(out, indent=1) + "\n")
    (FIXTURES / "hand-graph.json").write_text(json.dumps(graph, separators=(",", ":")) + "\n")
    for name, crop in out["crops"].items():
        a = np.array(crop["reference_kernels"]["Identity"])
        b = np.array(crop["default_kernels"]["Identity"])
        print(f"{name}: presence {crop['reference_kernels']['Identity_1'][0]:.4f}, "
              f"reference vs default kernels max |d| landmarks {np.abs(a - b).max():.3g}")


if __name__ == "__main__":
    main()
