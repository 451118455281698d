"""The stance whole-body controller: squat, reach, squeeze, lift and hold on fixed feet with
joint torques only (issue 11 item 3).

Every physics step :meth:`StanceController.torques` recomputes MuJoCo's position- and
velocity-dependent quantities of the current state (kinematics, inertia, bias forces; the
state is untouched, the last step's contacts and their forces are kept for the read-back), reads
MuJoCo's own dynamics —
``mj_fullM`` (MuJoCo 4 signature ``mj_fullM(m, d, dst)``), ``qfrc_bias − qfrc_passive``, body,
site and subtree-CoM Jacobians and their time derivatives (``mj_jacBody``, ``mj_jacSite``,
``mj_jacSubtreeCom``, ``mj_jacDot``, into one stacked buffer) — builds the rows of each step in
one call of the Rust core (``genhoi_core::stance_rows`` through ``genhoi._core.StanceRows``: the
robot block's inertia and bias, the foot corners' point Jacobians from the feet's, the foot
constraint, the task rows and their PD targets, the posture targets, the hand-force rows; the
grasp decisions stay here) — and solves the task-space inverse-dynamics QP of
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
  frozen feet (or, :attr:`StanceGains.com_target` ``REFERENCE`` — by default for a squeeze only — over the
  reference's CoM kept a margin inside the feet's support polygon, :mod:`.support_polygon`); pelvis
  orientation (the target's roll/pitch at the current yaw); both palms' contact frames (sites
  ``left/right_palm_contact``) toward ``target.hand_poses``; joint posture toward ``target.qpos``;
  small regularisation;
- hand forces: with a :class:`~.grasp.GraspState`, each touching hand's expected reaction enters
  the dynamics as a known external force (tangential part, :mod:`.grasp`) plus QP variables along
  the inward normals pulled to the regulator's targets, bounded below by the no-slip force. By
  :class:`~.grasp.GraspMode`: SQUEEZE — one squeeze shared by both palms, that palm's position
  servo along the normal dropped, the weight's moment about the contacts' line fed forward on the
  palms and in the squeeze's size (the palms' torsional friction, :func:`palm_torsional_friction`);
  SUPPORT/HOOK — one normal force per palm from the object's equilibrium, the palm moment about
  the contacts' line fed forward, the palm targets locked to their object-frame contacts
  (:mod:`.contact_lock`), a stiffer palm orientation. A hand that stops touching keeps its force
  for :attr:`~.grasp.GraspForceGains.contact_hold_s`.

The output ``τ`` (29, actuator order = :attr:`RobotSpec.joint_names` order) is clipped to
``ctrlrange``; the caller writes it to ``data.ctrl``.

Physics timestep: 0.005 s, the walking policy's (the whole-body rollout hands over from the walk
to the stance without changing the model). Measured with ``benches/bench_whole_body_qp.py`` on
the shared 2-core machine at load averages of 6.7–6.9 (box hold, the contact reading handed over
by the caller as :class:`~.controller.WholeBodyController` does), four runs: QP step (build +
solve) median 0.37–0.40 ms, build 0.20–0.21 ms, solve 0.17–0.18 ms; with the caller's contact
read-back (0.10–0.11 ms) 0.48–0.52 ms. Main e50cf3b's bench in the same minutes (its step read
the contacts itself): 0.58–0.72 ms (build 0.39–0.48, solve 0.18–0.22); the same controller with
e50cf3b's numpy rows and squeeze regulator (``tests/stance_rows_numpy.py``) stepped in lockstep:
1.40–1.44× our step, 1.77–1.86× our build. (A fifth run during a load spike: ours 0.55 ms, main's
bench 0.96 ms.)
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

import enum
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from ... import _core
from ...errors import ShapeError
from ...robot import RobotSpec
from ..bindings import SceneBindings
from .feet import CORNERS_PER_FOOT, FootGeometry, foot_geometry, inscribed_pyramid_factor
from .contact_lock import ContactLock
from .grasp import (
    GRAVITY,
    GraspForceRegulator,
    GraspMode,
    GraspState,
    HandContactReading,
    HandForcePlan,
    read_hand_contacts,
)
from .qp import FLOATING_DOFS, InverseDynamicsQp, QpBackend, QpProblem, QpStatus, QpWeights
from .stance_gains import ComTarget, StanceGains
from .support_polygon import SupportPolygon

#: foot rows of the acceleration constraint: 6 per foot
FOOT_ROWS = 6


class DirectedRows(enum.Enum):
    """The hand-force variables of a step (``genhoi_core::stance_rows::DirectedRows``)."""

    #: none: both hand-force rows zero
    NONE = "none"
    #: one squeeze shared by both palms (the first row); the palms' servo along the normals dropped
    SHARED_SQUEEZE = "shared_squeeze"
    #: one normal force per hand (support and hook grasps)
    PER_HAND = "per_hand"


def palm_torsional_friction(model: mujoco.MjModel, hand_bodies: np.ndarray) -> float | None:
    """The palms' torsional friction coefficient (m): the least ``geom_friction[1]`` of the colliding
    geoms of ``hand_bodies (2,)`` when all have ``condim`` ≥ 4 (MuJoCo combines a pair by the larger
    condim and friction: a lower bound for any object), else ``None`` (no torsional friction)."""
    colliding = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    geoms = np.flatnonzero(np.isin(model.geom_bodyid, np.asarray(hand_bodies)) & colliding)
    if len(geoms) == 0 or np.any(model.geom_condim[geoms] < 4):
        return None
    value = float(model.geom_friction[geoms, 1].min())
    return value if value > 0 else None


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
        self.regulator = GraspForceRegulator(gains.grasp, palm_torsional_friction(model, b.hand_bodies))
        nt = model.nv
        self._full_mass = np.zeros((nt, nt))
        self._bias = np.zeros(nt)
        # MuJoCo writes this state's Jacobians into one stacked buffer (the rows of
        # genhoi_core::stance_rows::jacobian_rows: feet, their derivatives, palms, their
        # derivatives, CoM, pelvis angular), read by the core in one call; views made once
        self._jacobians = np.zeros((_core.StanceRows.jacobian_rows(), nt))
        foot, foot_dot, hand, hand_dot = (
            self._jacobians[start : start + 12].reshape(2, 6, nt) for start in (0, 12, 24, 36)
        )
        self._foot_views = [
            (int(body), foot[side, :3], foot[side, 3:], foot_dot[side, :3], foot_dot[side, 3:])
            for side, body in enumerate(self.feet.bodies)
        ]
        self._hand_views = [
            (
                int(site),
                int(model.site_bodyid[site]),
                hand[side, :3],
                hand[side, 3:],
                hand_dot[side, :3],
                hand_dot[side, 3:],
            )
            for side, site in enumerate(b.hand_sites)
        ]
        self._com_jac = self._jacobians[48:51]
        self._pelvis_jac = self._jacobians[51:54]
        # posture weights per joint group (G1 order: 12 legs, 3 waist, 14 arms) and regularisation
        joints = len(b.joint_dof)
        posture = np.full(joints, gains.arm_posture_weight)
        posture[: min(12, joints)] = gains.leg_posture_weight
        posture[12 : min(15, joints)] = gains.waist_posture_weight
        self._diagonal_weight = np.concatenate([np.full(FLOATING_DOFS, gains.base_regularization), posture])
        self._diagonal_weight_hands = self._diagonal_weight.copy()
        self._diagonal_weight_hands[FLOATING_DOFS + 15 :] = gains.arm_posture_weight_with_hands
        hand_weight = np.tile(np.repeat([gains.hand_weight, gains.hand_orientation_weight], 3), 2)
        self._task_weight = np.concatenate([np.full(2, gains.com_weight), np.full(3, gains.pelvis_weight), hand_weight])
        carried_weight = np.tile(np.repeat([gains.hand_weight, gains.carried_orientation_weight], 3), 2)
        self._task_weight_carried = np.concatenate([self._task_weight[:5], carried_weight])
        #: the core's rows of each step (genhoi._core.StanceRows: the foot corners' Jacobians, the
        #: frozen-feet constraint, the CoM / pelvis / palm task rows and PD targets, the posture
        #: targets, the hand-force rows); the palm targets' feed-forward velocity is capped at
        #: [hand_velocity_limit m/s, 4 × that rad/s]
        self._rows = _core.StanceRows(
            [int(dof) for dof in self.dofs],
            nt,
            [int(address) for address in b.joint_qpos],
            [int(body) for body in self.feet.bodies],
            [int(site) for site in b.hand_sites],
            int(b.root_body),
            np.asarray(self.feet.corners, dtype=float).reshape(-1, 3).tolist(),
            float(b.robot_mass),
            gains.foot_kp,
            gains.foot_kd,
            gains.com_kp,
            gains.com_kd,
            gains.pelvis_kp,
            gains.pelvis_kd,
            gains.hand_kp,
            gains.hand_orientation_kp,
            gains.hand_kd,
            gains.hand_orientation_kd,
            gains.hand_velocity_limit,
            4.0 * gains.hand_velocity_limit,
            gains.posture_kp,
            gains.posture_kd,
            float(model.opt.timestep),
        )
        nv, rows = self.nv, len(self._task_weight)
        contact_rows = 3 * 2 * CORNERS_PER_FOOT
        # the core's outputs (every entry rewritten each step): the QpProblem's arrays are views
        self._row_buffers = (
            np.zeros((nv, nv)),  # mass
            np.zeros(nv),  # bias minus the hands' known wrenches
            np.zeros((contact_rows, nv)),  # foot corners' point Jacobians
            np.zeros((2 * FOOT_ROWS, nv)),  # frozen-feet constraint
            np.zeros(2 * FOOT_ROWS),  # its target
            np.zeros((rows, nv)),  # task rows
            np.zeros(rows),  # their targets
            np.zeros(nv),  # posture targets
            np.zeros((2, nv)),  # hand-force rows
            np.zeros(2),  # CoM error
        )
        self.support_center: np.ndarray = np.zeros(3)
        #: the frozen feet's support polygon (set by :meth:`reset`)
        self.support_polygon: SupportPolygon | None = None
        #: ``(3,)`` this step's CoM target (world; z unused): the support centre or the clamped reference CoM
        self.com_target: np.ndarray = np.zeros(3)
        self._carried_fraction = 0.0
        #: the task's planned grasp (the caller's, from the contacts' normals; ``None`` without): with
        #: :attr:`ComTarget.REFERENCE_FOR_SQUEEZE` the CoM target leans with the reference only for a squeeze
        self.planned_grasp: GraspMode | None = None
        leans = gains.com_target in (ComTarget.REFERENCE, ComTarget.REFERENCE_FOR_SQUEEZE)
        self._reference_data = mujoco.MjData(model) if leans else None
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
        self.support_polygon = SupportPolygon.from_points(corners.reshape(-1, 3))
        self.com_target = self.support_center.copy()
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

        # MuJoCo's dynamics and Jacobians of this state (read by the core's rows below)
        mujoco.mj_fullM(model, data, self._full_mass)
        for body, jac_p, jac_r, dot_p, dot_r in self._foot_views:
            mujoco.mj_jacBody(model, data, jac_p, jac_r, body)
            mujoco.mj_jacDot(model, data, dot_p, dot_r, data.xpos[body], body)
        for site, body, jac_p, jac_r, dot_p, dot_r in self._hand_views:
            mujoco.mj_jacSite(model, data, jac_p, jac_r, site)
            if target.hand_poses is not None:
                mujoco.mj_jacDot(model, data, dot_p, dot_r, data.site_xpos[site], body)
        mujoco.mj_jacSubtreeCom(model, data, self._com_jac, b.root_body)
        mujoco.mj_jacBody(model, data, None, self._pelvis_jac, b.root_body)

        # hands and the grasp
        grasp = self.regulator.hold(target.grasp, float(model.opt.timestep))
        carried = grasp is not None and grasp.mode is not GraspMode.SQUEEZE
        carried_grasp = grasp if carried else None  # the support / hook grasp
        # the palms' contact points and the object's centre: the support / hook statics, a squeeze's torsion
        plan = self.regulator.update(
            grasp,
            reading,
            float(model.opt.timestep),
            data.site_xpos[b.hand_sites] if grasp is not None else None,
            data.xipos[grasp.object_body] if grasp is not None else None,
        )
        # the object's expected force and moment on each hand enter the dynamics as known
        # external forces (tangential part, moment), the normal forces as QP variables:
        # the squeeze, one magnitude for both palms once both touch (the object's internal force:
        # opposing palms press equally; one palm alone would only push the object away): per
        # newton the object pushes each hand back along −n, and the squeeze, not a position, sets
        # the palms' normal axis
        # (squeeze mode; support and hook: each touching hand presses along its own normal, one
        # QP variable per hand, and keeps its position servo along the normal: the lift)
        normals = np.zeros((2, 3)) if grasp is None else (self.regulator.normals if carried else grasp.inward_normals)
        squeezing = not carried and bool(np.all(plan.normal_high > 0))
        squeeze_bounds = (np.zeros(2), np.zeros(2))
        squeeze_target = np.zeros(2)
        directed = DirectedRows.NONE
        if squeezing:
            directed = DirectedRows.SHARED_SQUEEZE
            low = float(plan.normal_low.max())
            high = max(low, float(plan.normal_high.min()))
            squeeze_bounds = (np.array([low, 0.0]), np.array([high, 0.0]))
            squeeze_target[0] = min(max(float(plan.normal_target.mean()), low), high)
        elif carried:
            directed = DirectedRows.PER_HAND
            squeeze_bounds = (plan.normal_low.copy(), np.maximum(plan.normal_low, plan.normal_high))
            squeeze_target = np.clip(plan.normal_target, *squeeze_bounds)

        # CoM of robot (+ supported object weight) over the support centre: the carried mass
        carried_kg = 0.0
        if grasp is not None and grasp.mass_kg > 0:
            expected = plan.tangential - plan.normal_target[:, None] * normals  # the object's force on the hands
            carried_kg = min(max(-float(expected[:, 2].sum()) / GRAVITY, 0.0), grasp.mass_kg)
        #: the fraction of the object's weight on the hands (the REFERENCE CoM target's lean goes with it)
        self._carried_fraction = carried_kg / grasp.mass_kg if grasp is not None and grasp.mass_kg > 0 else 0.0

        # palms
        poses = None
        if target.hand_poses is not None:
            poses = np.asarray(target.hand_poses)
            if carried_grasp is not None:  # support / hook: the palms hold their contacts in the object frame
                # the lift waits for the palms to carry, and rises at most at the lift rate, only in a hook
                # (palms under a surface rise with the reference at once: withheld and rate-limited there
                # too, the table at 2.0 m, seed 2004, lifted 0.39 s instead of 2.35 s)
                hook = carried_grasp.mode is GraspMode.HOOK
                poses = self.contact_lock.targets(
                    data,
                    carried_grasp,
                    b.hand_sites,
                    poses,
                    self.regulator.carrying or not hook,
                    float(model.opt.timestep) if hook else 0.0,
                    self.regulator.beside_edge,
                )
            else:
                self.contact_lock.release()
        # the palm targets' feed-forward velocity: their finite difference over one step
        previous, self._previous_hands = self._previous_hands, None if poses is None else poses.copy()

        # the rows: dynamics block, foot corners and constraint, CoM, pelvis, palms, posture,
        # hand-force rows
        task_rows = self._compute_rows(data, target, poses, previous, plan, normals, directed, carried_kg)
        mass, bias, contact_jacobian, constraint, constraint_target = self._row_buffers[:5]
        rows, row_target, diagonal_target, squeeze_jacobian, com_error = self._row_buffers[5:]
        com_error = com_error.copy()

        # posture and regularisation (diagonal rows)
        diagonal_weight = self._diagonal_weight_hands if target.hand_poses is not None else self._diagonal_weight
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
        directed_forces = np.minimum(np.maximum(solution.directed_forces, squeeze_bounds[0]), squeeze_bounds[1])
        squeeze = np.full(2, directed_forces[0]) if squeezing else (directed_forces if carried else np.zeros(2))
        self.regulator.applied(squeeze)
        hand_forces = plan.tangential - squeeze[:, None] * normals
        if solution.status is QpStatus.FAILED:
            torque = self._last_torque.copy()
        else:
            torque = solution.torque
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
        """Writes this step's rows into :attr:`_row_buffers` in one call of the Rust core
        (``genhoi_core::stance_rows``) and returns the number of task rows (5, or 17 with palm
        targets): the robot block's inertia and bias (minus the object's known force and moment
        on the hands, ``plan``), the foot corners' point Jacobians, the frozen-feet constraint
        (Baumgarte), the CoM row (the support centre shifted for ``carried_kg``), the pelvis row
        (the target's roll/pitch at the current yaw), the palm rows toward ``poses (2, 4, 4)``
        (feed-forward: the finite difference from ``previous``, capped; with a shared squeeze the
        position error along ``normals`` dropped), the posture targets and the hand-force rows
        (``directed``). Reads MuJoCo's quantities of this state (:meth:`_update_dynamics`, the
        Jacobians in :attr:`_jacobians`)."""
        assert self._foot_position is not None  # frozen by reset
        self.com_target = self._com_target(target, self._carried_fraction)
        return self._rows.compute(
            self._full_mass, self._bias, data.qfrc_passive, data.qpos, data.qvel, data.xpos, data.xmat,
            data.site_xpos, data.site_xmat, data.subtree_com, self._jacobians, self._foot_position,
            self._foot_rotation, self.com_target, np.asarray(target.qpos, dtype=float),
            np.asarray(target.qvel, dtype=float), poses, previous, plan.tangential, plan.moment, normals,
            directed.value, carried_kg, *self._row_buffers,
        )  # fmt: skip

    def _com_target(self, target: StanceTarget, carried_fraction: float = 0.0) -> np.ndarray:
        """``(3,)`` the CoM row's target (world, m; :attr:`StanceGains.com_target`, ``REFERENCE_FOR_SQUEEZE`` as
        ``REFERENCE`` when :attr:`planned_grasp` is a squeeze, else as ``SUPPORT_CENTRE``): the support centre, or the
        horizontal CoM of the robot at ``target.qpos`` (MuJoCo's forward kinematics on a scratch ``MjData``)
        pulled toward the support centre until it lies ``com_reference_margin_m`` inside the support polygon,
        moved back toward the support centre as the hands take the object's weight (by ``carried_fraction``,
        the carried share of its mass: the lean is the reach's; holding the load the combined CoM returns over
        the centre). The core shifts it for a carried mass (the robot's own CoM then goes back by the
        object's moment)."""
        if self._reference_data is None or self.support_polygon is None:
            return self.support_center
        if self.gains.com_target is ComTarget.REFERENCE_FOR_SQUEEZE and self.planned_grasp is not GraspMode.SQUEEZE:
            return self.support_center
        scratch, b = self._reference_data, self.bindings
        scratch.qpos[b.robot_qpos] = target.qpos
        mujoco.mj_kinematics(self.model, scratch)
        mujoco.mj_comPos(self.model, scratch)
        reference = scratch.subtree_com[b.root_body]
        clamped = self.support_polygon.clamp_toward(self.support_center, reference, self.gains.com_reference_margin_m)
        lean = 1.0 - min(max(float(carried_fraction), 0.0), 1.0)
        out = self.support_center.copy()
        out[:2] += lean * (clamped - self.support_center[:2])
        return out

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
