"""The feet's support polygon on the ground (:class:`SupportPolygon`) and where a CoM target may lie in it.

The stance controller (:mod:`.stance`) servos the horizontal CoM of the robot (+ the carried part of the held
object) toward a target. With :attr:`~.stance_gains.ComTarget.REFERENCE` that target is the reference's own CoM,
pulled toward the support polygon's centre until it is at least a margin inside the polygon
(:meth:`SupportPolygon.clamp_toward`): a reference that leans forward to reach (its terminal problem only keeps
its CoM inside the polygon) is then tracked as it leans, instead of the robot backing its pelvis off until its CoM
is over the centre and its palms stopping short of the contacts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InvalidInputError, ShapeError


@dataclass(frozen=True)
class SupportPolygon:
    """A convex polygon in the ground plane (world x, y; m) as half-planes ``normals · p ≤ offsets``.

    Attributes:
        vertices: ``(K, 2)`` the convex hull's vertices, counter-clockwise.
        normals: ``(K, 2)`` outward unit normals of the edges ``vertices[i] → vertices[i + 1]``.
        offsets: ``(K,)`` ``normals[i] · vertices[i]`` (m).
    """

    vertices: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray

    @classmethod
    def from_points(cls, points: np.ndarray) -> SupportPolygon:
        """The convex hull of ``points (N, 2)`` or ``(N, 3)`` (z ignored; m), Andrew's monotone chain.
        Raises :class:`ShapeError` for another shape, :class:`InvalidInputError` for non-finite points or
        fewer than 3 points not on one line."""
        array = np.asarray(points, dtype=float)
        if array.ndim != 2 or array.shape[1] not in (2, 3):
            raise ShapeError(f"points: expected (N, 2) or (N, 3), got {array.shape}")
        if not np.all(np.isfinite(array)):
            raise InvalidInputError("points: must be finite")
        hull = _convex_hull(array[:, :2])
        if len(hull) < 3:
            raise InvalidInputError(f"points: their hull has {len(hull)} vertices (need ≥ 3 not on one line)")
        edges = np.roll(hull, -1, axis=0) - hull
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)  # outward of a counter-clockwise hull
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        return cls(hull, normals, np.einsum("ij,ij->i", normals, hull))

    def signed_distance(self, point: np.ndarray) -> float:
        """The largest ``normals · p − offsets`` (m): negative inside (minus the distance to the nearest edge's
        line), positive outside."""
        p = np.asarray(point, dtype=float)[:2]
        return float(np.max(self.normals @ p - self.offsets))

    def clamp_toward(self, centre: np.ndarray, point: np.ndarray, margin_m: float) -> np.ndarray:
        """``(2,)`` the point of the segment from ``centre`` to ``point`` (world xy, m) nearest ``point`` that
        lies at least ``margin_m`` inside every edge: ``point`` itself when it already does, ``centre`` when even
        it does not (a margin wider than the polygon allows)."""
        start = np.asarray(centre, dtype=float)[:2]
        direction = np.asarray(point, dtype=float)[:2] - start
        along = self.normals @ direction
        slack = self.offsets - self.normals @ start - float(margin_m)
        fraction = 1.0
        for a, s in zip(along.tolist(), slack.tolist()):
            if a > 1e-12:
                fraction = min(fraction, max(0.0, s / a))
        return start + fraction * direction


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """``(K, 2)`` counter-clockwise hull vertices of ``points (N, 2)`` (collinear points dropped)."""
    ordered = sorted({(float(x), float(y)) for x, y in points})

    def cross(o: tuple, a: tuple, b: tuple) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple] = []
    for p in ordered:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple] = []
    for p in reversed(ordered):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float).reshape(-1, 2)


__all__ = ["SupportPolygon"]
