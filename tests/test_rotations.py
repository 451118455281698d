"""genhoi.rotations' matrix helpers against scipy's Rotation (an independent implementation)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from genhoi.rotations import matrix_from_rotvec, quat_from_matrix, rotation_between


@pytest.mark.parametrize("seed", range(5))
def test_matrix_from_rotvec_matches_scipy(seed: int) -> None:
    vector = np.random.default_rng(seed).normal(size=3)
    np.testing.assert_allclose(matrix_from_rotvec(vector), Rotation.from_rotvec(vector).as_matrix(), atol=1e-12)


def test_matrix_from_rotvec_of_zero_is_identity() -> None:
    np.testing.assert_array_equal(matrix_from_rotvec(np.zeros(3)), np.eye(3))


@pytest.mark.parametrize("seed", range(5))
def test_quat_from_matrix_matches_scipy_up_to_sign(seed: int) -> None:
    rotation = Rotation.random(random_state=seed)
    x, y, z, w = rotation.as_quat()
    quat = quat_from_matrix(rotation.as_matrix())
    expected = np.array([w, x, y, z])
    assert min(np.abs(quat - expected).max(), np.abs(quat + expected).max()) < 1e-9


@pytest.mark.parametrize("seed", range(5))
def test_rotation_between_takes_a_to_b_by_the_smallest_angle(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 3)))
    rotation = rotation_between(a, b)
    np.testing.assert_allclose(rotation @ a, b, atol=1e-12)
    # the smallest rotation's angle is the angle between the vectors (scipy's magnitude of the rotation)
    angle = Rotation.from_matrix(rotation).magnitude()
    assert angle == pytest.approx(np.arccos(np.clip(a @ b, -1.0, 1.0)), abs=1e-9)
    np.testing.assert_array_equal(rotation_between(a, a), np.eye(3))
