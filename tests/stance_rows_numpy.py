"""The stance step's rows and squeeze regulator as main built them with numpy, before the Rust
core took the rows over (``genhoi_core::stance_rows`` through ``genhoi._core.StanceRows``: about
150 numpy operations per step for the robot block's inertia and bias, the foot corners' point
Jacobians, the frozen-feet constraint, the CoM / pelvis / palm task rows and their PD targets,
the posture targets and the hand-force rows) and the squeeze regulator moved to Python floats.
The maths are main e50cf3b's ``StanceController.torques`` and ``_hand_target_velocity`` line for
line, regrouped as the :meth:`StanceController._compute_rows` seam takes them, and its
``GraspForceRegulator.update`` squeeze branch verbatim (the other grasp decisions — hold, the
support / hook regulator, the contact lock, which hand-force rows — are the controller's own,
shared). Not in the package: the reference of ``tests/test_whole_body_stance_rows.py`` (ours
against these on random states) and of ``benches/bench_whole_body_qp.py`` (the build time
against these, same run)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
from genhoi.tracking.whole_body.frames import PointJacobians, rotation_errors
from genhoi.tracking.whole_body.grasp import (
    GRAVITY,
    GraspForceRegulator,
    GraspMode,
    GraspState,
    HandContactReading,
    HandForcePlan,
)
from genhoi.tracking.whole_body.qp import FLOATING_DOFS
from genhoi.tracking.whole_body.stance import DirectedRows, StanceController, StanceTarget

#: foot rows of the acceleration constraint: 6 per foot
FOOT_ROWS = 6


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _yaw_of_matrix(rotation: np.ndarray) -> float:
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


class NumpySqueezeRegulator(GraspForceRegulator):
    """:class:`GraspForceRegulator` whose squeeze mode is main e50cf3b's numpy ``update`` (verbatim
    but for the support / hook branch, the parent's)."""

    def update(
        self,
        grasp: GraspState | None,
        reading: HandContactReading,
        dt: float,
        points: np.ndarray | None = None,
        center: np.ndarray | None = None,
    ) -> HandForcePlan:
        if grasp is None or grasp.mode is not GraspMode.SQUEEZE:
            return super().update(grasp, reading, dt, points, center)
        gains = self.gains
        desired = self.desired_normal(grasp)
        blend = 1.0 if gains.tangential_filter_s <= 0 else min(1.0, dt / gains.tangential_filter_s)
        weight = grasp.mass_kg * GRAVITY
        target, low, high = np.zeros(2), np.zeros(2), np.zeros(2)
        tangential_out = np.zeros((2, 3))
        for side in range(2):
            normal = grasp.inward_normals[side]
            measured = reading.force_on_hand[side]
            # the object pushes the hand back along −n: the squeeze is −f·n
            self.normal_measured[side] = max(0.0, -float(measured @ normal))
            if not grasp.touching[side]:
                self._integral[side] = 0.0
                self._tangential[side] = 0.0
                self._touch_time[side] = 0.0
                self._applied[side] = 0.0
                self.normal_command[side] = 0.0
                continue
            self._touch_time[side] += dt
            onset = 1.0 if gains.onset_s <= 0 else min(1.0, self._touch_time[side] / gains.onset_s)
            if self._touch_time[side] > gains.onset_s:
                error = desired - self.normal_measured[side]
                bound = gains.integral_limit_n
                value = self._integral[side] + gains.integral_gain * error * dt
                self._integral[side] = min(max(value, -bound), bound)
            command = min(max(desired + self._integral[side], gains.min_normal_n), gains.max_normal_n) * onset
            self.normal_command[side] = command
            if grasp.weight_share is not None:
                self._tangential[side] = (0.0, 0.0, -0.5 * grasp.weight_share * weight)
            else:
                tangential = measured - (measured @ normal) * normal
                self._tangential[side] += blend * (tangential - self._tangential[side])
            # never more tangential load than friction can carry at the commanded squeeze
            cap = min(weight, grasp.friction * command / max(gains.safety_factor, 1.0))
            magnitude = math.sqrt(float(self._tangential[side] @ self._tangential[side]))
            if magnitude > cap:
                self._tangential[side] *= cap / magnitude
                magnitude = cap
            tangential_out[side] = self._tangential[side]
            target[side] = command
            high[side] = max(command, gains.max_normal_n * onset)
            low[side] = min(command, max(gains.min_normal_n * onset, gains.slip_margin * magnitude / grasp.friction))
        return HandForcePlan(tangential_out, target, low, high)


class NumpyRowsStanceController(StanceController):
    """:class:`StanceController` whose rows are main e50cf3b's numpy build and whose squeeze
    regulator is its numpy one (:class:`NumpySqueezeRegulator`; same arguments)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        gains = self.gains
        self.regulator = NumpySqueezeRegulator(gains.grasp)
        first = int(self.dofs[0])
        contiguous = np.array_equal(self.dofs, first + np.arange(self.nv))
        #: the robot block's columns: a slice when contiguous (views, no copies), else the indices
        self._cols = slice(first, first + self.nv) if contiguous else self.dofs
        nt = self.model.nv
        self._corner_jac = np.zeros((2, self.feet.corners.shape[1], 3, nt))
        self._corner_jacobians = PointJacobians(self.feet.corners)
        # palm rows per hand: [position (3); orientation (3)]
        self._hand_kp = np.repeat([gains.hand_kp, gains.hand_orientation_kp], 3)
        self._hand_kd = np.repeat([gains.hand_kd, gains.hand_orientation_kd], 3)
        #: caps of the palm targets' feed-forward velocity, [linear (m/s), angular (rad/s)]
        self._velocity_caps = np.array([gains.hand_velocity_limit, 4.0 * gains.hand_velocity_limit])
        self._reference_rotation = np.zeros(9)

    def _compute_rows(
        self,
        data: mujoco.MjData,
        target: StanceTarget,
        poses: np.ndarray | None,
        previous: np.ndarray | None,
        plan: HandForcePlan,
        normals: np.ndarray,
        directed: DirectedRows,
        carried_kg: float,
    ) -> int:
        model, b, gains = self.model, self.bindings, self.gains
        cols, nv = self._cols, self.nv
        qvel = data.qvel[cols]
        nt = model.nv
        jacobians = self._jacobians
        foot_jac, foot_dot = jacobians[0:12].reshape(2, 6, nt), jacobians[12:24].reshape(2, 6, nt)
        hand_jac, hand_dot = jacobians[24:36].reshape(2, 6, nt), jacobians[36:48].reshape(2, 6, nt)
        squeezing = directed is DirectedRows.SHARED_SQUEEZE
        carried = directed is DirectedRows.PER_HAND

        # dynamics
        mass = self._full_mass[cols][:, cols]
        bias = self._bias[cols] - data.qfrc_passive[cols]

        # feet: corner-point Jacobians and the acceleration constraint (frozen feet, Baumgarte)
        feet = self.feet.bodies
        corner_jac = self._corner_jac
        rotations = data.xmat[feet].reshape(2, 3, 3)
        # the corners' point Jacobians from the feet's (what mj_jac gives per corner, in one go)
        self._corner_jacobians.compute(foot_jac[:, :3], foot_jac[:, 3:], rotations, out=corner_jac)
        contact_jacobian = corner_jac[..., cols].reshape(-1, nv)
        constraint = foot_jac[..., cols].reshape(-1, nv)
        foot_velocity = constraint @ qvel
        foot_error = np.empty((2, FOOT_ROWS))
        foot_error[:, :3] = self._foot_position - data.xpos[feet]
        foot_error[:, 3:] = rotation_errors(self._foot_rotation, rotations)
        constraint_target = (
            gains.foot_kp * foot_error.reshape(-1)
            - gains.foot_kd * foot_velocity
            - foot_dot[..., cols].reshape(-1, nv) @ qvel
        )

        # hands and the grasp
        hand_jacobians = hand_jac[..., cols]
        hand_dot_qvel = hand_dot[..., cols] @ qvel
        if plan.tangential.any():
            bias -= plan.tangential[0] @ hand_jacobians[0, :3] + plan.tangential[1] @ hand_jacobians[1, :3]
        if plan.moment.any():
            bias -= plan.moment[0] @ hand_jacobians[0, 3:] + plan.moment[1] @ hand_jacobians[1, 3:]
        squeeze_jacobian = np.zeros((2, nv))
        if squeezing:
            squeeze_jacobian[0] = -(normals[0] @ hand_jacobians[0, :3] + normals[1] @ hand_jacobians[1, :3])
        elif carried:
            for side in range(2):
                squeeze_jacobian[side] = -(normals[side] @ hand_jacobians[side, :3])

        # task rows (preallocated): CoM (2), pelvis orientation (3), palms (2 × 6)
        rows, row_target = self._row_buffers[5], self._row_buffers[6]
        # CoM of robot (+ supported object weight) over the support centre
        com_jac = jacobians[48:51][:2, cols]
        rows[:2] = com_jac
        com = data.subtree_com[b.root_body, :2]
        com_target = self.support_center[:2]
        if carried_kg > 0:
            object_xy = data.site_xpos[b.hand_sites, :2].mean(axis=0)
            robot_mass = b.robot_mass
            com_target = ((robot_mass + carried_kg) * com_target - carried_kg * object_xy) / robot_mass
        com_error = com_target - com
        row_target[:2] = gains.com_kp * com_error - gains.com_kd * (com_jac @ qvel)

        # pelvis orientation: the target's roll/pitch at the current yaw
        pelvis_jac = jacobians[51:54][:, cols]
        rows[2:5] = pelvis_jac
        pelvis_rotation = data.xmat[b.root_body].reshape(3, 3)
        reference_rotation = self._reference_rotation
        mujoco.mju_quat2Mat(reference_rotation, target.qpos[3:7])
        reference = reference_rotation.reshape(3, 3)
        desired = _yaw_rotation(_yaw_of_matrix(pelvis_rotation) - _yaw_of_matrix(reference)) @ reference
        pelvis_error = rotation_errors(desired[None], pelvis_rotation[None])[0]
        row_target[2:5] = gains.pelvis_kp * pelvis_error - gains.pelvis_kd * (pelvis_jac @ qvel)
        task_rows = 5

        # palms
        if poses is not None:
            velocity = hand_jacobians @ qvel - self._hand_target_velocity(poses, previous)  # (2, 6), relative
            hand_error = np.empty((2, 6))
            hand_error[:, :3] = poses[:, :3, 3] - data.site_xpos[b.hand_sites]
            site_rotations = data.site_xmat[b.hand_sites].reshape(2, 3, 3)
            hand_error[:, 3:] = rotation_errors(poses[:, :3, :3], site_rotations)
            for side in range(2):
                if squeezing:
                    normal = normals[side]  # the squeeze, not a position, sets this axis
                    hand_error[side, :3] -= (hand_error[side, :3] @ normal) * normal
            rows[5:17] = hand_jacobians.reshape(-1, nv)
            row_target[5:17] = (self._hand_kp * hand_error - self._hand_kd * velocity - hand_dot_qvel).reshape(-1)
            task_rows = 17

        # posture and regularisation (diagonal rows)
        diagonal_target = np.zeros(nv)
        q = data.qpos[b.joint_qpos]
        diagonal_target[FLOATING_DOFS:] = gains.posture_kp * (target.qpos[7:] - q) + gains.posture_kd * (
            target.qvel[6:] - qvel[FLOATING_DOFS:]
        )

        # into the buffers the controller reads
        outputs = (mass, bias, contact_jacobian, constraint, constraint_target)
        for buffer, value in zip(self._row_buffers[:5], outputs):
            buffer[...] = value
        self._row_buffers[7][...] = diagonal_target
        self._row_buffers[8][...] = squeeze_jacobian
        self._row_buffers[9][...] = com_error
        return task_rows

    def _hand_target_velocity(self, poses: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
        """``(2, 6)`` feed-forward velocity of the palm targets: their finite difference over one
        physics step (linear, then angular, world), each part capped at
        :attr:`StanceGains.hand_velocity_limit` / ``… × 4`` rad/s; zero on the first step."""
        result = np.zeros((2, 6))
        if previous is None:
            return result
        dt = float(self.model.opt.timestep)
        result[:, :3] = poses[:, :3, 3] - previous[:, :3, 3]
        result[:, 3:] = rotation_errors(poses[:, :3, :3], previous[:, :3, :3])
        result /= dt
        # per hand and part ([linear, angular]): scaled down to its cap where faster
        parts = result.reshape(2, 2, 3)
        speed = np.sqrt(np.einsum("hpi,hpi->hp", parts, parts))
        cap = self._velocity_caps
        parts *= np.divide(cap, speed, out=np.ones_like(speed), where=speed > cap)[..., None]
        return result
