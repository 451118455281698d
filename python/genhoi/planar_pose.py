"""An upright object pose of ``genhoi retarget``: :class:`PlanarPose` (``X Y Z YAW``).

Moved here whole from :mod:`genhoi.motion_retarget` (which imports it back); behaviour unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError


@dataclass(frozen=True)
class PlanarPose:
    """An upright object pose: origin ``x, y, z`` (m, world) and heading ``yaw_deg`` (deg about +z)."""

    x: float
    y: float
    z: float
    yaw_deg: float

    def __post_init__(self) -> None:
        values = (self.x, self.y, self.z, self.yaw_deg)
        if not all(isinstance(v, (int, float, np.integer, np.floating)) and np.isfinite(v) for v in values):
            raise InvalidInputError(f"pose: X Y Z YAW must be finite numbers, got {values}")

    def matrix(self) -> np.ndarray:
        """``(4, 4)`` world-from-object transform."""
        yaw = np.deg2rad(self.yaw_deg)
        pose = np.eye(4)
        pose[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
        pose[:3, 3] = (self.x, self.y, self.z)
        return pose

    @classmethod
    def from_matrix(cls, pose: np.ndarray) -> PlanarPose:
        """The position and heading of a ``(4, 4)`` pose (its roll and pitch are dropped)."""
        pose = np.asarray(pose, dtype=float)
        x, y, z = (float(value) for value in pose[:3, 3])
        return cls(x, y, z, float(np.rad2deg(np.arctan2(pose[1, 0], pose[0, 0]))))


__all__ = ["PlanarPose"]
