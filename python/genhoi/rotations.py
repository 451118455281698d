"""Rotations in one place: quaternions (**wxyz**, MuJoCo order, Hamilton product), rotation vectors, ZYX Euler
angles and the planar ``(x, y, yaw)`` helpers of root trajectories. Angles in rad."""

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


def rotate_xy(xy: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Rotates 2D vectors ``(..., 2)`` by ``angle`` (rad, broadcast over the leading axes)."""
    xy = np.asarray(xy, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to ``(-π, π]``."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)


def path_length(xy: np.ndarray) -> np.ndarray:
    """Cumulative arc length ``(T,)`` (m) of a planar path ``(T, 2)``, 0 at the first point."""
    steps = np.linalg.norm(np.diff(np.asarray(xy, dtype=float), axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugates (inverse rotations) of unit quaternions ``(..., 4)`` wxyz."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis × angle, rad) of wxyz quaternions ``(..., 4)``, angle in [0, π]."""
    q = np.where(q[..., :1] < 0, -q, q)
    vector = q[..., 1:]
    sin_half = np.linalg.norm(vector, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sin_half, q[..., :1])
    scale = np.where(sin_half > 1e-12, angle / np.maximum(sin_half, 1e-12), 2.0)
    return vector * scale


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """3×3 rotation matrix of one wxyz quaternion."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_from_rotvec(vector: np.ndarray) -> np.ndarray:
    """Quaternions ``(T, 4)`` wxyz of rotation vectors ``(T, 3)`` (rad)."""
    angle = np.linalg.norm(vector, axis=1)
    half = angle / 2
    factor = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half)[:, None], vector * factor[:, None]], axis=1)


def quat_from_euler_zyx(yaw: float, pitch: float, roll: float = 0.0) -> np.ndarray:
    """wxyz quaternion of ``Rz(yaw) Ry(pitch) Rx(roll)`` (rad)."""
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])  # fmt: skip


def euler_zyx_of_quat(quat: np.ndarray) -> tuple[float, float, float]:
    """``(yaw, pitch, roll)`` ZYX Euler angles (rad) of a wxyz quaternion."""
    w, x, y, z = quat
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return float(yaw), float(pitch), float(roll)


def quat_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion ``(4,)`` wxyz of rotation matrix ``rotation (3, 3)`` (MuJoCo's ``mju_mat2Quat``)."""
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    return quat


def matrix_from_rotvec(vector: np.ndarray) -> np.ndarray:
    """The rotation matrix ``(3, 3)`` of rotation vector ``vector (3,)`` (axis × angle, rad; Rodrigues' formula)."""
    angle = float(np.linalg.norm(vector))
    if angle < 1e-12:
        return np.eye(3)
    axis = np.asarray(vector, dtype=float) / angle
    skew = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * skew + (1.0 - np.cos(angle)) * skew @ skew


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation ``(3, 3)`` taking unit vector ``a (3,)`` to unit vector ``b (3,)`` (identity when they
    are parallel; for opposite vectors the cross product vanishes and the identity is returned too)."""
    axis = np.cross(a, b)
    sine, cosine = float(np.linalg.norm(axis)), float(np.clip(a @ b, -1.0, 1.0))
    if sine < 1e-12:
        return np.eye(3)
    return matrix_from_rotvec(axis / sine * np.arctan2(sine, cosine))


__all__ = [
    "yaw_of_quat",
    "quat_from_yaw",
    "quat_multiply",
    "quat_conjugate",
    "quat_to_rotvec",
    "quat_from_rotvec",
    "quat_to_matrix",
    "quat_from_euler_zyx",
    "euler_zyx_of_quat",
    "rotate_xy",
    "wrap_angle",
    "path_length",
    "quat_from_matrix",
    "matrix_from_rotvec",
    "rotation_between",
]
