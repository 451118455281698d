"""The walking phase of ``whole_body``: the holosoma G1 locomotion policy
(:class:`~genhoi.tracking.policy.LocomotionCore`) follows the reference root path on a
progress clock, with the arms and waist held at the policy's training pose.

**Progress clock** (time-scaling of the reference: arrive, then reach). The reference is read at
``s(t)`` instead of ``t``: ``ds/dt = r(e) ∈ [0, 1]`` with ``e`` the horizontal distance between
the pelvis and the reference root at ``s``; ``r = 1`` for ``e ≤ full_rate_error_m``, falling
linearly to 0 at ``stop_error_m``. The clock never passes the reference's **stop time** (the
first time after which the reference root stays within ``stop_radius_m`` of where it is, see
:func:`reference_stop_time`, and at the latest the onset of the squat or of the reach into the
key frame, see :func:`reference_squat_onset` and :func:`reference_reach_onset`) during the walk:
the stance part of the reference (squat, bend, reach) starts only at the handover, once the root
has arrived.

**Root law** (velocity commands, pelvis yaw frame): ``v = feedforward · r · v_ref(s) +
position_gain · e_vec`` (world, m/s), its magnitude capped by the remaining path
``D = L(s → stop) + |e|`` as ``min(max_speed, sqrt(2 · braking_m_s2 · D))`` and raised to
``min_speed`` while ``D > arrival_radius_m`` (the policy barely steps under tiny commands);
``ω = yaw_gain · wrap(ψ_ref(s) − ψ) + ω_ref(s)``. Once ``s`` is at the stop time and the pelvis
within ``arrival_radius_m`` (and ``arrival_yaw_rad``) of the stop pose, the command is zero and
stays zero (the walk has arrived; the policy stands).

**Goal**: the reference root path is smoothed (Gaussian, ``path_smoothing_s``: the demonstrator's
gait sway is not tracked) and its end is shifted by ``goal_offset`` over the last
``goal_blend_s`` before the stop (``whole_body`` passes the offset that puts the robot's feet
where the reference's feet are at the key frame: a squatting demonstrator's pelvis sits behind
its feet, a walking robot's above them).

Measured (``genhoi bench --methods full,raw``, 120 walks over the four objects at 1.0–2.0 m):
horizontal distance to the goal at the handover 0.042 m mean, 0.080 m at most; no fall while
walking with the ``full`` trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ...errors import InvalidInputError, ShapeError
from ...validation import require_band, require_positive_fields
from ..bindings import SceneBindings
from ..policy import (
    G1_POLICY_DEFAULT_ANGLES,
    POLICY_HZ,
    REFERENCE_JOINTS,
    LocomotionCore,
    PolicyModel,
)
from ..reference import wrap_angle, yaw_of


@dataclass(frozen=True)
class WalkGains:
    """Gains of the walking phase (see the module docstring).

    Attributes:
        full_rate_error_m: root error (m) up to which the clock runs at rate 1.
        stop_error_m: root error (m) at which the clock stops.
        position_gain: root position gain (1/s).
        feedforward: gain on the clock-scaled reference root velocity (-).
        yaw_gain: yaw gain (1/s).
        max_speed: command speed limit (m/s).
        min_speed: least command speed while the remaining path exceeds ``arrival_radius_m`` (m/s).
        braking_m_s2: deceleration of the remaining-path speed cap (m/s²).
        max_yaw_rate: yaw-rate command limit (rad/s).
        arrival_radius_m: horizontal distance to the stop pose at which the walk has arrived (m).
        arrival_yaw_rad: yaw error at which the walk has arrived (rad).
        stop_radius_m: the reference root has stopped once it stays within this radius (m).
        upper_body_gain_scale: multiplies the policy's kp/kd of waist pitch, shoulders, elbows.
        path_smoothing_s: σ (s) of the Gaussian smoothing of the reference root path and yaw the
            walk follows (removes the demonstrator's gait sway).
        goal_blend_s: the walk's goal offset (:class:`ReferenceClock`) fades in over this time
            before the stop (s).
        squat_drop_m: root drop below the walking height that starts the squat
            (:func:`reference_squat_onset`; the walk stops there at the latest) (m).
        min_squat_m: a key frame less than this below the walking height has no squat onset (m).
        reach_drop_m: palm approach (pelvis frame) from the walking arms' distance to the key
            frame's that starts the reach (:func:`reference_reach_onset`; the walk stops there
            at the latest) (m).
        min_reach_m: arms closer than this to their key-frame place while walking have no reach
            onset (m).
    """

    full_rate_error_m: float = 0.06
    stop_error_m: float = 0.20
    position_gain: float = 2.0
    feedforward: float = 1.2
    yaw_gain: float = 1.5
    max_speed: float = 0.6
    min_speed: float = 0.12
    braking_m_s2: float = 0.2
    max_yaw_rate: float = 0.6
    arrival_radius_m: float = 0.04
    arrival_yaw_rad: float = 0.08
    stop_radius_m: float = 0.03
    upper_body_gain_scale: float = 2.0
    path_smoothing_s: float = 0.25
    goal_blend_s: float = 1.0
    squat_drop_m: float = 0.03
    min_squat_m: float = 0.06
    reach_drop_m: float = 0.10
    min_reach_m: float = 0.20

    def __post_init__(self) -> None:
        require_band("full_rate_error_m", self.full_rate_error_m, "stop_error_m", self.stop_error_m)
        require_positive_fields(
            self, ("position_gain", "max_speed", "braking_m_s2", "max_yaw_rate", "arrival_radius_m", "stop_radius_m")
        )


def reference_stop_time(
    root_positions: np.ndarray, fps: float, stop_radius_m: float, last_frame: int | None = None
) -> float:
    """The first time (s) after which the reference root's horizontal position ``root_positions
    (T, 2|3)`` (m, world, at ``fps``) stays within ``stop_radius_m`` of its position at that time,
    up to ``last_frame`` (default: the last frame; ``whole_body`` passes the key frame, so that the
    root's sway during the squat and lift does not count as walking)."""
    points = np.asarray(root_positions, dtype=float)[:, :2]
    if len(points) == 0 or fps <= 0:
        raise InvalidInputError("root_positions, fps: need at least one frame and fps > 0")
    if last_frame is not None:
        points = points[: int(np.clip(last_frame, 0, len(points) - 1)) + 1]
    stop = len(points) - 1
    for frame in range(len(points) - 1, -1, -1):
        if np.max(np.linalg.norm(points[frame:] - points[frame], axis=1)) > stop_radius_m:
            break
        stop = frame
    return stop / fps


def reference_squat_onset(
    root_heights: np.ndarray, fps: float, key_frame: int, drop_m: float, min_squat_m: float
) -> float | None:
    """The time (s) at which the reference root starts its descent into the key frame's squat:
    one frame after the last frame before ``key_frame`` whose root height ``root_heights (T,)``
    (m) is within ``drop_m`` of the walking height (the median height of frames ``0 … key_frame``);
    ``None`` when the key frame is less than ``min_squat_m`` below the walking height (no squat).

    The horizontal stop (:func:`reference_stop_time`) alone can fall after the squat: a squatting
    pelvis moves back a few cm, and re-targeting with a similarity root path (``RootPath``)
    scales that shift with the path (5 cm at 3 m from a 1.5 m video), so the handover would come
    with the reference already squatted and the stance would drop into the squat in ``blend_s``."""
    heights = np.asarray(root_heights, dtype=float)
    if fps <= 0 or not 0 <= int(key_frame) < len(heights):
        raise InvalidInputError("root_heights, fps, key_frame: need fps > 0 and key_frame inside the heights")
    key_frame = int(key_frame)
    walking = float(np.median(heights[: key_frame + 1]))
    if walking - heights[key_frame] < min_squat_m:
        return None
    upright = np.flatnonzero(heights[:key_frame] >= walking - drop_m)
    if len(upright) == 0:
        return 0.0
    return float(min(upright[-1] + 1, key_frame)) / fps


def reference_reach_onset(
    palm_positions: np.ndarray, fps: float, key_frame: int, drop_m: float, min_reach_m: float
) -> float | None:
    """The time (s) at which the reference's arms start their reach into the key frame: with
    ``d(t)`` the larger distance of the two palms ``palm_positions (T, 2, 3)`` (m, **pelvis
    frame**, so that walking does not move them) from where they are at ``key_frame``, one frame
    after the last frame before ``key_frame`` at which ``d`` is within ``drop_m`` of its walking
    value (the median of ``d`` over frames ``0 … key_frame``); ``None`` when that walking value
    is under ``min_reach_m`` (the arms barely move).

    The horizontal stop (:func:`reference_stop_time`) alone can fall inside the reach: a reference
    that creeps toward the object while reaching (re-targeting scales the creep with the path, 8 cm
    at 3 m from a 1.5 m video) would hand over with the arms already at the object, and the stance
    would swing them there in ``blend_s``."""
    palms = np.asarray(palm_positions, dtype=float)
    if palms.ndim != 3 or palms.shape[1:] != (2, 3):
        raise ShapeError(f"palm_positions: expected (T, 2, 3), got {palms.shape}")
    if fps <= 0 or not 0 <= int(key_frame) < len(palms):
        raise InvalidInputError("palm_positions, fps, key_frame: need fps > 0 and key_frame inside the frames")
    key_frame = int(key_frame)
    distance = np.linalg.norm(palms[: key_frame + 1] - palms[key_frame], axis=2).max(axis=1)
    walking = float(np.median(distance))
    if walking < min_reach_m:
        return None
    apart = np.flatnonzero(distance[:key_frame] >= walking - drop_m)
    if len(apart) == 0:
        return 0.0
    return float(min(apart[-1] + 1, key_frame)) / fps


def _smooth(signal: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Gaussian smoothing along axis 0 (edges padded with the end values), ``sigma_frames`` frames."""
    signal = np.asarray(signal, dtype=float)
    if sigma_frames <= 0 or len(signal) < 2:
        return signal.copy()
    radius = int(np.ceil(3 * sigma_frames))
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma_frames) ** 2)
    kernel /= kernel.sum()
    padded = np.concatenate([np.repeat(signal[:1], radius, axis=0), signal, np.repeat(signal[-1:], radius, axis=0)])
    if signal.ndim == 1:
        return np.convolve(padded, kernel, mode="valid")
    return np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(signal.shape[1])], axis=1)


class ReferenceClock:
    """The progress clock ``s(t)`` (s of reference time) and the reference read at it.

    Args:
        qpos: ``(T, 36)`` reference (MuJoCo layout, wxyz) at ``fps``.
        fps: frame rate (Hz).
        gains: the walk gains (rate law, stop radius).
        goal_offset: ``(2,)`` horizontal shift (m, world) of the walk's goal from the reference
            root at the stop time (``whole_body`` uses it to stand with its feet where the
            reference's feet are during the stance part); ``None`` = no shift.
        key_frame: the frame of the first hand–object contact, if known: the stop time is sought
            before it (:func:`reference_stop_time`) and is at the latest the onset of the squat
            into it (:func:`reference_squat_onset`).
        palm_positions: ``(T, 2, 3)`` the reference's palms in its pelvis frame (m), if known
            (with ``key_frame``): the stop time is at the latest the onset of the reach
            (:func:`reference_reach_onset`).
    """

    def __init__(
        self,
        qpos: np.ndarray,
        fps: float,
        gains: WalkGains,
        goal_offset: np.ndarray | None = None,
        key_frame: int | None = None,
        palm_positions: np.ndarray | None = None,
    ):
        self.qpos = np.asarray(qpos, dtype=float)
        self.fps = float(fps)
        self.gains = gains
        self.duration = (len(self.qpos) - 1) / self.fps
        self.stop_time = reference_stop_time(self.qpos[:, :3], self.fps, gains.stop_radius_m, key_frame)
        if key_frame is not None and 0 <= key_frame < len(self.qpos):
            onset = reference_squat_onset(self.qpos[:, 2], self.fps, key_frame, gains.squat_drop_m, gains.min_squat_m)
            if onset is not None:
                self.stop_time = min(self.stop_time, onset)
            if palm_positions is not None:
                onset = reference_reach_onset(
                    palm_positions, self.fps, key_frame, gains.reach_drop_m, gains.min_reach_m
                )
                if onset is not None:
                    self.stop_time = min(self.stop_time, onset)
        sigma = gains.path_smoothing_s * self.fps
        #: ``(T, 2)`` the root path the walk follows: the reference's, smoothed (m, world)
        self.path = _smooth(self.qpos[:, :2], sigma)
        #: ``(T,)`` the smoothed reference yaw (rad, unwrapped)
        self.yaw = _smooth(np.unwrap(np.array([yaw_of(q) for q in self.qpos[:, 3:7]])), sigma)
        if goal_offset is not None:
            # shift the path's end by goal_offset, faded in over the last goal_blend_s before the stop
            times = np.arange(len(self.qpos)) / self.fps
            x = np.clip(1.0 - (self.stop_time - times) / gains.goal_blend_s, 0.0, 1.0)
            self.path = self.path + (x * x * (3 - 2 * x))[:, None] * np.asarray(goal_offset, dtype=float)[:2]
        steps = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
        #: cumulative horizontal path length per frame (m)
        self.arc = np.concatenate([[0.0], np.cumsum(steps)])
        self.s = 0.0
        self.rate = 1.0

    def _frame(self, s: float) -> tuple[int, int, float]:
        source = float(np.clip(s * self.fps, 0.0, len(self.qpos) - 1))
        low = int(np.floor(source))
        high = min(low + 1, len(self.qpos) - 1)
        return low, high, source - low

    def root(self, s: float) -> tuple[np.ndarray, float]:
        """Reference root position ``(3,)`` (m) and yaw (rad) at reference time ``s``."""
        low, high, f = self._frame(s)
        position = self.qpos[low, :3] * (1 - f) + self.qpos[high, :3] * f
        position[:2] = self.path[low] * (1 - f) + self.path[high] * f
        return position, float(self.yaw[low] * (1 - f) + self.yaw[high] * f)

    def root_velocity(self, s: float) -> tuple[np.ndarray, float]:
        """Reference root velocity ``(2,)`` (m/s, world) and yaw rate (rad/s) at ``s``."""
        low, high, _ = self._frame(s)
        if high == low:
            return np.zeros(2), 0.0
        return (self.path[high] - self.path[low]) * self.fps, float(self.yaw[high] - self.yaw[low]) * self.fps

    def remaining_path(self, s: float) -> float:
        """Horizontal path length (m) of the reference root from ``s`` to the stop time."""
        low, high, f = self._frame(s)
        here = self.arc[low] * (1 - f) + self.arc[high] * f
        stop = self.arc[min(round(self.stop_time * self.fps), len(self.arc) - 1)]
        return max(0.0, float(stop - here))

    def advance_walk(self, position: np.ndarray, dt: float) -> float:
        """Advances ``s`` by ``rate · dt`` (rate from the root error at ``position``), never past
        the stop time; returns the rate."""
        target, _ = self.root(self.s)
        error = float(np.linalg.norm(target[:2] - np.asarray(position)[:2]))
        g = self.gains
        self.rate = float(np.clip((g.stop_error_m - error) / (g.stop_error_m - g.full_rate_error_m), 0.0, 1.0))
        self.s = min(self.s + self.rate * dt, self.stop_time)
        return self.rate


class WalkPhase:
    """The walk: root law → velocity commands → :class:`LocomotionCore`, upper body at the
    policy's training pose (:data:`G1_POLICY_DEFAULT_ANGLES` on waist pitch and arms).

    Args:
        policy: the loaded ONNX policy.
        clock: the progress clock of the reference.
        gains: walk gains.
        timestep: physics timestep (s); the policy runs every ``round(1 / (50 Hz · timestep))`` steps.
    """

    def __init__(self, policy: PolicyModel, clock: ReferenceClock, gains: WalkGains, timestep: float):
        self.policy, self.clock, self.gains = policy, clock, gains
        self.core = LocomotionCore(policy, gains.upper_body_gain_scale)
        self.decimation = max(1, round(1.0 / (POLICY_HZ * timestep)))
        self.timestep = float(timestep)
        self.arrived = False
        self.holding = False
        self.upper_body_targets = G1_POLICY_DEFAULT_ANGLES[REFERENCE_JOINTS].copy()
        #: one ``(time s, s, v_x, v_y, ω_z, root error m)`` per policy step
        self.log: list[tuple[float, float, float, float, float, float]] = []

    def reset(self, joints: np.ndarray) -> None:
        self.core.reset(joints)
        self.arrived = False
        self.holding = False

    def hold(self) -> None:
        """From now on command zero velocity (the policy stands), whatever the root error."""
        self.holding = True

    def command(self, data: mujoco.MjData, bindings: SceneBindings) -> tuple[np.ndarray, float, float]:
        """``(v (2,) m/s, ω rad/s)`` in the pelvis yaw frame for the current state and the root
        error (m) at the clock's ``s``."""
        b, g, clock = bindings, self.gains, self.clock
        position = data.qpos[b.root_qpos[:3]]
        yaw = float(yaw_of(data.qpos[b.root_qpos[3:7]]))
        target, target_yaw = clock.root(clock.s)
        error = target[:2] - position[:2]
        distance = float(np.linalg.norm(error))
        yaw_error = float(wrap_angle(target_yaw - yaw))
        at_stop = clock.s >= clock.stop_time - 1e-9
        if at_stop and distance < g.arrival_radius_m and abs(yaw_error) < g.arrival_yaw_rad:
            self.arrived = True
        if self.arrived or self.holding:
            return np.zeros(2), 0.0, distance
        velocity, yaw_rate = clock.root_velocity(clock.s)
        world = g.feedforward * clock.rate * velocity + g.position_gain * error
        remaining = clock.remaining_path(clock.s) + distance
        cap = min(g.max_speed, float(np.sqrt(2.0 * g.braking_m_s2 * remaining)))
        speed = float(np.linalg.norm(world))
        if speed > cap:
            world *= cap / speed
        elif speed < g.min_speed and remaining > g.arrival_radius_m and speed > 1e-9:
            world *= g.min_speed / speed
        cos, sin = np.cos(yaw), np.sin(yaw)
        linear = np.array([[cos, sin], [-sin, cos]]) @ world
        ranges = self.policy.command_ranges
        linear[0] = np.clip(linear[0], *ranges.get("lin_vel_x", (-1.0, 1.0)))
        linear[1] = np.clip(linear[1], *ranges.get("lin_vel_y", (-1.0, 1.0)))
        angular = g.yaw_gain * yaw_error + clock.rate * yaw_rate
        angular = float(np.clip(angular, -g.max_yaw_rate, g.max_yaw_rate))
        angular = float(np.clip(angular, *ranges.get("ang_vel_yaw", (-1.0, 1.0))))
        return linear, angular, distance

    def policy_step(self, data: mujoco.MjData, bindings: SceneBindings) -> None:
        """Runs one policy step on the current command."""
        linear, angular, distance = self.command(data, bindings)
        self.log.append((float(data.time), self.clock.s, float(linear[0]), float(linear[1]), angular, distance))
        self.core.step(data, bindings, linear, angular, self.upper_body_targets)

    def torques(self, data: mujoco.MjData, bindings: SceneBindings, step: int) -> np.ndarray:
        """``(29,)`` torques (N·m, unclipped) for physics step ``step``; advances the clock by one
        physics step and runs the policy on its decimated steps."""
        if not self.holding:
            self.clock.advance_walk(data.qpos[bindings.root_qpos[:3]], self.timestep)
        if step % self.decimation == 0:
            self.policy_step(data, bindings)
        return self.core.torques(data, bindings, upper_body_gravity=True)


__all__ = [
    "ReferenceClock",
    "WalkGains",
    "WalkPhase",
    "reference_reach_onset",
    "reference_squat_onset",
    "reference_stop_time",
]
