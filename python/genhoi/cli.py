"""The ``genhoi`` command line. Each subcommand lives in the module of its stage; this file
only parses arguments and dispatches."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
import sys

import numpy as np

# argparse value types (every flag is parsed and validated before any work), under this module's private names
from .cli_types import (
    angle_list as _angle_list,
    distance_list as _distance_list,
    finite_float as _finite_float,
    frame_index_or_auto as _key_frame,
    name_list as _name_list,
    non_negative_float as _non_negative_float,
    positive_float as _positive_float,
    positive_int as _positive_int,
)
from .cli_options import (
    TASKS,
    add_object_arguments as _add_object_arguments,
    add_perception_arguments as _add_perception_arguments,
    perception_config as _perception_config,
    add_image_size_arguments as _add_image_size_arguments,
    add_scene_arguments as _add_scene_arguments,
    add_camera_arguments as _add_camera_arguments,
    add_task_argument as _add_task_argument,
    add_controller_arguments as _add_controller_arguments,
    add_root_path_argument as _add_root_path_argument,
    add_refinement_argument as _add_refinement_argument,
    add_rollout_arguments as _add_rollout_arguments,
)
from .objects import OBJECT_NAMES


def _progress(message: str) -> None:
    """Prints a stage's progress line of ``genhoi run`` / ``genhoi retarget`` to stderr."""
    print(f"[genhoi] {message}", file=sys.stderr, flush=True)


def _fk(args: argparse.Namespace) -> int:
    from .robot import Robot

    robot = Robot.g1()
    qpos = robot.default_qpos()
    rng = np.random.default_rng(args.seed)
    limits = robot.joint_limits
    qpos[7:] = rng.uniform(limits[:, 0], limits[:, 1]) * 0.3
    poses = robot.hand_poses(qpos)
    print(f"{robot!r}")
    for side, pose in zip(("left", "right"), poses):
        print(f"{side} hand contact frame at {np.array2string(pose[:3, 3], precision=4)} m")
    return 0


def _object_and_pose(args: argparse.Namespace, *, on_the_ground: bool = False):
    """``(ObjectModel, (4, 4) world pose)`` of the :func:`_add_object_arguments` options: the mesh file (scaled by
    ``--mesh-scale`` where the command has it) or the library object, moved to the ground if ``on_the_ground``."""
    from .objects import ObjectModel, get_object
    from .pipeline import turned_pose

    if args.object_mesh:
        model = ObjectModel.from_mesh_file(
            args.object_mesh, position=args.object_position, mass=args.mass, scale=getattr(args, "mesh_scale", 1.0)
        )
    else:
        model = get_object(args.object)
    if on_the_ground:
        model = model.on_the_ground()
    pose = model.default_pose(args.distance)
    if args.object_position is not None:
        pose[:3, 3] = args.object_position
    return model, turned_pose(pose, args.object_yaw)


def _scene(args: argparse.Namespace) -> int:
    from .camera import CameraSpec
    from .preflight import writable_folder
    from .scene import MeshAssets, Scene, export_scene

    writable_folder(args.out, "--out")
    model, pose = _object_and_pose(args)

    camera = CameraSpec(azimuth_deg=args.azimuth, elevation_deg=args.elevation, distance=args.camera_distance)
    exported = export_scene(Scene(model, pose, camera), args.out, MeshAssets(args.mesh_assets))
    for path in (exported.first_frame, exported.camera_json, exported.scene_xml):
        print(path)
    return 0


def _run_config(args: argparse.Namespace):
    """The :class:`~genhoi.config.RunConfig` of ``genhoi run``'s arguments: ``--config`` (a config or a run's
    ``report.json``) as it is, else ``--preset`` with the stage options applied."""
    from .config import MotionConfig, RunConfig, SceneConfig, TrackingConfig, VideoConfig
    from .extraction.config import RefinementMode
    from .presets import get_preset
    from .tracking.task import ResolvePolicy

    if args.config:
        return RunConfig.load(args.config)
    base = get_preset(args.preset)
    return base.replace(
        scene=SceneConfig(
            object_name=args.object,
            object_mesh=args.object_mesh,
            object_position=args.object_position,
            distance=args.distance,
            azimuth_deg=args.azimuth,
            width=args.width,
            height=args.height,
            task=args.task,
            object_yaw_deg=args.object_yaw,
            carry_to=args.carry_to,
        ),
        video=VideoConfig(backend=args.video, duration_s=args.duration, prompt=args.prompt),
        motion=MotionConfig(backend=args.motion, motion_file=args.motion_file),
        perception=_perception_config(
            args, hand_noise_px=base.perception.hand_noise_px, truth_quality=base.perception.truth_quality
        ),
        extraction=(
            base.extraction
            if args.refinement is None
            else dataclasses.replace(base.extraction, refinement=RefinementMode(args.refinement))
        ),
        tracking=TrackingConfig(
            controller=args.controller,
            resolve=ResolvePolicy.OFF if args.no_resolve else base.tracking.resolve,
            root_noise_m=args.root_noise,
        ),
        method=args.method,
        root_path=args.root_path,
        seed=args.seed,
        render_rollout=not args.no_rollout_video,
    )


def _run(args: argparse.Namespace) -> int:
    from .pipeline import run, summary

    config = _run_config(args)

    result = run(config, args.out, progress=_progress)
    print(summary(result.report))
    print(f"  run folder         {result.out_dir}")
    return 0 if result.report["success"] or not args.fail_on_miss else 1


def _retarget(args: argparse.Namespace) -> int:
    from .motion_retarget import Execution, RetargetConfig, retarget_motion, retarget_summary
    from .planar_pose import PlanarPose
    from .sim.carry import CarryTarget
    from .tracking.task import ResolvePolicy

    key_frame = None if args.key_frame == "auto" else int(args.key_frame)
    config = RetargetConfig(
        motion_file=args.motion, to_pose=PlanarPose(*args.to_pose),
        object_pose=PlanarPose(*args.object_pose) if args.object_pose is not None else None,
        object_name=args.object or "box", object_mesh=args.object_mesh, mass_kg=args.mass, mesh_scale=args.mesh_scale,
        key_frame=key_frame, method=args.method, task=None if args.task == "auto" else args.task,
        terminal_reference=args.terminal_reference, timing=args.timing,
        execution=Execution.TRACK if args.track else Execution.NONE,
        controller=args.controller, resolve=ResolvePolicy.OFF if args.no_resolve else ResolvePolicy.ON,
        csv_fps=args.csv_fps,
        seed=args.seed, width=args.width, height=args.height, render_rollout=not args.no_rollout_video,
        put_down_to=None if args.put_down_to is None else CarryTarget(*args.put_down_to),
    )  # fmt: skip

    result = retarget_motion(config, args.out, progress=_progress)
    print(retarget_summary(result.report))
    return 0 if result.report.get("lifted", True) or not args.fail_on_miss else 1


def _bench(args: argparse.Namespace) -> int:
    from .bench import BenchConfig, run_bench
    from .preflight import writable_folder
    from .tracking.task import ResolvePolicy

    config = BenchConfig(
        objects=args.objects, distances=args.distances, trials=args.trials,
        methods=args.methods, table2=not args.no_table2, table4=not args.no_table4,
        table4_distances=args.table4_distances, table4_trials=args.table4_trials,
        table4_methods=args.table4_methods, table4_timing=args.table4_timing,
        azimuths=args.azimuths, seed=args.seed, workers=args.workers,
        executor=args.executor, width=args.width, height=args.height, root_path=args.root_path,
        controller=args.controller, resolve=ResolvePolicy.OFF if args.no_resolve else ResolvePolicy.ON,
        tasks=args.tasks, task_seeds=args.task_seeds, task_distance=args.task_distance,
        task_object_yaw_deg=args.task_object_yaw,
    )  # fmt: skip
    writable_folder(args.out, "--out")
    tables = run_bench(config, args.out, progress=lambda m: print(f"[genhoi bench] {m}", file=sys.stderr, flush=True))
    if config.tasks:
        print((Path(args.out) / "tasks.md").read_text())
        print(f"wall time {tables['wall_time_s']:.0f} s; results in {args.out}")
        return 0
    if config.table2:
        print((Path(args.out) / "table2.md").read_text())
    if config.table4:
        print((Path(args.out) / "table4.md").read_text())
    print(f"wall time {tables['wall_time_s']:.0f} s; results in {args.out}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from .config import TaskName
    from .preflight import writable_folder
    from .sim.command import demo_command

    writable_folder(args.out, "--out")
    model, pose = _object_and_pose(args, on_the_ground=args.task in (TaskName.FLOOR_PICKUP.value, TaskName.CARRY.value))
    return demo_command(args, model, pose)


def _extract(args: argparse.Namespace) -> int:
    from .extraction.command import extract_command

    perception = _perception_config(
        args,
        vlm_model=args.vlm_model,
        vlm_base_url=args.vlm_base_url,
        hand_noise_px=args.hand_noise_px,
        truth_quality=args.truth_quality,
    )
    return extract_command(args, perception)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="genhoi", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    fk = sub.add_parser("fk", help="forward kinematics of the G1 hands at a random configuration")
    fk.add_argument("--seed", type=int, default=0)
    fk.set_defaults(handler=_fk)
    scene = sub.add_parser("scene", help="build the real-to-sim scene: first_frame.png, camera.json, scene.xml")
    _add_object_arguments(scene, None)
    scene.add_argument("--mass", type=_positive_float, default=2.0, help="mass of a --object-mesh object (kg)")
    scene.add_argument(
        "--mesh-scale",
        type=_positive_float,
        default=1.0,
        help="scale of --object-mesh to metres (mm: 0.001); the scaled object must measure 2 cm to 3 m",
    )
    _add_camera_arguments(
        scene, "camera azimuth (deg): 0 = facing the robot from beyond the object, 90 = its left, 180 = behind it"
    )
    scene.add_argument(
        "--camera-distance", type=_positive_float, default=3.5, help="camera distance to the look-at point (m)"
    )
    scene.add_argument(
        "--mesh-assets",
        choices=("reference", "copy"),
        default="reference",
        help="scene.xml finds the robot meshes in the installed package, or in a copy in --out",
    )
    scene.add_argument("--out", required=True, help="output folder")
    scene.set_defaults(handler=_scene)

    from .config import Method
    from .presets import PRESETS

    run = sub.add_parser("run", help="the whole pipeline on one scene (default: box at 1.8 m, offline backends)")
    run.add_argument(
        "--config",
        metavar="JSON",
        help="run exactly this config (a config file or a run's "
        "report.json; every other run option but --out and --fail-on-miss is ignored)",
    )
    run.add_argument(
        "--preset",
        choices=PRESETS.names(),
        default="offline",
        help="named values the options below start from (default: offline)",
    )
    _add_scene_arguments(run)
    run.add_argument("--seed", type=int, default=0)
    _add_task_argument(run)
    run.add_argument("--video", choices=("sim", "seedance"), default="sim", help="video source")
    run.add_argument("--motion", choices=("sim", "gmr"), default="sim", help="motion source")
    run.add_argument(
        "--motion-file",
        help="GVHMR+GMR output (pickle or CSV) for --motion gmr; pickles are read with "
        "a restricted unpickler (numpy arrays and plain values only: no code runs)",
    )
    _add_perception_arguments(run)
    _add_controller_arguments(
        run,
        "whole_body (torque-only walk + stance, default), policy (walk only), assisted (evaluation aid: a pelvis "
        "spring carries the robot)",
        "whole_body: no terminal re-solve at the walk → stance handover",
    )
    run.add_argument("--method", choices=[m.value for m in Method], default="full")
    run.add_argument("--duration", type=_positive_float, default=5.0, help="video length (s)")
    _add_image_size_arguments(run)
    run.add_argument(
        "--root-noise",
        type=_non_negative_float,
        default=0.0,
        help="root-tracking noise σ of the assisted controller (m)",
    )
    run.add_argument("--prompt", help="override the object's default video prompt")
    _add_root_path_argument(
        run, "root correction of the tail smoothing: re-scale the walk (default) or the paper's offset blend"
    )
    _add_refinement_argument(run, None, "contact refinement: the surface search (the preset's) or the paper's rules")
    _add_rollout_arguments(run, "exit 1 when the lift fails")
    run.add_argument("--out", default="runs/default", help="run folder (default: runs/default)")
    run.set_defaults(handler=_run)

    from .bench import METHODS, OBJECTS, TABLE2_DISTANCES, TABLE4_DISTANCES, TABLE4_METHODS
    from .retime import RetargetTiming

    bench = sub.add_parser("bench", help="the paper's evaluation: Table II (+ Table IV, azimuth sweep)")
    bench.add_argument(
        "--objects", type=_name_list(OBJECTS), default=OBJECTS, help=f"comma-separated objects (of {','.join(OBJECTS)})"
    )
    bench.add_argument(
        "--distances",
        type=_distance_list,
        default=TABLE2_DISTANCES,
        help="Table II distances (m), comma-separated (default: " + ",".join(f"{d:g}" for d in TABLE2_DISTANCES) + ")",
    )
    bench.add_argument("--trials", type=_positive_int, default=3, help="executions per video and method")
    bench.add_argument(
        "--methods", type=_name_list(METHODS), default=METHODS, help=f"comma-separated methods (of {','.join(METHODS)})"
    )
    bench.add_argument("--no-table2", action="store_true", help="skip Table II (e.g. to measure Table IV alone)")
    bench.add_argument("--no-table4", action="store_true", help="skip Table IV (steerable re-targeting)")
    bench.add_argument(
        "--table4-distances",
        type=_distance_list,
        default=TABLE4_DISTANCES,
        help="Table IV evaluation distances (m), comma-separated",
    )
    bench.add_argument("--table4-trials", type=_positive_int, default=10)
    bench.add_argument(
        "--table4-methods",
        type=_name_list(TABLE4_METHODS),
        default=TABLE4_METHODS,
        help=f"Table IV's methods, comma-separated (of {','.join(TABLE4_METHODS)})",
    )
    bench.add_argument(
        "--table4-timing",
        choices=[timing.value for timing in RetargetTiming],
        default=RetargetTiming.RETIMED.value,
        help="Table IV's re-targeting: retimed = whole gait cycles added/removed so the walk keeps the video's "
        "speed and cadence, then the tail blend (default); blend = the terminal correction alone (the paper)",
    )
    bench.add_argument(
        "--azimuths", type=_angle_list, default=(), help="camera-azimuth sweep, e.g. 0,30,60,90,120,150,180 (deg)"
    )
    _add_controller_arguments(
        bench,
        "controller of every execution (default whole_body; assisted adds root noise)",
        "whole_body: no terminal re-solve at the handover",
    )
    bench.add_argument(
        "--tasks",
        type=_name_list(TASKS),
        default=(),
        help=f"the task table instead of Tables II/IV: comma-separated tasks (of {','.join(TASKS)}), the box, "
        "full method, --task-seeds videos each",
    )
    bench.add_argument("--task-seeds", type=_positive_int, default=10, help="videos (seeds) per task of --tasks")
    bench.add_argument("--task-distance", type=_positive_float, default=1.8, help="box distance of --tasks (m)")
    bench.add_argument(
        "--task-object-yaw", type=_finite_float, default=0.0, metavar="DEG", help="box turned about z for --tasks"
    )
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--workers", type=_positive_int, default=2, help="local worker processes")
    bench.add_argument("--executor", choices=("local", "ray"), default="local")
    _add_image_size_arguments(bench)
    _add_root_path_argument(bench, "root correction of the tail smoothing (offset = the paper's blend)")
    bench.add_argument("--out", default="runs/bench", help="output folder (finished jobs are cached there)")
    bench.set_defaults(handler=_bench)
    retarget = sub.add_parser("retarget", help="re-target your own motion file to a moved object (no video)")
    retarget.add_argument(
        "--motion",
        required=True,
        help="motion file: genhoi or whole-body-tracking .npz, GMR .pkl/.pickle (restricted "
        "unpickler: no code runs) or LAFAN1/GMR .csv; detected by content",
    )
    which = retarget.add_mutually_exclusive_group(required=True)
    which.add_argument("--object", choices=OBJECT_NAMES, help="a library object")
    which.add_argument("--object-mesh", metavar="PATH", help="a watertight mesh file (m) of your object")
    retarget.add_argument(
        "--mass", type=_positive_float, default=None, help="mass of a --object-mesh object (kg; default 2)"
    )
    retarget.add_argument("--mesh-scale", type=_positive_float, default=1.0, help="scale of --object-mesh to metres")
    retarget.add_argument(
        "--object-pose",
        type=_finite_float,
        nargs=4,
        metavar=("X", "Y", "Z", "YAW"),
        default=None,
        help="the object's pose in the recorded motion: centroid (m) and heading (deg); default: "
        "the file's object trajectory at its first frame",
    )
    retarget.add_argument(
        "--to-pose",
        type=_finite_float,
        nargs=4,
        metavar=("X", "Y", "Z", "YAW"),
        required=True,
        help="the new object pose: centroid (m) and heading (deg)",
    )
    retarget.add_argument(
        "--put-down-to",
        type=_finite_float,
        nargs=3,
        metavar=("X", "Y", "YAW"),
        default=None,
        help="a carry: where to put the object down, centroid x y (m) on the floor it starts on and heading (deg); "
        "the carry walk is corrected so that the put-down lands there (default: where the re-targeted motion puts it)",
    )
    retarget.add_argument(
        "--key-frame",
        type=_key_frame,
        default="auto",
        help="key frame (first contact; a frame of the file) or auto (default)",
    )
    retarget.add_argument(
        "--method",
        choices=("full", "raw"),
        default="full",
        help="full: re-target (default); raw: the input motion unchanged (baseline)",
    )
    retarget.add_argument(
        "--task",
        choices=("auto", *TASKS),
        default="auto",
        help="what the motion shows (its --track controller; carry: whole_body_carry, the whole carry); auto "
        "(default): carry when the object (or the root after the key frame) travels 0.5 m, else floor-pickup or "
        "lift by the object's support",
    )
    retarget.add_argument(
        "--terminal-reference",
        choices=("recorded", "object_aligned"),
        default="recorded",
        help="the terminal solve's reference key frame: recorded (the paper's, default) or moved with the object",
    )
    retarget.add_argument(
        "--timing",
        choices=[timing.value for timing in RetargetTiming],
        default=RetargetTiming.RETIMED.value,
        help="how the walk covers a changed distance: retimed = whole gait cycles added/removed so it keeps the "
        "motion's speed and cadence (default; the key frame and all after it shift); blend = the recorded frames, "
        "steps stretched or shrunk (the paper)",
    )
    retarget.add_argument("--track", action="store_true", help="execute in simulation: rollout.mp4 + report.json")
    _add_controller_arguments(retarget, "controller of --track", "whole_body: no re-solve at the handover")
    retarget.add_argument("--csv-fps", type=_positive_float, default=30.0, help="frame rate of a CSV motion")
    retarget.add_argument("--seed", type=int, default=0)
    _add_image_size_arguments(retarget)
    _add_rollout_arguments(retarget, "exit 1 when --track does not lift")
    retarget.add_argument("--out", required=True, help="output folder")
    retarget.set_defaults(handler=_retarget)
    demo = sub.add_parser("demo", help="offline demonstrator video: video.mp4 + ground_truth.json + first_frame.png")
    _add_object_arguments(demo, None)
    demo.add_argument("--mass", type=_positive_float, default=2.0, help="mass of a --object-mesh object (kg)")
    _add_camera_arguments(demo, "camera azimuth (deg; 0 = facing the robot)")
    demo.add_argument("--duration", type=_positive_float, default=5.0, help="video length (s)")
    demo.add_argument("--seed", type=int, default=0)
    _add_task_argument(demo)
    demo.add_argument("--prompt", default=None, help="override the object's default prompt")
    demo.add_argument("--out", required=True, help="output folder")
    demo.set_defaults(handler=_demo)
    extract = sub.add_parser("extract", help="contact-aware constraints from a video: constraints.json + diagnostics")
    extract.add_argument("--scene", required=True, help="scene folder (camera.json + scene.xml of `genhoi scene`)")
    extract.add_argument("--video", required=True, help="the generated video")
    extract.add_argument(
        "--motion",
        required=True,
        help="motion recovered from it (genhoi .npz, GMR .pkl/.pickle or "
        ".csv); pickles are read with a restricted unpickler (numpy arrays and plain values only: "
        "no code runs)",
    )
    extract.add_argument("--out", required=True, help="output folder")
    _add_perception_arguments(extract)
    extract.add_argument("--vlm-model", default=None, help="VLM model id (default env GENHOI_VLM_MODEL)")
    extract.add_argument("--vlm-base-url", default=None, help="chat-completions base URL (env GENHOI_VLM_BASE_URL)")
    extract.add_argument(
        "--ground-truth",
        default=None,
        help="demonstrator ground_truth.json for the sim emulators (default: beside the video)",
    )
    extract.add_argument(
        "--hand-noise-px", type=_non_negative_float, default=4.0, help="sim hand-keypoint noise σ (px)"
    )
    extract.add_argument(
        "--truth-quality",
        choices=("full", "fast"),
        default="full",
        help="how the sim emulators re-render the truth (fast: no shadows/multisampling)",
    )
    extract.add_argument(
        "--no-contact-detection",
        action="store_true",
        help="use the coarse points as targets (the paper's W/o Cont. Det. ablation)",
    )
    extract.add_argument("--seed", type=int, default=0)
    _add_refinement_argument(
        extract, "surface_search", "contact refinement: the surface search (default) or the paper's rules"
    )
    extract.set_defaults(handler=_extract)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from .errors import GenhoiError, Interrupted
    from .secrets import redact

    try:
        return args.handler(args)
    except Interrupted as error:
        print(f"genhoi: {error}; finished work is kept", file=sys.stderr)
        return 128 + error.signal_number
    except GenhoiError as error:
        print(redact(f"genhoi: error: {error}"), file=sys.stderr)
        return 2
    except OSError as error:  # a file system failure after the up-front checks (disk full, a vanished folder)
        print(redact(f"genhoi: error: {type(error).__name__}: {error}"), file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
