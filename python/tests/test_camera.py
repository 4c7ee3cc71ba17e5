"""OcamCamera against a NumPy re-implementation of the reference's OCamCalib formulas
(reference-method §1.2, §1.3) on the real calibration files, and the reference's own values."""

import json

import numpy as np
import pytest

import egomocap


def reference_camera(path):
    """cx, cy and the two polynomials of an EgoWholeMocap JSON, read with the json module."""
    c = json.loads(path.read_text())
    return c["intrinsic"][0][2], c["intrinsic"][1][2], np.array(c["polynomialC2W"]), np.array(c["polynomialW2C"])


def world2camera(points, cx, cy, w2c):
    """§1.3: θ = atan(−Z / n), ρ = Σ W2C[i] θ^i, u = X/n ρ + cx, v = Y/n ρ + cy."""
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    n = np.hypot(x, y)
    theta = np.arctan(-z / n)
    rho = sum(c * theta**i for i, c in enumerate(w2c))
    return np.stack([x / n * rho + cx, y / n * rho + cy], axis=-1)


def camera2world(pixels, depth, cx, cy, c2w):
    """§1.2: ray (x, y, −Σ C2W[i] ρ^i) normalised, times the distance from the centre."""
    x, y = pixels[..., 0] - cx, pixels[..., 1] - cy
    zc = np.polyval(c2w[::-1], np.hypot(x, y))
    ray = np.stack([x, y, -zc], axis=-1)
    return ray / np.linalg.norm(ray, axis=-1, keepdims=True) * np.asarray(depth)[..., None]


@pytest.mark.parametrize("name", ["fisheye.calibration_01_12.json", "fisheye.calibration.json"])
def test_projection_and_unprojection_match_the_reference_formulas(calibration_dir, name):
    path = calibration_dir / name
    cam = egomocap.OcamCamera.load(path)
    cx, cy, c2w, w2c = reference_camera(path)
    assert cam.principal_point == (cx, cy) and cam.image_size == (1280, 1024)
    np.testing.assert_array_equal(cam.c2w, c2w)
    np.testing.assert_array_equal(cam.w2c, w2c)

    rng = np.random.default_rng(1)
    # Points in front of the camera and beside it (up to ~100° off the axis), 0.2–2 m away.
    points = rng.uniform([-1.5, -1.5, -0.2], [1.5, 1.5, 2.0], (4, 50, 3))
    got = cam.project(points)
    assert got.shape == (4, 50, 2)
    np.testing.assert_allclose(got, world2camera(points, cx, cy, w2c), rtol=0, atol=1e-9)

    pixels = rng.uniform([200, 100], [1100, 950], (300, 2))
    depth = rng.uniform(0.1, 3.0, 300)
    np.testing.assert_allclose(
        cam.unproject(pixels, depth), camera2world(pixels, depth, cx, cy, c2w), rtol=0, atol=1e-12
    )
    rays = cam.pixel_to_ray(pixels)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(rays, camera2world(pixels, 1.0, cx, cy, c2w), atol=1e-12)


def test_the_reference_values_of_the_01_12_camera():
    # reference-method §1.3, "Reference values (ref, 01_12)", printed to 6 decimals.
    cam = egomocap.OcamCamera.builtin_01_12()
    np.testing.assert_allclose(cam.unproject([640, 512], 1.0), [0.086668, -0.052960, 0.994829], atol=1e-6)
    np.testing.assert_allclose(cam.unproject([300, 800], 0.5), [-0.376936, 0.326448, 0.036751], atol=1e-6)
    np.testing.assert_allclose(cam.project([0.2, 0.3, 1.0]), [670.836977, 611.731155], atol=1e-6)
    np.testing.assert_allclose(cam.project([-0.2, 0.17, 0.53]), [512.012258, 614.737124], atol=1e-6)


def test_the_built_in_camera_is_the_shared_file(calibration_dir):
    assert egomocap.OcamCamera.builtin_01_12() == egomocap.OcamCamera.load(
        calibration_dir / "fisheye.calibration_01_12.json"
    )


def test_field_of_view():
    cam = egomocap.OcamCamera.builtin_01_12()
    # §1.4: the angle from the axis is atan2(ρ, −zc); 512 px → 112.3° (the circle radius).
    assert np.degrees(cam.max_angle) == pytest.approx(112.3, abs=0.05)
    a = np.radians([10.0, 100.0, 120.0])
    points = np.stack([np.sin(a), np.zeros(3), np.cos(a)], axis=-1)
    np.testing.assert_array_equal(cam.sees(points), [True, True, False])


def test_a_point_without_a_pixel_raises_naming_its_index():
    cam = egomocap.OcamCamera.builtin_01_12()
    points = np.ones((2, 3, 3))
    points[1, 2] = [0.0, 0.0, -1.0]  # on the backward axis
    with pytest.raises(egomocap.EgomocapError, match=r"point \[1, 2\]"):
        cam.project(points)
    with pytest.raises(egomocap.EgomocapError, match="last axis must hold 3"):
        cam.project(np.ones((4, 2)))
    with pytest.raises(egomocap.EgomocapError, match="distance"):
        cam.unproject(np.ones((4, 2)), np.ones(3))


def test_a_bad_calibration_names_its_field(tmp_path, calibration_dir):
    c = json.loads((calibration_dir / "fisheye.calibration_01_12.json").read_text())
    c["polynomialC2W"][0] = 5.0
    with pytest.raises(egomocap.EgomocapError, match="polynomialC2W"):
        egomocap.OcamCamera.from_json(json.dumps(c))
    del c["polynomialW2C"]
    path = tmp_path / "calib.json"
    path.write_text(json.dumps(c))
    with pytest.raises(egomocap.EgomocapError, match="polynomialW2C") as e:
        egomocap.OcamCamera.load(path)
    assert "calib.json" in str(e.value)
