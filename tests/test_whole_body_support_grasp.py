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
    return prepare_model(model_spec.compile(), TIMESTEP)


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


def _reading(force_on_hand: np.ndarray, normals: np.ndarray | None = None):
    from genhoi.tracking.whole_body import HandContactReading

    normals = np.zeros((2, 3)) if normals is None else normals
    return HandContactReading(np.ones(2, bool), np.asarray(force_on_hand, float), np.ones(2, int), normals)


def test_support_regulator_ramps_the_weight_in_and_splits_it_by_statics():
    """Two palms up under a symmetric 4 kg top: after the support onset each palm's normal force
    is m g / 2 (closed form), half of it halfway through the ramp (above the least force), and the
    object's reaction on each hand points down along −n."""
    from genhoi.tracking.whole_body import GraspForceGains, GraspForceRegulator

    gains = GraspForceGains(onset_s=0.0, support_onset_s=0.2, min_normal_n=2.0)
    regulator = GraspForceRegulator(gains)
    up = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    grasp = GraspState(5, 4.0, 1.0, up, np.ones(2, bool), mode=GraspMode.SUPPORT)
    points = np.array([[0.3, 0.15, 0.8], [0.3, -0.15, 0.8]])
    center = np.array([0.3, 0.0, 0.85])
    weight = 4.0 * GRAVITY
    resting = _reading(np.zeros((2, 3)))  # still on its support: the wrists read nothing
    for _ in range(20):  # 0.1 s of 0.2 s
        plan = regulator.update(grasp, resting, 0.005, points, center)
    np.testing.assert_allclose(plan.normal_target, weight / 4, rtol=0.03)
    for _ in range(40):
        plan = regulator.update(grasp, resting, 0.005, points, center)
    np.testing.assert_allclose(plan.normal_target, weight / 2, rtol=1e-6)
    np.testing.assert_allclose(plan.tangential, 0.0, atol=1e-6)
    assert np.all(plan.normal_low <= plan.normal_target) and np.all(plan.normal_target <= plan.normal_high)
    with pytest.raises(InvalidInputError, match="points"):
        regulator.update(grasp, resting, 0.005)


def test_hook_regulator_feeds_back_the_carried_weight_not_the_squeeze():
    """The wrists read a load the model did not expect: more weight (the lift accelerating the
    object) raises the palms' forces; a large squeeze between the palms (internal, the robot's own
    doing) with the model's weight does not — no runaway of the internal force."""
    from genhoi.tracking.whole_body import GraspForceGains, GraspForceRegulator

    inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 1.0]]) / np.array([[1.0], [np.sqrt(2)]])
    points = np.array([[0.4, 0.11, 0.75], [0.4, -0.26, 0.42]])
    center = np.array([0.4, 0.0, 0.48])
    mass = 3.0

    def settle(reading):
        regulator = GraspForceRegulator(GraspForceGains(onset_s=0.0, support_onset_s=0.0))
        grasp = GraspState(5, mass, 1.0, inward, np.ones(2, bool), mode=GraspMode.HOOK)
        for _ in range(200):
            plan = regulator.update(grasp, reading, 0.005, points, center)
        return plan

    weight = mass * GRAVITY
    nominal = settle(_reading([[0.0, 0.0, -weight / 2], [0.0, 0.0, -weight / 2]]))
    squeezed = settle(_reading([[0.0, 80.0, -weight / 2], [0.0, -80.0, -weight / 2]]))
    np.testing.assert_allclose(squeezed.normal_target, nominal.normal_target, rtol=1e-6)
    heavier = settle(_reading([[0.0, 0.0, -0.65 * weight], [0.0, 0.0, -0.65 * weight]]))
    assert np.all(heavier.normal_target > nominal.normal_target * 1.1)
    # the forces on the object (the reactions' negatives) hold 1.3 m g up
    on_object = -(heavier.tangential - heavier.normal_target[:, None] * inward)
    np.testing.assert_allclose(on_object.sum(axis=0), [0.0, 0.0, 1.3 * weight], atol=1e-6)


def test_hooking_palm_on_the_edges_side_face_carries_nothing_until_it_is_under_the_edge():
    """A palm meant to hook under an edge (inward normal 45° up) that presses the edge's side face
    (measured normal horizontal) or its lower corner (30° up) cannot carry by its normal force: no
    load, no weight share ramp, ``carrying`` false; a step without a measured normal (a contact
    flickering open) keeps that verdict; measured under the edge, the object's weight is carried."""
    from genhoi.tracking.whole_body import GraspForceGains, GraspForceRegulator

    inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 1.0]]) / np.array([[1.0], [np.sqrt(2)]])
    points = np.array([[0.4, 0.11, 0.75], [0.4, -0.26, 0.42]])
    center = np.array([0.4, 0.0, 0.48])
    mass = 3.0
    regulator = GraspForceRegulator(GraspForceGains(onset_s=0.0, support_onset_s=0.0))
    grasp = GraspState(5, mass, 1.0, inward, np.ones(2, bool), mode=GraspMode.HOOK)
    side_face = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    corner = np.array([[0.0, -1.0, 0.0], [0.0, np.cos(np.pi / 6), np.sin(np.pi / 6)]])
    for measured in (side_face, corner, np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 0.0]])):
        plan = regulator.update(grasp, _reading(np.zeros((2, 3)), measured), 0.005, points, center)
        assert not regulator.carrying
        assert plan.normal_target[1] == 0.0 and not plan.tangential.any()
        # the hooking palm (right) is beside its edge, held through the step without a reading; the
        # side-face palm (left) never is
        np.testing.assert_array_equal(regulator.beside_edge, [False, True])
    under = np.array([[0.0, -1.0, 0.0], [0.0, 0.6, 0.8]])
    plan = regulator.update(grasp, _reading(np.zeros((2, 3)), under), 0.005, points, center)
    assert regulator.carrying
    np.testing.assert_array_equal(regulator.beside_edge, [False, False])
    on_object = -(plan.tangential - plan.normal_target[:, None] * regulator.normals)
    np.testing.assert_allclose(on_object.sum(axis=0), [0.0, 0.0, mass * GRAVITY], atol=1e-6)


def test_hooking_palm_that_carried_under_its_edge_keeps_carrying_as_the_object_rolls():
    """Hysteresis of the hook's verdict: a palm that has carried the full share under its edge keeps
    carrying while the object's roll tilts its measured normal below ``HOOK_UNDER_NORMAL_Z`` (0.48 up, as
    the chair at azimuth 0° did) and stops once the normal no longer lifts (below ``LIFTING_NORMAL_Z``); a
    palm that first touches at 0.48 up (not yet under) carries nothing; a normal at 0.48 before the full
    share is carried (still in the support onset) releases as before."""
    from genhoi.tracking.whole_body import GraspForceGains, GraspForceRegulator
    from genhoi.tracking.whole_body.grasp import HOOK_UNDER_NORMAL_Z, LIFTING_NORMAL_Z

    inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 1.0]]) / np.array([[1.0], [np.sqrt(2)]])
    points = np.array([[0.4, 0.11, 0.75], [0.4, -0.26, 0.42]])
    center = np.array([0.4, 0.0, 0.48])
    mass, dt = 3.0, 0.005

    def measured(upward):
        return np.array([[0.0, -1.0, 0.0], [0.0, np.sqrt(1.0 - upward**2), upward]])

    tilted = 0.48
    assert LIFTING_NORMAL_Z < tilted < HOOK_UNDER_NORMAL_Z
    grasp = GraspState(5, mass, 1.0, inward, np.ones(2, bool), mode=GraspMode.HOOK)
    gains = GraspForceGains(onset_s=0.0, support_onset_s=0.1)

    def step(regulator, upward, steps=1):
        for _ in range(steps):
            plan = regulator.update(grasp, _reading(np.zeros((2, 3)), measured(upward)), dt, points, center)
        return plan

    carried = GraspForceRegulator(gains)
    step(carried, 0.6, steps=30)  # 0.15 s under the edge: past the 0.1 s onset, the full share carried
    plan = step(carried, tilted, steps=40)
    assert carried.carrying and not carried.beside_edge.any()
    on_object = -(plan.tangential - plan.normal_target[:, None] * carried.normals)
    np.testing.assert_allclose(on_object.sum(axis=0), [0.0, 0.0, mass * GRAVITY], atol=1e-6)
    plan = step(carried, LIFTING_NORMAL_Z - 0.05)
    assert not carried.carrying and plan.normal_target[1] == 0.0
    np.testing.assert_array_equal(carried.beside_edge, [False, True])
    # released: the lower threshold is gone until it carries the full share under the edge again
    step(carried, tilted)
    assert not carried.carrying

    first_touch = GraspForceRegulator(gains)
    step(first_touch, tilted)
    assert not first_touch.carrying
    np.testing.assert_array_equal(first_touch.beside_edge, [False, True])

    in_onset = GraspForceRegulator(gains)
    step(in_onset, 0.6, steps=10)  # 0.05 s: half the share
    assert in_onset.carrying
    step(in_onset, tilted)
    assert not in_onset.carrying


def test_hook_tuck_moves_only_hooking_palms_down_and_under():
    from genhoi.tracking.whole_body.contact_lock import hook_tuck

    inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 1.0]]) / np.array([[1.0], [np.sqrt(2)]])
    offsets = hook_tuck(inward, down_m=0.01, under_m=0.02)
    np.testing.assert_allclose(offsets, [[0.0, 0.0, 0.0], [0.0, 0.02, -0.01]])
    np.testing.assert_allclose(hook_tuck(np.array([[0, 0, 1.0], [0, 0, 1.0]])), 0.0)


@pytest.mark.parametrize("cone", ["pyramidal", "elliptic"])
def test_foot_friction_pyramid_lies_inside_mujocos_cone_for_any_tangent_frame(robot, cone):
    """The QP's square pyramid (half-width k μ) must lie inside the cone MuJoCo enforces for every
    orientation of MuJoCo's contact tangent frame: the diamond |f₁| + |f₂| ≤ μ (pyramidal) or the
    circle |f_t| ≤ μ (elliptic). The factor 1/√2 used before for both fails the pyramidal check."""
    from genhoi.tracking.whole_body.feet import inscribed_pyramid_factor

    model = _slab_scene(robot.spec)
    model.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL if cone == "pyramidal" else mujoco.mjtCone.mjCONE_ELLIPTIC
    k = inscribed_pyramid_factor(model)
    angles = np.linspace(0.0, np.pi / 2, 91)
    corner = np.array([k, k])  # the square's corner (μ = 1, f_z = 1)

    def worst(factor):
        rotated = np.stack([np.cos(angles) * factor * corner[0] - np.sin(angles) * factor * corner[1],
                            np.sin(angles) * factor * corner[0] + np.cos(angles) * factor * corner[1]])  # fmt: skip
        if cone == "pyramidal":
            return float(np.max(np.abs(rotated).sum(axis=0)))
        return float(np.max(np.linalg.norm(rotated, axis=0)))

    assert worst(1.0) <= 1.0 + 1e-12
    if cone == "pyramidal":
        assert worst(np.sqrt(2.0) / 2 / k) > 1.0  # the former 1/√2 would leave MuJoCo's diamond


def test_contact_lock_carries_the_object_frame_contacts_along_the_reference_lift():
    """Locked at the first step both palms touch: later targets are the palms' poses at the lock,
    translated by the reference palms' midpoint displacement (the object kept level); before
    both touch the reference passes through."""
    from genhoi.tracking.whole_body.contact_lock import ContactLock

    model_spec = mujoco.MjSpec()
    body = model_spec.worldbody.add_body(name="object", pos=[0.5, 0.1, 0.8], quat=[np.cos(0.2), 0, 0, np.sin(0.2)])
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.2, 0.02])
    for name, y in (("left", 0.15), ("right", -0.15)):
        model_spec.worldbody.add_site(name=name, pos=[0.45, y, 0.77])
    model = model_spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    sites = np.array([0, 1])
    up = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    lock = ContactLock()
    reference = np.tile(np.eye(4), (2, 1, 1))
    reference[:, :3, 3] = [[0.44, 0.16, 0.76], [0.44, -0.14, 0.76]]
    one = GraspState(1, 2.0, 1.0, up, np.array([True, False]), mode=GraspMode.SUPPORT)
    np.testing.assert_array_equal(lock.targets(data, one, sites, reference), reference)
    both = GraspState(1, 2.0, 1.0, up, np.array([True, True]), mode=GraspMode.SUPPORT)
    at_lock = lock.targets(data, both, sites, reference)
    np.testing.assert_allclose(at_lock[:, :3, 3], data.site_xpos[sites], atol=1e-12)
    lifted = reference.copy()
    lifted[:, 2, 3] += 0.1
    lifted[0, 1, 3] += 0.05  # the reference's arms open: the midpoint moves 2.5 cm, the contacts stay put
    moved = lock.targets(data, both, sites, lifted)
    np.testing.assert_allclose(moved[:, :3, 3] - at_lock[:, :3, 3], [[0, 0.025, 0.1], [0, 0.025, 0.1]], atol=1e-12)
    np.testing.assert_allclose(moved[:, :3, :3], at_lock[:, :3, :3], atol=1e-12)


def test_contact_lock_withholds_the_lift_until_the_palms_carry_then_rises_at_the_lift_rate():
    """While the palms do not carry, the reference's upward displacement is withheld (the
    horizontal follows); once they carry the targets rise toward it by LIFT_RATE_M_S · dt per step,
    and sink back toward the grasp height at that rate when they stop carrying."""
    from genhoi.tracking.whole_body.contact_lock import LIFT_RATE_M_S, ContactLock

    lock = ContactLock()
    palms = np.tile(np.eye(4), (2, 1, 1))
    palms[:, :3, 3] = [[0.4, 0.15, 0.8], [0.4, -0.15, 0.8]]
    reference = palms.copy()
    lock.lock(np.eye(4), palms, reference)
    model_spec = mujoco.MjSpec()
    model_spec.worldbody.add_body(name="object").add_geom(size=[0.1, 0.1, 0.1])
    model = model_spec.compile()
    data = mujoco.MjData(model)
    grasp = GraspState(1, 2.0, 1.0, np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]]), np.ones(2, bool))
    lifted = reference.copy()
    lifted[:, :3, 3] += [0.02, 0.0, 0.1]
    held = lock.targets(data, grasp, np.array([0, 0]), lifted, carrying=False, dt=0.01)
    np.testing.assert_allclose(held[:, :3, 3] - palms[:, :3, 3], [[0.02, 0, 0], [0.02, 0, 0]], atol=1e-12)
    dt = 0.01
    for step in range(1, 4):
        rising = lock.targets(data, grasp, np.array([0, 0]), lifted, carrying=True, dt=dt)
        np.testing.assert_allclose(rising[:, 2, 3] - palms[:, 2, 3], step * LIFT_RATE_M_S * dt, atol=1e-12)
    for _ in range(100):
        rising = lock.targets(data, grasp, np.array([0, 0]), lifted, carrying=True, dt=dt)
    np.testing.assert_allclose(rising[:, :3, 3] - palms[:, :3, 3], [[0.02, 0, 0.1], [0.02, 0, 0.1]], atol=1e-12)
    # a palm that stops carrying (slid back onto the edge's side face): the targets go back down
    # toward the grasp height at the same rate, to tuck under again
    lowered = lock.targets(data, grasp, np.array([0, 0]), lifted, carrying=False, dt=dt)
    np.testing.assert_allclose(lowered[:, 2, 3] - palms[:, 2, 3], 0.1 - LIFT_RATE_M_S * dt, atol=1e-12)


def test_contact_lock_slides_a_palm_beside_its_edge_down_then_takes_the_slide_back_under_it():
    """A hooking palm flagged beside its edge has its target moved by SLIDE_RATE_M_S · dt per step
    down and SLIDE_IN_PER_DOWN of that in under the edge (the hook normal's horizontal direction,
    +y here), to at most MAX_SLIDE_M down, on top of the tuck; the side-face palm's target does not
    move; once not beside the edge the slide is taken back at SLIDE_RETURN_RATE_M_S · dt per step,
    to the locked contact + tuck."""
    from genhoi.tracking.whole_body.contact_lock import (
        MAX_SLIDE_M,
        SLIDE_IN_PER_DOWN,
        SLIDE_RATE_M_S,
        SLIDE_RETURN_RATE_M_S,
        TUCK_DOWN_M,
        TUCK_UNDER_M,
        ContactLock,
    )

    inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 1.0]]) / np.array([[1.0], [np.sqrt(2)]])
    lock = ContactLock()
    palms = np.tile(np.eye(4), (2, 1, 1))
    palms[:, :3, 3] = [[0.4, 0.11, 0.75], [0.4, -0.26, 0.43]]
    lock.lock(np.eye(4), palms, palms.copy(), inward)
    model_spec = mujoco.MjSpec()
    model_spec.worldbody.add_body(name="object").add_geom(size=[0.1, 0.1, 0.1])
    model = model_spec.compile()
    data = mujoco.MjData(model)
    grasp = GraspState(1, 3.0, 1.0, inward, np.ones(2, bool), mode=GraspMode.HOOK)
    tucked = palms[:, :3, 3] + [[0.0, 0.0, 0.0], [0.0, TUCK_UNDER_M, -TUCK_DOWN_M]]
    dt, beside, neither = 0.01, np.array([False, True]), np.zeros(2, dtype=bool)

    def moved(slide: float) -> np.ndarray:
        return tucked + [[0.0, 0.0, 0.0], [0.0, SLIDE_IN_PER_DOWN * slide, -slide]]

    for step in range(1, 6):
        targets = lock.targets(data, grasp, np.array([0, 0]), palms, carrying=False, dt=dt, beside_edge=beside)
        np.testing.assert_allclose(targets[:, :3, 3], moved(step * SLIDE_RATE_M_S * dt), atol=1e-12)
    for _ in range(int(2 * MAX_SLIDE_M / (SLIDE_RATE_M_S * dt))):
        targets = lock.targets(data, grasp, np.array([0, 0]), palms, carrying=False, dt=dt, beside_edge=beside)
    np.testing.assert_allclose(targets[:, :3, 3], moved(MAX_SLIDE_M), atol=1e-12)
    targets = lock.targets(data, grasp, np.array([0, 0]), palms, carrying=True, dt=dt, beside_edge=neither)
    np.testing.assert_allclose(targets[:, :3, 3], moved(MAX_SLIDE_M - SLIDE_RETURN_RATE_M_S * dt), atol=1e-12)
    for _ in range(int(2 * MAX_SLIDE_M / (SLIDE_RETURN_RATE_M_S * dt))):
        targets = lock.targets(data, grasp, np.array([0, 0]), palms, carrying=True, dt=dt, beside_edge=neither)
    np.testing.assert_allclose(targets[:, :3, 3], tucked, atol=1e-12)


def test_grasp_mode_selection_is_configurable_as_a_plain_value():
    from genhoi.tracking.whole_body.controller import GraspModeSelection, WholeBodyController

    controller = WholeBodyController(grasp_modes="squeeze-only")
    assert controller.grasp_modes is GraspModeSelection.SQUEEZE_ONLY
    assert controller.config()["grasp_modes"] == "squeeze-only"
    assert WholeBodyController().grasp_modes is GraspModeSelection.BY_NORMALS  # default: measured better on Table II
    with pytest.raises(ValueError):
        WholeBodyController(grasp_modes="grip")


def test_support_palms_engage_only_near_their_planned_contacts():
    """A palm counts as carrying only within ``engage_distance_m`` of its planned contact across the
    contact normal, in the object's current frame: closed-form geometry of an object turned 90° about z."""
    from types import SimpleNamespace

    from genhoi.tracking.whole_body.controller import WholeBodyController

    controller = WholeBodyController(engage_distance_m=0.10)
    assert controller.config()["engage_distance_m"] == 0.10
    points = np.array([[0.065, 0.16, 0.07], [0.065, -0.16, 0.07]])  # object frame
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])  # palms up under a top
    controller._contacts_object = (points, normals)
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # object yawed +90°
    position = np.array([1.0, 2.0, 0.5])
    world = points @ rotation.T + position
    # left: 0.2 m below its contact (along the normal: still near); right: 0.11 m short along the object's x
    palms = world + np.array([[0.0, 0.0, -0.2], rotation @ np.array([-0.11, 0.0, 0.0])])
    data = SimpleNamespace(xmat=np.tile(rotation.reshape(9), (2, 1)), xpos=np.tile(position, (2, 1)), site_xpos=palms)
    bindings = SimpleNamespace(object_body=1, hand_sites=np.array([0, 1]))
    assert controller._near_contacts(data, bindings).tolist() == [True, False]
    palms[1] = world[1] + rotation @ np.array([-0.09, 0.0, 0.0])
    assert controller._near_contacts(data, bindings).tolist() == [True, True]
    with pytest.raises(ValueError):
        WholeBodyController(engage_distance_m=0.0)
