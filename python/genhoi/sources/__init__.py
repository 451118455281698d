"""Pipeline sources: video sources (``VideoSource``: ``seedance``, ``sim``) and motion sources
(``MotionSource``: ``gmr``, ``sim``).

Backends are chosen by name with :func:`get_video_source` and :func:`get_motion_source`.
"""

from __future__ import annotations

from .motion_source import MOTION_SOURCES, MotionSource, get_motion_source
from .prompts import task_prompt
from .video_source import VideoSource, get_video_source, register_video_source, video_source_names

__all__ = ["VideoSource", "get_video_source", "register_video_source", "video_source_names"]
__all__ += ["MotionSource", "MOTION_SOURCES", "get_motion_source", "task_prompt"]
