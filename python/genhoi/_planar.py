"""Planar (x, y, yaw) helpers for root trajectories. Quaternions are **wxyz** (MuJoCo order)."""

from __future__ import annotations

import numpy as np


def yaw_of_quat(quat_wxyz: np.ndarray) -> np.ndarray:
    """ZYX-Euler yaw (rad) of quaternions ``(..., 4)`` wxyz."""
    w, x, y, z = np.moveaxis(np.asarray(quat_wxyz, dtype=float), -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_from_yaw(yaw: np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` wxyz of rotations by ``yaw`` (rad) about world z."""
    yaw = np.asarray(yaw, dtype=float)
    out = np.zeros(yaw.shape + (4,))
    out[..., 0] = np.cos(yaw / 2)
    out[..., 3] = np.sin(yaw / 2)
    return out


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of quaternions ``(..., 4)`` wxyz (rotation ``b`` first)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def rotate_xy(xy: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotates 2D vectors ``(..., 2)`` by ``angle`` (rad, broadcast over the leading axes)."""
    xy = np.asarray(xy, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to ``(-π, π]``."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)


def path_length(xy: np.ndarray) -> np.ndarray:
    """Cumulative arc length ``(T,)`` (m) of a planar path ``(T, 2)``, 0 at the first point."""
    steps = np.linalg.norm(np.diff(np.asarray(xy, dtype=float), axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])
