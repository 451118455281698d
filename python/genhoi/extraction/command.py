"""``genhoi extract``: contact-aware constraints from a video and its recovered motion (the command's
work; :mod:`genhoi.cli` parses its arguments)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..config import PerceptionConfig
from ..errors import InvalidInputError
from ..factory import build_extractor
from ..preflight import check_video_matches_truth, existing_file, writable_folder
from ..robot import Robot
from ..trajectory import MOTION_FPS, Trajectory
from ..video import read_video
from . import DigitalTwin, ExtractionConfig, write_outputs


def extract_command(args: argparse.Namespace, perception: PerceptionConfig) -> int:
    """``genhoi extract``: the constraints of ``args.video`` + ``args.motion`` in the scene ``args.scene``,
    written to ``args.out`` (constraints.json and the diagnostics) with the ``perception`` backends; prints their
    paths and a summary."""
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
    truth = None
    if perception.emulated:
        from ..sim.truth import RenderedTruth
        from ..sim.ground_truth import GroundTruth

        truth_path = Path(args.ground_truth) if args.ground_truth else Path(args.video).parent / "ground_truth.json"
        if not truth_path.exists():
            raise InvalidInputError(
                f"--ground-truth: the sim emulators need the demonstrator's ground truth ({truth_path} not found)"
            )
        ground_truth = GroundTruth.load(truth_path)
        truth = RenderedTruth.from_scene_dir(args.scene, twin.camera, ground_truth, perception.truth_quality)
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


__all__ = ["extract_command"]
