"""Palm targets that hold their contacts in the object frame while the palms carry an object from
below or hook it (support and hook grasp modes, issue 11 item 4).

When both palms first touch in such a grasp, :class:`ContactLock` records each palm's pose in the
object's frame (measured: the object's pose at that instant, what a camera or the twin's tracker
gives once) and the midpoint of the reference palm targets. From then on the object's *intended*
pose is its pose at the grasp translated by the reference palms' midpoint displacement since
then (the reference's lift, the object kept level as it was taken), and each palm's target is
its recorded object-frame pose carried by that intended pose: the palms neither slide along the
surfaces as the reference's arms open and close during the lift, nor follow a tilting object.
The lift (the displacement's upward part) waits until the palms carry (a hooking palm under its
edge, :attr:`~.grasp.GraspForceRegulator.carrying`), then catches up at :data:`LIFT_RATE_M_S`
(and sinks back at that rate when they stop carrying, to tuck under again): palms that rose with
the reference while a hook only pressed the edge's side face slid over it. A hooking palm that
presses its edge's side face or lower corner (:attr:`~.grasp.GraspForceRegulator.beside_edge`)
slides its target down (:data:`SLIDE_RATE_M_S`, at most :data:`MAX_SLIDE_M`) until it passes under
the edge, then takes the slide back (:data:`SLIDE_RETURN_RATE_M_S`): measured on the Table IV chair
(one 1.5 m video re-targeted to 2–3 m), the locked hook palm stayed 1 cm up the seat's 3 cm side
face, never under, and the lift never came; with the slide (``genhoi bench --objects chair
--distances 1.5 --trials 1 --methods full --table4-distances 0.5,1,2,2.5,3 --table4-trials 5``)
4/5, 5/5, 5/5, 5/5, 3/5 at 0.5, 1, 2, 2.5, 3 m (before: 5/5, 5/5, 0/5, 0/5, 0/5). The withheld lift
and the slide act in the hook mode only (the stance controller).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .grasp import LIFTING_NORMAL_Z, SUPPORT_NORMAL_Z, GraspState

#: hooking palms' target offsets (m): down, and under the edge (:func:`hook_tuck`)
TUCK_DOWN_M = 0.015
TUCK_UNDER_M = 0.02
#: fastest rise (m/s) of the palm targets toward the reference's lift once the palms carry
LIFT_RATE_M_S = 0.2
#: a hooking palm pressing its edge's side face slides its target down at this rate (m/s) ...
SLIDE_RATE_M_S = 0.05
#: ... by at most this much below its tuck (m) ...
MAX_SLIDE_M = 0.04
#: ... and in under the edge (along the tuck's horizontal direction) by this much per metre down (-) ...
SLIDE_IN_PER_DOWN = 0.5
#: ... and takes the slide back at this rate (m/s) while not beside the edge (under it, or not touching:
#: the palm rises against the underside); slower than the slide, so that a contact flickering open
#: beside the edge still slides down
SLIDE_RETURN_RATE_M_S = 0.02


class ContactLock:
    """The object-frame palm lock (module docstring); :meth:`release` forgets it."""

    def __init__(self) -> None:
        self.release()

    def release(self) -> None:
        self._object: np.ndarray | None = None  # (4, 4) object pose at the grasp, world
        self._palms: np.ndarray | None = None  # (2, 4, 4) palm poses in that object frame
        self._midpoint: np.ndarray | None = None  # (3,) reference palms' midpoint at the grasp
        self._tuck = np.zeros((2, 3))  # (2, 3) world offsets of hooking palms (m)
        self._lift = 0.0  # (m) vertical part of the reference's lift applied to the targets so far
        self._slide = np.zeros(2)  # (m) how far each hooking palm's target slid down beside its edge

    @property
    def locked(self) -> bool:
        return self._object is not None

    def targets(
        self,
        data: mujoco.MjData,
        grasp: GraspState,
        sites: np.ndarray,
        reference: np.ndarray,
        carrying: bool = True,
        dt: float = 0.0,
        beside_edge: np.ndarray | None = None,
    ) -> np.ndarray:
        """``(2, 4, 4)`` world palm targets: ``reference (2, 4, 4)`` until both palms touch, then
        the contacts locked at that step (palm contact ``sites (2,)``, the object body of
        ``grasp``) carried along the reference palms' midpoint displacement. While ``carrying`` is
        false (a palm not yet on the face it must carry by, or slid off it) the displacement's
        upward part is withheld, and one already applied sinks back toward the grasp height; once
        carrying it is caught up; both at no more than :data:`LIFT_RATE_M_S` (``dt`` s per call;
        ``dt = 0`` applies the rise at once). A hooking palm flagged in ``beside_edge (2,)`` (it presses
        its edge's side face or lower corner, not the underside) slides its target down at
        :data:`SLIDE_RATE_M_S`, at most :data:`MAX_SLIDE_M`, until it passes under the edge (its tuck
        then takes it in under the edge), and the slide is taken back at :data:`SLIDE_RETURN_RATE_M_S`
        while it is not beside the edge (under it, or off it: the palm rises against the underside)."""
        if self._object is None:
            if not bool(np.all(grasp.touching)):
                return reference
            self.lock(_pose(data.xpos[grasp.object_body], data.xmat[grasp.object_body]),
                      np.stack([_pose(data.site_xpos[s], data.site_xmat[s]) for s in sites]), reference,
                      grasp.inward_normals)  # fmt: skip
        assert self._object is not None and self._palms is not None and self._midpoint is not None
        shift = reference[:, :3, 3].mean(axis=0) - self._midpoint
        goal = float(shift[2]) if carrying else min(float(shift[2]), 0.0)
        if dt <= 0:
            self._lift = goal if carrying else min(self._lift, goal)
        else:
            step = LIFT_RATE_M_S * dt
            self._lift = min(max(goal, self._lift - step), self._lift + step)
        shift[2] = self._lift
        carried = self._object.copy()
        carried[:3, 3] += shift
        targets = carried[None] @ self._palms
        if beside_edge is not None and dt > 0:
            beside = np.asarray(beside_edge, dtype=bool)
            slid = np.minimum(self._slide + SLIDE_RATE_M_S * dt, MAX_SLIDE_M)
            back = np.maximum(self._slide - SLIDE_RETURN_RATE_M_S * dt, 0.0)
            self._slide = np.where(beside, slid, back)
        targets[:, :3, 3] += self._tuck
        # down, and in under the edge by SLIDE_IN_PER_DOWN of that: the palm keeps pressing the side face
        # as it slides and goes in under the edge once past it
        inward = self._tuck * np.array([1.0, 1.0, 0.0])
        inward /= np.maximum(np.linalg.norm(inward, axis=1, keepdims=True), 1e-12)
        targets[:, :3, 3] += self._slide[:, None] * (SLIDE_IN_PER_DOWN * inward - np.array([0.0, 0.0, 1.0]))
        return targets

    def lock(
        self,
        object_pose: np.ndarray,
        palm_poses: np.ndarray,
        reference: np.ndarray,
        inward_normals: np.ndarray | None = None,
    ) -> None:
        """Records the grasp: the object's world pose ``(4, 4)``, the palms' measured world poses
        ``(2, 4, 4)`` and the reference palm targets ``(2, 4, 4)`` of this step; with the contacts'
        ``inward_normals (2, 3)`` (world) the hooking palms' tuck (:func:`hook_tuck`), else none."""
        self._tuck = np.zeros((2, 3)) if inward_normals is None else hook_tuck(inward_normals)
        inverse = np.linalg.inv(object_pose)
        self._object = np.array(object_pose, dtype=float)
        self._palms = inverse[None] @ np.asarray(palm_poses, dtype=float)
        self._midpoint = np.asarray(reference, dtype=float)[:, :3, 3].mean(axis=0)
        self._lift = 0.0
        self._slide = np.zeros(2)


def hook_tuck(inward_normals: np.ndarray, down_m: float = TUCK_DOWN_M, under_m: float = TUCK_UNDER_M) -> np.ndarray:
    """``(2, 3)`` target offsets (m, world) of palms that hook under an edge (an inward normal
    between :data:`~.grasp.LIFTING_NORMAL_Z` and :data:`~.grasp.SUPPORT_NORMAL_Z` upward): ``down_m``
    down and ``under_m`` along the normal's horizontal part, so that a palm that lands on the
    edge's corner or side face goes under the edge instead of being pushed up over it; zero for
    the other palms."""
    normals = np.asarray(inward_normals, dtype=float)
    offsets = np.zeros((2, 3))
    for side in range(2):
        normal = normals[side] / np.linalg.norm(normals[side])
        if LIFTING_NORMAL_Z <= normal[2] < SUPPORT_NORMAL_Z:
            horizontal = np.array([normal[0], normal[1], 0.0])
            offsets[side] = under_m * horizontal / max(float(np.linalg.norm(horizontal)), 1e-9)
            offsets[side, 2] -= down_m
    return offsets


def _pose(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(rotation).reshape(3, 3)
    pose[:3, 3] = position
    return pose


__all__ = ["ContactLock", "hook_tuck"]
