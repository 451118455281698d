"""What a controller may know about the manipulation task beyond the reference trajectory:
:class:`TrackingTask` (filled by the pipeline from the constraints and the object's digital twin)
and the :class:`ResolveRequest` for the online terminal re-solve at the walk → stance handover."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InvalidInputError
from ..validation import require_finite_array, require_non_negative, require_positive


class ResolvePolicy(enum.Enum):
    """Whether ``whole_body`` re-solves the terminal state at the handover (issue 11 item 5)."""

    ON = "on"
    OFF = "off"


@dataclass(frozen=True)
class ResolveRequest:
    """What the re-solve at the handover needs (:func:`genhoi.optimize.resolve_from_state`).

    Attributes:
        robot: the :class:`genhoi.Robot` of the solve.
        targets: ``(2, 4, 4)`` world hand target poses [left, right] of the terminal solve (the
            extracted contacts, as passed to ``solve_terminal``).
        params: the :class:`genhoi.optimize.TerminalParams` of the original solve.
        blend_s: duration of the quintic re-blend from the measured state (s, ≥ 0.5 s).
    """

    robot: Any
    targets: np.ndarray
    params: Any
    blend_s: float = 0.5

    def __post_init__(self) -> None:
        targets = require_finite_array("targets", self.targets, (2, 4, 4))
        require_positive("blend_s", self.blend_s)
        object.__setattr__(self, "targets", targets)


@dataclass(frozen=True)
class TrackingTask:
    """The task facts of one run.

    Attributes:
        key_frame: reference frame (trajectory frames) of the first hand–object contact.
        contact_targets: ``(2, 4, 4)`` world palm-contact poses [left, right] at the key frame
            (the un-biased surface contacts; the trajectory already carries the inward bias).
        object_mass_kg: mass of the object (kg), from its digital twin.
        object_friction: hand–object friction coefficient assumed for the grasp force (-).
        resolve: what the re-solve at the handover needs, or ``None`` (no re-solve possible).
    """

    key_frame: int
    contact_targets: np.ndarray
    object_mass_kg: float
    object_friction: float
    resolve: ResolveRequest | None = None

    def __post_init__(self) -> None:
        if int(self.key_frame) < 0:
            raise InvalidInputError(f"key_frame: must be >= 0, got {self.key_frame}")
        targets = require_finite_array("contact_targets", self.contact_targets, (2, 4, 4))
        require_non_negative("object_mass_kg", self.object_mass_kg)
        require_positive("object_friction", self.object_friction)
        object.__setattr__(self, "key_frame", int(self.key_frame))
        object.__setattr__(self, "contact_targets", targets)


__all__ = ["ResolvePolicy", "ResolveRequest", "TrackingTask"]
