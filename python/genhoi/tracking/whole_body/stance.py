"""The stance whole-body controller: squat, reach, squeeze, lift and hold on fixed feet with
joint torques only (issue 11 item 3).

Every physics step :meth:`StanceController.torques` recomputes MuJoCo's position- and
velocity-dependent quantities of the current state (kinematics, inertia, bias forces; the
state is untouched, the last step's contacts and their forces are kept for the read-back), reads
MuJoCo's own dynamics —
``mj_fullM`` (MuJoCo 4 signature ``mj_fullM(m, d, dst)``), ``qfrc_bias − qfrc_passive``, body,
site and subtree-CoM Jacobians and their time derivatives (``mj_jacBody``, ``mj_jacSite``,
``mj_jacSubtreeCom``, ``mj_jacDot``; the foot corners' point Jacobians from the feet's,
:class:`~.frames.PointJacobians`) — and solves the task-space inverse-dynamics QP of
:mod:`.qp` on the robot block (floating base + 29 joints = 35 dofs; a free object's dofs are
left out):

- contacts: 4 corner points per foot (the extreme points of the foot's collision capsules in
  the four diagonal directions, at the capsules' bottom), one 3D force each, friction pyramid
  with the feet–floor friction of the model's contact pairs reduced by
  :attr:`StanceGains.friction_margin`, ``f_z ≥`` :attr:`StanceGains.min_normal_force`;
- equalities: floating-base rows of the dynamics; zero foot acceleration with Baumgarte
  correction toward the foot poses frozen at :meth:`StanceController.reset`;
- torque limits from the actuators' ``ctrlrange`` with heavily penalised slack;
- cost rows (PD in task space, targets from the :class:`StanceTarget`):
  horizontal CoM of robot (+ the held object's supported weight) over the centre of the
  frozen feet; pelvis orientation (the target's roll/pitch at the current yaw); both palms'
  contact frames (sites ``left/right_palm_contact``) toward ``target.hand_poses``; joint
  posture toward ``target.qpos``; small regularisation;
- hand forces: with a :class:`~.grasp.GraspState`, each touching hand's expected reaction enters
  the dynamics as a known external force (tangential part, :mod:`.grasp`) plus QP variables along
  the inward normals pulled to the regulator's targets, bounded below by the no-slip force. By
  :class:`~.grasp.GraspMode`: SQUEEZE — one squeeze shared by both palms, that palm's position
  servo along the normal dropped; SUPPORT/HOOK — one normal force per palm from the object's
  equilibrium, the palm moment about the contacts' line fed forward, the palm targets locked to
  their object-frame contacts (:mod:`.contact_lock`), a stiffer palm orientation. A hand that
  stops touching keeps its force for :attr:`~.grasp.GraspForceGains.contact_hold_s`.

The output ``τ`` (29, actuator order = :attr:`RobotSpec.joint_names` order) is clipped to
``ctrlrange``; the caller writes it to ``data.ctrl``.

Physics timestep: 0.005 s, the walking policy's (the whole-body rollout hands over from the walk
to the stance without changing the model). Measured with ``benches/bench_whole_body_qp.py`` on
the shared 2-core machine at a load average of 13.6–14.3, alternated with the code before the
Rust assembly / reduced-first solve / batched frames on the same model: QP step (build + solve)
median 0.79–0.82 ms (before: 0.87–1.10 ms), 10th percentile 0.54–0.55 ms (0.65–0.71 ms); solve
median 0.24–0.25 ms (0.33–0.40 ms); at a load of 6.3–6.6: step median 0.54–0.72 ms (before:
0.73–1.22 ms), solve 0.17–0.23 ms. Before this change, at a load of 0.2: 0.67 ms (build 0.40,
solve 0.24).
It also runs at 0.002 s (5 kg box held the same way), but at 2.5× the steps per simulated second.

Measured (``tests/test_whole_body_stance.py``, vendored G1, 0.005 s): standing 10 s with the arms
forward holding a free 5 kg box squeezed between the palms (no weld): no torque saturation, the
box sinks ≤ 1.3 cm, squeeze ~37 N per palm (need 24.5 N at μ = 1); a 0.7 rad knee squat
(pelvis −0.20 m with the reach) while the palms reach 0.35 m ahead of the feet centre: palms
within 3 cm, no saturation; a 5 kg box squeezed and lifted 0.10 m from its support: lifted 12 cm,
no saturation. Limits (scripts, not tests): above ~5 kg the hold between the palms is bounded by
the wrist yaw/pitch motors (5 N·m): the squeeze they give at the palm's 0.08 m lever, ~60 N, is
only ~1.2× the no-slip force of 10 kg at μ = 1. At chest height 8 kg and 10 kg were held 10 s
with the wrists saturated (on ~all steps), the box sinking 5 cm and 11 cm, the pelvis 2–9 cm
lower; with a 1.2 instead of 1.5 slip margin on the squeeze's lower bound 8 kg slipped out after
3.5 s — not a reliable payload; 12 kg falls (the CoM target moves 10 cm behind the feet centre,
to the heel edge); 10 kg lifted from the support 0.4 m ahead saturates the waist pitch (50 N·m)
and tips the robot.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from ...errors import ShapeError
from ...robot import RobotSpec
from ..bindings import SceneBindings
from .feet import CORNERS_PER_FOOT, FootGeometry, foot_geometry, inscribed_pyramid_factor
from .contact_lock import ContactLock
from .frames import PointJacobians, rotation_errors
from .grasp import (
    GRAVITY,
    GraspForceRegulator,
    GraspMode,
    GraspState,
    HandContactReading,
    read_hand_contacts,
)
from .qp import FLOATING_DOFS, InverseDynamicsQp, QpBackend, QpProblem, QpStatus, QpWeights
from .stance_gains import StanceGains

#: foot rows of the acceleration constraint: 6 per foot
FOOT_ROWS = 6


@dataclass
class StanceTarget:
    """What the stance controller tracks this step.

    Attributes:
        qpos: ``(36,)`` reference configuration (MuJoCo layout: root position, quaternion wxyz,
            29 joints in G1 order).
        qvel: ``(35,)`` reference velocity (root linear world, root angular body, joints), may be zeros.
        hand_poses: ``(2, 4, 4)`` world poses of the [left, right] palm contact frames, or ``None``
            for posture only.
        grasp: the held object once the hands reach it, else ``None``.
    """

    qpos: np.ndarray
    qvel: np.ndarray
    hand_poses: np.ndarray | None = None
    grasp: GraspState | None = None


@dataclass(frozen=True)
class StanceSolveInfo:
    """Diagnostics of the last :meth:`StanceController.torques` call.

    Attributes:
        status: the QP's outcome.
        acceleration: ``(35,)`` the QP's generalized accelerations of the robot block.
        iterations: QP solver iterations.
        build_time_s, solve_time_s: QP build and solve wall time (s).
        step_time_s: the whole :meth:`~StanceController.torques` call (s).
        com_error_m: ``(2,)`` CoM target − CoM, horizontal (m).
        saturated: ``(29,)`` bool, the unclipped torque is at/over its ctrlrange.
        torque: ``(29,)`` unclipped QP torque (N·m).
        contact_forces: ``(8, 3)`` QP foot corner forces, world (N), [left ×4, right ×4].
        hand_forces: ``(2, 3)`` expected force of the object on each hand put into the dynamics (N).
        hand_reading: the hand–object contact forces read back from MuJoCo.
        normal_command: ``(2,)`` squeeze per hand the QP chose (N).
    """

    status: QpStatus
    acceleration: np.ndarray
    iterations: int
    build_time_s: float
    solve_time_s: float
    step_time_s: float
    com_error_m: np.ndarray
    saturated: np.ndarray
    torque: np.ndarray
    contact_forces: np.ndarray
    hand_forces: np.ndarray
    hand_reading: HandContactReading
    normal_command: np.ndarray


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _yaw_of_matrix(rotation: np.ndarray) -> float:
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


class StanceController:
    """Torque-only whole-body control on two fixed feet (see the module docstring).

    Args:
        model: the simulated model (its timestep is the control period).
        bindings: names → indices of the scene (:class:`SceneBindings`).
        spec: the robot.
        gains: gains and weights.
        backend: QP solver (default proxsuite dense, warm-started).
    """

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

    # -- public ------------------------------------------------------------------------------
    def reset(self, data: mujoco.MjData) -> None:
        """Freezes both feet where they stand as the support (call at handover)."""
        self._update_dynamics(data)  # the current kinematics; contacts and their forces untouched
        bodies = self.feet.bodies
        self._foot_position = data.xpos[bodies].copy()
        self._foot_rotation = data.xmat[bodies].reshape(2, 3, 3).copy()
        corners = np.einsum("fij,fkj->fki", self._foot_rotation, self.feet.corners) + self._foot_position[:, None]
        self.support_center = corners.reshape(-1, 3).mean(axis=0)
        self.regulator.reset()
        self._last_torque = np.zeros(len(self.bindings.joint_dof))
        self._previous_hands = None
        self.contact_lock = ContactLock()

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
                # the lift waits for the palms to carry, and rises at most at the lift rate, only in a hook
                # (palms under a surface rise with the reference at once: withheld and rate-limited there
                # too, the table at 2.0 m, seed 2004, lifted 0.39 s instead of 2.35 s)
                hook = carried_grasp.mode is GraspMode.HOOK
                poses = self.contact_lock.targets(
                    data, carried_grasp, b.hand_sites, poses, self.regulator.carrying or not hook,
                    float(model.opt.timestep) if hook else 0.0, self.regulator.beside_edge,
                )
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

    def _update_dynamics(self, data: mujoco.MjData) -> None:
        """The position- and velocity-dependent quantities of the current state that the QP reads
        (what ``mj_forward`` would compute up to, but without, collision detection and the
        constraint solve, which the QP does not use): kinematics, CoM frames, the inertia matrix
        (with armature), CoM velocities (for ``mj_jacDot``), the bias forces (``mj_rne`` without
        the acceleration term) and the passive forces. The state (qpos, qvel, ctrl, …) is not
        touched, and ``data.contact``/``efc_*`` keep the last physics step's values."""
        model = self.model
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_tendon(model, data)
        mujoco.mj_makeM(model, data)
        mujoco.mj_comVel(model, data)
        mujoco.mj_passive(model, data)
        mujoco.mj_rne(model, data, 0, self._bias)

    def _check_target(self, target: StanceTarget) -> None:
        n = len(self.bindings.joint_dof)
        if np.shape(target.qpos) != (7 + n,):
            raise ShapeError(f"target.qpos: expected shape ({7 + n},), got {np.shape(target.qpos)}")
        if np.shape(target.qvel) != (6 + n,):
            raise ShapeError(f"target.qvel: expected shape ({6 + n},), got {np.shape(target.qvel)}")
        if target.hand_poses is not None and np.shape(target.hand_poses) != (2, 4, 4):
            raise ShapeError(f"target.hand_poses: expected shape (2, 4, 4), got {np.shape(target.hand_poses)}")


__all__ = ["FootGeometry", "StanceController", "StanceGains", "StanceSolveInfo", "StanceTarget", "foot_geometry"]
