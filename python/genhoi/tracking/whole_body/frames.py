"""Batched frame quantities of the stance step: Jacobians of points fixed in bodies from the
bodies' own Jacobians (one set of matrix products instead of one ``mj_jac`` call per point) and
world-frame rotation errors of several frame pairs in one call of the Rust core
(``genhoi_core::so3::rotation_errors_into``).

Conventions: Jacobians are world-frame, rows ``[linear (3); angular (3)]``, MuJoCo's
(``mj_jacBody``: the linear rows at the body frame's origin ``xpos``); rotation matrices are
row-major ``(3, 3)``, body → world.
"""

from __future__ import annotations

import numpy as np

from ... import _core
from ...errors import ShapeError


def skew_matrices(vectors: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` matrices ``[v]×`` (``[v]× w = v × w``) of ``(..., 3)`` vectors."""
    vectors = np.asarray(vectors, dtype=float)
    if vectors.shape[-1:] != (3,):
        raise ShapeError(f"vectors: expected shape (..., 3), got {vectors.shape}")
    out = np.zeros(vectors.shape + (3,))
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    out[..., 0, 1], out[..., 0, 2] = -z, y
    out[..., 1, 0], out[..., 1, 2] = z, -x
    out[..., 2, 0], out[..., 2, 1] = -y, x
    return out


class PointJacobians:
    """World-frame linear Jacobians of points fixed in ``b`` bodies, ``p`` points per body:
    ``J_point = J_p − [R c]× J_r = J_p − R [c]× Rᵀ J_r`` (``c`` the point in the body frame, m;
    ``J_p``, ``J_r`` the body's linear Jacobian at its origin and its angular Jacobian, ``R`` its
    rotation): what ``mj_jac(m, d, jacp, None, R c + xpos, body)`` returns, for all points at once.

    Args:
        local_points: ``(b, p, 3)`` points in each body's frame (m).
    """

    def __init__(self, local_points: np.ndarray):
        points = np.asarray(local_points, dtype=float)
        if points.ndim != 3 or points.shape[-1] != 3:
            raise ShapeError(f"local_points: expected shape (b, p, 3), got {points.shape}")
        self.bodies, self.points = points.shape[:2]
        #: ``(b, 3 p, 3)``: the stacked ``[c]×`` of each body's points
        self._skew = skew_matrices(points).reshape(self.bodies, 3 * self.points, 3)

    def compute(self, linear: np.ndarray, angular: np.ndarray, rotation: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Writes ``(b, p, 3, n)`` point Jacobians into ``out`` and returns it.

        Args:
            linear, angular: ``(b, 3, n)`` the bodies' Jacobians (``mj_jacBody``).
            rotation: ``(b, 3, 3)`` the bodies' rotations (``xmat``).
            out: ``(b, p, 3, n)`` buffer.
        """
        b, n = self.bodies, linear.shape[-1]
        if out.shape != (b, self.points, 3, n) or angular.shape != (b, 3, n) or rotation.shape != (b, 3, 3):
            raise ShapeError(
                f"PointJacobians.compute: expected linear/angular ({b}, 3, n), rotation ({b}, 3, 3), out "
                f"({b}, {self.points}, 3, n); got {linear.shape}, {angular.shape}, {rotation.shape}, {out.shape}"
            )
        body_frame = rotation.transpose(0, 2, 1) @ angular  # Rᵀ J_r: (b, 3, n)
        rotated = (self._skew @ body_frame).reshape(b, self.points, 3, n)  # [c]× Rᵀ J_r
        np.subtract(linear[:, None], rotation[:, None] @ rotated, out=out)
        return out


def rotation_errors(targets: np.ndarray, currents: np.ndarray) -> np.ndarray:
    """``(k, 3)`` world-frame rotation vectors ``Log(targets[i] · currents[i]ᵀ)`` (rad) of
    ``(k, 3, 3)`` rotation matrices: what turns each current frame into its target; the same as
    MuJoCo's ``mju_mat2Quat`` + ``mju_quat2Vel(…, 1)`` of the product, angle in ``[0, π]``.

    Raises:
        ShapeError: the shapes differ from ``(k, 3, 3)``.
        NonFiniteError: a NaN/∞ entry.
    """
    return _core.rotation_errors(targets, currents)


__all__ = ["PointJacobians", "rotation_errors", "skew_matrices"]
