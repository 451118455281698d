"""The stance controller's support feet: which bodies stand on the floor, their corner contact
points (foot frame, m) and the feet–floor friction of the model (:func:`foot_geometry`)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ...errors import InvalidInputError
from ...robot import RobotSpec

CORNERS_PER_FOOT = 4


def inscribed_pyramid_factor(model: mujoco.MjModel) -> float:
    """The QP's friction pyramid ``|f_x|, |f_y| ≤ k μ f_z`` (world axes) that lies inside the
    friction cone MuJoCo actually enforces, whatever the orientation of MuJoCo's contact tangent
    frame: with an elliptic cone (``opt.cone = elliptic``) the circle ``|f_t| ≤ μ f_z``, k = 1/√2;
    with MuJoCo's default pyramidal cone the diamond ``|f_1| + |f_2| ≤ μ f_z`` in its own tangent
    axes, whose inscribed circle has radius μ/√2, k = 1/2. (With k = 1/√2 and a pyramidal cone
    the square's corner, aligned with MuJoCo's tangent axes, has ``|f_1| + |f_2| = 2 k μ f_z = √2 μ f_z``
    > μ f_z at full use: the QP could plan corner forces MuJoCo cannot transmit.)"""
    if int(model.opt.cone) == int(mujoco.mjtCone.mjCONE_ELLIPTIC):
        return float(1.0 / np.sqrt(2.0))
    return 0.5


@dataclass(frozen=True)
class FootGeometry:
    """The support feet.

    Attributes:
        bodies: ``(2,)`` body ids of the [left, right] feet (their geoms touch the floor).
        corners: ``(2, 4, 3)`` contact points in each foot body's frame (m).
        friction: the smallest feet–floor sliding friction of the model's contact pairs.
    """

    bodies: np.ndarray
    corners: np.ndarray
    friction: float


def foot_geometry(model: mujoco.MjModel, spec: RobotSpec) -> FootGeometry:
    """Finds the feet (bodies whose geoms have explicit contact pairs with ``spec.floor_geom``,
    or, without pairs, the bodies named ``left/right_ankle_roll_link``) and their corner points:
    per foot the extreme capsule end points in the four diagonal directions ``(±x, ±y)`` of the
    foot frame, at the capsules' bottom."""
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, spec.floor_geom)
    bodies: list[int] = []
    frictions: list[float] = []
    if floor >= 0 and model.npair:
        for pair in range(model.npair):
            g1, g2 = int(model.pair_geom1[pair]), int(model.pair_geom2[pair])
            if floor not in (g1, g2):
                continue
            other = g2 if g1 == floor else g1
            body = int(model.geom_bodyid[other])
            if body not in bodies:
                bodies.append(body)
            frictions.append(float(model.pair_friction[pair, 0]))
    if not bodies:
        for name in ("left_ankle_roll_link", "right_ankle_roll_link"):
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            if body >= 0:
                bodies.append(body)
        frictions = [float(model.geom_friction[floor, 0])] if floor >= 0 else [1.0]
    if len(bodies) != 2:
        raise InvalidInputError(f"model: expected 2 feet in contact with '{spec.floor_geom}', found {len(bodies)}")
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in bodies]
    if "right" in names[0] and "left" in names[1]:
        bodies.reverse()
    corners = np.zeros((2, CORNERS_PER_FOOT, 3))
    directions = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]])
    for side, body in enumerate(bodies):
        points: list[np.ndarray] = []
        bottoms: list[float] = []
        for geom in np.flatnonzero(model.geom_bodyid == body):
            if not (model.geom_contype[geom] or model.geom_conaffinity[geom]):
                continue
            rotation = np.zeros(9)
            mujoco.mju_quat2Mat(rotation, model.geom_quat[geom])
            axis = rotation.reshape(3, 3)[:, 2]
            center = model.geom_pos[geom]
            kind = model.geom_type[geom]
            if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                half = model.geom_size[geom, 1]
                ends = [center + half * axis, center - half * axis]
                radius = model.geom_size[geom, 0]
            else:  # any other geom: its centre and bounding radius
                ends, radius = [center], model.geom_rbound[geom]
            points.extend(ends)
            bottoms.extend(e[2] - radius for e in ends)
        if not points:
            raise InvalidInputError(f"model: foot body {body} has no colliding geoms")
        ends_all = np.array(points)
        bottom = min(bottoms)
        for k, direction in enumerate(directions):
            best = ends_all[np.argmax(ends_all[:, :2] @ (direction * (1.0, 1.0 + 1e-6)))]  # ties: the wider point
            corners[side, k] = (best[0], best[1], bottom)
    return FootGeometry(np.array(bodies), corners, min(frictions))


__all__ = ["CORNERS_PER_FOOT", "FootGeometry", "foot_geometry", "inscribed_pyramid_factor"]
