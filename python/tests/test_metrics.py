"""egomocap.metrics and egomocap.score against the metrics computed by hand in NumPy from
their definitions (reference-method §6; docs/metrics.md)."""

import numpy as np
import pytest

import egomocap

# reference-method §3.6 and §6: the body's kinematic parents and mean3D.mat's bone lengths (mm).
PARENTS = [0, 0, 1, 2, 0, 4, 5, 1, 7, 8, 9, 4, 11, 12, 13]
BONES_MM = [0, 146.762, 220.041, 144.490, 147.745, 224.728, 147.078, 454.981, 362.099,
            316.054, 157.179, 458.426, 366.159, 317.777, 152.772]

rng = np.random.default_rng(2)


def procrustes(pred, gt):
    """HMR's compute_similarity_transform on one frame (§6): s·R·pred + t, no reflection."""
    mu1, mu2 = pred.mean(0), gt.mean(0)
    x1, x2 = (pred - mu1).T, (gt - mu2).T
    k = x1 @ x2.T
    u, _, vt = np.linalg.svd(k)
    z = np.eye(3)
    z[2, 2] = np.sign(np.linalg.det(u @ vt))
    r = vt.T @ z @ u.T
    s = np.trace(r @ k) / (x1**2).sum()
    return (s * (r @ x1)).T + mu2


def standard_bones(pose):
    """§6 BA-MPJPE step 3: rebuilt in index order with the standard lengths, the neck kept."""
    out = pose.copy()
    for i in range(1, 15):
        p = PARENTS[i]
        bone = pose[i] - pose[p]
        out[i] = out[p] + bone / np.linalg.norm(bone) * BONES_MM[i] / 1000
    return out


def body_frames(f):
    """A plausible body (joints 0.2–1.5 m in front of the camera) and a noisy prediction."""
    gt = rng.uniform([-0.4, 0.0, 0.2], [0.4, 1.2, 1.5], (f, 15, 3))
    return gt + rng.normal(0, 0.05, gt.shape), gt


def test_body_metrics_are_the_definitions():
    pred, gt = body_frames(6)
    m = egomocap.metrics(pred, gt)
    err = np.linalg.norm(pred - gt, axis=-1)
    pa = np.stack([np.linalg.norm(procrustes(p, g) - g, axis=-1) for p, g in zip(pred, gt)])
    ba = np.stack([
        np.linalg.norm(procrustes(standard_bones(p), standard_bones(g)) - standard_bones(g), axis=-1)
        for p, g in zip(pred, gt)
    ])
    assert m["frames"] == 6
    assert m["mpjpe_mm"] == pytest.approx(1000 * err.mean(), rel=1e-12)
    assert m["pa_mpjpe_mm"] == pytest.approx(1000 * pa.mean(), rel=1e-9)
    assert m["ba_mpjpe_mm"] == pytest.approx(1000 * ba.mean(), rel=1e-9)
    np.testing.assert_allclose(m["per_joint_mpjpe_mm"], 1000 * err.mean(0), rtol=1e-12)
    np.testing.assert_allclose(m["per_joint_pa_mpjpe_mm"], 1000 * pa.mean(0), rtol=1e-9)
    np.testing.assert_allclose(m["per_joint_ba_mpjpe_mm"], 1000 * ba.mean(0), rtol=1e-9)
    # One frame given as (15, 3) is that frame's metrics.
    one = egomocap.metrics(pred[2], gt[2])
    assert one["mpjpe_mm"] == pytest.approx(1000 * err[2].mean(), rel=1e-12)


def test_hand_metrics_subtract_the_wrists_and_count_its_zero():
    gt = rng.uniform(-0.1, 0.1, (3, 21, 3)) + [0.2, 0.4, 0.5]
    pred = gt + rng.normal(0, 0.01, gt.shape) + [0.05, 0.0, 0.0]  # a 5 cm shift vanishes
    m = egomocap.metrics(pred, gt, kind="hand")
    rel = np.linalg.norm((pred - pred[:, :1]) - (gt - gt[:, :1]), axis=-1)
    assert rel[:, 0].max() == 0.0
    assert m["mpjpe_mm"] == pytest.approx(1000 * rel.mean(), rel=1e-12)
    pa = np.stack([np.linalg.norm(procrustes(p, g) - g, axis=-1) for p, g in zip(pred, gt)])
    assert m["pa_mpjpe_mm"] == pytest.approx(1000 * pa.mean(), rel=1e-9)
    assert m["ba_mpjpe_mm"] is None and m["per_joint_ba_mpjpe_mm"] is None


def test_metrics_refuse_mismatched_or_non_finite_poses():
    pred, gt = body_frames(2)
    with pytest.raises(egomocap.EgomocapError, match="ground truth has 2"):
        egomocap.metrics(pred[:1], gt)
    with pytest.raises(egomocap.EgomocapError, match="needs 21 joints"):
        egomocap.metrics(pred, gt, kind="hand")
    pred[1, 4, 0] = np.nan
    with pytest.raises(egomocap.EgomocapError, match="frame 1 joint 4"):
        egomocap.metrics(pred, gt)
    with pytest.raises(egomocap.EgomocapError, match="kind"):
        egomocap.metrics(gt, gt, kind="face")


def test_score_is_the_definitions_on_one_sequence():
    f = 7
    pred, gt = body_frames(f)
    visible = rng.uniform(0, 1, (f, 15)) > 0.3
    poses = egomocap.Poses(pred)
    s = egomocap.score(poses, gt, body_visible=visible)
    b = s["body"]
    err = np.linalg.norm(pred.astype(np.float32) - gt, axis=-1)  # the pose file holds float32
    assert (s["frames"], s["sequences"]) == (f, 1)
    assert b["mpjpe_mm"] == pytest.approx(1000 * err.mean(), rel=1e-6)
    # ‖Δ²pred − Δ²true‖ per joint over frames 1..f-2, mm/frame².
    p32 = pred.astype(np.float32).astype(np.float64)
    d2 = lambda a: a[2:] - 2 * a[1:-1] + a[:-2]
    accel = np.linalg.norm(d2(p32) - d2(gt), axis=-1).mean()
    assert b["accel_error_mm"] == pytest.approx(1000 * accel, rel=1e-6)
    # Along and across each true joint's ray from the camera.
    e = p32 - gt
    ray = gt / np.linalg.norm(gt, axis=-1, keepdims=True)
    along = (e * ray).sum(-1)
    assert b["ray"]["along_mm"] == pytest.approx(1000 * np.abs(along).mean(), rel=1e-6)
    assert b["ray"]["across_mm"] == pytest.approx(
        1000 * np.linalg.norm(e - ray * along[..., None], axis=-1).mean(), rel=1e-6
    )
    assert b["visibility"]["visible_joints"] == visible.sum()
    assert b["visibility"]["visible_mpjpe_mm"] == pytest.approx(1000 * err[visible].mean(), rel=1e-6)
    assert b["visibility"]["hidden_mpjpe_mm"] == pytest.approx(1000 * err[~visible].mean(), rel=1e-6)
    assert s["hands"] is None and s["body_input"] is None
    assert s["by_motion"][0]["motion"] == "unknown" and s["by_motion"][0]["frames"] == f


def test_score_leaves_frames_that_do_not_follow_out_of_the_acceleration():
    pred, gt = body_frames(3)
    s = egomocap.score(egomocap.Poses(pred), gt, frame=[0, 2, 4])
    assert s["body"]["accel_error_mm"] is None


def test_hands_are_scored_where_at_least_seven_joints_are_visible():
    f = 4
    pred, gt = body_frames(f)
    hand = lambda: rng.uniform(-0.1, 0.1, (f, 21, 3)) + [0.1, 0.5, 0.6]
    lt, rt = hand(), hand()
    lp, rp = lt + 0.01, rt + rng.normal(0, 0.01, rt.shape)
    seen = np.ones((f, 21))
    seen[1, 6:] = 0  # six joints visible in frame 1: that right hand is not scored
    poses = egomocap.Poses(pred, left_hand=lp, right_hand=rp)
    s = egomocap.score(poses, gt, left_hand=lt, right_hand=rt, right_hand_visible=seen)
    h = s["hands"]
    assert (h["left"]["hands"], h["right"]["hands"], h["all"]["hands"]) == (4, 3, 7)
    # Root-aligned: the left hand's constant 1 cm offset vanishes; absolute, it is √3 cm.
    assert h["left"]["mpjpe_mm"] == pytest.approx(0, abs=1e-3)
    assert h["left"]["absolute_mpjpe_mm"] == pytest.approx(10 * np.sqrt(3), rel=1e-5)
    rows = [0, 2, 3]
    rp32 = rp.astype(np.float32).astype(np.float64)
    absolute = np.linalg.norm(rp32[rows] - rt[rows], axis=-1).mean()
    assert h["right"]["absolute_mpjpe_mm"] == pytest.approx(1000 * absolute, rel=1e-5)
    # Without true hands, the poses' hands are not scored.
    assert egomocap.score(poses, gt)["hands"] is None


def test_score_refuses_labels_of_another_shape():
    pred, gt = body_frames(3)
    with pytest.raises(egomocap.EgomocapError, match=r"`body` has shape \[2, 15, 3\], want \(3, 15, 3\)"):
        egomocap.score(egomocap.Poses(pred), gt[:2])
    with pytest.raises(egomocap.EgomocapError, match="both"):
        egomocap.score(egomocap.Poses(pred), gt, left_hand=np.zeros((3, 21, 3)))
