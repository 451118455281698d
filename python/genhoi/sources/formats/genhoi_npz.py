"""genhoi's own motion ``.npz``: ``qpos (T, 7 + n)`` (root position m, root quaternion **wxyz**, joints rad),
``fps`` (scalar) and ``joint_names (n,)`` (the column order; default the G1's 29 when absent, 30 fps when
``fps`` is absent), and, when present, the object's ``object_poses (T, 4, 4)`` (world-from-object transforms,
m — the layout of the sim demonstrator's ``ground_truth_motion.npz``, so a ``genhoi demo`` run's truth is a
motion file with its object)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import FileFormatError, ShapeError
from ...robot import G1_JOINT_NAMES
from ...io import atomic_write
from ...trajectory import MOTION_FPS, Trajectory
from .arrays import frame_rate, names, read_npz
from .records import MotionFormat, MotionRecord, ObjectTrajectory

#: the key that marks a genhoi motion archive
GENHOI_KEY = "qpos"
#: the optional key of the object's poses
OBJECT_KEY = "object_poses"
#: how far (max |RᵀR − I| entry) an object pose's rotation may be from orthonormal
ROTATION_TOLERANCE = 1e-6


def is_genhoi_npz(arrays: dict[str, np.ndarray]) -> bool:
    """True if an archive's arrays are a genhoi motion (it has ``qpos``)."""
    return GENHOI_KEY in arrays


def read_genhoi_npz(path: str | Path, arrays: dict[str, np.ndarray] | None = None) -> MotionRecord:
    """Reads a genhoi motion ``.npz`` (``arrays``: its content, if already read)."""
    path = Path(path)
    arrays = read_npz(path) if arrays is None else arrays
    if not is_genhoi_npz(arrays):
        raise FileFormatError(f"path: {path} is not a genhoi motion (no 'qpos')")
    joint_names = G1_JOINT_NAMES
    if "joint_names" in arrays:
        joint_names = names(arrays["joint_names"], f"joint_names (in {path})")
    fps = frame_rate(arrays["fps"], f"fps (in {path})") if "fps" in arrays else MOTION_FPS
    trajectory = Trajectory(arrays["qpos"], fps, joint_names)
    objects = None
    if OBJECT_KEY in arrays:
        objects = _object_trajectory(arrays[OBJECT_KEY], len(trajectory), fps, f"{OBJECT_KEY} (in {path})")
    return MotionRecord(trajectory, MotionFormat.GENHOI_NPZ, object_trajectory=objects)


def _object_trajectory(value, frames: int, fps: float, name: str) -> ObjectTrajectory:
    from scipy.spatial.transform import Rotation

    try:
        poses = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise FileFormatError(f"{name}: expected a numeric (T, 4, 4) array") from None
    if poses.shape != (frames, 4, 4):
        raise ShapeError(f"{name}: expected ({frames}, 4, 4) (one pose per qpos frame), got {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise FileFormatError(f"{name}: non-finite value at frame {int(np.argwhere(~np.isfinite(poses))[0][0])}")
    rotations = poses[:, :3, :3]
    error = np.abs(np.swapaxes(rotations, 1, 2) @ rotations - np.eye(3)).max(axis=(1, 2))
    bad = np.flatnonzero((error > ROTATION_TOLERANCE) | (np.linalg.det(rotations) < 0)
                         | (np.abs(poses[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1) > 0))  # fmt: skip
    if len(bad):
        raise FileFormatError(f"{name}: frame {int(bad[0])} is not a rigid transform (rotation + translation)")
    return ObjectTrajectory(poses[:, :3, 3], Rotation.from_matrix(rotations).as_quat(scalar_first=True), fps)


def write_genhoi_npz(
    trajectory: Trajectory, path: str | Path, object_trajectory: ObjectTrajectory | None = None
) -> Path:
    """Writes ``qpos``, ``fps`` and ``joint_names`` (float64, atomically), and ``object_poses (T, 4, 4)`` when
    ``object_trajectory`` is given (same frames as ``trajectory``)."""
    arrays = {
        "qpos": trajectory.qpos,
        "fps": np.float64(trajectory.fps),
        "joint_names": np.array(trajectory.joint_names),
    }
    if object_trajectory is not None:
        if len(object_trajectory) != len(trajectory):
            raise ShapeError(f"object_trajectory: {len(object_trajectory)} frames, the motion has {len(trajectory)}")
        arrays[OBJECT_KEY] = object_trajectory.poses()

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            np.savez(handle, **arrays)

    return atomic_write(path, write)


__all__ = ["read_genhoi_npz", "write_genhoi_npz", "is_genhoi_npz"]
