"""Side-face palms approach their contacts along the contact normal (issue 11: the chair at 1.5 and
1.75 m).

A palm meant to press a side face (a vertical one: its inward normal less than
:data:`~.grasp.LIFTING_NORMAL_Z` up or down) comes to it over the reference's own path, and that
path passes the face's leading edge only a few cm outside the face's plane: the backrest of the
chair at 1.75 m (left palm 1.6 cm outside the backrest's outer face as it passed the front edge;
the palm tracked 2–5 cm behind its target) was caught by the fingers on its front edge, pushed
0.2–0.5 m and tipped over. :class:`ApproachClearance` shifts such a palm's targets before the key
frame outward along its contact's normal by ``standoff_m`` and takes the shift back over the last
``closing_s`` before the key frame (a quintic): the palm passes the edge ``standoff_m`` further out
and closes onto the face along its normal, the usual pre-grasp approach. Palms that hook under an
edge or carry from below keep their path (their tuck under the edge or the surface is the grasp's,
:mod:`.contact_lock`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...blend import quintic_smoothstep
from ...errors import ShapeError
from ...validation import require_non_negative, require_positive
from .grasp import LIFTING_NORMAL_Z


@dataclass(frozen=True)
class ApproachClearance:
    """Attributes:
    standoff_m: outward shift of a side-face palm's targets along its contact normal before the
        closing (m); 0 turns the clearance off.
    closing_s: the shift fades to zero over this reference time before the key frame (s).
    """

    standoff_m: float = 0.04
    closing_s: float = 0.5

    def __post_init__(self) -> None:
        require_non_negative("standoff_m", self.standoff_m)
        require_positive("closing_s", self.closing_s)

    def offsets(
        self, reference_s: np.ndarray, elapsed_s: np.ndarray, key_frame_s: float, inward_normals: np.ndarray,
        ramp_s: float,
    ) -> np.ndarray:  # fmt: skip
        """``(N, 2, 3)`` world offsets (m) of the [left, right] palm targets at reference times
        ``reference_s (N,)`` (s), ``elapsed_s (N,)`` (s) after the handover: ``standoff_m`` along
        each side-face palm's outward normal (``−inward_normals (2, 3)``, world), faded in by a
        quintic over ``ramp_s`` (s) after the handover (no jump of the targets) and out over the
        ``closing_s`` before ``key_frame_s`` (s); zero from the key frame on and for palms whose
        inward normal is at least :data:`~.grasp.LIFTING_NORMAL_Z` up or down."""
        times = np.asarray(reference_s, dtype=float)
        elapsed = np.asarray(elapsed_s, dtype=float)
        normals = np.asarray(inward_normals, dtype=float)
        if normals.shape != (2, 3):
            raise ShapeError(f"inward_normals: expected shape (2, 3), got {normals.shape}")
        if times.ndim != 1 or elapsed.shape != times.shape:
            raise ShapeError(f"reference_s, elapsed_s: expected equal (N,) shapes, got {times.shape}, {elapsed.shape}")
        require_positive("ramp_s", ramp_s)
        unit = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        side = np.abs(unit[:, 2]) < LIFTING_NORMAL_Z
        outward = -unit * side[:, None]
        weight = quintic_smoothstep((key_frame_s - times) / self.closing_s) * quintic_smoothstep(elapsed / ramp_s)
        return self.standoff_m * weight[:, None, None] * outward[None]


__all__ = ["ApproachClearance"]
