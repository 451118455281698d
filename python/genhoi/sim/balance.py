"""Static balance of a demonstrator posture: where the robot's centre of mass is over its feet.

The demonstration is kinematic, so nothing stops it from holding a posture whose centre of mass is over the toes
(a deep squat reaching 0.45 m ahead for a box on the floor): a robot that tracks it with its torques must then
lean back and its palms fall short of the contacts. :class:`SupportBalance` measures, on the scene's MuJoCo model,
the horizontal offset of the centre of mass (robot, plus an object whose weight the hands carry) from the centre
of the support — the mean of the feet's corner points, as the ``whole_body`` stance controller defines it
(:func:`genhoi.tracking.whole_body.stance.foot_geometry`) — so that the grasp-posture search can prefer a posture
the robot can actually hold.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..robot import Robot

#: A posture is balanced when its centre of mass is within this horizontal distance (m) of the support centre
#: (the G1's foot is ≈ 0.19 m long: a quarter of it).
BALANCE_MARGIN = 0.045


class SupportBalance:
    """Centre of mass against the support centre on a compiled scene ``model`` (robot qpos at ``0:36``)."""

    def __init__(self, model: mujoco.MjModel, robot: Robot):
        from ..tracking.whole_body.stance import foot_geometry

        self.model = model
        self.data = mujoco.MjData(model)
        self.robot = robot
        self.feet = foot_geometry(model, robot.spec)
        self.root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.spec.root_link)
        self.robot_mass = float(model.body_subtreemass[self.root])

    def offset(
        self, qpos: np.ndarray, carried_mass_kg: float = 0.0, carried_at: np.ndarray | None = None
    ) -> np.ndarray:
        """``(2,)`` world horizontal offset (m) of the centre of mass from the support centre for the robot
        configuration ``qpos (36,)`` (root quaternion wxyz), with ``carried_mass_kg`` (kg) held at the world point
        ``carried_at (3,)`` (its weight on the hands) counted in."""
        from ..scene import set_robot_qpos

        set_robot_qpos(self.model, self.data, qpos, self.robot.spec)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        com = self.data.subtree_com[self.root, :2].copy()
        if carried_mass_kg > 0 and carried_at is not None:
            total = self.robot_mass + carried_mass_kg
            com = (self.robot_mass * com + carried_mass_kg * np.asarray(carried_at, dtype=float)[:2]) / total
        return com - self.support_center()

    def support_center(self) -> np.ndarray:
        """``(2,)`` world horizontal centre of the feet's corner points (m) of the last :meth:`offset` posture."""
        bodies = self.feet.bodies
        rotations = self.data.xmat[bodies].reshape(2, 3, 3)
        corners = np.einsum("fij,fkj->fki", rotations, self.feet.corners) + self.data.xpos[bodies][:, None]
        return corners.reshape(-1, 3).mean(axis=0)[:2]


__all__ = ["BALANCE_MARGIN", "SupportBalance"]
