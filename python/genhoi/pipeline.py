"""The end-to-end GenHOI pipeline (``genhoi run``): scene → video → motion → constraints →
optimization → tracking → report, one typed record handed from stage to stage.

Every stage is chosen by an enum of :class:`~genhoi.config.RunConfig`; the defaults are the offline
backends, which emulate the real ones inside MuJoCo (each documents its error model):

=============  =====================  =====================================
stage          offline (default)      real
=============  =====================  =====================================
video          ``sim`` demonstrator   ``seedance`` (Volcengine Ark)
motion         ``sim`` (error model)  ``gmr`` (GVHMR + GMR output file)
key frame      ``offline``            ``vlm`` (OpenAI-compatible chat API)
depth          ``sim``                ``onnx`` (Depth Anything V2 export)
hands          ``sim``                ``onnx`` (ViTPose whole-body export)
controller     ``whole_body``         (torque-only walk + stance; ``policy``: walk only;
                                      ``assisted``: evaluation aid with a pelvis spring)
=============  =====================  =====================================

``Method`` selects the paper's comparison rows: ``raw`` tracks the recovered motion as is
(ExoActor-style), the ablations drop one ingredient each, ``full`` is GenHOI.
"""

from __future__ import annotations

import dataclasses
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np

from .config import ControllerName, Method, MotionBackend, RunConfig, TaskName, VideoBackend
from .errors import InvalidInputError
from .optimize import Balance, RootPath, TerminalParams
from .robot import Robot
from .io import to_jsonable, write_json, write_png
from .tracking.task import ResolveRequest, TrackingTask
from .trajectory import MOTION_FPS, TAIL_WINDOW_FRAMES, Trajectory


@dataclass
class StageTimer:
    """Wall-clock seconds per stage."""

    seconds: dict[str, float] = field(default_factory=dict)

    @contextmanager
    def stage(self, name: str, progress=None):
        if progress is not None:
            progress(f"{name} …")
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start


# -- stages -----------------------------------------------------------------------------------


def object_model(section, mass: float | None = None, mesh_scale: float = 1.0):
    """The :class:`~genhoi.objects.ObjectModel` a :class:`~genhoi.config.SceneConfig` names: its
    ``object_mesh`` (centroid at ``object_position``; ``mass`` kg, default 2 kg; ``mesh_scale`` to metres) or the
    library object ``object_name``."""
    from .objects import ObjectModel, get_object

    if section.object_mesh:
        return ObjectModel.from_mesh_file(section.object_mesh, position=section.object_position, scale=mesh_scale,
                                          mass=2.0 if mass is None else mass)  # fmt: skip
    return get_object(section.object_name)


def build_scene(config: RunConfig):
    """Stage 1 (real-to-sim): the digital twin of the robot and the object."""
    from .camera import CameraSpec
    from .scene import Scene

    section = config.scene
    camera = CameraSpec(azimuth_deg=section.azimuth_deg, width=section.width, height=section.height)
    model = object_model(section)
    if section.task in (TaskName.FLOOR_PICKUP, TaskName.CARRY):
        model = model.on_the_ground()
    pose = model.default_pose(section.distance)
    if section.object_position is not None:
        pose = pose.copy()
        pose[:3, 3] = section.object_position
    return Scene(model, turned_pose(pose, section.object_yaw_deg), camera)


def pickup_for(task: TaskName):
    """The demonstrator's :class:`~genhoi.sim.demonstration.Pickup` of a task: from the floor for ``floor-pickup``
    and ``carry``, the paper's lift from the support otherwise."""
    from .sim.demonstration import Pickup

    return Pickup.FROM_FLOOR if TaskName(task) in (TaskName.FLOOR_PICKUP, TaskName.CARRY) else Pickup.FROM_SUPPORT


def carry_target(scene, config: RunConfig):
    """The :class:`~genhoi.sim.carry.CarryTarget` of a ``carry`` run: ``config.scene.carry_to`` (YAW defaulting to
    the object's start heading + 90°), or the default for the scene's object pose."""
    from .sim.carry import DEFAULT_CARRY_TURN_DEG, CarryTarget

    values = config.scene.carry_to
    if values is None:
        return CarryTarget.default_for(scene.object_pose)
    start_yaw = float(np.degrees(np.arctan2(scene.object_pose[1, 0], scene.object_pose[0, 0])))
    yaw = values[2] if len(values) == 3 else start_yaw + DEFAULT_CARRY_TURN_DEG
    return CarryTarget(values[0], values[1], yaw)


def turned_pose(pose: np.ndarray, yaw_deg: float) -> np.ndarray:
    """The object pose ``(4, 4)`` (world from object) turned by ``yaw_deg`` (deg) about the world +z axis through
    its origin (the centroid): the object keeps its place and its upright orientation."""
    angle = np.deg2rad(float(yaw_deg))
    c, s = np.cos(angle), np.sin(angle)
    turned = np.array(pose, dtype=float, copy=True)
    turned[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ turned[:3, :3]
    return turned


def generate_video(scene, config: RunConfig, out_dir: Path | None, first_frame: np.ndarray):
    """Stage 2: the video (and, for the ``sim`` demonstrator, its ground truth)."""
    from .sources import get_video_source

    prompt = config.video.prompt or scene.object.prompt
    if config.video.backend is VideoBackend.SIM:
        from .sim.demonstrator import SimDemonstratorSource

        options: dict = {"pickup": pickup_for(config.scene.task)}
        if config.scene.task is TaskName.CARRY:
            options["carry_to"] = carry_target(scene, config)
        demonstrator = cast(
            SimDemonstratorSource, get_video_source("sim", scene=scene, seed=config.seed, out_dir=out_dir, **options)
        )
        video = demonstrator.generate(first_frame, prompt, config.video.duration_s)
        return video, demonstrator.last_ground_truth
    source = get_video_source(config.video.backend.value)
    video = source.generate(first_frame, prompt, config.video.duration_s)
    if out_dir is not None:
        from .video import write_video

        write_video(out_dir / "video.mp4", video)
    return video, None


def recover_motion(config: RunConfig, video, true_trajectory: Trajectory | None) -> Trajectory:
    """Stage 3: the raw robot trajectory at 30 fps (the ``sim`` emulator corrupts the
    demonstrator's ``true_trajectory``; the real backends only read their file)."""
    from .sources import get_motion_source

    if config.motion.backend is MotionBackend.SIM:
        source = get_motion_source("sim", trajectory=true_trajectory, seed=config.seed)
    else:
        source = get_motion_source(config.motion.backend.value, path=config.motion.motion_file)
    return source.recover(video)


def extractor_for(scene, config: RunConfig, robot: Robot, ground_truth, video, truth=None):
    """The stage-4 extractor with the configured backends (:func:`genhoi.factory.build_extractor`; the offline
    emulators read the demonstrator's rendered truth — ``truth``, or rendered from ``ground_truth`` — the real
    ones only the video). Returns ``(extractor, the truth source it opened or None)``."""
    from .extraction import DigitalTwin
    from .factory import build_extractor

    twin = DigitalTwin.from_scene(scene)
    opened = None
    if truth is None and config.perception.emulated:
        from .sim.truth import RenderedTruth

        truth = opened = RenderedTruth.from_ground_truth(
            scene, ground_truth, robot, quality=config.perception.truth_quality
        )
    return build_extractor(twin, robot, config.perception, config.extraction, config.seed, truth), opened


def optimize_motion(
    robot: Robot,
    motion: Trajectory,
    constraints,
    method: Method,
    root_path: RootPath = RootPath.SIMILARITY,
    post_contact=None,
    params: TerminalParams | None = None,
):
    """Stage 5: the terminal solve (``params``, default the paper's) + tail smoothing, per method, with
    ``root_path`` for the root's horizontal correction (``no-smoothing`` always uses the paper's step at the key
    frame) and ``post_contact`` (:class:`genhoi.resolve.PostContact`; ``None`` = ``OFFSET``) for the frames
    after the key frame. Returns the trajectory and the solver result (``None`` for ``raw``)."""
    from .optimize import smooth_tail, solve_terminal

    if method is Method.RAW:
        return motion.copy(), None
    key = int(constraints.key_frame)
    if not 0 <= key < len(motion):
        raise InvalidInputError(f"constraints.key_frame: {key} outside the motion's {len(motion)} frames")
    params = params if params is not None else TerminalParams()
    if method is Method.NO_INWARD_BIAS:
        params = params.replace(inward_bias=0.0)
    targets = coarse_poses(constraints) if method is Method.NO_CONTACT_DETECTION else constraints.target_poses()
    result = solve_terminal(robot, motion.qpos[key], targets, params)
    window = TAIL_WINDOW_FRAMES
    if method is Method.NO_SMOOTHING:  # the paper's ablation: the whole correction steps in at the key frame
        window, root_path = 1, RootPath.OFFSET
    qpos = smooth_tail(motion.qpos, key, result.qpos, window=window, robot=robot, params=params, root_path=root_path)
    # -- hook (issue 11 item 4b): post_contact=PostContact.CONTACT_LOCKED regenerates waist + arms
    # after the key frame so the palms stay on the contacts carried with the object (default: the
    # paper's constant offset, unchanged behaviour)
    from .resolve import PostContact, contact_locked_reference

    if post_contact is not None and PostContact(post_contact) is PostContact.CONTACT_LOCKED:
        qpos = contact_locked_reference(robot, qpos, motion.fps, key, targets, params=params)
    # -- end of hook
    return Trajectory(qpos, motion.fps, motion.joint_names), result


def carry_put_down(
    robot: Robot,
    trajectory: Trajectory,
    key_frame: int,
    object_pose: np.ndarray,
    target_pose: np.ndarray | None,
    method: Method,
):
    """Stage 5's second correction, for a ``carry``: the motion's carry walk moved so that its put-down lands on
    ``target_pose (4, 4)`` (world; :func:`carry_target`, the user's ``--carry-to``) —
    :func:`genhoi.put_down.correct_put_down` from ``key_frame`` (the first contact) and ``object_pose (4, 4)`` (the
    object's twin pose there, world). Returns ``(trajectory, genhoi.put_down.PutDownCorrection or None)``: unchanged
    (``None``) for ``raw`` or without a target."""
    if target_pose is None or Method(method) is Method.RAW:
        return trajectory, None
    from .put_down import correct_put_down

    return correct_put_down(robot, trajectory, int(key_frame), object_pose, target_pose)


def coarse_poses(constraints) -> np.ndarray:
    """``(2, 4, 4)`` hand targets at the coarse (unrefined) lifted points, orientations ``R*``:
    the paper's "W/o Cont. Det." targets."""
    poses = np.tile(np.eye(4), (2, 1, 1))
    for pose, hand in zip(poses, constraints.hands):
        pose[:3, :3], pose[:3, 3] = hand.rotation, hand.coarse
    return poses


def terminal_params(
    scene, params: TerminalParams | None = None, task: TaskName | str = TaskName.LIFT
) -> TerminalParams:
    """The terminal problem's params of a run on ``scene``: :func:`resolve_terminal_params` with the held object's
    mass from ``scene``'s digital twin (the twin the controller's grasp forces use too)."""
    return resolve_terminal_params(params, task, float(scene.object.mass))


def resolve_terminal_params(
    params: TerminalParams | None, task: TaskName | str, object_mass_kg: float
) -> TerminalParams:
    """The one resolver of the terminal problem (``genhoi run``, ``genhoi bench``'s tables and tasks,
    ``genhoi retarget``): ``params`` when given (``RunConfig.optimization``), else ``task``'s default
    (:func:`genhoi.presets.task_terminal_params`: the balanced :data:`~genhoi.optimize.PIPELINE_TERMINAL_PARAMS`
    for ``lift``, the paper's problem for ``floor-pickup`` and ``carry``); then, when its balance term is on and it
    gives no ``object_mass`` (0), ``object_mass_kg`` (kg, the held object's)."""
    from .presets import task_terminal_params

    params = params if params is not None else task_terminal_params(task)
    if params.balance is not Balance.OFF and params.object_mass == 0.0:
        params = params.replace(object_mass=float(object_mass_kg))
    return params


def report_config(config: RunConfig, params: TerminalParams) -> dict:
    """``config``'s record for ``report.json`` (:meth:`RunConfig.to_dict`) with the terminal problem the run resolved
    (``params``: the task's default, the twin's mass): ``genhoi run --config report.json`` solves the same problem
    even when the defaults have changed since."""
    return config.replace(optimization=params).to_dict()


def tracking_task(
    scene,
    constraints,
    method: Method,
    robot: Robot,
    object_pose: np.ndarray | None = None,
    params: TerminalParams | None = None,
    key_frame: int | None = None,
):
    """What the controller may know of the task (``whole_body`` uses it; the others ignore it):
    the key frame (``key_frame``, default ``constraints.key_frame``: a re-timed trajectory's own),
    the palm-contact targets of the terminal solve (the coarse lifted points for
    ``no-contact-detection``; with ``object_pose (4, 4)`` — re-targeting to a moved object — the
    object-frame contacts carried to that pose), the object's mass and friction from its digital
    twin, and — for every method with a terminal solve — the re-solve request with that method's
    parameters (``params``, default the paper's). Returns a :class:`TrackingTask`, or ``None`` without
    constraints."""
    if constraints is None:
        return None

    if method is Method.NO_CONTACT_DETECTION:
        targets = coarse_poses(constraints)
    elif object_pose is not None:
        targets = constraints.target_poses_for(object_pose)
    else:
        targets = constraints.target_poses()
    key = int(constraints.key_frame) if key_frame is None else int(key_frame)
    return task_for_targets(scene, key, targets, method, robot, params)


def task_for_targets(
    scene, key_frame: int, targets: np.ndarray, method: Method, robot: Robot, params: TerminalParams | None = None
) -> TrackingTask:
    """The :class:`TrackingTask` of palm-contact ``targets (2, 4, 4)`` (world) at ``key_frame``: the object's
    mass and friction from ``scene``'s twin and, for every method but ``raw``, the re-solve request with that
    method's parameters (``params``, default the paper's)."""
    resolve = None
    if method is not Method.RAW:
        params = params if params is not None else TerminalParams()
        if method is Method.NO_INWARD_BIAS:
            params = params.replace(inward_bias=0.0)
        resolve = ResolveRequest(robot, targets, params)
    return TrackingTask(int(key_frame), targets, float(scene.object.mass), float(scene.object.friction),
                        resolve)  # fmt: skip


def controller_options(config: RunConfig) -> dict:
    """Constructor options of the configured controller."""
    options: dict = {}
    section = config.tracking
    if section.controller is ControllerName.ASSISTED and section.root_noise_m > 0:
        from .tracking.reference import RootNoise

        options["root_noise"] = RootNoise(position_std_m=section.root_noise_m)
    if section.controller is ControllerName.WHOLE_BODY:
        from .presets import task_resolve_pin

        options["resolve"] = section.resolve
        options["resolve_pin"] = task_resolve_pin(config.scene.task)
    return options


def track(scene, trajectory: Trajectory, config: RunConfig, model=None, task: TrackingTask | None = None):
    """Stage 6: closed-loop execution in MuJoCo (``task``: see :func:`tracking_task`)."""
    from .scene import build_model
    from .tracking import get_controller

    model = model if model is not None else build_model(scene)
    name, options = config.tracking.controller.value, controller_options(config)
    if config.scene.task is TaskName.CARRY and config.tracking.controller is ControllerName.WHOLE_BODY:
        from .tracking.whole_body.carry_schedule import CarrySchedule

        # whole_body with the carry phase, its schedule read off the tracked motion (not the demonstrator's truth)
        key_frame = task.key_frame if task is not None else 0
        name, options = "whole_body_carry", {**options, "schedule": CarrySchedule.from_reference(
            trajectory.qpos, trajectory.fps, key_frame)}  # fmt: skip
    controller = get_controller(name, **options)
    rollout = controller.run(model, trajectory, scene.object.support.height, seed=config.seed, spec=scene.robot,
                             task=task)  # fmt: skip
    return rollout, model


def execution_record(rollout) -> dict:
    """The controller's execution facts of a rollout (``report.json``, ``results.json``)."""
    return {
        "controller": rollout.controller,
        "fell": bool(rollout.fell),
        "fall_time_s": None if rollout.fall_time is None else float(rollout.fall_time),
        "handover_time_s": rollout.handover_time,
        "arrival_root_error_m": rollout.arrival_root_error_m,
        "resolve_ran": bool(rollout.resolve_ran),
        "root_correction": rollout.root_correction,
        "torque_saturation": float(rollout.torque_saturation),
    }


# -- the run -----------------------------------------------------------------------------------


@dataclass
class RunResult:
    """What :func:`run` returns (and summarises in ``report.json``)."""

    report: dict
    out_dir: Path | None


def run(config: RunConfig, out_dir: str | Path | None, progress=None) -> RunResult:
    """Runs the whole pipeline; with ``out_dir`` writes the run folder (see the README)."""
    from .metrics import evaluate, key_frame_contact_time
    from .plots import trajectory_comparison
    from .scene import SceneRenderer, build_model, export_scene

    from .preflight import check_run

    out = Path(out_dir) if out_dir is not None else None
    check_run(config, out)  # before any expensive stage
    timer = StageTimer()
    robot = Robot.g1()

    with timer.stage("scene", progress):
        scene = build_scene(config)
        model = build_model(scene)
        if out is not None:
            export_scene(scene, out / "scene")
        with SceneRenderer(model, scene.camera.width, scene.camera.height, scene.camera.name, scene.robot) as renderer:
            first_frame = renderer.render_rgb()
    with timer.stage("video", progress):
        video, truth = generate_video(scene, config, out, first_frame)
    with timer.stage("motion", progress):
        motion = recover_motion(config, video, truth.trajectory if truth is not None else None)
        if out is not None:
            motion.save(out / "motion_raw.npz")
    with timer.stage("constraints", progress):
        extractor, rendered_truth = extractor_for(scene, config, robot, truth, video)
        contact_detection = config.method is not Method.NO_CONTACT_DETECTION
        extraction = extractor.extract(video, motion, contact_detection=contact_detection)
        constraints = extraction.constraints
        if out is not None:
            from .extraction import write_outputs

            write_outputs(extraction, extractor.twin.camera, out)
        if rendered_truth is not None:
            rendered_truth.close()
    with timer.stage("optimization", progress):
        params = terminal_params(scene, config.optimization, config.scene.task)
        optimized, result = optimize_motion(robot, motion, constraints, config.method, config.root_path, params=params)
        put_down = None
        if config.scene.task is TaskName.CARRY:  # the second correction: the put-down onto the user's target
            target_pose = carry_target(scene, config).pose(scene.object_pose)
            optimized, put_down = carry_put_down(robot, optimized, int(constraints.key_frame), constraints.object_pose,
                                                 target_pose, config.method)  # fmt: skip
        if out is not None:
            optimized.save(out / "motion_optimized.npz")
            raw_hands = robot.hand_poses(motion.qpos)[:, :, :3, 3]
            opt_hands = robot.hand_poses(optimized.qpos)[:, :, :3, 3]
            vertices = scene.object.mesh.vertices @ scene.object_pose[:3, :3].T + scene.object_pose[:3, 3]
            image = trajectory_comparison(
                motion.root_pos, raw_hands, optimized.root_pos, opt_hands, vertices,
                contacts=constraints.target_poses()[:, :3, 3],
                title=f"{scene.object.name}: raw vs {config.method.value}",
            )  # fmt: skip
            write_png(out / "trajectory.png", image)
    with timer.stage("tracking", progress):
        task = tracking_task(scene, constraints, config.method, robot, params=params)
        rollout, model = track(scene, optimized, config, model, task)
        if out is not None:
            rollout.save(out / "rollout.npz")
    contact_points = truth.contact_points_world if truth is not None else None
    # where the controller is at the key frame (else the demonstration's contact on its reference clock)
    contact_time = key_frame_contact_time(rollout, truth.contact_time) if truth is not None else None
    evaluation = evaluate(rollout, contact_points, contact_time)
    carry = None
    if config.scene.task is TaskName.CARRY:
        from .carry_metrics import evaluate_carry
        from .tracking.whole_body.carry_schedule import CarrySchedule

        schedule = CarrySchedule.from_reference(optimized.qpos, optimized.fps, int(constraints.key_frame))
        target_pose = carry_target(scene, config).pose(scene.object_pose)
        carry = evaluate_carry(rollout, scene.object.mesh.vertices, target_pose,
                               rollout.time_at_reference(schedule.put_down_s))  # fmt: skip
    if out is not None and config.render_rollout:
        with timer.stage("render rollout", progress):
            from .tracking.render import render_rollout

            render_rollout(model, rollout, scene.camera.name, out / "rollout.mp4", width=scene.camera.width,
                           height=scene.camera.height, spec=scene.robot)  # fmt: skip
    report = {
        "success": bool(evaluation.success if carry is None else carry.success),
        "lift_duration_s": float(evaluation.lift_duration_s),
        "hand_contact_error_m": evaluation.hand_contact_error_m,
        "controller": config.tracking.controller.value,
        "execution": to_jsonable(execution_record(rollout)),
        "evaluation": to_jsonable(evaluation.to_dict()),
        "carry": None if carry is None else to_jsonable(dataclasses.asdict(carry)),
        "put_down_correction": None if put_down is None else put_down.to_dict(),
        "key_frame": int(constraints.key_frame),
        "true_contact_frame": int(truth.contact_frame) if truth is not None else None,
        "solver": None if result is None else {
            "status": str(result.status.value),
            "iterations": int(result.iterations),
            "initial_cost": float(result.initial_cost),
            "final_cost": float(result.cost),
            "reach": str(result.reach.value),
        },
        "timings_s": {k: round(v, 4) for k, v in timer.seconds.items()},
        "config": report_config(config, params),
        "seed": config.seed,
    }  # fmt: skip
    if out is not None:
        write_json(out / "report.json", report)
    return RunResult(report, out)


def summary(report: dict) -> str:
    """A one-screen summary of a run report."""
    config = report["config"]
    scene = config["scene"]
    lines = [
        f"genhoi run — {scene['object_mesh'] or scene['object_name']}, method {config['method']}, "
        f"controller {config['tracking']['controller']}, seed {config['seed']}",
        f"  success            {'YES' if report['success'] else 'no'} (object lifted {report['lift_duration_s']:.2f} s;"
        f" needs ≥ 1 s)",
    ]
    carry = report.get("carry")
    if carry:
        from .carry_metrics import carry_summary_line

        lines.append(carry_summary_line(carry, "the target"))
    execution = report.get("execution") or {}
    if execution:
        fell = f"FELL at {execution['fall_time_s']:.2f} s" if execution["fell"] else "no fall"
        line = f"  execution          {execution['controller']}: {fell}"
        if execution.get("handover_time_s") is not None:
            line += (f", handover at {execution['handover_time_s']:.2f} s (root "
                     f"{execution['arrival_root_error_m']:.3f} m from the walk's goal), re-solve "
                     f"{'ran' if execution['resolve_ran'] else 'off'}")  # fmt: skip
        lines.append(line)
    if report["hand_contact_error_m"] is not None:
        lines.append(f"  hand-contact error {report['hand_contact_error_m']:.3f} m (sum over both hands)")
    frame = report.get("true_contact_frame")
    truth = f" (true contact frame {frame})" if frame is not None else ""
    lines.append(f"  key frame          {report['key_frame']}" + truth)
    if report["solver"]:
        s = report["solver"]
        lines.append(f"  terminal solve     {s['status']}, {s['iterations']} iterations, "
                     f"cost {s['initial_cost']:.4g} → "
                     f"{s['final_cost']:.4g}")  # fmt: skip
    lines.append("  timings            " + ", ".join(f"{k} {v:.2f} s" for k, v in report["timings_s"].items()))
    return "\n".join(lines)


__all__ = [
    "Method",
    "RunConfig",
    "RunResult",
    "run",
    "summary",
    "build_scene",
    "optimize_motion",
    "carry_put_down",
    "tracking_task",
    "task_for_targets",
    "object_model",
    "track",
    "execution_record",
    "terminal_params",
    "resolve_terminal_params",
    "report_config",
    "MOTION_FPS",
]
