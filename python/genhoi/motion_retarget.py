"""``genhoi retarget``: bring your own motion (no video) and re-target it to a moved object.

A motion file in any supported format (:mod:`genhoi.sources.formats`) shows the robot grasping an object at a
recorded pose. This module

1. chooses the **key frame** (first contact): given, or automatically (:func:`choose_key_frame`) — from the
   object trajectory's first motion when the file has one, else from the hands' closest approach to the object;
2. takes the **contacts** at the key frame: each palm's contact frame (:class:`genhoi.RobotSpec` ``left_hand`` /
   ``right_hand``) with its position projected onto the object's surface at the recorded pose (closest point,
   :meth:`genhoi.Mesh.closest`), its orientation kept (:func:`contacts_at_key_frame`);
3. **re-targets** the motion to the new object pose (:func:`genhoi.retarget`: terminal solve at the key frame —
   from the recorded key frame, the paper's, or with :attr:`TerminalReference.OBJECT_ALIGNED` from the key frame
   moved with the object, :func:`genhoi.optimize.object_aligned_reference` —, quintic tail smoothing over the 3 s
   before it, the correction carried through the frames after it: for a carry, the walk with the object, the
   put-down and the step back); with ``--timing retimed`` (the default) the walk first gains or loses whole gait
   cycles to cover the changed distance at the recorded speed (:func:`genhoi.retime.retime_walk`);
4. writes the re-targeted motion in the input's format (and layout) and as genhoi ``.npz``, both with the
   object's trajectory carried along when the input has one (:func:`genhoi.carried_object.carried_object_trajectory`),
   ``trajectory.png``, and — when asked to track — executes it with the task's controller (:func:`motion_task`:
   ``whole_body``; for a carry ``whole_body_carry``, the whole carry — pick-up, walk, put-down — not only the lift)
   on the object at the new pose (on its stand, or on the ground when its lowest point is there):
   ``rollout.npz``, ``rollout.mp4`` and ``report.json`` (lifted, lift duration, drops, falls; for a carry also
   the object's final pose against where the re-targeted motion puts it down,
   :func:`genhoi.carry_metrics.evaluate_carry`).

Poses are ``X Y Z YAW``: the object frame's origin (its centroid, m, world) and its heading (deg about +z); the
object is upright. The motion keeps its file's frame rate throughout; the smoothing window is the paper's 3 s at
that rate.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .carried_object import carried_object_trajectory, put_down_pose, retimed_recording
from .config import ControllerName, Method, RunConfig, SceneConfig, TaskName, TrackingConfig, as_member
from .errors import InvalidInputError
from .io import write_json, write_png
from .optimize import RootPath, TerminalConstraints, TerminalParams, retarget_with_result
from .planar_pose import PlanarPose
from .retime import RetargetTiming
from .robot import Robot
from .sim.carry import CarryTarget
from .sources.formats import MotionFormat, ObjectTrajectory, read_motion_record, write_motion
from .tracking.task import ResolvePolicy
from .trajectory import MOTION_FPS, TAIL_WINDOW_FRAMES, Trajectory

#: a hand counts as still at the object while its distance to the surface is within this of the closest (m)
CONTACT_TOLERANCE_M = 0.01
#: :func:`motion_task`: a motion is a carry when its object (or, without the object's trajectory, its root after
#: the key frame) travels this far horizontally (m)
CARRY_TRAVEL_M = 0.5


class KeyFrameRule(str, enum.Enum):
    """How the key frame was chosen."""

    GIVEN = "given"  #: ``--key-frame K``
    OBJECT_MOTION = "object_motion"  #: the object trajectory's first motion, back to the hands' first contact
    CLOSEST_APPROACH = "closest_approach"  #: the hands' closest approach to the object before they stop


class TerminalReference(str, enum.Enum):
    """The terminal problem's reference key frame ``h_N`` (its regularisation target and start)."""

    RECORDED = "recorded"  #: the paper's: the recorded key frame
    OBJECT_ALIGNED = "object_aligned"  #: the key frame moved with the object (:func:`object_aligned_reference`)


class Execution(str, enum.Enum):
    """Whether the re-targeted motion is executed in simulation."""

    NONE = "none"
    TRACK = "track"


@dataclass(frozen=True)
class RetargetConfig:
    """Everything that defines one ``genhoi retarget`` run (stored in ``report.json``).

    Attributes:
        motion_file: the motion (genhoi / whole-body-tracking ``.npz``, GMR pickle, LAFAN1/GMR CSV).
        to_pose: the new object pose.
        object_pose: the object's pose in the recorded motion; ``None`` = the file's object trajectory at frame 0.
        object_name, object_mesh, mass_kg, mesh_scale: the object (library name, or a mesh file with its mass
            in kg and scale to metres).
        key_frame: the key frame (frames of the file), ``None`` = automatic (:func:`choose_key_frame`).
        method: ``full`` re-targets; ``raw`` executes the input motion unchanged on the moved object (baseline).
        task: the :class:`~genhoi.config.TaskName` the motion shows — its tracking controller
            (``whole_body_carry`` for ``carry``) and, when ``optimization`` is ``None``, its terminal problem
            (:func:`genhoi.pipeline.resolve_terminal_params`, as ``genhoi run``); ``None`` = read off the motion
            (:func:`motion_task`).
        execution: :class:`Execution`.
        controller, resolve: the tracking controller (default ``whole_body``) and its handover re-solve.
        root_path: :class:`genhoi.optimize.RootPath` of the tail smoothing.
        terminal_reference: :class:`TerminalReference` of the terminal solve.
        timing: :class:`~genhoi.retime.RetargetTiming` — how the re-targeted walk covers a changed distance:
            ``retimed`` (default) adds or removes whole gait cycles so the walk keeps the recorded speed and cadence
            (the key frame and everything after it then shift; report ``timing``), ``blend`` (the paper's) keeps
            the recorded frames and stretches or shrinks the steps.
        optimization: the terminal problem; ``None`` = ``task``'s (the report records the resolved params and
            task).
        csv_fps: frame rate of a CSV input (the file has none).
        seed, width, height, render_rollout: simulation seed, video size (px), whether to write ``rollout.mp4``.
        put_down_to: for a carry, where the object is to be put down (:class:`~genhoi.sim.carry.CarryTarget`:
            centroid x, y in m on the floor it starts on, heading in deg; ``--put-down-to X Y YAW``): the re-targeted
            motion's carry walk is moved so that its put-down lands there (:func:`genhoi.put_down.correct_put_down`)
            and the carry is evaluated against it; ``None``: the put-down where the re-targeted motion makes it.
    """

    motion_file: str
    to_pose: PlanarPose
    object_pose: PlanarPose | None = None
    object_name: str = "box"
    object_mesh: str | None = None
    mass_kg: float | None = None
    mesh_scale: float = 1.0
    key_frame: int | None = None
    method: Method = Method.FULL
    task: TaskName | None = None
    execution: Execution = Execution.NONE
    controller: ControllerName = ControllerName.WHOLE_BODY
    resolve: ResolvePolicy = ResolvePolicy.ON
    root_path: RootPath = RootPath.SIMILARITY
    terminal_reference: TerminalReference = TerminalReference.RECORDED
    timing: RetargetTiming = RetargetTiming.RETIMED
    optimization: TerminalParams | None = None
    csv_fps: float = MOTION_FPS
    seed: int = 0
    width: int = 640
    height: int = 480
    render_rollout: bool = True
    put_down_to: CarryTarget | None = None

    def __post_init__(self) -> None:
        if isinstance(self.put_down_to, (tuple, list)):  # X Y YAW
            object.__setattr__(self, "put_down_to", CarryTarget(*self.put_down_to))
        elif isinstance(self.put_down_to, dict):  # as to_dict writes it
            object.__setattr__(self, "put_down_to", CarryTarget(**self.put_down_to))
        object.__setattr__(self, "method", Method(self.method))
        if self.method not in (Method.FULL, Method.RAW):
            raise InvalidInputError(f"method: 'full' (re-target) or 'raw' (the input as is), got '{self.method.value}'")
        if self.task is not None:
            object.__setattr__(self, "task", as_member(TaskName, self.task, "task"))
        object.__setattr__(self, "execution", Execution(self.execution))
        object.__setattr__(self, "controller", ControllerName(self.controller))
        object.__setattr__(self, "resolve", ResolvePolicy(self.resolve))
        object.__setattr__(self, "root_path", RootPath(self.root_path))
        object.__setattr__(self, "terminal_reference", as_member(TerminalReference, self.terminal_reference,
                                                                 "terminal_reference"))  # fmt: skip
        object.__setattr__(self, "timing", as_member(RetargetTiming, self.timing, "timing"))
        if self.key_frame is not None and (isinstance(self.key_frame, bool) or int(self.key_frame) != self.key_frame
                                           or self.key_frame < 0):  # fmt: skip
            raise InvalidInputError(f"key_frame: a frame index ≥ 0 or None (auto), got {self.key_frame!r}")

    def to_dict(self) -> dict:
        from dataclasses import asdict

        from .io import to_jsonable

        return to_jsonable(asdict(self))


@dataclass(frozen=True)
class KeyFrameChoice:
    """The key frame and how it was found (``detail``: a sentence for the report)."""

    frame: int
    rule: KeyFrameRule
    detail: str


@dataclass
class RetargetResult:
    """What :func:`retarget_motion` returns."""

    report: dict
    trajectory: Trajectory
    out_dir: Path | None


# -- the steps ------------------------------------------------------------------------------------------------


def hand_surface_distances(robot: Robot, trajectory: Trajectory, mesh, object_pose: np.ndarray) -> np.ndarray:
    """``(T, 2)`` distances (m) of the [left, right] palm contact frames to the object surface at ``object_pose``
    (negative inside a closed mesh)."""
    hands = robot.hand_poses(trajectory.qpos)[:, :, :3, 3].reshape(-1, 3)
    return np.asarray(mesh.closest(hands, pose=object_pose).signed_distances).reshape(-1, 2)


def choose_key_frame(
    robot: Robot,
    trajectory: Trajectory,
    mesh,
    object_pose: np.ndarray,
    object_trajectory: ObjectTrajectory | None = None,
    tolerance_m: float = CONTACT_TOLERANCE_M,
) -> KeyFrameChoice:
    """The first hand–object contact of a motion.

    With ``object_trajectory``: the last frame before the object first moves
    (:meth:`ObjectTrajectory.first_motion_frame`), then back to the first frame from which both palms stay within
    ``tolerance_m`` of their distance to the surface at that frame — the grasp closes before the object moves.
    Without it (or if the object never moves): the hands' closest approach — ``d(t)``, the farther palm's distance
    to the surface at ``object_pose``, is minimal over the motion; the key frame is the first frame with ``d(t) ≤
    min d + tolerance_m`` (where the hands arrive and stop, before the lift carries them away from the recorded
    pose).
    """
    distances = np.abs(hand_surface_distances(robot, trajectory, mesh, object_pose)).max(axis=1)
    if object_trajectory is not None:
        moved = object_trajectory.first_motion_frame()
        if moved is not None:
            frame = moved
            while frame > 0 and distances[frame - 1] <= distances[moved] + tolerance_m:
                frame -= 1
            return KeyFrameChoice(frame, KeyFrameRule.OBJECT_MOTION,
                                  f"the object first moves after frame {moved}; both palms within "
                                  f"{tolerance_m * 100:.0f} cm of that contact from frame {frame}")  # fmt: skip
    closest = float(distances.min())
    frame = int(np.flatnonzero(distances <= closest + tolerance_m)[0])
    return KeyFrameChoice(frame, KeyFrameRule.CLOSEST_APPROACH,
                          f"closest approach of the palms ({closest * 100:.1f} cm from the surface), reached at "
                          f"frame {frame}")  # fmt: skip


def contacts_at_key_frame(robot: Robot, qpos: np.ndarray, mesh, object_pose: np.ndarray) -> np.ndarray:
    """``(2, 4, 4)`` world contact poses [left, right]: the palms' contact frames at ``qpos (36,)`` with their
    positions moved to the closest point of the object's surface at ``object_pose``; orientations kept."""
    poses = np.array(robot.hand_poses(np.asarray(qpos, dtype=float)))
    poses[:, :3, 3] = mesh.closest(poses[:, :3, 3], pose=object_pose).points
    return poses


def tail_window(fps: float) -> int:
    """The paper's 3 s smoothing window in frames at ``fps`` (90 at 30 fps)."""
    return max(1, int(round(TAIL_WINDOW_FRAMES * fps / MOTION_FPS)))


def motion_task(
    trajectory: Trajectory, key_frame: int, object_trajectory: ObjectTrajectory | None, on_the_ground: bool
) -> TaskName:
    """The task a motion shows: ``carry`` when its object travels ``CARRY_TRAVEL_M`` (m) horizontally from where
    it starts (its trajectory in the file), or — without one — when the root travels that far after the
    ``key_frame``; else ``floor-pickup`` for an object ``on_the_ground`` and ``lift`` for one on a stand."""
    if object_trajectory is not None:
        travel = np.linalg.norm(object_trajectory.positions[:, :2] - object_trajectory.positions[0, :2], axis=1)
    else:
        roots = trajectory.qpos[int(key_frame) :, :2]
        travel = np.linalg.norm(roots - roots[0], axis=1)
    if float(travel.max(initial=0.0)) >= CARRY_TRAVEL_M:
        return TaskName.CARRY
    return TaskName.FLOOR_PICKUP if on_the_ground else TaskName.LIFT


# -- the run --------------------------------------------------------------------------------------------------


def retarget_motion(config: RetargetConfig, out_dir: str | Path | None, progress=None) -> RetargetResult:
    """Runs ``genhoi retarget`` (module docstring); with ``out_dir`` writes its files there."""
    from .mesh import Mesh
    from .pipeline import execution_record, object_model, resolve_terminal_params, task_for_targets, track
    from .scene import Scene, build_model

    say = progress or (lambda message: None)
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        from .preflight import writable_folder

        writable_folder(out, "--out")
    robot = Robot.g1()
    record = read_motion_record(config.motion_file, csv_fps=config.csv_fps)
    motion = record.trajectory
    if tuple(motion.joint_names) != tuple(robot.joint_names):
        raise InvalidInputError(f"motion_file: its joints {motion.joint_names[:3]}… are not the G1's")
    section = SceneConfig(object_name=config.object_name, object_mesh=config.object_mesh)
    model = object_model(section, mass=config.mass_kg, mesh_scale=config.mesh_scale)
    mesh = Mesh.from_trimesh(model.mesh)
    if config.object_pose is not None:
        recorded_pose = config.object_pose.matrix()
    elif record.object_trajectory is not None:
        recorded_pose = record.object_trajectory.pose(0)
    else:
        raise InvalidInputError("object_pose: required (--object-pose X Y Z YAW): the motion file records no "
                                "object trajectory")  # fmt: skip
    new_pose = config.to_pose.matrix()
    on_the_ground = rests_on_the_ground(model, new_pose)
    if on_the_ground:
        model = model.on_the_ground()  # no stand (the scene's support; the controller's support height 0)

    say("key frame and contacts …")
    if config.key_frame is not None:
        if config.key_frame >= len(motion):
            raise InvalidInputError(f"key_frame: {config.key_frame} outside the motion's {len(motion)} frames")
        choice = KeyFrameChoice(int(config.key_frame), KeyFrameRule.GIVEN, "given")
    else:
        choice = choose_key_frame(robot, motion, mesh, recorded_pose, record.object_trajectory)
    key = choice.frame
    task = config.task or motion_task(motion, key, record.object_trajectory, on_the_ground)
    contacts = contacts_at_key_frame(robot, motion.qpos[key], mesh, recorded_pose)
    constraints = TerminalConstraints.from_world(contacts, recorded_pose, key)
    targets = constraints.world_targets(new_pose)

    say("re-targeting …")
    params = resolve_terminal_params(config.optimization, task, float(model.mass))
    terminal, retimed, source_frames = None, None, None
    if config.method is Method.FULL:
        aligned_to = recorded_pose if config.terminal_reference is TerminalReference.OBJECT_ALIGNED else None
        result = retarget_with_result(motion, key, constraints, new_pose, robot=robot, params=params,
                                      window=tail_window(motion.fps), root_path=config.root_path,
                                      recorded_object_pose=aligned_to, timing=config.timing)  # fmt: skip
        trajectory, terminal = result.trajectory, result.terminal
        if result.source_frames is not None:  # re-timed: the key frame (and all after it) moved
            key, retimed, source_frames = result.key_frame, result, result.source_frames
    else:
        trajectory = motion.copy()
    put_down, put_down_target = None, None
    if config.put_down_to is not None and task is TaskName.CARRY:  # the second correction: the user's put-down
        from .pipeline import carry_put_down

        put_down_target = config.put_down_to.pose(new_pose)
        trajectory, put_down = carry_put_down(robot, trajectory, key, new_pose, put_down_target, config.method)
    if record.object_trajectory is not None:
        recorded_motion, recorded_object = motion, record.object_trajectory
        if source_frames is not None:  # compare the re-targeted frames with the recorded frames they come from
            recorded_motion, recorded_object = retimed_recording(motion, record.object_trajectory,
                                                                 source_frames)  # fmt: skip
        carried = carried_object_trajectory(robot, recorded_object, recorded_motion, trajectory, recorded_pose,
                                            new_pose)  # fmt: skip
    else:
        carried = None
    written: dict[str, str] = {}
    if out is not None:
        written["genhoi_npz"] = str(write_motion(trajectory, out / "motion_retargeted.npz", MotionFormat.GENHOI_NPZ,
                                                 object_trajectory=carried))  # fmt: skip
        if record.format is not MotionFormat.GENHOI_NPZ:
            tag = "_whole_body" if record.format is MotionFormat.WHOLE_BODY_NPZ else ""
            name = f"motion_retargeted{tag}{record.format.suffix}"
            written[record.format.value] = str(write_motion(
                trajectory, out / name, record.format, layout=record.layout or _default_layout(),
                object_trajectory=carried, robot=robot))  # fmt: skip
        _plot(robot, motion, trajectory, model, new_pose, targets, config, out / "trajectory.png")
        written["trajectory_png"] = str(out / "trajectory.png")

    report: dict = {
        "motion_file": str(config.motion_file),
        "input": {"format": record.format.value, "layout": None if record.layout is None else record.layout.value,
                  "fps": motion.fps, "frames": len(motion)},
        "key_frame": {"frame": choice.frame, "time_s": choice.frame / motion.fps, "rule": choice.rule.value,
                      "detail": choice.detail},
        "timing": _timing_record(config, retimed, choice.frame, key, len(motion), len(trajectory)),
        "task": task.value,
        "object_pose": _pose_record(recorded_pose),
        "to_pose": _pose_record(new_pose),
        "contacts_world": targets[:, :3, 3].tolist(),
        "solver": None if terminal is None else {
            "status": terminal.status.value, "iterations": int(terminal.iterations), "cost": float(terminal.cost),
            "reach": terminal.reach.value,
        },
        "put_down_correction": None if put_down is None else put_down.to_dict(),
        "files": written,
        "config": replace(config, optimization=params, task=task).to_dict(),  # the task and terminal problem resolved
    }  # fmt: skip
    if config.execution is Execution.TRACK:
        say(f"tracking with {config.controller.value} …")
        from .camera import CameraSpec
        from .metrics import evaluate

        scene = Scene(model, new_pose, CameraSpec(width=config.width, height=config.height),
                      robot_qpos=trajectory.qpos[0])  # fmt: skip
        mj_model = build_model(scene)
        run_config = RunConfig(scene=SceneConfig(task=task),
                               tracking=TrackingConfig(controller=config.controller, resolve=config.resolve),
                               seed=config.seed)  # fmt: skip
        task_facts = task_for_targets(scene, key, targets, config.method, robot, params)
        rollout, mj_model = track(scene, trajectory, run_config, mj_model, task_facts)
        evaluation = evaluate(rollout, targets[:, :3, 3], rollout.time_at_reference(key / trajectory.fps))
        report.update({
            "lifted": bool(evaluation.success),
            "lift_duration_s": float(evaluation.lift_duration_s),
            "object_drops": int(evaluation.object_drops),
            "fell": bool(evaluation.fell),
            "controller": rollout.controller,
            "execution": execution_record(rollout),
            "evaluation": evaluation.to_dict(),
        })  # fmt: skip
        if task is TaskName.CARRY:
            report["carry"] = _carry_record(robot, rollout, trajectory, key, model, new_pose, carried,
                                            put_down_target)  # fmt: skip
        if out is not None:
            rollout.save(out / "rollout.npz")
            if config.render_rollout:
                say("rendering rollout.mp4 …")
                from .tracking.render import render_rollout

                render_rollout(mj_model, rollout, scene.camera.name, out / "rollout.mp4", width=config.width,
                               height=config.height, spec=scene.robot)  # fmt: skip
    if out is not None:
        from .io import to_jsonable

        write_json(out / "report.json", to_jsonable(report))
    return RetargetResult(report, trajectory, out)


def rests_on_the_ground(model, pose: np.ndarray) -> bool:
    """Whether the object ``model`` at ``pose (4, 4)`` has its lowest point at the floor (within the scene's
    support tolerance, m) — it then rests on the ground, else on a stand (:attr:`genhoi.scene.Scene.support`)."""
    from .scene.spec import SUPPORT_TOLERANCE

    vertices = np.asarray(model.mesh.vertices) @ pose[:3, :3].T + pose[:3, 3]
    return bool(float(vertices[:, 2].min()) <= SUPPORT_TOLERANCE)


def _carry_record(robot, rollout, trajectory, key, model, new_pose, carried, target=None) -> dict:
    """The carry metrics of a tracked carry against ``target (4, 4)`` (the user's ``put_down_to``), else where the
    re-targeted motion puts the object down (the carried object trajectory's last pose, else
    :func:`~genhoi.carried_object.put_down_pose`)."""
    import dataclasses

    from .carry_metrics import evaluate_carry
    from .io import to_jsonable
    from .tracking.whole_body.carry_schedule import CarrySchedule

    schedule = CarrySchedule.from_reference(trajectory.qpos, trajectory.fps, key)
    if target is not None:
        pass
    elif carried is not None:
        target = carried.pose(len(carried) - 1)
    else:
        target = put_down_pose(robot, trajectory, key, int(round(schedule.release_s * trajectory.fps)), new_pose)
    result = evaluate_carry(rollout, model.mesh.vertices, target, rollout.time_at_reference(schedule.put_down_s))
    return {**to_jsonable(dataclasses.asdict(result)), "target_pose": _pose_record(target)}


def retarget_summary(report: dict) -> str:
    """A short summary of a ``genhoi retarget`` report."""
    key = report["key_frame"]
    lines = [
        f"genhoi retarget — {report['motion_file']} ({report['input']['format']}, {report['input']['frames']} frames "
        f"at {report['input']['fps']:g} fps)",
        f"  key frame          {key['frame']} ({key['time_s']:.2f} s; {key['rule']}: {key['detail']})",
        f"  task               {report['task']}",
    ]
    if report["solver"]:
        lines.append(f"  terminal solve     {report['solver']['status']}, reach {report['solver']['reach']}")
    timing = report.get("timing")
    if timing and timing["cycles"]:
        lines.append(f"  timing             {timing['timing']}: {timing['cycles']:+d} gait cycles, key frame "
                     f"{timing['recorded_key_frame']} → {timing['key_frame']}, {timing['frames']} frames")  # fmt: skip
    if "lifted" in report:
        fell = ", FELL" if report["fell"] else ""
        lines.append(
            f"  execution          {report['controller']}: lifted {'YES' if report['lifted'] else 'no'} "
            f"({report['lift_duration_s']:.2f} s; needs ≥ 1 s), drops {report['object_drops']}{fell}"
        )
    carry = report.get("carry")
    if carry:
        from .carry_metrics import carry_summary_line

        lines.append(f"{carry_summary_line(carry, 'the put-down pose')}: {'SUCCESS' if carry['success'] else 'failed'}")
    for name, path in report["files"].items():
        lines.append(f"  {name:<18} {path}")
    return "\n".join(lines)


def _timing_record(config: RetargetConfig, retimed, recorded_key: int, key: int, frames: int, out_frames: int) -> dict:
    """``report.json``'s ``timing``: the :class:`~genhoi.retime.RetargetTiming` used, the gait cycles it inserted
    (> 0) or removed (< 0), and the key frame and length of the written motion (frames of the input's rate)."""
    return {"timing": config.timing.value, "cycles": 0 if retimed is None else int(retimed.cycles),
            "recorded_key_frame": int(recorded_key), "key_frame": int(key), "recorded_frames": int(frames),
            "frames": int(out_frames)}  # fmt: skip


def _default_layout():
    from .sources.formats import WholeBodyLayout

    return WholeBodyLayout.JOINTS


def _pose_record(pose: np.ndarray) -> dict:
    planar = PlanarPose.from_matrix(pose)
    return {"x": planar.x, "y": planar.y, "z": planar.z, "yaw_deg": planar.yaw_deg}


def _plot(
    robot: Robot,
    motion: Trajectory,
    trajectory: Trajectory,
    model,
    pose: np.ndarray,
    targets: np.ndarray,
    config: RetargetConfig,
    path: Path,
) -> None:
    from .plots import trajectory_comparison

    vertices = model.mesh.vertices @ pose[:3, :3].T + pose[:3, 3]
    image = trajectory_comparison(
        motion.root_pos, robot.hand_poses(motion.qpos)[:, :, :3, 3], trajectory.root_pos,
        robot.hand_poses(trajectory.qpos)[:, :, :3, 3], vertices, contacts=targets[:, :3, 3],
        title=f"{model.name}: input vs {'re-targeted' if config.method is Method.FULL else 'input (raw)'}",
    )  # fmt: skip
    write_png(path, image)


__all__ = [
    "CONTACT_TOLERANCE_M",
    "Execution",
    "CARRY_TRAVEL_M",
    "KeyFrameChoice",
    "KeyFrameRule",
    "RetargetConfig",
    "RetargetResult",
    "TerminalReference",
    "choose_key_frame",
    "contacts_at_key_frame",
    "hand_surface_distances",
    "motion_task",
    "rests_on_the_ground",
    "retarget_motion",
    "retarget_summary",
    "tail_window",
]
