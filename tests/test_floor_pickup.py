"""The start of the ``floor-pickup`` task (issue 14 item 1): the object rests on the ground and the demonstrator
squats to grasp it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import genhoi
from genhoi.cli import TASKS, _run_config, build_parser
from genhoi.config import Method, RunConfig, SceneConfig, TaskName
from genhoi.errors import InvalidInputError
from genhoi.objects import SupportKind
from genhoi.pipeline import build_scene, task_for_targets, track
from genhoi.scene import build_model
from genhoi.sim.demonstration import demonstrate


def _scene(task: TaskName):
    return build_scene(RunConfig(scene=SceneConfig(distance=1.0, task=task)))


def test_floor_pickup_puts_the_box_on_the_ground():
    scene = _scene(TaskName.FLOOR_PICKUP)
    assert scene.object.support.kind is SupportKind.GROUND
    vertices = scene.object.mesh.vertices @ scene.object_pose[:3, :3].T + scene.object_pose[:3, 3]
    assert abs(vertices[:, 2].min()) < 1e-9  # resting on z = 0
    model = build_model(scene)
    with pytest.raises(KeyError):
        model.body("support")  # no stand
    lift = _scene(TaskName.LIFT)
    assert lift.object.support.kind is SupportKind.STAND and scene.object_pose[2, 3] < lift.object_pose[2, 3]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # the box at rest on the floor: MuJoCo sees it touching, not sunk
    lowest = min(data.contact[i].dist for i in range(data.ncon)) if data.ncon else 0.0
    assert lowest > -1e-3


def test_the_demonstrator_squats_to_the_floor_box():
    robot = genhoi.Robot.g1()
    heights = {}
    for task in TaskName:
        scene = _scene(task)
        demo = demonstrate(scene, 5.0, 30.0, 0, robot, model=build_model(scene))
        heights[task] = demo.trajectory.qpos[demo.contact_frame, 2]
        if task is TaskName.FLOOR_PICKUP:
            placed = scene.object.mesh.copy()
            placed.apply_transform(scene.object_pose)
            palms = robot.hand_poses(demo.trajectory.qpos[demo.contact_frame])[:, :3, 3]
            _, distance, _ = trimesh.proximity.closest_point(placed, palms)
            assert distance.max() < 0.02  # both palms on the box at the contact frame
    # a deep bend: the pelvis ≥ 0.3 m below standing
    assert heights[TaskName.FLOOR_PICKUP] < robot.spec.standing_height - 0.3


def _support_box(model, data) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned (x, y) bounds of the end points of the feet's collision capsules (MuJoCo's world geom frames)."""
    feet = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_ankle_roll_link") for side in ("left", "right")}
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in feet and model.geom_contype[g]]
    axes = data.geom_xmat[geoms].reshape(-1, 3, 3)[:, :, 2] * model.geom_size[geoms, 1:2]
    points = np.concatenate([data.geom_xpos[geoms] + axes, data.geom_xpos[geoms] - axes])[:, :2]
    return points.min(axis=0), points.max(axis=0)


def test_the_floor_pickup_posture_is_balanced_and_lifts_to_the_waist():
    """The demonstrator's posture at the contact and at the end of the lift keeps the centre of mass (MuJoCo's, robot
    plus the carried 2 kg box at its pose once lifted) inside the feet's area, and the box ends ≥ 0.3 m up."""
    robot = genhoi.Robot.g1()
    scene = _scene(TaskName.FLOOR_PICKUP)
    model = build_model(scene)
    demo = demonstrate(scene, 5.0, 30.0, 0, robot, model=model)
    data = mujoco.MjData(model)
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.spec.root_link)
    for frame, carried in ((demo.contact_frame, 0.0), (len(demo.trajectory) - 1, scene.object.mass)):
        data.qpos[:36] = demo.trajectory.qpos[frame]
        mujoco.mj_forward(model, data)
        robot_mass = model.body_subtreemass[root]
        com = (robot_mass * data.subtree_com[root, :2] + carried * demo.object_poses[frame, :2, 3]) / (
            robot_mass + carried
        )
        low, high = _support_box(model, data)
        assert np.all(com > low + 0.01) and np.all(com < high - 0.01), (frame, com, low, high)
    end = demo.object_poses[-1]
    lowest = (scene.object.mesh.vertices @ end[:3, :3].T + end[:3, 3])[:, 2].min()
    assert lowest > 0.3


def test_a_turned_box_is_grasped_on_its_turned_side_faces():
    robot = genhoi.Robot.g1()
    scene = build_scene(RunConfig(scene=SceneConfig(distance=1.0, task=TaskName.FLOOR_PICKUP, object_yaw_deg=30.0)))
    expected = Rotation.from_euler("z", 30.0, degrees=True).as_matrix()
    np.testing.assert_allclose(scene.object_pose[:3, :3], expected, atol=1e-12)
    np.testing.assert_allclose(scene.object_pose[:3, 3], _scene(TaskName.FLOOR_PICKUP).object_pose[:3, 3], atol=1e-12)
    demo = demonstrate(scene, 5.0, 30.0, 0, robot, model=build_model(scene))
    palms = robot.hand_poses(demo.trajectory.qpos[demo.contact_frame])[:, :3, 3]
    local = (palms - scene.object_pose[:3, 3]) @ scene.object_pose[:3, :3]  # palms in the box frame
    half_width = scene.object.mesh.extents[1] / 2  # the box's 0.26 m side faces at ±y of its own frame
    np.testing.assert_allclose(np.abs(local[:, 1]), half_width, atol=0.02)
    assert local[0, 1] > 0 > local[1, 1]  # left palm on +y, right on −y


def test_whole_body_lifts_the_turned_floor_box_on_the_true_trajectory():
    """A short closed-loop rollout (torques only): the turned box's lowest point, from the recorded MuJoCo object
    poses and the box's own mesh, is ≥ 10 cm above the floor for ≥ 1 s; no fall."""
    robot = genhoi.Robot.g1()
    config = RunConfig(scene=SceneConfig(distance=1.0, task=TaskName.FLOOR_PICKUP, object_yaw_deg=30.0), seed=3)
    scene = build_scene(config)
    model = build_model(scene)
    demo = demonstrate(scene, 5.0, 30.0, 3, robot, model=model)
    targets = np.array(robot.hand_poses(demo.trajectory.qpos[demo.contact_frame]))
    targets[:, :3, 3] = demo.contact_points
    task = task_for_targets(scene, demo.contact_frame, targets, Method.FULL, robot)
    rollout, _ = track(scene, demo.trajectory, config, model, task)
    assert not rollout.fell
    vertices = scene.object.mesh.vertices
    rotations = Rotation.from_quat(rollout.object_pose[:, [4, 5, 6, 3]]).as_matrix()  # wxyz → scipy's xyzw
    lowest = np.einsum("tij,vj->tvi", rotations, vertices)[:, :, 2].min(axis=1) + rollout.object_pose[:, 2]
    dt = float(np.median(np.diff(rollout.times)))
    assert (lowest > 0.10).sum() * dt >= 1.0


def test_task_in_the_config_and_the_cli():
    assert TASKS == tuple(task.value for task in TaskName)
    config = RunConfig(scene=SceneConfig(task="floor-pickup"))
    assert config.scene.task is TaskName.FLOOR_PICKUP
    assert RunConfig.from_dict(config.to_dict()).scene.task is TaskName.FLOOR_PICKUP
    with pytest.raises(InvalidInputError, match="task"):
        SceneConfig(task="carry-on")
    args = build_parser().parse_args(["run", "--task", "floor-pickup", "--object-yaw", "30", "--out", "unused"])
    assert _run_config(args).scene.task is TaskName.FLOOR_PICKUP
    assert _run_config(args).scene.object_yaw_deg == 30.0
    with pytest.raises(InvalidInputError, match="object_yaw_deg"):
        SceneConfig(object_yaw_deg=float("nan"))
