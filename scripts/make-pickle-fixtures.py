#!/usr/bin/env python3
"""Writes the pickle and .pth fixtures of crates/pickle and the values the Rust tests expect.

Every fixture is written by Python's own pickle module, numpy and torch (torch.save), so the
Rust reader is tested against what those programs really produce. The expected values in
expected.json are computed here, in Python, from the objects that were pickled: the Rust tests
never derive an expected value from the reader under test.

Usage (from the repository root):

    pip install numpy torch      # torch from PyPI pulls its CUDA libraries, about 3 GB
    python3 scripts/make-pickle-fixtures.py

The script is deterministic (fixed seeds, fixed insertion orders), so running it again rewrites
the same files, apart from the `.data/serialization_id` record torch puts in each archive.
"""

import collections
import datetime
import io
import json
import os
import pickle
import struct
import sys
import zipfile

try:
    import numpy as np
except ImportError:
    sys.exit("numpy is missing: pip install numpy")
try:
    import torch
except ImportError:
    sys.exit("torch is missing: pip install torch (from PyPI; about 3 GB with its CUDA libraries)")

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "crates", "pickle", "tests", "fixtures")

# Arrays with more elements than this are described by a summary (sum, first and last elements)
# instead of every element, to keep expected.json readable.
FULL_DATA_LIMIT = 256


def dtype_name(dt):
    """The name the Rust reader gives a dtype: numpy's name, without its byte order."""
    return {"float16": "float16", "float32": "float32", "float64": "float64", "int8": "int8",
            "int16": "int16", "int32": "int32", "int64": "int64", "uint8": "uint8",
            "uint16": "uint16", "uint32": "uint32", "uint64": "uint64", "bool": "bool",
            "bfloat16": "bfloat16"}[dt]


def plain(x):
    """A numpy or torch element as a JSON number or bool."""
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    return float(x)


def describe_elements(values, dtype, shape):
    """An array's elements in C order: every one when few, else a summary."""
    flat = [plain(v) for v in values]
    out = {"t": "array", "dtype": dtype, "shape": list(shape)}
    if len(flat) <= FULL_DATA_LIMIT:
        out["data"] = flat
    else:
        out["sum"] = float(sum(float(v) for v in flat))
        out["head"] = flat[:16]
        out["tail"] = flat[-16:]
    return out


def enc_array(a):
    dt = a.dtype
    return describe_elements(np.ascontiguousarray(a).reshape(-1).tolist(), dtype_name(dt.newbyteorder("=").name), a.shape)


def enc_float(f):
    return {"t": "float", "bits": struct.pack(">d", f).hex()}


class Point:
    """An unknown class (to the reader): it must come back as an object with its state."""

    def __init__(self, x, y):
        self.x = x
        self.y = y


def enc(obj, proto):
    """The value tree the Rust reader must produce for `obj` pickled with protocol `proto`."""
    if obj is None:
        return {"t": "none"}
    if isinstance(obj, (bool, np.bool_)) and not isinstance(obj, np.ndarray):
        if isinstance(obj, np.bool_):
            return enc_array(np.asarray(obj))
        return {"t": "bool", "v": obj}
    if isinstance(obj, np.generic):
        return enc_array(np.asarray(obj))
    if isinstance(obj, np.ndarray):
        return enc_array(obj)
    if isinstance(obj, np.dtype):
        return {"t": "dtype", "dtype": dtype_name(obj.newbyteorder("=").name), "big_endian": obj.byteorder == ">"}
    if isinstance(obj, int):
        if -(2**63) <= obj < 2**63:
            return {"t": "int", "v": str(obj)}
        # Beyond i64 the reader keeps the little-endian two's-complement bytes the stream holds.
        return {"t": "bigint", "le": pickle.encode_long(obj).hex()}
    if isinstance(obj, float):
        return enc_float(obj)
    if isinstance(obj, str):
        return {"t": "str", "v": obj}
    if isinstance(obj, (bytes, bytearray)):
        return {"t": "bytes", "hex": bytes(obj).hex()}
    if isinstance(obj, tuple):
        return {"t": "tuple", "items": [enc(x, proto) for x in obj]}
    if isinstance(obj, list):
        return {"t": "list", "items": [enc(x, proto) for x in obj]}
    if isinstance(obj, frozenset):
        return {"t": "frozenset", "items": [enc(x, proto) for x in obj]}
    if isinstance(obj, set):
        return {"t": "set", "items": [enc(x, proto) for x in obj]}
    if isinstance(obj, dict):  # OrderedDict too: the reader turns it into a plain ordered dict
        return {"t": "dict", "items": [[enc(k, proto), enc(v, proto)] for k, v in obj.items()]}
    # Any other object: what its __reduce_ex__ tells pickle to write.
    red = obj.__reduce_ex__(proto)
    func, args = red[0], red[1]
    state = red[2] if len(red) > 2 else None
    if getattr(func, "__name__", "") == "__newobj__":
        # copyreg.__newobj__(cls, *args) is written as NEWOBJ: the class, then the rest.
        func, args = args[0], args[1:]
    return {"t": "object", "module": func.__module__, "name": func.__qualname__,
            "args": enc(tuple(args), proto), "state": None if state is None else enc(state, proto)}


def basic_object():
    shared = ["shared", 1]
    many_strings = ["s%03d" % i for i in range(300)]
    return {
        "none": None,
        "true": True,
        "false": False,
        "ints": [0, 1, -1, 255, 256, 65535, 65536, -(2**31), 2**31 - 1, 2**31, 2**63 - 1, -(2**63)],
        "big": 2**70,
        "neg_big": -(2**70) - 5,
        "floats": [0.0, -0.0, 1.5, -2.25, 1e-300, 1e300, float("inf"), float("-inf"), float("nan")],
        "str": "h\u00e9llo \u2713 \U0001F600",
        "empty_str": "",
        "long_str": "x" * 300,
        "bytes": b"\x00\x01\xff",
        "empty_bytes": b"",
        "long_bytes": bytes(range(256)) * 2,
        "bytearray": bytearray(b"abc"),
        "tuple0": (),
        "tuple1": (1,),
        "tuple2": (1, "two"),
        "tuple3": (1, 2, 3),
        "tuple5": (1, 2, 3, 4, (5,)),
        "nested": [1, [2, [3, []]], {"k": (None, [])}],
        "set": {1, 2, 3},
        "empty_set": set(),
        "frozenset": frozenset({"a", "b"}),
        "shared_a": shared,
        "shared_b": shared,
        1: "int key",
        (1, 2): "tuple key",
        None: "none key",
        2.5: "float key",
        "ordered": collections.OrderedDict([("b", 1), ("a", 2)]),
        # Past pickle's batch of 1,000: APPENDS and SETITEMS come twice.
        "many": list(range(1003)),
        "many_dict": {i: -i for i in range(1001)},
        "many_strings": many_strings + many_strings[::-1],
        "point": Point(1, [2.5]),
        "date": datetime.date(2024, 6, 17),
        "complex": complex(1.0, -2.0),
    }


def arrays_object():
    rng = np.random.default_rng(7)
    c = np.arange(24, dtype=np.float64).reshape(2, 3, 4) - 3.5
    return {
        "f32": rng.standard_normal((2, 3)).astype(np.float32),
        "f64": np.array([1.0, -2.5, 1e-300, 3.25]),
        "i32": np.arange(-4, 4, dtype=np.int32).reshape(2, 2, 2),
        "i64": np.array([-(2**62), 0, 2**62 + 7], dtype=np.int64),
        "u8": np.array([[0, 1, 254, 255]], dtype=np.uint8),
        "bool": np.array([True, False, True, True]),
        "f16": np.array([0.5, -1.0, 65504.0, 6.1035156e-05], dtype=np.float16),
        "i8": np.array([-128, 127, 0], dtype=np.int8),
        "u16": np.array([0, 65535], dtype=np.uint16),
        "be_f32": np.arange(6, dtype=">f4").reshape(2, 3) * 0.5,
        "be_i64": np.array([1, -2, 2**40], dtype=">i8"),
        "be_f64": np.array([[1.5, -0.25]], dtype=">f8"),
        "fortran_f64": np.asfortranarray(np.arange(12, dtype=np.float64).reshape(3, 4)),
        "fortran_i32_3d": np.asfortranarray(np.arange(24, dtype=np.int32).reshape(2, 3, 4)),
        "fortran_be_f4": np.asfortranarray(np.arange(6, dtype=">f4").reshape(2, 3)),
        "zero_d": np.array(3.5),
        "zero_d_i64": np.array(-9, dtype=np.int64),
        "empty": np.zeros((0, 3), dtype=np.float32),
        "empty_1d": np.array([], dtype=np.int64),
        "strided": c[:, ::2, 1:],
        "transposed": c.transpose(2, 0, 1),
        "scalar_f32": np.float32(1.25),
        "scalar_f64": np.float64(-0.1),
        "scalar_i64": np.int64(-7),
        "scalar_bool": np.bool_(True),
        "scalar_u8": np.uint8(200),
        "dtype_be": np.dtype(">f8"),
        "dtype_i4": np.dtype("i4"),
        "big": rng.standard_normal((20, 30)).astype(np.float32),
    }


def sceneego_body():
    """Like SceneEgo's local_pose_gt.pkl: a list of {ext_id, ego_pose_gt (15, 3) | None, calib_board_pose}."""
    rng = np.random.default_rng(11)
    frames = []
    for i, ext_id in enumerate([1200, 1201, 1202]):
        frames.append({
            "ext_id": ext_id,
            "ego_pose_gt": None if i == 1 else rng.standard_normal((15, 3)),
            "calib_board_pose": np.eye(4) + i,
        })
    return frames


def sceneego_hands():
    """Like SceneEgo's local_pose_gt_with_hand.pkl: 69 studio joints per frame."""
    rng = np.random.default_rng(12)
    return [{
        "ext_id": 3000 + i,
        "ego_pose_gt": rng.standard_normal((69, 3)),
        "ext_pose_gt": rng.standard_normal((69, 3)),
        "ego_camera_pose": np.eye(4),
    } for i in range(2)]


def egowholebody_old():
    """Like renderpeople_mixamo_labels_old.pkl: {metainfo, data_list: [ {paths, mo2cap2_local_joints} ]}."""
    rng = np.random.default_rng(13)
    return {
        "metainfo": {"dataset_name": "renderpeople_mixamo", "joint_type": "mo2cap2"},
        "data_list": [{
            "img_path": "render_people_claudia/walk/img/%d.jpg" % (1 + 5 * i),
            "seg_path": "render_people_claudia/walk/seg/%04d.jpg" % i,
            "depth_path": "render_people_claudia/walk/depth/%04d.exr" % i,
            "mo2cap2_local_joints": rng.standard_normal((15, 3)).astype(np.float32),
        } for i in range(3)],
    }


def egowholebody_new():
    """Like the new-format labels: data_list = {identity: {motion: [ {camera_info, 73 joints} ]}}."""
    rng = np.random.default_rng(14)
    def frame(i):
        return {
            "img_path": "img/%d.jpg" % (1 + 5 * i),
            "seg_path": "seg/%04d.jpg" % i,
            "depth_path": "depth/%04d.exr" % i,
            "camera_info": np.eye(4, dtype=np.float32),
            "renderpeople_local_joints": rng.standard_normal((73, 3)).astype(np.float32),
            "renderpeople_joints": rng.standard_normal((73, 3)).astype(np.float32),
        }
    return {"metainfo": {}, "data_list": {"claudia": {"walk": [frame(0), frame(1)]}}}


def globalego():
    """Like GlobalEgoMocap's ground truth: a list of (15, 3) poses."""
    rng = np.random.default_rng(15)
    return [rng.standard_normal((15, 3)) for _ in range(4)]


class Numpy1Pickler(pickle._Pickler):
    """Writes numpy's globals under numpy 1's module names (numpy.core.*), as pickles made with
    numpy 1 have them; numpy 2 writes numpy._core.*. The pure-Python pickler is used because
    only it lets save_global be overridden."""

    def save_global(self, obj, name=None):
        module = getattr(obj, "__module__", None) or ""
        if module.startswith("numpy._core"):
            module = "numpy.core" + module[len("numpy._core"):]
            name = name or obj.__qualname__
            if self.proto >= 4:
                self.save(module)
                self.save(name)
                self.write(pickle.STACK_GLOBAL)
            else:
                self.write(pickle.GLOBAL + bytes(module + "\n" + name + "\n", "utf-8"))
            self.memoize(obj)
            return
        super().save_global(obj, name)


def numpy1_dumps(obj, proto):
    buf = io.BytesIO()
    Numpy1Pickler(buf, protocol=proto).dump(obj)
    return buf.getvalue()


class Tiny(torch.nn.Module):
    """A model with the reference checkpoint's key layout (backbone.patch_embed.proj, blocks.N.attn.qkv,
    keypoint_head ...) at toy sizes."""

    def __init__(self):
        super().__init__()
        self.backbone = torch.nn.Module()
        self.backbone.patch_embed = torch.nn.Module()
        self.backbone.patch_embed.proj = torch.nn.Conv2d(3, 8, kernel_size=4, stride=4)
        self.backbone.pos_embed = torch.nn.Parameter(torch.randn(1, 5, 8))
        self.backbone.fisheye2sphere = torch.nn.Module()
        self.backbone.fisheye2sphere.patches_2d = torch.nn.Parameter(torch.randn(4, 2, 2, 2), requires_grad=False)
        block = torch.nn.Module()
        block.norm1 = torch.nn.LayerNorm(8, eps=1e-6)
        block.attn = torch.nn.Module()
        block.attn.qkv = torch.nn.Linear(8, 24)
        block.attn.proj = torch.nn.Linear(8, 8)
        self.backbone.blocks = torch.nn.ModuleList([block])
        self.keypoint_head = torch.nn.Module()
        self.keypoint_head.bn = torch.nn.BatchNorm2d(4)
        self.keypoint_head.final_layer = torch.nn.Conv2d(8, 4, kernel_size=1)


def torch_checkpoint():
    torch.manual_seed(5)
    model = Tiny()
    sd = model.state_dict()
    base = torch.arange(60, dtype=torch.float32).reshape(6, 10) / 7.0
    # Entries that exercise the reader beyond contiguous float32: views with strides and an
    # offset into a shared storage, and every supported dtype.
    sd["extra.transposed"] = base.t()                      # stride (1, 10)
    sd["extra.sliced"] = base[1:5:2, 3::3]                 # offset 13, stride (20, 3)
    sd["extra.same_storage"] = base[2]                     # offset 20 of the same storage
    sd["extra.expanded"] = torch.tensor([1.5, -2.0]).reshape(2, 1).expand(2, 3)  # stride (1, 0)
    sd["extra.f16"] = torch.tensor([0.5, -1.25, 1000.0], dtype=torch.float16)
    sd["extra.bf16"] = torch.tensor([0.5, -1.25, 3.0e38], dtype=torch.bfloat16)
    sd["extra.f64"] = torch.tensor([[1e-300, -2.5]], dtype=torch.float64)
    sd["extra.i64"] = torch.tensor([-(2**40), 3], dtype=torch.int64)
    sd["extra.i32"] = torch.tensor([7, -8], dtype=torch.int32)
    sd["extra.u8"] = torch.tensor([0, 255], dtype=torch.uint8)
    sd["extra.bool"] = torch.tensor([True, False, True])
    sd["extra.scalar"] = torch.tensor(2.75)
    sd["extra.empty"] = torch.zeros(0, 4)
    ckpt = {
        "meta": {"epoch": 7, "mmpose_version": "0.24.0", "lr": [0.001, 0.0005]},
        "state_dict": sd,
        "param": torch.nn.Parameter(torch.tensor([[1.0, 2.0], [3.0, 4.0]])),
        "list_of_tensors": [torch.tensor([9], dtype=torch.int64), torch.ones(1, 2)],
    }
    return ckpt


def torch_flatten(obj, prefix=""):
    """The (dotted key, tensor) pairs the Rust flattening helper must produce, in order."""
    out = []
    if isinstance(obj, torch.Tensor):
        out.append((prefix, obj))
    elif isinstance(obj, dict):
        for k, v in obj.items():
            out += torch_flatten(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            out += torch_flatten(v, f"{prefix}.{i}" if prefix else str(i))
    return out


def enc_tensor(t):
    name = str(t.dtype).replace("torch.", "").replace("bool", "bool")
    values = t.detach().contiguous().reshape(-1)
    if t.dtype == torch.bfloat16:
        values = values.to(torch.float32)  # exact: every bfloat16 is a float32
    return describe_elements(values.tolist(), dtype_name(name), tuple(t.shape))


def write(name, data):
    with open(os.path.join(OUT, name), "wb") as f:
        f.write(data)


def main():
    os.makedirs(OUT, exist_ok=True)
    # "pickles" names, for each fixture, its tree in "trees": the protocols differ in how they
    # write a value, not in the value.
    expected = {"pickles": {}, "trees": {}, "torch": {}}

    def add(name, tree_name, tree):
        assert expected["trees"].setdefault(tree_name, tree) == tree, tree_name
        expected["pickles"][name] = tree_name

    for proto in (2, 3, 4, 5):
        obj = basic_object()
        write(f"basic_p{proto}.pkl", pickle.dumps(obj, protocol=proto))
        add(f"basic_p{proto}.pkl", "basic", enc(obj, proto))
        arr = arrays_object()
        write(f"arrays_p{proto}.pkl", pickle.dumps(arr, protocol=proto))
        add(f"arrays_p{proto}.pkl", "arrays", enc(arr, proto))
    for proto in (2, 4):
        arr = arrays_object()
        data = numpy1_dumps(arr, proto)
        assert b"numpy.core" in data and b"numpy._core" not in data
        write(f"arrays_numpy1_p{proto}.pkl", data)
        add(f"arrays_numpy1_p{proto}.pkl", "arrays", enc(arr, proto))

    # Dataset-shaped pickles (reference-method section 7), with the protocols such files
    # most likely have: Python 3's default (4) and the Python 2 era's 2.
    for name, make, proto in [
        ("sceneego_local_pose_gt.pkl", sceneego_body, 4),
        ("sceneego_local_pose_gt_with_hand.pkl", sceneego_hands, 4),
        ("egowholebody_labels_old.pkl", egowholebody_old, 4),
        ("egowholebody_labels_new.pkl", egowholebody_new, 2),
        ("globalego_gt.pkl", globalego, 2),
    ]:
        obj = make()
        write(name, pickle.dumps(obj, protocol=proto))
        add(name, name, enc(obj, proto))

    # A list that contains itself: the reader must refuse it rather than loop.
    cyclic = []
    cyclic.append(cyclic)
    write("cyclic.pkl", pickle.dumps(cyclic, protocol=4))

    ckpt = torch_checkpoint()
    path = os.path.join(OUT, "state_dict.pth")
    torch.save(ckpt, path)
    flat = torch_flatten(ckpt)
    assert not ckpt["state_dict"]["extra.transposed"].is_contiguous()
    expected["torch"]["state_dict.pth"] = [[k, enc_tensor(t)] for k, t in flat]
    expected["torch_views"] = {k: {"stride": list(t.stride()), "offset": t.storage_offset(),
                                   "requires_grad": bool(t.requires_grad),
                                   "parameter": isinstance(t, torch.nn.Parameter)} for k, t in flat}

    # The same archive with its records deflated: torch never compresses, but a re-zipped
    # checkpoint may be.
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(os.path.join(OUT, "state_dict_deflated.pth"), "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            dst.writestr(info.filename, src.read(info.filename))
    expected["torch"]["state_dict_deflated.pth"] = expected["torch"]["state_dict.pth"]

    # The pre-1.6 format (a pickle stream, not a zip): the reader names it as out of scope.
    torch.save({"w": torch.ones(2)}, os.path.join(OUT, "legacy.pth"), _use_new_zipfile_serialization=False)

    write_hand_made(expected)

    with open(os.path.join(OUT, "expected.json"), "w") as f:
        json.dump(expected, f, sort_keys=True, separators=(",", ":"))
        f.write("\n")



class Storage:
    """A storage of a hand-made .pth archive: pickled as torch's persistent id."""

    def __init__(self, storage_type, key, numel):
        self.storage_type, self.key, self.numel = storage_type, key, numel


class View:
    """A tensor of a hand-made archive: pickled as torch's _rebuild_tensor_v2 call."""

    def __init__(self, storage, offset, size, stride):
        self.args = (storage, offset, tuple(size), tuple(stride), False, collections.OrderedDict())

    def __reduce__(self):
        return (torch._utils._rebuild_tensor_v2, self.args)


class TorchPickler(pickle.Pickler):
    """torch.save's pickling of storages: a persistent id ('storage', type, key, location, numel)."""

    def persistent_id(self, obj):
        if isinstance(obj, Storage):
            return ("storage", obj.storage_type, obj.key, "cpu", obj.numel)
        return None


def hand_made_archive(name, obj, records, byteorder=b"little", prefix="archive"):
    """An archive laid out as torch.save lays it out (data.pkl, data/<key>, byteorder), for
    what torch.save itself will not write: big-endian storages and inconsistent files."""
    buf = io.BytesIO()
    TorchPickler(buf, protocol=2).dump(obj)
    with zipfile.ZipFile(os.path.join(OUT, name), "w", zipfile.ZIP_STORED) as z:
        z.writestr(f"{prefix}/data.pkl", buf.getvalue())
        if byteorder is not None:
            z.writestr(f"{prefix}/byteorder", byteorder)
        for key, data in records.items():
            z.writestr(f"{prefix}/data/{key}", data)


class BadArray:
    """Pickles exactly like a numpy array (the same _reconstruct call and BUILD state), with
    a state of our choosing."""

    def __init__(self, state):
        self.state = state

    def __reduce__(self):
        return (np._core.multiarray._reconstruct, (np.ndarray, (0,), b"b"), self.state)


def reduce_offset(data, after):
    """The offset of the first REDUCE opcode after the string `after` in a pickle."""
    import pickletools
    seen = False
    for op, arg, pos in pickletools.genops(data):
        if arg == after:
            seen = True
        if seen and op.name == "REDUCE":
            return pos
    raise ValueError(after)


def write_hand_made(expected):
    # Big-endian storages, as torch.save writes them on a big-endian machine.
    f32 = np.array([1.5, -2.0, 3.25, 1e-30], dtype=">f4")
    i64 = np.array([-5, 2**40], dtype=">i8")
    f16 = np.array([0.5, -4.0, 1.0], dtype=">f2")
    s_f32, s_i64, s_f16 = Storage(torch.FloatStorage, "0", 4), Storage(torch.LongStorage, "1", 2), Storage(torch.HalfStorage, "2", 3)
    obj = collections.OrderedDict([
        ("w", View(s_f32, 0, (2, 2), (2, 1))),
        ("w_t", View(s_f32, 0, (2, 2), (1, 2))),
        ("steps", View(s_i64, 0, (2,), (1,))),
        ("half_tail", View(s_f16, 1, (2,), (1,))),
    ])
    hand_made_archive("big_endian.pth", obj, {"0": f32.tobytes(), "1": i64.tobytes(), "2": f16.tobytes()}, byteorder=b"big")
    native = f32.astype("<f4").reshape(2, 2)
    expected["torch"]["big_endian.pth"] = [
        ["w", describe_elements(native.reshape(-1).tolist(), "float32", (2, 2))],
        ["w_t", describe_elements(native.T.reshape(-1).tolist(), "float32", (2, 2))],
        ["steps", describe_elements(i64.tolist(), "int64", (2,))],
        ["half_tail", describe_elements(f16[1:].astype(np.float64).tolist(), "float16", (2,))],
    ]

    # Inconsistent archives: each must be an error naming what is wrong.
    four = np.zeros(4, dtype="<f4").tobytes()
    hand_made_archive("bad_storage_short.pth", {"w": View(Storage(torch.FloatStorage, "0", 1000), 0, (4,), (1,))}, {"0": four})
    hand_made_archive("bad_numel_huge.pth", {"w": View(Storage(torch.FloatStorage, "0", 2**60), 0, (4,), (1,))}, {"0": four})
    hand_made_archive("bad_view_out_of_bounds.pth", {"w": View(Storage(torch.FloatStorage, "0", 4), 0, (3, 2), (2, 1))}, {"0": four})
    hand_made_archive("bad_view_expanded.pth", {"w": View(Storage(torch.FloatStorage, "0", 4), 0, (2**40,), (0,))}, {"0": four})
    hand_made_archive("bad_missing_record.pth", {"w": View(Storage(torch.FloatStorage, "7", 4), 0, (4,), (1,))}, {"0": four})
    hand_made_archive("bad_unknown_storage.pth", {"w": View(Storage(torch.ComplexFloatStorage, "0", 2), 0, (2,), (1,))}, {"0": four})
    with zipfile.ZipFile(os.path.join(OUT, "bad_no_data_pkl.pth"), "w") as z:
        z.writestr("archive/version", b"3\n")

    # Pickles shaped like numpy arrays whose bytes do not fit their shape.
    errors = {}
    for name, state in [
        ("bad_array_bytes.pkl", (1, (2, 2), np.dtype("f8"), False, b"\0" * 31)),
        ("bad_array_huge_shape.pkl", (1, (2**40, 2**40), np.dtype("f8"), False, b"\0" * 8)),
    ]:
        data = pickle.dumps({"a": BadArray(state)}, protocol=4)
        write(name, data)
        errors[name] = reduce_offset(data, "_reconstruct")
    expected["array_error_offsets"] = errors


if __name__ == "__main__":
    main()
