"""The pipeline's terminal problem (:data:`genhoi.optimize.PIPELINE_TERMINAL_PARAMS`, issue 11 item 6): the
paper's problem plus the static-balance hinge with the twin's mass. Checked against MuJoCo's own static
torques (``mj_forward``'s ``qfrc_bias`` at zero velocity and the palm sites' Jacobians) and the waist-pitch
motor's ``ctrlrange``."""

from __future__ import annotations

import json
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from genhoi.config import RunConfig, SceneConfig, TaskName
from genhoi.errors import InvalidInputError
from genhoi.optimize import PIPELINE_TERMINAL_PARAMS, Balance, TerminalParams, solve_terminal
from genhoi.pipeline import terminal_params
from genhoi.presets import TASK_TERMINAL_PARAMS

GRAVITY = 9.81
#: a demonstrator-like grasp posture under a table top: hips and knees flexed, waist pitched, arms forward
GRASP_JOINTS = [-1.4, 0.0, -0.2, 1.9, -0.9, -0.2, -1.4, 0.0, 0.2, 1.9, -0.9, 0.2, 0.0, -0.1, 0.5, -1.1, 0.2, 0.2, 0.1,
                -1.7, -0.1, 0.2, -1.0, -0.3, -0.2, 0.0, 1.7, 0.0, -0.2]  # fmt: skip
MASS_KG = 4.0


@pytest.fixture(scope="module")
def robot(g1):
    return g1


@pytest.fixture(scope="module")
def mjcf(g1_mujoco):
    return g1_mujoco, mujoco.MjData(g1_mujoco)


def static_waist_torque(robot, model, data, qpos, mass_kg):
    """The waist-pitch motor torque (N·m) that holds ``qpos`` still with ``mass_kg`` shared by the palm sites:
    MuJoCo's gravity generalized force at the waist-pitch dof plus the sites' Jacobians times the load."""
    addresses = [model.jnt_qposadr[model.joint(name).id] for name in robot.joint_names]
    data.qpos[:7] = qpos[:7]
    data.qpos[addresses] = qpos[7:]
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    dof = model.jnt_dofadr[model.joint("waist_pitch_joint").id]
    torque = float(data.qfrc_bias[dof])
    for site in (robot.spec.left_hand.mjcf_site, robot.spec.right_hand.mjcf_site):
        jacobian = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacobian, None, model.site(site).id)
        torque += float(jacobian[:, dof] @ np.array([0.0, 0.0, mass_kg * GRAVITY / 2]))
    return torque


def under_a_table_top(robot):
    """A reference bent forward (pelvis pitched 0.4 rad) and palm-up targets 0.57 m ahead at 0.57 m height."""
    qpos = robot.default_qpos()
    qpos[:3] = [0.0, 0.0, 0.48]
    qpos[3:7] = [np.cos(0.2), 0.0, np.sin(0.2), 0.0]
    qpos[7:] = GRASP_JOINTS
    targets = np.tile(np.eye(4), (2, 1, 1))
    # palm contact frames: the left's −y and the right's +y (the inward normals) point up
    targets[0, :3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    targets[1, :3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    targets[:, :3, 3] = [[0.57, 0.16, 0.57], [0.57, -0.16, 0.57]]
    return qpos, targets


def test_the_pipeline_posture_is_one_the_waist_motor_can_hold(robot, mjcf):
    model, data = mjcf
    limit = float(model.actuator_ctrlrange[model.actuator("waist_pitch_joint").id, 1])
    qpos, targets = under_a_table_top(robot)
    paper = solve_terminal(robot, qpos, targets, TerminalParams(object_mass=MASS_KG))  # the mass only in the CoM
    pipeline = solve_terminal(robot, qpos, targets, PIPELINE_TERMINAL_PARAMS.replace(object_mass=MASS_KG))
    assert paper.reached and pipeline.reached
    # the paper's posture: the waist bent to its limit, holding the load needs more than the motor gives
    assert abs(static_waist_torque(robot, model, data, paper.qpos, MASS_KG)) > limit
    # with the balance hinge: the waist less bent, the stance nearer, the static torque inside the motor's range
    # with a margin for the dynamics
    assert abs(static_waist_torque(robot, model, data, pipeline.qpos, MASS_KG)) < 0.9 * limit
    waist = robot.joint_names.index("waist_pitch_joint")
    assert pipeline.qpos[7 + waist] < paper.qpos[7 + waist] - 0.2
    assert pipeline.qpos[0] > paper.qpos[0] + 0.03
    assert pipeline.support_distance < paper.support_distance


def test_terminal_params_take_the_twins_mass():
    scene = SimpleNamespace(object=SimpleNamespace(mass=MASS_KG))
    assert RunConfig().optimization is None  # the task's problem
    assert PIPELINE_TERMINAL_PARAMS.balance is Balance.INSIDE and PIPELINE_TERMINAL_PARAMS.object_mass == 0.0
    assert terminal_params(scene) == PIPELINE_TERMINAL_PARAMS.replace(object_mass=MASS_KG)
    given = PIPELINE_TERMINAL_PARAMS.replace(object_mass=1.5)
    assert terminal_params(scene, given) is given  # a mass given is kept
    paper = TerminalParams()
    assert terminal_params(scene, paper) is paper  # without the balance term the mass is not used
    # the rest of the problem is the paper's
    differing = {name for name, value in vars(PIPELINE_TERMINAL_PARAMS).items() if getattr(paper, name) != value}
    assert differing == {"balance", "balance_weight", "waist_pitch_min"}


def test_each_task_resolves_its_own_terminal_problem():
    """``RunConfig.optimization`` None: ``lift`` gets the balanced problem (with the twin's mass), ``floor-pickup``
    and ``carry`` the paper's; an explicit ``optimization`` wins for every task; an unknown task is refused."""
    scene = SimpleNamespace(object=SimpleNamespace(mass=MASS_KG))
    balanced = TerminalParams(balance=Balance.INSIDE, balance_weight=100.0, waist_pitch_min=0.25, object_mass=MASS_KG)
    assert terminal_params(scene, None, TaskName.LIFT) == balanced
    assert terminal_params(scene, None, "lift") == balanced
    for task in (TaskName.FLOOR_PICKUP, TaskName.CARRY):
        resolved = terminal_params(scene, None, task)
        assert resolved == TerminalParams() and resolved.balance is Balance.OFF and resolved.waist_pitch_min == 0.0
    explicit = TerminalParams(inward_bias=0.02, waist_pitch_min=0.1)
    for task in TaskName:
        assert terminal_params(scene, explicit, task) is explicit
    explicit_balanced = explicit.replace(balance=Balance.CENTRE)
    assert terminal_params(scene, explicit_balanced, TaskName.CARRY) == explicit_balanced.replace(object_mass=MASS_KG)
    with pytest.raises(InvalidInputError, match="task"):
        terminal_params(scene, None, "juggle")
    assert set(TASK_TERMINAL_PARAMS) == set(TaskName)  # every task has an entry


def test_the_report_records_the_resolved_problem_and_reproduces_it(tmp_path):
    """The config ``report.json`` holds names the params the run resolved (the twin's mass in the balance term):
    read back (``genhoi run --config report.json``), it resolves to the same problem, for a carry run too, whatever
    the per-task table says by then."""
    from genhoi.objects import get_object
    from genhoi.pipeline import build_scene, report_config

    for task, expected in ((TaskName.LIFT, PIPELINE_TERMINAL_PARAMS.replace(object_mass=get_object("box").mass)),
                           (TaskName.CARRY, TerminalParams())):  # fmt: skip
        config = RunConfig(scene=SceneConfig(task=task), seed=4)
        scene = build_scene(config)
        record = report_config(config, terminal_params(scene, config.optimization, task))
        path = tmp_path / f"{task.value}.json"
        path.write_text(json.dumps({"config": record}))
        loaded = RunConfig.load(path)
        assert loaded.optimization == expected
        assert loaded.replace(optimization=None) == config  # the rest of the config as given
        assert terminal_params(build_scene(loaded), loaded.optimization, loaded.scene.task) == expected
