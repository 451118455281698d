"""The headerless LAFAN1/GMR motion CSV: one row per frame, ``x, y, z, qx, qy, qz, qw`` (root position m,
root quaternion **xyzw**) then the ``n`` joints (rad) in the robot's order. The file holds no frame rate
(LAFAN1 and GMR write 30 fps)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ...errors import FileFormatError, ShapeError
from ...robot import G1_JOINT_NAMES
from ...io import atomic_write
from ...trajectory import MOTION_FPS, Trajectory, wxyz_to_xyzw, xyzw_to_wxyz
from .records import MotionFormat, MotionRecord

#: frame rate of a CSV motion unless told otherwise
CSV_FPS = MOTION_FPS


def read_gmr_csv(path: str | Path, fps: float = CSV_FPS, joint_names: tuple[str, ...] = G1_JOINT_NAMES) -> MotionRecord:
    """Reads the CSV at ``fps`` frames per second (``joint_names``: its joint columns)."""
    path = Path(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # an empty file: refused below, by its shape
            data = np.loadtxt(path, delimiter=",", ndmin=2, dtype=np.float64)
    except (OSError, ValueError, UnicodeDecodeError) as error:
        raise FileFormatError(f"path: cannot read {path} as a numeric CSV: {error}") from None
    width = 7 + len(joint_names)
    if data.shape[1] != width:
        raise ShapeError(f"path: {path} has {data.shape[1]} columns, expected {width} "
                         f"(7 root + {len(joint_names)} joints)")  # fmt: skip
    qpos = data.copy()
    qpos[:, 3:7] = xyzw_to_wxyz(data[:, 3:7])
    return MotionRecord(Trajectory(qpos, fps, joint_names), MotionFormat.GMR_CSV)


def write_gmr_csv(trajectory: Trajectory, path: str | Path) -> Path:
    """Writes the CSV (quaternion xyzw), full float precision, atomically."""
    data = trajectory.qpos.copy()
    data[:, 3:7] = wxyz_to_xyzw(trajectory.root_quat_wxyz)
    return atomic_write(path, lambda tmp: np.savetxt(tmp, data, delimiter=",", fmt="%.17g"))


__all__ = ["read_gmr_csv", "write_gmr_csv", "CSV_FPS"]
