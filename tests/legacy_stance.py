"""The stance controller's step as main built it before the Rust rows (``genhoi_core::stance_rows``,
``genhoi._core.StanceRows``): the task rows, the foot constraint and the posture targets made by
~150 numpy operations per step. ``torques`` and ``_hand_target_velocity`` are verbatim from
``python/genhoi/tracking/whole_body/stance.py`` at main e50cf3b, ``__init__`` makes the buffers
they read. Not in the package: the reference of ``tests/test_whole_body_stance_rows.py`` (the
new build against this one on random states) and of ``benches/bench_whole_body_qp.py`` (the
build time against this one, same run)."""

from __future__ import annotations

import time

import mujoco
import numpy as np
from genhoi.robot import RobotSpec
from genhoi.tracking.bindings import SceneBindings
from genhoi.tracking.whole_body.contact_lock import ContactLock
from genhoi.tracking.whole_body.feet import CORNERS_PER_FOOT, foot_geometry, inscribed_pyramid_factor
from genhoi.tracking.whole_body.frames import PointJacobians, rotation_errors
from genhoi.tracking.whole_body.grasp import GRAVITY, GraspForceRegulator, GraspMode, read_hand_contacts
from genhoi.tracking.whole_body.qp import FLOATING_DOFS, InverseDynamicsQp, QpBackend, QpProblem, QpStatus, QpWeights
from genhoi.tracking.whole_body.stance import StanceController, StanceSolveInfo, StanceTarget
from genhoi.tracking.whole_body.stance_gains import StanceGains

#: foot rows of the acceleration constraint: 6 per foot
FOOT_ROWS = 6


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _yaw_of_matrix(rotation: np.ndarray) -> float:
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


class LegacyStanceController(StanceController):
    """:class:`StanceController` with main e50cf3b's numpy step (same arguments)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        bindings: SceneBindings,
        spec: RobotSpec,
        gains: StanceGains = StanceGains(),
        backend: QpBackend | None = None,
    ):
        self.model, self.bindings, self.spec, self.gains = model, bindings, spec, gains
        b = bindings
        self.dofs = np.concatenate([b.root_dof, b.joint_dof]).astype(int)
        self.nv = len(self.dofs)
        first = int(self.dofs[0])
        contiguous = np.array_equal(self.dofs, first + np.arange(self.nv))
        #: the robot block's columns: a slice when contiguous (views, no copies), else the indices
        self._cols = slice(first, first + self.nv) if contiguous else self.dofs
        self.feet = foot_geometry(model, spec)
        pyramid = gains.friction_margin * self.feet.friction * inscribed_pyramid_factor(model)
        self.qp = InverseDynamicsQp(
            self.nv,
            2 * CORNERS_PER_FOOT,
            pyramid,
            gains.min_normal_force,
            2 * FOOT_ROWS,
            QpWeights(force_regularization=gains.force_regularization, slack=gains.torque_slack_weight),
            backend,
            directed_forces=2,
        )
        self._squeeze_weight = np.full(2, gains.grasp.normal_weight)
        self.regulator = GraspForceRegulator(gains.grasp)
        nt = model.nv
        self._full_mass = np.zeros((nt, nt))
        self._jac = np.zeros((6, nt))
        self._bias = np.zeros(nt)
        self._foot_jac = np.zeros((2, 6, nt))
        self._foot_dot = np.zeros((2, 6, nt))
        self._corner_jac = np.zeros((2, CORNERS_PER_FOOT, 3, nt))
        self._hand_jac = np.zeros((2, 6, nt))
        self._hand_dot = np.zeros((2, 6, nt))
        # views of those buffers for the per-step MuJoCo calls, made once
        self._corner_jacobians = PointJacobians(self.feet.corners)
        self._foot_views = [
            (
                int(body),
                self._foot_jac[side, :3],
                self._foot_jac[side, 3:],
                self._foot_dot[side, :3],
                self._foot_dot[side, 3:],
            )
            for side, body in enumerate(self.feet.bodies)
        ]
        self._hand_views = [
            (
                int(site),
                int(model.site_bodyid[site]),
                self._hand_jac[side, :3],
                self._hand_jac[side, 3:],
                self._hand_dot[side, :3],
                self._hand_dot[side, 3:],
            )
            for side, site in enumerate(b.hand_sites)
        ]
        self._com_jac = np.zeros((3, nt))
        # posture weights per joint group (G1 order: 12 legs, 3 waist, 14 arms) and regularisation
        joints = len(b.joint_dof)
        posture = np.full(joints, gains.arm_posture_weight)
        posture[: min(12, joints)] = gains.leg_posture_weight
        posture[12 : min(15, joints)] = gains.waist_posture_weight
        self._diagonal_weight = np.concatenate([np.full(FLOATING_DOFS, gains.base_regularization), posture])
        self._diagonal_weight_hands = self._diagonal_weight.copy()
        self._diagonal_weight_hands[FLOATING_DOFS + 15 :] = gains.arm_posture_weight_with_hands
        # palm rows per hand: [position (3); orientation (3)]
        self._hand_kp = np.repeat([gains.hand_kp, gains.hand_orientation_kp], 3)
        self._hand_kd = np.repeat([gains.hand_kd, gains.hand_orientation_kd], 3)
        #: caps of the palm targets' feed-forward velocity, [linear (m/s), angular (rad/s)]
        self._velocity_caps = np.array([gains.hand_velocity_limit, 4.0 * gains.hand_velocity_limit])
        hand_weight = np.tile(np.repeat([gains.hand_weight, gains.hand_orientation_weight], 3), 2)
        self._task_weight = np.concatenate([np.full(2, gains.com_weight), np.full(3, gains.pelvis_weight), hand_weight])
        carried_weight = np.tile(np.repeat([gains.hand_weight, gains.carried_orientation_weight], 3), 2)
        self._task_weight_carried = np.concatenate([self._task_weight[:5], carried_weight])
        self._task_rows = np.zeros((len(self._task_weight), self.nv))
        self._task_target = np.zeros(len(self._task_weight))
        self._reference_rotation = np.zeros(9)
        self.support_center: np.ndarray = np.zeros(3)
        self._foot_position: np.ndarray | None = None
        self._foot_rotation: np.ndarray = np.tile(np.eye(3), (2, 1, 1))
        self._previous_hands: np.ndarray | None = None
        self.contact_lock = ContactLock()
        self.last_solve: StanceSolveInfo | None = None

    def torques(self, data: mujoco.MjData, target: StanceTarget) -> np.ndarray:
        """``(29,)`` joint torques in actuator/G1 joint order, inside ctrlrange, for this physics
        step. Calls :meth:`reset` first if it was never called."""
        wall = time.perf_counter()
        if self._foot_position is None:
            self.reset(data)
        self._check_target(target)
        model, b, gains = self.model, self.bindings, self.gains
        # the hand-object contact forces of the last physics step (what a wrist sensor reports),
        # read before anything below touches data's derived quantities
        if target.grasp is not None and target.grasp.reading is not None:
            reading = target.grasp.reading  # taken by the caller on this same state
        else:
            reading = read_hand_contacts(model, data, b.hand_bodies, target.grasp.object_body if target.grasp else -1)
        self._update_dynamics(data)
        cols, nv = self._cols, self.nv
        qvel = data.qvel[cols]

        # dynamics
        mujoco.mj_fullM(model, data, self._full_mass)
        mass = self._full_mass[cols][:, cols]
        bias = self._bias[cols] - data.qfrc_passive[cols]

        # feet: corner-point Jacobians and the acceleration constraint (frozen feet, Baumgarte)
        feet = self.feet.bodies
        foot_jac, foot_dot, corner_jac = self._foot_jac, self._foot_dot, self._corner_jac
        rotations = data.xmat[feet].reshape(2, 3, 3)
        for body, jac_p, jac_r, dot_p, dot_r in self._foot_views:
            mujoco.mj_jacBody(model, data, jac_p, jac_r, body)
            mujoco.mj_jacDot(model, data, dot_p, dot_r, data.xpos[body], body)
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
        grasp = self.regulator.hold(target.grasp, float(model.opt.timestep))
        carried = grasp is not None and grasp.mode is not GraspMode.SQUEEZE
        carried_grasp = grasp if carried else None  # the support / hook grasp
        plan = self.regulator.update(
            grasp,
            reading,
            float(model.opt.timestep),
            data.site_xpos[b.hand_sites] if carried else None,
            data.xipos[carried_grasp.object_body] if carried_grasp is not None else None,
        )
        hand_jac, hand_dot = self._hand_jac, self._hand_dot
        for site, body, jac_p, jac_r, dot_p, dot_r in self._hand_views:
            mujoco.mj_jacSite(model, data, jac_p, jac_r, site)
            if target.hand_poses is not None:
                mujoco.mj_jacDot(model, data, dot_p, dot_r, data.site_xpos[site], body)
        hand_jacobians = hand_jac[..., cols]
        hand_dot_qvel = hand_dot[..., cols] @ qvel
        if plan.tangential.any():
            bias -= plan.tangential[0] @ hand_jacobians[0, :3] + plan.tangential[1] @ hand_jacobians[1, :3]
        if plan.moment.any():
            bias -= plan.moment[0] @ hand_jacobians[0, 3:] + plan.moment[1] @ hand_jacobians[1, 3:]
        # the squeeze, one magnitude for both palms once both touch (the object's internal force:
        # opposing palms press equally; one palm alone would only push the object away): per
        # newton the object pushes each hand back along −n
        # (squeeze mode; support and hook: each touching hand presses along its own normal, one
        # QP variable per hand, and keeps its position servo along the normal: the lift)
        normals = np.zeros((2, 3)) if grasp is None else (self.regulator.normals if carried else grasp.inward_normals)
        squeezing = not carried and bool(np.all(plan.normal_high > 0))
        squeeze_jacobian = np.zeros((2, nv))
        squeeze_bounds = (np.zeros(2), np.zeros(2))
        squeeze_target = np.zeros(2)
        if squeezing:
            squeeze_jacobian[0] = -(normals[0] @ hand_jacobians[0, :3] + normals[1] @ hand_jacobians[1, :3])
            low = float(plan.normal_low.max())
            high = max(low, float(plan.normal_high.min()))
            squeeze_bounds = (np.array([low, 0.0]), np.array([high, 0.0]))
            squeeze_target[0] = min(max(float(plan.normal_target.mean()), low), high)
        elif carried:
            for side in range(2):
                squeeze_jacobian[side] = -(normals[side] @ hand_jacobians[side, :3])
            squeeze_bounds = (plan.normal_low.copy(), np.maximum(plan.normal_low, plan.normal_high))
            squeeze_target = np.clip(plan.normal_target, *squeeze_bounds)

        # task rows (preallocated): CoM (2), pelvis orientation (3), palms (2 × 6)
        rows, row_target = self._task_rows, self._task_target
        # CoM of robot (+ supported object weight) over the support centre
        mujoco.mj_jacSubtreeCom(model, data, self._com_jac, b.root_body)
        com_jac = self._com_jac[:2, cols]
        rows[:2] = com_jac
        com = data.subtree_com[b.root_body, :2]
        com_target = self.support_center[:2]
        if grasp is not None and grasp.mass_kg > 0:
            expected = plan.tangential - plan.normal_target[:, None] * normals  # the object's force on the hands
            carried_kg = min(max(-float(expected[:, 2].sum()) / GRAVITY, 0.0), grasp.mass_kg)
            if carried_kg > 0:
                object_xy = data.site_xpos[b.hand_sites, :2].mean(axis=0)
                robot_mass = b.robot_mass
                com_target = ((robot_mass + carried_kg) * com_target - carried_kg * object_xy) / robot_mass
        com_error = com_target - com
        row_target[:2] = gains.com_kp * com_error - gains.com_kd * (com_jac @ qvel)

        # pelvis orientation: the target's roll/pitch at the current yaw
        jac = self._jac
        mujoco.mj_jacBody(model, data, None, jac[3:], b.root_body)
        pelvis_jac = jac[3:, cols]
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
        if target.hand_poses is not None:
            poses = np.asarray(target.hand_poses)
            if carried_grasp is not None:  # support / hook: the palms hold their contacts in the object frame
                poses = self.contact_lock.targets(data, carried_grasp, b.hand_sites, poses)
            else:
                self.contact_lock.release()
            velocity = hand_jacobians @ qvel - self._hand_target_velocity(poses)  # (2, 6), relative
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
        diagonal_weight = self._diagonal_weight_hands if target.hand_poses is not None else self._diagonal_weight
        diagonal_target = np.zeros(nv)
        q = data.qpos[b.joint_qpos]
        diagonal_target[FLOATING_DOFS:] = gains.posture_kp * (target.qpos[7:] - q) + gains.posture_kd * (
            target.qvel[6:] - qvel[FLOATING_DOFS:]
        )

        weights = (self._task_weight_carried if carried else self._task_weight)[:task_rows]
        excess = float(np.sqrt(com_error @ com_error)) - gains.balance_margin_m
        if task_rows > 5 and excess > 0:
            scale = max(gains.balance_min_hand_scale, 1.0 - excess / max(gains.balance_span_m, 1e-9))
            weights = weights.copy()
            weights[5:] *= scale
        problem = QpProblem(
            mass,
            bias,
            contact_jacobian,
            constraint,
            constraint_target,
            rows[:task_rows],
            row_target[:task_rows],
            weights,
            diagonal_weight,
            diagonal_target,
            b.ctrl_low,
            b.ctrl_high,
            squeeze_jacobian,
            squeeze_target,
            self._squeeze_weight,
            *squeeze_bounds,
        )
        solution = self.qp.solve(problem)
        directed = np.clip(solution.directed_forces, *squeeze_bounds)
        squeeze = np.full(2, directed[0]) if squeezing else (directed if carried else np.zeros(2))
        self.regulator.applied(squeeze)
        hand_forces = plan.tangential - squeeze[:, None] * normals
        if solution.status is QpStatus.FAILED:
            torque = self._last_torque.copy()
        else:
            torque = solution.torque
        if target.hand_poses is None:
            self._previous_hands = None
        clipped = np.minimum(np.maximum(torque, b.ctrl_low), b.ctrl_high)  # np.clip, without its overhead
        self._last_torque = clipped
        self.last_solve = StanceSolveInfo(
            status=solution.status,
            acceleration=solution.acceleration,
            iterations=solution.iterations,
            build_time_s=solution.build_time_s,
            solve_time_s=solution.solve_time_s,
            step_time_s=time.perf_counter() - wall,
            com_error_m=com_error,
            saturated=(torque >= b.ctrl_high - 1e-9) | (torque <= b.ctrl_low + 1e-9),
            torque=torque,
            contact_forces=solution.contact_forces,
            hand_forces=hand_forces,
            hand_reading=reading,
            normal_command=squeeze,
        )
        return clipped

    def _hand_target_velocity(self, poses: np.ndarray) -> np.ndarray:
        """``(2, 6)`` feed-forward velocity of the palm targets: their finite difference over one
        physics step (linear, then angular, world), each part capped at
        :attr:`StanceGains.hand_velocity_limit` / ``… × 4`` rad/s; zero on the first step."""
        result = np.zeros((2, 6))
        previous, self._previous_hands = self._previous_hands, poses.copy()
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
