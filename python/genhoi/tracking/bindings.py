"""Names → indices of a compiled MuJoCo scene, shared by the controllers.

A scene is any ``mujoco.MjModel`` holding the robot of a :class:`~genhoi.robot.RobotSpec`
(its floating base is the free joint of ``spec.root_link``, its motors drive the joints of
``spec.joint_names``) and, optionally, an object: a free body named ``object`` (the scene
module's convention).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import InvalidInputError, UnknownNameError
from ..robot import RobotSpec

OBJECT_BODY = "object"


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str, what: str) -> int:
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        raise UnknownNameError(f"model: no {what} named '{name}'")
    return index


@dataclass(frozen=True)
class SceneBindings:
    """Indices into ``MjData`` arrays for one scene.

    Attributes:
        root_body: body id of the floating base.
        root_qpos: ``(7,)`` qpos addresses of the root free joint (position, quaternion wxyz).
        root_dof: ``(6,)`` dof addresses of the root free joint.
        joint_qpos: ``(n,)`` qpos addresses of the robot joints in ``spec.joint_names`` order.
        joint_dof: ``(n,)`` dof addresses of the same joints.
        actuator: ``(n,)`` id of the motor driving each joint.
        ctrl_low, ctrl_high: ``(n,)`` motor control (torque) range of each joint (N·m).
        hand_sites: ``(2,)`` site ids of the [left, right] hand contact frames.
        hand_bodies: ``(2,)`` body ids carrying the hand contact frames.
        object_body: body id of the object, or -1 without an object.
        object_qpos: ``(7,)`` qpos addresses of the object's free joint (empty without an object).
        object_geoms: geom ids of the object body.
        robot_mass: total mass of the robot's kinematic tree (kg).
    """

    root_body: int
    root_qpos: np.ndarray
    root_dof: np.ndarray
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    actuator: np.ndarray
    ctrl_low: np.ndarray
    ctrl_high: np.ndarray
    hand_sites: np.ndarray
    hand_bodies: np.ndarray
    object_body: int
    object_qpos: np.ndarray
    object_geoms: np.ndarray
    robot_mass: float

    @property
    def has_object(self) -> bool:
        return self.object_body >= 0

    @property
    def robot_qpos(self) -> np.ndarray:
        """``(7 + n,)`` qpos addresses of the robot in :class:`Trajectory` column order."""
        return np.concatenate([self.root_qpos, self.joint_qpos])

    @staticmethod
    def of(model: mujoco.MjModel, spec: RobotSpec, object_body: str | None = OBJECT_BODY) -> SceneBindings:
        """Looks every name up; raises :class:`UnknownNameError` naming what is missing.

        ``object_body=None`` or a model without that body gives a scene without an object only
        when the name is the default; an explicitly named missing body is an error.
        """
        root_body = _id(model, mujoco.mjtObj.mjOBJ_BODY, spec.root_link, "root body")
        root_joint = _free_joint(model, root_body, spec.root_link)
        root_qpos = model.jnt_qposadr[root_joint] + np.arange(7)
        root_dof = model.jnt_dofadr[root_joint] + np.arange(6)
        joint_ids = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, name, "joint") for name in spec.joint_names]
        joint_qpos = model.jnt_qposadr[joint_ids].astype(int)
        joint_dof = model.jnt_dofadr[joint_ids].astype(int)
        actuator = np.full(len(joint_ids), -1, dtype=int)
        for motor in range(model.nu):
            if model.actuator_trntype[motor] == mujoco.mjtTrn.mjTRN_JOINT:
                target = int(model.actuator_trnid[motor, 0])
                if target in joint_ids:
                    actuator[joint_ids.index(target)] = motor
        missing = [spec.joint_names[i] for i in np.flatnonzero(actuator < 0)]
        if missing:
            raise UnknownNameError(f"model: no motor drives joint(s) {missing}")
        ctrl_range = model.actuator_ctrlrange[actuator].copy()
        limited = model.actuator_ctrllimited[actuator].astype(bool)
        ctrl_range[~limited] = (-np.inf, np.inf)
        sites = []
        bodies = []
        for hand in (spec.left_hand, spec.right_hand):
            if hand.mjcf_site is None:
                raise InvalidInputError(f"spec: hand frame on '{hand.link}' names no MJCF site")
            site = _id(model, mujoco.mjtObj.mjOBJ_SITE, hand.mjcf_site, "hand site")
            sites.append(site)
            bodies.append(int(model.site_bodyid[site]))
        object_id = -1
        object_qpos = np.zeros(0, dtype=int)
        object_geoms = np.zeros(0, dtype=int)
        if object_body is not None:
            object_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, object_body)
            if object_id < 0 and object_body != OBJECT_BODY:
                raise UnknownNameError(f"model: no object body named '{object_body}'")
            if object_id >= 0:
                object_joint = _free_joint(model, object_id, object_body)
                object_qpos = model.jnt_qposadr[object_joint] + np.arange(7)
                object_geoms = np.flatnonzero(model.geom_bodyid == object_id)
        return SceneBindings(
            root_body=root_body,
            root_qpos=root_qpos,
            root_dof=root_dof,
            joint_qpos=joint_qpos,
            joint_dof=joint_dof,
            actuator=actuator,
            ctrl_low=ctrl_range[:, 0],
            ctrl_high=ctrl_range[:, 1],
            hand_sites=np.array(sites),
            hand_bodies=np.array(bodies),
            object_body=int(object_id),
            object_qpos=object_qpos,
            object_geoms=object_geoms,
            robot_mass=float(model.body_subtreemass[root_body]),
        )


def _free_joint(model: mujoco.MjModel, body: int, name: str) -> int:
    for joint in range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body]):
        if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE:
            return int(joint)
    raise InvalidInputError(f"model: body '{name}' has no free joint")


def lowest_point_height(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray) -> float:
    """World height of the lowest point of the given geoms (m): exact for boxes, spheres,
    capsules, cylinders, ellipsoids and meshes (from the mesh vertices); other geoms use the
    corners of their bounding box."""
    lowest = np.inf
    for geom in geoms:
        kind = model.geom_type[geom]
        size = model.geom_size[geom]
        center = data.geom_xpos[geom]
        rotation = data.geom_xmat[geom].reshape(3, 3)
        up = rotation[2]  # world z expressed in the geom frame (row 2 of R)
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            depth = float(np.abs(up) @ size)
        elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            depth = float(size[0])
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            depth = abs(up[2]) * size[1] + size[0]
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            depth = abs(up[2]) * size[1] + size[0] * np.sqrt(max(0.0, 1.0 - up[2] ** 2))
        elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            depth = float(np.linalg.norm(up * size))
        elif kind == mujoco.mjtGeom.mjGEOM_MESH:
            mesh = model.geom_dataid[geom]
            start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
            vertices = model.mesh_vert[start : start + count]
            depth = float(-(vertices @ up).min())
        else:
            aabb = model.geom_aabb[geom]
            signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            corners = aabb[:3] + aabb[3:] * signs
            depth = float(-(corners @ up).min())
        lowest = min(lowest, float(center[2]) - depth)
    return lowest


__all__ = ["SceneBindings", "OBJECT_BODY", "lowest_point_height"]
