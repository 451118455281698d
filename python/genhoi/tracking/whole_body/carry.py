"""``whole_body`` with a carry (issue 14, ``carry`` task): walk, pick up, **walk with the object**, put it down.

:class:`CarryingWholeBodyController` is the ``whole_body`` controller (:mod:`.controller`, unchanged) with one more
phase between two stance phases, given the reference times of the carry (:class:`CarrySchedule`):

1. walk, handover, stance: as ``whole_body`` — reach, squeeze, lift (the reference up to ``carry_start_s``);
2. **carry** (from the reference time ``carry_start_s``): the holosoma locomotion policy drives the legs and the
   waist yaw/roll along the reference root path (a :class:`~.walk.ReferenceClock` whose stop is sought before
   ``put_down_s``, the path shifted by the pelvis offset at the switch), the torques ramped from the stance's over
   ``ramp_s``; the waist pitch and the arms hold the posture measured at the switch with the palms pressed
   ``squeeze_m`` further into the object along their contact normals (joint targets from one IK solve; the
   policy's upper-body PD with gravity/bias feed-forward, :class:`~genhoi.tracking.policy.LocomotionCore`), plus
   each hand's share of the object's weight fed forward through the palm Jacobians (``τ = Jᵀ (m g / 2) ẑ``);
3. once the walk has arrived, the **stance** again (:meth:`WholeBodyController._hand_over` from the carry clock,
   no re-solve): the put-down part of the reference (lowering, release); the rollout ends ``release_hold_s`` after
   ``release_s`` (the stance cannot step, so the reference's step back is not executed).

Torques only, inside ``ctrlrange``; nothing applied to the object.

Measured (``benches/eval_carry.py 0 1 2 3 4``, the demonstrator's true carry of the floor box at 1.8 m to the
default target): 0/5 — no fall, the robot walks to the put-down stance, but the box slips out of the palms within
0.3–1 s of walking (the palms spread apart and ride up the box: a joint-space PD hold does not keep the squeeze
under the gait's accelerations). Next: keep the stance's grasp-force regulation on the arms while walking.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ...errors import InvalidInputError
from ...validation import require_at_most, require_band, require_non_negative_fields, require_positive
from ..controller import register_controller
from ..policy import REFERENCE_JOINTS
from ..simulation import LoopContext
from .controller import Phase, WholeBodyController
from .grasp import GRAVITY
from .handover import TorqueRamp
from .walk import ReferenceClock, WalkPhase


#: :meth:`CarrySchedule.from_reference`: the root's horizontal speed (m/s) above which the reference walks, how
#: long before the walking run the carry phase starts (s), how long before the end of the put-down the object is
#: taken to touch down (s)
WALKING_SPEED = 0.08
STEP_TRAVEL_M = 0.2
WALK_LEAD_S = 0.2
RELEASE_BEFORE_S = 1.4


@dataclass(frozen=True)
class CarrySchedule:
    """Reference times (s) of the carry: the walk with the object starts at ``carry_start_s``, the object touches
    down at ``put_down_s``, the palms have let go at ``release_s``."""

    carry_start_s: float
    put_down_s: float
    release_s: float

    def __post_init__(self) -> None:
        require_band("carry_start_s", self.carry_start_s, "put_down_s", self.put_down_s)
        require_at_most("put_down_s", self.put_down_s, "release_s", self.release_s)

    @staticmethod
    def from_reference(qpos: np.ndarray, fps: float, key_frame: int) -> CarrySchedule:
        """The schedule read off a carry motion ``qpos (T, 36)`` at ``fps`` (Hz) with its first contact at
        ``key_frame``: the carry walk is the longest run after the key frame with the root's horizontal speed above
        ``WALKING_SPEED`` (m/s, 0.15 s smoothing); it starts ``WALK_LEAD_S`` before that run; the put-down ends at
        the next such run travelling more than ``STEP_TRAVEL_M`` (the step back) or at the end; the touch-down is
        ``RELEASE_BEFORE_S`` before that."""
        qpos = np.asarray(qpos, dtype=float)
        if qpos.ndim != 2 or len(qpos) < 3 or not fps > 0:
            raise InvalidInputError("qpos, fps: need a (T, 36) motion with T >= 3 and fps > 0")
        from .walk import _smooth

        path = _smooth(qpos[:, :2], 0.15 * fps)
        speed = np.linalg.norm(np.gradient(path, axis=0), axis=1) * fps
        moving = speed > WALKING_SPEED
        moving[: int(key_frame) + 1] = False
        runs, start = [], None
        for frame, flag in enumerate(np.append(moving, False)):
            if flag and start is None:
                start = frame
            elif not flag and start is not None:
                runs.append((start, frame - 1))
                start = None
        if not runs:
            raise InvalidInputError("qpos: no walk after the key frame (not a carry motion)")
        walk = max(runs, key=lambda run: run[1] - run[0])
        # the step back: the next run that travels STEP_TRAVEL_M (the bend down to the put-down moves the pelvis a
        # little too)
        after = [
            run for run in runs if run[0] > walk[1] and np.linalg.norm(path[run[1]] - path[run[0]]) > STEP_TRAVEL_M
        ]
        end = after[0][0] if after else len(qpos) - 1
        carry_start = max(walk[0] / fps - WALK_LEAD_S, (int(key_frame) + 1) / fps)
        release = end / fps
        put_down = max(release - RELEASE_BEFORE_S, walk[1] / fps)
        return CarrySchedule(carry_start, put_down, release)


@dataclass
class CarryingWholeBodyController(WholeBodyController):
    """``whole_body`` plus the carry phase (module docstring).

    Attributes:
        schedule: the :class:`CarrySchedule` (required to carry; without it this is ``whole_body``).
        squeeze_m: how far (m) the arms' hold targets press each palm into the object along its contact normal.
        hold_gain_scale: multiplies the policy's PD gains of the waist pitch, shoulders and elbows while carrying
            (the walk's ``upper_body_gain_scale`` during the carry).
        ramp_s: torque ramp from the stance to the carry walk (s).
        release_hold_s: the rollout ends this long after the reference's release (s).
    """

    schedule: CarrySchedule | None = None
    squeeze_m: float = 0.03
    hold_gain_scale: float = 2.0
    ramp_s: float = 0.3
    release_hold_s: float = 1.5
    carry_log: list = field(default_factory=list)

    name = "whole_body_carry"

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.schedule, dict):
            self.schedule = CarrySchedule(**self.schedule)
        require_non_negative_fields(self, ("squeeze_m", "release_hold_s"))
        require_positive("ramp_s", self.ramp_s)

    def config(self) -> dict:
        schedule = None if self.schedule is None else dataclasses.asdict(self.schedule)
        return {**super().config(), "schedule": schedule, "squeeze_m": self.squeeze_m, "ramp_s": self.ramp_s}

    def start(self, context: LoopContext) -> None:
        super().start(context)
        self.carrying = False
        self.put_down = False
        self.carry_walker: WalkPhase | None = None
        self.carry_ramp: TorqueRamp | None = None
        if self.schedule is not None:
            self.end_s = min(self.end_s, self.schedule.release_s + self.release_hold_s)

    def control(self, context: LoopContext, step: int) -> None:
        schedule = self.schedule
        if schedule is None or self.put_down:
            return super().control(context, step)
        if not self.carrying:
            if self.phase is Phase.STANCE and self.clock.s >= schedule.carry_start_s:
                self._start_carry(context)
            else:
                return super().control(context, step)
        data, b = context.data, context.bindings
        assert self.carry_walker is not None and self.carry_ramp is not None
        walker = self.carry_walker
        torque = walker.torques(data, b, step) + self._weight_feedforward(context)
        self.clock.s = walker.clock.s
        weight = self.carry_ramp.weight(float(data.time))
        if weight < 1.0:
            stance = self.stance_controller.torques(data, self._stance_target(context, self._stance_index(step), 1.0))
            torque = (1.0 - weight) * stance + weight * torque
        data.ctrl[b.actuator] = np.clip(torque, b.ctrl_low, b.ctrl_high)
        self.carry_log.append((float(data.time), float(walker.clock.s), bool(walker.arrived)))
        if walker.arrived:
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
        clock.path = clock.path + (data.qpos[b.root_qpos[:2]] - reference_root[:2])  # start from where it stands
        gains = dataclasses.replace(self.walk, upper_body_gain_scale=self.hold_gain_scale)
        walker = WalkPhase(self.policy, clock, gains, float(model.opt.timestep))
        joints = data.qpos[b.joint_qpos].copy()
        walker.reset(joints)
        walker.upper_body_targets = self._squeeze_posture(context)[REFERENCE_JOINTS]
        self.carry_walker = walker
        self.carry_ramp = TorqueRamp(float(data.time), self.ramp_s)
        self.carrying = True
        self.carry_start_time = float(data.time)

    def _squeeze_posture(self, context: LoopContext) -> np.ndarray:
        """``(29,)`` the measured joints with the arms re-solved (core IK) so that each palm sits ``squeeze_m``
        deeper along its inward contact normal (the task's palm frames: −y left, +y right)."""
        from ...optimize import solve_ik
        from ...robot import Robot
        from ...sim.posture import ARM_JOINTS, palm_target

        data, b = context.data, context.bindings
        robot = Robot(context.spec)
        qpos = data.qpos[b.robot_qpos].copy()
        task = self._task
        if task is None or self.squeeze_m == 0:
            return qpos[7:]
        palms = robot.hand_poses(qpos)
        normals = np.stack([-task.contact_targets[0, :3, 1], task.contact_targets[1, :3, 1]])
        targets = [palm_target(robot, hand, palms[hand, :3, 3] + self.squeeze_m * normals[hand], palms[hand, :3, :3])
                   for hand in range(2)]  # fmt: skip
        solved = np.asarray(solve_ik(robot, qpos, targets, ARM_JOINTS, max_iterations=30).qpos)
        reached = robot.hand_poses(solved)[:, :3, 3]
        #: the palms' distance (m) at the switch and in the squeezed hold posture
        self.squeeze_gaps = (float(np.linalg.norm(palms[0, :3, 3] - palms[1, :3, 3])),
                             float(np.linalg.norm(reached[0] - reached[1])))  # fmt: skip
        return solved[7:]

    def _weight_feedforward(self, context: LoopContext) -> np.ndarray:
        """``(29,)`` joint torques (N·m) that carry each hand's half of the object's weight: ``Jᵀ (m g / 2) ẑ``
        over the arm joints (the palm contact sites' translational Jacobians)."""
        model, data, b = context.model, context.data, context.bindings
        torque = np.zeros(len(b.joint_dof))
        task = self._task
        if task is None or not b.has_object:
            return torque
        jacobian = np.zeros((3, model.nv))
        force = np.array([0.0, 0.0, task.object_mass_kg * GRAVITY / 2])
        for site in b.hand_sites:
            mujoco.mj_jacSite(model, data, jacobian, None, int(site))
            torque += jacobian[:, b.joint_dof].T @ force
        upper = np.zeros(len(b.joint_dof), dtype=bool)
        upper[REFERENCE_JOINTS] = True
        upper[REFERENCE_JOINTS[0]] = False  # the waist pitch stays with the posture PD
        return np.where(upper, torque, 0.0)

    def _start_put_down(self, context: LoopContext, step: int) -> None:
        """Back to the stance (no re-solve) on the carry clock: the put-down part of the reference."""
        assert self.carry_walker is not None and self._task is not None
        self.put_down = True
        self.walker = self.carry_walker
        self.clock = self.carry_walker.clock
        put_key = self.schedule.put_down_s * self.clock.fps if self.schedule is not None else self._task.key_frame
        self._task = dataclasses.replace(self._task, key_frame=int(round(put_key)), resolve=None)
        self._hand_over(context, step)
        if self.schedule is not None:
            self.end_s = self.schedule.release_s + self.release_hold_s

    def finished(self, context: LoopContext, step: int) -> bool:
        if self.schedule is not None and self.carrying and not self.put_down:
            return False
        return super().finished(context, step)


register_controller("whole_body_carry", CarryingWholeBodyController)

__all__ = ["CarrySchedule", "CarryingWholeBodyController"]
