"""The stance step's batched frame quantities (genhoi.tracking.whole_body.frames) against
MuJoCo's own functions: point Jacobians against ``mj_jac`` per point on random G1 states, and the
rotation errors against ``mju_mat2Quat`` + ``mju_quat2Vel``."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import random_qpos
from genhoi.errors import NonFiniteError, ShapeError
from genhoi.tracking.whole_body.frames import PointJacobians, rotation_errors, skew_matrices


def _random_rotations(rng, k: int, angles: np.ndarray) -> np.ndarray:
    axes = rng.normal(size=(k, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    out = np.empty((k, 3, 3))
    for i in range(k):
        quat = np.zeros(4)
        mujoco.mju_axisAngle2Quat(quat, axes[i], angles[i])
        matrix = np.zeros(9)
        mujoco.mju_quat2Mat(matrix, quat)
        out[i] = matrix.reshape(3, 3)
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_point_jacobians_match_mj_jac_on_random_states(g1, g1_mujoco, seed):
    model = g1_mujoco
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    data.qpos[:] = random_qpos(g1, rng)
    data.qvel[:] = rng.normal(size=model.nv)
    mujoco.mj_forward(model, data)
    bodies = rng.choice(np.arange(1, model.nbody), size=3, replace=False)
    local = rng.normal(0, 0.1, (3, 4, 3))
    linear, angular = np.zeros((3, 3, model.nv)), np.zeros((3, 3, model.nv))
    for i, body in enumerate(bodies):
        mujoco.mj_jacBody(model, data, linear[i], angular[i], int(body))
    rotation = data.xmat[bodies].reshape(3, 3, 3)
    out = PointJacobians(local).compute(linear, angular, rotation, np.full((3, 4, 3, model.nv), np.nan))
    for i, body in enumerate(bodies):
        for k in range(4):
            point = rotation[i] @ local[i, k] + data.xpos[body]
            expected = np.zeros((3, model.nv))
            mujoco.mj_jac(model, data, expected, None, point, int(body))
            np.testing.assert_allclose(out[i, k], expected, rtol=0, atol=1e-10)


def test_skew_matrices_are_the_cross_product():
    rng = np.random.default_rng(3)
    v, w = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    np.testing.assert_allclose(np.einsum("kij,kj->ki", skew_matrices(v), w), np.cross(v, w), atol=1e-14)


def test_rotation_errors_match_mujoco():
    """Small, ordinary and near-π relative rotations; MuJoCo's log of ``target · currentᵀ``."""
    rng = np.random.default_rng(4)
    k = 12
    currents = _random_rotations(rng, k, rng.uniform(0, np.pi, k))
    deltas = _random_rotations(rng, k, np.concatenate([[1e-9, 1e-6, 0.01], rng.uniform(0, 3, 6), [3.1, 3.14, 3.1415]]))
    targets = deltas @ currents
    ours = rotation_errors(targets, currents)
    for i in range(k):
        quat, expected = np.zeros(4), np.zeros(3)
        mujoco.mju_mat2Quat(quat, (targets[i] @ currents[i].T).reshape(-1))
        mujoco.mju_quat2Vel(expected, quat, 1.0)
        np.testing.assert_allclose(ours[i], expected, rtol=0, atol=1e-10)


def test_bad_inputs_are_named():
    with pytest.raises(ShapeError, match="currents"):
        rotation_errors(np.tile(np.eye(3), (2, 1, 1)), np.tile(np.eye(3), (3, 1, 1)))
    bad = np.tile(np.eye(3), (2, 1, 1))
    bad[1, 0, 0] = np.nan
    with pytest.raises(NonFiniteError, match="targets"):
        rotation_errors(bad, np.tile(np.eye(3), (2, 1, 1)))
    with pytest.raises(ShapeError, match="local_points"):
        PointJacobians(np.zeros((2, 3)))
