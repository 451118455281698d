"""Multi-frame IK (genhoi.solve_ik) against closed forms, genhoi FK and scipy."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

import genhoi
from genhoi import IKTarget, SolveStatus, solve_ik


@pytest.fixture(scope="module")
def robot():
    return genhoi.Robot.g1()


def upper_body_dofs(robot):
    return ["waist_pitch_joint", *robot.spec.left_arm_joints, *robot.spec.right_arm_joints]


def random_upper_body(robot, rng, scale=0.6):
    qpos = robot.default_qpos()
    limits = robot.joint_limits
    middle = limits.mean(axis=1)
    half = 0.5 * (limits[:, 1] - limits[:, 0])
    qpos[7:] = middle + scale * half * rng.uniform(-1, 1, size=len(middle))
    qpos[7:19] = 0.0  # legs straight
    return qpos


def perturbed(robot, qpos, rng, sigma=0.3):
    """``qpos`` with the upper-body DoFs moved by N(0, sigma²) rad, clipped to the limits."""
    idx = np.array([robot.joint_names.index(n) for n in upper_body_dofs(robot)])
    limits = robot.joint_limits[idx]
    out = qpos.copy()
    out[7 + idx] = np.clip(qpos[7 + idx] + rng.normal(0.0, sigma, len(idx)), limits[:, 0], limits[:, 1])
    return out


def hand_targets(robot, qpos, position_weight=1.0, rotation_weight=1.0, with_rotation=True):
    poses = robot.hand_poses(qpos)
    out = []
    for frame, pose in zip((robot.spec.left_hand, robot.spec.right_hand), poses):
        out.append(
            IKTarget(
                frame.link,
                frame.link_from_frame,
                pose[:3, 3],
                pose[:3, :3] if with_rotation else None,
                position_weight,
                rotation_weight,
            )
        )
    return out


@pytest.mark.parametrize("seed", range(6))
def test_reachable_pose_targets_are_met(robot, seed):
    rng = np.random.default_rng(seed)
    goal = random_upper_body(robot, rng)
    start = perturbed(robot, goal, rng)
    result = solve_ik(robot, start, hand_targets(robot, goal), upper_body_dofs(robot))
    assert result.status.converged, result
    assert np.all(result.position_errors < 1e-6)
    assert np.all(result.rotation_errors < 1e-6)
    # The reported errors agree with an independent FK evaluation.
    poses = robot.hand_poses(result.qpos)
    goal_poses = robot.hand_poses(goal)
    assert np.allclose(poses[:, :3, 3], goal_poses[:, :3, 3], atol=1e-6)
    # Untouched coordinates are untouched.
    chosen = [robot.joint_names.index(n) for n in upper_body_dofs(robot)]
    others = np.setdiff1d(np.arange(29), chosen)
    assert np.array_equal(result.qpos[7 + others], start[7 + others])
    assert np.array_equal(result.qpos[:7], start[:7])


def test_bounds_are_respected_and_reported(robot):
    rng = np.random.default_rng(3)
    goal = random_upper_body(robot, rng, scale=0.9)
    start = robot.default_qpos()
    dofs = upper_body_dofs(robot)
    bounds = np.tile([-0.2, 0.2], (len(dofs), 1))
    result = solve_ik(robot, start, hand_targets(robot, goal), dofs, bounds)
    assert result.status.converged
    assert np.all(result.state >= bounds[:, 0]) and np.all(result.state <= bounds[:, 1])
    assert result.active_bounds, "a 0.2 rad box around zero cannot reach a 0.9-scale random pose"
    for bound in result.active_bounds:
        value = result.state[dofs.index(bound.name)]
        assert value == (-0.2 if bound.side == "lower" else 0.2)
    # First-order optimality on the box (the cost-change test stops once F cannot drop by 1e-14 F).
    assert result.projected_gradient <= 1e-6


def test_position_only_targets_with_floating_root(robot):
    """Foot placement: move both feet by a planar offset with the whole body free; the
    regulariser keeps the under-determined problem well posed."""
    start = robot.default_qpos()
    feet = ["left_ankle_roll_link", "right_ankle_roll_link"]
    poses = robot.forward_kinematics(start, feet)
    shift = np.array([0.15, -0.05, 0.0])
    targets = [
        IKTarget(link, position=pose[:3, 3] + shift, rotation=pose[:3, :3], position_weight=100.0)
        for link, pose in zip(feet, poses)
    ]
    result = solve_ik(robot, start, targets, "all", regularization=1e-6)
    assert result.status.converged
    assert np.all(result.position_errors < 1e-5)
    feet_after = robot.forward_kinematics(result.qpos, feet)
    assert np.allclose(feet_after[:, :3, 3], poses[:, :3, 3] + shift, atol=1e-5)
    assert result.qpos[0] > 0.05  # the pelvis follows the feet


def test_root_rotation_dofs_follow_zyx_euler(robot):
    start = robot.default_qpos()
    goal = start.copy()
    goal[3:7] = Rotation.from_euler("ZYX", [0.7, 0.1, -0.05]).as_quat(scalar_first=True)
    pose = robot.forward_kinematics(goal, ["pelvis"])[0]
    target = IKTarget("pelvis", position=pose[:3, 3], rotation=pose[:3, :3])
    result = solve_ik(robot, start, [target], ["root_roll", "root_pitch", "root_yaw"])
    assert result.rotation_errors[0] < 1e-9
    assert np.allclose(result.state, [-0.05, 0.1, 0.7], atol=1e-9)


def _residual(robot, base, dofs_idx, targets, x):
    qpos = base.copy()
    qpos[7 + dofs_idx] = x
    poses = robot.forward_kinematics(qpos, [t.link for t in targets])
    out = []
    for target, pose in zip(targets, poses):
        world = pose @ target.link_from_frame
        out.append(np.sqrt(target.position_weight) * (world[:3, 3] - target.position))
        error = Rotation.from_matrix(target.rotation.T @ world[:3, :3]).as_rotvec()
        out.append(np.sqrt(target.rotation_weight) * error)
    return np.concatenate(out)


@pytest.mark.parametrize("seed", range(4))
def test_cost_not_above_scipy_trf(robot, seed):
    rng = np.random.default_rng(100 + seed)
    goal = random_upper_body(robot, rng, scale=0.8)
    start = perturbed(robot, goal, rng)
    dofs = upper_body_dofs(robot)
    idx = np.array([robot.joint_names.index(n) for n in dofs])
    targets = hand_targets(robot, goal, 20.0, 5.0)
    targets[1].position = targets[1].position + np.array([0.05, 0.0, 0.0])  # slightly out of reach
    limits = robot.joint_limits[idx]
    result = solve_ik(robot, start, targets, dofs, regularization=0.25)
    x_ref = start[7 + idx]
    reference = least_squares(
        lambda x: np.concatenate([_residual(robot, start, idx, targets, x), 0.5 * (x - x_ref)]),
        np.clip(start[7 + idx], limits[:, 0], limits[:, 1]),
        bounds=(limits[:, 0], limits[:, 1]),
        method="trf",
        ftol=1e-15,
        xtol=1e-15,
        gtol=1e-15,
        max_nfev=2000,
    )
    assert result.cost <= reference.cost * (1 + 1e-9) + 1e-15, (result.cost, reference.cost)
    assert np.all(result.state >= limits[:, 0]) and np.all(result.state <= limits[:, 1])


@pytest.mark.parametrize("field", ["gradient_tolerance", "step_tolerance", "cost_tolerance"])
@pytest.mark.parametrize("value", [-1e-9, np.nan, np.inf])
def test_a_bad_stopping_tolerance_is_an_invalid_input_naming_it(robot, field, value):
    start = robot.default_qpos()
    options = dataclasses.replace(genhoi.ik.SolverOptions(), **{field: value})
    with pytest.raises(genhoi.InvalidInputError, match=f"^{field}: must be finite and >= 0"):
        solve_ik(robot, start, [IKTarget("pelvis", position=np.zeros(3))], "all", options=options)


def test_invalid_inputs_raise(robot):
    start = robot.default_qpos()
    target = IKTarget("pelvis", position=np.zeros(3))
    with pytest.raises(genhoi.InvalidInputError):
        solve_ik(robot, start, [target], ["root_x", "root_x"])
    with pytest.raises(genhoi.UnknownNameError):
        solve_ik(robot, start, [IKTarget("no_such_link", position=np.zeros(3))], "all")
    with pytest.raises(genhoi.UnknownNameError):
        solve_ik(robot, start, [target], ["no_such_joint"])
    with pytest.raises(genhoi.NonFiniteError):
        solve_ik(robot, start, [IKTarget("pelvis", position=np.array([np.nan, 0, 0]))], "all")
    with pytest.raises(genhoi.InvalidInputError):
        solve_ik(robot, start, [IKTarget("pelvis", rotation=2 * np.eye(3))], "all")
    with pytest.raises(genhoi.InvalidInputError):
        solve_ik(robot, start, [target], ["root_x"], np.array([[1.0, -1.0]]))
    with pytest.raises(genhoi.ShapeError):
        solve_ik(robot, start[:10], [target], "all")
    bad = start.copy()
    bad[3] = 2.0
    with pytest.raises(genhoi.InvalidInputError):
        solve_ik(robot, bad, [target], "all")


def test_status_enum_values():
    assert SolveStatus("converged_gradient").converged
    assert not SolveStatus("stalled").converged
