"""The carry's walk with the object held (:class:`CarryingWalk`, phase 2 of :mod:`.carry`, moved here from it): the
locomotion policy on the legs and the waist yaw/roll, the carry's arm controller on the waist pitch and the arms."""

from __future__ import annotations

import mujoco
import numpy as np

from ..bindings import SceneBindings
from ..policy import REFERENCE_JOINTS, PolicyModel
from .carry_arms import CarryArmController, Squeeze
from .grasp import read_hand_contacts
from .walk import ReferenceClock, WalkGains, WalkPhase


class CarryingWalk(WalkPhase):
    """The walk with the object held: the locomotion policy's torques on the legs and the waist yaw/roll, the
    :class:`~.carry_arms.CarryArmController`'s on the waist pitch and the arms (it reads the hand–object contacts
    of ``model`` every physics step)."""

    def __init__(
        self,
        policy: PolicyModel,
        clock: ReferenceClock,
        gains: WalkGains,
        timestep: float,
        model: mujoco.MjModel,
        arms: CarryArmController,
    ):
        super().__init__(policy, clock, gains, timestep)
        self.model, self.arms = model, arms
        #: :attr:`Squeeze.RELEASE` when the palms did not both hold the object at the switch (a failed pick-up:
        #: the arms keep their pose on every axis instead of squeezing air)
        self.squeeze = Squeeze.HOLD

    def torques(self, data: mujoco.MjData, bindings: SceneBindings, step: int) -> np.ndarray:
        torque = super().torques(data, bindings, step)
        self.upper_body_targets = data.qpos[bindings.joint_qpos[REFERENCE_JOINTS]].copy()  # the policy's own PD: off
        reading = read_hand_contacts(self.model, data, bindings.hand_bodies, bindings.object_body)
        torque[REFERENCE_JOINTS] = self.arms.torques(data, reading, self.timestep, squeeze=self.squeeze)
        return torque


__all__ = ["CarryingWalk"]
