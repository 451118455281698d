"""The quintic smoothstep (minimum-jerk blend) ``α(u) = 10u³ − 15u⁴ + 6u⁵``: the paper's tail blend (Sec. III-C)
and every fade in genhoi that must start and end with zero slope and curvature."""

from __future__ import annotations

import numpy as np


def quintic_smoothstep(u: np.ndarray | float) -> np.ndarray:
    """``α(u) = 10u³ − 15u⁴ + 6u⁵`` on ``u`` clipped to [0, 1] (α and its first two derivatives 0 at u = 0;
    α = 1 and the derivatives 0 at u = 1). Same shape as ``u``."""
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    return np.asarray(u**3 * (10.0 - 15.0 * u + 6.0 * u * u))


__all__ = ["quintic_smoothstep"]
