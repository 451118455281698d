"""Walk → stance handover of ``whole_body``: when the walk has arrived (zero velocity command),
wait until both feet carry load and the pelvis is still, then ramp from the policy's PD torques
to the stance controller's.

Conditions (all at once): each foot's floor contact normal force ≥ ``min_foot_load_fraction`` of
the robot's weight, horizontal pelvis speed ≤ ``max_pelvis_speed_m_s``, held for ``settle_s``;
after ``timeout_s`` of waiting the handover happens anyway (recorded). The ramp blends
``τ = (1 − w) τ_policy + w τ_stance`` with ``w`` a smoothstep from 0 to 1 over ``ramp_s``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ...errors import InvalidInputError
from ...validation import require_non_negative, require_positive_fields

GRAVITY = 9.81


@dataclass(frozen=True)
class HandoverGains:
    """Attributes:
    min_foot_load_fraction: least normal force per foot, fraction of the robot's weight (-).
    max_pelvis_speed_m_s: largest horizontal pelvis speed (m/s).
    settle_s: how long the conditions must hold (s).
    timeout_s: longest wait after arrival before handing over anyway (s).
    ramp_s: duration of the torque ramp (s).
    """

    min_foot_load_fraction: float = 0.25
    max_pelvis_speed_m_s: float = 0.05
    settle_s: float = 0.1
    timeout_s: float = 2.5
    ramp_s: float = 0.25

    def __post_init__(self) -> None:
        require_non_negative("min_foot_load_fraction", self.min_foot_load_fraction)
        if not self.min_foot_load_fraction < 0.5:  # both feet could not carry that much at once
            raise InvalidInputError(f"min_foot_load_fraction: must be < 0.5, got {self.min_foot_load_fraction}")
        require_non_negative("settle_s", self.settle_s)
        require_positive_fields(self, ("max_pelvis_speed_m_s", "timeout_s", "ramp_s"))


def foot_loads(model: mujoco.MjModel, data: mujoco.MjData, foot_bodies: np.ndarray, floor_geom: int) -> np.ndarray:
    """``(2,)`` normal contact force (N) between each foot body and the floor geom, from
    ``mj_contactForce`` on the current contacts."""
    loads = np.zeros(len(foot_bodies))
    if data.ncon == 0:
        return loads
    force = np.zeros(6)
    geoms = data.contact.geom[: data.ncon]
    bodies = model.geom_bodyid[geoms]
    for side, foot in enumerate(foot_bodies):
        hits = np.flatnonzero(
            ((bodies[:, 0] == foot) & (geoms[:, 1] == floor_geom))
            | ((bodies[:, 1] == foot) & (geoms[:, 0] == floor_geom))
        )
        for contact in hits:
            mujoco.mj_contactForce(model, data, int(contact), force)
            loads[side] += abs(force[0])
    return loads


class HandoverDetector:
    """Decides the moment of the handover (see the module docstring).

    Args:
        gains: the thresholds.
        robot_mass_kg: robot mass (kg), for the foot-load threshold.
    """

    def __init__(self, gains: HandoverGains, robot_mass_kg: float):
        self.gains = gains
        self.min_load = gains.min_foot_load_fraction * robot_mass_kg * GRAVITY
        self.arrived_time: float | None = None
        self.settled_since: float | None = None
        self.timed_out = False

    def update(self, time_s: float, arrived: bool, loads: np.ndarray, pelvis_velocity: np.ndarray) -> bool:
        """Whether to hand over now, given the walk's arrival, the foot loads ``(2,)`` (N) and the
        pelvis linear velocity ``(3,)`` (m/s, world)."""
        if not arrived:
            return False
        if self.arrived_time is None:
            self.arrived_time = time_s
        g = self.gains
        settled = bool(np.all(loads >= self.min_load) and np.linalg.norm(pelvis_velocity[:2]) <= g.max_pelvis_speed_m_s)
        if not settled:
            self.settled_since = None
        elif self.settled_since is None:
            self.settled_since = time_s
        if self.settled_since is not None and time_s - self.settled_since >= g.settle_s - 1e-12:
            return True
        if time_s - self.arrived_time >= g.timeout_s:
            self.timed_out = True
            return True
        return False


@dataclass(frozen=True)
class TorqueRamp:
    """``w(t)``: smoothstep from 0 at ``start_s`` to 1 at ``start_s + ramp_s``."""

    start_s: float
    ramp_s: float

    def weight(self, time_s: float) -> float:
        x = float(np.clip((time_s - self.start_s) / self.ramp_s, 0.0, 1.0))
        return x * x * (3.0 - 2.0 * x)

    def blend(self, time_s: float, walk_torque: np.ndarray, stance_torque: np.ndarray) -> np.ndarray:
        w = self.weight(time_s)
        return (1.0 - w) * walk_torque + w * stance_torque


__all__ = ["HandoverDetector", "HandoverGains", "TorqueRamp", "foot_loads"]
