"""The pose file through egomocap.Poses, checked against NumPy's own reading and writing."""

import pickle

import numpy as np
import pytest

import egomocap

F = 4
rng = np.random.default_rng(0)


def full_poses() -> dict:
    """Every array of the pose file, random but valid, float32."""
    r = lambda *s: rng.uniform(-1, 1, s).astype(np.float32)
    u = lambda *s: rng.uniform(0, 1, s).astype(np.float32)
    return {
        "body": r(F, 15, 3),
        "body_uncertainty": u(F, 15),
        "frames": [f"seq_00001/images/{i:06d}.jpg" for i in range(F)],
        "body_uv": r(F, 15, 2) * 600 + 600,
        "body_hm": r(F, 15),
        "left_hand": r(F, 21, 3),
        "right_hand": r(F, 21, 3),
        "left_hand_uncertainty": u(F, 21),
        "right_hand_uncertainty": u(F, 21),
        "left_hand_in_view": u(F),
        "right_hand_in_view": u(F),
        "left_hand_uv": r(F, 21, 2) * 600 + 600,
        "right_hand_uv": r(F, 21, 2) * 600 + 600,
        "body_input": r(F, 15, 3),
        "fps": 60.0,
        "frame_valid": np.array([1, 0, 1, 1], np.float32),
    }


def test_a_written_file_reads_back_and_numpy_reads_what_was_given(tmp_path):
    arrays = full_poses()
    path = tmp_path / "poses.npz"
    egomocap.Poses(**arrays).write(path)

    # NumPy's reading: the same names, float32, the same values.
    with np.load(path) as npz:
        assert sorted(npz.files) == sorted(arrays)
        for name, want in arrays.items():
            got = npz[name]
            if name == "frames":
                assert got.dtype.kind == "U" and list(got) == want
            elif name == "fps":
                assert got.shape == () and float(got) == want
            else:
                assert got.dtype == np.float32, name
                np.testing.assert_array_equal(got, want, err_msg=name)

    back = egomocap.Poses.read(path)
    assert len(back) == F
    for name, want in arrays.items():
        got = getattr(back, name)
        if isinstance(want, np.ndarray):
            assert got.dtype == np.float32 and got.shape == want.shape
            np.testing.assert_array_equal(got, want, err_msg=name)
        else:
            assert got == want, name
    assert back == egomocap.Poses(**arrays)


def test_a_file_numpy_saved_in_float64_reads_as_float32():
    body = rng.uniform(-1, 1, (3, 15, 3))  # float64, NumPy's default
    p = egomocap.Poses(body)
    np.testing.assert_array_equal(p.body, body.astype(np.float32))


def test_a_body_alone_gets_the_readers_defaults(tmp_path):
    path = tmp_path / "body.npz"
    body = rng.uniform(-1, 1, (3, 15, 3)).astype(np.float32)
    np.savez(path, body=body)
    p = egomocap.read_poses(path)
    np.testing.assert_array_equal(p.body_uncertainty, np.zeros((3, 15), np.float32))
    assert p.frames == ["000000", "000001", "000002"]
    assert p.left_hand is None and p.fps is None


def test_a_nan_joint_in_a_file_is_refused_naming_the_array_and_index(tmp_path):
    body = np.zeros((3, 15, 3))
    body[2, 6, 1] = np.nan
    path = tmp_path / "bad.npz"
    np.savez(path, body=body)
    with pytest.raises(egomocap.EgomocapError) as e:
        egomocap.Poses.read(path)
    assert "bad.npz" in str(e.value) and "`body`" in str(e.value) and "[2, 6, 1]" in str(e.value)


def test_a_missing_file_raises_with_its_path(tmp_path):
    with pytest.raises(egomocap.EgomocapError, match="nowhere.npz"):
        egomocap.Poses.read(tmp_path / "nowhere.npz")


@pytest.mark.parametrize(
    "arrays, message",
    [
        ({"body": np.zeros((2, 14, 3))}, r"`body` has shape \[2, 14, 3\], want \(2, 15, 3\)"),
        ({"body": np.zeros((2, 15))}, r"`body` has shape \[2, 15\], want \(F, 15, 3\)"),
        ({"body": np.zeros((2, 15, 3)), "body_uncertainty": np.full((2, 15), 1.5)}, "uncertainties lie in"),
        ({"body": np.zeros((2, 15, 3)), "frames": ["a"]}, "1 frame names for 2 poses"),
        ({"body": np.zeros((2, 15, 3)), "left_hand_uncertainty": np.zeros((2, 21))}, "without `left_hand`"),
        ({"body": np.zeros((2, 15, 3)), "fps": -3}, "a frame rate is positive"),
        ({"body": np.zeros((2, 15, 3)), "frame_valid": [1, 0.5]}, "`frame_valid` is 0.5 at frame 1"),
    ],
)
def test_invalid_arrays_are_refused_with_the_pose_files_message(arrays, message):
    with pytest.raises(egomocap.EgomocapError, match=message):
        egomocap.Poses(**arrays)


def test_an_assignment_is_checked_and_a_refused_one_changes_nothing():
    p = egomocap.Poses(np.zeros((2, 15, 3)))
    with pytest.raises(egomocap.EgomocapError, match="left_hand"):
        p.left_hand = np.zeros((3, 21, 3))  # three frames for two
    assert p.left_hand is None
    p.left_hand = np.ones((2, 21, 3))
    np.testing.assert_array_equal(p.left_hand, np.ones((2, 21, 3), np.float32))
    del p.left_hand
    assert p.left_hand is None
    with pytest.raises(egomocap.EgomocapError, match="required"):
        p.body = None
    with pytest.raises(AttributeError, match="no attribute `bodies`"):
        p.bodies = np.zeros((2, 15, 3))
    with pytest.raises(AttributeError):
        _ = p.bodies


def test_arrays_handed_out_are_read_only_copies():
    p = egomocap.Poses(np.zeros((1, 15, 3)))
    with pytest.raises(ValueError, match="read-only"):
        p.body[0, 0, 0] = 1.0
    b = p.body.copy()
    b[0, 0, 0] = 1.0
    assert p.body[0, 0, 0] == 0.0


def test_dict_and_pickle_round_trips():
    arrays = full_poses()
    p = egomocap.Poses(**arrays)
    assert egomocap.Poses(**p.to_dict()) == p
    assert pickle.loads(pickle.dumps(p)) == p


def test_sequences_are_the_runs_of_one_folder():
    frames = ["a/1.jpg", "a/2.jpg", "b/1.jpg", "a/3.jpg"]
    p = egomocap.Poses(np.zeros((4, 15, 3)), frames=frames)
    assert p.sequences() == [(0, 2), (2, 3), (3, 4)]
