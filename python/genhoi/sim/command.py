"""``genhoi demo``: the offline demonstrator's video of a scene (the command's work; :mod:`genhoi.cli` parses its
arguments and builds the object)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..camera import CameraSpec
from ..config import RunConfig, SceneConfig, TaskName
from ..io import write_png
from ..objects import ObjectModel
from ..scene import Scene, render_scene
from ..sources.prompts import task_prompt
from .demonstrator import SimDemonstratorSource


def demo_command(args: argparse.Namespace, model: ObjectModel, pose: np.ndarray) -> int:
    """Renders the first frame of ``model`` at ``pose`` (4×4, world) and the demonstrator's video of
    ``args.task`` into ``args.out`` (first_frame.png, video.mp4, ground_truth.json); prints the paths and the
    contact frame."""
    from ..pipeline import carry_target, pickup_for

    scene = Scene(model, pose, CameraSpec(azimuth_deg=args.azimuth, elevation_deg=args.elevation))
    first, _ = render_scene(scene)
    out = Path(args.out)
    print(write_png(out / "first_frame.png", first.rgb))
    carry_to = None
    if args.task == TaskName.CARRY.value:
        carry_to = carry_target(scene, RunConfig(scene=SceneConfig(task=args.task, carry_to=args.carry_to)))
    source = SimDemonstratorSource(
        scene, seed=args.seed, out_dir=out, carry_to=carry_to, pickup=pickup_for(TaskName(args.task))
    )
    source.generate(first.rgb, task_prompt(model, args.prompt), args.duration)
    truth = source.last_ground_truth
    assert truth is not None  # generate() sets it
    print(out / "video.mp4")
    print(out / "ground_truth.json")
    print(f"contact at frame {truth.contact_frame} ({truth.contact_time:.2f} s); hands visible {truth.hand_visible}")
    return 0


__all__ = ["demo_command"]
