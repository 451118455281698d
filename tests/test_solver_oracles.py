"""The solvers checked against expectations they do not compute themselves (issue 13's list of
tests that trusted the solver's own ``projected_gradient``, ``position_errors`` and cost): the
cost is rebuilt from the paper's eq. 10 with forward kinematics, the errors from FK and scipy's
rotation angle, and first-order optimality on the box (KKT) from central finite differences of
that rebuilt cost, with the box written out from the paper's bounds and the joint limits."""

from __future__ import annotations

import genhoi
import numpy as np
import pytest
from genhoi import IKTarget, solve_ik
from scipy.spatial.transform import Rotation

DELTA = 0.06  # paper: inward bias δ (m)
WEIGHTS = {"position": 20.0, "rotation": 5.0, "regularization": 0.25}  # paper eq. 10 defaults
#: reduced state: x, y, z, yaw, waist pitch (joint 14), left arm (15–21), right arm (22–28)
JOINTS = [14, *range(15, 22), *range(22, 29)]


def _reference_and_targets(robot, rng):
    qpos = robot.default_qpos()
    limits = robot.joint_limits
    middle, half = limits.mean(axis=1), 0.5 * (limits[:, 1] - limits[:, 0])
    qpos[7 + 15 :] = middle[15:] + 0.3 * half[15:] * rng.uniform(-1, 1, size=14)
    qpos[7 + 14] = rng.uniform(0.0, 0.4)
    goal = qpos.copy()
    goal[7 + 15 :] = np.clip(goal[7 + 15 :] + rng.uniform(-0.3, 0.3, size=14), limits[15:, 0], limits[15:, 1])
    goal[0] += rng.uniform(-0.1, 0.1)
    targets = robot.hand_poses(goal)
    if np.linalg.norm(targets[0, :3, 3] - targets[1, :3, 3]) < 0.2:
        return _reference_and_targets(robot, rng)
    return qpos, targets


def _biased(targets: np.ndarray) -> np.ndarray:
    """Each hand's target moved δ toward the other's (paper: inward bias)."""
    out = targets.copy()
    inward = targets[1, :3, 3] - targets[0, :3, 3]
    inward /= np.linalg.norm(inward)
    out[0, :3, 3] += DELTA * inward
    out[1, :3, 3] -= DELTA * inward
    return out


def _box(robot) -> np.ndarray:
    limits = robot.joint_limits
    box = [(-np.inf, np.inf), (-np.inf, np.inf), (0.3, 0.8), (-np.pi, np.pi), (0.0, 0.58)]
    box += [tuple(limits[j]) for j in JOINTS[1:]]
    return np.array(box)


def _errors(robot, qpos, targets):
    poses = robot.hand_poses(qpos)
    position = np.linalg.norm(poses[:, :3, 3] - targets[:, :3, 3], axis=1)
    rotation = np.array([(Rotation.from_matrix(t[:3, :3]).inv() * Rotation.from_matrix(p[:3, :3])).magnitude()
                         for t, p in zip(targets, poses)])  # fmt: skip
    return position, rotation


def _cost(robot, qpos_ref, h_ref, targets, h) -> float:
    """Paper eq. 10 as ½‖r‖²: Σ w_p‖p − p̄*‖² + w_R‖Log(R*ᵀR)‖² + λ‖h − h_ref‖², halved."""
    position, rotation = _errors(robot, robot.qpos_from_state(qpos_ref, h), targets)
    step = np.asarray(h) - h_ref
    step[3] = (step[3] + np.pi) % (2 * np.pi) - np.pi
    return 0.5 * (WEIGHTS["position"] * np.sum(position**2) + WEIGHTS["rotation"] * np.sum(rotation**2)
                  + WEIGHTS["regularization"] * np.sum(step**2))  # fmt: skip


@pytest.mark.parametrize("seed", range(6))
def test_terminal_solution_is_feasible_and_first_order_optimal_by_finite_differences(g1, seed):
    rng = np.random.default_rng(100 + seed)
    qpos_ref, targets = _reference_and_targets(g1, rng)
    result = genhoi.solve_terminal(g1, qpos_ref, targets)
    biased = _biased(targets)
    np.testing.assert_allclose(result.targets, biased, atol=1e-12)
    box = _box(g1)
    h = result.state
    assert np.all(h >= box[:, 0]) and np.all(h <= box[:, 1])
    # the state is the solved configuration's (FK of the reduced coordinates), the rest held at the reference
    np.testing.assert_allclose(result.qpos[[0, 1, 2]], h[:3], atol=1e-12)
    np.testing.assert_allclose(result.qpos[7 + np.array(JOINTS)], h[4:], atol=1e-12)
    np.testing.assert_array_equal(result.qpos[7 : 7 + 14], qpos_ref[7 : 7 + 14])  # legs, waist yaw/roll held
    # errors and cost from FK, not from the solver
    position, rotation = _errors(g1, result.qpos, biased)
    np.testing.assert_allclose(result.position_errors, position, atol=1e-9)
    np.testing.assert_allclose(result.rotation_errors, rotation, atol=1e-7)
    h_ref = np.clip(g1.state_from_qpos(qpos_ref), box[:, 0], box[:, 1])
    assert result.cost == pytest.approx(_cost(g1, qpos_ref, h_ref, biased, h), rel=1e-9, abs=1e-12)
    assert result.initial_cost == pytest.approx(_cost(g1, qpos_ref, h_ref, biased, h_ref), rel=1e-9)
    # KKT on the box from central differences of the rebuilt cost
    step = 1e-6
    gradient = np.zeros_like(h)
    for k in range(len(h)):
        up, down = h.copy(), h.copy()
        up[k] += step
        down[k] -= step
        gradient[k] = (_cost(g1, qpos_ref, h_ref, biased, up) - _cost(g1, qpos_ref, h_ref, biased, down)) / (2 * step)
    projected = h - np.clip(h - gradient, box[:, 0], box[:, 1])
    assert np.max(np.abs(projected)) < 1e-5, (projected, gradient)


def test_ik_on_a_box_by_forward_kinematics_and_finite_differences(g1):
    """test_ik's box case (upper body in a ±0.2 rad box, a 0.9-scale random goal): bounds held, errors
    from FK, KKT of ½Σ(‖e_p‖² + ‖e_R‖²) by central differences, and the active set from the values."""
    rng = np.random.default_rng(3)
    limits = g1.joint_limits
    goal = g1.default_qpos()
    middle, half = limits.mean(axis=1), 0.5 * (limits[:, 1] - limits[:, 0])
    goal[7:] = middle + 0.9 * half * rng.uniform(-1, 1, size=len(middle))
    goal[7:19] = 0.0
    poses = g1.hand_poses(goal)
    dofs = ["waist_pitch_joint", *g1.spec.left_arm_joints, *g1.spec.right_arm_joints]
    columns = 7 + np.array([g1.joint_names.index(name) for name in dofs])
    frames = (g1.spec.left_hand, g1.spec.right_hand)
    targets = [IKTarget(f.link, f.link_from_frame, p[:3, 3], p[:3, :3], 1.0, 1.0) for f, p in zip(frames, poses)]
    start = g1.default_qpos()
    bounds = np.tile([-0.2, 0.2], (len(dofs), 1))
    result = solve_ik(g1, start, targets, dofs, bounds)
    x = result.state
    assert np.all(x >= -0.2) and np.all(x <= 0.2)
    np.testing.assert_array_equal(result.qpos[columns], x)

    def cost(values):
        qpos = start.copy()
        qpos[columns] = values
        position, rotation = _errors(g1, qpos, poses)
        return 0.5 * (np.sum(position**2) + np.sum(rotation**2)), position, rotation

    _, position, rotation = cost(x)
    np.testing.assert_allclose(result.position_errors, position, atol=1e-9)
    np.testing.assert_allclose(result.rotation_errors, rotation, atol=1e-7)
    gradient = np.array([(cost(x + e)[0] - cost(x - e)[0]) / 2e-6 for e in 1e-6 * np.eye(len(x))])
    projected = x - np.clip(x - gradient, -0.2, 0.2)
    assert np.max(np.abs(projected)) < 1e-5, projected
    on_bound = np.isclose(np.abs(x), 0.2, rtol=0, atol=1e-12)
    assert on_bound.any(), "a 0.2 rad box around zero cannot reach a 0.9-scale random pose"
    assert {b.name for b in result.active_bounds} == {dofs[k] for k in np.flatnonzero(on_bound)}
