"""``whole_body`` with a carry (issue 14, ``carry`` task): walk, pick up, **walk with the object**, put it down.

:class:`CarryingWholeBodyController` is the ``whole_body`` controller (:mod:`.controller`, unchanged) with one more
phase between two stance phases, given the reference times of the carry (:class:`CarrySchedule`):

1. walk, handover, stance: as ``whole_body`` — reach, squeeze, lift (the reference up to ``carry_start_s``);
   optionally (``pick_up_reach_gain`` > 0, off by default) with the pick-up's palm targets corrected along the faces
   (:meth:`CarryingWholeBodyController._pick_up_reach`: through the pipeline the stance alone closed a palm 5–12 cm
   short of its contact along the approach and the box pivoted 20–45° in the palms);
2. **carry** (from the reference time ``carry_start_s``, :class:`CarryingWalk`): the holosoma locomotion policy
   drives the legs and the waist yaw/roll along the reference root path (a :class:`~.walk.ReferenceClock` whose
   stop is sought before ``put_down_s``; the pelvis offset to the reference at the switch fades out along the
   path), slowly (``carry_max_speed``, ``carry_max_yaw_rate``), the torques ramped from the stance's over
   ``ramp_s``. The policy observes the waist pitch and the arms at its default pose (``arm_observation``: it was
   trained with them there; observing the real arms it fell within 5 s of walking with the box). The waist pitch
   and the arms get the torques of :class:`~.carry_arms.CarryArmController`: the palms held in the torso frame by
   a torque-level impedance, the squeeze regulated on the contact forces read back from MuJoCo, gravity and the
   object's weight fed forward, the waist leaned back so that robot + object have the unloaded robot's centre of
   mass (without the lean the policy walked after the load: 0.25 m/s forward under a zero command);
3. once the walk has arrived and the feet are loaded and still (a :class:`~.handover.HandoverDetector`), the
   **stance** again (:meth:`WholeBodyController._hand_over` on the carry clock, no re-solve) with the reference
   moved rigidly to where the robot stands (:func:`_placed_at`, its feet midpoint onto the robot's, its heading
   the robot's): the put-down part of the reference. The stance
   drives legs, waist and base; the arms stay with the carry's arm controller, now toward the stance's palm
   targets (:meth:`CarryingWholeBodyController._palms_from_measured`: from the grasp the robot has, the object
   set upright, landing at the reference's touch-down, reaching up to ``put_down_reach_limit_m`` toward where the
   reference meant to put it down: the walk stops short of its goal), squeezing until the reference's touch-down
   and then letting go (the stance's own palm tasks do not know the object's moment on the palms: with them the
   box tipped over as the robot bent down, 2/10); until that touch-down the stance QP goes without its palm tasks
   (:class:`StancePalms`: with them it sought the palm targets through the waist, whose yaw and roll ran to their
   limits with a box turned 30°, tipping it). The rollout ends ``release_hold_s`` after ``release_s`` (the stance cannot
   step: the reference's step back is not executed).

Torques only, inside ``ctrlrange``; nothing applied to the object.

Measured (``benches/eval_carry.py``, seeds 0–9: the demonstrator's true carry of the floor box at 1.8 m to the
default target 1.5 m to the left, turned 90°): **10/10** (9/10 after main's merges up to 9200b48, see the bench)
— no fall, no drop during the carry, every box upright on the floor (tilt ≤ 5°), 0.09–0.11 m from the target
(with the reference placed by its pelvis instead of its feet: 9/10, the boxes 5–19 cm to the robot's right of the
reference's place; the stance does not servo the palms along the squeeze axis). Before the arm controller (the
policy's joint PD holding a squeezed arm posture): 0/5, the box slipped out 0.3–1 s into the walk. With the box
turned 30° (``--yaw 30``): 10/10, 0.11–0.20 m from the target (5/10 with the stance's palm tasks kept through the
put-down, :class:`StancePalms`); straight at the same commit 10/10, 0.09–0.12 m.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ...rotations import matrix_from_rotvec, quat_from_matrix, rotation_between
from ...validation import require_non_negative_fields, require_positive
from ..controller import register_controller
from ..bindings import lowest_point_height
from ..policy import REFERENCE_JOINTS, UpperBodyObservation
from ..simulation import LoopContext
from .body_clearance import BodyClearance
from .carry_arms import CarryArmController, CarryArmGains, Squeeze
from .carry_schedule import CarrySchedule, carry_walk_frames
from .carrying_walk import CarryingWalk
from .controller import Phase, WholeBodyController
from .grasp import GraspState, read_hand_contacts
from .frames import rotation_errors
from .stance import StanceController, StanceTarget
from .handover import HandoverDetector, TorqueRamp, foot_loads
from .palm_contact_memory import PalmContactMemory
from .put_down_options import ArmControl, PutDownAnchor, StancePalms
from .resolve_pin import ResolvePin
from .walk import ReferenceClock


@dataclass
class CarryingWholeBodyController(WholeBodyController):
    """``whole_body`` plus the carry phase (module docstring).

    Attributes:
        schedule: the :class:`CarrySchedule` (required to carry; without it this is ``whole_body``).
        resolve_pin: the handover re-solve's pelvis pin (:class:`~.resolve_pin.ResolvePin`). The class default is
            the standing pelvis (``MEASURED_PELVIS``); the pipeline and ``benches/eval_carry.py`` give the carry
            ``FEET`` (:data:`genhoi.presets.TASK_RESOLVE_PIN`, where it is measured).
        arms: the gains of the arm controller while carrying and putting down (:class:`~.carry_arms.CarryArmGains`).
        carry_max_speed, carry_max_yaw_rate: the walk's speed limits while carrying (m/s, rad/s).
        arm_observation: what the locomotion policy observes of the waist pitch and the arms while carrying.
        carry_arrival_timeout_s: once the carry clock is at its stop, the walk counts as arrived after this long
            (s) even outside the arrival radius.
        put_down_blend_s: the put-down's fade from the measured state (s; the reference waits meanwhile): posture,
            the palms' horizontal offset and the object's uprighting.
        touch_down_depth_m: the put-down's palms aim to press the object's lowest point this far (m) below the
            floor at the reference's touch-down (it lands).
        put_down_orientation_weight: the stance's palm orientation weight during the put-down.
        put_down_squeeze_safety: the stance's squeeze safety factor during the put-down.
        put_down_orientation_integral_gain, put_down_orientation_integral_limit_rad: with ``put_down_arms`` =
            ``STANCE``, an integral (1/s, bounded, rad) on the palms' orientation error turning their targets
            (0: off; measured 3/s: no better).
        put_down_arms: who drives the arms during the put-down (:class:`ArmControl`).
        put_down_anchor: which point of the reference is placed onto the robot's for the put-down
            (:class:`PutDownAnchor`). Measured on the true carry trajectory (``benches/eval_carry.py``, 10 seeds):
            ``FEET`` 10/10, the box 0.11–0.18 m from the target; ``PELVIS`` 9/10, 0.01–0.27 m.
        put_down_stance_palms: whether the put-down's stance QP keeps its palm tasks while the carry's arm
            controller drives the arms (:class:`StancePalms`). Measured on the true carry trajectory
            (``benches/eval_carry.py``, 10 seeds, box turned 30°): ``TRACK`` 5/10 (three boxes on their side at the
            target, the waist yaw and roll at their limits as the robot bent down); ``OFF`` 10/10 turned, 8/10
            straight (2 falls standing up after the release); ``AFTER_TOUCH_DOWN`` 10/10 both, the box 0.11–0.20 m
            from the target turned, 0.09–0.12 m straight. Through the pipeline (``genhoi bench --tasks carry
            --task-seeds 10 --workers 1``, default image size, same commit): straight ``TRACK`` 8/10 (1 fall, seed
            800 dropped; seed 300 0.40 m off), ``AFTER_TOUCH_DOWN`` 7/10 (0 falls; seed 800 dropped, 300 0.27 m and
            500 0.35 m off); turned 30° (``--task-object-yaw 30``) 7/10 each, 0 falls (``TRACK`` misses 300, 600,
            800; ``AFTER_TOUCH_DOWN`` 300, 600, 700).
        put_down_reach_limit_m: the put-down's palms reach toward where the reference (before it is placed at the
            robot, :func:`_placed_at`) puts the object down by the horizontal offset between the two references'
            palms at the touch-down, bounded to this (m; blended in from the handover to the touch-down): the carry
            walk stops 5–13 cm short of its goal (measured through the pipeline) and the put-down, made where the
            robot stands, carries that shortfall to the object. 0: off. Measured with the pipeline's put-down
            correction (:mod:`genhoi.put_down`; ``genhoi bench --tasks carry --task-seeds 10 --workers 1``, default
            image size): off → 0.1 m straight 8/10 → 9/10 (the box 0.02–0.20 → 0.01–0.12 m from the target; the
            miss a drop at the pick-up), turned 30° 7/10 → 8/10 (0.00–0.31 → 0.05–0.16 m; the misses a fall
            standing up after the release and a box carried tilted 20° put down on its side); the true trajectory
            (``benches/eval_carry.py``) 10/10 both, 0.01–0.06 m straight (off: 0.09–0.12) and 0.05–0.15 m turned
            (off: 0.11–0.20). Backing the reach out between the touch-down and the release: the same 8/10 turned
            (the fall stayed).
        hold_gain_scale: the walk's ``upper_body_gain_scale`` while carrying (the arm controller's torques replace
            that PD on the waist pitch and the arms; kept for the walk's configuration)
            (the walk's ``upper_body_gain_scale`` during the carry).
        ramp_s: torque ramp from the stance to the carry walk (s).
        release_hold_s: the rollout ends this long after the reference's release (s).
        pick_up_reach_gain, pick_up_reach_limit_m: the pick-up's palm targets are moved by the integral (gain 1/s,
            each palm's offset bounded to the limit, m) of the palms' horizontal position error along their faces
            (perpendicular to the contact normals: the squeeze sets the normal part, the lift the vertical), from
            ``pick_up_reach_lead_s`` before the key frame until ``pick_up_reach_until_s`` after it (reference time,
            s), then held until the carry: the stance alone closed the palms 5–12 cm short of the contacts along the
            approach (through the pipeline) and the box pivoted 20–45° between them as it was lifted. 0 (default):
            off. Measured (``genhoi bench --tasks carry --task-seeds 10 --workers 1``, default image size, load
            ~10–20): off 6/10 (2 falls, 2 drops; mean hand–contact error 0.124 m); gain 2/s, limit 0.12 m, deadband
            0.04 m 6/10 (3 falls, 2 drops; 0.091 m) — seed 5's pick-up saved, seed 0's lost (the box pivoted 27°
            with the palms centred, and the put-down fell); gain 2/s without deadband 3 of the first 6 seeds (the
            palms on their contacts, the box carried higher and farther out, 3 falls after the put-down); with the
            deadband and ``pick_up_squeeze_safety`` 3.5: 5/10 (1 fall, 1 drop; the other misses put down 0.21–0.41 m
            off or not upright). Not on by default on those numbers.
        pick_up_squeeze_safety: the stance's squeeze safety factor during the pick-up (``None``: the stance's own,
            :class:`~.grasp.GraspForceGains`' 1.5).
        grasp_memory_s: the carry's arms squeeze (:class:`~.carry_arms.Squeeze`) when both palms touched the object
            within this long (s) before the switch to the walk (:class:`~.palm_contact_memory.PalmContactMemory`);
            deciding on the switch step's contacts alone, one palm's contact flickered off for that step through the
            pipeline (straight carry seed 5) and the arms let the box fall. Measured (``genhoi bench --tasks
            lift,floor-pickup,carry --task-seeds 10 --workers 1``, main 395adec + this): carry 7/10 → 8/10 (seed 5
            no longer drops; every other trial's results identical), lift and floor-pickup 10/10; turned 30° the
            same 7/10 as without it (its switch never flickered).
        pick_up_reach_deadband_m: only the part of that error beyond this (m) is integrated: the reach corrects the
            gross misses and leaves a pick-up within a few cm as the stance makes it (integrating every error, the
            palms reached the contacts but 3 of the first 6 seeds fell after the put-down, with the box held higher
            and farther out).
        body_clearance: ``whole_body``'s palm-target clearance of the hips during the reach
            (:class:`~.body_clearance.BodyClearance`), off for the carry's floor pick-up (half width 0): measured
            through the pipeline (``genhoi bench --tasks carry --task-seeds 10 --workers 1 --task-object-yaw 30``)
            with ``whole_body``'s default 0.15 m 6/10 (seed 1 fell, seed 4 dropped the box during the walk), off
            8/10, as before that clearance; straight 9/10 either way.
    """

    schedule: CarrySchedule | None = None
    resolve_pin: ResolvePin = ResolvePin.MEASURED_PELVIS
    arms: CarryArmGains = field(default_factory=CarryArmGains)
    carry_max_speed: float = 0.3
    carry_max_yaw_rate: float = 0.4
    arm_observation: UpperBodyObservation = UpperBodyObservation.DEFAULT
    hold_gain_scale: float = 2.0
    carry_arrival_timeout_s: float = 2.0
    put_down_blend_s: float = 1.0
    touch_down_depth_m: float = 0.01
    put_down_orientation_weight: float = 30.0
    put_down_squeeze_safety: float = 1.5
    put_down_orientation_integral_gain: float = 0.0
    put_down_arms: ArmControl = ArmControl.CARRY_ARMS
    put_down_anchor: PutDownAnchor = PutDownAnchor.FEET
    put_down_stance_palms: StancePalms = StancePalms.AFTER_TOUCH_DOWN
    put_down_orientation_integral_limit_rad: float = 0.8
    put_down_reach_limit_m: float = 0.1
    ramp_s: float = 0.3
    release_hold_s: float = 1.5
    pick_up_reach_gain: float = 0.0
    pick_up_reach_limit_m: float = 0.12
    pick_up_reach_deadband_m: float = 0.04
    pick_up_reach_lead_s: float = 0.6
    pick_up_reach_until_s: float = 0.3
    pick_up_squeeze_safety: float | None = None
    grasp_memory_s: float = 0.1
    carry_log: list = field(default_factory=list)
    body_clearance: BodyClearance = field(default_factory=lambda: BodyClearance(half_width_m=0.0))

    name = "whole_body_carry"

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.schedule, dict):
            self.schedule = CarrySchedule(**self.schedule)
        if isinstance(self.arms, dict):
            self.arms = CarryArmGains(**self.arms)
        self.arm_observation = UpperBodyObservation(self.arm_observation)
        self.put_down_arms = ArmControl(self.put_down_arms)
        self.put_down_anchor = PutDownAnchor(self.put_down_anchor)
        self.put_down_stance_palms = StancePalms(self.put_down_stance_palms)
        if self.pick_up_squeeze_safety is not None:
            require_positive("pick_up_squeeze_safety", self.pick_up_squeeze_safety)
            grasp = dataclasses.replace(self.stance.grasp, safety_factor=float(self.pick_up_squeeze_safety))
            self.stance = dataclasses.replace(self.stance, grasp=grasp)
        require_non_negative_fields(self, ("release_hold_s", "pick_up_reach_gain", "pick_up_reach_limit_m",
                                           "put_down_reach_limit_m",
                                           "pick_up_reach_deadband_m", "pick_up_reach_lead_s",
                                           "pick_up_reach_until_s", "grasp_memory_s"))  # fmt: skip
        for name in ("ramp_s", "put_down_blend_s", "carry_arrival_timeout_s", "carry_max_speed", "carry_max_yaw_rate"):
            require_positive(name, getattr(self, name))
        self.contact_memory = PalmContactMemory(self.grasp_memory_s)  # anew at each run's start

    def config(self) -> dict:
        schedule = None if self.schedule is None else dataclasses.asdict(self.schedule)
        arms = {**dataclasses.asdict(self.arms), "lean": self.arms.lean.value}
        return {**super().config(), "schedule": schedule, "arms": arms,
                "carry_max_speed": self.carry_max_speed, "carry_max_yaw_rate": self.carry_max_yaw_rate,
                "arm_observation": self.arm_observation.value, "put_down_arms": self.put_down_arms.value,
                "put_down_anchor": self.put_down_anchor.value,
                "put_down_stance_palms": self.put_down_stance_palms.value,
                "put_down_reach_limit_m": self.put_down_reach_limit_m, "ramp_s": self.ramp_s,
                "grasp_memory_s": self.grasp_memory_s}  # fmt: skip

    def start(self, context: LoopContext) -> None:
        super().start(context)
        # the pick-up's CoM target stays over the support centre: the squeeze lean of whole_body's
        # StanceGains.com_target REFERENCE_FOR_SQUEEZE was measured for lift and floor-pickup, not the carry's pick-up
        self.stance_controller.planned_grasp = None
        # the carry's squeeze without the lift's torsion (the weight's moment about the palms' line): measured with
        # it (``genhoi bench --tasks carry --task-seeds 10``, main 1cf27ce) 5/10 with 3-4 falls 2.5-3.5 s into the
        # put-down, also with the put-down's stance alone without it; without it 9/10, 0 falls
        self.stance_controller.regulator.torsional_friction_m = None
        self.carrying = False
        self.put_down = False
        self.carry_walker: CarryingWalk | None = None
        self.carry_ramp: TorqueRamp | None = None
        self._at_stop_since: float | None = None
        #: the put-down's horizontal palm reach (2,) (m, world): :attr:`put_down_reach_limit_m`
        self.put_down_reach = np.zeros(2)
        #: the pick-up's palm-target offsets (2, 3) (m, world): :attr:`pick_up_reach_gain`
        self.pick_up_offset = np.zeros((2, 3))
        #: each palm's last contact with the object during the stance (:attr:`grasp_memory_s`)
        self.contact_memory = PalmContactMemory(self.grasp_memory_s)
        if self.schedule is not None:
            self.end_s = min(self.end_s, self.schedule.release_s + self.release_hold_s)

    def control(self, context: LoopContext, step: int) -> None:
        schedule = self.schedule
        if schedule is not None and self.put_down:
            super().control(context, step)
            if self.put_down_arms is ArmControl.CARRY_ARMS:
                self._put_down_arm_torques(context, step)
            return None
        if schedule is None:
            return super().control(context, step)
        if not self.carrying:
            if self.phase is Phase.STANCE and self.clock.s >= schedule.carry_start_s:
                self._start_carry(context)
            else:
                if self.phase is Phase.STANCE:
                    self._remember_contacts(context)
                return super().control(context, step)
        data, b = context.data, context.bindings
        assert self.carry_walker is not None and self.carry_ramp is not None
        walker = self.carry_walker
        torque = walker.torques(data, b, step)
        self.clock.s = walker.clock.s
        weight = self.carry_ramp.weight(float(data.time))
        if weight < 1.0:
            stance = self.stance_controller.torques(data, self._stance_target(context, self._stance_index(step), 1.0))
            torque = (1.0 - weight) * stance + weight * torque
        data.ctrl[b.actuator] = np.clip(torque, b.ctrl_low, b.ctrl_high)
        self.carry_log.append((float(data.time), float(walker.clock.s), bool(walker.arrived)))
        loads = foot_loads(context.model, data, self.feet, self.floor_geom)
        # a walk that reached the end of its path but not the arrival radius (the policy barely side-steps with the
        # load: measured stuck 7–8 cm off for 15 s) stops there after carry_arrival_timeout_s
        if walker.clock.s >= walker.clock.stop_time - 1e-9 and not walker.arrived:
            if self._at_stop_since is None:
                self._at_stop_since = float(data.time)
            elif float(data.time) - self._at_stop_since >= self.carry_arrival_timeout_s:
                walker.hold()
                walker.arrived = True
        if self.carry_detector.update(float(data.time), walker.arrived, loads, data.qvel[b.root_dof[:3]]):
            self._start_put_down(context, step)

    def _start_carry(self, context: LoopContext) -> None:
        data, b, model = context.data, context.bindings, context.model
        schedule = self.schedule
        assert schedule is not None and self._trajectory is not None
        trajectory = self._trajectory
        key = int(round(schedule.put_down_s * trajectory.fps))
        clock = ReferenceClock(trajectory.qpos, trajectory.fps, self.walk, None, key)
        clock.s = schedule.carry_start_s
        reference_root, _ = clock.root(clock.s)
        # start from where it stands and end where the reference puts the object down: the offset between the
        # pelvis and the reference at the switch fades out along the walk's path
        offset = data.qpos[b.root_qpos[:2]] - reference_root[:2]
        start, stop = int(round(clock.s * clock.fps)), int(round(clock.stop_time * clock.fps))
        length = max(float(clock.arc[stop] - clock.arc[start]), 1e-9)
        x = np.clip((clock.arc - clock.arc[start]) / length, 0.0, 1.0)
        clock.path = clock.path + (1.0 - x * x * (3.0 - 2.0 * x))[:, None] * offset
        clock.arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(clock.path, axis=0), axis=1))])
        gains = dataclasses.replace(self.walk, upper_body_gain_scale=self.hold_gain_scale,
                                    max_speed=self.carry_max_speed, max_yaw_rate=self.carry_max_yaw_rate)  # fmt: skip
        task = self._task
        mass, friction = (task.object_mass_kg, task.object_friction) if task is not None else (0.0, 1.0)
        arms = CarryArmController(model, b, mass, friction, self.arms)
        arms.reset(data, self._inward_normals(context))
        walker = CarryingWalk(self.policy, clock, gains, float(model.opt.timestep), model, arms)
        held = self._holding_at_switch(context)
        walker.squeeze = Squeeze.HOLD if held else Squeeze.RELEASE
        walker.core.upper_body_observation = self.arm_observation
        joints = data.qpos[b.joint_qpos].copy()
        walker.reset(joints)
        self.carry_walker = walker
        self.carry_arms = arms
        self.carry_detector = HandoverDetector(self.handover, b.robot_mass)
        self._at_stop_since = None
        self.carry_ramp = TorqueRamp(float(data.time), self.ramp_s)
        self.carrying = True
        self.carry_start_time = float(data.time)

    def _remember_contacts(self, context: LoopContext) -> None:
        """Records which palms touch the object now (:attr:`contact_memory`)."""
        b = context.bindings
        if b.has_object:
            reading = read_hand_contacts(context.model, context.data, b.hand_bodies, b.object_body)
            self.contact_memory.update(float(context.data.time), reading.touching)

    def _holding_at_switch(self, context: LoopContext) -> bool:
        """Whether the carry's arms squeeze (:class:`~.carry_arms.Squeeze`): both palms touched the object within
        :attr:`grasp_memory_s` before the switch (a single step's contacts flicker: through the pipeline one palm's
        was absent at the switch while both pressed 11-19 N around it, and the arms let the box fall)."""
        if not context.bindings.has_object:
            return False
        self._remember_contacts(context)
        return self.contact_memory.holding(float(context.data.time))

    def _inward_normals(self, context: LoopContext) -> np.ndarray:
        """``(2, 3)`` world unit vectors from each palm into the object at the switch: the contact normal MuJoCo
        reports for a touching palm (the face it presses), else the palm contact frame's own (−y left, +y right)."""
        data, b = context.data, context.bindings
        frames = data.site_xmat[b.hand_sites].reshape(2, 3, 3)
        normals = np.stack([-frames[0][:, 1], frames[1][:, 1]])
        if b.has_object:
            reading = read_hand_contacts(context.model, data, b.hand_bodies, b.object_body)
            for side in range(2):
                measured = reading.inward_normal[side]
                if reading.touching[side] and float(measured @ normals[side]) > 0.5:
                    normals[side] = measured
        return normals

    def _start_put_down(self, context: LoopContext, step: int) -> None:
        """Back to the stance (no re-solve) on the carry clock: the put-down part of the reference."""
        assert self.carry_walker is not None and self._task is not None
        self.put_down = True
        self.walker = self.carry_walker
        self.clock = self.carry_walker.clock
        put_key = self.schedule.put_down_s * self.clock.fps if self.schedule is not None else self._task.key_frame
        # the squeeze directions of the put-down stance: the palm frames as they are now (the robot has turned)
        data, b = context.data, context.bindings
        palms = np.tile(np.eye(4), (2, 1, 1))
        palms[:, :3, :3] = data.site_xmat[b.hand_sites].reshape(2, 3, 3)
        palms[:, :3, 3] = data.site_xpos[b.hand_sites]
        self._task = dataclasses.replace(self._task, key_frame=int(round(put_key)), resolve=None,
                                         contact_targets=palms)  # fmt: skip
        anchors: tuple[np.ndarray | None, np.ndarray | None] = (None, None)
        if self.put_down_anchor is PutDownAnchor.FEET:  # the reference's feet midpoint onto the robot's
            from .reference_sampling import _sample

            scratch = mujoco.MjData(context.model)
            scratch.qpos[b.robot_qpos] = _sample(self.clock.qpos, self.clock.fps, self.clock.s)
            mujoco.mj_kinematics(context.model, scratch)
            anchors = (scratch.xpos[self.feet, :2].mean(axis=0), data.xpos[self.feet, :2].mean(axis=0))
        self._unplaced_qpos = self.clock.qpos
        self.clock.qpos = _placed_at(self.clock.qpos, self.clock.fps, self.clock.s, data.qpos[b.root_qpos], *anchors)
        # the palms' orientation matters more than in the reach: it keeps the object upright while the robot bends
        grasp = dataclasses.replace(self.stance.grasp, safety_factor=self.put_down_squeeze_safety)
        gains = dataclasses.replace(self.stance, hand_orientation_weight=self.put_down_orientation_weight, grasp=grasp)
        self.stance_controller = StanceController(context.model, b, context.spec, gains)
        self.stance_controller.regulator.torsional_friction_m = None  # as the pick-up's (start)
        blend_s, self.blend_s = self.blend_s, self.put_down_blend_s
        try:
            self._hand_over(context, step)
        finally:
            self.blend_s = blend_s
        self._palms_from_measured(context)
        self._orientation_integral = np.zeros((2, 3))
        if self.schedule is not None:
            self.end_s = self.schedule.release_s + self.release_hold_s

    def _palms_from_measured(self, context: LoopContext) -> None:
        """The put-down's palm targets, from the grasp the robot has at the handover (the palm contact sites and the
        object's pose, MuJoCo state) and the reference's palm motion (forward kinematics of the placed reference):

        - **upright**: over ``put_down_blend_s`` (while the reference waits) both palms turn, about the object's
          centre, by the rotation that brings the object's most vertical axis to the world's: a box that pivoted
          between the palms during the pick-up and the carry is set down flat, not on an edge;
        - **rotation**: from then on the palms turn as the reference's palms turn;
        - **horizontal**: the offset to the reference's palms fades out over ``put_down_blend_s`` (the object goes
          back out in front of the robot before it bends: a leaned-back carry holds it close to the thighs);
        - **height**: the palms move down with the reference's, their offset blended (quintic, from the handover to
          the reference's touch-down) to the one that puts the upright object's lowest point ``touch_down_depth_m``
          below the floor at the touch-down: the object lands when the reference's does, whatever its height in
          the hands.
        """
        from ..reference import quat_to_rotvec
        from .controller import _hand_poses
        from .reference_sampling import _sample

        assert self._stance_qpos is not None and self.schedule is not None
        data, b, model = context.data, context.bindings, context.model
        times = self._stance_s
        reference = np.array([_sample(self.clock.qpos, self.clock.fps, t) for t in times])
        elapsed = self._stance_dt * np.arange(len(times))
        hands = _hand_poses(context.spec, reference)
        measured = np.tile(np.eye(4), (2, 1, 1))
        measured[:, :3, :3] = data.site_xmat[b.hand_sites].reshape(2, 3, 3)
        measured[:, :3, 3] = data.site_xpos[b.hand_sites]
        upright, centre, bottom = np.eye(3), measured[:, :3, 3].mean(axis=0), None
        if b.has_object:
            box = data.xmat[b.object_body].reshape(3, 3)
            centre = data.xpos[b.object_body].copy()
            axis = int(np.argmax(np.abs(box[2])))
            up = box[:, axis] * np.sign(box[2, axis])
            upright = rotation_between(up, np.array([0.0, 0.0, 1.0]))
            # the upright object's lowest point below its centre: the geoms' extent along its up axis
            scratch = mujoco.MjData(model)
            scratch.qpos[b.object_qpos[:3]] = 0.0
            scratch.qpos[b.object_qpos[3:]] = quat_from_matrix(upright @ box)
            mujoco.mj_kinematics(model, scratch)
            bottom = -lowest_point_height(model, scratch, b.object_geoms)
        corrected = measured.copy()
        corrected[:, :3, 3] = centre + (measured[:, :3, 3] - centre) @ upright.T
        corrected[:, :3, :3] = np.einsum("ij,hjk->hik", upright, measured[:, :3, :3])
        quintic = lambda x: 1.0 - x**3 * (10 - 15 * x + 6 * x * x)  # noqa: E731
        keep_fast = quintic(np.clip(elapsed / self.put_down_blend_s, 0.0, 1.0))
        touch = min(int(np.searchsorted(times, self.schedule.put_down_s)), len(times) - 1)
        keep_height = quintic(np.clip(elapsed / max(elapsed[touch], self.put_down_blend_s), 0.0, 1.0))
        start = hands[0].copy()
        if self.put_down_reach_limit_m > 0:  # toward the unplaced reference's put-down (put_down_reach_limit_m)
            planned = _hand_poses(context.spec, _sample(self._unplaced_qpos, self.clock.fps, times[touch])[None])[0]
            reach = (planned[:, :2, 3] - hands[touch, :, :2, 3]).mean(axis=0)
            reach *= min(1.0, self.put_down_reach_limit_m / max(float(np.linalg.norm(reach)), 1e-12))
            hands[:, :, :2, 3] += (1.0 - keep_height)[:, None, None] * reach
            self.put_down_reach = reach
        for side in range(2):
            shift = corrected[side, :3, 3] - start[side, :3, 3]
            hands[:, side, :2, 3] += keep_fast[:, None] * shift[:2]
            landing = shift[2]
            if bottom is not None:  # the palms' height above the upright object's centre, the centre at `bottom`
                above = corrected[side, 2, 3] - centre[2]
                landing = above + bottom - self.touch_down_depth_m - hands[touch, side, 2, 3]
            hands[:, side, 2, 3] += keep_height * shift[2] + (1.0 - keep_height) * landing
            hands[:, side, :3, 3] += keep_fast[:, None] * (measured[side, :3, 3] - corrected[side, :3, 3])
            untilt = quat_to_rotvec(quat_from_matrix(measured[side, :3, :3] @ corrected[side, :3, :3].T))
            for i in range(len(times)):
                turn = hands[i, side, :3, :3] @ start[side, :3, :3].T  # the reference palm's turn since the handover
                hands[i, side, :3, :3] = matrix_from_rotvec(keep_fast[i] * untilt) @ turn @ corrected[side, :3, :3]
        self._stance_hands = hands

    def _put_down_arm_torques(self, context: LoopContext, step: int) -> None:
        """The arms' torques of the put-down from the carry's arm controller (torque-level palm impedance toward the
        stance's palm targets, the squeeze until the reference's touch-down), over the stance's: the stance's
        inverse dynamics do not know the held object's moment on the palms, which tips them as the robot bends."""
        assert self.schedule is not None and self._stance_hands is not None
        data, b = context.data, context.bindings
        targets = self._stance_hands[self._stance_index(step)]
        reading = read_hand_contacts(context.model, data, b.hand_bodies, b.object_body)
        assert self.carry_walker is not None
        released = self.clock.s >= self.schedule.put_down_s or self.carry_walker.squeeze is Squeeze.RELEASE
        squeeze = Squeeze.RELEASE if released else Squeeze.HOLD
        torque = self.carry_arms.torques(data, reading, float(context.model.opt.timestep), targets, squeeze)
        arms = REFERENCE_JOINTS[1:]  # during the ramp too: the walk's arms are this controller's as well
        data.ctrl[b.actuator[arms]] = np.clip(torque[1:], b.ctrl_low[arms], b.ctrl_high[arms])

    def _stance_target(self, context: LoopContext, index: int, rate: float) -> StanceTarget:
        """The stance's target; during the put-down the palms' orientation targets are turned further by the
        integral of their orientation error (``put_down_orientation_integral_gain``, 1/s, each hand's integral
        bounded to ``put_down_orientation_integral_limit_rad``): the stance's dynamics do not know the held
        object's moment on the palms (its weight hanging off the contact line), which otherwise tips the palms and
        the object with them as the robot bends."""
        target = super()._stance_target(context, index, rate)
        if not self.put_down:
            return self._pick_up_reach(context, index, target)
        if self.put_down_arms is ArmControl.CARRY_ARMS and self._stance_palms_off():
            return dataclasses.replace(target, hand_poses=None)
        gain = self.put_down_orientation_integral_gain
        if not self.put_down or target.hand_poses is None or gain == 0 or self.put_down_arms is ArmControl.CARRY_ARMS:
            return target
        data, b = context.data, context.bindings
        poses = np.array(target.hand_poses, dtype=float, copy=True)
        error = rotation_errors(poses[:, :3, :3], data.site_xmat[b.hand_sites].reshape(2, 3, 3))
        integral = self._orientation_integral + error * self._stance_dt
        length = np.linalg.norm(integral, axis=1, keepdims=True)
        limit = self.put_down_orientation_integral_limit_rad / max(gain, 1e-12)
        self._orientation_integral = integral * np.minimum(1.0, limit / np.maximum(length, 1e-12))
        for side in range(2):
            poses[side, :3, :3] = matrix_from_rotvec(gain * self._orientation_integral[side]) @ poses[side, :3, :3]
        return dataclasses.replace(target, hand_poses=poses)

    def _stance_palms_off(self) -> bool:
        """Whether the put-down's stance QP goes without its palm tasks now (:attr:`put_down_stance_palms`)."""
        palms = self.put_down_stance_palms
        if palms is StancePalms.AFTER_TOUCH_DOWN:
            return self.schedule is not None and self.clock.s < self.schedule.put_down_s
        return palms is StancePalms.OFF

    def _pick_up_reach(self, context: LoopContext, index: int, target: StanceTarget) -> StanceTarget:
        """The pick-up's palm targets moved by :attr:`pick_up_offset`: the integral of each palm's position error
        (target − measured contact site, MuJoCo state) along the face's horizontal direction (perpendicular to the
        task's inward normal and to gravity: the squeeze sets the normal part, the lift the vertical) beyond
        ``pick_up_reach_deadband_m``, integrated from ``pick_up_reach_lead_s`` before to ``pick_up_reach_until_s``
        after the key frame (reference time), bounded to ``pick_up_reach_limit_m`` per palm, then held."""
        if target.hand_poses is None or self._task is None or self.key_frame_s is None or self.carrying:
            return target
        gain = self.pick_up_reach_gain
        if gain <= 0.0:
            return target
        from .controller import _inward_normals

        reference_s = float(self._stance_s[index])
        poses = np.array(target.hand_poses, dtype=float, copy=True)
        if self.key_frame_s - self.pick_up_reach_lead_s <= reference_s <= self.key_frame_s + self.pick_up_reach_until_s:
            data, b = context.data, context.bindings
            normals = _inward_normals(self._task)
            along = np.cross(normals, [0.0, 0.0, 1.0])  # horizontal, along each face
            along /= np.maximum(np.linalg.norm(along, axis=1, keepdims=True), 1e-12)
            error = poses[:, :3, 3] - data.site_xpos[b.hand_sites]
            error = np.sum(error * along, axis=1, keepdims=True)
            error = np.sign(error) * np.maximum(np.abs(error) - self.pick_up_reach_deadband_m, 0.0) * along
            offset = self.pick_up_offset + gain * error * self._stance_dt
            length = np.linalg.norm(offset, axis=1, keepdims=True)
            self.pick_up_offset = offset * np.minimum(1.0, self.pick_up_reach_limit_m / np.maximum(length, 1e-12))
        poses[:, :3, 3] += self.pick_up_offset
        return dataclasses.replace(target, hand_poses=poses)

    def _grasp(self, context: LoopContext, hands: np.ndarray | None) -> GraspState | None:
        """The stance's grasp, but none from the reference's touch-down on during the put-down: the squeeze lets
        go and the palms' position servo opens them as the reference releases the object."""
        if self.put_down and self.schedule is not None and self.clock.s >= self.schedule.put_down_s:
            return None
        return super()._grasp(context, hands)

    def finished(self, context: LoopContext, step: int) -> bool:
        if self.schedule is not None and self.carrying and not self.put_down:
            return False
        return super().finished(context, step)


def _placed_at(
    qpos: np.ndarray,
    fps: float,
    s: float,
    root: np.ndarray,
    reference_anchor: np.ndarray | None = None,
    measured_anchor: np.ndarray | None = None,
) -> np.ndarray:
    """``qpos (T, 36)`` (at ``fps``) moved rigidly in the ground plane (a turn about z and a horizontal shift) so that
    at time ``s`` (s) its root has the heading of ``root (7,)`` (position m, quaternion wxyz) and its point
    ``reference_anchor (2,)`` (m, world; default its root) lies at ``measured_anchor (2,)`` (default ``root``'s
    position): the put-down is made where the robot has stopped, not where the reference stopped."""
    from ..reference import quat_multiply, yaw_of

    frame = int(np.clip(round(s * fps), 0, len(qpos) - 1))
    turn = float(yaw_of(root[3:7]) - yaw_of(qpos[frame, 3:7]))
    turn = float(np.arctan2(np.sin(turn), np.cos(turn)))
    c, s_ = np.cos(turn), np.sin(turn)
    rotation = np.array([[c, -s_], [s_, c]])
    source = qpos[frame, :2] if reference_anchor is None else np.asarray(reference_anchor, dtype=float)[:2]
    target = root[:2] if measured_anchor is None else np.asarray(measured_anchor, dtype=float)[:2]
    out = np.array(qpos, dtype=float, copy=True)
    out[:, :2] = (out[:, :2] - source) @ rotation.T + target
    spin = np.array([np.cos(turn / 2), 0.0, 0.0, np.sin(turn / 2)])
    out[:, 3:7] = np.array([quat_multiply(spin, q) for q in qpos[:, 3:7]])
    return out


register_controller("whole_body_carry", CarryingWholeBodyController)

__all__ = ["CarrySchedule", "CarryingWholeBodyController", "StancePalms", "carry_walk_frames"]
