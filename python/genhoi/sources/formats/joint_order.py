"""Column order of the joints in a motion file: a file that names its joints is read into the robot's order."""

from __future__ import annotations

import numpy as np

from ...errors import FileFormatError, UnknownJointNameError


def joint_columns(file_names: tuple[str, ...], robot_names: tuple[str, ...], where: str) -> np.ndarray:
    """``(n,)`` column indices into the file's joint columns, one per robot joint in the robot's order:
    ``robot_joints = file_joints[:, joint_columns(...)]``.

    Raises:
        UnknownJointNameError: the file names a joint the robot does not have (the message lists them).
        FileFormatError: a name appears twice, or a robot joint is missing from the file.
    """
    unknown = [name for name in file_names if name not in robot_names]
    if unknown:
        raise UnknownJointNameError(f"joint_names (in {where}): {unknown} are not joints of the robot "
                                    f"(it has {len(robot_names)}: {', '.join(robot_names)})")  # fmt: skip
    repeated = sorted({name for name in file_names if file_names.count(name) > 1})
    if repeated:
        raise FileFormatError(f"joint_names (in {where}): {repeated} appear more than once")
    missing = [name for name in robot_names if name not in file_names]
    if missing:
        raise FileFormatError(f"joint_names (in {where}): the file lacks the robot joints {missing}")
    index = {name: column for column, name in enumerate(file_names)}
    return np.array([index[name] for name in robot_names], dtype=int)


__all__ = ["joint_columns"]
