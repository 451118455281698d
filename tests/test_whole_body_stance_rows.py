"""The stance step's rows from the Rust core (``genhoi._core.StanceRows``) and the squeeze
regulator in Python floats against the numpy builds they replaced (``tests/stance_rows_numpy.py``:
main e50cf3b's maths behind the same ``_compute_rows`` seam, its regulator verbatim): on seeded
random states of the vendored G1 holding a free box, every QP input of every step agrees to
1e-10 — without a grasp, with palm targets only, squeezing (both palms, one palm, measured load),
supporting and hooking — and so do the controller's outputs; over long random squeeze sequences
(onset, integral, filter, friction cap, flickering contacts) the regulators agree step by step."""

from __future__ import annotations

import genhoi
import mujoco
import numpy as np
import pytest
from genhoi.errors import InvalidInputError, NonFiniteError, ShapeError
from genhoi.tracking import SceneBindings, prepare_model
from genhoi.tracking.bindings import lowest_point_height
from genhoi.tracking.policy import G1_POLICY_DEFAULT_ANGLES, _robot_collision_geoms
from genhoi.tracking.whole_body import GraspState, QpsolversBackend, StanceController, StanceTarget
from genhoi.tracking.whole_body.grasp import GraspMode, HandContactReading
from genhoi.tracking.whole_body.qp import QpProblem
from genhoi.tracking.whole_body.grasp import GraspForceGains, GraspForceRegulator
from stance_rows_numpy import NumpyRowsStanceController, NumpySqueezeRegulator
from tracking_scene import solve_hands

TIMESTEP = 0.005
BOX_HALF = np.array([0.10, 0.12, 0.10])
HOLD = np.array([0.33, 0.0, 0.95])
BOX_MASS = 5.0
STEPS = 6


@pytest.fixture(scope="module")
def robot():
    return genhoi.Robot.g1()


@pytest.fixture(scope="module")
def scene(robot):
    """(model, bindings, start qpos of the whole model): the palms at the box's ±y faces."""
    spec = robot.spec
    qpos = robot.default_qpos()
    qpos[7:] = G1_POLICY_DEFAULT_ANGLES
    palms = np.array([HOLD + [0, BOX_HALF[1] - 0.003, 0], HOLD - [0, BOX_HALF[1] - 0.003, 0]])
    qpos = solve_hands(robot, qpos, palms, iterations=100)
    model_spec = mujoco.MjSpec.from_file(str(spec.mjcf_path))
    model_spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[10, 10, 0.1])
    body = model_spec.worldbody.add_body(name="object", pos=HOLD.tolist())
    body.add_freejoint(name="object_free")
    body.add_geom(name="object_geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=BOX_HALF.tolist(), mass=BOX_MASS)
    model = prepare_model(model_spec.compile(), TIMESTEP)
    bindings = SceneBindings.of(model, spec)
    data = mujoco.MjData(model)
    data.qpos[bindings.robot_qpos] = qpos
    data.qpos[bindings.object_qpos] = np.r_[HOLD, 1.0, 0.0, 0.0, 0.0]
    mujoco.mj_kinematics(model, data)
    drop = lowest_point_height(model, data, _robot_collision_geoms(model, bindings.root_body)) - 0.0005
    data.qpos[bindings.root_qpos[2]] -= drop
    data.qpos[bindings.object_qpos[2]] -= drop
    return model, bindings, data.qpos.copy()


def _capturing(controller) -> list[QpProblem]:
    """Every QpProblem the controller solves, deep-copied (its arrays are reused buffers)."""
    problems: list[QpProblem] = []
    solve = controller.qp.solve

    def capture(problem):
        problems.append(QpProblem(**{k: None if v is None else np.array(v) for k, v in vars(problem).items()}))
        return solve(problem)

    controller.qp.solve = capture
    return problems


def _random_state(model, bindings, start, rng) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.qpos[:] = start
    data.qpos[bindings.joint_qpos] += rng.uniform(-0.08, 0.08, len(bindings.joint_qpos))
    data.qpos[bindings.root_qpos[:3]] += rng.uniform(-0.01, 0.01, 3)
    tilt = np.r_[1.0, rng.uniform(-0.03, 0.03, 3)]
    mujoco.mju_mulQuat(data.qpos[bindings.root_qpos[3:7]], data.qpos[bindings.root_qpos[3:7]].copy(), tilt)
    mujoco.mju_normalize4(data.qpos[bindings.root_qpos[3:7]])
    data.qvel[bindings.joint_dof] = rng.normal(0.0, 0.3, len(bindings.joint_dof))
    data.qvel[bindings.root_dof] = rng.normal(0.0, 0.05, 6)
    mujoco.mj_forward(model, data)
    return data


def _hand_poses(data, bindings, rng) -> np.ndarray:
    """The palms' current poses moved by a few cm and a small rotation."""
    poses = np.tile(np.eye(4), (2, 1, 1))
    for side, site in enumerate(bindings.hand_sites):
        turn = np.zeros(9)
        quaternion = np.zeros(4)
        mujoco.mju_axisAngle2Quat(quaternion, rng.normal(size=3), rng.uniform(0.0, 0.3))
        mujoco.mju_quat2Mat(turn, quaternion)
        poses[side, :3, :3] = turn.reshape(3, 3) @ data.site_xmat[site].reshape(3, 3)
        poses[side, :3, 3] = data.site_xpos[site] + rng.uniform(-0.04, 0.04, 3)
    return poses


#: (inward normals [left, right], mode, touching, weight share) per grasp case
GRASPS = {
    "squeeze": ([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]], GraspMode.SQUEEZE, [True, True], 1.0),
    "squeeze_measured": ([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]], GraspMode.SQUEEZE, [True, True], None),
    "one_palm": ([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]], GraspMode.SQUEEZE, [True, False], 1.0),
    "support": ([[0.0, 0.2, 1.0], [0.0, -0.2, 1.0]], GraspMode.SUPPORT, [True, True], None),
    "hook": ([[0.0, -0.6, 0.6], [0.0, 1.0, 0.0]], GraspMode.HOOK, [True, True], None),
}


def _grasp(case: str, bindings, rng) -> GraspState:
    normals, mode, touching, share = GRASPS[case]
    unit = np.asarray(normals) / np.linalg.norm(normals, axis=1, keepdims=True)
    force = rng.normal(0.0, 15.0, (2, 3)) - 20.0 * unit  # the object pushes the palms back
    reading = HandContactReading(np.array(touching), force, np.array(touching, dtype=int), unit * np.c_[touching])
    return GraspState(bindings.object_body, BOX_MASS, 1.0, normals, touching, share, mode, reading)


@pytest.mark.parametrize("case", ["posture", "palms", *GRASPS])
def test_core_rows_match_the_numpy_build_on_random_states(robot, scene, case):
    model, bindings, start = scene
    rng = np.random.default_rng(sum(map(ord, case)))
    new = StanceController(model, bindings, robot.spec, backend=QpsolversBackend("daqp"))
    new.regulator.torsional_friction_m = None  # e50cf3b's squeeze predates its torsion (tested on its own)
    old = NumpyRowsStanceController(model, bindings, robot.spec, backend=QpsolversBackend("daqp"))
    new_problems, old_problems = _capturing(new), _capturing(old)
    data = _random_state(model, bindings, start, rng)
    new.reset(data)
    old.reset(data)
    reference = data.qpos[bindings.robot_qpos].copy()
    for _ in range(STEPS):
        data = _random_state(model, bindings, start, rng)
        qpos = reference.copy()
        qpos[7:] += rng.normal(0.0, 0.05, len(qpos) - 7)
        mujoco.mju_mulQuat(qpos[3:7], reference[3:7], np.r_[1.0, rng.uniform(-0.1, 0.1, 3)])
        mujoco.mju_normalize4(qpos[3:7])
        qvel = rng.normal(0.0, 0.1, len(qpos) - 1)
        hands = None if case == "posture" else _hand_poses(data, bindings, rng)
        grasp = _grasp(case, bindings, rng) if case in GRASPS else None
        torques = [controller.torques(data, StanceTarget(qpos, qvel, hands, grasp)) for controller in (new, old)]
        infos = (new.last_solve, old.last_solve)
        np.testing.assert_allclose(torques[0], torques[1], atol=1e-6)
        for field in ("com_error_m", "hand_forces", "normal_command"):
            np.testing.assert_allclose(getattr(infos[0], field), getattr(infos[1], field), atol=1e-9, err_msg=field)
    assert len(new_problems) == len(old_problems) == STEPS
    for step, (ours, theirs) in enumerate(zip(new_problems, old_problems)):
        for name, value in vars(theirs).items():
            np.testing.assert_allclose(
                getattr(ours, name), value, rtol=1e-10, atol=1e-10, err_msg=f"step {step}: {name}"
            )
    if case in ("squeeze", "squeeze_measured"):  # the shared squeeze's row is there, the second zero
        assert np.abs(new_problems[-1].directed_jacobian[0]).max() > 0.01
        assert not new_problems[-1].directed_jacobian[1].any()
    if case in ("support", "hook"):
        assert np.abs(new_problems[-1].directed_jacobian).max(axis=1).min() > 0.01
        assert new.contact_lock.locked


@pytest.mark.parametrize("share", [None, 0.7])
def test_squeeze_regulator_matches_the_numpy_one_over_long_random_sequences(share):
    rng = np.random.default_rng(11 if share is None else 12)
    gains = GraspForceGains(integral_gain=5.0)  # the integral moves visibly within the sequence
    ours, theirs = GraspForceRegulator(gains), NumpySqueezeRegulator(gains)
    normals = np.array([[0.1, -1.0, 0.05], [-0.05, 1.0, 0.1]])
    touching = np.array([True, True])
    capped = integrated = 0
    for _ in range(400):
        flip = rng.random(2) < 0.04  # contacts open and close now and then
        touching = np.where(flip, ~touching, touching)
        force = rng.normal(0.0, 40.0, (2, 3)) - rng.uniform(5.0, 60.0, (2, 1)) * normals  # tangential + squeeze
        reading = HandContactReading(touching.copy(), force, touching.astype(int))
        grasp = GraspState(3, rng.uniform(1.0, 12.0), rng.uniform(0.3, 1.2), normals, touching.copy(), share)
        plans = [regulator.update(regulator.hold(grasp, 0.005), reading, 0.005) for regulator in (ours, theirs)]
        for name in ("tangential", "normal_target", "normal_low", "normal_high", "moment"):
            np.testing.assert_allclose(getattr(plans[0], name), getattr(plans[1], name), rtol=1e-12, atol=1e-12)
        for name in ("_integral", "_tangential", "_touch_time", "normal_measured", "normal_command"):
            np.testing.assert_allclose(getattr(ours, name), getattr(theirs, name), rtol=1e-12, atol=1e-12)
        magnitude = np.linalg.norm(plans[1].tangential, axis=1)
        capped += int(np.any(np.isclose(magnitude, grasp.friction * plans[1].normal_target / 1.5) & (magnitude > 0)))
        integrated += int(np.any(np.abs(theirs._integral) > 0.5))
    assert capped > 5 and integrated > 100  # the friction cap and the integral were exercised


def test_bad_row_inputs_are_named(robot, scene):
    model, bindings, start = scene
    controller = StanceController(model, bindings, robot.spec)
    data = _random_state(model, bindings, start, np.random.default_rng(3))
    controller.reset(data)
    target = StanceTarget(data.qpos[bindings.robot_qpos].copy(), np.zeros(35))
    controller.torques(data, target)
    rows = controller._rows
    arguments = [
        controller._full_mass, controller._bias, data.qfrc_passive, data.qpos, data.qvel, data.xpos, data.xmat,
        data.site_xpos, data.site_xmat, data.subtree_com, controller._jacobians, controller._foot_position,
        controller._foot_rotation, controller.support_center, target.qpos, target.qvel, None, None,
        np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), "none", 0.0, *controller._row_buffers,
    ]  # fmt: skip
    assert rows.compute(*arguments) == 5
    for index, value, error, name in [
        (4, data.qvel[:-1].copy(), ShapeError, "qvel"),
        (14, target.qpos[:-1].copy(), ShapeError, "target_qpos"),
        (12, np.full((2, 3, 3), np.nan), NonFiniteError, "foot_rotation"),
        (21, "both", InvalidInputError, "directed"),
        (22, -1.0, InvalidInputError, "carried_kg"),
    ]:
        bad = list(arguments)
        bad[index] = value
        with pytest.raises(error, match=name):
            rows.compute(*bad)
