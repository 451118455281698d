"""Stage 5 for a carry: the **put-down correction** (issue 14) — the second key frame of a carry motion.

The terminal solve corrects the recovered motion at its key frame (first contact) and the tail smoothing carries
that correction through the rest of the motion; the walk with the object and the put-down still come from the
recovered motion, with its root-path error (monocular scale, yaw and lateral drift growing along the path), so the
place the motion puts the object down carries that error. The user knows where the object is to go
(``--carry-to X Y [YAW]``: :func:`genhoi.pipeline.carry_target`); this step moves the motion's carry walk so that
its put-down lands there:

1. **predict** where the motion puts the object down (:func:`predicted_put_down`): the palms' planar frame
   (:func:`genhoi.carried_object.hands_frames`: their midpoint, the heading of the right-to-left palm axis) at the
   touch-down frame, composed with the object in that frame at the key frame (the object's twin pose there, the
   palms on their contacts after the terminal solve): the object is carried rigidly by the palms;
2. **correct** the root's planar path (x, y, yaw) by the SE(2) map ``C`` that takes the predicted put-down onto the
   target (:func:`put_down_map`: a turn ``θ`` about the predicted centroid ``p``, then the shift ``t − p``; with
   :attr:`PutDownHeading.KEEP` no turn), blended in over the carry walk with the paper's quintic smoothstep
   ``α(u) = 10u³ − 15u⁴ + 6u⁵`` (``u`` from the walk's start to its end, frames) and held after it:
   ``x ↦ R(αθ)(x − p) + p + α(t − p)``, the root yaw ``+ αθ`` (:func:`blend_planar_map`). The frames up to the
   walk's start are unchanged (the pick-up keeps the terminal solve's correction); from the walk's end on the whole
   body moves rigidly with ``C`` (the put-down and the step back), so the predicted put-down of the corrected motion
   is the target (up to the touch-down frame's heading, which ``C`` turns too).

Only the twin (the object's pose at the key frame) and the user's target are used, never a demonstrator's ground
truth. Units: m, rad (``_deg``: degrees); quaternions wxyz; ``qpos`` ``(T, 36)`` in MuJoCo layout.

Used by ``genhoi run --task carry`` and ``genhoi bench --tasks carry`` (:func:`genhoi.pipeline.carry_put_down`, the
target :func:`genhoi.pipeline.carry_target`) and by ``genhoi retarget --put-down-to X Y YAW``; ``report.json``
(``put_down_correction``) and the bench's ``results.json`` record what it moved (:class:`PutDownCorrection`).

Measured (``genhoi bench --tasks carry --task-seeds 10 --workers 1``, default image size, the box at 1.8 m to the
default target): on the demonstrator's own motion the predicted put-down is its target to < 1 mm; on the pipeline's
optimized motion (before this step) it is 0.07–0.36 m and 0–14° off the target. Straight: 7/10 → 8/10 (the box put down
0.12–0.35 m → 0.02–0.20 m from the target; misses: one box carried tilted and put down on its side, one drop at the
pick-up), turned 30° (``--task-object-yaw 30``): 7/10 → 7/10 (0.00–0.31 m; misses a fall after the release, a box on
its side and one 0.31 m off: the walk stopped 13 cm short and the release dragged the box 13 cm). With the put-down's
palm reach toward the corrected place (``CarryingWholeBodyController.put_down_reach_limit_m`` 0.1 m): straight 9/10
(0.01–0.12 m), turned 8/10 (0.05–0.16 m); later code and 0.05 m: see that attribute.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from .blend import quintic_smoothstep
from .errors import InvalidInputError, ShapeError
from .robot import Robot
from .rotations import quat_from_yaw, quat_multiply, wrap_angle
from .trajectory import Trajectory


class PutDownHeading(str, enum.Enum):
    """Whether the put-down correction turns the walk's end to the target's heading too."""

    TARGET = "target"  #: turn and shift: the predicted object pose (x, y, yaw) onto the target's
    KEEP = "keep"  #: shift only: the predicted centroid onto the target's, the heading as the motion has it


@dataclass(frozen=True)
class PutDownConfig:
    """The put-down correction's settings.

    Attributes:
        heading: :class:`PutDownHeading`.
        max_shift_m: a predicted put-down farther than this (m, horizontal) from the target is refused
            (:class:`~genhoi.errors.InvalidInputError`): the motion does not carry to that target.
    """

    heading: PutDownHeading = PutDownHeading.TARGET
    max_shift_m: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "heading", PutDownHeading(self.heading))
        if not self.max_shift_m > 0:
            raise InvalidInputError(f"max_shift_m: must be > 0, got {self.max_shift_m}")


@dataclass(frozen=True)
class PutDownCorrection:
    """What the correction moved (``report.json``'s ``put_down_correction``).

    Attributes:
        predicted_xy_yaw: the uncorrected motion's predicted put-down: centroid x, y (m, world), heading (deg).
        target_xy_yaw: the target's (same units).
        shift_m: ``(2,)`` the centroid's shift (m, world).
        turn_deg: the turn about the predicted centroid (deg).
        walk_frames: the blend's first and last frame (the carry walk; held after the last).
        touch_down_frame: the frame the prediction is made at.
        heading: :class:`PutDownHeading` value.
    """

    predicted_xy_yaw: tuple[float, float, float]
    target_xy_yaw: tuple[float, float, float]
    shift_m: tuple[float, float]
    turn_deg: float
    walk_frames: tuple[int, int]
    touch_down_frame: int
    heading: str

    @property
    def distance_m(self) -> float:
        """How far (m) the predicted put-down was from the target."""
        return float(np.hypot(*self.shift_m))

    def to_dict(self) -> dict:
        return {
            "predicted_xy_yaw": list(self.predicted_xy_yaw),
            "target_xy_yaw": list(self.target_xy_yaw),
            "shift_m": list(self.shift_m),
            "distance_m": self.distance_m,
            "turn_deg": self.turn_deg,
            "walk_frames": list(self.walk_frames),
            "touch_down_frame": self.touch_down_frame,
            "heading": self.heading,
        }


def _pose(name: str, pose: np.ndarray) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ShapeError(f"{name}: expected a finite (4, 4) pose, got shape {pose.shape}")
    return pose


def _planar(pose: np.ndarray) -> tuple[float, float, float]:
    """x, y (m) and heading (rad) of a ``(4, 4)`` pose."""
    return float(pose[0, 3]), float(pose[1, 3]), float(np.arctan2(pose[1, 0], pose[0, 0]))


def predicted_put_down(
    robot: Robot, qpos: np.ndarray, key_frame: int, touch_down_frame: int, object_pose: np.ndarray
) -> np.ndarray:
    """``(4, 4)`` where ``qpos (T, 36)`` puts the object down: ``object_pose (4, 4)`` (world, at ``key_frame``)
    carried by the planar motion of the palms' :func:`~genhoi.carried_object.hands_frames` from ``key_frame`` to
    ``touch_down_frame`` (heading and horizontal translation; the height and tilt as at the key frame)."""
    from .carried_object import hands_frames

    qpos = np.asarray(qpos, dtype=float)
    for name, frame in (("key_frame", key_frame), ("touch_down_frame", touch_down_frame)):
        if not 0 <= int(frame) < len(qpos):
            raise InvalidInputError(f"{name}: {frame} outside the motion's {len(qpos)} frames")
    frames = hands_frames(robot, qpos[[int(key_frame), int(touch_down_frame)]])
    carry = frames[1] @ np.linalg.inv(frames[0])
    x, y, yaw = _planar(carry)
    planar = np.eye(4)
    planar[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    planar[:2, 3] = (x, y)
    return planar @ _pose("object_pose", object_pose)


def put_down_map(
    predicted: np.ndarray, target: np.ndarray, heading: PutDownHeading = PutDownHeading.TARGET
) -> tuple[np.ndarray, np.ndarray, float]:
    """The SE(2) map taking the ``predicted (4, 4)`` put-down onto ``target (4, 4)``: ``(pivot (2,), shift (2,),
    turn rad)`` — ``x ↦ R(turn)(x − pivot) + pivot + shift`` (the pivot the predicted centroid, the shift to the
    target's; ``turn`` the heading difference wrapped to [−π, π), 0 with :attr:`PutDownHeading.KEEP`)."""
    px, py, pyaw = _planar(_pose("predicted", predicted))
    tx, ty, tyaw = _planar(_pose("target", target))
    turn = float(wrap_angle(tyaw - pyaw)) if PutDownHeading(heading) is PutDownHeading.TARGET else 0.0
    return np.array([px, py]), np.array([tx - px, ty - py]), turn


def blend_planar_map(
    qpos: np.ndarray, pivot: np.ndarray, shift: np.ndarray, turn: float, weights: np.ndarray
) -> np.ndarray:
    """``qpos (T, 36)`` with each frame's root moved by the blended SE(2) map: ``α = weights[i]``, root xy
    ``↦ R(α·turn)(xy − pivot) + pivot + α·shift`` (m), root quaternion (wxyz) premultiplied by the yaw ``α·turn``
    (rad) — the whole body moves rigidly in the ground plane; the joints are unchanged."""
    qpos = np.array(qpos, dtype=float, copy=True)
    weights = np.asarray(weights, dtype=float)
    if qpos.ndim != 2 or qpos.shape[1] < 7 or weights.shape != (len(qpos),):
        raise ShapeError(f"qpos, weights: expected (T, 36) and (T,), got {qpos.shape} and {weights.shape}")
    angle = weights * float(turn)
    c, s = np.cos(angle), np.sin(angle)
    relative = qpos[:, :2] - np.asarray(pivot, dtype=float)
    qpos[:, 0] = c * relative[:, 0] - s * relative[:, 1] + pivot[0] + weights * shift[0]
    qpos[:, 1] = s * relative[:, 0] + c * relative[:, 1] + pivot[1] + weights * shift[1]
    qpos[:, 3:7] = quat_multiply(quat_from_yaw(angle), qpos[:, 3:7])
    return qpos


def walk_weights(frames: int, walk_start: int, walk_end: int) -> np.ndarray:
    """``(frames,)`` blend weights: 0 up to ``walk_start``, :func:`~genhoi.blend.quintic_smoothstep` over the
    walk, 1 from ``walk_end`` on."""
    if not 0 <= walk_start < walk_end:
        raise InvalidInputError(f"walk_start, walk_end: need 0 <= start < end, got {walk_start}, {walk_end}")
    return quintic_smoothstep((np.arange(frames) - walk_start) / float(walk_end - walk_start))


def correct_put_down(
    robot: Robot,
    trajectory: Trajectory,
    key_frame: int,
    object_pose: np.ndarray,
    target_pose: np.ndarray,
    config: PutDownConfig = PutDownConfig(),
) -> tuple[Trajectory, PutDownCorrection]:
    """The put-down correction of a carry ``trajectory`` (module docstring): the carry walk and the touch-down read
    off it (:func:`~genhoi.tracking.whole_body.carry_schedule.carry_walk_frames`, the touch-down
    :class:`~genhoi.tracking.whole_body.carry_schedule.CarrySchedule`'s), ``object_pose (4, 4)`` the object's world
    pose at ``key_frame`` (the twin's), ``target_pose (4, 4)`` where it is to be put down. Returns the corrected
    trajectory and what moved."""
    from .tracking.whole_body.carry_schedule import WALK_LEAD_S, CarrySchedule, carry_walk_frames

    qpos, fps = np.asarray(trajectory.qpos, dtype=float), float(trajectory.fps)
    target = _pose("target_pose", target_pose)
    schedule = CarrySchedule.from_reference(qpos, fps, key_frame)
    (first, last), _ = carry_walk_frames(qpos, fps, key_frame)
    start = max(int(key_frame) + 1, first - int(round(WALK_LEAD_S * fps)))
    touch = min(int(round(schedule.put_down_s * fps)), len(qpos) - 1)
    predicted = predicted_put_down(robot, qpos, key_frame, touch, object_pose)
    pivot, shift, turn = put_down_map(predicted, target, config.heading)
    if float(np.hypot(*shift)) > config.max_shift_m:
        raise InvalidInputError(f"carry_to: the motion puts the object down {np.hypot(*shift):.2f} m from the "
                                f"target (more than max_shift_m = {config.max_shift_m} m)")  # fmt: skip
    corrected = blend_planar_map(qpos, pivot, shift, turn, walk_weights(len(qpos), start, max(last, start + 1)))
    px, py, pyaw = _planar(predicted)
    tx, ty, tyaw = _planar(target)
    record = PutDownCorrection((px, py, float(np.degrees(pyaw))), (tx, ty, float(np.degrees(tyaw))),
                               (float(shift[0]), float(shift[1])), float(np.degrees(turn)),
                               (start, max(last, start + 1)), touch, PutDownHeading(config.heading).value)  # fmt: skip
    return Trajectory(corrected, trajectory.fps, trajectory.joint_names), record


__all__ = [
    "PutDownConfig",
    "PutDownCorrection",
    "PutDownHeading",
    "blend_planar_map",
    "correct_put_down",
    "predicted_put_down",
    "put_down_map",
    "walk_weights",
]
