"""The reference times of a carry (:class:`CarrySchedule`) and the carry walk read off a carry motion
(:func:`carry_walk_frames`), moved here from :mod:`.carry`, whose :class:`~.carry.CarryingWholeBodyController` runs
its carry phase on them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InvalidInputError
from ...validation import require_at_most, require_band


#: :meth:`CarrySchedule.from_reference`: the root's horizontal speed (m/s) above which the reference walks, how
#: long before the walking run the carry phase starts (s), how long before the end of the put-down the object is
#: taken to touch down (s)
WALKING_SPEED = 0.08
STEP_TRAVEL_M = 0.2
WALK_LEAD_S = 0.2
RELEASE_BEFORE_S = 1.4


@dataclass(frozen=True)
class CarrySchedule:
    """Reference times (s) of the carry: the walk with the object starts at ``carry_start_s``, the object touches
    down at ``put_down_s``, the palms have let go at ``release_s``."""

    carry_start_s: float
    put_down_s: float
    release_s: float

    def __post_init__(self) -> None:
        require_band("carry_start_s", self.carry_start_s, "put_down_s", self.put_down_s)
        require_at_most("put_down_s", self.put_down_s, "release_s", self.release_s)

    @staticmethod
    def from_reference(qpos: np.ndarray, fps: float, key_frame: int) -> CarrySchedule:
        """The schedule read off a carry motion ``qpos (T, 36)`` at ``fps`` (Hz) with its first contact at
        ``key_frame``: the carry walk is the longest run after the key frame with the root's horizontal speed above
        ``WALKING_SPEED`` (m/s, 0.15 s smoothing); it starts ``WALK_LEAD_S`` before that run; the put-down ends at
        the next such run travelling more than ``STEP_TRAVEL_M`` (the step back) or at the end; the touch-down is
        ``RELEASE_BEFORE_S`` before that."""
        walk, end = carry_walk_frames(qpos, fps, key_frame)
        carry_start = max(walk[0] / fps - WALK_LEAD_S, (int(key_frame) + 1) / fps)
        release = end / fps
        put_down = max(release - RELEASE_BEFORE_S, walk[1] / fps)
        return CarrySchedule(carry_start, put_down, release)


def carry_walk_frames(qpos: np.ndarray, fps: float, key_frame: int) -> tuple[tuple[int, int], int]:
    """The carry walk of a carry motion ``qpos (T, 36)`` at ``fps`` (Hz) with its first contact at ``key_frame``
    (:meth:`CarrySchedule.from_reference`): ``((first, last) frame of the walk, the put-down's end frame)`` — the
    walk the longest run after the key frame with the root's horizontal speed above ``WALKING_SPEED`` (m/s, 0.15 s
    smoothing), the put-down ending at the next such run travelling more than ``STEP_TRAVEL_M`` (the step back) or
    at the last frame."""
    qpos = np.asarray(qpos, dtype=float)
    if qpos.ndim != 2 or len(qpos) < 3 or not fps > 0:
        raise InvalidInputError("qpos, fps: need a (T, 36) motion with T >= 3 and fps > 0")
    from .walk import _smooth

    path = _smooth(qpos[:, :2], 0.15 * fps)
    speed = np.linalg.norm(np.gradient(path, axis=0), axis=1) * fps
    moving = speed > WALKING_SPEED
    moving[: int(key_frame) + 1] = False
    runs, start = [], None
    for frame, flag in enumerate(np.append(moving, False)):
        if flag and start is None:
            start = frame
        elif not flag and start is not None:
            runs.append((start, frame - 1))
            start = None
    if not runs:
        raise InvalidInputError("qpos: no walk after the key frame (not a carry motion)")
    walk = max(runs, key=lambda run: run[1] - run[0])
    # the step back: the next run that travels STEP_TRAVEL_M (the bend down to the put-down moves the pelvis a
    # little too)
    after = [run for run in runs if run[0] > walk[1] and np.linalg.norm(path[run[1]] - path[run[0]]) > STEP_TRAVEL_M]
    end = after[0][0] if after else len(qpos) - 1
    return (int(walk[0]), int(walk[1])), int(end)


__all__ = ["RELEASE_BEFORE_S", "STEP_TRAVEL_M", "WALKING_SPEED", "WALK_LEAD_S", "CarrySchedule", "carry_walk_frames"]
