"""The records of the motion-file readers: which format a file is in, how a whole-body-tracking file
lays out its root, the object's recorded trajectory and a file's full content.

Conventions: positions in metres in the file's world frame, quaternions **wxyz** (converted at the
file boundary for formats that store xyzw), frame rates in frames per second.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from ...errors import InvalidInputError, NonFiniteError, ShapeError
from ...trajectory import QUATERNION_TOLERANCE, Trajectory


class MotionFormat(str, enum.Enum):
    """The motion file formats genhoi reads and writes (detected by content, see :func:`detect_format`)."""

    GENHOI_NPZ = "genhoi_npz"  #: ``qpos (T, 7 + n)``, ``fps``, ``joint_names`` (genhoi's own)
    WHOLE_BODY_NPZ = "whole_body_npz"  #: the BeyondMimic-style whole-body-tracking ``.npz``
    GMR_PICKLE = "gmr_pickle"  #: GMR's motion pickle (root quaternion xyzw), read with a restricted unpickler
    GMR_CSV = "gmr_csv"  #: the headerless LAFAN1/GMR CSV (root quaternion xyzw), no frame rate in the file

    @property
    def suffix(self) -> str:
        """The file suffix this format is written with."""
        return {MotionFormat.GMR_PICKLE: ".pkl", MotionFormat.GMR_CSV: ".csv"}.get(self, ".npz")


class WholeBodyLayout(str, enum.Enum):
    """Where a whole-body-tracking ``.npz`` keeps the root pose."""

    #: ``joint_pos (T, n)``, ``joint_vel (T, n)``; the root is body 0 (or the body named like the robot's root
    #: link) of ``body_pos_w`` / ``body_quat_w`` — BeyondMimic's ``csv_to_npz`` layout
    JOINTS = "joints"
    #: ``joint_pos (T, 7 + n)`` = root position, root quaternion wxyz, joints (MuJoCo's ``qpos``) and
    #: ``joint_vel (T, 6 + n)`` = root linear velocity (world), root angular velocity (root frame), joint
    #: velocities (MuJoCo's ``qvel``)
    ROOT_AND_JOINTS = "root_and_joints"


@dataclass(frozen=True)
class ObjectTrajectory:
    """The recorded pose of the manipulated object over time.

    Attributes:
        positions: ``(T, 3)`` object origin in the world (m).
        quaternions_wxyz: ``(T, 4)`` object orientation, unit quaternions **wxyz** (world from object).
        fps: frames per second.
    """

    positions: np.ndarray
    quaternions_wxyz: np.ndarray
    fps: float

    def __post_init__(self) -> None:
        from ...trajectory import _fps_value

        positions = _finite(self.positions, "object_pos_w", 3)
        quaternions = _finite(self.quaternions_wxyz, "object_quat_w", 4)
        if len(positions) != len(quaternions):
            raise ShapeError(f"object_pos_w/object_quat_w: frame counts differ ({len(positions)}, {len(quaternions)})")
        norms = np.linalg.norm(quaternions, axis=1)
        off = np.flatnonzero(np.abs(norms - 1.0) > QUATERNION_TOLERANCE)
        if len(off):
            raise InvalidInputError(
                f"object_quat_w: quaternion (wxyz) of frame {off[0]} has norm {norms[off[0]]:.6f}, expected 1"
            )
        positions.setflags(write=False)
        quaternions = quaternions / norms[:, None]
        quaternions.setflags(write=False)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "quaternions_wxyz", quaternions)
        object.__setattr__(self, "fps", _fps_value(self.fps, "fps"))

    def __len__(self) -> int:
        return len(self.positions)

    def poses(self) -> np.ndarray:
        """``(T, 4, 4)`` world-from-object homogeneous transforms."""
        from scipy.spatial.transform import Rotation

        poses = np.tile(np.eye(4), (len(self), 1, 1))
        poses[:, :3, :3] = Rotation.from_quat(self.quaternions_wxyz, scalar_first=True).as_matrix()
        poses[:, :3, 3] = self.positions
        return poses

    def pose(self, frame: int) -> np.ndarray:
        """``(4, 4)`` world-from-object transform at ``frame``."""
        return self.poses()[int(frame)]

    def first_motion_frame(self, position_tolerance_m: float = 0.01, angle_tolerance_rad: float = 0.05) -> int | None:
        """The last frame at which the object is still where it started: the frame before the first one whose
        position differs from frame 0 by more than ``position_tolerance_m`` (m) or whose orientation differs by
        more than ``angle_tolerance_rad`` (rad). ``None`` if the object never moves."""
        moved = np.linalg.norm(self.positions - self.positions[0], axis=1) > position_tolerance_m
        dots = np.abs(self.quaternions_wxyz @ self.quaternions_wxyz[0]).clip(0.0, 1.0)
        moved |= 2.0 * np.arccos(dots) > angle_tolerance_rad
        frames = np.flatnonzero(moved)
        return None if len(frames) == 0 else max(int(frames[0]) - 1, 0)

    def resample(self, fps: float) -> ObjectTrajectory:
        """The same object motion at another frame rate (linear positions, slerp orientations), duration kept
        like :meth:`genhoi.Trajectory.resample`."""
        qpos = np.zeros((len(self), 36))
        qpos[:, :3], qpos[:, 3:7] = self.positions, self.quaternions_wxyz
        moved = Trajectory(qpos, self.fps).resample(fps)
        return ObjectTrajectory(moved.qpos[:, :3], moved.qpos[:, 3:7], fps)


@dataclass(frozen=True)
class MotionRecord:
    """Everything a motion file holds that genhoi uses.

    Attributes:
        trajectory: the robot motion, joints in the robot's order, at the file's frame rate.
        format: the file's :class:`MotionFormat`.
        object_trajectory: the object's recorded poses (same frames), when the file has them, else ``None``.
        layout: the :class:`WholeBodyLayout` of a whole-body-tracking file, else ``None``.
    """

    trajectory: Trajectory
    format: MotionFormat
    object_trajectory: ObjectTrajectory | None = None
    layout: WholeBodyLayout | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "format", MotionFormat(self.format))
        if self.layout is not None:
            object.__setattr__(self, "layout", WholeBodyLayout(self.layout))
        if self.object_trajectory is not None and len(self.object_trajectory) != len(self.trajectory):
            raise ShapeError(f"object_trajectory: {len(self.object_trajectory)} frames, the motion has "
                             f"{len(self.trajectory)}")  # fmt: skip


def _finite(value, name: str, width: int) -> np.ndarray:
    try:
        array = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name}: expected a numeric (T, {width}) array") from None
    if array.ndim != 2 or array.shape[1] != width or len(array) == 0:
        raise ShapeError(f"{name}: expected (T, {width}) with T >= 1, got {array.shape}")
    bad = np.argwhere(~np.isfinite(array))
    if len(bad):
        raise NonFiniteError(f"{name}: non-finite value at frame {bad[0][0]}")
    return array


__all__ = ["MotionFormat", "WholeBodyLayout", "ObjectTrajectory", "MotionRecord"]
