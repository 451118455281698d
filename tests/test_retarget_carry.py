"""``genhoi retarget`` on a carry file (issue 14 item 4): the sim demonstrator's ``carry`` (box picked up from the
floor, carried 1.5 m to the left and turned 90°, put down) written in the whole-body-tracking layout with the box's
trajectory, the box moved 0.25 m and turned 20°: the re-targeted motion, tracked whole with ``whole_body_carry``,
lifts it ≥ 1 s; the motion as recorded does not; the object trajectory written with it follows the hands."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import genhoi
from genhoi.cli import main
from genhoi.config import RunConfig, SceneConfig, TaskName
from genhoi.carried_object import hands_frames, put_down_pose
from genhoi.motion_retarget import (
    Execution,
    RetargetConfig,
    choose_key_frame,
    motion_task,
    retarget_motion,
)
from genhoi.planar_pose import PlanarPose
from genhoi.sources.formats import ObjectTrajectory, read_motion_record

SHIFT_M, TURN_DEG = 0.25, 20.0


@pytest.fixture(scope="module")
def carry(tmp_path_factory):
    """The demonstrator's true carry of the floor box (seed 0) as a whole-body-tracking file ((T, 36) layout, with
    the box's trajectory), the demonstration, and the box moved 0.25 m to the left and turned 20°."""
    from genhoi.pipeline import build_scene
    from genhoi.scene import build_model
    from genhoi.sim.carry import demonstrate_carry

    robot = genhoi.Robot.g1()
    scene = build_scene(RunConfig(scene=SceneConfig(task=TaskName.CARRY)))
    demo = demonstrate_carry(scene, seed=0, robot=robot, model=build_model(scene))
    poses = demo.demonstration.object_poses
    obj = ObjectTrajectory(poses[:, :3, 3], Rotation.from_matrix(poses[:, :3, :3]).as_quat(scalar_first=True), 30.0)
    path = demo.demonstration.trajectory.to_whole_body_npz(tmp_path_factory.mktemp("carry") / "carry.npz",
                                                           layout="root_and_joints", object_trajectory=obj)  # fmt: skip
    x, y, z = scene.object_pose[:3, 3]
    return {"path": path, "scene": scene, "demo": demo, "robot": robot,
            "to_pose": PlanarPose(float(x), float(y) + SHIFT_M, float(z), TURN_DEG)}  # fmt: skip


def test_the_task_and_the_put_down_are_read_off_the_motion(carry):
    robot, scene, demo = carry["robot"], carry["scene"], carry["demo"]
    record = read_motion_record(carry["path"])
    motion = record.trajectory
    mesh = genhoi.Mesh.from_trimesh(scene.object.mesh)
    key = choose_key_frame(robot, motion, mesh, scene.object_pose, record.object_trajectory).frame
    assert abs(key - demo.demonstration.contact_frame) <= 6
    assert motion_task(motion, key, record.object_trajectory, True) is TaskName.CARRY
    assert motion_task(motion, key, None, True) is TaskName.CARRY  # the root walks away after the grasp
    start = record.object_trajectory
    still = ObjectTrajectory(np.repeat(start.positions[:1], len(motion), axis=0),
                             np.repeat(start.quaternions_wxyz[:1], len(motion), axis=0), 30.0)  # fmt: skip
    lift_only = genhoi.Trajectory(motion.qpos[: demo.carry_start_frame], motion.fps, motion.joint_names)
    assert motion_task(lift_only, key, None, True) is TaskName.FLOOR_PICKUP
    assert motion_task(lift_only, key, still, False) is TaskName.LIFT
    # without the object's trajectory the put-down is where the palms take the box from the key frame to the
    # release: the demonstrator put it at its target pose
    target = put_down_pose(robot, motion, key, demo.release_frame, scene.object_pose)
    assert np.linalg.norm(target[:2, 3] - demo.target_pose[:2, 3]) < 0.05
    turn = np.arctan2(target[1, 0], target[0, 0]) - np.arctan2(demo.target_pose[1, 0], demo.target_pose[0, 0])
    assert abs(np.rad2deg(np.arctan2(np.sin(turn), np.cos(turn)))) < 3.0
    np.testing.assert_allclose(target[:3, 2], [0.0, 0.0, 1.0], atol=1e-12)


def test_the_cli_task_option_overrides_the_detected_task(carry, tmp_path):
    to_pose = carry["to_pose"]
    base = ["retarget", "--motion", str(carry["path"]), "--object", "box", "--to-pose", str(to_pose.x), str(to_pose.y),
            str(to_pose.z), str(to_pose.yaw_deg)]  # fmt: skip
    for option, expected in (([], "carry"), (["--task", "floor-pickup"], "floor-pickup")):
        out = tmp_path / expected
        assert main([*base, *option, "--out", str(out)]) == 0
        assert json.loads((out / "report.json").read_text())["task"] == expected
    with pytest.raises(SystemExit):
        main([*base, "--task", "dance", "--out", str(tmp_path / "x")])


def test_the_retargeted_carry_lifts_the_moved_box_and_the_recorded_one_does_not(carry, tmp_path):
    robot, to_pose = carry["robot"], carry["to_pose"]
    out = tmp_path / "retarget"
    code = main(["retarget", "--motion", str(carry["path"]), "--object", "box", "--to-pose", str(to_pose.x),
                 str(to_pose.y), str(to_pose.z), str(to_pose.yaw_deg), "--track", "--no-rollout-video",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["task"] == "carry" and report["controller"] == "whole_body_carry"
    # the report records the task and the terminal problem it resolved to (the task's: genhoi.presets)
    from genhoi.presets import task_terminal_params

    assert report["config"]["task"] == "carry"
    assert report["config"]["optimization"]["balance"] == task_terminal_params("carry").balance.value
    assert report["lifted"] and report["lift_duration_s"] >= 1.0 and not report["fell"]
    # the object trajectory written with the motion: at the new pose until the grasp, then held by the palms as in
    # the recording (the box centroid in the palms' frame), put down where the report
    # measures the carry against, upright
    written = read_motion_record(out / "motion_retargeted_whole_body.npz")
    recorded = read_motion_record(carry["path"])
    np.testing.assert_allclose(written.object_trajectory.pose(0), to_pose.matrix(), atol=1e-9)
    genhoi_copy = read_motion_record(out / "motion_retargeted.npz")  # genhoi npz: the same, as object_poses
    np.testing.assert_allclose(genhoi_copy.object_trajectory.poses(), written.object_trajectory.poses(), atol=1e-9)
    np.testing.assert_allclose(genhoi_copy.trajectory.qpos, written.trajectory.qpos, atol=1e-9)
    # (the frames of the walk, up to 0.5 s before the touch-down: the last centimetre of the lowering counts as
    # at rest, the object then moved planar)
    held = np.arange(carry["demo"].carry_start_frame, carry["demo"].put_contact_frame - 15)
    in_hands = lambda motion, objects: (np.linalg.inv(hands_frames(robot, motion.qpos[held]))  # noqa: E731
                                        @ objects.poses()[held])[:, :3, 3]  # fmt: skip
    np.testing.assert_allclose(in_hands(written.trajectory, written.object_trajectory),
                               in_hands(recorded.trajectory, recorded.object_trajectory), atol=1e-9)  # fmt: skip
    final = written.object_trajectory.pose(len(written.object_trajectory) - 1)
    target = report["carry"]["target_pose"]
    np.testing.assert_allclose(final[:3, 3], [target["x"], target["y"], target["z"]], atol=1e-9)
    np.testing.assert_allclose(final[:3, 2], [0.0, 0.0, 1.0], atol=1e-9)
    recorded_final = recorded.object_trajectory.pose(len(recorded.object_trajectory) - 1)
    # turned with the pelvis (the terminal solve turns it 15–20° toward the box's 20°)
    assert target["yaw_deg"] == pytest.approx(PlanarPose.from_matrix(recorded_final).yaw_deg + TURN_DEG, abs=6.0)

    raw = RetargetConfig(str(carry["path"]), to_pose, method="raw", execution=Execution.TRACK, render_rollout=False)
    baseline = retarget_motion(raw, None).report
    assert baseline["task"] == "carry"
    assert not baseline["lifted"] and baseline["lift_duration_s"] < 1.0


def test_put_down_to_moves_the_carry_walk_so_that_the_box_is_put_down_there(carry, tmp_path):
    to_pose, demo = carry["to_pose"], carry["demo"]
    # the user's put-down: 0.3 m ahead and 0.2 m to the right of where the recording put it, heading 100°
    x, y, yaw = float(demo.target_pose[0, 3]) + 0.3, float(demo.target_pose[1, 3]) - 0.2, 100.0
    config = RetargetConfig(str(carry["path"]), to_pose, put_down_to=(x, y, yaw), render_rollout=False)
    report = retarget_motion(config, tmp_path).report
    correction = report["put_down_correction"]
    assert correction["target_xy_yaw"] == pytest.approx([x, y, yaw])
    assert correction["distance_m"] > 0.1  # the re-targeted motion put it elsewhere
    # the object trajectory written with the motion (carried by the palms, resting where they leave it) ends there
    written = read_motion_record(tmp_path / "motion_retargeted.npz").object_trajectory
    final = written.pose(len(written) - 1)
    np.testing.assert_allclose(final[:2, 3], [x, y], atol=0.03)
    # (the heading within the few degrees by which the terminal solve's palms miss the moved box's 20° turn: the
    # written trajectory carries the recorded box by the palms, the correction the box at its new pose)
    assert PlanarPose.from_matrix(final).yaw_deg == pytest.approx(yaw, abs=5.0)
    assert retarget_motion(RetargetConfig(str(carry["path"]), to_pose), None).report["put_down_correction"] is None
