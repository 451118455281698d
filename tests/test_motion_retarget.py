"""``genhoi retarget``: a motion file in the whole-body-tracking layout made from a sim-demonstrator lift of the
box, re-targeted to the box moved 0.25 m and turned 20°, lifts with ``whole_body``; the motion as recorded does not."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import genhoi
from genhoi.cli import main
from genhoi.config import RunConfig, SceneConfig
from genhoi.errors import InvalidInputError
from genhoi.motion_retarget import (
    Execution,
    KeyFrameRule,
    PlanarPose,
    RetargetConfig,
    choose_key_frame,
    contacts_at_key_frame,
    retarget_motion,
)
from genhoi.sources.formats import ObjectTrajectory, read_motion_record

SHIFT_M, TURN_DEG = 0.25, 20.0


@pytest.fixture(scope="module")
def lift(tmp_path_factory):
    """The demonstrator's true lift of the box at 1 m, written as a whole-body-tracking file ((T, 36) layout,
    with the object's trajectory), and what the demonstrator knows about it."""
    from genhoi.pipeline import build_scene
    from genhoi.scene import build_model
    from genhoi.sim.demonstration import demonstrate

    robot = genhoi.Robot.g1()
    scene = build_scene(RunConfig(scene=SceneConfig(distance=1.0)))
    demo = demonstrate(scene, 5.0, 30.0, 0, robot, model=build_model(scene))
    poses = demo.object_poses
    obj = ObjectTrajectory(poses[:, :3, 3], Rotation.from_matrix(poses[:, :3, :3]).as_quat(scalar_first=True), 30.0)
    path = demo.trajectory.to_whole_body_npz(tmp_path_factory.mktemp("lift") / "lift.npz", layout="root_and_joints",
                                             object_trajectory=obj)  # fmt: skip
    x, y, z = scene.object_pose[:3, 3]
    return {"path": path, "scene": scene, "demo": demo, "robot": robot,
            "to_pose": PlanarPose(float(x), float(y) + SHIFT_M, float(z), TURN_DEG)}  # fmt: skip


def test_key_frame_and_contacts_match_the_demonstrator(lift):
    robot, scene, demo = lift["robot"], lift["scene"], lift["demo"]
    mesh = genhoi.Mesh.from_trimesh(scene.object.mesh)
    record = read_motion_record(lift["path"])
    by_object = choose_key_frame(robot, record.trajectory, mesh, scene.object_pose, record.object_trajectory)
    by_hands = choose_key_frame(robot, record.trajectory, mesh, scene.object_pose)
    assert by_object.rule is KeyFrameRule.OBJECT_MOTION and by_hands.rule is KeyFrameRule.CLOSEST_APPROACH
    for choice in (by_object, by_hands):  # the demonstrator's own first-contact frame, within 0.2 s
        assert abs(choice.frame - demo.contact_frame) <= 6, (choice, demo.contact_frame)
    contacts = contacts_at_key_frame(robot, record.trajectory.qpos[by_object.frame], mesh, scene.object_pose)
    # oracle: trimesh's closest points on the box placed at its pose
    placed = scene.object.mesh.copy()
    placed.apply_transform(scene.object_pose)
    palms = robot.hand_poses(record.trajectory.qpos[by_object.frame])
    expected, _, _ = trimesh.proximity.closest_point(placed, palms[:, :3, 3])
    np.testing.assert_allclose(contacts[:, :3, 3], expected, atol=1e-6)
    np.testing.assert_allclose(contacts[:, :3, :3], palms[:, :3, :3])
    # the demonstrator's true contact points (palm surfaces on the box faces), within 3 cm
    assert np.linalg.norm(contacts[:, :3, 3] - demo.contact_points, axis=1).max() < 0.03


def test_retargeted_motion_lifts_the_moved_box_and_the_recorded_one_does_not(lift, tmp_path):
    out = tmp_path / "retarget"
    x, y, z, yaw = (lift["to_pose"].x, lift["to_pose"].y, lift["to_pose"].z, lift["to_pose"].yaw_deg)
    code = main(["retarget", "--motion", str(lift["path"]), "--object", "box", "--to-pose", str(x), str(y), str(z),
                 str(yaw), "--track", "--no-rollout-video", "--out", str(out)])  # fmt: skip
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["key_frame"]["rule"] == "object_motion" and report["controller"] == "whole_body"
    assert report["task"] == "lift"  # the box on its stand, lifted in place
    from genhoi.presets import task_terminal_params  # the lift's terminal problem, resolved with the box's mass

    expected = task_terminal_params("lift")
    assert report["config"]["optimization"]["balance"] == expected.balance.value
    if expected.balance.value != "off":
        assert report["config"]["optimization"]["object_mass"] == pytest.approx(genhoi.objects.get_object("box").mass)
    assert report["lifted"] and report["lift_duration_s"] >= 1.0 and report["object_drops"] == 0
    assert not report["fell"]
    # written in the input's format (same layout, object moved with the box) and as genhoi npz
    written = read_motion_record(out / "motion_retargeted_whole_body.npz")
    assert written.layout is not None and written.layout.value == "root_and_joints"
    genhoi_copy = genhoi.Trajectory.load(out / "motion_retargeted.npz")
    np.testing.assert_allclose(written.trajectory.qpos[:, 7:], genhoi_copy.qpos[:, 7:], atol=1e-9)
    np.testing.assert_allclose(written.object_trajectory.positions[0], [x, y, z], atol=1e-9)
    assert (out / "trajectory.png").stat().st_size > 0 and (out / "rollout.npz").exists()

    raw = RetargetConfig(str(lift["path"]), lift["to_pose"], method="raw", execution=Execution.TRACK,
                         render_rollout=False)  # fmt: skip
    baseline = retarget_motion(raw, None).report
    assert not baseline["lifted"] and baseline["lift_duration_s"] < 1.0


def test_bad_retarget_inputs_give_typed_errors(lift, tmp_path, capsys):
    motion = genhoi.Trajectory.load(lift["path"])
    bare = motion.save(tmp_path / "bare.npz")  # genhoi npz: no object trajectory
    with pytest.raises(InvalidInputError, match="object_pose"):
        retarget_motion(RetargetConfig(str(bare), lift["to_pose"]), None)
    with pytest.raises(InvalidInputError, match="key_frame"):
        retarget_motion(RetargetConfig(str(lift["path"]), lift["to_pose"], key_frame=10_000), None)
    with pytest.raises(InvalidInputError, match="method"):
        RetargetConfig(str(lift["path"]), lift["to_pose"], method="no-smoothing")
    with pytest.raises(InvalidInputError, match="task"):
        RetargetConfig(str(lift["path"]), lift["to_pose"], task="dance")
    with pytest.raises(InvalidInputError, match="terminal_reference"):
        RetargetConfig(str(lift["path"]), lift["to_pose"], terminal_reference="nearest")
    with pytest.raises(InvalidInputError, match="pose"):
        PlanarPose(0.0, float("nan"), 0.0, 0.0)
    assert main(["retarget", "--motion", str(bare), "--object", "box", "--to-pose", "1", "0", "0.3", "0",
                 "--out", str(tmp_path / "x")]) == 2  # fmt: skip
    assert "object-pose" in capsys.readouterr().err.replace("_", "-")
    with pytest.raises(SystemExit):
        main(["retarget", "--motion", str(bare), "--object", "box", "--to-pose", "1", "0", "0.3", "0", "--key-frame",
              "-3", "--out", str(tmp_path / "x")])  # fmt: skip
