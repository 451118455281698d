"""The reference clock's pacing by the palms' error during the ``whole_body`` stance's reach
(:class:`ReachPacing`; moved here from :mod:`.controller`, which uses it as
:attr:`~.controller.WholeBodyController.reach`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...validation import require_band, require_in_range, require_positive


@dataclass(frozen=True)
class ReachPacing:
    """The reference clock during the stance part before the key frame (the reach): it advances
    at ``rate = clip((stop_error_m − e) / (stop_error_m − full_rate_error_m), min_rate, 1)``, ``e``
    the larger palm position error (m) from its target — so that the squeeze and lift start only
    once the palms are at the contacts (reach, then lift). After the key frame the rate is 1.

    Attributes:
        full_rate_error_m: palm error up to which the clock runs at rate 1 (m).
        stop_error_m: palm error at which the rate reaches ``min_rate`` (m).
        min_rate: the least rate (-), > 0 so that an unreachable target does not stop the clock.
    """

    full_rate_error_m: float = 0.04
    stop_error_m: float = 0.15
    min_rate: float = 0.2

    def __post_init__(self) -> None:
        require_band("full_rate_error_m", self.full_rate_error_m, "stop_error_m", self.stop_error_m)
        require_positive("min_rate", self.min_rate)
        require_in_range("min_rate", self.min_rate, 0.0, 1.0)

    def rate(self, error_m: float) -> float:
        span = self.stop_error_m - self.full_rate_error_m
        return float(np.clip((self.stop_error_m - error_m) / span, self.min_rate, 1.0))


__all__ = ["ReachPacing"]
