"""How two palms share an object's weight when they carry it from below or hook it (issue 11
item 4): the forces each hand must put on the object, in static equilibrium, inside each
contact's friction cone with a margin (:func:`share_load`).

Two point contacts at ``p_l``, ``p_r`` (world, m) with inward unit normals ``n_l``, ``n_r`` (from
each palm into the object) hold an object of weight ``W`` (the force the hands must supply, N,
world, e.g. ``(0, 0, m g)``) whose centre of mass is ``c``. Equilibrium asks

    f_l + f_r = W,        (p_l − c) × f_l + (p_r − c) × f_r = 0.

With ``f_r = W − f_l`` the moment condition is ``d × f_l = −(p_r − c) × W`` with ``d = p_l − p_r``:
two independent equations for three unknowns (the moment about the line through the contacts
cannot be made by point forces; it is left to the palm patches and the arms' position servo). Its
minimum-norm solution is ``f₀ = (b × d) / |d|²`` with ``b`` the part of ``−(p_r − c) × W``
orthogonal to ``d``; every solution is ``f_l = f₀ + λ d̂``: ``λ`` is the *internal* force along
the line between the contacts (a squeeze for λ < 0, as ``d̂`` points from the right contact to
the left one). :func:`share_load` picks ``λ`` minimising the convex function

    Σ_i  K · max(0, |t_i| − μ' N_i) + K · max(0, N_min − N_i) + |f_i|² / F²,

``N_i = f_i · n_i`` the normal and ``t_i = f_i − N_i n_i`` the tangential part of hand ``i``'s force,
``μ' = μ / safety``: the least forces whose tangential parts friction carries with margin and
whose normal parts press at least ``N_min``. The 1-D convex minimum is found on a grid refined
twice (vectorised; no iteration count to tune).
"""

from __future__ import annotations

import numpy as np

from ...errors import InvalidInputError, ShapeError
from ...validation import require_positive

#: weight of the friction and minimum-normal violations against the force norm (dimensionless
#: once the norm is scaled by the load)
VIOLATION_WEIGHT = 1e3
GRID_POINTS = 41


def _forces(lambdas: np.ndarray, base: np.ndarray, axis: np.ndarray, load: np.ndarray) -> np.ndarray:
    """``(k, 2, 3)`` [left, right] forces on the object for each internal force ``λ`` in ``lambdas (k,)``."""
    left = base[None, :] + lambdas[:, None] * axis[None, :]
    return np.stack([left, load[None, :] - left], axis=1)


def _cost(forces: np.ndarray, normals: np.ndarray, friction: float, min_normal: float, scale: float) -> np.ndarray:
    normal = np.einsum("kij,ij->ki", forces, normals)
    tangential = forces - normal[..., None] * normals[None]
    slip = np.maximum(0.0, np.linalg.norm(tangential, axis=2) - friction * normal)
    press = np.maximum(0.0, min_normal - normal)
    size = np.einsum("kij,kij->k", forces, forces) / (scale * scale)
    return VIOLATION_WEIGHT * (slip.sum(axis=1) + press.sum(axis=1)) / scale + size


def share_load(
    points: np.ndarray,
    normals: np.ndarray,
    center: np.ndarray,
    load: np.ndarray,
    friction: float,
    min_normal_n: float = 0.0,
    max_internal_n: float = 200.0,
) -> np.ndarray:
    """``(2, 3)`` forces (N, world) the [left, right] hands put on the object (module docstring).

    Args:
        points: ``(2, 3)`` contact points (m, world).
        normals: ``(2, 3)`` inward unit normals (from each palm into the object), world.
        center: ``(3,)`` the object's centre of mass (m, world).
        load: ``(3,)`` total force the hands must supply (N, world; ``(0, 0, m g)`` to hold it).
        friction: usable friction coefficient ``μ / safety`` (-), > 0.
        min_normal_n: least normal force per hand (N).
        max_internal_n: the internal force searched over ``[−max_internal_n, max_internal_n]`` (N).
    """
    points = np.asarray(points, dtype=float)
    normals = np.asarray(normals, dtype=float)
    if points.shape != (2, 3) or normals.shape != (2, 3):
        raise ShapeError(f"points, normals: expected shapes (2, 3), got {points.shape}, {normals.shape}")
    center, load = np.asarray(center, dtype=float), np.asarray(load, dtype=float)
    if center.shape != (3,) or load.shape != (3,):
        raise ShapeError(f"center, load: expected shapes (3,), got {center.shape}, {load.shape}")
    require_positive("friction", friction)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    d = points[0] - points[1]
    length2 = float(d @ d)
    if length2 < 1e-8:
        raise InvalidInputError("points: the two contacts coincide")
    axis = d / np.sqrt(length2)
    b = -np.cross(points[1] - center, load)
    b -= (b @ axis) * axis
    base = np.cross(b, d) / length2
    scale = max(float(np.linalg.norm(load)), min_normal_n, 1.0)
    low, high = -float(max_internal_n), float(max_internal_n)
    for _ in range(3):
        lambdas = np.linspace(low, high, GRID_POINTS)
        cost = _cost(_forces(lambdas, base, axis, load), normals, friction, min_normal_n, scale)
        best = int(np.argmin(cost))
        step = lambdas[1] - lambdas[0]
        low, high = lambdas[best] - step, lambdas[best] + step
    return _forces(np.array([lambdas[best]]), base, axis, load)[0]


def residual_moment(points: np.ndarray, forces: np.ndarray, center: np.ndarray) -> np.ndarray:
    """``(3,)`` the moment (N·m, world) the palms must add as pure moments (their contact patches,
    through the wrists) so that the object of centre ``center (3,)`` under the point ``forces
    (2, 3)`` at ``points (2, 3)`` (and its weight at the centre) is in moment equilibrium: after
    :func:`share_load` it lies along the line through the contacts."""
    arms = np.asarray(points, dtype=float) - np.asarray(center, dtype=float)
    return -np.cross(arms, np.asarray(forces, dtype=float)).sum(axis=0)


__all__ = ["residual_moment", "share_load"]
