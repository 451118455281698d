"""The ``genhoi`` command line. Each subcommand lives in the module of its stage; this file
only parses arguments and dispatches."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
import sys

import numpy as np

from .objects import OBJECT_NAMES

#: the tasks of ``genhoi run`` / ``genhoi demo`` (:class:`genhoi.config.TaskName`)
TASKS = ("lift", "floor-pickup")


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


def _scene(args: argparse.Namespace) -> int:
    from .objects import ObjectModel, get_object
    from .pipeline import turned_pose
    from .preflight import writable_folder
    from .scene import MeshAssets, Scene, export_scene

    writable_folder(args.out, "--out")

    if args.object_mesh:
        model = ObjectModel.from_mesh_file(
            args.object_mesh, position=args.object_position, mass=args.mass, scale=args.mesh_scale
        )
    else:
        model = get_object(args.object)
    pose = model.default_pose(args.distance)
    if args.object_position is not None:
        pose[:3, 3] = args.object_position
    pose = turned_pose(pose, args.object_yaw)
    from .camera import CameraSpec

    camera = CameraSpec(azimuth_deg=args.azimuth, elevation_deg=args.elevation, distance=args.camera_distance)
    exported = export_scene(Scene(model, pose, camera), args.out, MeshAssets(args.mesh_assets))
    for path in (exported.first_frame, exported.camera_json, exported.scene_xml):
        print(path)
    return 0


def _add_object_arguments(parser: argparse.ArgumentParser, default_object: str | None) -> None:
    """``--object`` | ``--object-mesh`` (one required when ``default_object`` is None), ``--object-position``,
    ``--distance``."""
    which = parser.add_mutually_exclusive_group(required=default_object is None)
    which.add_argument(
        "--object",
        choices=OBJECT_NAMES,
        default=default_object,
        help="a library object" + (f" (default: {default_object})" if default_object else ""),
    )
    which.add_argument("--object-mesh", metavar="PATH", help="a watertight mesh file (m) of your object")
    parser.add_argument(
        "--object-position",
        type=_finite_float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        default=None,
        help="world position of the object centroid (m); default: the paper placement",
    )
    parser.add_argument(
        "--distance", type=_positive_float, default=None, help="object distance in front of the robot (m)"
    )
    parser.add_argument(
        "--object-yaw",
        type=_finite_float,
        default=0.0,
        metavar="DEG",
        help="turn the object about the vertical through its centroid (deg, counter-clockwise from above)",
    )


def _add_perception_arguments(parser: argparse.ArgumentParser) -> None:
    """The extraction backends of ``genhoi run`` and ``genhoi extract``: ``--keyframe``, ``--depth`` /
    ``--depth-model``, ``--hands`` / ``--hands-model`` (choices from the config enums)."""
    from .config import DepthBackend, HandsBackend, KeyframeBackend

    parser.add_argument(
        "--keyframe", choices=[b.value for b in KeyframeBackend], default="offline", help="key-frame selector"
    )
    parser.add_argument("--depth", choices=[b.value for b in DepthBackend], default="sim", help="depth estimator")
    parser.add_argument("--depth-model", default=None, help="Depth Anything V2 ONNX file for --depth onnx")
    parser.add_argument(
        "--hands", choices=[b.value for b in HandsBackend], default="sim", help="hand keypoint detector"
    )
    parser.add_argument("--hands-model", default=None, help="ViTPose COCO-WholeBody ONNX file for --hands onnx")


def _add_image_size_arguments(parser: argparse.ArgumentParser) -> None:
    """``--width`` / ``--height`` of the rendered images (px)."""
    parser.add_argument("--width", type=_image_size, default=640, help="image width (px)")
    parser.add_argument("--height", type=_image_size, default=480, help="image height (px)")


def _add_scene_arguments(parser: argparse.ArgumentParser) -> None:
    _add_object_arguments(parser, "box")
    parser.add_argument("--azimuth", type=_finite_float, default=30.0, help="camera azimuth (deg)")


def _run_config(args: argparse.Namespace):
    """The :class:`~genhoi.config.RunConfig` of ``genhoi run``'s arguments: ``--config`` (a config or a run's
    ``report.json``) as it is, else ``--preset`` with the stage options applied."""
    from .config import MotionConfig, PerceptionConfig, RunConfig, SceneConfig, TrackingConfig, VideoConfig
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
        ),
        video=VideoConfig(backend=args.video, duration_s=args.duration, prompt=args.prompt),
        motion=MotionConfig(backend=args.motion, motion_file=args.motion_file),
        perception=PerceptionConfig(
            keyframe=args.keyframe,
            depth=args.depth,
            hands=args.hands,
            depth_model=args.depth_model,
            hands_model=args.hands_model,
            hand_noise_px=base.perception.hand_noise_px,
            truth_quality=base.perception.truth_quality,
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

    def progress(message: str) -> None:
        print(f"[genhoi] {message}", file=sys.stderr, flush=True)

    result = run(config, args.out, progress=progress)
    print(summary(result.report))
    print(f"  run folder         {result.out_dir}")
    return 0 if result.report["success"] or not args.fail_on_miss else 1


def _retarget(args: argparse.Namespace) -> int:
    from .motion_retarget import Execution, PlanarPose, RetargetConfig, retarget_motion, retarget_summary
    from .tracking.task import ResolvePolicy

    key_frame = None if args.key_frame == "auto" else int(args.key_frame)
    config = RetargetConfig(
        motion_file=args.motion, to_pose=PlanarPose(*args.to_pose),
        object_pose=PlanarPose(*args.object_pose) if args.object_pose is not None else None,
        object_name=args.object or "box", object_mesh=args.object_mesh, mass_kg=args.mass, mesh_scale=args.mesh_scale,
        key_frame=key_frame, method=args.method, execution=Execution.TRACK if args.track else Execution.NONE,
        controller=args.controller, resolve=ResolvePolicy.OFF if args.no_resolve else ResolvePolicy.ON,
        csv_fps=args.csv_fps,
        seed=args.seed, width=args.width, height=args.height, render_rollout=not args.no_rollout_video,
    )  # fmt: skip

    def progress(message: str) -> None:
        print(f"[genhoi] {message}", file=sys.stderr, flush=True)

    result = retarget_motion(config, args.out, progress=progress)
    print(retarget_summary(result.report))
    return 0 if result.report.get("lifted", True) or not args.fail_on_miss else 1


def _key_frame(text: str) -> str:
    """``auto`` or a frame index ≥ 0."""
    if text == "auto":
        return text
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a frame index or 'auto', got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a frame index ≥ 0, got {value}")
    return str(value)


# -- argparse types: every flag is parsed and validated before any work --------------------


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _image_size(text: str) -> int:
    value = _positive_int(text)
    if not 16 <= value <= 8192:
        raise argparse.ArgumentTypeError(f"expected an image size of 16 to 8192 px, got {value}")
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    value = _finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _non_negative_float(text: str) -> float:
    value = _finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number ≥ 0, got {text!r}")
    return value


def _distance_list(text: str) -> tuple[float, ...]:
    """Comma-separated positive distances (m), at least one."""
    values = tuple(_positive_float(part.strip()) for part in text.split(",") if part.strip())
    if not values:
        raise argparse.ArgumentTypeError("expected at least one distance, e.g. 1.0,1.5")
    return values


def _angle_list(text: str) -> tuple[float, ...]:
    """Comma-separated finite angles (deg); may be empty."""
    return tuple(_finite_float(part.strip()) for part in text.split(",") if part.strip())


def _name_list(choices: tuple[str, ...]):
    """An argparse type: comma-separated names, each one of ``choices``, at least one, no repeats."""

    def parse(text: str) -> tuple[str, ...]:
        names = tuple(part.strip() for part in text.split(",") if part.strip())
        unknown = [name for name in names if name not in choices]
        if unknown:
            raise argparse.ArgumentTypeError(f"unknown {unknown}; choose from {', '.join(choices)}")
        if not names:
            raise argparse.ArgumentTypeError(f"expected at least one of {', '.join(choices)}")
        if len(set(names)) != len(names):
            raise argparse.ArgumentTypeError(f"repeated names in {text!r}")
        return names

    return parse


def _bench(args: argparse.Namespace) -> int:
    from .bench import BenchConfig, run_bench
    from .preflight import writable_folder
    from .tracking.task import ResolvePolicy

    config = BenchConfig(
        objects=args.objects, distances=args.distances, trials=args.trials,
        methods=args.methods, table4=not args.no_table4,
        table4_distances=args.table4_distances, table4_trials=args.table4_trials,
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
    print((Path(args.out) / "table2.md").read_text())
    if config.table4:
        print((Path(args.out) / "table4.md").read_text())
    print(f"wall time {tables['wall_time_s']:.0f} s; results in {args.out}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .camera import CameraSpec
    from .config import TaskName
    from .objects import ObjectModel, get_object
    from .io import write_png
    from .pipeline import turned_pose
    from .preflight import writable_folder
    from .scene import Scene, render_scene
    from .sources.prompts import task_prompt
    from .sim.demonstrator import SimDemonstratorSource

    writable_folder(args.out, "--out")

    if args.object_mesh:
        model = ObjectModel.from_mesh_file(args.object_mesh, position=args.object_position, mass=args.mass)
    else:
        model = get_object(args.object)
    if args.task == TaskName.FLOOR_PICKUP.value:
        model = model.on_the_ground()
    pose = model.default_pose(args.distance)
    if args.object_position is not None:
        pose[:3, 3] = args.object_position
    pose = turned_pose(pose, args.object_yaw)
    scene = Scene(model, pose, CameraSpec(azimuth_deg=args.azimuth, elevation_deg=args.elevation))
    first, _ = render_scene(scene)
    out = Path(args.out)
    print(write_png(out / "first_frame.png", first.rgb))
    source = SimDemonstratorSource(scene, seed=args.seed, out_dir=out)
    source.generate(first.rgb, task_prompt(model, args.prompt), args.duration)
    truth = source.last_ground_truth
    assert truth is not None  # generate() sets it
    print(out / "video.mp4")
    print(out / "ground_truth.json")
    print(f"contact at frame {truth.contact_frame} ({truth.contact_time:.2f} s); hands visible {truth.hand_visible}")
    return 0


def _extract(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .config import PerceptionConfig
    from .errors import InvalidInputError
    from .extraction import DigitalTwin, ExtractionConfig, write_outputs
    from .factory import build_extractor
    from .robot import Robot
    from .preflight import existing_file, writable_folder
    from .trajectory import MOTION_FPS, Trajectory
    from .video import read_video

    trajectory = Trajectory.from_file(args.motion)  # first: cheap, and a hostile file is refused before any work
    writable_folder(args.out, "--out")
    existing_file(args.video, "--video")
    for flag, path in (("--depth-model", args.depth_model if args.depth == "onnx" else None),
                       ("--hands-model", args.hands_model if args.hands == "onnx" else None)):  # fmt: skip
        if path is not None:
            existing_file(path, flag)
    twin = DigitalTwin.from_scene_dir(args.scene)
    video = read_video(args.video)
    if abs(trajectory.fps - MOTION_FPS) > 1e-6:
        trajectory = trajectory.resample(MOTION_FPS)
    perception = PerceptionConfig(
        keyframe=args.keyframe,
        depth=args.depth,
        hands=args.hands,
        depth_model=args.depth_model,
        hands_model=args.hands_model,
        vlm_model=args.vlm_model,
        vlm_base_url=args.vlm_base_url,
        hand_noise_px=args.hand_noise_px,
        truth_quality=args.truth_quality,
    )
    truth = None
    if perception.emulated:
        from .sim.truth import RenderedTruth
        from .sim.ground_truth import GroundTruth

        truth_path = Path(args.ground_truth) if args.ground_truth else Path(args.video).parent / "ground_truth.json"
        if not truth_path.exists():
            raise InvalidInputError(
                f"--ground-truth: the sim emulators need the demonstrator's ground truth ({truth_path} not found)"
            )
        ground_truth = GroundTruth.load(truth_path)
        truth = RenderedTruth.from_scene_dir(args.scene, twin.camera, ground_truth, perception.truth_quality)
        from .preflight import check_video_matches_truth

        check_video_matches_truth(video.frames, truth)
    config = ExtractionConfig(refinement=args.refinement)
    extractor = build_extractor(twin, Robot.g1(), perception, config, args.seed, truth)
    extraction = extractor.extract(video, trajectory, contact_detection=not args.no_contact_detection)
    paths = write_outputs(extraction, twin.camera, args.out)
    constraints = extraction.constraints
    for path in paths.values():
        print(path)
    print(
        f"key frame {constraints.key_frame} ({constraints.key_time_s:.2f} s), depth fit median error "
        f"{constraints.depth_fit.residual_depth_median_m * 100:.1f} cm"
    )
    for name, hand in zip(("left", "right"), constraints.hands):
        print(
            f"{name}: {'visible' if hand.visible else 'occluded'} ({hand.visibility_confidence:.2f}) "
            f"target {np.array2string(hand.target, precision=3)} m ({hand.rule})"
        )
    if truth is not None:
        truth.close()
    return 0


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
    scene.add_argument(
        "--azimuth",
        type=_finite_float,
        default=30.0,
        help="camera azimuth (deg): 0 = facing the robot from beyond the object, 90 = its left, 180 = behind it",
    )
    scene.add_argument("--elevation", type=_finite_float, default=20.0, help="camera elevation (deg)")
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

    from .config import ControllerName, Method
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
    run.add_argument(
        "--task",
        choices=TASKS,
        default="lift",
        help="lift (the paper's: object on its support) or floor-pickup (object on the ground: squat)",
    )
    run.add_argument("--video", choices=("sim", "seedance"), default="sim", help="video source")
    run.add_argument("--motion", choices=("sim", "gmr"), default="sim", help="motion source")
    run.add_argument(
        "--motion-file",
        help="GVHMR+GMR output (pickle or CSV) for --motion gmr; pickles are read with "
        "a restricted unpickler (numpy arrays and plain values only: no code runs)",
    )
    _add_perception_arguments(run)
    run.add_argument("--controller", choices=[c.value for c in ControllerName], default="whole_body",
                     help="whole_body (torque-only walk + stance, default), policy (walk only), assisted (evaluation "
                     "aid: a pelvis spring carries the robot)")  # fmt: skip
    run.add_argument("--no-resolve", action="store_true",
                     help="whole_body: no terminal re-solve at the walk → stance handover")  # fmt: skip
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
    run.add_argument(
        "--root-path",
        choices=("similarity", "offset"),
        default="similarity",
        help="root correction of the tail smoothing: re-scale the walk (default) or the paper's offset blend",
    )
    run.add_argument(
        "--refinement",
        choices=("surface_search", "paper"),
        default=None,
        help="contact refinement: the surface search (the preset's) or the paper's rules",
    )
    run.add_argument("--no-rollout-video", action="store_true", help="skip rendering rollout.mp4")
    run.add_argument("--fail-on-miss", action="store_true", help="exit 1 when the lift fails")
    run.add_argument("--out", default="runs/default", help="run folder (default: runs/default)")
    run.set_defaults(handler=_run)

    from .bench import METHODS, OBJECTS, TABLE2_DISTANCES, TABLE4_DISTANCES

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
    bench.add_argument("--no-table4", action="store_true", help="skip Table IV (steerable re-targeting)")
    bench.add_argument(
        "--table4-distances",
        type=_distance_list,
        default=TABLE4_DISTANCES,
        help="Table IV evaluation distances (m), comma-separated",
    )
    bench.add_argument("--table4-trials", type=_positive_int, default=10)
    bench.add_argument(
        "--azimuths", type=_angle_list, default=(), help="camera-azimuth sweep, e.g. 0,30,60,90,120,150,180 (deg)"
    )
    bench.add_argument(
        "--controller",
        choices=[c.value for c in ControllerName],
        default="whole_body",
        help="controller of every execution (default whole_body; assisted adds root noise)",
    )
    bench.add_argument("--no-resolve", action="store_true", help="whole_body: no terminal re-solve at the handover")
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
    bench.add_argument(
        "--root-path",
        choices=("similarity", "offset"),
        default="similarity",
        help="root correction of the tail smoothing (offset = the paper's blend)",
    )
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
    retarget.add_argument("--track", action="store_true", help="execute in simulation: rollout.mp4 + report.json")
    retarget.add_argument(
        "--controller", choices=[c.value for c in ControllerName], default="whole_body", help="controller of --track"
    )
    retarget.add_argument("--no-resolve", action="store_true", help="whole_body: no re-solve at the handover")
    retarget.add_argument("--csv-fps", type=_positive_float, default=30.0, help="frame rate of a CSV motion")
    retarget.add_argument("--seed", type=int, default=0)
    _add_image_size_arguments(retarget)
    retarget.add_argument("--no-rollout-video", action="store_true", help="skip rendering rollout.mp4")
    retarget.add_argument("--fail-on-miss", action="store_true", help="exit 1 when --track does not lift")
    retarget.add_argument("--out", required=True, help="output folder")
    retarget.set_defaults(handler=_retarget)
    demo = sub.add_parser("demo", help="offline demonstrator video: video.mp4 + ground_truth.json + first_frame.png")
    _add_object_arguments(demo, None)
    demo.add_argument("--mass", type=_positive_float, default=2.0, help="mass of a --object-mesh object (kg)")
    demo.add_argument("--azimuth", type=_finite_float, default=30.0, help="camera azimuth (deg; 0 = facing the robot)")
    demo.add_argument("--elevation", type=_finite_float, default=20.0, help="camera elevation (deg)")
    demo.add_argument("--duration", type=_positive_float, default=5.0, help="video length (s)")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument(
        "--task",
        choices=TASKS,
        default="lift",
        help="lift (the paper's: object on its support) or floor-pickup (object on the ground: squat)",
    )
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
    extract.add_argument(
        "--refinement",
        choices=("surface_search", "paper"),
        default="surface_search",
        help="contact refinement: the surface search (default) or the paper's rules",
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
