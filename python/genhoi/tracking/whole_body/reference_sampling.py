"""Sampling of the ``whole_body`` stance reference (moved here from :mod:`.controller`): the reference
``qpos (T, 36)`` (MuJoCo layout, root quaternion wxyz) at a time (:func:`_sample`), the re-solved reference's times
mapped back onto the original's (:func:`_original_times`), the measured state's offset faded out (:func:`_fade_offset`)
and the generalized velocities of a sampled reference (:func:`_velocities`). The names keep their leading underscore:
helpers of this package (:mod:`.controller`, :mod:`.carry`), not a public API."""

from __future__ import annotations

import numpy as np

from ..reference import quat_conjugate, quat_multiply, quat_to_rotvec


def _sample(qpos: np.ndarray, fps: float, s: float) -> np.ndarray:
    """The reference ``(T, 36)`` at time ``s`` (s): linear in position/joints, slerp on the root."""
    source = float(np.clip(s * fps, 0.0, len(qpos) - 1))
    low = int(np.floor(source))
    high = min(low + 1, len(qpos) - 1)
    f = source - low
    out = qpos[low] * (1 - f) + qpos[high] * f
    q0, q1 = qpos[low, 3:7], qpos[high, 3:7]
    if q0 @ q1 < 0:
        q1 = -q1
    quat = q0 * (1 - f) + q1 * f
    out[3:7] = quat / np.linalg.norm(quat)
    return out


def _original_times(stance_s: np.ndarray, now_s: float, key_s: float, resolved_key_s: float) -> np.ndarray:
    """The original reference's times ``(N,)`` (s) of re-solved reference times ``stance_s (N,)``
    (s, ≤ ``resolved_key_s``): the identity unless the re-solve inserted frames (its key frame
    ``resolved_key_s`` later than the original ``key_s``), then the interval from ``now_s`` to
    the key frame is mapped linearly onto the original's, as the re-solve's blend does."""
    start = min(now_s, key_s)
    scale = (key_s - start) / max(resolved_key_s - now_s, 1e-9)
    return start + (np.asarray(stance_s, dtype=float) - now_s) * scale


def _rotvec_to_quat(vector: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(vector))
    if angle < 1e-12:
        return np.array([1.0, *(0.5 * vector)])
    axis = vector / angle
    return np.array([np.cos(angle / 2), *(np.sin(angle / 2) * axis)])


def _fade_offset(qpos: np.ndarray, measured: np.ndarray, elapsed: np.ndarray, blend_s: float) -> np.ndarray:
    """``qpos (N, 36)`` plus the offset ``measured − qpos[0]`` faded out by a quintic over
    ``blend_s``: starts at ``measured``, equals ``qpos`` from ``blend_s`` on."""
    x = np.clip(elapsed / blend_s, 0.0, 1.0)
    keep = 1.0 - x**3 * (10 - 15 * x + 6 * x * x)
    out = qpos.copy()
    out[:, :3] += keep[:, None] * (measured[:3] - qpos[0, :3])
    out[:, 7:] += keep[:, None] * (measured[7:] - qpos[0, 7:])
    delta = quat_to_rotvec(quat_multiply(measured[3:7], quat_conjugate(qpos[0, 3:7])))
    for i in np.flatnonzero(keep > 0):
        out[i, 3:7] = quat_multiply(_rotvec_to_quat(keep[i] * delta), qpos[i, 3:7])
    return out


def _velocities(qpos: np.ndarray, dt: float) -> np.ndarray:
    """``(N, 35)`` generalized velocities of a sampled ``(N, 36)`` reference (world linear root
    velocity, body-frame angular velocity as MuJoCo's free joint, joint rates)."""
    velocity = np.zeros((len(qpos), qpos.shape[1] - 1))
    if len(qpos) < 2:
        return velocity
    velocity[:, :3] = np.gradient(qpos[:, :3], dt, axis=0)
    velocity[:, 6:] = np.gradient(qpos[:, 7:], dt, axis=0)
    delta = quat_multiply(quat_conjugate(qpos[:-1, 3:7]), qpos[1:, 3:7])
    omega = quat_to_rotvec(delta) / dt
    velocity[:, 3:6] = np.vstack([omega, omega[-1:]])
    return velocity
