"""The Mesh API (issue 12 item 4, issue 13 defect 8): ``genhoi.Mesh`` wraps the core mesh (one
query per method, optional pose) instead of subclassing it, and refuses non-rigid poses and
non-integral face indices instead of silently changing them."""

from __future__ import annotations

import genhoi
import numpy as np
import pytest
import trimesh
from genhoi import _core
from genhoi.errors import InvalidInputError

HALF = np.array([0.1, 0.2, 0.3])


@pytest.fixture(scope="module")
def box():
    return genhoi.Mesh.from_trimesh(trimesh.creation.box(2 * HALF))


def _rigid(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pose = trimesh.transformations.rotation_matrix(rng.uniform(0, 2 * np.pi), rng.normal(size=3))
    pose[:3, 3] = rng.uniform(-1, 1, size=3)
    return pose


def test_mesh_wraps_the_core_object():
    assert not issubclass(genhoi.Mesh, _core.Mesh)
    core_queries = {name for name in dir(_core.Mesh) if not name.startswith("_")}
    # one method per query in the core, each with an optional pose
    assert {"closest", "cast", "ray_all_hits", "contains", "signed_distance"} <= core_queries
    assert not core_queries & {"closest_points", "closest_details", "ray_first_hits", "ray_last_hits", "cast_rays"}


@pytest.mark.parametrize(
    "bad, what",
    [
        (np.diag([2.0, 2.0, 2.0, 1.0]), "scale"),
        (np.diag([1.0, 1.0, 0.5, 1.0]), "anisotropic scale"),
        (np.array([[1, 0.3, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]), "shear"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "reflection"),
        (np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0.1, 0, 0, 1.0]]), "projective last row"),
        (np.diag([1.0, 1.0, 1.0, 2.0]), "homogeneous scale"),
    ],
)
def test_non_rigid_poses_are_refused_by_every_query(box, bad, what):
    point, direction = np.array([0.5, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0])
    queries = [
        lambda pose: box.closest(point, pose),
        lambda pose: box.closest_points(np.tile(point, (3, 1)), pose),
        lambda pose: box.cast(point, direction, pose=pose),
        lambda pose: box.ray_first_hits(point, direction, pose=pose),
        lambda pose: box.ray_last_hits(np.tile(point, (3, 1)), direction, pose=pose),
        lambda pose: box.ray_all_hits(point, direction, pose=pose),
        lambda pose: box.contains(point, pose),
        lambda pose: box.signed_distance(point, pose),
    ]
    for query in queries:
        with pytest.raises(InvalidInputError, match="pose: not a rigid transform"):
            query(bad)
        query(np.eye(4))  # the identity is fine


def test_a_pose_answers_as_the_moved_mesh_does(box):
    """Independent expectation: the box's closed-form signed distance in its own frame."""
    rng = np.random.default_rng(3)
    for seed in range(5):
        pose = _rigid(seed)
        world = rng.uniform(-1.5, 1.5, size=(200, 3))
        local = (world - pose[:3, 3]) @ pose[:3, :3]
        outside = np.linalg.norm(np.maximum(np.abs(local) - HALF, 0.0), axis=1)
        inside = np.minimum(np.max(np.abs(local) - HALF, axis=1), 0.0)
        np.testing.assert_allclose(box.signed_distance(world, pose), outside + inside, atol=1e-12)
        closest = box.closest(world, pose)
        np.testing.assert_allclose(closest.distances, np.abs(outside + inside), atol=1e-12)
        points, distances = box.closest_points(world, pose)
        np.testing.assert_array_equal(points, closest.points)
        np.testing.assert_array_equal(distances, closest.distances)


def test_the_wrapper_keeps_the_public_results(box):
    point = np.array([0.5, 0.0, 0.0])
    found, distance = box.closest_points(point)
    np.testing.assert_allclose(found, [0.1, 0.0, 0.0], atol=1e-12)
    assert distance == pytest.approx(0.4)
    points, hit = box.ray_first_hits(point, [-1.0, 0.0, 0.0])
    np.testing.assert_allclose(points, [0.1, 0.0, 0.0], atol=1e-12)
    assert hit
    points, hit = box.ray_last_hits(point, [-1.0, 0.0, 0.0])
    np.testing.assert_allclose(points, [-0.1, 0.0, 0.0], atol=1e-12)
    hits = box.cast(np.tile(point, (2, 1)), [[-1.0, 0, 0], [1.0, 0, 0]], selection=genhoi.RaySelection.LAST)
    np.testing.assert_array_equal(hits.hit, [True, False])
    assert hits.triangles[1] == -1 and np.isnan(hits.distances[1])
    every = box.ray_all_hits([0.5, 0.05, 0.02], [-1.0, 0.0, 0.0])  # off the faces' diagonals: one hit per side
    np.testing.assert_allclose(every.distances, [0.4, 0.6], atol=1e-12)
    assert box.contains([0.0, 0.0, 0.0]) and box.signed_distance([0.0, 0.0, 0.0]) == pytest.approx(-0.1)
    assert box.is_closed and box.topology == "closed" and box.winding == "outward"
    np.testing.assert_allclose(box.bounds, [-HALF, HALF])
    assert "12 faces" in repr(box)


def test_non_integral_face_indices_are_refused():
    tm = trimesh.creation.box((0.2, 0.2, 0.2))
    with pytest.raises(InvalidInputError, match="faces"):
        genhoi.Mesh(tm.vertices, tm.faces + 0.5)
    with pytest.raises(InvalidInputError, match="faces"):
        genhoi.Mesh(tm.vertices, np.where(tm.faces == 0, np.nan, tm.faces))
    with pytest.raises(InvalidInputError, match="faces"):
        genhoi.Mesh(tm.vertices, tm.faces.astype(str))
    mesh = genhoi.Mesh(tm.vertices, tm.faces.astype(float))
    np.testing.assert_array_equal(mesh.faces, tm.faces)
