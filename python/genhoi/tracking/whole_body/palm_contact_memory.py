"""Whether the palms hold the object, from their recent contacts (:class:`PalmContactMemory`): the carry's switch
from the stance to the walk decides once whether its arms squeeze (:class:`~.carry_arms.Squeeze`), and MuJoCo's
palm–box contacts flicker for a physics step now and then while a squeeze holds the box (measured through the
pipeline, ``genhoi bench --tasks carry --seed 5 --task-seeds 1``: the right palm's contact absent for the one step
of the switch while both palms pressed 11–19 N on the steps around it; the arms then let go and the box fell)."""

from __future__ import annotations

import numpy as np

from ...errors import ShapeError
from ...validation import require_non_negative


class PalmContactMemory:
    """The last time (s, simulation) each [left, right] palm touched the object.

    Args:
        memory_s: a palm counts as holding for this long (s) after its last contact.
    """

    def __init__(self, memory_s: float):
        require_non_negative("memory_s", memory_s)
        self.memory_s = float(memory_s)
        #: ``(2,)`` time of each palm's last contact (s; ``-inf``: never)
        self.last_touch_s = np.full(2, -np.inf)

    def update(self, time_s: float, touching: np.ndarray) -> None:
        """Records the contacts ``touching (2,)`` (bool, [left, right]) seen at ``time_s`` (s; an earlier time than
        a palm's last touch leaves it)."""
        touching = np.asarray(touching, dtype=bool)
        if touching.shape != (2,):
            raise ShapeError(f"touching: expected (2,), got {touching.shape}")
        self.last_touch_s[touching] = np.maximum(self.last_touch_s[touching], float(time_s))

    def holding(self, time_s: float) -> bool:
        """Whether both palms touched the object within :attr:`memory_s` before ``time_s`` (s)."""
        return bool(np.all(float(time_s) - self.last_touch_s <= self.memory_s + 1e-12))


__all__ = ["PalmContactMemory"]
