"""The ``whole_body`` controller (issue 11): walk, stop, squat, squeeze, lift and hold with the
robot's joint torques only (``data.ctrl`` inside ``ctrlrange``; nothing in ``qfrc_applied`` /
``xfrc_applied``, no constraint, no change of the model, no write to ``qpos``/``qvel`` after the
start).

Phases:

1. **walk** (:mod:`.walk`): the holosoma locomotion policy follows the reference root path on a
   progress clock ``s(t)`` (the reference waits for the robot), arms and waist at the policy's
   training pose; the clock stops at the reference's stop time (at the latest where the
   reference starts squatting or reaching into the key frame) until the handover.
2. **handover** (:mod:`.handover`): once the walk has arrived, zero velocity command until both
   feet carry load and the pelvis is still; then :meth:`StanceController.reset` freezes the feet,
   the online terminal re-solve runs (:func:`genhoi.optimize.resolve_from_state`, if the task has
   a :class:`~genhoi.tracking.task.ResolveRequest` and ``resolve`` is ``ON``), and the torques ramp
   from the policy's PD to the stance controller's over ``handover.ramp_s``.
3. **stance** (:mod:`.stance`): every physics step a :class:`StanceTarget` from the (re-solved)
   reference at ``s`` — ``qpos``/``qvel``, the palms' contact-frame poses (forward kinematics of
   the reference), and, once a hand touches the object, a :class:`GraspState` with the object's
   mass and friction from the :class:`~genhoi.tracking.task.TrackingTask` and each hand's inward
   normal from its contact target's palm frame (−y of the left, +y of the right palm contact
   frame, as the G1's ``*_palm_contact`` sites are placed on the palm surfaces) and the grasp
   mode those normals give (:func:`~.grasp.classify_grasp`: squeeze between opposing palms,
   support from below, hook); palms that neither oppose nor lift get no grasp force.

   The stance reference starts where the robot is: the offset between the measured state at the
   handover and the reference there is faded out by a quintic over ``blend_s`` while the clock
   waits (the reference's bend and reach then start from the robot's state). With the re-solve,
   the reference is first re-solved with the measured pelvis x, y, yaw pinned and re-blended from
   the reference's own posture at the handover (placed at the measured pelvis) to the new
   optimum; until the key frame the palms' targets keep the original reference's world path (the
   approach that clears the object — the pinned root would shift it by the root correction),
   from the key frame on they follow the re-solved, contact-locked reference. Until the key frame
   the clock is also paced by the palms' error (:class:`~.reach_pacing.ReachPacing`): reach, then squeeze and lift.

Without a task, the stance tracks the posture only (no hand poses, no grasp force).
"""

from __future__ import annotations

import enum
from dataclasses import asdict, dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from ...errors import InvalidInputError
from ...robot import RobotSpec
from ...trajectory import Trajectory
from ...validation import require_non_negative_fields, require_positive
from ..bindings import SceneBindings
from ..controller import register_controller
from ..policy import G1_POLICY_DEFAULT_ANGLES, PHYSICS_TIMESTEP, PolicyModel, place_standing
from ..reference import quat_multiply, yaw_of
from ..simulation import LoopContext, SimulatedController
from ..task import ResolvePolicy, TrackingTask
from .approach import ApproachClearance
from .body_clearance import BodyClearance
from .grasp import OPPOSING_NORMALS_COS, GraspMode, GraspState, classify_grasp, read_hand_contacts
from .handover import HandoverDetector, HandoverGains, TorqueRamp, foot_loads
from .reach_pacing import ReachPacing
from .reference_sampling import _fade_offset, _original_times, _sample, _velocities
from .resolve_pin import ResolvePin, carried_root, feet_frame
from .stance import StanceController, StanceTarget, foot_geometry
from .stance_gains import StanceGains
from .walk import ReferenceClock, WalkGains, WalkPhase


class GraspModeSelection(enum.Enum):
    """Which grasp modes the stance may use (:func:`~.grasp.classify_grasp`)."""

    BY_NORMALS = "by-normals"  #: squeeze, support or hook, from the contacts' inward normals
    SQUEEZE_ONLY = "squeeze-only"  #: the earlier rule: a squeeze between opposing palms, else no grasp force


class Phase(enum.Enum):
    """The controller's phase."""

    WALK = "walk"
    RAMP = "ramp"
    STANCE = "stance"


@dataclass
class WholeBodyController(SimulatedController):
    """Torque-only walk + stance whole-body control (see the module docstring).

    Attributes:
        policy_path: ONNX locomotion policy (default: the vendored holosoma FastSAC policy).
        walk: the walk gains.
        handover: the handover gains.
        stance: the stance controller's gains.
        reach: the reference clock's pacing by the palms' error during the reach.
        approach: side-face palms approach their contacts along the contact normal
            (:class:`~.approach.ApproachClearance`). Measured on the Table II chair cells
            (``genhoi bench --objects chair --seed 1000 --trials 3 --methods full --no-table4``, with the
            hook carry gate): 15/15 lifted with the default standoff; main without either 9/15 (1.5 m and
            1.75 m 0/3: the left palm caught the backrest's front edge, pushed the chair and tipped it).
        body_clearance: before the key frame the palm targets stay out of a box around the robot's own hips and
            thighs, in the measured pelvis's heading frame, for each palm once its target path has crossed the
            pelvis's frontal plane (:class:`~.body_clearance.BodyClearance`; the reference's reach is not
            collision-checked against the robot's body).
        resolve: re-solve the terminal state at the handover (needs ``task.resolve``).
        resolve_pin: where that re-solve pins the key frame's pelvis x, y, yaw (:mod:`.resolve_pin`). Default
            ``FEET``: the reference key frame's pelvis relative to its feet, carried onto the measured frozen feet.
            Measured (``genhoi bench --tasks floor-pickup --task-seeds 10 --workers 1``, box at 1.8 m, default
            image size, the balanced terminal problem of d5a4d66): floor-pickup 10/10 (turned 30°: 10/10), 0 falls;
            ``MEASURED_PELVIS`` (the standing pelvis at the handover, the earlier rule) 7/10 (2 drops; turned 30°:
            10/10): it moved the squat ~0.14 m toward the box, its centre of mass ~0.11 m ahead of the feet. With
            the task's terminal problem of main 62ac4cf (the paper's for floor-pickup) ``FEET`` gives 9/10 (2 drops;
            turned 30°: 10/10), 0 falls. Table II cells box 1.0 m, chair 1.75 m, table
            1.75 m (3 trials each, ``--seed 0 / 1003 / 2003``): 3/3, 3/3, 2/3, main's counts with the earlier rule.
        grasp_modes: which grasp modes the stance may use. Default ``BY_NORMALS`` (squeeze, support or
            hook from the contacts' inward normals). Measured on the Table II grid at the bench's default
            image size (``genhoi bench --objects chair,table --methods full --no-table4``, 15 runs per
            object, same code): ``BY_NORMALS`` chair 9/15, table 10/15; ``SQUEEZE_ONLY`` chair 0/15,
            table 0/15; 0 falls either way. (At ``--width 320 --height 240`` the two were within a few
            runs of each other: chair 4 vs 3, table 3 vs 6 of 15.)
        blend_s: fade-out of the offset between the measured state and the reference at the
            handover (s); the reference clock waits meanwhile.
        max_walk_s: longest the walk may take beyond the reference's own stop time and its
            path at ``walk.max_speed`` (s); see :meth:`default_duration`.
        initial_joint_noise_rad: seeded uniform perturbation of the initial joints (rad).
        hold_s: hold time after the reference's end (s).
        engage_distance_m: support and hook grasps: a touching palm carries (pushes along its inward
            normal, locks its contact) only within this distance of its planned contact, measured in the
            object's frame across the normal (m). Farther, the touch is the approach brushing the object
            (fingers on a table top's near edge or underside on the way in) and the palm stays on its
            position servo: pushing there dragged the table 9 cm along and lifted only its near edge
            (``genhoi bench --objects table --distances 1.75 --seed 2003``: palms stopped 0.13 m short).
    """

    policy_path: str | Path | None = None
    walk: WalkGains = field(default_factory=WalkGains)
    handover: HandoverGains = field(default_factory=HandoverGains)
    stance: StanceGains = field(default_factory=StanceGains)
    reach: ReachPacing = field(default_factory=ReachPacing)
    approach: ApproachClearance = field(default_factory=ApproachClearance)
    body_clearance: BodyClearance = field(default_factory=BodyClearance)
    resolve: ResolvePolicy = ResolvePolicy.ON
    resolve_pin: ResolvePin = ResolvePin.FEET
    grasp_modes: GraspModeSelection = GraspModeSelection.BY_NORMALS
    blend_s: float = 0.5
    max_walk_s: float = 6.0
    initial_joint_noise_rad: float = 0.02
    hold_s: float = 2.0
    engage_distance_m: float = 0.10
    record_hz: float = 100.0
    stop_on_fall: bool = True

    name = "whole_body"
    timestep = PHYSICS_TIMESTEP
    control_hz = 1.0 / PHYSICS_TIMESTEP

    def __post_init__(self) -> None:
        SimulatedController.__init__(self, hold_s=self.hold_s, record_hz=self.record_hz, stop_on_fall=self.stop_on_fall)
        for name, kind in (("walk", WalkGains), ("handover", HandoverGains), ("stance", StanceGains),
                           ("reach", ReachPacing), ("approach", ApproachClearance),
                           ("body_clearance", BodyClearance)):  # fmt: skip
            if isinstance(getattr(self, name), dict):
                setattr(self, name, kind(**getattr(self, name)))
        self.resolve = ResolvePolicy(self.resolve)
        try:
            self.resolve_pin = ResolvePin(self.resolve_pin)
        except ValueError:
            raise InvalidInputError(
                f"resolve_pin: one of {[pin.value for pin in ResolvePin]}, got {self.resolve_pin!r}"
            ) from None
        self.grasp_modes = GraspModeSelection(self.grasp_modes)
        require_positive("blend_s", self.blend_s)
        require_non_negative_fields(self, ("max_walk_s", "initial_joint_noise_rad"))
        require_positive("engage_distance_m", self.engage_distance_m)
        self.policy = PolicyModel.load(self.policy_path)
        self._task: TrackingTask | None = None
        self._trajectory: Trajectory | None = None
        #: the key frame's time on the reference clock (s; set by :meth:`start` and the handover's re-solve)
        self.key_frame_s: float | None = None

    def config(self) -> dict:
        return {
            **super().config(),
            "policy_path": str(self.policy.path),
            "walk": asdict(self.walk),
            "handover": asdict(self.handover),
            "reach": asdict(self.reach),
            "approach": asdict(self.approach),
            "body_clearance": asdict(self.body_clearance),
            "resolve": self.resolve.value,
            "resolve_pin": self.resolve_pin.value,
            "grasp_modes": self.grasp_modes.value,
            "blend_s": self.blend_s,
            "max_walk_s": self.max_walk_s,
            "initial_joint_noise_rad": self.initial_joint_noise_rad,
            "engage_distance_m": self.engage_distance_m,
        }

    # -- the loop ------------------------------------------------------------------------------
    def default_duration(self, trajectory: Trajectory) -> float:
        """The trajectory + ``hold_s`` + ``max_walk_s`` + the reference root's horizontal path
        length over ``walk.max_speed`` (s): a walk re-targeted far from the video's distance keeps
        the time to finish its stance part (the reference waits for the robot while it walks)."""
        path = float(np.linalg.norm(np.diff(trajectory.qpos[:, :2], axis=0), axis=1).sum())
        return trajectory.duration + self.hold_s + self.max_walk_s + path / self.walk.max_speed

    def start(self, context: LoopContext) -> None:
        """``context.task`` gives the grasp facts and the re-solve request."""
        model, data, b = context.model, context.data, context.bindings
        self._task, self._trajectory = context.task, context.trajectory
        if tuple(context.spec.joint_names) != self.policy.joint_names:
            raise InvalidInputError("spec: the robot's joints differ from the policy's dof_names")
        trajectory = self._trajectory
        assert trajectory is not None
        joints = G1_POLICY_DEFAULT_ANGLES + context.rng.uniform(-1.0, 1.0, 29) * self.initial_joint_noise_rad
        place_standing(model, data, b, trajectory.qpos[0], joints)
        self.feet = foot_geometry(model, context.spec).bodies
        key_frame = None if self._task is None else self._task.key_frame
        palms = None if key_frame is None else _pelvis_frame_palms(context.spec, trajectory.qpos)
        unshifted = ReferenceClock(trajectory.qpos, trajectory.fps, self.walk, None, key_frame, palms)
        offset = self._goal_offset(model, b, trajectory, joints, unshifted)
        self.clock = ReferenceClock(trajectory.qpos, trajectory.fps, self.walk, offset, key_frame, palms)
        self.walker = WalkPhase(self.policy, self.clock, self.walk, float(model.opt.timestep))
        self.walker.reset(joints)
        self.stance_controller = StanceController(model, b, context.spec, self.stance)
        if self._task is not None:  # the grasp the contacts' normals plan (the CoM target's lean is a squeeze's)
            self.stance_controller.planned_grasp = classify_grasp(_inward_normals(self._task))
        self.floor_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, context.spec.floor_geom)
        self.detector = HandoverDetector(self.handover, b.robot_mass)
        self.phase = Phase.WALK
        self.ramp: TorqueRamp | None = None
        self.end_s = trajectory.duration + self.hold_s
        self._stance_qpos: np.ndarray | None = None
        self._progress = 0.0
        self._stance_dt = float(model.opt.timestep)
        self._saturated_steps = 0
        self._control_steps = 0
        self.handover_time: float | None = None
        self._clearance_engaged = np.zeros(2)  # each palm's latched BodyClearance.engagement (reset at the handover)
        self.arrival_root_error: float | None = None
        self.resolve_ran = False
        self.root_correction: list[float] | None = None
        self.handover_timed_out = False
        #: the key frame's time on the reference clock (s): the task's, or the re-solved reference's
        self.key_frame_s = None if self._task is None else self._task.key_frame / trajectory.fps
        self.key_frame_time: float | None = None
        #: ``(2, 3)`` planned palm contacts and ``(2, 3)`` their inward normals in the object's frame at rest
        self._contacts_object: tuple[np.ndarray, np.ndarray] | None = None
        if self._task is not None and b.has_object:
            mujoco.mj_kinematics(model, data)
            rotation = data.xmat[b.object_body].reshape(3, 3)
            targets = np.asarray(self._task.contact_targets)
            points = (targets[:, :3, 3] - data.xpos[b.object_body]) @ rotation
            normals = np.stack([-targets[0, :3, 1], targets[1, :3, 1]]) @ rotation
            self._contacts_object = (points, normals)

    def _goal_offset(
        self, model: mujoco.MjModel, b: SceneBindings, trajectory: Trajectory, joints: np.ndarray, clock: ReferenceClock
    ) -> np.ndarray:
        """The walk's goal shift (m, world xy): the reference's feet midpoint at the key frame (or
        the last frame without a task), minus the feet midpoint of the robot standing at the
        unshifted ``clock``'s goal (its path at the stop time, the key frame's yaw) at the
        policy's pose — so that the robot stops with its feet where the reference squats (the
        pelvis's own shift between the stop and the key frame, e.g. back during a squat, is the
        stance's)."""
        scratch = mujoco.MjData(model)
        frame = len(trajectory) - 1 if self._task is None else min(self._task.key_frame, len(trajectory) - 1)
        scratch.qpos[b.robot_qpos] = trajectory.qpos[frame]
        mujoco.mj_kinematics(model, scratch)
        reference_feet = scratch.xpos[self.feet].mean(axis=0)
        standing = trajectory.qpos[frame].copy()
        standing[:2] = clock.root(clock.stop_time)[0][:2]
        yaw = float(yaw_of(standing[3:7]))
        standing[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        standing[7:] = joints
        scratch.qpos[b.robot_qpos] = standing
        mujoco.mj_kinematics(model, scratch)
        standing_feet = scratch.xpos[self.feet].mean(axis=0)
        offset = (reference_feet - standing_feet)[:2]
        self.goal_offset = offset
        return offset

    def control(self, context: LoopContext, step: int) -> None:
        data, b = context.data, context.bindings
        if self.phase is Phase.WALK:
            torque = self.walker.torques(data, b, step)
            loads = foot_loads(context.model, data, self.feet, self.floor_geom)
            if self.detector.update(float(data.time), self.walker.arrived, loads, data.qvel[b.root_dof[:3]]):
                self._hand_over(context, step)
        if self.phase is not Phase.WALK:
            index = self._stance_index(step)
            self.clock.s = float(self._stance_s[index])
            rate = self._reach_rate(data, b, index)
            stance_torque = self.stance_controller.torques(data, self._stance_target(context, index, rate))
            solve = self.stance_controller.last_solve
            stance_demand = solve.torque if solve is not None else stance_torque  # the QP's torque before the clip
            self._progress += rate * float(context.model.opt.timestep)
            if self.key_frame_time is None and self.key_frame_s is not None and self.clock.s >= self.key_frame_s - 1e-9:
                self.key_frame_time = float(data.time)
            if self.phase is Phase.RAMP:
                assert self.ramp is not None  # _hand_over sets it with Phase.RAMP
                walk_torque = self.walker.torques(data, b, step)
                torque = self.ramp.blend(float(data.time), walk_torque, stance_torque)
                demand = self.ramp.blend(float(data.time), walk_torque, stance_demand)
                if self.ramp.weight(float(data.time)) >= 1.0:
                    self.phase = Phase.STANCE
            else:
                torque = stance_torque
                demand = stance_demand
        else:
            demand = torque
        clipped = np.clip(torque, b.ctrl_low, b.ctrl_high)
        self._control_steps += 1
        # saturated: a motor asked for its ctrlrange's bound or more (the stance clips its QP torque itself)
        self._saturated_steps += int(np.any((demand >= b.ctrl_high - 1e-9) | (demand <= b.ctrl_low + 1e-9)))
        data.ctrl[b.actuator] = clipped

    def finished(self, context: LoopContext, step: int) -> bool:
        return self.phase is not Phase.WALK and self.clock.s >= self.end_s - 1e-9

    def reference_time(self, context: LoopContext, step: int) -> float:
        return float(self.clock.s)

    def current_reference(self, context: LoopContext, step: int) -> np.ndarray:
        if self._stance_qpos is not None:
            return self._stance_qpos[self._stance_index(step)]
        return _sample(self.clock.qpos, self.clock.fps, self.clock.s)

    def rollout_fields(self) -> dict:
        return {
            "handover_time": self.handover_time,
            "arrival_root_error_m": self.arrival_root_error,
            "resolve_ran": self.resolve_ran,
            "root_correction": self.root_correction,
            "torque_saturation": self._saturated_steps / max(1, self._control_steps),
            "key_frame_time": self.key_frame_time,
        }

    # -- handover and stance -------------------------------------------------------------------
    def _hand_over(self, context: LoopContext, step: int) -> None:
        data, b, model = context.data, context.bindings, context.model
        self.walker.hold()
        self.handover_time = float(data.time)
        self.handover_timed_out = self.detector.timed_out
        stop_root, _ = self.clock.root(self.clock.stop_time)  # the walk's goal
        self.arrival_root_error = float(np.linalg.norm(stop_root[:2] - data.qpos[b.root_qpos[:2]]))
        self.stance_controller.reset(data)
        measured = data.qpos[b.robot_qpos].copy()
        s_now = self.clock.s
        reference = self._resolved_reference(context, measured, s_now)
        dt = float(model.opt.timestep)
        # the clock waits blend_s while the offset to the measured state fades
        pause = self.blend_s
        elapsed = dt * np.arange(int(np.ceil((self.end_s - s_now + pause) / dt)) + 3)
        self._stance_s = s_now + np.maximum(0.0, elapsed - pause)
        qpos = np.array([_sample(reference, self.clock.fps, s) for s in self._stance_s])
        qpos = _fade_offset(qpos, measured, elapsed, self.blend_s)
        self._stance_qpos = qpos
        self._stance_qvel = _velocities(qpos, dt)
        self._stance_hands = None
        self._clearance_engaged = np.zeros(2)
        if self._task is not None:
            self._stance_hands = _hand_poses(context.spec, qpos)
            if self.resolve_ran:
                assert self.key_frame_s is not None  # the task's key frame, or the re-solved one
                # before the key frame the palms keep the original reference's world path (its
                # approach clears the object; the pinned root would shift it), from the key frame
                # on they follow the re-solved, contact-locked reference
                approach = self._stance_s < self.key_frame_s
                if approach.any():
                    times = _original_times(self._stance_s[approach], s_now, self._task.key_frame / self.clock.fps,
                                            self.key_frame_s)  # fmt: skip
                    original = np.array([_sample(self.clock.qpos, self.clock.fps, t) for t in times])
                    original = _fade_offset(original, measured, elapsed[approach], self.blend_s)
                    self._stance_hands[approach] = _hand_poses(context.spec, original)
            if self.key_frame_s is not None:  # side-face palms close onto their faces along the normals
                self._stance_hands[:, :, :3, 3] += self.approach.offsets(
                    self._stance_s, elapsed, self.key_frame_s, _inward_normals(self._task), self.blend_s
                )
        self._progress = 0.0
        self._stance_dt = dt
        self.ramp = TorqueRamp(float(data.time), self.handover.ramp_s)
        self.phase = Phase.RAMP

    def _resolved_reference(self, context: LoopContext, measured: np.ndarray, s_now: float) -> np.ndarray:
        task, reference = self._task, self.clock.qpos
        if task is None or task.resolve is None or self.resolve is ResolvePolicy.OFF:
            return reference
        from ... import optimize

        request = task.resolve
        # the re-solve pins the measured pelvis x, y, yaw; its re-blend starts from the reference's
        # posture at the handover placed there (the joints' own offset is faded by the caller, so
        # that the reach keeps the reference's approach instead of a straight joint-space path)
        start = _sample(reference, self.clock.fps, s_now)
        pin_xy, pin_yaw = measured[:2], float(yaw_of(measured[3:7]))
        if self.resolve_pin is ResolvePin.FEET:
            pin_xy, pin_yaw = self._feet_pin(context, reference[task.key_frame])
        start[:2] = pin_xy
        turn = float(pin_yaw - yaw_of(start[3:7]))
        start[3:7] = quat_multiply(np.array([np.cos(turn / 2), 0.0, 0.0, np.sin(turn / 2)]), start[3:7])
        result = optimize.resolve_from_state(
            request.robot,
            reference,
            self.clock.fps,
            task.key_frame,
            s_now * self.clock.fps,
            start,
            request.targets,
            request.params,
            blend_s=request.blend_s,
        )
        self.resolve_ran = bool(result.ran)
        self.root_correction = [float(v) for v in np.ravel(result.root_correction)]
        qpos = np.asarray(result.qpos, dtype=float)
        # the optimum sits at the re-solved reference's key frame (later by the inserted frames)
        self.key_frame_s = int(result.key_frame) / self.clock.fps
        # frames the re-solve inserted (to give its blend blend_s) lengthen the reference
        self.end_s = (len(qpos) - 1) / self.clock.fps + self.hold_s
        return qpos

    def _feet_pin(self, context: LoopContext, key_qpos: np.ndarray) -> tuple[np.ndarray, float]:
        """:attr:`ResolvePin.FEET`: the reference key frame's pelvis ``(xy m, yaw rad)`` carried from the
        reference's feet at the key frame (MuJoCo's forward kinematics of ``key_qpos (36,)``) onto the measured
        feet (:mod:`.resolve_pin`)."""
        model, data, b = context.model, context.data, context.bindings
        scratch = mujoco.MjData(model)
        scratch.qpos[b.robot_qpos] = key_qpos
        mujoco.mj_kinematics(model, scratch)
        reference_feet = feet_frame(scratch.xpos[self.feet], scratch.xmat[self.feet].reshape(2, 3, 3))
        measured_feet = feet_frame(data.xpos[self.feet], data.xmat[self.feet].reshape(2, 3, 3))
        return carried_root(key_qpos[:2], float(yaw_of(key_qpos[3:7])), reference_feet, measured_feet)

    def _stance_index(self, step: int) -> int:
        """Index into the stance reference (sampled every physics step of progress)."""
        assert self._stance_qpos is not None
        return int(min(round(self._progress / self._stance_dt), len(self._stance_qpos) - 1))

    def _reach_rate(self, data: mujoco.MjData, b: SceneBindings, index: int) -> float:
        """Progress rate of the stance clock (:class:`ReachPacing`); 1 during the fade, after the
        key frame and without hand targets."""
        if self._stance_hands is None or self._task is None or self._progress < self.blend_s:
            return 1.0
        if self.key_frame_s is None or self._stance_s[index] >= self.key_frame_s:
            return 1.0
        targets = self._hand_targets(data, b, index)
        assert targets is not None  # hand targets exist (checked above)
        error = np.linalg.norm(data.site_xpos[b.hand_sites] - targets[:, :3, 3], axis=1).max()
        return self.reach.rate(float(error))

    def _hand_targets(self, data: mujoco.MjData, b: SceneBindings, index: int) -> np.ndarray | None:
        """``(2, 4, 4)`` this step's palm targets (world), ``None`` without: the stance's, before the key frame
        moved out of the robot's hips and thighs (:attr:`body_clearance`, at the measured pelvis, for a palm whose
        target path has crossed the pelvis's frontal plane: :meth:`~.body_clearance.BodyClearance.engagement`)."""
        if self._stance_hands is None:
            return None
        hands = self._stance_hands[index]
        if self.key_frame_s is None or self._stance_s[index] >= self.key_frame_s:
            return hands
        pelvis = data.qpos[b.root_qpos[:3]]
        yaw, to_key_frame = float(yaw_of(data.qpos[b.root_qpos[3:7]])), self.key_frame_s - float(self._stance_s[index])
        # each palm's clearance latches once its target path has crossed the pelvis's frontal plane in the box
        engagement = self.body_clearance.engagement(hands[:, :3, 3], pelvis, yaw)
        self._clearance_engaged = np.maximum(self._clearance_engaged, engagement)
        cleared = self.body_clearance.apply(hands[:, :3, 3], pelvis, yaw, to_key_frame, self._clearance_engaged)
        if np.array_equal(cleared, hands[:, :3, 3]):
            return hands
        hands = hands.copy()
        hands[:, :3, 3] = cleared
        return hands

    def _stance_target(self, context: LoopContext, index: int, rate: float) -> StanceTarget:
        hands = self._hand_targets(context.data, context.bindings, index)
        assert self._stance_qpos is not None  # set by _hand_over, before any stance step
        return StanceTarget(
            qpos=self._stance_qpos[index],
            qvel=self._stance_qvel[index] * rate,
            hand_poses=hands,
            grasp=self._grasp(context, hands),
        )

    def _grasp(self, context: LoopContext, hands: np.ndarray | None) -> GraspState | None:
        task, b = self._task, context.bindings
        if task is None or not b.has_object:
            return None
        reading = read_hand_contacts(context.model, context.data, b.hand_bodies, b.object_body)
        if not reading.touching.any():
            return None
        normals = _inward_normals(task)
        mode = classify_grasp(normals)
        if self.grasp_modes is GraspModeSelection.SQUEEZE_ONLY:
            mode = GraspMode.SQUEEZE if normals[0] @ normals[1] <= -OPPOSING_NORMALS_COS else None
        if mode is None:
            return None  # neither opposing nor lifting: the palms' position servo alone
        touching = reading.touching
        if mode in (GraspMode.SUPPORT, GraspMode.HOOK):
            touching = touching & self._near_contacts(context.data, b)
            if not touching.any():
                return None  # the approach brushing the object: the palms' position servo alone
        return GraspState(
            object_body=b.object_body,
            mass_kg=task.object_mass_kg,
            friction=task.object_friction,
            inward_normals=normals,
            touching=touching,
            mode=mode,
            reading=reading,
        )

    def _near_contacts(self, data: mujoco.MjData, b: SceneBindings) -> np.ndarray:
        """``(2,)`` bool: each palm is within :attr:`engage_distance_m` of its planned contact across
        the contact's normal, in the object's current frame."""
        if self._contacts_object is None:
            return np.ones(2, dtype=bool)
        points, normals = self._contacts_object
        rotation = data.xmat[b.object_body].reshape(3, 3)
        palms = (data.site_xpos[b.hand_sites] - data.xpos[b.object_body]) @ rotation
        offset = palms - points
        across = offset - np.einsum("ij,ij->i", offset, normals)[:, None] * normals
        return np.linalg.norm(across, axis=1) <= self.engage_distance_m


def _inward_normals(task: TrackingTask) -> np.ndarray:
    """``(2, 3)`` world inward normals [left, right] of the task's contacts: the palm contact frames
    face the object along −y (left) / +y (right) of the frame."""
    return np.stack([-task.contact_targets[0, :3, 1], task.contact_targets[1, :3, 1]])


def _pelvis_frame_palms(spec: RobotSpec, qpos: np.ndarray) -> np.ndarray:
    """``(N, 2, 3)`` positions (m) of the palm contact frames of ``qpos (N, 36)`` in the pelvis
    frame (forward kinematics with the root at the origin, unrotated)."""
    local = np.array(qpos, dtype=float)
    local[:, :3] = 0.0
    local[:, 3:7] = [1.0, 0.0, 0.0, 0.0]
    return _hand_poses(spec, local)[:, :, :3, 3]


def _hand_poses(spec: RobotSpec, qpos: np.ndarray) -> np.ndarray:
    """``(N, 2, 4, 4)`` world poses of the palm contact frames of ``qpos (N, 36)``."""
    from ...robot import Robot

    return Robot(spec).hand_poses(qpos)


register_controller("whole_body", WholeBodyController)

__all__ = ["GraspModeSelection", "Phase", "WholeBodyController"]
