"""The video-source stage: first frame + prompt → :class:`~genhoi.video.Video`.

Backends register themselves by name with :func:`register_video_source` when their module is
imported; :func:`get_video_source` imports the built-in backends' modules on demand (so an
optional dependency such as the Seedance SDK is only needed when that backend is used).
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from typing import Callable

import numpy as np

from ..errors import InvalidInputError, ShapeError, UnknownNameError
from ..video import Video

#: built-in backend name → module that registers it on import
BUILTIN_VIDEO_SOURCES: dict[str, str] = {
    "seedance": "genhoi.sources.seedance",
    "sim": "genhoi.sim.demonstrator",
}

_REGISTRY: dict[str, Callable[..., VideoSource]] = {}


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
        if not (np.isfinite(duration_s) and duration_s > 0):
            raise InvalidInputError(f"duration_s: must be positive, got {duration_s}")
        return frame


def register_video_source(name: str, factory: Callable[..., VideoSource]) -> None:
    """Makes ``factory(**config)`` available as :func:`get_video_source(name, **config)`."""
    _REGISTRY[name] = factory


def video_source_names() -> tuple[str, ...]:
    """Registered and built-in backend names."""
    return tuple(sorted(set(_REGISTRY) | set(BUILTIN_VIDEO_SOURCES)))


def get_video_source(name: str, **config) -> VideoSource:
    """The video source backend ``name`` built with ``config``."""
    if name not in _REGISTRY and name in BUILTIN_VIDEO_SOURCES:
        importlib.import_module(BUILTIN_VIDEO_SOURCES[name])
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise UnknownNameError(f"video source '{name}': unknown (known: {', '.join(video_source_names())})") from None
    return factory(**config)


__all__ = [
    "VideoSource",
    "register_video_source",
    "get_video_source",
    "video_source_names",
    "BUILTIN_VIDEO_SOURCES",
]
