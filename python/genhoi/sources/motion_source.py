"""Motion recovery stage: a video in, a raw robot :class:`~genhoi.trajectory.Trajectory` out.

Backends share the one-method ABC :class:`MotionSource` and are chosen by name with
:func:`get_motion_source`:

- ``gmr`` (:mod:`genhoi.sources.motion_gmr`): imports the output of GVHMR + GMR (a pickle or
  CSV written by those tools) for the video, resamples it to 30 fps and aligns it to the robot's
  start pose in the digital twin.
- ``sim`` (:mod:`genhoi.sim.motion`): the offline emulator. It reads the simulated
  demonstrator's true trajectory and corrupts it with a seeded monocular recovery error model.

Every backend returns the motion at :data:`MOTION_FPS` frames per second in the digital twin's
world frame (robot starting at the origin facing +x unless told otherwise).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

from ..registry import Registry
from ..trajectory import MOTION_FPS

if TYPE_CHECKING:  # pragma: no cover
    from ..trajectory import Trajectory
    from ..video import Video


class MotionSource(ABC):
    """Recovers the demonstrated robot motion from a video."""

    @abstractmethod
    def recover(self, video: Video) -> Trajectory:
        """The robot motion shown in ``video``: a :class:`Trajectory` at 30 fps, ``qpos (T, 36)``
        (root position m, root quaternion wxyz, joints rad) in the digital twin's world frame."""


#: the motion sources by name; ``get_motion_source(name, **config)`` builds one
MOTION_SOURCES: Registry[MotionSource] = Registry(
    "motion source",
    {
        "gmr": "genhoi.sources.motion_gmr:GmrMotionSource",
        "sim": "genhoi.sim.motion:SimMotionSource",
    },
)
get_motion_source = MOTION_SOURCES.create


__all__ = ["MotionSource", "MOTION_SOURCES", "MOTION_FPS", "get_motion_source"]
