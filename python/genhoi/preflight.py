"""Checks run before the first expensive stage: output folders that can be written, input files
that exist and parse. Each raises :class:`~genhoi.errors.InvalidInputError` (or a subclass)
naming the argument, so a bad flag fails in milliseconds instead of after rendering."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import InvalidInputError

if TYPE_CHECKING:  # pragma: no cover
    from .config import RunConfig


def writable_folder(path: str | os.PathLike[str], name: str = "out") -> Path:
    """Creates ``path`` if needed and proves it writable (a probe file is created and removed).

    Raises:
        InvalidInputError: ``path`` is an existing file, or cannot be created or written.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise InvalidInputError(f"{name}: {folder} exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".genhoi-write-probe-"):
            pass
    except OSError as error:
        raise InvalidInputError(f"{name}: cannot write to {folder} ({error.strerror or error})") from None
    return folder


def existing_file(path: str | os.PathLike[str] | None, name: str) -> Path:
    """``path`` as a :class:`Path`, or :class:`InvalidInputError` naming ``name`` when it is not a file."""
    if not path:
        raise InvalidInputError(f"{name}: a file is required")
    file = Path(path)
    if not file.is_file():
        raise InvalidInputError(f"{name}: {file} not found (or not a file)")
    return file


#: Shortest video the extraction accepts (s): the key-frame search samples frames across the
#: approach, and a lift is judged over one second.
MIN_VIDEO_DURATION_S = 1.0


def check_video_and_motion(frame_count: int, video_fps: float, motion) -> None:
    """Refuses a video shorter than :data:`MIN_VIDEO_DURATION_S` and a motion (a
    :class:`~genhoi.trajectory.Trajectory`) that does not cover the video: its last frame must
    come no earlier than one frame period before the video's last frame (frame rates may differ).

    Raises:
        InvalidInputError: naming ``video`` or ``trajectory`` with both durations.
    """
    video_fps = float(video_fps)
    if not (video_fps > 0 and video_fps < float("inf")):
        raise InvalidInputError(f"video: frame rate must be positive and finite, got {video_fps}")
    video_duration = (frame_count - 1) / video_fps if frame_count > 0 else 0.0
    if frame_count < 2 or video_duration < MIN_VIDEO_DURATION_S - 1e-9:
        raise InvalidInputError(
            f"video: too short ({frame_count} frames at {video_fps:g} fps = {max(video_duration, 0.0):.2f} s; "
            f"need at least {MIN_VIDEO_DURATION_S:g} s)"
        )
    tolerance = 1.0 / min(video_fps, motion.fps)
    if motion.duration < video_duration - tolerance:
        raise InvalidInputError(
            f"trajectory: the motion does not cover the video ({len(motion)} frames at {motion.fps:g} fps = "
            f"{motion.duration:.2f} s, the video {frame_count} frames at {video_fps:g} fps = {video_duration:.2f} s); "
            "was it recovered from another video?"
        )


#: Largest mean absolute difference (grey levels of 255, on 32×24 block means) between a video
#: frame and the emulators' re-rendered truth of it; compression and render quality stay far below.
MAX_TRUTH_DIFFERENCE = 30.0


def check_video_matches_truth(frames, truth) -> None:
    """The ``sim`` emulators read the rendered truth, not the pixels: refuse a video that is not the
    one the truth describes. Checks the frame count and size, and the coarse image difference of the
    first, middle and last frames (``truth``: ``len`` and ``rgb(index)``, a
    :class:`~genhoi.sim.truth.RenderedTruth`).

    Raises:
        InvalidInputError: naming ``video`` and what differs.
    """
    import cv2
    import numpy as np

    count = len(frames)
    if count != len(truth):
        raise InvalidInputError(f"video: {count} frames, but the demonstrator's ground truth has {len(truth)}: "
                                "the sim emulators need the video they describe")  # fmt: skip
    for index in sorted({0, count // 2, count - 1}):
        frame, rendered = np.asarray(frames[index]), np.asarray(truth.rgb(index))
        if frame.shape != rendered.shape:
            raise InvalidInputError(f"video: frame size {frame.shape} differs from the scene camera's {rendered.shape}")
        small = [cv2.resize(image, (32, 24), interpolation=cv2.INTER_AREA).astype(float) for image in (frame, rendered)]
        difference = float(np.mean(np.abs(small[0] - small[1])))
        if difference > MAX_TRUTH_DIFFERENCE:
            raise InvalidInputError(
                f"video: frame {index} differs from the demonstrator's rendered truth by {difference:.0f} grey levels "
                f"(> {MAX_TRUTH_DIFFERENCE:g}): the sim emulators would report the truth of another video"
            )


def check_run(config: RunConfig, out: str | os.PathLike[str] | None) -> None:
    """What :func:`genhoi.pipeline.run` checks before its scene stage: the run folder is
    writable, the object mesh and ONNX model files exist, and a ``gmr`` motion file exists and
    parses (read with the restricted unpickler: a hostile pickle is refused here, before any work)."""
    if out is not None:
        writable_folder(out, "out")
    if config.scene.object_mesh:
        existing_file(config.scene.object_mesh, "object_mesh")
    perception = config.perception
    for stage in ("depth", "hands"):
        if getattr(getattr(perception, stage), "value", getattr(perception, stage)) == "onnx":
            existing_file(getattr(perception, f"{stage}_model"), f"{stage}_model")
    motion = config.motion
    if getattr(motion.backend, "value", motion.backend) == "gmr":
        from .sources.motion_gmr import GmrMotionSource

        GmrMotionSource(existing_file(motion.motion_file, "motion_file")).load()


__all__ = [
    "MIN_VIDEO_DURATION_S",
    "check_run",
    "check_video_and_motion",
    "check_video_matches_truth",
    "existing_file",
    "writable_folder",
]
