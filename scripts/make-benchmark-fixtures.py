#!/usr/bin/env python3
"""Writes the benchmark fixtures of crates/data (tests/fixtures/benchmark/) and the figures the
Rust tests expect of them.

Each folder has the layout of one evaluation set as reference-method §7 describes it and as
the original dataset classes read it: SceneEgo's `syn.json`, `local_pose_gt.pkl` and
`local_pose_gt_with_hand.pkl` with `imgs/img_%06d.jpg`, GlobalEgoMocap's list of poses and
its image folder, EgoWholeBody's test label pickle. The pickles are written by Python's
pickle with numpy arrays in them; the images are empty files (only their names and existence
matter to the readers).

Everything the Rust tests compare against is computed here, in numpy, independently of the
Rust code: which labels the original code keeps and which it skips (with the reason), the
`ego_id` of each kept frame, the ground truth in mo2cap2 and MANO order (picked by joint name
from the reference's joint-name lists, typed in below), and MPJPE, PA-MPJPE (a Procrustes
written here), BA-MPJPE and the hand metrics, per sequence, pooled over all frames (as the
original's `evaluate`) and averaged over sequences, for fake predictions also written here.

Usage (from the repository root; numpy and natsort, the library the original sorts
GlobalEgoMocap's images with):

    pip install numpy natsort
    python3 scripts/make-benchmark-fixtures.py

Deterministic: fixed seeds, fixed orders, pickle protocol 4.
"""

import json
import os
import pickle
import pickletools
import shutil
import sys

try:
    import numpy as np
except ImportError:
    sys.exit("numpy is missing: pip install numpy")
try:
    import natsort
except ImportError:
    sys.exit("natsort is missing: pip install natsort")

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "crates", "data", "tests",
                   "fixtures", "benchmark")

# Joint names (reference-method §3.6 and the reference's keypoints_mapping/*.py).
MO2CAP2 = ["neck", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow",
           "left_wrist", "right_hip", "right_knee", "right_ankle", "right_foot", "left_hip",
           "left_knee", "left_ankle", "left_foot"]
PARENTS = [0, 0, 1, 2, 0, 4, 5, 1, 7, 8, 9, 4, 11, 12, 13]
# mean3D.mat bone lengths in mm by child joint (reference-method §6).
BONES_MM = [0, 146.762, 220.041, 144.490, 147.745, 224.728, 147.078, 454.981, 362.099, 316.054,
            157.179, 458.426, 366.159, 317.777, 152.772]


def mano(side):
    names = [f"{side}_wrist"]
    for finger in ["thumb", "index", "middle", "ring", "pinky"]:
        names += [f"{side}_{finger}1", f"{side}_{finger}2", f"{side}_{finger}3", f"{side}_{finger}"]
    return names


def studio_names():
    """The 69 studio joints, as keypoints_mapping/studio.py renames them."""
    names = ["studio_hips", "pelvis", "studio_spine1", "studio_spine2", "studio_spine3",
             "studio_spine4", "neck", "head", "studio_head_end"]
    for side in ["left", "right"]:
        names += [f"{side}_collar", f"{side}_shoulder", f"{side}_elbow"]
        names += mano(side)
        names += [f"studio_{side}_hand_end"]
    for side in ["left", "right"]:
        names += [f"{side}_hip", f"{side}_knee", f"{side}_ankle", f"{side}_foot",
                  f"studio_{side}_toe_base_end"]
    assert len(names) == 69
    return names


def renderpeople_names():
    """The 73 renderpeople joints (keypoints_mapping/renderpeople.py), by their smplx names."""
    names = ["pelvis", "left_hip", "right_hip", "rp_spine1", "left_knee", "right_knee",
             "rp_spine2", "left_ankle", "right_ankle", "rp_spine3", "left_foot", "right_foot",
             "left_foot_end", "right_foot_end", "neck", "rp_left_shoulder", "rp_right_shoulder",
             "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
             "left_wrist", "right_wrist", "rp_head_end", "rp_jaw", "rp_jaw_end", "rp_eye_l",
             "rp_eye_end_l", "rp_eye_r", "rp_eye_end_r", "rp_mouth_l", "rp_mouth_r"]
    for side in ["left", "right"]:
        for finger in ["index", "middle", "pinky", "ring", "thumb"]:
            names += [f"{side}_{finger}1", f"{side}_{finger}2", f"{side}_{finger}3",
                      f"{side}_{finger}"]
    assert len(names) == 73
    return names


def by_name(points, names, wanted):
    return np.stack([points[names.index(n)] for n in wanted])


# ---------------------------------------------------------------------------------------------
# Metrics, written here from reference-method §6.

def procrustes(pred, gt):
    """pred after the least-squares similarity transform (with scale) onto gt."""
    mu1, mu2 = pred.mean(0), gt.mean(0)
    x1, x2 = (pred - mu1).T, (gt - mu2).T
    k = x1 @ x2.T
    u, _, vt = np.linalg.svd(k)
    v = vt.T
    z = np.eye(3)
    z[2, 2] = np.sign(np.linalg.det(u @ vt))
    r = v @ z @ u.T
    s = np.trace(r @ k) / np.sum(x1 ** 2)
    t = mu2 - s * r @ mu1
    return (s * (r @ pred.T)).T + t


def standard_bones(pose):
    out = pose.copy()
    for i in range(1, 15):
        p = PARENTS[i]
        bone = pose[i] - pose[p]
        out[i] = out[p] + bone / np.linalg.norm(bone) * BONES_MM[i] / 1000.0
    return out


def err(pred, gt):
    return float(np.linalg.norm(pred - gt, axis=-1).mean())


def body_metrics(pred, gt, with_mpjpe=True):
    pa = np.stack([procrustes(p, g) for p, g in zip(pred, gt)])
    bp = np.stack([standard_bones(p) for p in pred])
    bg = np.stack([standard_bones(g) for g in gt])
    ba = np.stack([procrustes(p, g) for p, g in zip(bp, bg)])
    return {
        "mpjpe_mm": err(pred, gt) * 1000 if with_mpjpe else None,
        "pa_mpjpe_mm": err(pa, gt) * 1000,
        "ba_mpjpe_mm": err(ba, bg) * 1000,
    }


def hand_metrics(pred, gt):
    root = err(pred - pred[:, :1], gt - gt[:, :1])
    pa = np.stack([procrustes(p, g) for p, g in zip(pred, gt)])
    return {"mpjpe_mm": root * 1000, "pa_mpjpe_mm": err(pa, gt) * 1000}


def hands_row(pred, gt):
    left = hand_metrics(pred[:, 0], gt[:, 0])
    right = hand_metrics(pred[:, 1], gt[:, 1])
    mean = {k: (left[k] + right[k]) / 2 for k in left}
    return {"left": left, "right": right, "mean": mean}


def table(seqs, pred_body, gt_body, pred_hands, gt_hands, with_mpjpe=True):
    """Per sequence, overall (pooled) and the mean of sequences, as dicts of numbers."""
    order = list(dict.fromkeys(seqs))
    seqs = np.array(seqs)
    rows = []
    for name in order + ["overall"]:
        m = np.ones(len(seqs), bool) if name == "overall" else seqs == name
        row = {"sequence": name, "frames": int(m.sum())}
        if pred_body is not None:
            row["body"] = body_metrics(pred_body[m], gt_body[m], with_mpjpe)
        if pred_hands is not None:
            row["hands"] = hands_row(pred_hands[m], gt_hands[m])
        rows.append(row)
    per, overall = rows[:-1], rows[-1]
    mean = {"sequence": "mean of sequences", "frames": sum(r["frames"] for r in per)}

    def avg(get):
        vals = [get(r) for r in per]
        return None if vals[0] is None else float(np.mean(vals))

    if pred_body is not None:
        mean["body"] = {k: avg(lambda r, k=k: r["body"][k]) for k in per[0]["body"]}
    if pred_hands is not None:
        mean["hands"] = {s: {k: avg(lambda r, s=s, k=k: r["hands"][s][k]) for k in per[0]["hands"][s]}
                         for s in ["left", "right", "mean"]}
    return {"sequences": per, "overall": overall, "mean_of_sequences": mean}


# ---------------------------------------------------------------------------------------------

rng = np.random.default_rng(53)

BASE_BODY = np.array([
    [0.00, 0.20, 0.10],   # neck
    [-0.17, 0.22, 0.12], [-0.25, 0.45, 0.15], [-0.22, 0.65, 0.30],
    [0.17, 0.22, 0.12], [0.25, 0.45, 0.15], [0.22, 0.65, 0.30],
    [-0.10, 0.70, 0.20], [-0.11, 1.05, 0.35], [-0.12, 1.35, 0.55], [-0.12, 1.38, 0.70],
    [0.10, 0.70, 0.20], [0.11, 1.05, 0.35], [0.12, 1.35, 0.55], [0.12, 1.38, 0.70],
])


def body_pose():
    return BASE_BODY + rng.normal(0, 0.04, (15, 3))


def rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def predict_body(gt, i):
    """A fake prediction of frame i: noise, and for some frames a mirrored, a scaled and
    rotated, or a shifted pose (the mirror checks that no reflection is used by PA)."""
    p = gt + rng.normal(0, 0.03, gt.shape)
    if i % 4 == 1:
        p = p * np.array([-1, 1, 1])
    elif i % 4 == 2:
        p = 1.1 * (rotation(0.3) @ p.T).T + np.array([0.05, -0.02, 0.1])
    elif i % 4 == 3:
        p = p + np.array([0.0, 0.04, -0.03])
    return p


def predict_hand(gt, i):
    p = gt + rng.normal(0, 0.01, gt.shape)
    # Wrist-relative for even frames, as the hand network gives them.
    return p - p[0] if i % 2 == 0 else p


def write_pickle(path, obj):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        pickle.dump(obj, f, protocol=4)


def touch(path):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    open(path, "wb").close()


def rel(path):
    return os.path.relpath(path, OUT).replace(os.sep, "/")


# --- SceneEgo ---------------------------------------------------------------------------------
# Per sequence: syn.json, and labels as (ext_id, has pose, image present). The ext_ids probe the
# sync formula's edges: d = 500 (no drift step), 501, 1500, 1501 (one thousand plus rounding).
SCENEEGO = {
    "jian1": ({"ego": 20, "ext": 1000},
              [(998, True, True), (1000, True, True), (1001, False, True), (1002, True, True),
               (1003, True, False), (1500, True, True), (1501, True, True)]),
    "jian2": ({"ego": 5, "ext": 300},
              [(300, True, True), (1800, True, True), (1801, True, True), (299, False, True)]),
    "diogo1": ({"ego": 0, "ext": 0},
               [(0, True, True), (7, True, True)]),
    "diogo2": ({"ego": 100, "ext": 50},
               [(10, False, True), (49, True, True), (60, True, True), (61, True, True)]),
}


def sceneego_ego_id(ext_id, syn):
    """The original's formula, written here: d = ext_id − ext, plus the drift terms."""
    ego_id = ext_id - syn["ext"] + syn["ego"]
    ego_id += (ext_id - syn["ext"]) // 1000
    if (ext_id - syn["ext"]) % 1000 > 1000 / 2:
        ego_id += 1
    return ego_id


def sceneego(expected):
    root = os.path.join(OUT, "sceneego")
    studio = studio_names()
    out_body = {"frames": [], "skipped": []}
    out_hands = {"frames": [], "skipped": []}
    gt_b, gt_h_body, gt_h = [], [], []
    for seq, (syn, labels) in SCENEEGO.items():
        d = os.path.join(root, seq)
        os.makedirs(os.path.join(d, "imgs"), exist_ok=True)
        with open(os.path.join(d, "syn.json"), "w") as f:
            json.dump(syn, f)
        body_list, hand_list = [], []
        for entry, (ext_id, has_pose, has_image) in enumerate(labels):
            pose = body_pose()
            full = rng.normal(0, 0.3, (69, 3)) + np.array([0, 0.6, 0.4])
            # The studio skeleton's body joints are the body pose, its hands fingers near the
            # wrists, so the two files describe the same person.
            for j, n in enumerate(MO2CAP2):
                full[studio.index(n)] = pose[j]
            for side, wrist in [("left", 6), ("right", 3)]:
                for n in mano(side)[1:]:
                    full[studio.index(n)] = pose[wrist] + rng.normal(0, 0.04, 3)
            # Alternate dtypes and integer kinds as real files have them.
            ext = np.int64(ext_id) if entry % 2 else ext_id
            body_list.append({"ext_id": ext,
                              "ego_pose_gt": (pose.astype(np.float32) if entry == 3 else pose)
                              if has_pose else None,
                              "calib_board_pose": np.eye(4)})
            hand_list.append({"ext_id": ext, "ego_pose_gt": full if has_pose else None,
                              "ext_pose_gt": full + 1.0, "ego_camera_pose": np.eye(4)})
            # Which labels the original keeps, in its order of checks.
            if not has_pose:
                reason = {"reason": "no-pose"}
            elif ext_id < syn["ext"]:
                reason = {"reason": "before-sync", "ext": syn["ext"]}
            else:
                ego_id = sceneego_ego_id(ext_id, syn)
                img = os.path.join(d, "imgs", "img_%06d.jpg" % ego_id)
                if has_image:
                    touch(img)
                    reason = None
                else:
                    reason = {"reason": "missing-image", "image": rel(img)}
            for out in (out_body, out_hands):
                if reason is None:
                    out["frames"].append({"sequence": seq, "frame_id": ext_id,
                                          "image_index": ego_id, "image": rel(img)})
                else:
                    out["skipped"].append({"sequence": seq, "entry": entry, "frame_id": ext_id,
                                           **reason})
            if reason is None:
                stored = body_list[-1]["ego_pose_gt"]
                gt_b.append(np.asarray(stored, dtype=np.float64))
                gt_h_body.append(by_name(full, studio, MO2CAP2))
                gt_h.append(np.stack([by_name(full, studio, mano("left")),
                                      by_name(full, studio, mano("right"))]))
        write_pickle(os.path.join(d, "local_pose_gt.pkl"), body_list)
        write_pickle(os.path.join(d, "local_pose_gt_with_hand.pkl"), hand_list)
    gt_b, gt_h_body, gt_h = np.stack(gt_b), np.stack(gt_h_body), np.stack(gt_h)

    seqs = [f["sequence"] for f in out_body["frames"]]
    pred_b = np.stack([predict_body(g, i) for i, g in enumerate(gt_b)])
    pred_h = np.stack([[predict_hand(g[s], i) for s in range(2)] for i, g in enumerate(gt_h)])
    np.save(os.path.join(OUT, "sceneego_pred_body.npy"), pred_b)
    np.save(os.path.join(OUT, "sceneego_pred_hands.npy"), pred_h)
    out_body["body"] = gt_b.tolist()
    out_body["table"] = table(seqs, pred_b, gt_b, None, None)
    out_hands["body"] = gt_h_body.tolist()
    out_hands["hands"] = gt_h.tolist()
    out_hands["table"] = table(seqs, None, None, pred_h, gt_h)
    expected["sceneego"] = out_body
    expected["sceneego-hands"] = out_hands


# --- GlobalEgoMocap ---------------------------------------------------------------------------
# name, gt file, image folder, frames start..end, poses in the list, image names.
GLOBALEGO = [
    ("jian3", "jian3/jian3.pkl", "REC08102020/jian3/imgs", 2, 7, 6,
     # Natural order 8, 9, 10, ...; plain string order would put img_10 first. Frame 6 is
     # past the six images: the original's zip drops it.
     ["img_%d.jpg" % i for i in range(8, 14)]),
    ("studio-jian1", "studio-jian1/jian1.pkl", "REC23102020/studio-jian1/imgs", 1, 4, 3,
     # Thumbs.db sorts before frame_* ('T' < 'f') and, as in the original, takes index 0.
     ["Thumbs.db"] + ["frame_%03d.jpg" % i for i in range(1, 6)]),
]


def globalego(expected):
    root = os.path.join(OUT, "globalego")
    out = {"layout": [], "frames": [], "skipped": []}
    gts = []
    for name, gt_file, img_dir, start, end, n_poses, images in GLOBALEGO:
        poses = [body_pose() for _ in range(n_poses)]
        write_pickle(os.path.join(root, gt_file), poses)
        for im in images:
            touch(os.path.join(root, img_dir, im))
        out["layout"].append({"name": name, "labels": gt_file, "images": img_dir,
                              "start": start, "end": end})
        listing = natsort.natsorted(os.listdir(os.path.join(root, img_dir)))[start:end]
        for entry in range(end - start):
            if entry < len(listing):
                out["frames"].append({"sequence": name, "frame_id": start + entry,
                                      "image_index": start + entry,
                                      "image": rel(os.path.join(root, img_dir, listing[entry]))})
                gts.append(poses[entry])
            else:
                out["skipped"].append({"sequence": name, "entry": entry,
                                       "frame_id": start + entry, "reason": "past-last-image",
                                       "images": len(images)})
    gts = np.stack(gts)
    pred = np.stack([predict_body(g, i) for i, g in enumerate(gts)])
    np.save(os.path.join(OUT, "globalego_pred_body.npy"), pred)
    out["body"] = gts.tolist()
    out["table"] = table([f["sequence"] for f in out["frames"]], pred, gts, None, None,
                         with_mpjpe=False)
    expected["globalego"] = out


# --- EgoWholeBody test ------------------------------------------------------------------------

def egowholebody(expected):
    root = os.path.join(OUT, "egowholebody")
    rp = renderpeople_names()
    data_list, frames, bodies, hands = [], [], [], []
    for identity, motion, n in [("render_people_manuel", "walk", 3),
                                ("render_people_claudia", "wave_hands", 2)]:
        for i in range(n):
            img_id = 1 + 5 * i
            pose = body_pose()
            full = rng.normal(0, 0.3, (73, 3)) + np.array([0, 0.6, 0.4])
            for j, nm in enumerate(MO2CAP2):
                full[rp.index(nm)] = pose[j]
            for side, wrist in [("left", 6), ("right", 3)]:
                for nm in mano(side)[1:]:
                    full[rp.index(nm)] = pose[wrist] + rng.normal(0, 0.04, 3)
            path = f"{identity}/{motion}/img/{img_id}.jpg"
            item = {"img_path": path, "seg_path": f"{identity}/{motion}/seg/{i:04d}.jpg",
                    "depth_path": f"{identity}/{motion}/depth/{i:04d}.exr",
                    "camera_info": np.eye(4, dtype=np.float32),
                    "renderpeople_local_joints": full.astype(np.float32),
                    "renderpeople_joints": (full + 2).astype(np.float32)}
            # The first motion's labels carry mo2cap2_local_joints too (the old format's
            # key); the second's body comes from the renderpeople joints by name.
            if identity == "render_people_manuel":
                item["mo2cap2_local_joints"] = pose.astype(np.float32)
                body = pose.astype(np.float32).astype(np.float64)
            else:
                body = by_name(full.astype(np.float32).astype(np.float64), rp, MO2CAP2)
            f64 = full.astype(np.float32).astype(np.float64)
            data_list.append(item)
            frames.append({"sequence": f"{identity}_{motion}", "frame_id": img_id,
                           "image_index": i, "image": rel(os.path.join(root, path))})
            bodies.append(body)
            hands.append(np.stack([by_name(f64, rp, mano("left")), by_name(f64, rp, mano("right"))]))
    write_pickle(os.path.join(root, "renderpeople_mixamo_labels_test_seq.pkl"),
                 {"metainfo": {"dataset_name": "renderpeople_mixamo_test"}, "data_list": data_list})
    bodies, hands = np.stack(bodies), np.stack(hands)
    pred_b = np.stack([predict_body(g, i) for i, g in enumerate(bodies)])
    pred_h = np.stack([[predict_hand(g[s], i) for s in range(2)] for i, g in enumerate(hands)])
    np.save(os.path.join(OUT, "egowholebody_pred_body.npy"), pred_b)
    np.save(os.path.join(OUT, "egowholebody_pred_hands.npy"), pred_h)
    seqs = [f["sequence"] for f in frames]
    expected["egowholebody-test"] = {
        "frames": frames, "skipped": [], "body": bodies.tolist(), "hands": hands.tolist(),
        "table": table(seqs, pred_b, bodies, pred_h, hands),
        "table_body_only": table(seqs, pred_b, bodies, None, None),
    }


# --- EgoWholeBody training set ------------------------------------------------------------
# The new label format: data_list = {identity: {motion: [frames]}}, renderpeople joints only.
# The original flattens it identity by identity, motion by motion; entries whose image is not
# there are skipped by egomocap (the original would fail on them), listed with the reason.
EGOWHOLEBODY_TRAIN = [("render_people_claudia", "jump", 3, [1]),
                      ("render_people_claudia", "walk", 2, []),
                      ("render_people_eric", "wave", 2, [0])]


def egowholebody_train(expected):
    root = os.path.join(OUT, "egowholebody_train")
    rp = renderpeople_names()
    data_list = {}
    frames, skipped, bodies, hands = [], [], [], []
    entry = 0
    for identity, motion, n, missing in EGOWHOLEBODY_TRAIN:
        seq = []
        for i in range(n):
            img_id = 1 + 5 * i
            pose = body_pose()
            full = rng.normal(0, 0.3, (73, 3)) + np.array([0, 0.6, 0.4])
            for j, nm in enumerate(MO2CAP2):
                full[rp.index(nm)] = pose[j]
            for side, wrist in [("left", 6), ("right", 3)]:
                for nm in mano(side)[1:]:
                    full[rp.index(nm)] = pose[wrist] + rng.normal(0, 0.04, 3)
            full32 = full.astype(np.float32)
            path = f"{identity}/{motion}/img/{img_id}.jpg"
            seq.append({"img_path": path, "seg_path": f"{identity}/{motion}/seg/{i:04d}.jpg",
                        "depth_path": f"{identity}/{motion}/depth/{i:04d}.exr",
                        "camera_info": np.eye(4, dtype=np.float32),
                        "renderpeople_local_joints": full32,
                        "renderpeople_joints": full32 + 2})
            f64 = full32.astype(np.float64)
            name = f"{identity}_{motion}"
            if i in missing:
                skipped.append({"sequence": name, "entry": entry, "frame_id": img_id,
                                "reason": "missing-image", "image": rel(os.path.join(root, path))})
            else:
                touch(os.path.join(root, path))
                frames.append({"sequence": name, "frame_id": img_id, "image_index": i,
                               "image": rel(os.path.join(root, path))})
                bodies.append(by_name(f64, rp, MO2CAP2))
                hands.append(np.stack([by_name(f64, rp, mano("left")),
                                       by_name(f64, rp, mano("right"))]))
            entry += 1
        data_list.setdefault(identity, {})[motion] = seq
    write_pickle(os.path.join(root, "renderpeople_mixamo_labels.pkl"),
                 {"metainfo": {"dataset_name": "renderpeople_mixamo"}, "data_list": data_list})
    expected["egowholebody-train"] = {"frames": frames, "skipped": skipped,
                                      "body": np.stack(bodies).tolist(),
                                      "hands": np.stack(hands).tolist()}


# --- Malformed files --------------------------------------------------------------------------

def malformed(expected):
    root = os.path.join(OUT, "bad")
    good = open(os.path.join(OUT, "sceneego", "jian1", "local_pose_gt.pkl"), "rb").read()
    ops = list(pickletools.genops(good))
    out = {}

    # An unknown opcode (0xff) in place of the 12th opcode.
    pos = ops[12][2]
    data = bytearray(good)
    data[pos] = 0xFF
    write_bytes(os.path.join(root, "unknown_opcode.pkl"), data)
    out["unknown_opcode"] = {"file": "bad/unknown_opcode.pkl", "offset": pos}

    # Cut inside the string argument of the first BINUNICODE naming `ego_pose_gt`: the opcode
    # at fault is that one. Protocol 2, which has no FRAME opcodes (a protocol-4 stream cut
    # short already fails at its first FRAME, whose declared length runs past the end).
    p2 = pickle.dumps(pickle.loads(good), protocol=2)
    op = next(o for o in pickletools.genops(p2)
              if o[0].name in ("BINUNICODE", "SHORT_BINUNICODE") and o[1] == "ego_pose_gt")
    write_bytes(os.path.join(root, "truncated.pkl"), p2[:op[2] + 7])
    out["truncated"] = {"file": "bad/truncated.pkl", "offset": op[2]}

    # Labels that read but break the format.
    wrong = pickle.loads(good)
    wrong[1]["ego_pose_gt"] = np.zeros((14, 3))
    write_pickle(os.path.join(root, "wrong_shape.pkl"), wrong)
    out["wrong_shape"] = {"file": "bad/wrong_shape.pkl", "entry": 1, "field": "ego_pose_gt"}
    missing = pickle.loads(good)
    del missing[2]["ext_id"]
    write_pickle(os.path.join(root, "missing_ext_id.pkl"), missing)
    out["missing_ext_id"] = {"file": "bad/missing_ext_id.pkl", "entry": 2, "field": "ext_id"}
    with open(os.path.join(root, "syn_float.json"), "w") as f:
        json.dump({"ego": 20.5, "ext": 1000}, f)
    out["syn_float"] = {"file": "bad/syn_float.json", "field": "ego"}
    expected["malformed"] = out


def write_bytes(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(bytes(data))


def main():
    if os.path.isdir(OUT):
        shutil.rmtree(OUT)
    os.makedirs(OUT)
    expected = {}
    sceneego(expected)
    globalego(expected)
    egowholebody(expected)
    malformed(expected)
    egowholebody_train(expected)
    with open(os.path.join(OUT, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1, sort_keys=True)
        f.write("\n")
    total = sum(os.path.getsize(os.path.join(d, n)) for d, _, ns in os.walk(OUT) for n in ns)
    print(f"wrote {OUT}: {total} bytes")


if __name__ == "__main__":
    main()
