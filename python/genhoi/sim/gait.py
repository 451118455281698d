"""Footstep plan of the simulated demonstrator: a planar root path from a start stance to a goal
stance, alternating footholds that stay planted while the root moves, and swing-foot arcs.

Planar poses are ``(x, y, yaw)`` (m, m, rad about +z, 0 = facing +x). A foot's pose is the pose of
its sole frame (on the floor, z = 0 when planted). Times are seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from ..blend import quintic_smoothstep
from ..rotations import rotate_xy, wrap_angle

LEFT, RIGHT = 0, 1


def minimum_jerk(u: np.ndarray | float) -> np.ndarray:
    """The minimum-jerk blend ``10u³ − 15u⁴ + 6u⁵`` of ``u`` clipped to [0, 1]."""
    return quintic_smoothstep(u)


def blend(t, start: float, end: float) -> np.ndarray:
    """Minimum-jerk progress (0 → 1) of time ``t`` over ``[start, end]``; a step at ``start`` if
    the interval is empty."""
    if end <= start:
        return np.where(np.asarray(t) >= start, 1.0, 0.0)
    return minimum_jerk((np.asarray(t, dtype=float) - start) / (end - start))


@dataclass(frozen=True)
class GaitParameters:
    """Shape of the walk.

    Attributes:
        step_length_max: longest distance between successive footholds along the path (m).
        turn_per_step_max: largest yaw change per step (rad).
        foot_half_width: lateral distance of each sole from the root path (m).
        swing_height: peak sole height of a full step (m); short steps lift less.
        double_support: fraction of each step period with both feet planted.
        ramp_time: time to reach cruise speed at the start and to stop at the end (s).
        still_distance: below this root travel (m) and ``still_turn`` (rad) the robot does not step.
        still_turn: see ``still_distance``.
    """

    step_length_max: float = 0.38
    turn_per_step_max: float = 0.45
    foot_half_width: float = 0.1185
    swing_height: float = 0.07
    double_support: float = 0.2
    ramp_time: float = 0.45
    still_distance: float = 0.03
    still_turn: float = 0.05


@dataclass(frozen=True)
class Footstep:
    """One swing: ``foot`` (0 left, 1 right) leaves ``start`` at ``lift_time`` and is planted at
    ``end`` (planar sole poses ``(x, y, yaw)``) from ``land_time`` on."""

    foot: int
    start: np.ndarray
    end: np.ndarray
    lift_time: float
    land_time: float


@dataclass(frozen=True)
class GaitPlan:
    """The walk: a root path between ``walk_start`` and ``walk_end`` and the footsteps.

    Attributes:
        start: ``(3,)`` planar root pose at the start.
        goal: ``(3,)`` planar root pose at the end (the stance centre, facing the goal heading).
        walk_start, walk_end: when the root starts and stops moving (s).
        steps: the swings in time order.
        initial_feet: ``(2, 3)`` planar sole poses [left, right] before the first step.
        final_feet: ``(2, 3)`` planar sole poses after the last step.
        path_curve: Hermite tangent scale (0 = straight line).
        travel_heading: for a walk that does not start roughly toward the goal, the yaw (rad)
            the robot turns to for the middle 40 % of the path (it walks forward, not sideways,
            then turns to the goal heading); ``None`` otherwise.
    """

    start: np.ndarray
    goal: np.ndarray
    walk_start: float
    walk_end: float
    steps: tuple[Footstep, ...]
    initial_feet: np.ndarray
    final_feet: np.ndarray
    parameters: GaitParameters
    path_curve: float
    travel_heading: float | None = None

    # -- root -----------------------------------------------------------------------------
    def progress(self, t) -> np.ndarray:
        """Fraction (0 → 1) of the root path covered at times ``t``: cosine speed ramps of
        ``ramp_time`` and a constant cruise speed between them."""
        t = np.asarray(t, dtype=float)
        duration = self.walk_end - self.walk_start
        if duration <= 0:
            return np.where(t >= self.walk_start, 1.0, 0.0)
        ramp = min(self.parameters.ramp_time, duration / 3)
        tau = np.clip(t - self.walk_start, 0.0, duration)
        # speed profile v(τ) = V · r(τ), r rising as (1 − cos)/2 over the ramps; ∫ r = duration − ramp
        total = duration - ramp

        def ramp_up_area(x):  # ∫_0^x (1 − cos(π s / ramp)) / 2 ds
            return 0.5 * (x - ramp / np.pi * np.sin(np.pi * x / ramp))

        area = np.where(
            tau < ramp,
            ramp_up_area(tau),
            np.where(
                tau <= duration - ramp,
                ramp / 2 + (tau - ramp),
                total - ramp_up_area(duration - tau),
            ),
        )
        return np.clip(area / total, 0.0, 1.0)

    def root_planar(self, t) -> np.ndarray:
        """``(..., 3)`` planar root pose along the path at times ``t`` (without gait sway)."""
        u = self.progress(t)
        p0, p1 = self.start[:2], self.goal[:2]
        if self.path_curve > 0:
            m0 = self.path_curve * np.array([np.cos(self.start[2]), np.sin(self.start[2])])
            m1 = self.path_curve * np.array([np.cos(self.goal[2]), np.sin(self.goal[2])])
            h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
            h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
            xy = h00[..., None] * p0 + h10[..., None] * m0 + h01[..., None] * p1 + h11[..., None] * m1
        else:
            xy = p0 + u[..., None] * (p1 - p0)
        if self.travel_heading is None:
            yaw = self.start[2] + wrap_angle(self.goal[2] - self.start[2]) * minimum_jerk(u)
        else:
            first = wrap_angle(self.travel_heading - self.start[2])
            second = wrap_angle(self.goal[2] - self.travel_heading)
            yaw = self.start[2] + first * minimum_jerk(u / 0.3) + second * minimum_jerk((u - 0.7) / 0.3)
        return np.concatenate([xy, yaw[..., None]], axis=-1)

    # -- feet -----------------------------------------------------------------------------
    def foot_pose(self, foot: int, t: float) -> tuple[np.ndarray, float, bool]:
        """Planar sole pose ``(3,)``, sole height (m) and whether planted, of ``foot`` at ``t``."""
        pose = self.initial_feet[foot]
        for step in self.steps:
            if step.foot != foot:
                continue
            if t < step.lift_time:
                return pose, 0.0, True
            if t < step.land_time:
                s = (t - step.lift_time) / (step.land_time - step.lift_time)
                w = float(minimum_jerk(s))
                xy = step.start[:2] + w * (step.end[:2] - step.start[:2])
                yaw = step.start[2] + w * wrap_angle(step.end[2] - step.start[2])
                distance = float(np.linalg.norm(step.end[:2] - step.start[:2]))
                height = min(self.parameters.swing_height, 0.02 + 0.25 * distance) * np.sin(np.pi * s) ** 2
                return np.array([xy[0], xy[1], yaw]), float(height), False
            pose = step.end
        return pose, 0.0, True

    def support_shift(self, t: float) -> float:
        """Lateral pelvis sway (m, + = toward the robot's left): toward the stance foot while
        the other foot swings."""
        for step in self.steps:
            if step.lift_time <= t < step.land_time:
                s = (t - step.lift_time) / (step.land_time - step.lift_time)
                toward = -1.0 if step.foot == LEFT else 1.0
                return toward * 0.015 * np.sin(np.pi * s)
        return 0.0


def stance_feet(pose: np.ndarray, half_width: float) -> np.ndarray:
    """``(2, 3)`` planar sole poses [left, right] of a square stance centred at root ``pose``."""
    offsets = rotate_xy(np.array([[0.0, half_width], [0.0, -half_width]]), pose[2])
    return np.array([[*(pose[:2] + offsets[0]), pose[2]], [*(pose[:2] + offsets[1]), pose[2]]])


def plan_gait(
    start: np.ndarray,
    goal: np.ndarray,
    walk_start: float,
    walk_end: float,
    parameters: GaitParameters = GaitParameters(),
    initial_feet: np.ndarray | None = None,
    final_feet: np.ndarray | None = None,
) -> GaitPlan:
    """Footsteps from the ``start`` stance to the ``goal`` stance (planar root poses ``(3,)``)
    between ``walk_start`` and ``walk_end`` (s). The number of steps adapts to the distance and
    the turn (each at most ``step_length_max`` / ``turn_per_step_max``); a goal within
    ``still_distance``/``still_turn`` of the start gives no steps at all. ``initial_feet`` and
    ``final_feet`` (``(2, 3)`` planar sole poses) default to square stances at ``start``/``goal``;
    the last two steps land on ``final_feet``."""
    start = np.asarray(start, dtype=float).reshape(3)
    goal = np.asarray(goal, dtype=float).reshape(3)
    if not walk_end > walk_start:
        raise InvalidInputError(f"walk_end: must be after walk_start ({walk_start} s), got {walk_end} s")
    feet0 = stance_feet(start, parameters.foot_half_width) if initial_feet is None else np.asarray(initial_feet)
    offset = goal[:2] - start[:2]
    distance = float(np.linalg.norm(offset))
    turn = float(wrap_angle(goal[2] - start[2]))
    feet_stay = final_feet is None or float(np.max(np.abs(np.asarray(final_feet) - feet0))) < 1e-3
    if distance < parameters.still_distance and abs(turn) < parameters.still_turn and feet_stay:
        still = np.array([*start[:2], start[2]])
        return GaitPlan(still, still, walk_start, walk_end, (), feet0, feet0, parameters, 0.0)
    heading = np.array([np.cos(start[2]), np.sin(start[2])])
    ahead = distance > 0.3 and float(offset @ heading) > 0.5 * distance
    travel = float(np.arctan2(offset[1], offset[0])) if distance > 0.3 and not ahead else None
    if travel is not None:
        turn = abs(float(wrap_angle(travel - start[2]))) + abs(float(wrap_angle(goal[2] - travel)))
    plan = GaitPlan(start, goal, walk_start, walk_end, (), feet0, feet0, parameters, distance if ahead else 0.0, travel)
    # footholds follow the root path shifted progressively onto the final feet's centre (the root
    # may end behind its feet, e.g. stooping)
    centre_offset = np.zeros(2) if final_feet is None else np.asarray(final_feet)[:, :2].mean(axis=0) - goal[:2]
    feet_distance = float(np.linalg.norm(goal[:2] + centre_offset - feet0[:, :2].mean(axis=0)))
    duration = walk_end - walk_start
    cruise = duration / (duration - min(parameters.ramp_time, duration / 3))  # cruise speed / mean speed
    intervals = max(
        int(np.ceil(cruise * max(distance, feet_distance) / parameters.step_length_max)),
        int(np.ceil(abs(turn) / parameters.turn_per_step_max)),
        1,
    )
    swings = intervals + 1
    period = (walk_end - walk_start) / swings
    lateral = float(rotate_xy(offset, -start[2])[1]) if distance > 1e-9 else turn
    first = LEFT if lateral >= 0 else RIGHT
    feet = feet0.copy()
    steps = []
    for j in range(swings):
        foot = first if j % 2 == 0 else 1 - first
        lift = walk_start + j * period
        land = lift + (1.0 - parameters.double_support) * period
        if j >= swings - 2:
            target = stance_feet(goal, parameters.foot_half_width)[foot] if final_feet is None else final_feet[foot]
        else:
            anchor_time = land + 0.5 * (1.0 + parameters.double_support) * period
            anchor = plan.root_planar(anchor_time)
            anchor[:2] += float(plan.progress(anchor_time)) * centre_offset
            target = stance_feet(anchor, parameters.foot_half_width)[foot]
        steps.append(Footstep(foot, feet[foot].copy(), target, lift, land))
        feet[foot] = target
    return GaitPlan(start, goal, walk_start, walk_end, tuple(steps), feet0, feet, parameters, plan.path_curve, travel)


__all__ = [
    "GaitParameters",
    "Footstep",
    "GaitPlan",
    "plan_gait",
    "stance_feet",
    "minimum_jerk",
    "blend",
    "LEFT",
    "RIGHT",
]
