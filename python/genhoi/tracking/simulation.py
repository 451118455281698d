"""The closed loop shared by the controllers: model preparation, the physics loop, recording
and the fall rule. Controllers subclass :class:`SimulatedController` and implement
:meth:`~SimulatedController.start` and :meth:`~SimulatedController.control`."""

from __future__ import annotations

import copy
import time
from abc import abstractmethod
from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import InvalidInputError
from ..robot import RobotSpec, g1_spec
from ..trajectory import Trajectory
from .bindings import SceneBindings, lowest_point_height
from .controller import Controller
from .reference import SampledReference, quat_to_matrix
from .rollout import Rollout
from .task import TrackingTask
from ..validation import require_positive

#: Fall rule: the robot fell when its pelvis z-axis is tilted more than this from the
#: reference pelvis z-axis (rad) ...
FALL_TILT_RAD = 1.0
#: ... or its pelvis is this much lower than the reference pelvis (m).
FALL_DROP_M = 0.35


def hand_object_collision_enabled(model: mujoco.MjModel, bindings: SceneBindings) -> bool:
    """Whether MuJoCo's contype/conaffinity filter lets both hands' geoms collide with at
    least one object geom."""
    if not bindings.has_object:
        return False
    for body in bindings.hand_bodies:
        hand_geoms = np.flatnonzero(model.geom_bodyid == body)
        if not any(
            (model.geom_contype[h] & model.geom_conaffinity[o]) or (model.geom_contype[o] & model.geom_conaffinity[h])
            for h in hand_geoms
            for o in bindings.object_geoms
        ):
            return False
    return True


def prepare_model(model: mujoco.MjModel, timestep: float | None = None) -> mujoco.MjModel:
    """A copy of ``model`` for simulation with ``timestep`` (s) if given. Nothing else changes: the
    contact model (elliptic cones, impedance ratio, the hands' condim and friction) is part of the
    robot's MJCF (``assets/unitree_g1/g1_29dof.xml``), so every model is built with it."""
    sim = copy.copy(model)
    if timestep is not None:
        sim.opt.timestep = require_positive("timestep", timestep)
    return sim


@dataclass
class LoopContext:
    """What a controller sees of the running simulation: ``reference`` is ``trajectory`` sampled at the
    physics steps; ``task`` the run's :class:`TrackingTask` (``None``: the trajectory alone)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    bindings: SceneBindings
    reference: SampledReference
    rng: np.random.Generator
    spec: RobotSpec
    trajectory: Trajectory
    task: TrackingTask | None = None


class SimulatedController(Controller):
    """Base of the MuJoCo controllers: runs ``control`` before every physics step, records at
    ``record_hz``, and applies the fall rule (:data:`FALL_TILT_RAD`, :data:`FALL_DROP_M`)."""

    #: physics timestep (s); ``None`` keeps the model's
    timestep: float | None = None
    #: rate of the controller's decisions (Hz), reported in the rollout
    control_hz: float = 500.0

    def __init__(self, *, hold_s: float = 2.0, record_hz: float = 100.0, stop_on_fall: bool = True):
        if hold_s < 0 or record_hz <= 0:
            raise InvalidInputError(f"hold_s, record_hz: need hold_s >= 0 and record_hz > 0, got {hold_s}, {record_hz}")
        self.hold_s = float(hold_s)
        self.record_hz = float(record_hz)
        self.stop_on_fall = bool(stop_on_fall)

    def _dataclass_post_init(self, **nested: type) -> None:
        """The ``__post_init__`` steps every dataclass controller shares: the checks of ``__init__`` on its
        ``hold_s``, ``record_hz`` and ``stop_on_fall`` fields, then each field ``name=kind`` given as a plain
        ``dict`` (a configuration read back from a report) made a ``kind``."""
        SimulatedController.__init__(self, hold_s=self.hold_s, record_hz=self.record_hz, stop_on_fall=self.stop_on_fall)
        for name, kind in nested.items():
            value = getattr(self, name)
            if isinstance(value, dict):
                setattr(self, name, kind(**value))

    # -- hooks -----------------------------------------------------------------------------
    @abstractmethod
    def start(self, context: LoopContext) -> None:
        """Sets the initial ``data.qpos``/``qvel`` of the robot and any controller state."""

    @abstractmethod
    def control(self, context: LoopContext, step: int) -> None:
        """Sets ``data.ctrl`` (and ``data.qfrc_applied`` if used) before physics step ``step``."""

    def default_duration(self, trajectory: Trajectory) -> float:
        """Simulated time (s) when ``run`` gets no ``duration_s``: the trajectory plus ``hold_s``."""
        return trajectory.duration + self.hold_s

    def current_reference(self, context: LoopContext, step: int) -> np.ndarray:
        """``(36,)`` the reference configuration the controller tracks at ``step`` (recorded, and
        the fall rule's reference); default: the trajectory at the step's time."""
        return context.reference.qpos[step]

    def reference_time(self, context: LoopContext, step: int) -> float:
        """Reference time (s) the controller tracks at ``step``; default: the step's time."""
        return float(context.reference.times[step])

    def finished(self, context: LoopContext, step: int) -> bool:
        """Whether the rollout is complete before its duration (default: never)."""
        return False

    def rollout_fields(self) -> dict:
        """Extra :class:`Rollout` fields of the controller (e.g. phase times), after the loop."""
        return {}

    def config(self) -> dict:
        """Plain-value configuration for reports."""
        return {"hold_s": self.hold_s, "record_hz": self.record_hz, "stop_on_fall": self.stop_on_fall}

    # -- the loop --------------------------------------------------------------------------
    def run(
        self,
        model: mujoco.MjModel,
        trajectory: Trajectory,
        object_support_height: float,
        *,
        seed: int = 0,
        duration_s: float | None = None,
        spec: RobotSpec | None = None,
        task: TrackingTask | None = None,
    ) -> Rollout:
        if task is not None and not isinstance(task, TrackingTask):
            raise InvalidInputError(f"task: expected a TrackingTask, got {type(task).__name__}")
        spec = spec or g1_spec()
        if tuple(trajectory.joint_names) != tuple(spec.joint_names):
            raise InvalidInputError("trajectory: joint_names differ from the robot's joint order")
        if not np.isfinite(object_support_height):
            raise InvalidInputError(f"object_support_height: must be finite, got {object_support_height}")
        sim = prepare_model(model, self.timestep)
        bindings = SceneBindings.of(sim, spec)
        data = mujoco.MjData(sim)
        dt = float(sim.opt.timestep)
        duration = self.default_duration(trajectory) if duration_s is None else float(duration_s)
        require_positive("duration_s", duration)
        steps = int(round(duration / dt))
        record_every = max(1, int(round(1.0 / (self.record_hz * dt))))
        reference = SampledReference.of(trajectory, dt, steps + 1)
        context = LoopContext(sim, data, bindings, reference, np.random.default_rng(seed), spec, trajectory, task)
        mujoco.mj_resetData(sim, data)
        self.start(context)
        mujoco.mj_forward(sim, data)

        records = _Recorder(sim, bindings, object_support_height)
        fell, fall_time = False, None
        wall_start = time.perf_counter()
        for step in range(steps + 1):
            done = step == steps or self.finished(context, step)
            if step % record_every == 0 or done:
                current = self.current_reference(context, step)
                records.add(data, current, self.reference_time(context, step))
                if not fell and _fallen(data, bindings, current):
                    fell, fall_time = True, float(data.time)
                    if self.stop_on_fall:
                        break
            if done:
                break
            self.control(context, step)
            mujoco.mj_step(sim, data)
        wall = time.perf_counter() - wall_start
        return records.rollout(
            fell=fell,
            fall_time=fall_time,
            controller=self.name,
            seed=seed,
            timestep=dt,
            control_hz=self.control_hz,
            wall_time_s=wall,
            config=self.config(),
            **self.rollout_fields(),
        )


def _fallen(data: mujoco.MjData, bindings: SceneBindings, reference_qpos: np.ndarray) -> bool:
    pelvis_up = data.xmat[bindings.root_body].reshape(3, 3)[:, 2]
    reference_up = quat_to_matrix(reference_qpos[3:7])[:, 2]
    tilt = np.arccos(np.clip(pelvis_up @ reference_up, -1.0, 1.0))
    drop = reference_qpos[2] - data.qpos[bindings.root_qpos[2]]
    return bool(tilt > FALL_TILT_RAD or drop > FALL_DROP_M)


class _Recorder:
    def __init__(self, model: mujoco.MjModel, bindings: SceneBindings, support_height: float):
        self.model, self.bindings, self.support_height = model, bindings, float(support_height)
        self.rows: dict[str, list] = {k: [] for k in ("t", "q", "r", "s", "o", "low", "hand", "touch", "force")}
        self._force = np.zeros(6)
        #: positions (palm sites, the object's lowest point) are forward kinematics of the recorded
        #: ``qpos``: after ``mj_step`` the data's own ``site_xpos``/``geom_xpos`` are one step old
        self._kinematics = mujoco.MjData(model)

    def add(self, data: mujoco.MjData, reference_qpos: np.ndarray, reference_time: float) -> None:
        b, rows = self.bindings, self.rows
        scratch = self._kinematics
        scratch.qpos[:] = data.qpos
        mujoco.mj_kinematics(self.model, scratch)
        rows["t"].append(data.time)
        rows["s"].append(reference_time)
        rows["q"].append(data.qpos[b.robot_qpos].copy())
        rows["r"].append(reference_qpos.copy())
        rows["hand"].append(scratch.site_xpos[b.hand_sites].copy())
        touch = np.zeros(2, dtype=bool)
        force = np.zeros(2)
        if b.has_object:
            rows["o"].append(data.qpos[b.object_qpos].copy())
            rows["low"].append(lowest_point_height(self.model, scratch, b.object_geoms))
            if data.ncon:
                geoms = data.contact.geom[: data.ncon]
                bodies = self.model.geom_bodyid[geoms]
                for side, hand in enumerate(b.hand_bodies):
                    hits = np.flatnonzero(
                        ((bodies[:, 0] == hand) & (bodies[:, 1] == b.object_body))
                        | ((bodies[:, 1] == hand) & (bodies[:, 0] == b.object_body))
                    )
                    for contact in hits:
                        mujoco.mj_contactForce(self.model, data, int(contact), self._force)
                        force[side] += abs(self._force[0])
                    touch[side] = len(hits) > 0
        else:
            rows["o"].append(np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))
            rows["low"].append(self.support_height)
        rows["touch"].append(touch)
        rows["force"].append(force)

    def rollout(self, **scalars) -> Rollout:
        rows = self.rows
        times = np.asarray(rows["t"], dtype=float)
        return Rollout(
            times=times - times[0],
            qpos=np.asarray(rows["q"]),
            reference_qpos=np.asarray(rows["r"]),
            reference_times=np.asarray(rows["s"], dtype=float),
            object_pose=np.asarray(rows["o"]),
            object_lowest_height=np.asarray(rows["low"], dtype=float),
            hand_positions=np.asarray(rows["hand"]),
            hand_object_contact=np.asarray(rows["touch"], dtype=bool),
            hand_object_force=np.asarray(rows["force"]),
            object_support_height=self.support_height,
            **scalars,
        )


__all__ = [
    "SimulatedController",
    "LoopContext",
    "prepare_model",
    "hand_object_collision_enabled",
    "FALL_TILT_RAD",
    "FALL_DROP_M",
]
