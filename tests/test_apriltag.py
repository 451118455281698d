"""AprilTag object pose: tags textured on object faces in the MuJoCo scene, rendered through the
scene camera, detected and solved back to the object's world pose (< 1 cm, < 2°); synthetic
tag images decode; pose files of external estimators load in the world or camera frame."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless rendering

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from genhoi.camera import CameraSpec  # noqa: E402
from genhoi.errors import FileFormatError, InvalidInputError  # noqa: E402
from genhoi.objects import get_object  # noqa: E402
from genhoi.perception.apriltag import (  # noqa: E402
    PoseFrame,
    TagPlacement,
    add_tag_to_spec,
    detect_tags,
    estimate_object_pose,
    face_tag_placement,
    load_pose_file,
    tag_image,
)
from genhoi.scene import Scene, SceneRenderer, build_spec  # noqa: E402


def yaw_pose(position, yaw_deg: float) -> np.ndarray:
    yaw = np.radians(yaw_deg)
    pose = np.eye(4)
    pose[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]]
    pose[:3, 3] = position
    return pose


def rotation_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    relative = a[:3, :3].T @ b[:3, :3]
    return float(np.degrees(np.arccos(np.clip((np.trace(relative) - 1.0) / 2.0, -1.0, 1.0))))


def render_tagged(name: str, pose: np.ndarray, placements: list[TagPlacement], camera: CameraSpec):
    scene = Scene(get_object(name), pose, camera)
    spec = build_spec(scene)
    for placement in placements:
        add_tag_to_spec(spec, placement)
    model = spec.compile()
    with SceneRenderer(model, camera.width, camera.height, camera.name) as renderer:
        return renderer.render_rgb(), renderer.camera(), scene


CASES = [
    # object, pose, faces, tag size (m), camera
    ("box", yaw_pose((1.8, 0.0, 0.3), 0.0), ["+x"], 0.15, CameraSpec(azimuth_deg=20.0, distance=2.0)),
    ("box", yaw_pose((1.5, 0.3, 0.3), 25.0), ["+x", "+y"], 0.15, CameraSpec(azimuth_deg=60.0, distance=2.2)),
    (
        "table",
        yaw_pose((1.4, -0.2, 0.496), -15.0),
        ["+z"],
        0.24,
        CameraSpec(azimuth_deg=10.0, elevation_deg=50.0, distance=1.8),
    ),  # fmt: skip
    ("box", yaw_pose((1.8, 0.0, 0.3), 10.0), ["+x"], 0.15, CameraSpec(azimuth_deg=30.0)),  # the default 3.5 m view
]


@pytest.mark.parametrize("name, pose, faces, size, camera", CASES)
def test_pose_from_rendered_tags(name, pose, faces, size, camera):
    bounds = get_object(name).mesh.bounds
    placements = [face_tag_placement(bounds, face, tag_id=3 + i, size=size) for i, face in enumerate(faces)]
    image, calibrated, scene = render_tagged(name, pose, placements, camera)
    estimate = estimate_object_pose(image, calibrated, placements)
    assert set(estimate.tag_ids) == {p.tag_id for p in placements}
    position_error = np.linalg.norm(estimate.world_from_object[:3, 3] - pose[:3, 3])
    assert position_error < 0.01
    assert rotation_error_deg(estimate.world_from_object, pose) < 2.0
    assert estimate.reprojection_error < 1.0
    np.testing.assert_allclose(
        calibrated.world_from_camera @ estimate.camera_from_object, estimate.world_from_object, atol=1e-9
    )


def test_detected_corners_match_the_projected_tag_corners():
    pose = yaw_pose((1.8, 0.0, 0.3), 0.0)
    placement = face_tag_placement(get_object("box").mesh.bounds, "+x", tag_id=11, size=0.15)
    image, camera, _ = render_tagged("box", pose, [placement], CameraSpec(azimuth_deg=20.0, distance=2.0))
    (detection,) = detect_tags(image, camera.K, tag_size=0.15)
    corners = placement.corners_in_object() @ pose[:3, :3].T + pose[:3, 3]
    np.testing.assert_allclose(detection.corners, camera.project(corners), atol=0.6)  # sub-pixel, same order
    expected = camera.camera_from_world @ pose @ placement.object_from_tag
    assert np.linalg.norm(detection.camera_from_tag[:3, 3] - expected[:3, 3]) < 0.01


def test_synthetic_tag_images_decode():
    for tag_id in (0, 42, 586):
        image = np.pad(tag_image(tag_id, pixels_per_cell=10), 20, constant_values=255)
        (detection,) = detect_tags(image)
        assert detection.tag_id == tag_id and detection.camera_from_tag is None
        # the black square spans 8 cells of 10 px inside a 10-px quiet zone and the 20-px pad:
        # its edges lie at 29.5 and 109.5 in the pixel-centre convention
        np.testing.assert_allclose(detection.corners[0], (29.5, 29.5), atol=0.5)
        np.testing.assert_allclose(detection.corners[2], (109.5, 109.5), atol=0.5)


def test_no_tag_visible():
    camera = CameraSpec().camera((0.9, 0.0, 0.5))
    with pytest.raises(InvalidInputError, match="visible"):
        estimate_object_pose(np.full((480, 640, 3), 128, np.uint8), camera, [TagPlacement(1, 0.1, np.eye(4))])
    with pytest.raises(InvalidInputError):
        TagPlacement(900, 0.1, np.eye(4))


def test_pose_files(tmp_path):
    pose = yaw_pose((1.2, -0.3, 0.4), 33.0)
    text = tmp_path / "pose.txt"
    np.savetxt(text, pose)
    np.testing.assert_allclose(load_pose_file(text), pose, atol=1e-12)
    npy = tmp_path / "pose.npy"
    np.save(npy, pose)
    np.testing.assert_allclose(load_pose_file(npy), pose)
    camera = CameraSpec().camera((0.9, 0.0, 0.5))
    camera_from_object = camera.camera_from_world @ pose
    as_json = tmp_path / "foundationpose.json"
    as_json.write_text(json.dumps({"camera_from_object": camera_from_object.tolist()}))
    np.testing.assert_allclose(load_pose_file(as_json, camera=camera), pose, atol=1e-12)
    np.savetxt(text, camera_from_object, delimiter=",")
    np.testing.assert_allclose(load_pose_file(text, PoseFrame.CAMERA, camera), pose, atol=1e-12)
    with pytest.raises(InvalidInputError, match="camera"):
        load_pose_file(text, PoseFrame.CAMERA)
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 3")
    with pytest.raises(FileFormatError):
        load_pose_file(bad)
    np.savetxt(bad, np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(FileFormatError, match="rotation"):
        load_pose_file(bad)
