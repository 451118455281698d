"""The put-down correction of a carry (genhoi.put_down, issue 14): against closed forms on a synthetic carry whose
body moves rigidly with its root, the quintic blend's smoothness by finite differences, and a short check on the
demonstrator's carry (its put-down is the demonstrator's target; the recovered motion's lands there once
corrected)."""

from __future__ import annotations

import numpy as np
import pytest

from genhoi import Robot
from genhoi.config import Method, RunConfig, SceneConfig, TaskName
from genhoi.errors import InvalidInputError, ShapeError
from genhoi.blend import quintic_smoothstep
from genhoi.put_down import (
    PutDownConfig,
    PutDownHeading,
    blend_planar_map,
    correct_put_down,
    predicted_put_down,
    put_down_map,
    walk_weights,
)
from genhoi.rotations import quat_from_yaw, yaw_of_quat
from genhoi.tracking.whole_body.carry_schedule import CarrySchedule
from genhoi.trajectory import Trajectory

FPS = 30.0
KEY = 30


@pytest.fixture(scope="module")
def robot():
    return Robot.g1()


def _planar_matrix(x: float, y: float, yaw: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    pose[:2, 3] = (x, y)
    return pose


def _synthetic_carry(robot: Robot) -> Trajectory:
    """A carry whose body is rigid (the default posture, no roll or pitch): still until frame 60, a walk along a
    curve turning 90° over frames 60–180, still until 270, 0.3 m straight back over 270–300, still to 330."""
    frames = 330
    qpos = np.tile(robot.default_qpos(), (frames, 1))
    t = np.arange(frames, dtype=float)
    u = np.clip((t - 60.0) / 120.0, 0.0, 1.0)
    smooth = u * u * (3 - 2 * u)
    x, y, yaw = 1.2 * smooth, 0.8 * smooth**2, 0.5 * np.pi * smooth
    back = np.clip((t - 270.0) / 30.0, 0.0, 1.0) * 0.3
    qpos[:, 0] = x - back * np.cos(yaw)
    qpos[:, 1] = y - back * np.sin(yaw)
    qpos[:, 3:7] = quat_from_yaw(yaw)
    return Trajectory(qpos, FPS, robot.joint_names)


def _object_at_key(robot: Robot, qpos: np.ndarray) -> np.ndarray:
    palms = robot.hand_poses(qpos[KEY])[:, :3, 3]
    pose = _planar_matrix(*palms.mean(axis=0)[:2], 0.3)
    pose[2, 3] = 0.8
    return pose


def test_the_predicted_put_down_of_a_rigid_body_moves_with_its_root(robot):
    motion = _synthetic_carry(robot)
    qpos = motion.qpos
    held = _object_at_key(robot, qpos)
    touch = 250
    # closed form: the body is rigid with the root (yaw only), so the object moves by the root's planar motion
    root = lambda i: _planar_matrix(qpos[i, 0], qpos[i, 1], float(yaw_of_quat(qpos[i, 3:7])))  # noqa: E731
    expected = root(touch) @ np.linalg.inv(root(KEY)) @ held
    np.testing.assert_allclose(predicted_put_down(robot, qpos, KEY, touch, held), expected, atol=1e-9)


@pytest.mark.parametrize("heading", [PutDownHeading.TARGET, PutDownHeading.KEEP])
def test_a_put_down_offset_by_a_known_planar_motion_lands_on_the_target(robot, heading):
    motion = _synthetic_carry(robot)
    held = _object_at_key(robot, motion.qpos)
    touch = int(round(CarrySchedule.from_reference(motion.qpos, FPS, KEY).put_down_s * FPS))
    predicted = predicted_put_down(robot, motion.qpos, KEY, touch, held)
    offset = _planar_matrix(0.31, -0.22, np.radians(-14.0))  # the motion-recovery error, in the target's frame
    target = predicted @ np.linalg.inv(offset)
    corrected, record = correct_put_down(robot, motion, KEY, held, target, PutDownConfig(heading=heading))
    landed = predicted_put_down(robot, corrected.qpos, KEY, record.touch_down_frame, held)
    np.testing.assert_allclose(landed[:2, 3], target[:2, 3], atol=1e-9)
    turn = np.arctan2(landed[1, 0], landed[0, 0]) - np.arctan2(target[1, 0], target[0, 0])
    expected_turn = 0.0 if heading is PutDownHeading.TARGET else np.radians(-14.0)
    assert np.isclose(np.angle(np.exp(1j * turn)), expected_turn, atol=1e-9)
    assert record.touch_down_frame == touch
    assert record.distance_m == pytest.approx(np.linalg.norm(target[:2, 3] - predicted[:2, 3]), abs=1e-12)
    start, end = record.walk_frames
    assert KEY < start < 120 < end < touch  # the blend spans the walk, not the pick-up or the put-down
    np.testing.assert_array_equal(corrected.qpos[: start + 1], motion.qpos[: start + 1])  # the pick-up untouched
    np.testing.assert_array_equal(corrected.qpos[:, 7:], motion.qpos[:, 7:])  # the joints untouched
    # from the walk's end on the whole body moves rigidly with one planar map: the palms too
    before = robot.hand_poses(motion.qpos[end:])
    after = robot.hand_poses(corrected.qpos[end:])
    rigid = after @ np.linalg.inv(before)
    np.testing.assert_allclose(rigid, np.broadcast_to(rigid[0], rigid.shape), atol=1e-9)


def test_put_down_map_against_hand_computed_values():
    predicted, target = _planar_matrix(1.0, 2.0, 0.1), _planar_matrix(1.5, 1.0, 0.4)
    pivot, shift, turn = put_down_map(predicted, target)
    np.testing.assert_allclose(pivot, [1.0, 2.0])
    np.testing.assert_allclose(shift, [0.5, -1.0])
    assert turn == pytest.approx(0.3)
    # wrapped: 179° to −179° is a 2° turn
    _, _, wrapped = put_down_map(_planar_matrix(0, 0, np.radians(179)), _planar_matrix(0, 0, np.radians(-179)))
    assert wrapped == pytest.approx(np.radians(2.0))
    assert put_down_map(predicted, target, PutDownHeading.KEEP)[2] == 0.0


def test_the_blended_map_is_the_identity_before_and_the_full_map_after():
    rng = np.random.default_rng(3)
    qpos = np.zeros((5, 36))
    qpos[:, :3] = rng.normal(size=(5, 3))
    qpos[:, 3:7] = quat_from_yaw(rng.uniform(-3, 3, 5))
    pivot, shift, turn = np.array([0.4, -0.2]), np.array([0.3, 0.1]), 0.7
    out = blend_planar_map(qpos, pivot, shift, turn, np.array([0.0, 0.0, 0.5, 1.0, 1.0]))
    np.testing.assert_array_equal(out[:2], qpos[:2])
    c, s = np.cos(turn), np.sin(turn)
    full = (qpos[3:, :2] - pivot) @ np.array([[c, -s], [s, c]]).T + pivot + shift
    np.testing.assert_allclose(out[3:, :2], full, atol=1e-12)
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw_of_quat(out[3:, 3:7]) - yaw_of_quat(qpos[3:, 3:7])))), turn)
    np.testing.assert_allclose(out[:, 2], qpos[:, 2])


def test_the_blend_is_c2_at_both_ends_by_finite_differences():
    h = 1e-4
    for end in (0.0, 1.0):
        for side in (-1.0, 1.0):  # one-sided differences just inside and outside the blend
            u = end + side * np.array([h, 2 * h, 3 * h])
            a = quintic_smoothstep(u)
            first = (a[1] - a[0]) / h
            second = (a[2] - 2 * a[1] + a[0]) / h**2
            assert abs(a[0] - end) < 1e-9 and abs(first) < 1e-6 and abs(second) < 200 * h  # α″ = O(u)
    # inside, against the closed-form derivative 30 u² (1 − u)²
    u = np.linspace(0.1, 0.9, 9)
    fd = (quintic_smoothstep(u + h) - quintic_smoothstep(u - h)) / (2 * h)
    np.testing.assert_allclose(fd, 30 * u**2 * (1 - u) ** 2, atol=1e-6)
    weights = walk_weights(10, 2, 7)
    np.testing.assert_allclose(weights[:3], 0.0)
    np.testing.assert_allclose(weights[7:], 1.0)


def test_bad_inputs_are_refused(robot):
    motion = _synthetic_carry(robot)
    held = _object_at_key(robot, motion.qpos)
    with pytest.raises(ShapeError, match="target_pose"):
        correct_put_down(robot, motion, KEY, held, np.eye(3))
    with pytest.raises(InvalidInputError, match="touch_down_frame"):
        predicted_put_down(robot, motion.qpos, KEY, 10_000, held)
    with pytest.raises(InvalidInputError, match="max_shift_m"):
        PutDownConfig(max_shift_m=0.0)
    with pytest.raises(InvalidInputError, match="carry_to"):  # the motion does not carry anywhere near it
        correct_put_down(robot, motion, KEY, held, _planar_matrix(20.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        PutDownConfig(heading="sideways")


def test_on_the_demonstrators_carry_the_recovered_motion_lands_on_the_target_once_corrected(robot):
    from genhoi.pipeline import build_scene, carry_put_down
    from genhoi.scene import build_model
    from genhoi.sim.carry import demonstrate_carry
    from genhoi.sim.motion import SimMotionSource

    config = RunConfig(scene=SceneConfig(task=TaskName.CARRY, distance=1.8), seed=3)
    scene = build_scene(config)
    carry = demonstrate_carry(scene, seed=3, robot=robot, model=build_model(scene))
    demo = carry.demonstration
    key, held = demo.contact_frame, demo.object_poses[demo.contact_frame]
    # the demonstrator's own motion puts the object down at its target (an independent expectation)
    _, truth = correct_put_down(robot, demo.trajectory, key, held, carry.target_pose)
    assert truth.distance_m < 0.01 and abs(truth.turn_deg) < 1.0
    recovered = SimMotionSource(trajectory=demo.trajectory, seed=3).recover(None)

    corrected, record = carry_put_down(robot, recovered, key, held, carry.target_pose, Method.FULL)
    assert record is not None and record.distance_m > 0.05  # the recovery error moved the put-down
    landed = predicted_put_down(robot, corrected.qpos, key, record.touch_down_frame, held)
    np.testing.assert_allclose(landed[:2, 3], carry.target_pose[:2, 3], atol=1e-6)
    unchanged, none = carry_put_down(robot, recovered, key, held, carry.target_pose, Method.RAW)
    assert none is None and unchanged is recovered


def test_genhoi_run_carry_tracks_the_motion_corrected_onto_the_users_target(robot, monkeypatch):
    """``genhoi run --task carry --carry-to X Y YAW``: the motion handed to the controller puts the object down at
    the user's target (the tracking itself is stopped: test_carry covers the controller)."""
    from genhoi import pipeline
    from genhoi.put_down import predicted_put_down as predicted

    class _Tracked(Exception):
        pass

    seen = {}

    def _track(scene, trajectory, config, model=None, task=None):
        seen["trajectory"], seen["key"], seen["scene"] = trajectory, task.key_frame, scene
        raise _Tracked

    monkeypatch.setattr(pipeline, "track", _track)
    config = RunConfig(scene=SceneConfig(task=TaskName.CARRY, distance=1.8, carry_to=(1.6, 1.7, 80.0)), seed=2,
                       render_rollout=False)  # fmt: skip
    with pytest.raises(_Tracked):
        pipeline.run(config, None)
    scene, trajectory, key = seen["scene"], seen["trajectory"], seen["key"]
    schedule = CarrySchedule.from_reference(trajectory.qpos, trajectory.fps, key)
    landed = predicted(robot, trajectory.qpos, key, int(round(schedule.put_down_s * trajectory.fps)),
                       scene.object_pose)  # fmt: skip
    np.testing.assert_allclose(landed[:2, 3], [1.6, 1.7], atol=1e-6)
    assert np.degrees(np.arctan2(landed[1, 0], landed[0, 0])) == pytest.approx(80.0, abs=1e-6)
