"""Evaluation of a :class:`~genhoi.tracking.rollout.Rollout` (paper Sec. IV-A).

- **success**: the object's lowest point stays at least ``lift_threshold_m`` (3 cm) above its
  support for at least ``min_lift_duration_s`` (1 s) *continuously*, as in the paper ("lifted
  above the supporting surface for at least 1 s"). :class:`LiftMeasure` ``CENTROID`` measures
  instead how far the object's centroid rose above its start (for objects lifted by one side
  that keep touching the ground, e.g. a table tipped up by its near edge).
- **lift duration**: the longest such continuous interval (s).
- **hand–contact point error**: the sum over both hands of the distance from the hand contact
  frame to its true contact point at the contact time (m).
- **root tracking error**: distance between the simulated and the reference root position,
  horizontal (x, y) and 3D, mean and maximum over the rollout (m).
- **falls**: the controller's fall rule fired; a rollout that falls is not a success (issue 11:
  "counted as a failure"), even if the object was lifted for 1 s before the fall.
- **object drops**: lifted intervals that end with neither hand touching the object (an object
  set down while still held is not a drop).
"""

from __future__ import annotations

import enum
from dataclasses import asdict, dataclass

import numpy as np

from .errors import InvalidInputError, ShapeError
from .rotations import quat_to_matrix
from .tracking.rollout import Rollout

LIFT_THRESHOLD_M = 0.03
MIN_LIFT_DURATION_S = 1.0


class LiftMeasure(enum.Enum):
    """What "lifted" measures."""

    #: the object's lowest point above its support surface (default; the paper's criterion)
    LOWEST_POINT = "lowest_point"
    #: the object's centroid above its starting height
    CENTROID = "centroid"


def lift_heights(rollout: Rollout, measure: LiftMeasure = LiftMeasure.LOWEST_POINT) -> np.ndarray:
    """``(T,)`` lift of the object (m) by ``measure``."""
    if measure is LiftMeasure.CENTROID:
        return rollout.object_centroid_rise
    return rollout.object_lift_height


class PointFrame(enum.Enum):
    """Frame in which contact points are given."""

    WORLD = "world"
    #: the object body frame (points move with the object)
    OBJECT = "object"


@dataclass(frozen=True)
class Interval:
    """A time interval ``[start_s, end_s]`` (s); ``end_index`` is the last record inside it."""

    start_s: float
    end_s: float
    start_index: int
    end_index: int

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


def lifted_intervals(
    rollout: Rollout,
    lift_threshold_m: float = LIFT_THRESHOLD_M,
    measure: LiftMeasure = LiftMeasure.LOWEST_POINT,
) -> list[Interval]:
    """Maximal runs of records with the object lifted ≥ ``lift_threshold_m`` (by ``measure``).
    A run of records ``i..j`` lasts ``times[j] − times[i]`` (a single record lasts 0 s)."""
    lifted = lift_heights(rollout, measure) >= lift_threshold_m
    intervals = []
    index = 0
    count = len(lifted)
    while index < count:
        if not lifted[index]:
            index += 1
            continue
        start = index
        while index + 1 < count and lifted[index + 1]:
            index += 1
        intervals.append(Interval(float(rollout.times[start]), float(rollout.times[index]), start, index))
        index += 1
    return intervals


def lift_duration(
    rollout: Rollout,
    lift_threshold_m: float = LIFT_THRESHOLD_M,
    measure: LiftMeasure = LiftMeasure.LOWEST_POINT,
) -> float:
    """Longest continuous time the object stays lifted ≥ ``lift_threshold_m`` (s)."""
    intervals = lifted_intervals(rollout, lift_threshold_m, measure)
    return max((interval.duration_s for interval in intervals), default=0.0)


def is_success(
    rollout: Rollout,
    lift_threshold_m: float = LIFT_THRESHOLD_M,
    min_lift_duration_s: float = MIN_LIFT_DURATION_S,
    measure: LiftMeasure = LiftMeasure.LOWEST_POINT,
) -> bool:
    """The paper's success: lifted ≥ 3 cm above the support for ≥ 1 s continuously."""
    return lift_duration(rollout, lift_threshold_m, measure) >= min_lift_duration_s - 1e-9


def object_drops(
    rollout: Rollout,
    lift_threshold_m: float = LIFT_THRESHOLD_M,
    measure: LiftMeasure = LiftMeasure.LOWEST_POINT,
) -> int:
    """Lifted intervals ending before the rollout ends with neither hand on the object."""
    drops = 0
    for interval in lifted_intervals(rollout, lift_threshold_m, measure):
        if interval.end_index == len(rollout.times) - 1:
            continue
        if not rollout.hand_object_contact[interval.end_index].any():
            drops += 1
    return drops


def first_contact_time(rollout: Rollout) -> float | None:
    """First time both hands touch the object (s), or ``None``."""
    both = np.flatnonzero(rollout.hand_object_contact.all(axis=1))
    return float(rollout.times[both[0]]) if len(both) else None


def key_frame_contact_time(rollout: Rollout, reference_contact_time_s: float | None = None) -> float | None:
    """The rollout time (s) at which to measure the hand–contact error: the time the controller's
    reference clock reached the key frame (:attr:`Rollout.key_frame_time`, recorded by
    ``whole_body``), else ``reference_contact_time_s`` (s of reference time, e.g. the
    demonstration's contact) mapped through the recorded reference clock
    (:meth:`Rollout.time_at_reference`), else ``None``.

    The key-frame time is the one at which the reference's palms sit on the contacts: a
    demonstration contact time read on the reference clock can fall before the walk has stopped
    (the clock of a time-scaled reference waits for the robot, and the extracted key frame
    differs from the true contact), where the palms are still at the walking pose."""
    if rollout.key_frame_time is not None:
        return float(rollout.key_frame_time)
    if reference_contact_time_s is None:
        return None
    return rollout.time_at_reference(reference_contact_time_s)


def hand_contact_error(
    rollout: Rollout,
    contact_points: np.ndarray,
    contact_time_s: float,
    frame: PointFrame = PointFrame.WORLD,
) -> float:
    """Sum over [left, right] of ‖hand contact frame − true contact point‖ at ``contact_time_s``.

    Args:
        rollout: the rollout; the record nearest to ``contact_time_s`` is used.
        contact_points: ``(2, 3)`` true contact points [left, right] (m), in ``frame``.
        contact_time_s: the contact time (s), e.g. the key-frame time of the trajectory.
        frame: ``WORLD`` or ``OBJECT`` (object body frame; transformed by the object pose at
            that record).

    Returns:
        the error (m).
    """
    points = np.asarray(contact_points, dtype=float)
    if points.shape != (2, 3):
        raise ShapeError(f"contact_points: expected (2, 3), got {points.shape}")
    if not np.all(np.isfinite(points)) or not np.isfinite(contact_time_s):
        raise InvalidInputError("contact_points, contact_time_s: must be finite")
    index = int(np.argmin(np.abs(rollout.times - contact_time_s)))
    if frame is PointFrame.OBJECT:
        pose = rollout.object_pose[index]
        points = points @ quat_to_matrix(pose[3:7]).T + pose[:3]
    return float(np.linalg.norm(rollout.hand_positions[index] - points, axis=1).sum())


@dataclass(frozen=True)
class RootTrackingError:
    """Root position error statistics over a rollout (m)."""

    horizontal_mean_m: float
    horizontal_max_m: float
    mean_m: float
    max_m: float
    final_horizontal_m: float


def root_tracking_error(rollout: Rollout) -> RootTrackingError:
    """Mean / max of the horizontal and 3D root position error, and the final horizontal one."""
    error = rollout.root_error
    horizontal = np.linalg.norm(error[:, :2], axis=1)
    full = np.linalg.norm(error, axis=1)
    return RootTrackingError(
        horizontal_mean_m=float(horizontal.mean()),
        horizontal_max_m=float(horizontal.max()),
        mean_m=float(full.mean()),
        max_m=float(full.max()),
        final_horizontal_m=float(horizontal[-1]),
    )


@dataclass(frozen=True)
class Evaluation:
    """Every metric of one rollout.

    Attributes:
        success: the paper's success criterion, and no fall.
        lift_duration_s: longest continuous lift (s).
        max_lift_height_m: highest lift of the object (by the measure used) (m).
        hand_contact_error_m: hand–contact point error (m), or ``None`` without true contacts.
        contact_time_s: the time at which it was measured (s), or ``None``.
        root: root tracking error statistics.
        fell: the robot fell.
        object_drops: number of drops.
    """

    success: bool
    lift_duration_s: float
    max_lift_height_m: float
    hand_contact_error_m: float | None
    contact_time_s: float | None
    root: RootTrackingError
    fell: bool
    object_drops: int

    def to_dict(self) -> dict:
        return asdict(self)


def evaluate(
    rollout: Rollout,
    contact_points: np.ndarray | None = None,
    contact_time_s: float | None = None,
    frame: PointFrame = PointFrame.WORLD,
    lift_threshold_m: float = LIFT_THRESHOLD_M,
    min_lift_duration_s: float = MIN_LIFT_DURATION_S,
    measure: LiftMeasure = LiftMeasure.LOWEST_POINT,
) -> Evaluation:
    """All metrics. Without ``contact_time_s`` the contact error is measured at the first time
    both hands touch the object (or at the end of the rollout if they never do)."""
    error = None
    if contact_points is not None:
        if contact_time_s is None:
            contact_time_s = first_contact_time(rollout)
            if contact_time_s is None:
                contact_time_s = rollout.duration
        error = hand_contact_error(rollout, contact_points, contact_time_s, frame)
    duration = lift_duration(rollout, lift_threshold_m, measure)
    return Evaluation(
        success=duration >= min_lift_duration_s - 1e-9 and not rollout.fell,
        lift_duration_s=duration,
        max_lift_height_m=float(lift_heights(rollout, measure).max()),
        hand_contact_error_m=error,
        contact_time_s=None if contact_time_s is None else float(contact_time_s),
        root=root_tracking_error(rollout),
        fell=rollout.fell,
        object_drops=object_drops(rollout, lift_threshold_m, measure),
    )


__all__ = [
    "LIFT_THRESHOLD_M",
    "MIN_LIFT_DURATION_S",
    "LiftMeasure",
    "lift_heights",
    "PointFrame",
    "Interval",
    "lifted_intervals",
    "lift_duration",
    "is_success",
    "object_drops",
    "first_contact_time",
    "key_frame_contact_time",
    "hand_contact_error",
    "RootTrackingError",
    "root_tracking_error",
    "Evaluation",
    "evaluate",
]
