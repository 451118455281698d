"""Palm targets kept out of the robot's own hips and thighs during the reach (issue 15, the azimuth sweep's table).

The reach's palm targets follow the reference's world path up to the key frame, and that path is not
collision-checked against the robot's own body: in the azimuth sweep's table video (``genhoi bench --objects
table --seed 2000 --no-table2 --no-table4 --azimuths 30``) the recovered left palm swings to 0.18 m behind the
pelvis and 0.03 m from its midline, 0.1 m below it — inside the left hip. The robot's left wrist then caught on
its own ``left_hip_roll_link`` and pelvis for 2 s (5.7–7.7 s), the palm reached the table top 7–11 cm low
and the table tipped on its far legs (0/21 over the seven azimuths). :class:`BodyClearance` moves such a target
sideways, out of a box around the hips and thighs in the measured pelvis's heading frame: a target less than
``half_width_m`` from the pelvis's sagittal plane, less than ``front_m`` ahead of the pelvis and less than
``top_m`` above it goes to ``half_width_m`` on its own side (left palm +y, right palm −y), the arm's hanging
side; over ``ramp_m`` beyond ``front_m`` and ``top_m`` that sideways shift is scaled down linearly to zero (no
jump of the targets where the box ends). Targets outside the box and its ramps are unchanged.

The box acts on a palm only once that palm's target path has crossed the pelvis's frontal plane inside it
(:meth:`BodyClearance.engagement`, latched by the caller over the reach): a path that goes behind the pelvis has to
come forward past the hip and thigh (the sweep's table at 30° and Table II's table at 1.75 m: every palm of every
trial goes 0.04–0.2 m behind the pelvis and comes within 0.03–0.08 m of its midline), while a palm reaching forward
from its hanging pose beside the thigh has nothing to pass. Table IV's chair at 1 m (one 1.5 m video re-targeted,
``genhoi bench --no-table2 --objects chair --seed 1000 --distances 1.5 --table4-distances 1 --table4-methods full
--table4-trials 10``): the right palm's target stays 0.10–0.14 m ahead of the pelvis, 0.12–0.15 m out, and the box
moved it 2–4 cm outward during the handover's fade in 7 of 10 trials; trials 6 and 7 then lost their hook in the
lift (7/10; 9/10 with the box off, trial 5 failing either way with no shift at all). Engaged only behind the frontal
plane the chair's trials are untouched.

The default half width, 0.15 m, is about the G1's hip links' lateral reach at the standing pose (a 2 cm sphere
0.05 m ahead of the pelvis, 0.1 m below it, clears them from 0.175 m out, 0.05 m behind from 0.075 m; MuJoCo's
``mj_geomDistance``) and just inside the arms' hanging width (palms ~0.17 m out): 0.17 m also moved the Table II
chair's 1.0 m right palm 1 cm outward on its way and lost that cell's hook (3/3 → 0/3,
``genhoi bench --objects chair --distances 1 --seed 1000 --trials 3 --methods full --no-table4``); 0.15 m leaves it
untouched (3/3) and lifts the sweep's table as 0.17 m does (21/21).

Measured (``genhoi bench --objects box,chair,table,cylinder --distances 1,1.25,1.5,1.75,2 --trials 3 --methods full
--no-table4 --azimuths 0,30,60,90,120,150,180 --workers 1``, default image size): the azimuth sweep 59/84 → 79/84
(table 1/21 → 21/21; box 17/21, chair 20/21, cylinder 21/21 as before), Table II 59/60 as before, 0 falls in
either. With the engagement (main 0833793 + it, same commands; Table IV ``--no-table2 --objects chair --seed 1000
--distances 1.5 --table4-methods full --table4-trials 10``): Table IV's chair 10, 7, 10, 10, 9 → 10, 9, 10, 10, 9 at
0.5, 1, 2, 2.5, 3 m; Table II 59/60 (table 1.75 m 2/3 as before); the sweep (``--distances 1.5 --seed 0``) 82/84 →
83/84 (table 21/21, chair 0° 2/3), 0 falls. Again with main 8d812d6's portable proxsuite build: chair 1 m 7/10 →
9/10, the row, Table II and the sweep's table as above.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...blend import quintic_smoothstep
from ...errors import ShapeError
from ...validation import require_non_negative_fields, require_positive

#: the side of each palm in the pelvis frame: [left +y, right −y]
PALM_SIDES = np.array([1.0, -1.0])


@dataclass(frozen=True)
class BodyClearance:
    """The box around the hips and thighs that the reach's palm targets stay out of (pelvis heading frame:
    x forward, y left, z up, origin at the pelvis; m). ``half_width_m`` 0 turns it off.

    Attributes:
        half_width_m: the least lateral distance of a palm target from the pelvis's sagittal plane inside the box.
        front_m: the box's front, ahead of the pelvis (the squat's knees come ~0.25 m forward).
        top_m: the box's top, above the pelvis.
        ramp_m: over this distance beyond ``front_m`` and ``top_m`` the sideways shift is scaled down to zero.
        closing_s: the shift fades out (a quintic) over this reference time before the key frame (s), so that the
            targets reach the key frame's contacts without a jump.
        engage_m: a palm's engagement (:meth:`engagement`) rises linearly from 0 for a target this far ahead of
            the pelvis's frontal plane to 1 at the plane and behind it.
    """

    half_width_m: float = 0.15
    front_m: float = 0.25
    top_m: float = 0.05
    ramp_m: float = 0.10
    closing_s: float = 0.5
    engage_m: float = 0.05

    def __post_init__(self) -> None:
        require_non_negative_fields(self, ("half_width_m", "front_m", "top_m"))
        require_positive("ramp_m", self.ramp_m)
        require_positive("closing_s", self.closing_s)
        require_positive("engage_m", self.engage_m)

    def engagement(self, positions: np.ndarray, pelvis: np.ndarray, yaw: float) -> np.ndarray:
        """``(2,)`` in [0, 1]: how far the [left, right] palm targets ``positions (2, 3)`` (world, m) have crossed
        the frontal plane of the pelvis at ``pelvis (3,)`` (world, m) heading ``yaw`` (rad) inside the box:
        ``clip((engage_m − x) / engage_m, 0, 1)`` (``x`` the target's distance ahead of the pelvis) for a target
        closer than ``half_width_m`` to the sagittal plane on its own side and below ``top_m + ramp_m`` (times the
        top ramp), else 0. The caller keeps each palm's running maximum over the reach and passes it to
        :meth:`apply` as ``engaged``."""
        forward, lateral, height = self._heading_frame(positions, pelvis, yaw)
        crossed = np.clip((self.engage_m - forward) / self.engage_m, 0.0, 1.0)
        below = np.clip((self.top_m + self.ramp_m - height) / self.ramp_m, 0.0, 1.0)
        return crossed * below * (PALM_SIDES * lateral < self.half_width_m)

    def apply(
        self,
        positions: np.ndarray,
        pelvis: np.ndarray,
        yaw: float,
        to_key_frame_s: float = np.inf,
        engaged: np.ndarray | None = None,
    ) -> np.ndarray:
        """``(2, 3)`` the [left, right] palm target positions ``positions (2, 3)`` (world, m) moved out of the box
        of the pelvis at ``pelvis (3,)`` (world, m) heading ``yaw`` (rad, about world +z): each moves sideways by
        ``w · max(0, half_width_m − side · y)`` (``y`` its lateral offset, ``side`` +1 left / −1 right), ``w`` the
        product of the two ramps (1 inside the box, 0 beyond ``front_m + ramp_m`` or ``top_m + ramp_m``) and of the
        closing quintic of ``to_key_frame_s`` (s to the key frame on the reference clock; 0 at and after it, 1 from
        ``closing_s`` before it) and of each palm's ``engaged (2,)`` in [0, 1] (its latched :meth:`engagement`;
        default 1, both engaged)."""
        points = np.asarray(positions, dtype=float)
        weights = np.ones(2) if engaged is None else np.asarray(engaged, dtype=float)
        if weights.shape != (2,):
            raise ShapeError(f"engaged: expected shape (2,), got {weights.shape}")
        fade = float(quintic_smoothstep(float(to_key_frame_s) / self.closing_s))
        forward, lateral, height = self._heading_frame(points, pelvis, yaw)
        if self.half_width_m == 0.0 or fade == 0.0 or not weights.any():
            return points.copy()
        inside = np.clip((self.front_m + self.ramp_m - forward) / self.ramp_m, 0.0, 1.0)
        inside *= np.clip((self.top_m + self.ramp_m - height) / self.ramp_m, 0.0, 1.0) * fade * weights
        shift = PALM_SIDES * inside * np.maximum(0.0, self.half_width_m - PALM_SIDES * lateral)
        cos, sin = np.cos(yaw), np.sin(yaw)
        out = points.copy()
        out[:, 0] -= sin * shift
        out[:, 1] += cos * shift
        return out

    @staticmethod
    def _heading_frame(positions: np.ndarray, pelvis: np.ndarray, yaw: float) -> tuple[np.ndarray, ...]:
        """``(2,)`` each: the forward, lateral (left +) and vertical offsets (m) of ``positions (2, 3)`` from
        ``pelvis (3,)`` in its heading frame (``yaw`` rad about world +z)."""
        points = np.asarray(positions, dtype=float)
        origin = np.asarray(pelvis, dtype=float)
        if points.shape != (2, 3):
            raise ShapeError(f"positions: expected shape (2, 3), got {points.shape}")
        if origin.shape != (3,):
            raise ShapeError(f"pelvis: expected shape (3,), got {origin.shape}")
        offset = points - origin
        cos, sin = np.cos(yaw), np.sin(yaw)
        return cos * offset[:, 0] + sin * offset[:, 1], -sin * offset[:, 0] + cos * offset[:, 1], offset[:, 2]


__all__ = ["BodyClearance", "PALM_SIDES"]
