"""Palm targets that hold their contacts in the object frame while the palms carry an object from
below or hook it (support and hook grasp modes, issue 11 item 4).

When both palms first touch in such a grasp, :class:`ContactLock` records each palm's pose in the
object's frame (measured: the object's pose at that instant, what a camera or the twin's tracker
gives once) and the midpoint of the reference palm targets. From then on the object's *intended*
pose is its pose at the grasp translated by the reference palms' midpoint displacement since
then (the reference's lift, the object kept level as it was taken), and each palm's target is
its recorded object-frame pose carried by that intended pose: the palms neither slide along the
surfaces as the reference's arms open and close during the lift, nor follow a tilting object.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .grasp import GraspState


class ContactLock:
    """The object-frame palm lock (module docstring); :meth:`release` forgets it."""

    def __init__(self) -> None:
        self.release()

    def release(self) -> None:
        self._object: np.ndarray | None = None  # (4, 4) object pose at the grasp, world
        self._palms: np.ndarray | None = None  # (2, 4, 4) palm poses in that object frame
        self._midpoint: np.ndarray | None = None  # (3,) reference palms' midpoint at the grasp

    @property
    def locked(self) -> bool:
        return self._object is not None

    def targets(self, data: mujoco.MjData, grasp: GraspState, sites: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """``(2, 4, 4)`` world palm targets: ``reference (2, 4, 4)`` until both palms touch, then
        the contacts locked at that step (palm contact ``sites (2,)``, the object body of
        ``grasp``) carried along the reference palms' midpoint displacement."""
        if self._object is None:
            if not bool(np.all(grasp.touching)):
                return reference
            self.lock(_pose(data.xpos[grasp.object_body], data.xmat[grasp.object_body]),
                      np.stack([_pose(data.site_xpos[s], data.site_xmat[s]) for s in sites]), reference)  # fmt: skip
        assert self._object is not None and self._palms is not None and self._midpoint is not None
        shift = reference[:, :3, 3].mean(axis=0) - self._midpoint
        carried = self._object.copy()
        carried[:3, 3] += shift
        return carried[None] @ self._palms

    def lock(self, object_pose: np.ndarray, palm_poses: np.ndarray, reference: np.ndarray) -> None:
        """Records the grasp: the object's world pose ``(4, 4)``, the palms' measured world poses
        ``(2, 4, 4)`` and the reference palm targets ``(2, 4, 4)`` of this step."""
        inverse = np.linalg.inv(object_pose)
        self._object = np.array(object_pose, dtype=float)
        self._palms = inverse[None] @ np.asarray(palm_poses, dtype=float)
        self._midpoint = np.asarray(reference, dtype=float)[:, :3, 3].mean(axis=0)


def _pose(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(rotation).reshape(3, 3)
    pose[:3, 3] = position
    return pose


__all__ = ["ContactLock"]
