"""Where the handover's terminal re-solve pins the pelvis (issue 14: the floor pick-up's squat).

The re-solve (:func:`genhoi.optimize.resolve_from_state`) keeps the pelvis's x, y and yaw fixed at the key frame and
solves height, waist pitch and arms for the contacts. The walk stops with the **feet** where the reference has them
at the key frame (:meth:`~.controller.WholeBodyController._goal_offset`), and from the handover on they stay frozen;
the pelvis is then over the feet, standing. Pinning the key frame's pelvis to that *standing* pelvis
(:attr:`ResolvePin.MEASURED_PELVIS`) moves the key-frame posture by the pelvis's own shift between standing and the
key frame: for a deep squat to a box on the floor the reference's pelvis goes ~0.14 m back behind the feet, so the
re-solved squat sat 0.14 m further forward over the feet, its centre of mass ~0.11 m ahead of the support centre
(measured, ``benches/diagnose_floor_pickup.py``), and the stance's centre-of-mass task held the pelvis ~0.08 m
behind that reference: the palms closed 5–7 cm short of the box's side faces and ~3 cm high.

:attr:`ResolvePin.FEET` pins instead the reference key frame's own pelvis carried by the planar rigid motion (turn
about z, then shift) that takes the reference's feet at the key frame onto the measured (frozen) feet: the
re-solved posture keeps the pelvis where the demonstration has it relative to the feet, balanced as the
demonstrator chose it.
"""

from __future__ import annotations

import enum

import numpy as np

from ...errors import ShapeError


class ResolvePin(enum.Enum):
    """The pelvis x, y, yaw the handover's re-solve pins at the key frame (module docstring)."""

    #: the measured pelvis at the handover (standing over the frozen feet)
    MEASURED_PELVIS = "measured-pelvis"
    #: the reference key frame's pelvis relative to its feet, carried onto the measured feet
    FEET = "feet"


def feet_frame(positions: np.ndarray, rotations: np.ndarray) -> tuple[np.ndarray, float]:
    """The planar frame of two feet: ``(midpoint (2,) m, yaw rad)`` of the foot bodies' world ``positions (2, 3)``
    (m) and ``rotations (2, 3, 3)`` (world from body): the midpoint of their horizontal positions and the heading of
    the sum of their x axes (the G1's feet point along their body x)."""
    positions = np.asarray(positions, dtype=float)
    rotations = np.asarray(rotations, dtype=float)
    if positions.shape != (2, 3):
        raise ShapeError(f"positions: expected shape (2, 3), got {positions.shape}")
    if rotations.shape != (2, 3, 3):
        raise ShapeError(f"rotations: expected shape (2, 3, 3), got {rotations.shape}")
    heading = rotations[:, :2, 0].sum(axis=0)
    return positions[:, :2].mean(axis=0), float(np.arctan2(heading[1], heading[0]))


def carried_root(
    root_xy: np.ndarray,
    root_yaw: float,
    reference_feet: tuple[np.ndarray, float],
    measured_feet: tuple[np.ndarray, float],
) -> tuple[np.ndarray, float]:
    """The pelvis ``(xy (2,) m, yaw rad)`` of a reference pelvis at ``root_xy``/``root_yaw`` (world) carried by the
    planar rigid motion that takes the ``reference_feet`` frame onto the ``measured_feet`` frame (both
    :func:`feet_frame`): turned about z by the feet's yaw difference about the reference feet's midpoint, then
    moved with the midpoint."""
    (reference_mid, reference_yaw), (measured_mid, measured_yaw) = reference_feet, measured_feet
    turn = float(np.angle(np.exp(1j * (measured_yaw - reference_yaw))))
    c, s = np.cos(turn), np.sin(turn)
    relative = np.asarray(root_xy, dtype=float) - np.asarray(reference_mid, dtype=float)
    xy = np.asarray(measured_mid, dtype=float) + np.array(
        [c * relative[0] - s * relative[1], s * relative[0] + c * relative[1]]
    )
    return xy, float(np.angle(np.exp(1j * (root_yaw + turn))))


__all__ = ["ResolvePin", "carried_root", "feet_frame"]
