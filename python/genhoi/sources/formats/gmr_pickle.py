"""GMR's motion pickle: a dict with ``fps``, ``root_pos (T, 3)``, ``root_rot (T, 4)`` **xyzw**, ``dof_pos (T, n)``
(joints in the robot's order; GMR writes no joint names), plus ``local_body_pos`` / ``link_body_list`` (unused).

Read with the restricted unpickler of :mod:`genhoi.safe_pickle`: only numpy arrays, dtypes and plain Python
values are admitted, so a hostile file cannot run code."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from ...errors import FileFormatError, ShapeError, UnsafePickleError
from ...robot import G1_JOINT_NAMES
from ...safe_pickle import load_restricted
from ...io import atomic_write
from ...trajectory import Trajectory, wxyz_to_xyzw, xyzw_to_wxyz
from .arrays import frame_rate, table
from .records import MotionFormat, MotionRecord

#: the keys every GMR motion pickle has
GMR_KEYS = ("fps", "root_pos", "root_rot", "dof_pos")


def read_gmr_pickle(path: str | Path, joint_names: tuple[str, ...] = G1_JOINT_NAMES) -> MotionRecord:
    """Reads a GMR motion pickle (``dof_pos`` columns are ``joint_names``).

    Raises:
        UnsafePickleError: the pickle names anything but numpy arrays and plain values (refused unread).
        FileFormatError: not a readable GMR motion pickle (the message names the field).
    """
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            data = load_restricted(handle)
    except UnsafePickleError as error:
        raise UnsafePickleError(f"path: {path}: {error}") from None
    except OSError as error:
        raise FileFormatError(f"path: cannot read {path}: {error}") from error
    except Exception as error:  # a malformed stream raises many types (struct, Unicode, Type, Index, ...)
        raise FileFormatError(f"path: cannot read {path} as a pickle: {type(error).__name__}: {error}") from None
    missing = [key for key in GMR_KEYS if not isinstance(data, dict) or key not in data]
    if missing:
        raise FileFormatError(f"path: {path} is not a GMR motion pickle (missing {missing})")
    root_pos = table(data["root_pos"], "root_pos", 3)
    root_rot = table(data["root_rot"], "root_rot", 4)
    dof_pos = table(data["dof_pos"], "dof_pos", len(joint_names))
    if not (len(root_pos) == len(root_rot) == len(dof_pos)):
        raise ShapeError(
            f"root_pos/root_rot/dof_pos: frame counts differ ({len(root_pos)}, {len(root_rot)}, {len(dof_pos)})"
        )
    qpos = np.concatenate([root_pos, xyzw_to_wxyz(root_rot), dof_pos], axis=1)
    fps = frame_rate(data["fps"], f"fps (in {path})", one_element_array=False)  # GMR writes a number
    return MotionRecord(Trajectory(qpos, fps, joint_names), MotionFormat.GMR_PICKLE)


def write_gmr_pickle(trajectory: Trajectory, path: str | Path) -> Path:
    """Writes GMR's pickle layout (``root_rot`` **xyzw**, float64), atomically."""
    data = {
        "fps": trajectory.fps,
        "root_pos": trajectory.root_pos.copy(),
        "root_rot": wxyz_to_xyzw(trajectory.root_quat_wxyz),
        "dof_pos": trajectory.joints.copy(),
        "local_body_pos": None,
        "link_body_list": None,
    }

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            pickle.dump(data, handle)

    return atomic_write(path, write)


__all__ = ["read_gmr_pickle", "write_gmr_pickle", "GMR_KEYS"]
