"""Stand-in for ``genhoi.optimize.solve_ik`` (the Rust core's multi-frame IK) until it lands on
``main``: the same signature and cost (½ Σ w_p‖p − p*‖² + w_R‖Log(R*ᵀR)‖² + ½ w_reg‖x − x_ref‖²),
solved by damped least squares on a finite-difference Jacobian with box bounds by projection.
Root rotation DoFs are ZYX Euler angles (``R = Rz(yaw) Ry(pitch) Rx(roll)``), quaternions wxyz."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot import Robot

ROOT_DOF_NAMES = ("root_x", "root_y", "root_z", "root_roll", "root_pitch", "root_yaw")


@dataclass
class IKTarget:
    link: str
    link_from_frame: np.ndarray | None = None
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    position_weight: float = 1.0
    rotation_weight: float = 1.0


@dataclass
class IKResult:
    qpos: np.ndarray
    cost: float
    position_errors: np.ndarray
    rotation_errors: np.ndarray


def _euler(q):
    w, x, y, z = q
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return roll, pitch, yaw


def _quat(roll, pitch, yaw):
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.stack([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ], axis=-1)  # fmt: skip


def _log(matrices):
    """Rotation vectors ``(..., 3)`` of rotation matrices ``(..., 3, 3)``."""
    cos = np.clip((np.trace(matrices, axis1=-2, axis2=-1) - 1) / 2, -1, 1)
    angle = np.arccos(cos)
    axis = np.stack(
        [matrices[..., 2, 1] - matrices[..., 1, 2], matrices[..., 0, 2] - matrices[..., 2, 0],
         matrices[..., 1, 0] - matrices[..., 0, 1]], axis=-1)  # fmt: skip
    sin = np.sin(angle)
    factor = np.where(angle < 1e-7, 0.5, angle / (2 * np.where(angle < 1e-7, 1.0, sin)))
    return axis * factor[..., None]


class _Problem:
    def __init__(self, robot, qpos_init, targets, dofs):
        self.robot = robot
        self.base = np.array(qpos_init, dtype=float)
        names = list(robot.joint_names)
        self.root = [ROOT_DOF_NAMES.index(d) for d in dofs if d in ROOT_DOF_NAMES]
        self.root_slots = [i for i, d in enumerate(dofs) if d in ROOT_DOF_NAMES]
        self.joint_slots = [i for i, d in enumerate(dofs) if d not in ROOT_DOF_NAMES]
        self.joint_columns = np.array([7 + names.index(d) for d in dofs if d not in ROOT_DOF_NAMES], dtype=int)
        lower = np.full(len(dofs), -np.inf)
        upper = np.full(len(dofs), np.inf)
        for slot, column in zip(self.joint_slots, self.joint_columns):
            lower[slot], upper[slot] = robot.joint_limits[column - 7]
        self.default_bounds = np.stack([lower, upper], axis=1)
        self.links = [t.link for t in targets]
        self.offsets = np.array([np.eye(4) if t.link_from_frame is None else t.link_from_frame for t in targets])
        self.has_position = np.array([t.position is not None for t in targets])
        self.has_rotation = np.array([t.rotation is not None for t in targets])
        self.positions = np.array([np.zeros(3) if t.position is None else t.position for t in targets], dtype=float)
        self.rotations = np.array([np.eye(3) if t.rotation is None else t.rotation for t in targets], dtype=float)
        self.position_scale = np.sqrt([t.position_weight for t in targets])[:, None] * self.has_position[:, None]
        self.rotation_scale = np.sqrt([t.rotation_weight for t in targets])[:, None] * self.has_rotation[:, None]

    def values(self, qpos):
        out = np.zeros(len(self.root_slots) + len(self.joint_slots))
        coordinates = np.concatenate([qpos[:3], _euler(qpos[3:7])])
        out[self.root_slots] = coordinates[self.root]
        out[self.joint_slots] = qpos[self.joint_columns]
        return out

    def configurations(self, values):
        """``(B, 36)`` configurations of ``(B, n)`` DoF vectors."""
        values = np.atleast_2d(values)
        qpos = np.repeat(self.base[None], len(values), axis=0)
        qpos[:, self.joint_columns] = values[:, self.joint_slots]
        if self.root:
            coordinates = np.concatenate([self.base[:3], _euler(self.base[3:7])])
            coordinates = np.repeat(coordinates[None], len(values), axis=0)
            coordinates[:, self.root] = values[:, self.root_slots]
            qpos[:, :3] = coordinates[:, :3]
            qpos[:, 3:7] = _quat(coordinates[:, 3], coordinates[:, 4], coordinates[:, 5])
        return qpos

    def residuals(self, values):
        """``(B, 6k)`` weighted residuals and the ``(B, k, 4, 4)`` frame poses."""
        qpos = self.configurations(values)
        poses = self.robot.forward_kinematics(qpos, self.links) @ self.offsets
        position = (poses[..., :3, 3] - self.positions) * self.position_scale
        rotation = _log(np.swapaxes(self.rotations, -1, -2) @ poses[..., :3, :3]) * self.rotation_scale
        return np.concatenate([position, rotation], axis=-1).reshape(len(qpos), -1), poses


def solve_ik(robot: Robot, qpos_init, targets, dofs, bounds=None, *, regularization=0.0, reference=None,
             max_iterations=100):
    problem = _Problem(robot, qpos_init, targets, list(dofs))
    bounds = problem.default_bounds if bounds is None else np.asarray(bounds, dtype=float)
    lower, upper = bounds[:, 0], bounds[:, 1]
    values = np.clip(problem.values(problem.base), lower, upper)
    ref = problem.values(np.asarray(reference, dtype=float)) if reference is not None else problem.values(problem.base)
    scale = np.sqrt(regularization)
    n = len(values)

    def full(vals):
        error, poses = problem.residuals(vals)
        return np.concatenate([error, scale * (np.atleast_2d(vals) - ref)], axis=1), poses

    error, poses = full(values)
    error, pose = error[0], poses[0]
    cost = 0.5 * error @ error
    damping = 1e-4
    eps = 1e-6
    for _ in range(max_iterations):
        perturbed, _ = full(values + eps * np.eye(n))
        jacobian = (perturbed - error).T / eps
        hessian = jacobian.T @ jacobian
        step = -np.linalg.solve(hessian + damping * (np.diag(np.diag(hessian)) + 1e-6 * np.eye(n)), jacobian.T @ error)
        candidate = np.clip(values + step, lower, upper)
        new_error, new_poses = full(candidate)
        new_cost = 0.5 * new_error[0] @ new_error[0]
        if new_cost < cost:
            done = cost - new_cost < 1e-14 * max(cost, 1e-300) or np.max(np.abs(candidate - values)) < 1e-10
            values, error, pose, cost = candidate, new_error[0], new_poses[0], new_cost
            damping = max(damping / 5, 1e-9)
            if done or cost < 1e-16:
                break
        else:
            damping *= 10
            if damping > 1e6:
                break
    position_errors = np.linalg.norm(pose[:, :3, 3] - problem.positions, axis=1) * problem.has_position
    rotation_errors = np.linalg.norm(_log(np.swapaxes(problem.rotations, -1, -2) @ pose[:, :3, :3]), axis=1)
    return IKResult(problem.configurations(values)[0], float(cost), position_errors, rotation_errors * problem.has_rotation)
