"""What the offline perception emulators may look at: the simulation's truth for one video frame.

The ``sim`` depth and hand-detector backends emulate Depth Anything and ViTPose on a simulated
demonstrator video. They cannot infer anything from pixels; instead they read the true state of the
frame (metric depth, segmentation, palm positions) from a :class:`FrameTruthSource` and corrupt it with a
documented error model. The pipeline's real stages never read this.

:class:`RenderedTruth` re-renders the demonstrator's true state (``ground_truth.json``) through the scene
camera on demand and caches the frames; :class:`StaticTruth` serves precomputed frames (tests).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError, ShapeError


@dataclass
class FrameTruth:
    """The simulation's truth for one video frame.

    Attributes:
        depth: ``(H, W)`` float32 metric depth along the optical axis (m); ``inf`` where nothing is hit.
        segmentation: ``(H, W)`` uint8 labels (:class:`genhoi.scene.SegmentLabel`: 0 background, 1 robot,
            2 left hand, 3 right hand, 4 object, 5 support).
        palm_points_world: ``(2, 3)`` [left, right] hand contact-frame (palm site) positions (m, world).
    """

    depth: np.ndarray
    segmentation: np.ndarray
    palm_points_world: np.ndarray

    def __post_init__(self) -> None:
        self.depth = np.asarray(self.depth, dtype=np.float32)
        self.segmentation = np.asarray(self.segmentation, dtype=np.uint8)
        self.palm_points_world = np.asarray(self.palm_points_world, dtype=float)
        if self.depth.ndim != 2 or self.segmentation.shape != self.depth.shape:
            raise ShapeError(f"depth/segmentation: expected two (H, W) arrays of one shape, got {self.depth.shape} "
                             f"and {self.segmentation.shape}")
        if self.palm_points_world.shape != (2, 3):
            raise ShapeError(f"palm_points_world: expected (2, 3), got {self.palm_points_world.shape}")


class FrameTruthSource(ABC):
    """Gives the simulation truth of a video frame by index."""

    @abstractmethod
    def frame(self, frame_index: int) -> FrameTruth:
        """The truth of video frame ``frame_index`` (0-based)."""


class StaticTruth(FrameTruthSource):
    """Precomputed truths, ``{frame_index: FrameTruth}``."""

    def __init__(self, frames: dict[int, FrameTruth]) -> None:
        self.frames = dict(frames)

    def frame(self, frame_index: int) -> FrameTruth:
        try:
            return self.frames[int(frame_index)]
        except KeyError:
            raise InvalidInputError(f"frame_index: no truth for frame {frame_index} "
                                    f"(have {sorted(self.frames)})") from None


def require_frame_index(frame_index: int | None, backend: str) -> int:
    """Emulators need to know which frame an image is; real backends ignore the index."""
    if frame_index is None:
        raise InvalidInputError(f"frame_index: the {backend} emulator reads the simulation truth of the frame "
                                "and needs its video frame index (pass frame_index=...)")
    return int(frame_index)


__all__ = ["FrameTruth", "FrameTruthSource", "StaticTruth", "require_frame_index"]
