"""genhoi's own motion ``.npz``: ``qpos (T, 7 + n)`` (root position m, root quaternion **wxyz**, joints rad),
``fps`` (scalar) and ``joint_names (n,)`` (the column order; default the G1's 29 when absent, 30 fps when
``fps`` is absent)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import FileFormatError
from ...robot import G1_JOINT_NAMES
from ...io import atomic_write
from ...trajectory import MOTION_FPS, Trajectory
from .arrays import frame_rate, names, read_npz
from .records import MotionFormat, MotionRecord

#: the key that marks a genhoi motion archive
GENHOI_KEY = "qpos"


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
    return MotionRecord(Trajectory(arrays["qpos"], fps, joint_names), MotionFormat.GENHOI_NPZ)


def write_genhoi_npz(trajectory: Trajectory, path: str | Path) -> Path:
    """Writes ``qpos``, ``fps`` and ``joint_names`` (float64, atomically)."""

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            np.savez(handle, qpos=trajectory.qpos, fps=np.float64(trajectory.fps),
                     joint_names=np.array(trajectory.joint_names))  # fmt: skip

    return atomic_write(path, write)


__all__ = ["read_genhoi_npz", "write_genhoi_npz", "is_genhoi_npz"]
