"""Where the handover's re-solve pins the pelvis (whole_body.resolve_pin; issue 14, the floor pick-up's squat)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from genhoi.errors import ShapeError
from genhoi.rotations import quat_from_yaw, yaw_of_quat
from genhoi.tracking.reference import quat_multiply
from genhoi.tracking.whole_body.resolve_pin import ResolvePin, carried_root, feet_frame

FEET = ("left_ankle_roll_link", "right_ankle_roll_link")


def _feet(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, float]:
    data = mujoco.MjData(model)
    data.qpos[:36] = qpos
    mujoco.mj_kinematics(model, data)
    bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in FEET]
    return feet_frame(data.xpos[bodies], data.xmat[bodies].reshape(2, 3, 3))


def _squat(robot) -> np.ndarray:
    """A squat with the pelvis behind the feet, turned 0.3 rad, one foot ahead (hip pitch differs per leg)."""
    qpos = robot.default_qpos()
    qpos[:3] = [0.4, -0.2, 0.5]
    qpos[3:7] = quat_multiply(quat_from_yaw(0.3), np.array([np.cos(0.2), 0.0, np.sin(0.2), 0.0]))
    names = list(robot.joint_names)
    for side, hip in (("left", -1.3), ("right", -1.0)):
        qpos[7 + names.index(f"{side}_hip_pitch_joint")] = hip
        qpos[7 + names.index(f"{side}_knee_joint")] = 1.6
        qpos[7 + names.index(f"{side}_ankle_pitch_joint")] = -0.5
    return qpos


def test_the_pinned_pelvis_keeps_its_place_relative_to_the_feet_moved_by_mujoco(g1, g1_mujoco):
    """The reference squat, and the same squat moved rigidly in the plane (turned 0.5 rad about z through a point,
    then shifted): MuJoCo's forward kinematics of both give the feet frames; carrying the reference pelvis between
    them lands on the moved squat's own pelvis (x, y, yaw) — the motion applied to the root directly."""
    reference = _squat(g1)
    turn, pivot, shift = 0.5, np.array([1.0, 0.5]), np.array([0.3, -0.7])
    c, s = np.cos(turn), np.sin(turn)
    moved = reference.copy()
    moved[:2] = pivot + np.array([[c, -s], [s, c]]) @ (reference[:2] - pivot) + shift
    moved[3:7] = quat_multiply(quat_from_yaw(turn), reference[3:7])
    xy, yaw = carried_root(reference[:2], float(yaw_of_quat(reference[3:7])), _feet(g1_mujoco, reference),
                           _feet(g1_mujoco, moved))  # fmt: skip
    np.testing.assert_allclose(xy, moved[:2], atol=1e-9)
    assert yaw == pytest.approx(float(yaw_of_quat(moved[3:7])), abs=1e-9)


def test_feet_frame_checks_shapes_and_the_pin_enum():
    with pytest.raises(ShapeError, match="positions"):
        feet_frame(np.zeros((3, 3)), np.tile(np.eye(3), (2, 1, 1)))
    with pytest.raises(ShapeError, match="rotations"):
        feet_frame(np.zeros((2, 3)), np.eye(3))
    assert ResolvePin("feet") is ResolvePin.FEET
    midpoint, heading = feet_frame(np.array([[1.0, 0.1, 0.0], [1.0, -0.1, 0.0]]), np.tile(np.eye(3), (2, 1, 1)))
    np.testing.assert_allclose(midpoint, [1.0, 0.0])
    assert heading == 0.0


def test_the_floor_squat_is_re_solved_over_the_feet_in_a_rollout(g1):
    """The demonstrator's floor pick-up at 1 m tracked by ``whole_body`` (torques only): with the feet pin the
    re-solve moves the key frame's pelvis by no more than the walk's arrival error plus 3 cm (the standing pelvis
    pin moved it ~0.14 m toward the box), and the reference posture tracked at the key frame has its centre of mass
    — MuJoCo's, of the robot in that posture — within 4.5 cm (the demonstrator's balance margin) of the frozen
    feet's corner centre."""
    from genhoi.config import Method, RunConfig, SceneConfig, TaskName
    from genhoi.pipeline import build_scene, task_for_targets
    from genhoi.scene import build_model
    from genhoi.sim.demonstration import Pickup, demonstrate
    from genhoi.tracking.whole_body.controller import WholeBodyController

    config = RunConfig(scene=SceneConfig(distance=1.0, task=TaskName.FLOOR_PICKUP), seed=1)
    scene = build_scene(config)
    model = build_model(scene)
    demo = demonstrate(scene, 5.0, 30.0, 1, g1, model=model, pickup=Pickup.FROM_FLOOR)
    targets = np.array(g1.hand_poses(demo.trajectory.qpos[demo.contact_frame]))
    targets[:, :3, 3] = demo.contact_points
    task = task_for_targets(scene, demo.contact_frame, targets, Method.FULL, g1)
    controller = WholeBodyController()
    assert controller.resolve_pin is ResolvePin.FEET
    rollout = controller.run(model, demo.trajectory, 0.0, seed=1, spec=scene.robot, task=task, duration_s=9.0)
    assert rollout.resolve_ran and not rollout.fell
    assert np.linalg.norm(rollout.root_correction[:2]) <= rollout.arrival_root_error_m + 0.03
    key = controller._stance_qpos[np.searchsorted(controller._stance_s, controller.key_frame_s)]
    data = mujoco.MjData(model)
    data.qpos[:36] = key
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, scene.robot.root_link)
    offset = data.subtree_com[root, :2] - controller.stance_controller.support_center[:2]
    assert np.linalg.norm(offset) < 0.045, offset


def test_an_unknown_pin_is_a_typed_error_naming_the_argument():
    from genhoi.errors import GenhoiError
    from genhoi.tracking.whole_body.controller import WholeBodyController

    with pytest.raises(GenhoiError, match="resolve_pin") as raised:
        WholeBodyController(resolve_pin="pelvis")
    assert isinstance(raised.value, ValueError)
    assert WholeBodyController(resolve_pin="measured-pelvis").config()["resolve_pin"] == "measured-pelvis"
