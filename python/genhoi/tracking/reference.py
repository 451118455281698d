"""A reference trajectory sampled on the control clock, with velocities, and the seeded
root-tracking noise both controllers can add to it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..rotations import quat_conjugate, quat_multiply, quat_to_matrix, quat_to_rotvec, wrap_angle
from ..rotations import quat_from_yaw as yaw_quat
from ..rotations import yaw_of_quat as yaw_of
from ..errors import InvalidInputError
from ..trajectory import Trajectory


@dataclass(frozen=True)
class SampledReference:
    """A trajectory sampled every ``dt`` seconds for ``count`` samples (held at its last frame
    after its end).

    Attributes:
        times: ``(N,)`` s.
        qpos: ``(N, 7 + n)`` MuJoCo layout, quaternion wxyz (interpolated linearly, root by slerp).
        root_velocity: ``(N, 3)`` world linear velocity of the root (m/s).
        root_angular_velocity: ``(N, 3)`` world angular velocity of the root (rad/s).
        joint_velocity: ``(N, n)`` rad/s.
    """

    times: np.ndarray
    qpos: np.ndarray
    root_velocity: np.ndarray
    root_angular_velocity: np.ndarray
    joint_velocity: np.ndarray

    @staticmethod
    def of(trajectory: Trajectory, dt: float, count: int) -> SampledReference:
        if dt <= 0 or count < 1:
            raise InvalidInputError(f"dt, count: need dt > 0 and count >= 1, got {dt}, {count}")
        times = np.arange(count) * dt
        source = np.clip(times * trajectory.fps, 0.0, len(trajectory) - 1)
        low = np.floor(source).astype(int)
        high = np.minimum(low + 1, len(trajectory) - 1)
        fraction = (source - low)[:, None]
        frames = trajectory.qpos
        qpos = frames[low] * (1.0 - fraction) + frames[high] * fraction
        qpos[:, 3:7] = _slerp(frames[low, 3:7], frames[high, 3:7], fraction[:, 0])
        # velocities of the sampled signal (central differences; zero past the end)
        velocity = np.gradient(qpos, dt, axis=0) if count > 1 else np.zeros_like(qpos)
        if count > 1:
            delta = quat_multiply(qpos[1:, 3:7], quat_conjugate(qpos[:-1, 3:7]))
            omega = quat_to_rotvec(delta) / dt
            angular = np.vstack([omega, omega[-1:]])
        else:
            angular = np.zeros((1, 3))
        return SampledReference(
            times=times,
            qpos=qpos,
            root_velocity=velocity[:, :3],
            root_angular_velocity=angular,
            joint_velocity=velocity[:, 7:],
        )


def _slerp(q0: np.ndarray, q1: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    small = sin_theta < 1e-8
    safe = np.where(small, 1.0, sin_theta)
    w0 = np.where(small, 1.0 - fraction, np.sin((1.0 - fraction) * theta) / safe)
    w1 = np.where(small, fraction, np.sin(fraction * theta) / safe)
    out = q0 * w0[:, None] + q1 * w1[:, None]
    return out / np.linalg.norm(out, axis=1, keepdims=True)


@dataclass(frozen=True)
class RootNoise:
    """Seeded root-tracking noise: an Ornstein–Uhlenbeck offset added to the reference root
    (horizontal position and yaw) that the controller drives towards.

    The paper attributes most real failures to root tracking error; this models it as a slowly
    varying, zero-mean offset with stationary standard deviations ``position_std_m`` (per
    horizontal axis) and ``yaw_std_rad``, and correlation time ``correlation_time_s``.
    All zero (the default) means no noise.
    """

    position_std_m: float = 0.0
    yaw_std_rad: float = 0.0
    correlation_time_s: float = 1.0

    def sample(self, rng: np.random.Generator, dt: float, count: int) -> np.ndarray:
        """``(count, 3)`` offsets ``[dx (m), dy (m), dyaw (rad)]``, starting from a draw of the
        stationary distribution."""
        std = np.array([self.position_std_m, self.position_std_m, self.yaw_std_rad])
        if not np.all(std == 0.0):
            if self.correlation_time_s <= 0:
                raise InvalidInputError(f"correlation_time_s: must be positive, got {self.correlation_time_s}")
        decay = np.exp(-dt / max(self.correlation_time_s, 1e-9))
        innovation = std * np.sqrt(1.0 - decay**2)
        draws = rng.standard_normal((count, 3))
        out = np.empty((count, 3))
        state = std * draws[0]
        for i in range(count):
            if i:
                state = decay * state + innovation * draws[i]
            out[i] = state
        return out


__all__ = [
    "SampledReference",
    "RootNoise",
    "quat_multiply",
    "quat_conjugate",
    "quat_to_rotvec",
    "quat_to_matrix",
    "yaw_of",
    "yaw_quat",
    "wrap_angle",
]
