"""The stance whole-body controller (issue 11 items 3, 4a): its QP dynamics against MuJoCo's
``mj_inverse``, and short torque-only rollouts on the vendored G1 (standing with a 5 kg box
squeezed between the palms; a squat with a reach), each watched by a per-step honesty hook."""

from __future__ import annotations

import genhoi
import mujoco
import numpy as np
import pytest
from genhoi.errors import ShapeError
from genhoi.tracking import SceneBindings, prepare_model
from genhoi.tracking.bindings import lowest_point_height
from genhoi.tracking.policy import G1_POLICY_DEFAULT_ANGLES, _robot_collision_geoms
from genhoi.tracking.whole_body import (
    GraspState,
    QpsolversBackend,
    StanceController,
    StanceTarget,
    read_hand_contacts,
)
from genhoi.tracking.whole_body.qp import QpStatus
from tracking_scene import solve_hands

TIMESTEP = 0.005
BOX_HALF = np.array([0.10, 0.12, 0.10])  # m; the palms squeeze the ±y faces
BOX_MASS = 5.0  # kg
BOX_FRICTION = 1.0
PALM_DEPTH = 0.003  # the palms start this far inside the box faces (m): touching from the start
HOLD_AHEAD, HOLD_HEIGHT = 0.33, 0.95  # box centre (m, world, before the robot is lowered onto the floor)


@pytest.fixture(scope="module")
def robot():
    return genhoi.Robot.g1()


def _scene(spec, box_mass: float | None, box_center=(0.0, 0.0, 0.0)) -> mujoco.MjModel:
    model_spec = mujoco.MjSpec.from_file(str(spec.mjcf_path))
    world = model_spec.worldbody
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[10, 10, 0.1])
    if box_mass is not None:
        body = world.add_body(name="object", pos=list(box_center))
        body.add_freejoint(name="object_free")
        body.add_geom(
            name="object_geom",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=BOX_HALF.tolist(),
            mass=box_mass,
            friction=[BOX_FRICTION, 0.02, 0.0001],
        )
    return prepare_model(model_spec.compile(), TIMESTEP)


def _standing_qpos(robot, hand_targets=None) -> np.ndarray:
    """Legs at the walking policy's default (its standing pose at the handover), arms from IK
    when palm-contact ``hand_targets (2, 3)`` are given (world, before lowering onto the floor:
    pelvis at the origin's standing height)."""
    qpos = robot.default_qpos()
    qpos[7:] = G1_POLICY_DEFAULT_ANGLES
    if hand_targets is not None:
        qpos = solve_hands(robot, qpos, np.asarray(hand_targets), iterations=100)
    return qpos


def _place(model, bindings, qpos, object_qpos=None) -> mujoco.MjData:
    """``data`` with the robot at ``qpos`` lowered onto the floor (and the object lowered with it)."""
    data = mujoco.MjData(model)
    data.qpos[bindings.robot_qpos] = qpos
    if object_qpos is not None:
        data.qpos[bindings.object_qpos] = object_qpos
    mujoco.mj_kinematics(model, data)
    drop = lowest_point_height(model, data, _robot_collision_geoms(model, bindings.root_body)) - 0.0005
    data.qpos[bindings.root_qpos[2]] -= drop
    if object_qpos is not None:
        data.qpos[bindings.object_qpos[2]] -= drop
    mujoco.mj_forward(model, data)
    return data


class HonestyHook:
    """Per physics step: the controller leaves qpos/qvel untouched, nothing is applied through
    ``qfrc_applied``/``xfrc_applied``, ``ctrl`` is inside ``ctrlrange``, and the controller acts on
    the physics only through ``ctrl``: a copy of the state taken *before* the controller ran,
    given the same ``ctrl`` and stepped by MuJoCo, lands on exactly the same qpos and qvel."""

    def __init__(self, model):
        self.model = model
        self.shadow = mujoco.MjData(model)
        self.steps = 0

    def before_control(self, data):
        self._qpos, self._qvel = data.qpos.copy(), data.qvel.copy()
        mujoco.mj_copyData(self.shadow, self.model, data)

    def after_control(self, data):
        np.testing.assert_array_equal(data.qpos, self._qpos)
        np.testing.assert_array_equal(data.qvel, self._qvel)
        assert not np.any(data.qfrc_applied) and not np.any(data.xfrc_applied)
        low, high = self.model.actuator_ctrlrange.T
        assert np.all(data.ctrl >= low) and np.all(data.ctrl <= high)
        self.shadow.ctrl[:] = data.ctrl
        mujoco.mj_step(self.model, self.shadow)

    def after_step(self, data):
        np.testing.assert_array_equal(data.qpos, self.shadow.qpos)
        np.testing.assert_array_equal(data.qvel, self.shadow.qvel)
        self.steps += 1


def _rollout(model, bindings, data, controller, target_at, seconds, hook, on_step=None):
    """Runs ``seconds`` of physics; ``target_at(t, data)`` gives the :class:`StanceTarget`."""
    saturated_steps = 0
    failed = 0
    for step in range(round(seconds / model.opt.timestep)):
        hook.before_control(data)
        torque = controller.torques(data, target_at(step * model.opt.timestep, data))
        data.ctrl[bindings.actuator] = torque
        hook.after_control(data)
        mujoco.mj_step(model, data)
        hook.after_step(data)
        info = controller.last_solve
        saturated_steps += bool(info.saturated.any())
        failed += info.status is QpStatus.FAILED
        if on_step is not None:
            on_step(data, info)
    return saturated_steps, failed


def _upright(data, bindings) -> float:
    """Pelvis z-axis · world z."""
    return float(data.xmat[bindings.root_body].reshape(3, 3)[2, 2])


def test_qp_dynamics_match_mj_inverse(robot):
    """For the q̈ and foot forces the QP returns (a perturbed, moving robot), MuJoCo's inverse
    dynamics without constraints gives ``qfrc_inverse = M q̈ + bias``; minus the foot forces mapped
    by MuJoCo (``mj_applyFT`` at each corner) it must be zero on the floating base and the QP's
    torque on the joints. The free object's dofs sit after the robot's and are left out."""
    spec = robot.spec
    model = _scene(spec, box_mass=2.0, box_center=(1.0, 1.0, 0.5))
    bindings = SceneBindings.of(model, spec)
    rng = np.random.default_rng(7)
    qpos = _standing_qpos(robot)
    qpos[7:] += rng.uniform(-0.05, 0.05, 29)
    data = _place(model, bindings, qpos, np.array([1.0, 1.0, 0.5, 1.0, 0.0, 0.0, 0.0]))
    controller = StanceController(model, bindings, spec, backend=QpsolversBackend("daqp"))
    controller.reset(data)
    data.qvel[bindings.joint_dof] = rng.normal(0.0, 0.3, 29)
    data.qvel[bindings.root_dof] = rng.normal(0.0, 0.05, 6)
    hands = np.tile(np.eye(4), (2, 1, 1))
    hands[:, :3, 3] = data.site_xpos[bindings.hand_sites] + [0.05, 0.0, 0.03]
    target = StanceTarget(qpos + rng.normal(0, 0.02, 36) * np.r_[np.zeros(7), np.ones(29)], np.zeros(35), hands)
    target.qpos[3:7] = qpos[3:7]
    torque = controller.torques(data, target)
    info = controller.last_solve
    assert info.status is QpStatus.SOLVED
    assert np.abs(info.contact_forces[:, 2]).sum() > 0.5 * bindings.robot_mass * 9.81

    free = model.opt.disableflags | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    inverse_model = _scene(spec, box_mass=2.0, box_center=(1.0, 1.0, 0.5))
    inverse_model.opt.disableflags = free
    inverse = mujoco.MjData(inverse_model)
    inverse.qpos[:] = data.qpos
    inverse.qvel[:] = data.qvel
    dofs = np.concatenate([bindings.root_dof, bindings.joint_dof])
    inverse.qacc[:] = 0.0
    inverse.qacc[dofs] = info.acceleration
    mujoco.mj_inverse(inverse_model, inverse)

    contact = np.zeros(model.nv)
    for side, body in enumerate(controller.feet.bodies):
        rotation = data.xmat[body].reshape(3, 3)
        for corner, force in zip(controller.feet.corners[side], info.contact_forces[4 * side : 4 * side + 4]):
            point = data.xpos[body] + rotation @ corner
            mujoco.mj_applyFT(model, data, force, np.zeros(3), point, int(body), contact)
    residual = inverse.qfrc_inverse[dofs] - contact[dofs]
    scale = np.abs(inverse.qfrc_inverse[dofs]).max()
    assert scale > 10.0
    np.testing.assert_allclose(residual[:6], 0.0, atol=1e-8)
    np.testing.assert_allclose(residual[6:], info.torque, atol=1e-8)
    np.testing.assert_array_equal(torque, np.clip(info.torque, bindings.ctrl_low, bindings.ctrl_high))


def test_gains_round_trip_as_plain_values_and_reject_bad_values():
    from dataclasses import asdict

    from genhoi.errors import InvalidInputError
    from genhoi.tracking.whole_body import StanceGains

    gains = StanceGains(com_kp=30.0)
    assert StanceGains(**asdict(gains)) == gains
    with pytest.raises(InvalidInputError, match="com_kd"):
        StanceGains(com_kd=-1.0)
    with pytest.raises(InvalidInputError, match="friction_margin"):
        StanceGains(friction_margin=1.5)


def test_stance_target_shapes_are_checked(robot):
    spec = robot.spec
    model = _scene(spec, box_mass=None)
    bindings = SceneBindings.of(model, spec)
    data = _place(model, bindings, _standing_qpos(robot))
    controller = StanceController(model, bindings, spec)
    with pytest.raises(ShapeError, match="target.qpos"):
        controller.torques(data, StanceTarget(np.zeros(30), np.zeros(35)))
    with pytest.raises(ShapeError, match="hand_poses"):
        controller.torques(data, StanceTarget(np.zeros(36), np.zeros(35), np.zeros((2, 3))))


def test_stands_10_s_holding_a_5_kg_box_between_the_palms(robot):
    """Arms raised forward, a free 5 kg box (no weld, no support) started between the palms: the
    controller squeezes it (normal force from mass and friction, corrected by the contact force
    read back) and the robot stands for 10 s without falling or dropping it."""
    spec = robot.spec
    palms = np.array(
        [[HOLD_AHEAD, BOX_HALF[1] - PALM_DEPTH, HOLD_HEIGHT], [HOLD_AHEAD, -BOX_HALF[1] + PALM_DEPTH, HOLD_HEIGHT]]
    )
    qpos = _standing_qpos(robot, palms)
    box = np.array([HOLD_AHEAD, 0.0, HOLD_HEIGHT, 1.0, 0.0, 0.0, 0.0])
    model = _scene(spec, box_mass=BOX_MASS)
    bindings = SceneBindings.of(model, spec)
    data = _place(model, bindings, qpos, box)
    box_start = data.qpos[bindings.object_qpos[:3]].copy()
    controller = StanceController(model, bindings, spec)
    controller.reset(data)
    hands = np.tile(np.eye(4), (2, 1, 1))
    hands[:, :3, :3] = data.site_xmat[bindings.hand_sites].reshape(2, 3, 3)
    hands[:, :3, 3] = data.site_xpos[bindings.hand_sites]
    reference = data.qpos[bindings.robot_qpos].copy()
    inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    hook = HonestyHook(model)
    lowest = {"box": 0.0, "upright": 1.0, "normal": []}

    def target_at(time, data):
        reading = read_hand_contacts(model, data, bindings.hand_bodies, bindings.object_body)
        grasp = GraspState(bindings.object_body, BOX_MASS, BOX_FRICTION, inward, reading.touching, weight_share=1.0)
        return StanceTarget(reference, np.zeros(35), hands, grasp)

    def on_step(data, info):
        lowest["box"] = min(lowest["box"], data.qpos[bindings.object_qpos[2]] - box_start[2])
        lowest["upright"] = min(lowest["upright"], _upright(data, bindings))
        lowest["normal"].append(info.hand_reading.force_on_hand.copy())

    saturated, failed = _rollout(model, bindings, data, controller, target_at, 10.0, hook, on_step)
    print(
        f"box hold: saturated steps {saturated}/{hook.steps}, QP failures {failed}, box lowest {lowest['box']:+.3f} m"
    )
    assert hook.steps == 2000 and failed == 0
    assert lowest["upright"] > 0.95  # never tilted by more than ~18°
    assert data.qpos[bindings.root_qpos[2]] > reference[2] - 0.05
    # the box is still between the palms, held: both hands touch it and it hangs at most 8 cm lower
    reading = read_hand_contacts(model, data, bindings.hand_bodies, bindings.object_body)
    assert reading.touching.all()
    assert lowest["box"] > -0.08
    assert abs(data.qpos[bindings.object_qpos[2]] - box_start[2]) < 0.05
    # the squeeze read back over the last second matches the friction-limited need with margin:
    # the measured normal force (MuJoCo's contact force) is above m g / (2 μ) and not crushing
    last = np.array(lowest["normal"][-200:])
    normal = np.einsum("tsi,si->ts", last, -inward)
    need = BOX_MASS * 9.81 / (2 * BOX_FRICTION)
    assert np.all(normal > need) and np.all(normal < 4 * need)
    # and the box hangs in the palms: the hands' contact forces carry its whole weight
    np.testing.assert_allclose(last[:, :, 2].sum(axis=1).mean(), -BOX_MASS * 9.81, rtol=0.03)


SQUAT_BEND = 0.35  # rad: hip pitch −a, knee +2a, ankle pitch −a (feet stay flat)
REACH_AHEAD = 0.35  # m: palm targets this far ahead of the feet centre (~0.39 m ahead of the pelvis)
REACH_DROP = 0.10  # m: and this much lower than at the start


def test_squat_and_reach_without_a_fall(robot):
    """Over 2 s the posture reference squats (knees bent by 0.7 rad) while the palm targets move
    0.2 m forward to 0.35 m ahead of the feet centre and 0.1 m down; held for 1 s more. The pelvis
    drops more than 10 cm, the palms reach their targets within 5 cm, the robot stays upright."""
    spec = robot.spec
    model = _scene(spec, box_mass=None)
    bindings = SceneBindings.of(model, spec)
    data = _place(model, bindings, _standing_qpos(robot))
    controller = StanceController(model, bindings, spec)
    controller.reset(data)
    start = data.qpos[bindings.robot_qpos].copy()
    palms = data.site_xpos[bindings.hand_sites].copy()
    goal = palms.copy()
    goal[:, 0] = controller.support_center[0] + REACH_AHEAD
    goal[:, 2] -= REACH_DROP
    rotations = data.site_xmat[bindings.hand_sites].reshape(2, 3, 3).copy()

    def target_at(time, data):
        s = np.clip(time / 2.0, 0.0, 1.0)
        s = s * s * (3 - 2 * s)
        qpos = start.copy()
        for hip in (7, 13):  # left, right hip pitch in qpos
            qpos[hip] -= SQUAT_BEND * s
            qpos[hip + 3] += 2 * SQUAT_BEND * s
            qpos[hip + 4] -= SQUAT_BEND * s
        hands = np.tile(np.eye(4), (2, 1, 1))
        hands[:, :3, :3] = rotations
        hands[:, :3, 3] = palms + s * (goal - palms)
        return StanceTarget(qpos, np.zeros(35), hands)

    hook = HonestyHook(model)
    worst = {"upright": 1.0}

    def on_step(data, info):
        worst["upright"] = min(worst["upright"], _upright(data, bindings))

    saturated, failed = _rollout(model, bindings, data, controller, target_at, 3.0, hook, on_step)
    drop = start[2] - data.qpos[bindings.root_qpos[2]]
    error = np.linalg.norm(goal - data.site_xpos[bindings.hand_sites], axis=1)
    print(f"squat+reach: saturated steps {saturated}/{hook.steps}, pelvis drop {drop:.3f} m, palm errors {error}")
    assert failed == 0
    assert worst["upright"] > 0.95
    assert drop > 0.10
    assert np.all(error < 0.05)
    # standing still at the end: the centre of mass is over the support, between the feet
    com = data.subtree_com[bindings.root_body]
    corners = np.einsum("fij,fkj->fki", data.xmat[controller.feet.bodies].reshape(2, 3, 3), controller.feet.corners)
    corners = corners + data.xpos[controller.feet.bodies][:, None]
    low, high = corners.reshape(-1, 3)[:, :2].min(axis=0), corners.reshape(-1, 3)[:, :2].max(axis=0)
    assert np.all(com[:2] > low) and np.all(com[:2] < high)
    assert np.linalg.norm(data.qvel[bindings.root_dof[:3]]) < 0.05


LIFT_MASS = 5.0  # kg


def _squeeze_targets(model, bindings, robot, reference, data, mass):
    """``target_at(time, data)``: the reference's step at ``time`` with the legs held where ``data`` has them, the
    palms on the reference's hand poses, squeezing the object of ``mass`` (kg) along ±y (the contacts read from
    MuJoCo)."""
    legs = data.qpos[bindings.joint_qpos[:12]].copy()
    hand_poses = robot.hand_poses(reference.qpos)
    inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])

    def target_at(time, data):
        step = round(time / TIMESTEP)
        target = reference.qpos[step].copy()
        target[7:19] = legs
        reading = read_hand_contacts(model, data, bindings.hand_bodies, bindings.object_body)
        grasp = GraspState(bindings.object_body, mass, 1.0, inward, reading.touching)
        return StanceTarget(target, np.zeros(35), hand_poses[step], grasp)

    return target_at


def test_squeezes_lifts_and_holds_a_box_from_its_support(robot):
    """The scripted squeeze-and-lift of ``tracking_scene`` (box 0.26 × 0.23 × 0.42 m on a support
    0.4 m ahead, made 5 kg; palms approach 0–1.5 s, lift 0.10 m 1.5–2.5 s, hold to 4 s) on the
    stance controller, the weight share estimated from the contact forces read back (the box
    starts on its support): it is lifted more than 6 cm and still held at the end."""
    import tracking_scene
    from genhoi.tracking.reference import SampledReference

    spec = robot.spec
    scene = tracking_scene.build_scene()
    box = mujoco.mj_name2id(scene, mujoco.mjtObj.mjOBJ_BODY, "object")
    scale = LIFT_MASS / scene.body_mass[box]
    scene.body_mass[box] *= scale
    scene.body_inertia[box] *= scale
    model = prepare_model(scene, TIMESTEP)
    bindings = SceneBindings.of(model, spec)
    trajectory, _ = tracking_scene.grasp_trajectory(robot)
    seconds = trajectory.duration + 1.0
    reference = SampledReference.of(trajectory, TIMESTEP, round(seconds / TIMESTEP) + 2)
    qpos = _standing_qpos(robot)
    qpos[7 + 12 :] = reference.qpos[0, 7 + 12 :]  # waist and arms from the reference
    data = _place(model, bindings, qpos, np.r_[tracking_scene.BOX_CENTER, 1.0, 0.0, 0.0, 0.0])
    controller = StanceController(model, bindings, spec)
    controller.reset(data)
    target_at = _squeeze_targets(model, bindings, robot, reference, data, LIFT_MASS)
    box_start = data.qpos[bindings.object_qpos[2]]

    hook = HonestyHook(model)
    worst = {"upright": 1.0}

    def on_step(data, info):
        worst["upright"] = min(worst["upright"], _upright(data, bindings))

    saturated, failed = _rollout(model, bindings, data, controller, target_at, seconds, hook, on_step)
    lifted = data.qpos[bindings.object_qpos[2]] - box_start
    reading = read_hand_contacts(model, data, bindings.hand_bodies, bindings.object_body)
    print(f"lift {LIFT_MASS:.0f} kg: saturated steps {saturated}/{hook.steps}, lifted {lifted:.3f} m")
    assert failed == 0
    assert worst["upright"] > 0.95
    assert lifted > 0.06
    assert reading.touching.all()
    assert not np.any(data.contact.geom[: data.ncon] == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "support"))


def test_grasp_regulator_sizes_the_squeeze_and_holds_through_a_contact_flicker():
    from genhoi.tracking.whole_body import GraspForceGains, GraspForceRegulator, HandContactReading

    gains = GraspForceGains(safety_factor=1.5, min_normal_n=8.0, max_normal_n=120.0, onset_s=0.0, contact_hold_s=0.1)
    regulator = GraspForceRegulator(gains)
    inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    grasp = GraspState(3, 4.0, 0.8, inward * 2.0, np.array([True, True]))  # normals are normalised
    np.testing.assert_allclose(grasp.inward_normals, inward)
    # N = 1.5 · m g / (2 μ), clipped to [min, max]
    assert regulator.desired_normal(grasp) == pytest.approx(1.5 * 4.0 * 9.81 / 1.6)
    assert regulator.desired_normal(GraspState(3, 0.1, 0.8, inward, np.ones(2, bool))) == 8.0
    assert regulator.desired_normal(GraspState(3, 100.0, 0.8, inward, np.ones(2, bool))) == 120.0
    # the measured squeeze (object pushing the palm outward, −n) at its target: no correction
    desired = regulator.desired_normal(grasp)
    reading = HandContactReading(np.ones(2, bool), -desired * inward, np.ones(2, int))
    plan = regulator.update(regulator.hold(grasp, 0.005), reading, 0.005)
    np.testing.assert_allclose(plan.normal_target, desired)
    np.testing.assert_allclose(regulator.normal_measured, desired)
    # contacts gone for 0.05 s: still squeezing; after 0.1 s: released
    lost = HandContactReading(np.zeros(2, bool), np.zeros((2, 3)), np.zeros(2, int))
    for _ in range(10):
        held = regulator.hold(None, 0.005)
        plan = regulator.update(held, lost, 0.005)
    assert held is not None and held.touching.all() and np.all(plan.normal_target > desired)
    for _ in range(11):
        held = regulator.hold(None, 0.005)
    assert held is None
    with pytest.raises(ShapeError, match="inward_normals"):
        GraspState(3, 1.0, 1.0, np.zeros(3), np.ones(2, bool))


def _off_centre_lift(robot, torsional_friction_m):
    """The scripted squeeze-and-lift of ``tracking_scene``'s 2 kg box gripped at its centre's height
    :data:`OFF_CENTRE_M` behind its centre (toward the robot), the stance's regulator with the palms'
    torsional friction ``torsional_friction_m`` (``None``: the squeeze sized for the weight by friction
    alone, no moment fed forward); returns the box's largest tilt (deg) while lifted and its rise (m)."""
    import tracking_scene
    from genhoi.tracking.reference import SampledReference

    spec = robot.spec
    model = prepare_model(tracking_scene.build_scene(), TIMESTEP)
    bindings = SceneBindings.of(model, spec)
    centre = tracking_scene.BOX_CENTER
    half = tracking_scene.BOX_HALF_SIZE
    points = np.array([[centre[0] - OFF_CENTRE_M, half[1], centre[2]], [centre[0] - OFF_CENTRE_M, -half[1], centre[2]]])
    trajectory, _ = tracking_scene.squeeze_lift_trajectory(robot, points, np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]))
    seconds = trajectory.duration + 1.0
    reference = SampledReference.of(trajectory, TIMESTEP, round(seconds / TIMESTEP) + 2)
    qpos = _standing_qpos(robot)
    qpos[7 + 12 :] = reference.qpos[0, 7 + 12 :]
    data = _place(model, bindings, qpos, np.r_[centre, 1.0, 0.0, 0.0, 0.0])
    controller = StanceController(model, bindings, spec)
    controller.regulator.torsional_friction_m = torsional_friction_m
    controller.reset(data)
    target_at = _squeeze_targets(model, bindings, robot, reference, data, float(model.body_mass[bindings.object_body]))
    start = data.qpos[bindings.object_qpos[2]]

    tilt = {"deg": 0.0}

    def on_step(data, info):
        if data.qpos[bindings.object_qpos[2]] - start > 0.01:  # lifted off its support
            up = data.xmat[bindings.object_body].reshape(3, 3)[2, 2]  # box z-axis · world z
            tilt["deg"] = max(tilt["deg"], float(np.degrees(np.arccos(np.clip(up, -1.0, 1.0)))))

    _, failed = _rollout(model, bindings, data, controller, target_at, seconds, HonestyHook(model), on_step)
    assert failed == 0
    return tilt["deg"], float(data.qpos[bindings.object_qpos[2]] - start)


OFF_CENTRE_M = 0.045  # the box at azimuth 150°: palms 4-5 cm behind its centre


def test_squeeze_off_the_centre_lifts_the_box_level_with_the_torsion(robot):
    """Palms 4.5 cm behind the box's centre at its height: the weight's moment about the squeeze axis
    (2 kg · g · 0.045 m = 0.88 N·m) is the palms' to hold by torsion. With the palms' torsional friction
    (read from the model: the G1's 0.05 m) the squeeze is sized for it and the moment fed forward: the box
    comes up within a few degrees of level; without, the same lift pivots it about the squeeze axis."""
    from genhoi.tracking.whole_body.stance import palm_torsional_friction

    model = _scene(robot.spec, None)
    torsion = palm_torsional_friction(model, SceneBindings.of(model, robot.spec).hand_bodies)
    assert torsion == pytest.approx(0.05)
    level, rise = _off_centre_lift(robot, torsion)
    tilted, _ = _off_centre_lift(robot, None)
    print(f"off-centre squeeze: tilt {level:.1f} deg (rise {rise:.3f} m) with the torsion, {tilted:.1f} deg without")
    assert rise > 0.06
    # measured: 8.3° with the torsion, 31.6° without (0.005 s, proxsuite)
    assert level < 12.0
    assert tilted > level + 15.0


def test_squeeze_torsion_balances_the_weights_moment_about_the_contacts_line():
    """:func:`squeeze_torsion` against statics: with the palms' pure moments (minus it, each) and their
    point forces carrying half the weight each, the object's moments about its centre have no part along
    the contacts' line (what point contacts cannot make); the closed form ``W d / 2`` for a centre ``d``
    beside the line horizontally; zero with the centre on the line."""
    from genhoi.tracking.whole_body.grasp import squeeze_torsion

    rng = np.random.default_rng(7)
    weight = 2.0 * 9.81
    for _ in range(20):
        points = rng.uniform(-0.3, 0.3, (2, 3)) + [0.5, 0.0, 0.4]
        center = rng.uniform(-0.1, 0.1, 3) + points.mean(axis=0)
        torque = squeeze_torsion(points, center, weight)
        lift = np.array([0.0, 0.0, weight / 2])
        on_object = sum(np.cross(point - center, lift) for point in points) - 2.0 * torque
        axis = (points[1] - points[0]) / np.linalg.norm(points[1] - points[0])
        assert abs(on_object @ axis) < 1e-9
        np.testing.assert_allclose(np.cross(torque, axis), 0.0, atol=1e-12)  # along the line
    points = np.array([[0.40, 0.13, 0.3], [0.40, -0.13, 0.3]])
    np.testing.assert_allclose(squeeze_torsion(points, [0.445, 0.0, 0.3], weight), [0.0, weight * 0.045 / 2, 0.0])
    np.testing.assert_allclose(squeeze_torsion(points, [0.40, 0.05, 0.1], weight), 0.0, atol=1e-12)


def test_squeeze_is_sized_for_the_torsion_in_the_elliptic_cone_and_feeds_its_carried_share_forward():
    """With the palms' torsional friction ``μ_t`` the squeeze target is ``safety · √((m g / 2 μ)² +
    (τ / μ_t)²)`` from the first touch (the object still on its support), the moment fed forward on each
    palm is ``τ`` times the palm's measured share of the weight (none while resting, all when it carries
    m g / 2), and the squeeze's lower bound covers the torsion too."""
    from genhoi.tracking.whole_body import GraspForceGains, GraspForceRegulator, HandContactReading
    from genhoi.tracking.whole_body.grasp import squeeze_torsion

    gains = GraspForceGains(onset_s=0.0, integral_gain=0.0, tangential_filter_s=0.0)
    regulator = GraspForceRegulator(gains, torsional_friction_m=0.05)
    mass, friction = 2.0, 1.0
    inward = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    grasp = GraspState(3, mass, friction, inward, np.ones(2, bool))
    points = np.array([[0.40, 0.13, 0.3], [0.40, -0.13, 0.3]])
    center = np.array([0.445, 0.0, 0.3])
    weight = mass * 9.81
    tau = weight * 0.045 / 2
    expected = 1.5 * np.hypot(weight / (2 * friction), tau / 0.05)
    resting = HandContactReading(np.ones(2, bool), -expected * inward, np.ones(2, int))
    plan = regulator.update(grasp, resting, 0.005, points, center)
    np.testing.assert_allclose(plan.normal_target, expected)
    np.testing.assert_allclose(plan.moment, 0.0)
    carrying = HandContactReading(np.ones(2, bool), -expected * inward + [0.0, 0.0, -weight / 2], np.ones(2, int))
    plan = regulator.update(grasp, carrying, 0.005, points, center)
    np.testing.assert_allclose(plan.moment, [squeeze_torsion(points, center, weight)] * 2)
    np.testing.assert_allclose(plan.normal_low, 1.5 * np.hypot(weight / 2, tau / 0.05))
    # without the torsional friction: the weight by friction alone, no moment
    plain = GraspForceRegulator(gains).update(grasp, carrying, 0.005, points, center)
    np.testing.assert_allclose(plain.normal_target, 1.5 * weight / 2)
    np.testing.assert_allclose(plain.moment, 0.0)
