"""Re-timing of a recorded walk for a re-targeted goal (issue 15 item 1: Table IV far from the video's distance).

When the object moves farther from (or nearer to) the robot than in the video, the terminal correction alone
(:func:`genhoi.optimize.smooth_tail`) stretches the recorded walk: with :attr:`~genhoi.optimize.RootPath.SIMILARITY`
every step is scaled by the path's ratio (the chair's 1.5 m video re-targeted to 3 m: steps ~3× as long at the
video's cadence, ~1 m/s instead of 0.35 m/s), with the paper's offset blend the extra distance is covered in the last
3 s. :func:`retime_walk` instead changes the **number of gait cycles**: it finds the walk's gait period (the lag of
the leg joints' strongest autocorrelation), and inserts (or removes) whole cycles in the middle of the walk, each
carrying the root on by the cycle's own horizontal displacement. The walk keeps the video's speed and cadence and
takes more (fewer) steps; everything after the insertion (the last steps, the stop, the squat, the reach, the key
frame and the lift) shifts by the inserted frames. The remainder (less than half a cycle's displacement) is left to
the terminal correction, now a small one.

Conventions: ``qpos`` rows in MuJoCo's layout ``(36,)`` (root position m, root quaternion **wxyz**, 29 joints; the
legs are joints 0–11, i.e. columns 7–18); frame indices 0-based at the trajectory's fps.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError, ShapeError

#: columns of the 12 leg joints (left leg 6, right leg 6) in a ``(36,)`` qpos row
LEG_COLUMNS = slice(7, 19)


class RetargetTiming(str, enum.Enum):
    """How a re-targeted trajectory (:func:`genhoi.optimize.retarget`) covers a changed walking distance.

    ``BLEND`` (the paper): the recorded timing; the terminal correction alone moves the root (its quintic blend
    over the tail window, or the whole path scaled with :attr:`~genhoi.optimize.RootPath.SIMILARITY`).
    ``RETIMED``: :func:`retime_walk` first adds or removes whole gait cycles so that the walk covers the new path
    length at the video's speed and cadence, then the terminal correction with the paper's blend over the tail.
    """

    BLEND = "blend"
    RETIMED = "retimed"


@dataclass(frozen=True)
class RetimeSettings:
    """Attributes:
    min_period_s, max_period_s: the gait period is searched between these (s).
    min_correlation: least normalized autocorrelation of the leg joints at the period for the walk to count as
        periodic (else nothing is re-timed).
    moving_radius_m: the walk starts when the root first leaves this radius (m) around its first position and has
        stopped when it stays within it of its position at the key frame.
    max_stretch: the most the terminal correction may lengthen the re-timed walk (ratio of path lengths): the
        fewest cycles are inserted (the most removed) that leave the walk at least ``1 / max_stretch`` of the
        wanted length, so the remainder rather shortens the steps than lengthens them (measured, Table IV's chair
        at 1 m: a cycle removed and the rest stretched 1.28× walked faster than the video and arrived 14 cm aside,
        6/10; kept and shrunk 0.63×, 9/10).
    """

    min_period_s: float = 0.5
    max_period_s: float = 1.6
    min_correlation: float = 0.5
    moving_radius_m: float = 0.05
    max_stretch: float = 1.1

    def __post_init__(self) -> None:
        if not (0 < self.min_period_s < self.max_period_s and np.isfinite(self.max_period_s)):
            raise InvalidInputError(
                f"min_period_s, max_period_s: need 0 < min < max, got {self.min_period_s}, {self.max_period_s}"
            )
        if not -1.0 <= self.min_correlation <= 1.0:
            raise InvalidInputError(f"min_correlation: must be in [-1, 1], got {self.min_correlation}")
        if not (np.isfinite(self.moving_radius_m) and self.moving_radius_m > 0):
            raise InvalidInputError(f"moving_radius_m: must be positive, got {self.moving_radius_m}")
        if not (np.isfinite(self.max_stretch) and self.max_stretch >= 1.0):
            raise InvalidInputError(f"max_stretch: must be ≥ 1, got {self.max_stretch}")


@dataclass(frozen=True)
class Retimed:
    """A re-timed trajectory.

    Attributes:
        qpos: ``(T + cycles·period, 36)`` re-timed frames (``cycles`` < 0 removes frames).
        key_frame: the key frame's index in ``qpos`` (shifted by ``cycles · period_frames``).
        cycles: gait cycles inserted (> 0) or removed (< 0); 0 = unchanged.
        period_frames: the gait period found (frames; 0 when the walk has none).
        cycle_displacement: ``(2,)`` the root's horizontal displacement over one cycle (m, world).
        walk_frames: ``(start, stop)`` frames of the recorded walk.
        source_frames: ``(T + cycles·period,)`` the recorded frame each re-timed frame repeats (its joints, moved
            on horizontally): the time map that carries anything recorded alongside (an object's trajectory) over.
    """

    qpos: np.ndarray
    key_frame: int
    cycles: int
    period_frames: int
    cycle_displacement: np.ndarray
    walk_frames: tuple[int, int]
    source_frames: np.ndarray


def walk_frames(qpos: np.ndarray, key_frame: int, radius_m: float) -> tuple[int, int]:
    """``(start, stop)``: the first frame whose root is more than ``radius_m`` (m, horizontal) from frame 0's, and
    the first frame after which the root stays within ``radius_m`` of its key-frame position up to ``key_frame``
    (``qpos (T, 36)``). ``start ≥ stop`` when the root does not walk."""
    points = np.asarray(qpos, dtype=float)[: key_frame + 1, :2]
    moved = np.nonzero(np.linalg.norm(points - points[0], axis=1) > radius_m)[0]
    start = int(moved[0]) if len(moved) else key_frame
    away = np.nonzero(np.linalg.norm(points - points[-1], axis=1) > radius_m)[0]
    stop = int(away[-1]) + 1 if len(away) else 0
    return start, stop


def gait_period(legs: np.ndarray, min_lag: int, max_lag: int) -> tuple[int, float]:
    """``(lag, correlation)``: the lag (frames) in ``[min_lag, max_lag]`` maximizing the normalized autocorrelation
    of the leg joints ``legs (N, J)`` (rad; each joint's mean removed), and that correlation (``(0, 0.0)`` when the
    segment is shorter than ``min_lag + 2`` frames)."""
    centred = np.asarray(legs, dtype=float) - np.mean(legs, axis=0)
    best = (0, 0.0)
    for lag in range(max(1, min_lag), min(max_lag, len(centred) - 2) + 1):
        head, tail = centred[:-lag], centred[lag:]
        norm = np.sqrt(np.sum(head * head) * np.sum(tail * tail))
        correlation = float(np.sum(head * tail) / norm) if norm > 0 else 0.0
        if correlation > best[1]:
            best = (lag, correlation)
    return best


def retime_walk(
    qpos: np.ndarray,
    fps: float,
    key_frame: int,
    goal_xy: np.ndarray,
    settings: RetimeSettings | None = None,
) -> Retimed:
    """Inserts or removes whole gait cycles in the walk of ``qpos (T, 36)`` (at ``fps`` Hz) so that the root's
    path from frame 0 to the key frame is as long as the distance from frame 0's root to ``goal_xy (2,)`` (m,
    world: where the re-targeted key frame puts the root), in whole cycles: the fewest inserted (the most removed)
    that leave the walk at least ``1 / settings.max_stretch`` of that length.

    The cycles are the ``period`` frames (:func:`gait_period` of the leg joints over the walk,
    :func:`walk_frames`) ending at the middle of the walk, repeated with the root moved on by that cycle's
    horizontal displacement ``d`` (height, orientation and joints as recorded); the frames after them are moved by
    ``n·d``. Removed cycles: the middle ``n·period`` frames of the walk are cut and the frames after them moved
    back by the cut's displacement (at most as many cycles as the walk holds). Frames before the insertion are
    unchanged; the root's speed and the legs' cadence stay the recorded ones.

    Returns the trajectory unchanged (``cycles = 0``) when the walk is shorter than a period, not periodic (no
    correlation ≥ ``settings.min_correlation``) or already long enough without being a cycle too long.

    Raises:
        ShapeError: ``qpos`` not ``(T, 36)`` or ``goal_xy`` not ``(2,)``.
        InvalidInputError: non-finite values, ``fps ≤ 0``, ``key_frame`` outside the trajectory.
    """
    settings = settings or RetimeSettings()
    frames = np.asarray(qpos, dtype=float)
    if frames.ndim != 2 or frames.shape[1] != 36:
        raise ShapeError(f"qpos: expected (T, 36), got {frames.shape}")
    goal = np.asarray(goal_xy, dtype=float)
    if goal.shape != (2,):
        raise ShapeError(f"goal_xy: expected (2,), got {goal.shape}")
    if not (np.all(np.isfinite(frames)) and np.all(np.isfinite(goal))):
        raise InvalidInputError("qpos, goal_xy: must be finite")
    if not (np.isfinite(fps) and fps > 0):
        raise InvalidInputError(f"fps: must be positive, got {fps}")
    if isinstance(key_frame, bool) or not 0 <= int(key_frame) < len(frames):
        raise InvalidInputError(f"key_frame: {key_frame} outside the trajectory's {len(frames)} frames")
    key_frame = int(key_frame)
    start, stop = walk_frames(frames, key_frame, settings.moving_radius_m)
    identity = np.arange(len(frames))
    unchanged = Retimed(frames.copy(), key_frame, 0, 0, np.zeros(2), (start, stop), identity)
    min_lag = int(np.ceil(settings.min_period_s * fps))
    max_lag = int(np.floor(settings.max_period_s * fps))
    if stop - start < min_lag + 2:
        return unchanged
    period, correlation = gait_period(frames[start:stop, LEG_COLUMNS], min_lag, max_lag)
    if period == 0 or correlation < settings.min_correlation or stop - start < period:
        return unchanged
    origin = frames[0, :2]
    recorded_length = float(np.linalg.norm(frames[key_frame, :2] - origin))
    wanted_length = float(np.linalg.norm(goal - origin))
    middle = (start + stop) // 2
    end = min(max(middle, start + period), stop)  # the inserted cycle is frames end−period+1 … end
    displacement = frames[end, :2] - frames[end - period, :2]
    step = float(np.linalg.norm(displacement))
    if step < 1e-6:
        return unchanged
    cycles = int(np.ceil((wanted_length / settings.max_stretch - recorded_length) / step - 1e-9))
    cycles = max(cycles, -((stop - start) // period))
    found = Retimed(frames.copy(), key_frame, 0, period, displacement, (start, stop), identity)
    if cycles == 0:
        return found
    if cycles > 0:
        block = frames[end - period + 1 : end + 1]
        parts = [frames[: end + 1]]
        for index in range(1, cycles + 1):
            moved = block.copy()
            moved[:, :2] += index * displacement
            parts.append(moved)
        after = frames[end + 1 :].copy()
        after[:, :2] += cycles * displacement
        retimed = np.concatenate([*parts, after])
        source = np.concatenate([identity[: end + 1], np.tile(identity[end - period + 1 : end + 1], cycles),
                                 identity[end + 1 :]])  # fmt: skip
    else:
        removed = -cycles * period
        first = max(start, (start + stop - removed) // 2)  # the cut is frames first+1 … first+removed
        last = first + removed
        after = frames[last + 1 :].copy()
        after[:, :2] -= frames[last, :2] - frames[first, :2]
        retimed = np.concatenate([frames[: first + 1], after])
        source = np.concatenate([identity[: first + 1], identity[last + 1 :]])
        displacement = (frames[last, :2] - frames[first, :2]) / -cycles
    return Retimed(retimed, key_frame + cycles * period, cycles, period, displacement, (start, stop), source)


__all__ = ["LEG_COLUMNS", "RetargetTiming", "RetimeSettings", "Retimed", "gait_period", "retime_walk", "walk_frames"]
