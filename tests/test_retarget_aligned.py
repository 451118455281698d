"""Re-targeting with the terminal reference moved with the object (``recorded_object_pose``,
:func:`genhoi.optimize.object_aligned_reference`): the planar rigid motion against scipy's rotations, the
re-targeted terminal posture relative to the object the same wherever the object went (rigid-motion
equivariance of the terminal problem: its hand targets move with the object, its other terms and bounds
do not depend on the horizontal position or heading), and the paper's re-targeting where the object did
not move."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import genhoi
from genhoi.optimize import (
    PIPELINE_TERMINAL_PARAMS,
    TerminalConstraints,
    object_aligned_reference,
    retarget_batch,
    retarget_with_result,
)
from genhoi.trajectory import Trajectory


@pytest.fixture(scope="module")
def robot():
    return genhoi.Robot.g1()


def planar_pose(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
    pose[:3, 3] = [x, y, z]
    return pose


def root_matrix(qpos: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_quat(qpos[3:7], scalar_first=True).as_matrix()
    pose[:3, 3] = qpos[:3]
    return pose


def reaching_motion(robot) -> tuple[Trajectory, int, TerminalConstraints, np.ndarray]:
    """A walk to a box 0.45 m ahead of the key frame's pelvis with the hands on its sides (recorded pose)."""
    frames, key = 150, 110
    t = np.arange(frames) / 30.0
    qpos = np.repeat(robot.default_qpos()[None], frames, axis=0)
    qpos[:, 0] = np.minimum(0.3 * t, 0.3 * key / 30.0)
    qpos[:, 2] = 0.72
    qpos[:, 3:7] = Rotation.from_euler("ZYX", [[0.1, 0.05, 0.02]] * frames).as_quat(scalar_first=True)
    qpos[:, 7 + 14] = 0.3  # waist pitch
    recorded = planar_pose(qpos[key, 0] + 0.45, 0.02, 0.55, 0.1)
    hands = np.tile(np.eye(4), (2, 1, 1))
    hands[:, :3, 3] = [[0.0, 0.16, 0.0], [0.0, -0.16, 0.0]]
    constraints = TerminalConstraints.from_world(recorded @ hands, recorded, key)
    return Trajectory(qpos, fps=30.0), key, constraints, recorded


def test_the_aligned_reference_is_the_planar_rigid_motion_of_the_key_frame():
    rng = np.random.default_rng(5)
    for _ in range(5):
        qpos = genhoi.Robot.g1().default_qpos()
        qpos[:3] = rng.uniform(-2, 2, 3)
        qpos[3:7] = Rotation.from_euler("ZYX", rng.uniform(-0.3, 0.3, 3) + [rng.uniform(-3, 3), 0, 0]).as_quat(
            scalar_first=True
        )
        qpos[7:] = rng.uniform(-0.5, 0.5, 29)
        recorded = planar_pose(*rng.uniform(-2, 2, 3), rng.uniform(-3, 3))
        motion = planar_pose(*rng.uniform(-2, 2, 2), 0.0, rng.uniform(-3, 3))
        moved = motion @ recorded
        aligned = object_aligned_reference(qpos, recorded, moved)
        expected = motion @ root_matrix(qpos)
        np.testing.assert_allclose(root_matrix(aligned), expected, atol=1e-12)
        assert aligned[2] == qpos[2]
        np.testing.assert_array_equal(aligned[7:], qpos[7:])
        assert np.linalg.norm(aligned[3:7]) == pytest.approx(1.0, abs=1e-12)
    # An unmoved object leaves the frame as it is.
    np.testing.assert_allclose(object_aligned_reference(qpos, recorded, recorded), qpos, atol=1e-12)


def test_the_terminal_posture_relative_to_the_object_does_not_depend_on_where_it_went(robot):
    trajectory, key, constraints, recorded = reaching_motion(robot)
    params = PIPELINE_TERMINAL_PARAMS.replace(object_mass=4.0)
    relative = []
    for motion in (planar_pose(-1.0, 0.0, 0.0, 0.0), planar_pose(1.5, 0.03, 0.0, 0.0), planar_pose(0.7, -0.2, 0, 0.4)):
        moved = motion @ recorded
        result = retarget_with_result(trajectory, None, constraints, moved, robot=robot, params=params,
                                      recorded_object_pose=recorded)  # fmt: skip
        assert result.terminal.reached
        hands = robot.hand_poses(result.trajectory.qpos[key])
        targets = constraints.world_targets(moved)
        # the terminal problem's 6 cm inward bias: the palms within that (+1 cm) of the contacts
        assert np.all(np.linalg.norm(hands[:, :3, 3] - targets[:, :3, 3], axis=1) < 0.07)
        relative.append((np.linalg.inv(moved) @ root_matrix(result.terminal.qpos), result.terminal.qpos[7:]))
        np.testing.assert_allclose(result.trajectory.qpos[key], result.terminal.qpos, atol=1e-9)
        np.testing.assert_array_equal(result.trajectory.qpos[0], trajectory.qpos[0])  # the walk's start as recorded
    for pose, joints in relative[1:]:
        np.testing.assert_allclose(pose, relative[0][0], atol=2e-4)
        np.testing.assert_allclose(joints, relative[0][1], atol=2e-3)
    # Without the alignment the regularisation pulls the root toward the recorded key frame: not invariant.
    far = retarget_with_result(trajectory, None, constraints, planar_pose(1.5, 0.03, 0, 0) @ recorded, robot=robot,
                               params=params)  # fmt: skip
    offset = np.linalg.inv(planar_pose(1.5, 0.03, 0, 0) @ recorded) @ root_matrix(far.terminal.qpos)
    assert np.linalg.norm(offset[:2, 3] - relative[0][0][:2, 3]) > 5e-3


def test_the_batch_with_a_recorded_pose_aligns_each_pose(robot):
    """``retarget_batch(…, recorded_object_pose=…)``: per pose the terminal posture relative to the object is the
    same (the equivariance above), each result the single re-targeting's; without it, the paper's batch."""
    trajectory, key, constraints, recorded = reaching_motion(robot)
    params = PIPELINE_TERMINAL_PARAMS.replace(object_mass=4.0)
    motions = [planar_pose(-1.0, 0.0, 0.0, 0.0), planar_pose(1.5, 0.03, 0.0, 0.0), planar_pose(0.7, -0.2, 0, 0.4)]
    poses = np.array([motion @ recorded for motion in motions])
    batch = retarget_batch(trajectory, None, constraints, poses, robot=robot, params=params,
                           recorded_object_pose=recorded)  # fmt: skip
    assert len(batch) == len(poses)
    relative = [np.linalg.inv(pose) @ root_matrix(result.terminal.qpos) for pose, result in zip(poses, batch)]
    for offset in relative[1:]:
        np.testing.assert_allclose(offset, relative[0], atol=2e-4)
    for pose, result in zip(poses, batch):
        single = retarget_with_result(trajectory, None, constraints, pose, robot=robot, params=params,
                                      recorded_object_pose=recorded)  # fmt: skip
        np.testing.assert_allclose(result.trajectory.qpos, single.trajectory.qpos, atol=1e-12)
    paper = retarget_batch(trajectory, None, constraints, poses, robot=robot, params=params)
    np.testing.assert_allclose(paper[1].trajectory.qpos, retarget_with_result(
        trajectory, None, constraints, poses[1], robot=robot, params=params).trajectory.qpos, atol=1e-9)  # fmt: skip
    with pytest.raises(genhoi.ShapeError):
        retarget_batch(trajectory, None, constraints, poses, recorded_object_pose=np.eye(3))


def test_an_unmoved_object_gives_the_papers_retargeting(robot):
    trajectory, key, constraints, recorded = reaching_motion(robot)
    moved = planar_pose(0.0, 0.0, 0.0, 0.0) @ recorded
    aligned = retarget_with_result(trajectory, None, constraints, moved, robot=robot, recorded_object_pose=recorded)
    paper = retarget_with_result(trajectory, None, constraints, moved, robot=robot)
    np.testing.assert_allclose(aligned.trajectory.qpos, paper.trajectory.qpos, atol=1e-9)


def test_bad_recorded_poses_are_refused(robot):
    trajectory, key, constraints, recorded = reaching_motion(robot)
    with pytest.raises(genhoi.ShapeError):
        retarget_with_result(trajectory, None, constraints, recorded, recorded_object_pose=np.eye(3))
    with pytest.raises(genhoi.InvalidInputError):
        retarget_with_result(trajectory, 500, constraints, recorded, recorded_object_pose=recorded)
    with pytest.raises(genhoi.ShapeError):
        object_aligned_reference(np.zeros(30), recorded, recorded)
