"""The ``whole_body`` controller (issue 11): the walk on a progress clock, the handover to the
stance controller and a torque-only lift, each rollout watched by a per-step honesty hook
(nothing in ``qfrc_applied``/``xfrc_applied``, ``ctrl`` inside ``ctrlrange``, the state changed
only by MuJoCo's integration, the model untouched)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import genhoi
from genhoi import metrics
from genhoi.errors import InvalidInputError, ShapeError
from genhoi.tracking import Rollout, get_controller
from genhoi.tracking.policy import G1_POLICY_DEFAULT_ANGLES
from genhoi.tracking.task import TrackingTask
from genhoi.tracking.whole_body import (
    HandoverDetector,
    HandoverGains,
    ReferenceClock,
    WalkGains,
    reference_squat_onset,
    reference_stop_time,
)

from tracking_scene import build_scene

ARMS_FORWARD = np.array([-0.69, 0.06, 0.14, 0.62, -0.02, 0.05, 0.03, -0.69, -0.06, -0.14, 0.62, 0.02, 0.05, -0.03])


@pytest.fixture(scope="module")
def robot():
    return genhoi.Robot.g1()


class HonestyHook:
    """Wraps ``mujoco.mj_step``: before every physics step checks that no external force is
    applied, that ``ctrl`` is inside ``ctrlrange``, that ``qpos``/``qvel`` are exactly what the
    previous step left (nobody wrote them in between) and that gravity, masses, friction and
    equality constraints are as the model had them at the first step."""

    def __init__(self, monkeypatch):
        self.original = mujoco.mj_step
        self.steps = 0
        self.last: tuple[np.ndarray, np.ndarray] | None = None
        self.model_facts = None
        monkeypatch.setattr(mujoco, "mj_step", self)

    def __call__(self, model, data, *args):
        facts = (model.opt.gravity.copy(), model.body_mass.copy(), model.geom_friction.copy(), model.neq)
        if self.model_facts is None:
            self.model_facts = facts
        for before, now in zip(self.model_facts[:3], facts[:3]):
            np.testing.assert_array_equal(before, now)
        assert facts[3] == self.model_facts[3] and (model.neq == 0 or not data.eq_active.any())
        assert not data.qfrc_applied.any() and not data.xfrc_applied.any()
        limited = model.actuator_ctrllimited.astype(bool)
        low, high = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
        ctrl = data.ctrl[limited]
        assert np.all(ctrl >= low[limited] - 1e-12) and np.all(ctrl <= high[limited] + 1e-12)
        if self.last is not None:
            np.testing.assert_array_equal(data.qpos, self.last[0])
            np.testing.assert_array_equal(data.qvel, self.last[1])
        self.original(model, data, *args)
        self.last = (data.qpos.copy(), data.qvel.copy())
        self.steps += 1


def walk_and_squat(robot, distance=0.6, walk_s=1.5, squat_m=0.08, fps=30.0) -> genhoi.Trajectory:
    """Stand 0.3 s, walk ``distance`` m along +x (quintic over ``walk_s``), then lower the pelvis by
    ``squat_m`` with the knees bent and the arms raised forward over 1 s, hold 0.5 s."""
    total = 0.3 + walk_s + 1.5
    times = np.arange(int(total * fps) + 1) / fps
    s = np.clip((times - 0.3) / walk_s, 0.0, 1.0)
    s = s**3 * (10 - 15 * s + 6 * s * s)
    u = np.clip((times - 0.3 - walk_s) / 1.0, 0.0, 1.0)
    u = u**3 * (10 - 15 * u + 6 * u * u)
    qpos = np.tile(robot.default_qpos(), (len(times), 1))
    qpos[:, 0] = distance * s
    qpos[:, 2] = robot.spec.standing_height - squat_m * u
    joints = np.tile(G1_POLICY_DEFAULT_ANGLES, (len(times), 1))
    for leg in (0, 6):  # hip pitch, knee, ankle pitch of a squat
        joints[:, leg + 0] += -0.35 * u
        joints[:, leg + 3] += 0.7 * u
        joints[:, leg + 4] += -0.35 * u
    joints[:, 15:] += u[:, None] * (ARMS_FORWARD - G1_POLICY_DEFAULT_ANGLES[15:])
    qpos[:, 7:] = joints
    return genhoi.Trajectory(qpos, fps=fps)


@pytest.fixture(scope="module")
def walk_rollout(robot):
    patch = pytest.MonkeyPatch()
    try:
        hook = HonestyHook(patch)
        trajectory = walk_and_squat(robot)
        rollout = get_controller("whole_body").run(build_scene(with_object=False), trajectory, 0.0, seed=2)
    finally:
        patch.undo()
    return rollout, trajectory, hook


def test_whole_body_acts_only_through_its_motors(walk_rollout):
    rollout, _, hook = walk_rollout
    # every physics step went through the hook (records at 100 Hz, physics at 200 Hz)
    assert hook.steps >= 2 * (len(rollout.times) - 1) - 2
    assert rollout.controller == "whole_body" and rollout.timestep == 0.005


def test_walk_arrives_and_hands_over_without_a_fall(walk_rollout, robot):
    rollout, trajectory, _ = walk_rollout
    assert not rollout.fell and rollout.handover_time is not None
    assert rollout.arrival_root_error_m < 0.10
    at_handover = np.searchsorted(rollout.times, rollout.handover_time)
    assert abs(rollout.qpos[at_handover, 0] - trajectory.qpos[-1, 0]) < 0.10  # it walked the 0.6 m
    # the reference ran on a clock no faster than real time and reached its end
    clock = rollout.reference_times
    assert np.all(np.diff(clock) >= -1e-12) and np.all(clock <= rollout.times + 1e-9)
    assert clock[-1] >= trajectory.duration + 2.0 - 0.01
    # the stance part was executed after the handover: the pelvis went down by the squat
    after = rollout.times > rollout.handover_time + 1.0
    standing = rollout.qpos[rollout.times < rollout.handover_time, 2][-1]
    assert standing - rollout.qpos[after, 2].min() > 0.04
    assert 0.0 <= rollout.torque_saturation < 0.05 and not rollout.resolve_ran


def test_whole_body_rollout_round_trips(walk_rollout, tmp_path):
    rollout, _, _ = walk_rollout
    loaded = Rollout.load(rollout.save(tmp_path / "rollout.npz"))
    np.testing.assert_array_equal(loaded.reference_times, rollout.reference_times)
    assert loaded.handover_time == rollout.handover_time and loaded.resolve_ran == rollout.resolve_ran
    assert loaded.arrival_root_error_m == rollout.arrival_root_error_m


def test_default_box_is_lifted_by_torques_alone(robot, monkeypatch):
    """The pipeline's default scene (box at 1.8 m) tracking the demonstrator's true trajectory."""
    from genhoi.scene import Scene, build_model
    from genhoi.sim.demonstration import demonstrate

    scene = Scene.default("box")
    demo = demonstrate(scene, 5.0, 30.0, seed=0)
    targets = robot.hand_poses(demo.trajectory.qpos[demo.contact_frame][None])[0]
    task = TrackingTask(demo.contact_frame, targets, scene.object.mass, scene.object.friction)
    hook = HonestyHook(monkeypatch)
    model = build_model(scene)
    rollout = get_controller("whole_body").run(
        model, demo.trajectory, scene.object.support.height, seed=0, spec=scene.robot, task=task
    )
    evaluation = metrics.evaluate(rollout, demo.contact_points, rollout.time_at_reference(demo.contact_time))
    assert hook.steps > 0 and not rollout.fell and rollout.handover_time is not None
    assert evaluation.success and evaluation.object_drops == 0
    assert rollout.hand_object_contact[-1].all()


def test_stop_time_and_progress_clock_rate():
    fps = 10.0
    x = np.concatenate([np.linspace(0.0, 1.0, 21), np.full(10, 1.0)])  # stops at frame 20
    qpos = np.zeros((len(x), 36))
    qpos[:, 0], qpos[:, 3] = x, 1.0
    assert reference_stop_time(qpos[:, :3], fps, 0.01) == pytest.approx(2.0)
    assert reference_stop_time(qpos[:, :3], fps, 0.12) == pytest.approx(1.8)  # 0.1 m left < 0.12 m
    gains = WalkGains(path_smoothing_s=0.0, full_rate_error_m=0.1, stop_error_m=0.3)
    clock = ReferenceClock(qpos, fps, gains)
    assert clock.remaining_path(0.0) == pytest.approx(1.0)
    for error, rate in ((0.05, 1.0), (0.2, 0.5), (0.4, 0.0)):
        clock.s = 1.0
        target, _ = clock.root(1.0)
        assert clock.advance_walk(target + np.array([error, 0.0, 0.0]), 0.1) == pytest.approx(rate)
        assert clock.s == pytest.approx(1.0 + 0.1 * rate)
    clock.s = 1.95
    clock.advance_walk(clock.root(1.95)[0], 1.0)
    assert clock.s == pytest.approx(2.0)  # never past the stop time during the walk


def test_handover_waits_for_loaded_feet_and_a_still_pelvis():
    mass = 35.0
    detector = HandoverDetector(HandoverGains(settle_s=0.1, timeout_s=1.0), mass)
    weight = mass * 9.81
    still, moving = np.zeros(3), np.array([0.1, 0.0, 0.0])
    both, one = np.array([0.5, 0.5]) * weight, np.array([0.9, 0.1]) * weight
    assert not detector.update(0.0, False, both, still)  # not arrived
    assert not detector.update(0.1, True, one, still)  # one foot unloaded
    assert not detector.update(0.2, True, both, moving)  # pelvis moving
    assert not detector.update(0.25, True, both, still)  # settling starts
    assert detector.update(0.35, True, both, still) and not detector.timed_out
    late = HandoverDetector(HandoverGains(timeout_s=1.0), mass)
    assert not late.update(0.0, True, one, still)
    assert late.update(1.0, True, one, still) and late.timed_out


def test_tracking_task_validates_its_input():
    with pytest.raises(ShapeError, match="contact_targets"):
        TrackingTask(10, np.eye(4), 2.0, 1.0)
    with pytest.raises(InvalidInputError, match="object_friction"):
        TrackingTask(10, np.tile(np.eye(4), (2, 1, 1)), 2.0, 0.0)
    with pytest.raises(InvalidInputError, match="task"):
        get_controller("whole_body").run(build_scene(with_object=False), walk_and_squat(genhoi.Robot.g1()), 0.0,
                                         task="box")  # fmt: skip


def test_squat_onset_bounds_the_walks_stop_time():
    """A re-targeted reference whose squatting pelvis moves back 6 cm (more than the stop radius)
    while it descends: the horizontal stop alone comes after the squat; the walk must stop where
    the descent starts (closed form: the last frame within squat_drop_m of the walking height)."""
    fps = 10.0
    frames = 41
    t = np.arange(frames) / fps
    x = np.clip(t / 2.0, 0.0, 1.0) * 2.0  # walks 2 m in 2 s, then stands
    descent = np.clip((t - 2.0) / 1.0, 0.0, 1.0)  # squats 0.3 m over 2 → 3 s
    x = x - 0.06 * descent  # ... with the pelvis moving back 6 cm
    qpos = np.zeros((frames, 36))
    qpos[:, 0], qpos[:, 2], qpos[:, 3] = x, 0.75 - 0.3 * descent, 1.0
    key_frame = 35
    # horizontally within 2.5 cm of the key frame's 1.94 m from 2.6 s on (0.06 m · (3 − t) ≤ 0.025): inside the squat
    assert reference_stop_time(qpos[:, :3], fps, 0.025, key_frame) == pytest.approx(2.6)
    # the walking height is the median 0.75 m; 0.75 − 0.3 · d ≥ 0.72 while d ≤ 0.1, i.e. up to t = 2.1 s
    assert reference_squat_onset(qpos[:, 2], fps, key_frame, 0.03, 0.06) == pytest.approx(2.2)
    assert reference_squat_onset(qpos[:, 2], fps, key_frame, 0.03, 0.5) is None  # a 0.3 m squat is "none" at 0.5 m
    gains = WalkGains(path_smoothing_s=0.0, stop_radius_m=0.025, squat_drop_m=0.03, min_squat_m=0.06)
    assert ReferenceClock(qpos, fps, gains, key_frame=key_frame).stop_time == pytest.approx(2.2)
    assert ReferenceClock(qpos, fps, gains).stop_time == pytest.approx(2.6)  # no key frame: the horizontal rule
    with pytest.raises(InvalidInputError, match="key_frame"):
        reference_squat_onset(qpos[:, 2], fps, frames, 0.03, 0.06)


@pytest.fixture(scope="module")
def retargeted_rollout(robot):
    """A 1.5 m demonstration's recovered motion re-targeted to a box at 3 m (similarity root path, as
    Table IV), tracked by ``whole_body`` (task and re-solve as in the bench) for the key frame's time + 9 s
    (the walk takes ~8 s, then the squat and reach; the lift itself is not needed here)."""
    from genhoi.optimize import RootPath, TerminalConstraints, TerminalParams, retarget
    from genhoi.scene import Scene, build_model
    from genhoi.sim.demonstration import demonstrate
    from genhoi.sources import get_motion_source
    from genhoi.tracking.task import ResolveRequest

    near = Scene.default("box")
    near = Scene(near.object, near.object.default_pose(1.5), near.camera)
    seed = 502  # a set-up whose recovered squat shifts the pelvis back (2× at 3 m) past the stop radius
    demo = demonstrate(near, 5.0, 30.0, seed=seed)
    key = demo.contact_frame
    targets = robot.hand_poses(demo.trajectory.qpos[key][None])[0]
    constraints = TerminalConstraints.from_world(targets, near.object_pose, key)
    # the motion as recovered from the video (the sim emulator's scale error, jitter and lag)
    motion = get_motion_source("sim", trajectory=demo.trajectory, seed=seed).recover(None)
    far = Scene(near.object, near.object.default_pose(3.0), near.camera)
    trajectory = retarget(motion, key, constraints, far.object_pose, robot=robot,
                          root_path=RootPath.SIMILARITY)  # fmt: skip
    moved = far.object_pose @ np.linalg.inv(near.object_pose) @ targets
    task = TrackingTask(key, moved, far.object.mass, far.object.friction,
                        ResolveRequest(robot, moved, TerminalParams()))  # fmt: skip
    patch = pytest.MonkeyPatch()
    try:
        hook = HonestyHook(patch)
        model = build_model(far)
        rollout = get_controller("whole_body").run(
            model, trajectory, far.object.support.height, seed=0, spec=far.robot, task=task,
            duration_s=key / trajectory.fps + 9.0,
        )  # fmt: skip
    finally:
        patch.undo()
    contacts = demo.contact_points_object @ far.object_pose[:3, :3].T + far.object_pose[:3, 3]
    return rollout, trajectory, key, contacts, model, far, hook


def test_retargeted_far_reference_reaches_the_contacts(retargeted_rollout, robot):
    """Oracle: forward kinematics of the re-targeted reference at its key frame (its palms are the
    contacts carried to the far box); the palms reach them by the key frame, without pushing the
    box before it, by torques alone."""
    rollout, trajectory, key, contacts, _, _, hook = retargeted_rollout
    reference_palms = robot.hand_poses(trajectory.qpos[key][None])[0, :, :3, 3]
    assert hook.steps > 0 and not rollout.fell and rollout.handover_time is not None
    assert rollout.key_frame_time is not None and rollout.key_frame_time > rollout.handover_time
    at_key = int(np.argmin(np.abs(rollout.times - rollout.key_frame_time)))
    assert rollout.reference_times[at_key] == pytest.approx(key / trajectory.fps, abs=0.02)
    # the walk stopped before the reference squats: the handover is upright, the squat is the stance's
    at_handover = int(np.searchsorted(rollout.times, rollout.handover_time))
    assert rollout.qpos[at_handover, 2] - trajectory.qpos[key, 2] > 0.1
    # the oracle: the re-targeted reference's palms sit on the contacts carried to the far box (+ 6 cm inward)
    assert np.all(np.linalg.norm(reference_palms - contacts, axis=1) < 0.07)
    errors = np.linalg.norm(rollout.hand_positions[at_key] - contacts, axis=1)
    assert np.all(errors < 0.09), errors  # touching the surface, short of the 6 cm inward target
    soon = (rollout.times >= rollout.key_frame_time) & (rollout.times <= rollout.key_frame_time + 0.2)
    assert rollout.hand_object_contact[soon].all(axis=1).any()  # both palms on the box
    # no push before the palms arrive (a handover inside the squat swung the hands into the box by 5 cm)
    before = rollout.times < rollout.key_frame_time - 0.3
    moved = np.linalg.norm(rollout.object_pose[before, :3] - rollout.object_pose[0, :3], axis=1).max()
    assert moved < 0.015, moved


def test_hand_contact_error_is_measured_at_the_controllers_key_frame(retargeted_rollout):
    """The metric against an independent forward kinematics: MuJoCo's own ``mj_kinematics`` on the
    recorded ``qpos`` at the record where the controller reached the key frame, palm sites vs the
    true contacts."""
    rollout, _, _, contacts, model, far, _ = retargeted_rollout
    time = metrics.key_frame_contact_time(rollout, 0.0)
    assert time == rollout.key_frame_time  # the controller's key frame wins over a reference contact time
    index = int(np.argmin(np.abs(rollout.times - time)))
    spec, data = far.robot, mujoco.MjData(model)
    root = model.body_jntadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, spec.root_link)]
    data.qpos[model.jnt_qposadr[root] + np.arange(7)] = rollout.qpos[index, :7]
    for column, name in enumerate(spec.joint_names):
        data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = rollout.qpos[
            index, 7 + column
        ]
    mujoco.mj_kinematics(model, data)
    sites = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, hand.mjcf_site) for hand in (spec.left_hand, spec.right_hand)
    ]
    expected = np.linalg.norm(data.site_xpos[sites] - contacts, axis=1).sum()
    error = metrics.evaluate(rollout, contacts, time).hand_contact_error_m
    assert error == pytest.approx(expected, abs=1e-6)
    assert error < 0.2  # both palms within ~10 cm of the true contacts (their 6 cm inward bias included)
    # without a recorded key frame the reference contact time is mapped through the clock
    unreported = Rollout(**{**rollout.__dict__, "key_frame_time": None})
    assert metrics.key_frame_contact_time(unreported, 1.0) == unreported.time_at_reference(1.0)
    assert metrics.key_frame_contact_time(unreported) is None
