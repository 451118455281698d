"""Option groups shared by the ``genhoi`` subcommands (:mod:`genhoi.cli` builds the parser from them): each
``add_*`` adds one group of flags to an :class:`argparse.ArgumentParser`, with the value types of
:mod:`genhoi.cli_types`."""

from __future__ import annotations

import argparse

from .cli_types import finite_float as _finite_float, image_size as _image_size, positive_float as _positive_float
from .objects import OBJECT_NAMES

#: the tasks of ``genhoi run`` / ``genhoi demo`` (:class:`genhoi.config.TaskName`)
TASKS = ("lift", "floor-pickup", "carry")


def add_object_arguments(parser: argparse.ArgumentParser, default_object: str | None) -> None:
    """``--object`` | ``--object-mesh`` (one required when ``default_object`` is None), ``--object-position``,
    ``--distance``, ``--object-yaw``."""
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


def add_perception_arguments(parser: argparse.ArgumentParser) -> None:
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


def perception_config(args: argparse.Namespace, **fields):
    """The :class:`~genhoi.config.PerceptionConfig` of the options of :func:`add_perception_arguments`, with
    ``fields`` (the command's other perception settings)."""
    from .config import PerceptionConfig

    return PerceptionConfig(
        keyframe=args.keyframe,
        depth=args.depth,
        hands=args.hands,
        depth_model=args.depth_model,
        hands_model=args.hands_model,
        **fields,
    )


def add_image_size_arguments(parser: argparse.ArgumentParser) -> None:
    """``--width`` / ``--height`` of the rendered images (px)."""
    parser.add_argument("--width", type=_image_size, default=640, help="image width (px)")
    parser.add_argument("--height", type=_image_size, default=480, help="image height (px)")


def add_scene_arguments(parser: argparse.ArgumentParser) -> None:
    add_object_arguments(parser, "box")
    parser.add_argument("--azimuth", type=_finite_float, default=30.0, help="camera azimuth (deg)")


def add_camera_arguments(parser: argparse.ArgumentParser, azimuth_help: str) -> None:
    """``--azimuth`` (deg, described by ``azimuth_help``) and ``--elevation`` (deg) of the camera."""
    parser.add_argument("--azimuth", type=_finite_float, default=30.0, help=azimuth_help)
    parser.add_argument("--elevation", type=_finite_float, default=20.0, help="camera elevation (deg)")


def add_task_argument(parser: argparse.ArgumentParser) -> None:
    """``--task`` (:data:`TASKS`) of ``genhoi run`` and ``genhoi demo``, and ``--carry-to`` (only these commands
    carry: ``genhoi scene`` builds the start scene, which has no carry target)."""
    parser.add_argument(
        "--task",
        choices=TASKS,
        default="lift",
        help="lift (the paper's: object on its support), floor-pickup (object on the ground: squat) or carry "
        "(floor-pickup, walk with it to --carry-to, put it down, step back)",
    )
    parser.add_argument(
        "--carry-to",
        type=_finite_float,
        nargs="+",
        metavar="X Y [YAW]",
        default=None,
        help="--task carry: where the object is put down (m, world; YAW deg, its heading; default 1.5 m to the "
        "left of its start, turned 90°)",
    )


def add_controller_arguments(parser: argparse.ArgumentParser, controller_help: str, resolve_help: str) -> None:
    """``--controller`` (:class:`~genhoi.config.ControllerName`, default ``whole_body``) and ``--no-resolve``."""
    from .config import ControllerName

    parser.add_argument(
        "--controller", choices=[c.value for c in ControllerName], default="whole_body", help=controller_help
    )
    parser.add_argument("--no-resolve", action="store_true", help=resolve_help)


def add_root_path_argument(parser: argparse.ArgumentParser, help_text: str) -> None:
    """``--root-path`` (:class:`~genhoi.optimize.RootPath`, default ``similarity``) of the tail smoothing."""
    parser.add_argument("--root-path", choices=("similarity", "offset"), default="similarity", help=help_text)


def add_refinement_argument(parser: argparse.ArgumentParser, default: str | None, help_text: str) -> None:
    """``--refinement`` (:class:`~genhoi.extraction.config.RefinementMode`) of the contact refinement."""
    parser.add_argument("--refinement", choices=("surface_search", "paper"), default=default, help=help_text)


def add_rollout_arguments(parser: argparse.ArgumentParser, miss_help: str) -> None:
    """``--no-rollout-video`` and ``--fail-on-miss`` (exit 1 when the lift fails, ``miss_help``)."""
    parser.add_argument("--no-rollout-video", action="store_true", help="skip rendering rollout.mp4")
    parser.add_argument("--fail-on-miss", action="store_true", help=miss_help)


__all__ = [
    "TASKS",
    "add_object_arguments",
    "add_perception_arguments",
    "perception_config",
    "add_image_size_arguments",
    "add_scene_arguments",
    "add_camera_arguments",
    "add_task_argument",
    "add_controller_arguments",
    "add_root_path_argument",
    "add_refinement_argument",
    "add_rollout_arguments",
]
