"""The video-source stage: first frame + prompt → :class:`~genhoi.video.Video`.

Backends are chosen by name from :data:`VIDEO_SOURCES` (a :class:`~genhoi.registry.Registry`); the built-in
ones are imported on demand (so an optional dependency such as the Seedance SDK is only needed when that
backend is used) and :func:`register_video_source` adds others.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..errors import InvalidInputError, ShapeError
from ..registry import Registry
from ..video import Video
from ..validation import require_positive

#: built-in backend name → ``"module:class"`` (imported on first use)
BUILTIN_VIDEO_SOURCES: dict[str, str] = {
    "seedance": "genhoi.sources.seedance:SeedanceVideoSource",
    "sim": "genhoi.sim.demonstrator:SimDemonstratorSource",
}


class VideoSource(ABC):
    """Generates the demonstration video of the task from the rendered first frame."""

    #: registry name of the backend
    name: str = ""

    @abstractmethod
    def generate(self, first_frame: np.ndarray, prompt: str, duration_s: float = 5.0) -> Video:
        """A video starting at ``first_frame`` (``(H, W, 3) uint8`` RGB) showing ``prompt``,
        about ``duration_s`` seconds long."""

    @staticmethod
    def check_inputs(first_frame: np.ndarray, prompt: str, duration_s: float) -> np.ndarray:
        """Validates the common arguments; returns the frame as a uint8 array."""
        frame = np.asarray(first_frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ShapeError(f"first_frame: expected (H, W, 3) uint8, got {frame.shape} {frame.dtype}")
        if not isinstance(prompt, str) or not prompt.strip():
            raise InvalidInputError("prompt: must be a non-empty string")
        require_positive("duration_s", duration_s)
        return frame


#: the video sources by name
VIDEO_SOURCES: Registry[VideoSource] = Registry("video source", BUILTIN_VIDEO_SOURCES)


#: ``register_video_source(name, factory)``: makes ``factory(**config)`` the video source ``name``
register_video_source = VIDEO_SOURCES.register
#: ``video_source_names()``: the registered and built-in backend names
video_source_names = VIDEO_SOURCES.names
#: ``get_video_source(name, **config)``: the video source called ``name`` built with ``config``
get_video_source = VIDEO_SOURCES.create


__all__ = [
    "VideoSource",
    "register_video_source",
    "get_video_source",
    "video_source_names",
    "BUILTIN_VIDEO_SOURCES",
    "VIDEO_SOURCES",
]
