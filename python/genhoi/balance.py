"""Static balance of the robot on the Rust core (issue 11 item 6): the centre of mass of robot +
held object, its Jacobian, and the feet's support polygon.

- CoM: link masses and inertial origins from the URDF (the same file as the kinematics), plus an
  optional point mass ``object_mass`` (kg) at the midpoint of the two palm-contact frames.
- Support polygon: the counter-clockwise ground-plane (x, y) convex hull of
  :attr:`~genhoi.robot.RobotSpec.sole_points` (both feet down).

The terminal problem uses both through :class:`~genhoi.optimize.TerminalParams` (``balance``,
``balance_weight``, ``balance_margin``, ``object_mass``). Units SI; ``qpos`` is ``(36,)``, MuJoCo
layout with a **wxyz** root quaternion; Jacobian columns follow the DoF names of
:func:`genhoi.ik.solve_ik` (root rotations ZYX Euler).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import _core
from .ik import resolve_dofs
from .robot import Robot


def _qpos(robot: Robot, qpos) -> np.ndarray:
    from .ik import _vector

    return _vector(qpos, "qpos", (robot.qpos_len,))


def center_of_mass(
    robot: Robot, qpos: np.ndarray, object_mass: float = 0.0, dofs: Sequence[str | int] | str | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """World CoM ``(3,)`` (m) of robot + ``object_mass`` at the hands' midpoint, and its Jacobian
    ``(3, n)`` with respect to ``dofs`` (``None`` = the reduced state
    ``[x, y, z, yaw, waist_pitch, q_L, q_R]``; else as :func:`genhoi.ik.solve_ik` takes them)."""
    names = None if dofs is None else list(resolve_dofs(robot, dofs))
    return _core.center_of_mass(robot._core, _qpos(robot, qpos), float(object_mass), names)


def support_polygon(robot: Robot, qpos: np.ndarray) -> np.ndarray:
    """``(k, 2)`` counter-clockwise world (x, y) vertices of the support polygon at ``qpos``."""
    return _core.support_polygon(robot._core, _qpos(robot, qpos))


def support_distance(robot: Robot, qpos: np.ndarray, object_mass: float = 0.0) -> float:
    """Signed distance (m, negative inside) of the CoM's ground projection (robot +
    ``object_mass`` at the hands' midpoint) to the support polygon."""
    return _core.support_distance(robot._core, _qpos(robot, qpos), float(object_mass))


__all__ = ["center_of_mass", "support_distance", "support_polygon"]
