"""``gmr`` motion source: imports the output of GVHMR + GMR.

The real pipeline runs GVHMR (world-grounded human motion from monocular video) on the
generated video and retargets the human to the G1 with GMR (General Motion Retargeting). Both
are external tools: this backend reads the file GMR wrote for the video — GMR's motion pickle
(``.pkl``/``.pickle``, root quaternion xyzw) or the headerless LAFAN1/GMR CSV — through the
:class:`~genhoi.trajectory.Trajectory` importers, and then

1. **resamples** it to 30 fps (:data:`~genhoi.sources.motion_source.MOTION_FPS`). GVHMR assumes a
   30 fps input video: a video at another rate (Seedance renders 24 fps) must be resampled to
   30 fps *before* GVHMR, otherwise every recovered motion is time-warped by ``30 / fps``. The
   source warns (:class:`GvhmrFrameRateWarning`) when the video it is given is not 30 fps, and
   when the motion's duration does not match the video's.
2. **aligns** the first frame to the robot's known start pose in the digital twin: a rigid
   planar transform (translation in x, y and a rotation about z) maps the first recovered root
   pose onto ``start_xy``/``start_yaw``; the height is kept (GMR already stands the robot on its
   ground plane) or, with :attr:`HeightAlignment.FEET_ON_FLOOR`, shifted so that the lower sole
   of the first frame touches the floor (z = 0).
"""

from __future__ import annotations

import warnings
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import FileFormatError, InvalidInputError
from ..robot import G1_JOINT_NAMES, Robot
from ..trajectory import Trajectory
from ..rotations import quat_from_yaw, quat_multiply, rotate_xy, yaw_of_quat
from .motion_source import MOTION_FPS, MotionSource

if TYPE_CHECKING:  # pragma: no cover
    from ..video import Video

#: Sole frames of the G1 (fixed links at the bottom of the feet).
G1_SOLE_LINKS = ("left_foot_contact_point", "right_foot_contact_point")
FPS_TOLERANCE = 1e-3


class GvhmrFrameRateWarning(UserWarning):
    """The video's frame rate or duration does not match what GVHMR assumed: the recovered
    motion is probably time-warped."""


class HeightAlignment(Enum):
    """How :class:`GmrMotionSource` sets the root height."""

    KEEP = "keep"
    FEET_ON_FLOOR = "feet_on_floor"


class GmrMotionSource(MotionSource):
    """Imports a GVHMR + GMR result file and aligns it to the digital twin.

    Args:
        path: GMR motion pickle (``.pkl``/``.pickle``) or LAFAN1/GMR CSV (``.csv``).
        csv_fps: frame rate of a CSV file (CSVs carry none), frames per second.
        start_xy: robot start position in the world (m), ``(2,)``.
        start_yaw: robot start heading (rad about +z; 0 = facing +x).
        height: :class:`HeightAlignment` (``KEEP`` by default).
        robot: kinematics used for ``FEET_ON_FLOOR`` (default: the G1).
        joint_names: joint columns of the file (default: the G1's 29).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        csv_fps: float = MOTION_FPS,
        start_xy: tuple[float, float] = (0.0, 0.0),
        start_yaw: float = 0.0,
        height: HeightAlignment | str = HeightAlignment.KEEP,
        robot: Robot | None = None,
        joint_names: tuple[str, ...] = G1_JOINT_NAMES,
    ):
        self.path = Path(path)
        self.csv_fps = float(csv_fps)
        self.start_xy = np.asarray(start_xy, dtype=float).reshape(2)
        self.start_yaw = float(start_yaw)
        self.height = HeightAlignment(height)
        self.robot = robot
        self.joint_names = tuple(joint_names)

    @classmethod
    def for_scene(cls, path: str | Path, scene, **config) -> GmrMotionSource:
        """A source aligned to the start pose of ``scene`` (a :class:`genhoi.scene.Scene`:
        ``robot_qpos`` gives the start position and yaw)."""
        start = np.asarray(scene.robot_qpos, dtype=float)
        return cls(path, start_xy=(start[0], start[1]), start_yaw=float(yaw_of_quat(start[3:7])), **config)

    def load(self) -> Trajectory:
        """The file's motion as written (no resampling or alignment)."""
        suffix = self.path.suffix.lower()
        if suffix in (".pkl", ".pickle"):
            return Trajectory.from_gmr_pickle(self.path, self.joint_names)
        if suffix == ".csv":
            return Trajectory.from_csv(self.path, self.csv_fps, self.joint_names)
        raise FileFormatError(f"path: {self.path} is neither a GMR pickle (.pkl/.pickle) nor a GMR CSV (.csv)")

    def recover(self, video: Video | None = None) -> Trajectory:
        """The imported motion at 30 fps, aligned to the start pose. ``video`` (optional) is
        only checked for its frame rate and duration (see :class:`GvhmrFrameRateWarning`)."""
        trajectory = self.load()
        if abs(trajectory.fps - MOTION_FPS) > FPS_TOLERANCE:
            trajectory = trajectory.resample(MOTION_FPS)
        if video is not None:
            check_video_timing(video, trajectory)
        return align_to_start(trajectory, self.start_xy, self.start_yaw, self.height, self.robot)


def check_video_timing(video: Video, trajectory: Trajectory) -> None:
    """Warns (:class:`GvhmrFrameRateWarning`) when ``video`` is not at 30 fps or lasts
    noticeably longer or shorter than ``trajectory``."""
    fps = float(video.fps)
    if abs(fps - MOTION_FPS) > FPS_TOLERANCE:
        warnings.warn(
            f"the video is {fps:g} fps but GVHMR assumes 30 fps input: resample the video to 30 fps before "
            f"running GVHMR, otherwise the recovered motion is time-warped by a factor {MOTION_FPS / fps:.3f}",
            GvhmrFrameRateWarning,
            stacklevel=3,
        )
    frames = len(video.frames)
    video_duration = frames / fps
    motion_duration = len(trajectory) / trajectory.fps
    if frames and abs(motion_duration - video_duration) > 0.1 * video_duration + 1.0 / fps:
        warnings.warn(
            f"the motion lasts {motion_duration:.2f} s but the video {video_duration:.2f} s: GVHMR was probably run "
            "on a video at another frame rate (time warp)",
            GvhmrFrameRateWarning,
            stacklevel=3,
        )


def align_to_start(
    trajectory: Trajectory,
    start_xy: np.ndarray = np.zeros(2),
    start_yaw: float = 0.0,
    height: HeightAlignment = HeightAlignment.KEEP,
    robot: Robot | None = None,
) -> Trajectory:
    """Applies the planar rigid transform (x, y translation + rotation about z) that moves the
    first root pose of ``trajectory`` onto ``start_xy``/``start_yaw``; the root's roll and pitch
    and all joints are unchanged. ``height`` as in :class:`HeightAlignment`."""
    qpos = trajectory.qpos.copy()
    first_xy = qpos[0, :2].copy()
    turn = float(start_yaw) - float(yaw_of_quat(qpos[0, 3:7]))
    qpos[:, :2] = np.asarray(start_xy, dtype=float) + rotate_xy(qpos[:, :2] - first_xy, turn)
    qpos[:, 3:7] = quat_multiply(quat_from_yaw(np.full(len(qpos), turn)), qpos[:, 3:7])
    if HeightAlignment(height) is HeightAlignment.FEET_ON_FLOOR:
        robot = robot or Robot.g1()
        missing = [name for name in G1_SOLE_LINKS if name not in robot.link_names]
        if missing:
            raise InvalidInputError(f"height: FEET_ON_FLOOR needs the sole links {missing} in the robot")
        soles = robot.forward_kinematics(qpos[0], list(G1_SOLE_LINKS))
        qpos[:, 2] -= float(np.min(soles[:, 2, 3]))
    return Trajectory(qpos, trajectory.fps, trajectory.joint_names)


__all__ = ["GmrMotionSource", "GvhmrFrameRateWarning", "HeightAlignment", "align_to_start", "check_video_timing"]
