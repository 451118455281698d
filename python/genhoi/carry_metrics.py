"""The ``carry`` task's metrics (issue 14): where the object ends against its target pose, whether it ends upright on
the ground, and how often it fell out of the hands during the carry.

All from the rollout's recorded MuJoCo object poses (``Rollout.object_pose``: position m + quaternion wxyz) and the
object's mesh (its vertices in the object frame, m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError, ShapeError
from .validation import require_shape
from .metrics import LIFT_THRESHOLD_M, MIN_LIFT_DURATION_S, lift_duration, lifted_intervals
from .tracking.rollout import Rollout

#: the acceptance: the object's centroid within this horizontal distance (m) of the target's
CARRY_POSITION_TOLERANCE_M = 0.25
#: upright: the object's up axis within this angle (deg) of the world's
UPRIGHT_TOLERANCE_DEG = 15.0
#: on the ground: its lowest point within this height (m) of the floor
ON_GROUND_TOLERANCE_M = 0.02
#: a lifted span that ends more than this (s) before the planned touch-down is a drop (the executed put-down may
#: come a little earlier than the reference's)
DROP_GRACE_S = 0.5


@dataclass(frozen=True)
class CarryEvaluation:
    """What the carry achieved.

    Attributes:
        position_error_m: horizontal distance of the final object centroid from the target's (m).
        yaw_error_deg: final heading error about z (deg, in [0, 180]).
        tilt_deg: final angle between the object's up axis and the world's (deg).
        lowest_height_m: final height of the object's lowest point (m).
        upright_on_ground: ``tilt_deg ≤ UPRIGHT_TOLERANCE_DEG`` and ``|lowest_height_m| ≤ ON_GROUND_TOLERANCE_M``.
        lift_duration_s: longest lift (s; :func:`genhoi.metrics.lift_duration`).
        drops_during_carry: lifted spans that end more than ``DROP_GRACE_S`` before ``put_down_time_s`` (the object
            fell out of the hands during the carry).
        fell: whether the robot fell.
        success: lifted ≥ 1 s, no drop during the carry, within ``CARRY_POSITION_TOLERANCE_M`` of the target,
            upright on the ground, no fall.
    """

    position_error_m: float
    yaw_error_deg: float
    tilt_deg: float
    lowest_height_m: float
    upright_on_ground: bool
    lift_duration_s: float
    drops_during_carry: int
    fell: bool
    success: bool


def carry_summary_line(carry: dict, target: str) -> str:
    """The carry line of a run's text summary, from a report's ``carry`` entry (:class:`CarryEvaluation` as plain
    values): the object's distance to ``target`` (e.g. ``"the target"``; m) against
    :data:`CARRY_POSITION_TOLERANCE_M`, its yaw error (°), whether it stands upright on the ground, the drops."""
    return (
        f"  carry              object {carry['position_error_m']:.2f} m from {target} (needs ≤ "
        f"{CARRY_POSITION_TOLERANCE_M:.2f} m), yaw error {carry['yaw_error_deg']:.0f}°, upright on the ground "
        f"{'yes' if carry['upright_on_ground'] else 'no'}, drops during the carry {carry['drops_during_carry']}"
    )


def evaluate_carry(
    rollout: Rollout, vertices: np.ndarray, target_pose: np.ndarray, put_down_time_s: float
) -> CarryEvaluation:
    """The :class:`CarryEvaluation` of ``rollout`` for an object with mesh ``vertices (V, 3)`` (object frame, m)
    carried to the world ``target_pose (4, 4)``; ``put_down_time_s`` is the rollout time (s) the object is meant to
    touch down at the target (a lifted span ending more than ``DROP_GRACE_S`` before it is a drop)."""
    vertices = np.asarray(vertices, dtype=float)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise ShapeError(f"vertices: expected (V, 3), got {vertices.shape}")
    target = require_shape("target_pose", target_pose, (4, 4))
    if not np.isfinite(put_down_time_s):
        raise InvalidInputError(f"put_down_time_s: must be finite, got {put_down_time_s}")
    final = rollout.object_pose[-1]
    rotation = _rotation_of_wxyz(final[3:7])
    position_error = float(np.linalg.norm(final[:2] - target[:2, 3]))
    heading = rotation @ np.array([1.0, 0.0, 0.0])
    target_heading = target[:3, 0]
    yaw = np.arctan2(heading[1], heading[0]) - np.arctan2(target_heading[1], target_heading[0])
    yaw_error = float(abs(np.degrees(np.arctan2(np.sin(yaw), np.cos(yaw)))))
    tilt = float(np.degrees(np.arccos(np.clip(rotation[2, 2], -1.0, 1.0))))
    lowest = float((vertices @ rotation.T + final[:3])[:, 2].min())
    upright = tilt <= UPRIGHT_TOLERANCE_DEG and abs(lowest) <= ON_GROUND_TOLERANCE_M
    spans = lifted_intervals(rollout, LIFT_THRESHOLD_M)
    drops = sum(
        1 for span in spans if span.end_s < put_down_time_s - DROP_GRACE_S and span.end_index < len(rollout.times) - 1
    )
    lifted = lift_duration(rollout, LIFT_THRESHOLD_M)
    success = (lifted >= MIN_LIFT_DURATION_S - 1e-9 and drops == 0 and position_error <= CARRY_POSITION_TOLERANCE_M
               and upright and not rollout.fell)  # fmt: skip
    return CarryEvaluation(position_error, yaw_error, tilt, lowest, bool(upright), float(lifted), int(drops),
                           bool(rollout.fell), bool(success))  # fmt: skip


def _rotation_of_wxyz(quaternion: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(quaternion, dtype=float) / np.linalg.norm(quaternion)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


__all__ = ["CARRY_POSITION_TOLERANCE_M", "CarryEvaluation", "evaluate_carry"]
