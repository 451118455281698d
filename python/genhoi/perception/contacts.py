"""Contact refinement on the object mesh (paper Sec. III-B).

"If the hand is visible and not occluded by the object, we refine the coarse hand position to the
nearest point on the object mesh as the target contact position. Otherwise, we cast a ray from the
camera center through the 3D hand position and use its last intersection with the object mesh as
the final contact position."

:func:`refine_contact` applies exactly these rules, plus one fallback: if the camera ray misses the
object (the coarse point was lifted badly), the nearest surface point is used and the record says
so (:attr:`RefinementRule.NEAREST_FALLBACK_RAY_MISSED`). The occluded ray is cast from the camera
centre through the coarse point and beyond it with no length limit, so its last intersection is
where it leaves the object on the far side (the side the occluded hand touches).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError, ShapeError
from ..mesh import Mesh, RaySelection
from .visibility import Visibility

__all__ = ["RefinementRule", "ContactRefinement", "refine_contact"]


class RefinementRule(enum.Enum):
    """Which rule produced a refined contact point."""

    NEAREST_SURFACE = "nearest_surface"
    """The hand is visible: the nearest surface point to the coarse point."""
    LAST_RAY_HIT = "last_ray_hit"
    """The hand is occluded: the last hit of the ray camera centre → coarse point."""
    NEAREST_FALLBACK_RAY_MISSED = "nearest_fallback_ray_missed"
    """The hand is occluded but that ray misses the object: the nearest surface point instead."""


@dataclass(frozen=True)
class ContactRefinement:
    """A contact point refined onto the object surface.

    Attributes:
        point: `(3,)` refined contact point, world frame (m).
        rule: the rule that produced it.
        triangle: index of the mesh face it lies on.
        coarse_point: `(3,)` the coarse 3D hand position it was refined from (m, world).
        displacement: distance from the coarse point to the refined point (m).
    """

    point: np.ndarray
    rule: RefinementRule
    triangle: int
    coarse_point: np.ndarray
    displacement: float


def _vector3(value, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (3,):
        raise ShapeError(f"{name}: expected (3,), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name}: contains a non-finite value")
    return array


def refine_contact(
    coarse_point,
    camera_center,
    mesh: Mesh,
    object_pose: np.ndarray | None,
    visible: bool | Visibility,
) -> ContactRefinement:
    """Refines a coarse 3D hand position onto the object mesh.

    Args:
        coarse_point: `(3,)` coarse hand position lifted from the key frame (m, world).
        camera_center: `(3,)` camera centre (m, world).
        mesh: the object mesh, in its own frame.
        object_pose: 4×4 `world_from_object` (None: the mesh is already in the world frame).
        visible: the hand's visibility (a bool or a :class:`~genhoi.perception.visibility.Visibility`).

    Returns:
        :class:`ContactRefinement` with the point and the rule used.
    """
    coarse = _vector3(coarse_point, "coarse_point")
    camera = _vector3(camera_center, "camera_center")
    is_visible = visible.visible if isinstance(visible, Visibility) else bool(visible)
    if not is_visible:
        direction = coarse - camera
        if np.linalg.norm(direction) == 0.0:
            raise InvalidInputError("coarse_point: coincides with camera_center; no ray can be cast")
        hit = mesh.cast(camera, direction, math.inf, object_pose, RaySelection.LAST)
        if hit.hit:
            point = np.asarray(hit.points)
            return ContactRefinement(
                point, RefinementRule.LAST_RAY_HIT, int(hit.triangles), coarse, float(np.linalg.norm(point - coarse))
            )
        rule = RefinementRule.NEAREST_FALLBACK_RAY_MISSED
    else:
        rule = RefinementRule.NEAREST_SURFACE
    closest = mesh.closest(coarse, object_pose)
    return ContactRefinement(np.asarray(closest.points), rule, int(closest.triangles), coarse, float(closest.distances))
