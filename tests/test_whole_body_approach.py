"""Side-face palms approach their contacts along the contact normal (whole_body.approach)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from genhoi.errors import InvalidInputError, ShapeError
from genhoi.tracking.whole_body.approach import ApproachClearance

#: [left, right] inward normals: the left palm presses a side face toward −y, the right hooks
#: under an edge (up and in, +y +z), as the chair's contacts do
SIDE_AND_HOOK = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 1.0]]) / np.array([[1.0], [np.sqrt(2.0)]])


def _quintic(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x**3 * (10 - 15 * x + 6 * x * x)


def test_side_palm_is_held_out_along_its_normal_and_closes_by_the_key_frame():
    clearance = ApproachClearance(standoff_m=0.05, closing_s=0.5)
    key_s = 3.0
    times = np.linspace(1.0, 3.5, 251)
    elapsed = times - 1.0
    offsets = clearance.offsets(times, elapsed, key_s, SIDE_AND_HOOK, ramp_s=0.4)
    assert offsets.shape == (251, 2, 3)
    # the hooking palm keeps its path; the side palm moves only along its outward normal (+y)
    np.testing.assert_array_equal(offsets[:, 1], 0.0)
    np.testing.assert_allclose(offsets[:, 0, [0, 2]], 0.0, atol=1e-15)
    # closed form: standoff · ramp-in quintic · closing quintic
    expected = [0.05 * _quintic(e / 0.4) * _quintic((key_s - t) / 0.5) for t, e in zip(times, elapsed)]
    np.testing.assert_allclose(offsets[:, 0, 1], expected, atol=1e-15)
    # no jump at the handover, the full standoff between the ramp and the closing, none from the key frame on
    assert offsets[0, 0, 1] == 0.0
    middle = (elapsed >= 0.4) & (times <= key_s - 0.5)
    np.testing.assert_allclose(offsets[middle, 0, 1], 0.05)
    np.testing.assert_array_equal(offsets[times >= key_s], 0.0)
    # the closing runs monotonically inward (onto the face along its normal)
    closing = times >= key_s - 0.5
    assert np.all(np.diff(offsets[closing, 0, 1]) <= 1e-15)


def test_a_path_past_a_faces_leading_edge_clears_it_by_the_standoff():
    """A palm path that passes a box's front edge 1.6 cm outside its side face (the chair's backrest
    at 1.75 m) is held ``standoff_m`` further out by the clearance: its distance from the box, by
    trimesh's exact point–mesh distance, grows by the standoff until the closing."""
    box = trimesh.creation.box(extents=(0.37, 0.03, 0.40))  # the backrest: x depth, y thickness, z height
    face_y = 0.015
    contact = np.array([0.0, face_y, 0.0])
    # the reference path: from in front of the box (x < -0.185), 1.6 cm outside the face, then onto the contact
    times = np.linspace(0.0, 2.0, 201)
    path = np.stack([np.interp(times, [0.0, 1.4, 2.0], [-0.45, -0.05, 0.0]),
                     np.interp(times, [0.0, 1.4, 2.0], [face_y + 0.016, face_y + 0.016, face_y]),
                     np.zeros_like(times)], axis=1)  # fmt: skip
    inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    clearance = ApproachClearance(standoff_m=0.04, closing_s=0.5)
    shifted = path + clearance.offsets(times, times + 1.0, 2.0, inward, ramp_s=0.5)[:, 0]
    passing = (path[:, 0] >= -0.185) & (times <= 1.4)  # past the leading edge x = -0.185, before closing in
    before = trimesh.proximity.signed_distance(box, path[passing])
    after = trimesh.proximity.signed_distance(box, shifted[passing])
    # trimesh: negative outside the mesh
    assert passing.sum() > 10
    np.testing.assert_allclose(-before, 0.016, atol=1e-6)
    np.testing.assert_allclose(-after, 0.016 + 0.04, atol=1e-6)
    np.testing.assert_allclose(shifted[-1], contact, atol=1e-12)


def test_support_and_downward_palms_keep_their_path():
    normals = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, -0.95]])  # carrying from below, pressing down from above
    offsets = ApproachClearance().offsets(np.array([0.0, 1.0]), np.array([5.0, 5.0]), 3.0, normals, ramp_s=0.5)
    np.testing.assert_array_equal(offsets, 0.0)


def test_zero_standoff_is_no_clearance_and_bad_values_are_refused():
    offsets = ApproachClearance(standoff_m=0.0).offsets(np.array([0.0]), np.array([1.0]), 2.0, SIDE_AND_HOOK, 0.5)
    np.testing.assert_array_equal(offsets, 0.0)
    with pytest.raises(InvalidInputError, match="standoff_m"):
        ApproachClearance(standoff_m=-0.01)
    with pytest.raises(InvalidInputError, match="closing_s"):
        ApproachClearance(closing_s=0.0)
    with pytest.raises(ShapeError, match="inward_normals"):
        ApproachClearance().offsets(np.array([0.0]), np.array([1.0]), 2.0, np.zeros(3), 0.5)
    with pytest.raises(ShapeError, match="reference_s"):
        ApproachClearance().offsets(np.array([0.0, 1.0]), np.array([1.0]), 2.0, SIDE_AND_HOOK, 0.5)
    with pytest.raises(InvalidInputError, match="ramp_s"):
        ApproachClearance().offsets(np.array([0.0]), np.array([1.0]), 2.0, SIDE_AND_HOOK, 0.0)
    assert issubclass(InvalidInputError, ValueError)


def test_whole_body_takes_the_clearance_as_plain_values():
    from genhoi.tracking.whole_body import WholeBodyController

    controller = WholeBodyController(approach={"standoff_m": 0.03, "closing_s": 0.4})
    assert controller.approach == ApproachClearance(0.03, 0.4)
    assert controller.config()["approach"] == {"standoff_m": 0.03, "closing_s": 0.4}
