"""The paper's evaluation in one command (``genhoi bench``).

- **Table II**: objects × distances (1.0 … 2.0 m, step 0.25) × trials for the methods ``raw``
  (track the recovered motion, ExoActor-style), ``no-smoothing``, ``no-contact-detection``,
  ``no-inward-bias`` and ``full``. As in the paper, one video is generated per object and
  distance and each method is executed ``trials`` times on it; trials differ by the controller's
  seed. With ``whole_body`` (default) the seed perturbs the initial joints and the real walk is
  the root-tracking error (the paper's main failure cause); with the ``assisted`` evaluation aid
  the seed draws an artificial root-tracking noise (``ROOT_NOISE_M``) instead.
- **Table IV**: one reference video per object at 1.5 m, evaluated at new distances (0.5, 1.0,
  2.0, 2.5, 3.0 m) by steerable re-targeting (the constraints are object-frame, so the same
  recovered motion is re-optimized for the moved object) versus raw tracking. Each trial places the
  object at the evaluation distance moved by a seeded offset (:func:`table4_placement`: uniform within
  ±``TABLE4_OFFSET_M`` along and across the approach, ±``TABLE4_YAW_DEG`` about +z, drawn from the
  trial's seed, the same for every method and distance of that trial); the re-targeting is given the
  moved pose (the twin knows where the object is), so the trials differ in the terminal solve and the
  walk as well as in the controller's seed, and a cell's count measures more than one placement.
- **Tasks** (``--tasks lift,floor-pickup``, issue 14; instead of Tables II and IV): the box per task
  (:class:`~genhoi.config.TaskName`) at ``task_distance``, one video per seed (``task_seeds`` seeds
  ``seed … seed + task_seeds − 1``, the demonstrator's seeds of ``genhoi run --task T --seed S``), the
  ``full`` method through the whole pipeline, one execution each: ``tasks.md`` counts successes, falls and
  drops per task.

Everything runs on the offline backends. To keep the protocol fast the demonstrator's video is
rendered lazily: the offline key-frame selector, depth emulator and hand emulator read only the
frames they need (the sampled tiles and the key frame's neighbours), rendered exactly as
``genhoi run`` renders them. Each job (one video) is cached as ``cache/<job>-<fingerprint>.json``
(:mod:`genhoi.bench_cache`: keyed by every setting of the job and the genhoi version, validated on
read): a rerun skips finished jobs (resumable) and recomputes any whose entry is missing, of other
settings or corrupt. Jobs run on local processes (``--workers``) or on Ray
(``--executor ray``, optional extra ``ray``), with the same job function.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import bench_cache
from .errors import InvalidInputError
from .config import ControllerName, Method, RunConfig, SceneConfig, TaskName, TrackingConfig, as_member, set_members
from .tracking.task import ResolvePolicy
from .optimize import RootPath, TerminalParams
from .retime import RetargetTiming
from .trajectory import MOTION_FPS
from .io import write_json
from .objects import OBJECT_NAMES
from .worker_pool import run_in_pool, signals_deferred, signals_raise
from .bench_tables import (
    TABLE2_DISTANCES,
    TABLE4_DISTANCES,
    TABLE4_REFERENCE_DISTANCE,
    table2,
    table4,
    task_table,
    write_tables,
)

if TYPE_CHECKING:
    import mujoco

    from .scene.spec import Scene
    from .sim.carry import CarryTarget
    from .sim.demonstration import Demonstration
    from .sim.truth import RenderedTruth
    from .robot import Robot

OBJECTS = OBJECT_NAMES
METHODS = tuple(m.value for m in Method)
#: σ of the root-tracking noise of the assisted controller in the bench trials (m); whole_body
#: and policy walk for real and get none.
ROOT_NOISE_M = 0.02
#: the methods of Table IV (raw tracking against the re-targeted ``full``)
TABLE4_METHODS = ("raw", "full")
#: bound of a Table IV trial's object offset along world x and y (m) and of its yaw (deg):
#: :func:`table4_placement`
TABLE4_OFFSET_M = 0.03
TABLE4_YAW_DEG = 5.0


def table4_placement(object_pose: np.ndarray, trial_seed: int) -> tuple[np.ndarray, tuple[float, float, float]]:
    """A Table IV trial's object pose: ``object_pose`` (4×4 world from object, the evaluation distance's)
    moved by ``(dx, dy)`` uniform in ±``TABLE4_OFFSET_M`` (m, world x and y) and turned by a yaw uniform in
    ±``TABLE4_YAW_DEG`` (deg, about world +z through the centroid), drawn from ``trial_seed``. Returns
    ``(pose (4, 4), (dx m, dy m, yaw deg))``; its support stand follows the pose (:class:`genhoi.scene.Scene`)."""
    from .pipeline import turned_pose

    rng = np.random.default_rng([int(trial_seed), 4])  # stream 4: the placement, apart from the controller's
    dx, dy = rng.uniform(-TABLE4_OFFSET_M, TABLE4_OFFSET_M, size=2)
    yaw = float(rng.uniform(-TABLE4_YAW_DEG, TABLE4_YAW_DEG))
    pose = turned_pose(np.asarray(object_pose, dtype=float), yaw)
    pose[:2, 3] += (dx, dy)
    return pose, (float(dx), float(dy), yaw)


@dataclass(frozen=True)
class BenchConfig:
    """What ``genhoi bench`` evaluates."""

    objects: tuple[str, ...] = OBJECTS
    distances: tuple[float, ...] = TABLE2_DISTANCES
    trials: int = 3
    methods: tuple[str, ...] = METHODS
    #: run Table II (``--no-table2``: only Table IV and the azimuth sweep)
    table2: bool = True
    table4: bool = True
    table4_distances: tuple[float, ...] = TABLE4_DISTANCES
    table4_trials: int = 10
    #: Table IV's methods: ``raw`` (track the recorded motion) and/or ``full`` (re-targeted)
    table4_methods: tuple[str, ...] = TABLE4_METHODS
    #: how Table IV's re-targeting covers the changed walking distance (:class:`~genhoi.retime.RetargetTiming`)
    table4_timing: RetargetTiming = RetargetTiming.RETIMED
    azimuths: tuple[float, ...] = ()
    azimuth: float = 30.0
    seed: int = 0
    workers: int = 2
    executor: str = "local"
    width: int = 640
    height: int = 480
    root_path: RootPath = RootPath.SIMILARITY
    controller: ControllerName = ControllerName.WHOLE_BODY
    resolve: ResolvePolicy = ResolvePolicy.ON
    #: the task table (issue 14) instead of Tables II and IV: these tasks, ``task_seeds`` videos each, the box at
    #: ``task_distance`` (m) turned ``task_object_yaw_deg`` (deg) about z
    tasks: tuple[TaskName, ...] = ()
    task_seeds: int = 10
    task_distance: float = 1.8
    task_object_yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        from .tracking import controller_names

        object.__setattr__(self, "tasks", tuple(as_member(TaskName, task, "tasks") for task in self.tasks))
        if not (np.isfinite(self.task_distance) and self.task_distance > 0):
            raise InvalidInputError(f"task_distance: must be a positive distance (m), got {self.task_distance}")
        if not np.isfinite(self.task_object_yaw_deg):
            raise InvalidInputError(f"task_object_yaw_deg: must be finite, got {self.task_object_yaw_deg}")

        set_members(self, "", controller=ControllerName)
        if self.controller.value not in controller_names():
            raise InvalidInputError(f"controller: one of {controller_names()}, got '{self.controller.value}'")
        set_members(self, "", resolve=ResolvePolicy, table4_timing=RetargetTiming)
        if self.root_path not in {path.value for path in RootPath}:
            raise InvalidInputError(f"root_path: one of {[p.value for p in RootPath]}, got '{self.root_path}'")
        object.__setattr__(self, "root_path", RootPath(self.root_path))
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown or not self.methods:
            raise InvalidInputError(f"methods: one or more of {list(METHODS)}, got {list(self.methods)}")
        if not self.table4_methods or any(m not in TABLE4_METHODS for m in self.table4_methods):
            raise InvalidInputError(
                f"table4_methods: one or more of {list(TABLE4_METHODS)}, got {list(self.table4_methods)}"
            )
        unknown = [o for o in self.objects if o not in OBJECTS]
        if unknown or not self.objects:
            raise InvalidInputError(f"objects: one or more of {list(OBJECTS)}, got {list(self.objects)}")
        for name in ("distances", "table4_distances"):
            values = getattr(self, name)
            if not values or not all(isinstance(v, (int, float)) and np.isfinite(v) and v > 0 for v in values):
                raise InvalidInputError(f"{name}: one or more positive finite distances (m), got {list(values)}")
        if not all(isinstance(v, (int, float)) and np.isfinite(v) for v in (*self.azimuths, self.azimuth)):
            raise InvalidInputError(f"azimuths: finite angles (deg), got {list(self.azimuths)}")
        for name in ("trials", "table4_trials", "workers", "width", "height", "task_seeds"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InvalidInputError(f"{name}: must be an integer ≥ 1, got {value!r}")
        if self.width < 16 or self.height < 16:
            raise InvalidInputError(f"width/height: must be ≥ 16 px, got {self.width}×{self.height}")
        if self.executor not in ("local", "ray"):
            raise InvalidInputError(f"executor: 'local' or 'ray', got '{self.executor}'")


@dataclass(frozen=True)
class Job:
    """One video and every trial evaluated on it."""

    table: str  # "table2", "table4", "azimuth" or "tasks"
    object_name: str
    distance: float
    azimuth: float
    seed: int
    methods: tuple[str, ...]
    trials: int
    eval_distances: tuple[float, ...] = ()
    width: int = 640
    height: int = 480
    root_path: RootPath = RootPath.SIMILARITY
    controller: ControllerName = ControllerName.WHOLE_BODY
    resolve: ResolvePolicy = ResolvePolicy.ON
    task: TaskName = TaskName.LIFT
    object_yaw_deg: float = 0.0
    #: Table IV's re-targeting timing (:class:`~genhoi.retime.RetargetTiming`; unused by the other tables)
    timing: RetargetTiming = RetargetTiming.RETIMED

    def __post_init__(self) -> None:
        set_members(self, "", task=TaskName, root_path=RootPath, controller=ControllerName, resolve=ResolvePolicy,
                    timing=RetargetTiming)  # fmt: skip

    @property
    def key(self) -> str:
        extra = f"_az{self.azimuth:g}" if self.table == "azimuth" else ""
        if self.table == "tasks":
            extra = f"_{self.task.value}_yaw{self.object_yaw_deg:g}"
        unresolved = self.controller is ControllerName.WHOLE_BODY and self.resolve is ResolvePolicy.OFF
        execution = self.controller.value + ("_noresolve" if unresolved else "")
        return (
            f"{self.table}_{self.object_name}_{self.distance:g}{extra}_s{self.seed}_{self.root_path.value}_{execution}"
        )

    def run_config(self, distance: float | None = None, seed: int | None = None) -> RunConfig:
        """The run configuration of this job's video (or of an evaluation placement at ``distance``, a trial's
        ``seed``): the offline backends, no rollout video, the job's controller (the ``assisted`` evaluation aid
        with the bench's root noise: ``whole_body`` and ``policy`` walk for real)."""
        noise = ROOT_NOISE_M if self.controller is ControllerName.ASSISTED else 0.0
        return RunConfig(
            scene=SceneConfig(
                object_name=self.object_name,
                distance=self.distance if distance is None else distance,
                azimuth_deg=self.azimuth,
                width=self.width,
                height=self.height,
                task=self.task,
                object_yaw_deg=self.object_yaw_deg,
            ),
            tracking=TrackingConfig(controller=self.controller, resolve=self.resolve, root_noise_m=noise),
            root_path=self.root_path,
            seed=self.seed if seed is None else seed,
            render_rollout=False,
        )


def plan(config: BenchConfig) -> list[Job]:
    """The jobs of the protocol, in a deterministic order."""
    if config.tasks:
        return [Job("tasks", "box", config.task_distance, config.azimuth, config.seed + index, ("full",), 1,
                    width=config.width, height=config.height, root_path=config.root_path,
                    controller=config.controller, resolve=config.resolve, task=task,
                    object_yaw_deg=config.task_object_yaw_deg)
                for task in config.tasks for index in range(config.task_seeds)]  # fmt: skip
    jobs = []
    for object_index, name in enumerate(config.objects):
        for distance_index, distance in enumerate(config.distances if config.table2 else ()):
            seed = config.seed + 1000 * object_index + distance_index
            jobs.append(Job("table2", name, distance, config.azimuth, seed, config.methods, config.trials,
                            width=config.width, height=config.height, root_path=config.root_path,
                            controller=config.controller, resolve=config.resolve))  # fmt: skip
        if config.table4:
            jobs.append(Job("table4", name, TABLE4_REFERENCE_DISTANCE, config.azimuth, config.seed + 1000 * object_index
                            + 500, tuple(config.table4_methods), config.table4_trials, tuple(config.table4_distances),
                            config.width, config.height, config.root_path, config.controller,
                            config.resolve, timing=config.table4_timing))  # fmt: skip
        for azimuth in config.azimuths:
            seed = config.seed + 1000 * object_index + 700
            jobs.append(Job("azimuth", name, TABLE4_REFERENCE_DISTANCE, azimuth, seed,
                            ("full",), config.trials, width=config.width, height=config.height,
                            root_path=config.root_path, controller=config.controller,
                            resolve=config.resolve))  # fmt: skip
    return jobs


@dataclass
class TrialRecord:
    """One execution (one row of ``results.json``)."""

    table: str
    object: str
    distance: float
    method: str
    trial: int
    seed: int
    success: bool
    lift_duration_s: float
    hand_contact_error_m: float | None
    fell: bool
    root_error_mean_m: float | None
    azimuth: float
    video_distance: float
    timings_s: dict = field(default_factory=dict)
    error: str | None = None  #: why the pipeline stopped before tracking (then ``success`` is False)
    controller: str = ""
    fall_time_s: float | None = None
    resolve_ran: bool = False
    root_correction: list[float] | None = None
    #: horizontal pelvis distance from the walk's goal at the handover (m; ``whole_body``)
    arrival_root_error_m: float | None = None
    handover_time_s: float | None = None
    torque_saturation: float = 0.0
    real_time_factor: float | None = None
    #: times the object fell back below the lift threshold after being lifted
    object_drops: int = 0
    task: str = TaskName.LIFT.value
    #: ``carry``: the object's final horizontal distance from the target (m; ``object_drops`` are then the drops
    #: during the carry and ``success`` the carry's: :func:`genhoi.carry_metrics.evaluate_carry`)
    carry_position_error_m: float | None = None
    #: Table IV: the trial's object offset from the evaluation placement ``[dx m, dy m, yaw deg]``
    #: (:func:`table4_placement`; None elsewhere)
    placement_offset: list[float] | None = None
    #: ``carry``: the put-down correction of stage 5 (:meth:`genhoi.put_down.PutDownCorrection.to_dict`: what it
    #: moved; None elsewhere)
    put_down_correction: dict | None = None


@dataclass(frozen=True)
class JobVideo:
    """One job's scene and demonstrator video, as :func:`run_job` builds them (the caller closes ``truth``)."""

    base: RunConfig  #: the job's run configuration (:meth:`Job.run_config`)
    scene: Scene  #: at the job's distance
    model: mujoco.MjModel  #: the scene's model
    demonstration: Demonstration  #: the demonstrator's (the carry's for ``carry``)
    truth: RenderedTruth  #: of the demonstration (renders on demand)
    video: _LazyVideo  #: its frames and fps, what the offline backends read
    carry_to: CarryTarget | None  #: ``carry``: the target (:func:`genhoi.pipeline.carry_target`), else None


def job_video(job: Job, robot: Robot) -> JobVideo:
    """Builds ``job``'s scene and renders its demonstrator video lazily (``robot``: :class:`genhoi.robot.Robot`)."""
    from .pipeline import build_scene, pickup_for
    from .scene import build_model
    from .sim.demonstrator import demonstrate
    from .sim.truth import RenderedFrames, RenderedTruth

    base = job.run_config()
    scene = build_scene(base)
    model = build_model(scene)
    carry_to = None
    if job.task is TaskName.CARRY:  # pick up from the floor, carry to the default target, put down (issue 14)
        from .pipeline import carry_target
        from .sim.carry import demonstrate_carry

        carry_to = carry_target(scene, base)
        demonstration = demonstrate_carry(scene, carry_to, base.video.duration_s, MOTION_FPS, job.seed, robot,
                                          model=model).demonstration  # fmt: skip
    else:
        demonstration = demonstrate(scene, base.video.duration_s, MOTION_FPS, job.seed, robot, model=model,
                                    pickup=pickup_for(job.task))  # fmt: skip
    truth = RenderedTruth(scene, demonstration.trajectory.qpos, demonstration.object_poses, robot)
    return JobVideo(base, scene, model, demonstration, truth, _LazyVideo(RenderedFrames(truth), demonstration.fps),
                    carry_to)  # fmt: skip


def run_job(job: Job) -> list[dict]:
    """Runs one job (picklable: what the local and Ray executors call)."""
    from .errors import ExtractionError
    from .metrics import evaluate, key_frame_contact_time
    from .pipeline import (
        build_scene,
        execution_record,
        extractor_for,
        recover_motion,
        terminal_params,
        track,
        tracking_task,
    )
    from .robot import Robot
    from .scene import build_model

    timings: dict[str, float] = {}
    clock = time.perf_counter()
    robot = Robot.g1()
    made = job_video(job, robot)
    base, scene, model, demonstration = made.base, made.scene, made.model, made.demonstration
    truth, video, carry_to = made.truth, made.video, made.carry_to
    timings["video"] = time.perf_counter() - clock

    clock = time.perf_counter()
    motion = recover_motion(base, video, demonstration.trajectory)
    timings["motion"] = time.perf_counter() - clock
    clock = time.perf_counter()
    constraints, failure = None, None
    try:
        extractor, _ = extractor_for(scene, base, robot, None, video, truth=truth)
        constraints = extractor.extract(video, motion).constraints
    except ExtractionError as error:  # recorded per trial: one unobservable set-up must not stop the bench
        failure = f"{type(error).__name__}: {error}"
    finally:
        truth.close()
    timings["constraints"] = time.perf_counter() - clock

    records = []
    contact_object = demonstration.contact_points_object
    if job.table in ("table2", "azimuth", "tasks"):
        poses = [(job.distance, scene, model)]
    else:
        poses = []
        for distance in job.eval_distances:
            moved = build_scene(job.run_config(distance=distance))
            poses.append((distance, moved, build_model(moved)))
    # the run's terminal problem (the twin's mass in the balance term), for Table II's optimization, Table IV's
    # re-targeting and the handover's re-solve alike (with the paper's problem Table IV's table at 1 m held its
    # lift 0.8-1.4 s, the pelvis ~0.24 m below the reference)
    params = terminal_params(scene, base.optimization, job.task)
    for distance, eval_scene, eval_model in poses:
        placements: list[tuple] = []  # per trial: (scene, model, offset or None); Table IV moves the object
        for trial in range(job.trials):
            if job.table == "table4":
                placed, drawn = table4_placement(eval_scene.object_pose, job.seed * 100 + trial)
                placed_scene = replace(eval_scene, object_pose=placed)
                placements.append((placed_scene, build_model(placed_scene), list(drawn)))
            else:
                placements.append((eval_scene, eval_model, None))
        for method in job.methods:
            solved: dict[int, tuple] = {}  # trajectory, failure and solve time per placement
            for trial in range(job.trials):
                trial_scene, trial_model, offset = placements[trial]
                pose = trial_scene.object_pose
                contacts = contact_object @ pose[:3, :3].T + pose[:3, 3]
                placement = trial if job.table == "table4" else 0
                if placement not in solved:
                    carry_pose = carry_to.pose(pose) if carry_to is not None else None
                    solved[placement] = _solve(job, method, failure, motion, constraints, pose, robot, params,
                                               carry_pose)  # fmt: skip
                trajectory, key_frame, method_failure, solve_time, put_down = solved[placement]
                clock = time.perf_counter()
                trial_seed = job.seed * 100 + trial
                common = (job.table, job.object_name, float(distance), method, trial, trial_seed)
                if method_failure is not None:
                    records.append(asdict(TrialRecord(*common, False, 0.0, None, False, None, job.azimuth,
                                                      job.distance, {k: round(v, 4) for k, v in timings.items()},
                                                      method_failure, job.controller.value,
                                                      task=job.task.value, placement_offset=offset)))  # fmt: skip
                    continue
                assert trajectory is not None  # no failure
                config = job.run_config(seed=trial_seed)
                task = None
                if constraints is not None:
                    moved = pose if job.table == "table4" else None  # re-targeted contacts
                    task = tracking_task(trial_scene, constraints, Method(method), robot, object_pose=moved,
                                         params=params, key_frame=key_frame)  # fmt: skip
                rollout, _ = track(trial_scene, trajectory, config, trial_model, task)
                # where the controller is at the key frame (else the demonstration's contact on its reference clock)
                evaluation = evaluate(rollout, contacts, key_frame_contact_time(rollout, demonstration.contact_time))
                execution = execution_record(rollout)
                success, drops, carry_error = bool(evaluation.success), int(evaluation.object_drops), None
                if carry_to is not None and constraints is not None:
                    from .carry_metrics import evaluate_carry
                    from .tracking.whole_body.carry_schedule import CarrySchedule

                    # as genhoi run: the put-down time read off the tracked motion, the target the demonstrator's
                    schedule = CarrySchedule.from_reference(trajectory.qpos, trajectory.fps, int(key_frame))
                    carried = evaluate_carry(rollout, eval_scene.object.mesh.vertices, carry_to.pose(pose),
                                             rollout.time_at_reference(schedule.put_down_s))  # fmt: skip
                    success, drops = bool(carried.success), int(carried.drops_during_carry)
                    carry_error = float(carried.position_error_m)
                records.append(asdict(TrialRecord(
                    *common, success,
                    float(evaluation.lift_duration_s), evaluation.hand_contact_error_m, bool(evaluation.fell),
                    float(evaluation.root.horizontal_mean_m), job.azimuth, job.distance,
                    {**{k: round(v, 4) for k, v in timings.items()}, "solve": round(solve_time, 5),
                     "tracking": round(time.perf_counter() - clock, 3)}, None, job.controller.value,
                    execution["fall_time_s"], execution["resolve_ran"], execution["root_correction"],
                    execution["arrival_root_error_m"], execution["handover_time_s"], execution["torque_saturation"],
                    float(rollout.real_time_factor), drops, job.task.value, carry_error, offset,
                    None if put_down is None else put_down.to_dict(),
                )))  # fmt: skip
    return records


def _solve(
    job: Job,
    method: str,
    failure: str | None,
    motion,
    constraints,
    pose: np.ndarray,
    robot,
    params: TerminalParams,
    carry_pose: np.ndarray | None = None,
) -> tuple:
    """One method's trajectory for an object at ``pose`` (4×4): ``(trajectory or None, its key frame or None,
    failure or None, solve time s, put-down correction or None)``; Table IV's ``full`` re-targets the constraints to
    ``pose`` with the job's :class:`~genhoi.retime.RetargetTiming` (a re-timed walk moves the key frame); a carry
    (``carry_pose (4, 4)``: its target) gets the put-down correction (:func:`genhoi.pipeline.carry_put_down`)."""
    from .errors import GenhoiError
    from .optimize import TerminalConstraints, retarget_with_result
    from .pipeline import carry_put_down, optimize_motion

    clock = time.perf_counter()
    trajectory, put_down = None, None
    key_frame = None if constraints is None else int(constraints.key_frame)
    method_failure = None if Method(method) is Method.RAW else failure  # raw needs no constraints
    if method_failure is None:
        try:
            if job.table == "table4" and method == "full":
                assert constraints is not None  # full needs them: no extraction failure here
                terminal = TerminalConstraints.from_world(constraints.target_poses(), constraints.object_pose,
                                                          constraints.key_frame)  # fmt: skip
                result = retarget_with_result(motion, constraints.key_frame, terminal, pose, robot=robot,
                                              params=params, root_path=job.root_path,
                                              recorded_object_pose=constraints.object_pose,
                                              timing=job.timing)  # fmt: skip
                trajectory, key_frame = result.trajectory, result.key_frame
            else:
                trajectory, _ = optimize_motion(robot, motion, constraints, Method(method), job.root_path,
                                                params=params)  # fmt: skip
                if constraints is not None:
                    key, held = int(constraints.key_frame), constraints.object_pose
                    trajectory, put_down = carry_put_down(robot, trajectory, key, held, carry_pose, Method(method))
        except GenhoiError as error:
            method_failure = f"{type(error).__name__}: {error}"
    return trajectory, key_frame, method_failure, time.perf_counter() - clock, put_down


def _job_settings(job: Job) -> dict:
    """The settings that shape ``job``'s records (part of its cache key): the bench's fixed ones and the job's whole
    run configuration (every stage's parameters, e.g. the terminal problem), so that a changed default is not
    answered from the cache."""
    from .presets import task_terminal_params

    config = job.run_config()
    # the terminal problem the job resolves (its task's default when the config gives none; the twin's mass aside)
    terminal = config.optimization if config.optimization is not None else task_terminal_params(job.task)
    return {"root_noise_m": ROOT_NOISE_M, "duration_s": RunConfig().video.duration_s, "motion_fps": MOTION_FPS,
            "table4_offset_m": TABLE4_OFFSET_M, "table4_yaw_deg": TABLE4_YAW_DEG,
            "run_config": config.replace(optimization=terminal).to_dict()}  # fmt: skip


class _LazyVideo:
    """``frames`` rendered on access, ``fps``: what the offline extraction backends read."""

    def __init__(self, frames, fps: float):
        self.frames, self.fps = frames, fps


# -- running ----------------------------------------------------------------------------------


def run_bench(config: BenchConfig, out_dir: str | Path, progress: Callable[[str], None] | None = None) -> dict:
    """Runs (or resumes) the protocol and writes ``results.json``, the tables and plots."""
    out = Path(out_dir)
    cache = out / "cache"
    cache.mkdir(parents=True, exist_ok=True)
    jobs = plan(config)
    results: dict[str, list[dict]] = {}
    pending = []
    say = progress or (lambda message: None)
    identities = {job.key: bench_cache.job_identity(job, _job_settings(job)) for job in jobs}
    for job in jobs:
        cached = bench_cache.read_entry(bench_cache.cache_path(cache, job, identities[job.key]), job,
                                        identities[job.key])  # fmt: skip
        if isinstance(cached, list):
            results[job.key] = cached
        else:
            if cached is not None:
                say(str(cached))
            pending.append(job)
    say(f"{len(jobs)} jobs ({len(jobs) - len(pending)} cached), {config.workers} workers, executor {config.executor}")
    start = time.perf_counter()

    def finished(job: Job, records: list[dict]) -> None:
        results[job.key] = records
        bench_cache.write_entry(bench_cache.cache_path(cache, job, identities[job.key]), identities[job.key], records)
        done = len(results)
        successes = sum(r["success"] for r in records)
        errors = sorted({r["error"] for r in records if r.get("error")})
        note = f"; not run: {'; '.join(errors)}" if errors else ""
        say(
            f"[{done}/{len(jobs)}] {job.key}: {successes}/{len(records)} lifted ({time.perf_counter() - start:.0f} s)"
            f"{note}"
        )

    if pending:
        if config.executor == "ray":
            _run_ray(pending, finished)
        elif config.workers == 1:
            with signals_raise():
                for job in pending:
                    records = run_job(job)
                    with signals_deferred():  # a finished job is cached whole before a signal stops the bench
                        finished(job, records)
        else:
            os.environ.setdefault("MUJOCO_GL", "egl")
            run_in_pool(run_job, pending, config.workers, finished)  # workers end with the bench (SIGTERM/SIGINT)
    records = [record for job in jobs for record in results[job.key]]
    write_json(out / "results.json", records, indent=1)
    tables = write_tables(records, config, out)
    tables["wall_time_s"] = time.perf_counter() - start
    return tables


def _run_ray(jobs: list[Job], finished) -> None:
    try:
        import ray
    except ImportError as error:
        raise InvalidInputError("executor: 'ray' needs the optional extra: pip install 'genhoi[ray]'") from error
    ray.init(ignore_reinit_error=True)
    remote = ray.remote(run_job)
    handles = {remote.remote(job): job for job in jobs}
    while handles:
        ready, _ = ray.wait(list(handles), num_returns=1)
        for handle in ready:
            finished(handles.pop(handle), ray.get(handle))


# -- tables -----------------------------------------------------------------------------------


__all__ = [
    "BenchConfig",
    "Job",
    "plan",
    "run_job",
    "run_bench",
    "table2",
    "table4",
    "table4_placement",
    "task_table",
    "write_tables",
]
