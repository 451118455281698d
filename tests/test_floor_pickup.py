"""The start of the ``floor-pickup`` task (issue 14 item 1): the object rests on the ground and the demonstrator
squats to grasp it."""

from __future__ import annotations

import mujoco
import pytest
import trimesh

import genhoi
from genhoi.cli import TASKS, _run_config, build_parser
from genhoi.config import RunConfig, SceneConfig, TaskName
from genhoi.errors import InvalidInputError
from genhoi.objects import SupportKind
from genhoi.pipeline import build_scene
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
    # a deep squat (the pelvis ≥ 0.3 m below standing), lower than for the box on its 9 cm stand
    assert heights[TaskName.FLOOR_PICKUP] < robot.spec.standing_height - 0.3
    assert heights[TaskName.FLOOR_PICKUP] < heights[TaskName.LIFT] - 0.02


def test_task_in_the_config_and_the_cli():
    assert TASKS == tuple(task.value for task in TaskName)
    config = RunConfig(scene=SceneConfig(task="floor-pickup"))
    assert config.scene.task is TaskName.FLOOR_PICKUP
    assert RunConfig.from_dict(config.to_dict()).scene.task is TaskName.FLOOR_PICKUP
    with pytest.raises(InvalidInputError, match="task"):
        SceneConfig(task="carry-on")
    args = build_parser().parse_args(["run", "--task", "floor-pickup", "--out", "unused"])
    assert _run_config(args).scene.task is TaskName.FLOOR_PICKUP
