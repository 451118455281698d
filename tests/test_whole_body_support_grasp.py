"""The support and hook grasp modes (issue 11 item 4): the grasp mode from the contacts' normals,
the load share against the statics of the held object, and a torque-only stance rollout that
lifts a free slab resting on the upturned palms (no weld), watched by the per-step honesty hook."""

from __future__ import annotations

import genhoi
import mujoco
import numpy as np
import pytest
from genhoi.errors import InvalidInputError, ShapeError
from genhoi.object_library import get_object
from genhoi.objects import Hand
from genhoi.sim.grasp_plan import palm_rotation
from genhoi.tracking import SceneBindings
from genhoi.tracking.policy import G1_POLICY_DEFAULT_ANGLES
from genhoi.tracking.whole_body import GraspState, StanceController, StanceTarget, read_hand_contacts
from genhoi.tracking.whole_body.grasp import GraspMode, classify_grasp
from genhoi.tracking.whole_body.load_share import residual_moment, share_load
from test_whole_body_stance import TIMESTEP, HonestyHook, _place, _rollout, _upright
from genhoi.tracking import prepare_model

GRAVITY = 9.81
SLAB_HALF = np.array([0.10, 0.24, 0.015])  # m: spans both palms (0.26 m apart), 3 cm thick
SLAB_MASS = 3.0  # kg
SLAB_FRICTION = 1.0
PALMS_AHEAD, PALMS_APART, PALMS_HEIGHT = 0.33, 0.26, 0.90  # m, before the robot is lowered onto the floor
PALM_DEPTH = 0.003  # the slab starts this far down onto the palms (m)
LIFT = 0.05  # m, between LIFT_START and LIFT_END
LIFT_START, LIFT_END, HOLD_END = 0.5, 1.5, 2.5  # s


@pytest.fixture(scope="module")
def robot():
    return genhoi.Robot.g1()


@pytest.mark.parametrize(
    ("name", "mode"),
    [("box", GraspMode.SQUEEZE), ("cylinder", GraspMode.SQUEEZE), ("chair", GraspMode.HOOK),
     ("table", GraspMode.SUPPORT)],
)  # fmt: skip
def test_grasp_mode_follows_the_contact_normals(name, mode):
    """Side faces squeezed (box, cylinder), palms under a top (table), a hook under an edge (the
    chair's seat): the mode from the library's contact normals (inward = −outward), and the same
    for any yaw of the object (the classification does not depend on object names or heading)."""
    model = get_object(name)
    inward = -np.stack([model.contact_region(hand).normal for hand in (Hand.LEFT, Hand.RIGHT)])
    assert classify_grasp(inward) is mode
    yaw = 0.7
    rotation = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    assert classify_grasp(inward @ rotation.T) is mode


def test_grasp_mode_of_palms_that_neither_oppose_nor_lift_is_none():
    assert classify_grasp(np.array([[1.0, 0, 0], [1.0, 0, 0]])) is None  # both pushing forward
    with pytest.raises(ShapeError, match="inward_normals"):
        classify_grasp(np.zeros(3))
    with pytest.raises(InvalidInputError, match="inward_normals"):
        classify_grasp(np.zeros((2, 3)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_load_share_is_in_equilibrium_inside_the_friction_cones(seed):
    """Random hook-like contacts: the forces carry the load exactly, leave only a moment about the
    contacts' line (what point forces cannot make), and sit inside each friction cone with the
    margin; and no other split of the same load (any other internal force) needs less than the
    normal forces when the cones are respected (checked on a fine independent sweep)."""
    rng = np.random.default_rng(seed)
    points = np.array([[0.0, 0.15, 0.25], [0.0, -0.2, -0.05]]) + rng.normal(0, 0.02, (2, 3))
    normals = np.array([[0.0, -1.0, 0.1], [0.0, 0.7, 0.7]]) + rng.normal(0, 0.05, (2, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    center = rng.normal(0, 0.02, 3)
    load = np.array([0.0, 0.0, 3.0 * GRAVITY])
    friction = 1.0 / 1.5
    forces = share_load(points, normals, center, load, friction, min_normal_n=5.0)
    np.testing.assert_allclose(forces.sum(axis=0), load, atol=1e-9)
    line = (points[0] - points[1]) / np.linalg.norm(points[0] - points[1])
    moment = residual_moment(points, forces, center)
    np.testing.assert_allclose(moment - (moment @ line) * line, 0.0, atol=1e-9)
    normal = np.einsum("ij,ij->i", forces, normals)
    tangential = np.linalg.norm(forces - normal[:, None] * normals, axis=1)
    assert np.all(normal >= 5.0 - 0.5)
    assert np.all(tangential <= friction * normal + 0.5)
    # independent sweep over the internal force: every feasible split presses at least as hard
    feasible_total = []
    for internal in np.linspace(-200, 200, 8001):
        left = forces[0] + (internal - 0.0) * line
        split = np.stack([left, load - left])
        n = np.einsum("ij,ij->i", split, normals)
        t = np.linalg.norm(split - n[:, None] * normals, axis=1)
        if np.all(n >= 5.0) and np.all(t <= friction * n):
            feasible_total.append(np.sum(split * split))
    assert feasible_total, "the sweep found no feasible split"
    assert np.sum(forces * forces) <= min(feasible_total) * 1.02 + 1.0


def test_symmetric_support_splits_the_weight_in_halves():
    points = np.array([[0.05, 0.13, 0.0], [0.05, -0.13, 0.0]])
    up = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    forces = share_load(points, up, np.array([0.05, 0.0, 0.02]), np.array([0, 0, 40.0]), 0.6)
    np.testing.assert_allclose(forces, [[0, 0, 20.0], [0, 0, 20.0]], atol=1e-6)


def _palms_up_qpos(robot, points: np.ndarray) -> np.ndarray:
    """Policy-default legs, arms by damped least squares so that the palm contact frames are at
    ``points (2, 3)`` (world) facing up, fingers forward."""
    rotations = np.stack(
        [palm_rotation(h, np.array([0, 0, -1.0]), np.array([1.0, 0, 0])) for h in (Hand.LEFT, Hand.RIGHT)]
    )
    qpos = robot.default_qpos()
    qpos[7:] = G1_POLICY_DEFAULT_ANGLES
    columns = np.arange(5, 19)  # the arm joints of the reduced state
    for _ in range(150):
        poses, jacobian = robot.hand_poses(qpos), robot.hand_jacobian(qpos)
        errors, rows = [], []
        for side in range(2):
            delta = rotations[side] @ poses[side, :3, :3].T
            angle = 0.5 * np.array([delta[2, 1] - delta[1, 2], delta[0, 2] - delta[2, 0], delta[1, 0] - delta[0, 1]])
            errors += [points[side] - poses[side, :3, 3], 0.5 * angle]
            rows += [jacobian[side, :3][:, columns], 0.5 * jacobian[side, 3:][:, columns]]
        error, matrix = np.concatenate(errors), np.vstack(rows)
        state = robot.state_from_qpos(qpos)
        state[columns] += matrix.T @ np.linalg.solve(matrix @ matrix.T + 1e-3 * np.eye(len(error)), error)
        qpos = robot.qpos_from_state(qpos, state)
        qpos[7:] = np.clip(qpos[7:], robot.joint_limits[:, 0], robot.joint_limits[:, 1])
    return qpos


def _slab_scene(spec) -> mujoco.MjModel:
    model_spec = mujoco.MjSpec.from_file(str(spec.mjcf_path))
    world = model_spec.worldbody
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[10, 10, 0.1])
    body = world.add_body(name="object", pos=[0.0, 0.0, 0.0])
    body.add_freejoint(name="object_free")
    body.add_geom(name="object_geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=SLAB_HALF.tolist(), mass=SLAB_MASS,
                  friction=[SLAB_FRICTION, 0.02, 0.0001])  # fmt: skip
    return prepare_model(model_spec.compile(), spec, TIMESTEP)


def test_lifts_a_slab_resting_on_the_upturned_palms(robot):
    """A free 3 kg slab rests on both palms (palms up, no weld, nothing else under it); the palm
    targets rise 5 cm over 1 s and hold 1 s. The support mode carries it: it rises with the palms
    without sliding off or tipping, both palms touch it at the end, MuJoCo's contact forces carry
    its whole weight, each palm about half (the statics of a symmetric slab), and the force each
    palm is regulated to along its normal matches what MuJoCo measures there."""
    spec = robot.spec
    points = np.array([[PALMS_AHEAD, PALMS_APART / 2, PALMS_HEIGHT], [PALMS_AHEAD, -PALMS_APART / 2, PALMS_HEIGHT]])
    qpos = _palms_up_qpos(robot, points)
    model = _slab_scene(spec)
    bindings = SceneBindings.of(model, spec)
    slab = np.array([PALMS_AHEAD, 0.0, PALMS_HEIGHT + SLAB_HALF[2] - PALM_DEPTH, 1.0, 0.0, 0.0, 0.0])
    data = _place(model, bindings, qpos, slab)
    controller = StanceController(model, bindings, spec)
    controller.reset(data)
    start = np.tile(np.eye(4), (2, 1, 1))
    start[:, :3, :3] = data.site_xmat[bindings.hand_sites].reshape(2, 3, 3)
    start[:, :3, 3] = data.site_xpos[bindings.hand_sites]
    reference = data.qpos[bindings.robot_qpos].copy()
    slab_start = data.qpos[bindings.object_qpos[:3]].copy()
    up = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    hook = HonestyHook(model)
    record = {"upright": 1.0, "tilt": 1.0, "force": [], "command": []}

    def target_at(time, data):
        x = np.clip((time - LIFT_START) / (LIFT_END - LIFT_START), 0.0, 1.0)
        hands = start.copy()
        hands[:, 2, 3] += LIFT * x * x * (3 - 2 * x)
        reading = read_hand_contacts(model, data, bindings.hand_bodies, bindings.object_body)
        grasp = GraspState(bindings.object_body, SLAB_MASS, SLAB_FRICTION, up, reading.touching, mode=GraspMode.SUPPORT)
        return StanceTarget(reference, np.zeros(35), hands, grasp)

    def on_step(data, info):
        record["upright"] = min(record["upright"], _upright(data, bindings))
        record["tilt"] = min(record["tilt"], float(data.xmat[bindings.object_body][8]))
        record["force"].append(info.hand_reading.force_on_hand.copy())
        record["command"].append(info.normal_command.copy())

    saturated, failed = _rollout(model, bindings, data, controller, target_at, HOLD_END, hook, on_step)
    risen = data.qpos[bindings.object_qpos[:3]] - slab_start
    palms_moved = data.site_xpos[bindings.hand_sites].mean(axis=0) - start[:, :3, 3].mean(axis=0)
    print(f"slab: saturated {saturated}/{hook.steps}, risen {risen}, palms moved {palms_moved}")
    assert failed == 0 and hook.steps == round(HOLD_END / TIMESTEP)
    assert record["upright"] > 0.95
    assert risen[2] > 0.6 * LIFT  # lifted with the palms ...
    assert np.linalg.norm(risen[:2] - palms_moved[:2]) < 0.02  # ... without sliding on them
    # nor tipping: level at the end; while the palms take the load (the first 0.3 s) the slab
    # rocks on the palm capsules by up to ~19° (measured) and settles back
    assert record["tilt"] > np.cos(np.radians(25))
    assert data.xmat[bindings.object_body][8] > np.cos(np.radians(5))
    assert read_hand_contacts(model, data, bindings.hand_bodies, bindings.object_body).touching.all()
    # the last 0.5 s (held still): MuJoCo's contact forces carry the weight, about half per palm
    last = np.array(record["force"][-100:])  # force of the slab on each hand (N, world)
    np.testing.assert_allclose(-last[:, :, 2].sum(axis=1).mean(), SLAB_MASS * GRAVITY, rtol=0.05)
    half = SLAB_MASS * GRAVITY / 2
    np.testing.assert_allclose(-last[:, :, 2].mean(axis=0), [half, half], rtol=0.25)
    # the regulated normal force per palm follows what MuJoCo measures along that palm's normal
    command = np.array(record["command"][-100:]).mean(axis=0)
    np.testing.assert_allclose(command, -last[:, :, 2].mean(axis=0), rtol=0.25)
