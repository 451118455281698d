"""refine_contact's three rules on an axis-aligned box, where every answer has a closed form."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from genhoi import Mesh
from genhoi.perception.contacts import ContactRefinement, RefinementRule, refine_contact
from genhoi.perception.visibility import Visibility
from genhoi.errors import InvalidInputError, ShapeError

HALF = np.array([0.115, 0.13, 0.21])  # the paper's 0.23 × 0.26 × 0.42 m box
BOX = Mesh.from_trimesh(trimesh.creation.box(2 * HALF))


def nearest_on_box(point: np.ndarray) -> np.ndarray:
    """Closed-form nearest surface point of the box [-HALF, HALF] for a point outside it."""
    return np.clip(point, -HALF, HALF)


def object_pose() -> np.ndarray:
    pose = trimesh.transformations.rotation_matrix(0.7, [0.2, -0.3, 1.0])
    pose[:3, 3] = [1.8, 0.1, 0.3]
    return pose


def to_world(pose: np.ndarray, point: np.ndarray) -> np.ndarray:
    return pose[:3, :3] @ point + pose[:3, 3]


def test_visible_hand_goes_to_the_nearest_surface_point():
    coarse = np.array([0.2, 0.05, -0.3])  # outside, beyond an edge region
    result = refine_contact(coarse, [-2.0, 0.0, 0.0], BOX, None, visible=True)
    assert isinstance(result, ContactRefinement) and result.rule is RefinementRule.NEAREST_SURFACE
    np.testing.assert_allclose(result.point, nearest_on_box(coarse), atol=1e-12)
    assert result.displacement == pytest.approx(np.linalg.norm(coarse - nearest_on_box(coarse)), abs=1e-12)
    np.testing.assert_array_equal(result.coarse_point, coarse)


def test_occluded_hand_goes_to_the_last_hit_of_the_camera_ray():
    camera = np.array([-2.0, 0.3, 0.1])
    coarse = np.array([-HALF[0] - 0.01, 0.02, 0.05])  # lifted from depth: just in front of the visible face
    result = refine_contact(coarse, camera, BOX, None, visible=False)
    assert result.rule is RefinementRule.LAST_RAY_HIT
    # The ray leaves the box through the far face x = +HALF[0] (closed form).
    direction = coarse - camera
    t = (HALF[0] - camera[0]) / direction[0]
    expected = camera + t * direction
    assert np.all(np.abs(expected[1:]) < HALF[1:])  # the exit really is on that face
    np.testing.assert_allclose(result.point, expected, atol=1e-12)
    assert result.displacement == pytest.approx(np.linalg.norm(expected - coarse), abs=1e-12)


def test_a_missed_ray_falls_back_to_the_nearest_point_and_says_so():
    camera = np.array([-2.0, 0.0, 0.0])
    coarse = np.array([0.0, HALF[1] + 0.05, 0.0])  # beside the box: the ray along it passes by
    result = refine_contact(coarse, camera, BOX, None, visible=Visibility(False, 0.1, 0.8, 50))
    assert result.rule is RefinementRule.NEAREST_FALLBACK_RAY_MISSED
    np.testing.assert_allclose(result.point, nearest_on_box(coarse), atol=1e-12)


def test_rules_in_the_world_frame():
    pose = object_pose()
    camera_local = np.array([-2.0, 0.3, 0.1])
    coarse_local = np.array([-HALF[0] - 0.01, 0.02, 0.05])
    camera, coarse = to_world(pose, camera_local), to_world(pose, coarse_local)
    occluded = refine_contact(coarse, camera, BOX, pose, visible=False)
    local = refine_contact(coarse_local, camera_local, BOX, None, visible=False)
    assert occluded.rule is RefinementRule.LAST_RAY_HIT
    np.testing.assert_allclose(occluded.point, to_world(pose, local.point), atol=1e-12)
    visible = refine_contact(coarse, camera, BOX, pose, visible=Visibility(True, 0.9, 0.0, 50))
    assert visible.rule is RefinementRule.NEAREST_SURFACE
    np.testing.assert_allclose(visible.point, to_world(pose, nearest_on_box(coarse_local)), atol=1e-12)


def test_bad_inputs():
    with pytest.raises(InvalidInputError):
        refine_contact([0.3, 0, 0], [0.3, 0, 0], BOX, None, visible=False)
    with pytest.raises(ShapeError):
        refine_contact([0.3, 0], [0, 0, 0], BOX, None, visible=True)
    with pytest.raises(InvalidInputError):
        refine_contact([np.nan, 0, 0], [0, 0, 0], BOX, None, visible=True)
