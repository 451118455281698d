"""Cameras: the azimuth convention, look-at geometry, projection against OpenCV's projectPoints,
ray/unproject round trips, and camera.json."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from genhoi.camera import Camera, CameraSpec, intrinsics_from_fovy, look_at
from genhoi.errors import FileFormatError, InvalidInputError, ShapeError

TARGET = np.array([0.9, 0.0, 0.55])


def random_camera(rng) -> Camera:
    spec = CameraSpec(
        azimuth_deg=rng.uniform(0, 360), elevation_deg=rng.uniform(-30, 60), distance=rng.uniform(1, 6),
        fovy_deg=rng.uniform(30, 90), width=int(rng.integers(100, 900)), height=int(rng.integers(100, 700)),
    )  # fmt: skip
    return spec.camera(rng.normal(size=3))


@pytest.mark.parametrize(
    "azimuth, direction",
    [(0.0, (1, 0)), (90.0, (0, 1)), (180.0, (-1, 0)), (270.0, (0, -1))],
)
def test_azimuth_convention(azimuth, direction):
    spec = CameraSpec(azimuth_deg=azimuth, elevation_deg=20.0, distance=3.5)
    offset = spec.position(TARGET) - TARGET
    horizontal = offset[:2] / np.linalg.norm(offset[:2])
    np.testing.assert_allclose(horizontal, direction, atol=1e-12)
    assert np.degrees(np.arctan2(offset[2], np.linalg.norm(offset[:2]))) == pytest.approx(20.0)
    assert np.linalg.norm(offset) == pytest.approx(3.5)


def test_look_at_puts_the_target_at_the_principal_point_and_up_up():
    camera = CameraSpec(azimuth_deg=30.0).camera(TARGET)
    np.testing.assert_allclose(camera.project(TARGET)[0], camera.K[:2, 2], atol=1e-9)
    above = camera.project(TARGET + [0.0, 0.0, 0.3])[0]
    assert above[1] < camera.K[1, 2]  # up in the world is up (smaller v) in the image
    assert abs(above[0] - camera.K[0, 2]) < 1e-6  # no roll
    rotation = camera.world_from_camera[:3, :3]
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)


def test_intrinsics():
    K = intrinsics_from_fovy(60.0, 640, 480)
    assert K[0, 0] == K[1, 1] == pytest.approx(240.0 / np.tan(np.radians(30.0)))
    np.testing.assert_allclose(K[:2, 2], (319.5, 239.5))


def test_projection_matches_opencv():
    rng = np.random.default_rng(1)
    for _ in range(5):
        camera = random_camera(rng)
        points = camera.center + rng.normal(size=(50, 3)) * 2.0
        in_front = camera.depth(points) > 0.1
        points = points[in_front]
        camera_from_world = camera.camera_from_world
        rvec, _ = cv2.Rodrigues(camera_from_world[:3, :3])
        expected, _ = cv2.projectPoints(points, rvec, camera_from_world[:3, 3], camera.K, np.zeros(5))
        np.testing.assert_allclose(camera.project(points), expected.reshape(-1, 2), rtol=1e-9, atol=1e-7)


def test_ray_and_unproject_round_trip():
    rng = np.random.default_rng(2)
    camera = random_camera(rng)
    pixels = rng.uniform((0, 0), (camera.width, camera.height), size=(40, 2))
    rays = camera.ray(pixels)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0)
    distances = rng.uniform(0.5, 10.0, size=40)
    points = camera.center + rays * distances[:, None]
    np.testing.assert_allclose(camera.project(points), pixels, atol=1e-8)
    depth = camera.depth(points)
    np.testing.assert_allclose(camera.unproject(pixels, depth), points, atol=1e-9)


def test_points_behind_are_nan():
    camera = CameraSpec().camera(TARGET)
    behind = camera.center - (TARGET - camera.center)
    assert np.all(np.isnan(camera.project(behind)))


def test_json_round_trip(tmp_path):
    camera = CameraSpec(azimuth_deg=75.0, width=320, height=240, name="cam").camera(TARGET)
    path = camera.to_json(tmp_path / "out" / "camera.json")
    data = json.loads(path.read_text())
    assert set(data) >= {"name", "width", "height", "K", "world_from_camera"}
    loaded = Camera.from_json(path)
    assert (loaded.name, loaded.width, loaded.height) == ("cam", 320, 240)
    np.testing.assert_array_equal(loaded.K, camera.K)
    np.testing.assert_array_equal(loaded.world_from_camera, camera.world_from_camera)
    assert not list((tmp_path / "out").glob(".camera.json*"))  # no temporary left behind


def test_errors(tmp_path):
    with pytest.raises(InvalidInputError):
        CameraSpec(distance=0.0)
    with pytest.raises(InvalidInputError):
        CameraSpec(fovy_deg=180.0)
    with pytest.raises(InvalidInputError):
        look_at((0, 0, 1), (0, 0, 0))  # looking straight down the up axis
    with pytest.raises(ShapeError):
        Camera("c", 10, 10, np.eye(2), np.eye(4))
    with pytest.raises(InvalidInputError):
        Camera("c", 10, 10, np.eye(3), np.diag([1.0, 1.0, -1.0, 1.0]))
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(FileFormatError):
        Camera.from_json(tmp_path / "broken.json")
    (tmp_path / "partial.json").write_text('{"name": "c"}')
    with pytest.raises(FileFormatError):
        Camera.from_json(tmp_path / "partial.json")
    with pytest.raises(ShapeError):
        CameraSpec().camera(TARGET).project(np.zeros((3, 2)))
