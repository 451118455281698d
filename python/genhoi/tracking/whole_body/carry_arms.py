"""The arms while the legs walk with a held object (issue 14, ``carry``): a small torque-only controller of the
waist pitch and both arms that keeps the grasp.

The locomotion policy drives the legs and the waist yaw/roll; this controller gives the torques of the other 15
joints (:data:`~genhoi.tracking.policy.REFERENCE_JOINTS`: waist pitch, left arm 7, right arm 7), every physics step:

- **gravity**: MuJoCo's bias forces of those joints (``qfrc_bias``: the arms' own weight, Coriolis), plus each hand's
  half of the object's weight ``Jᵀ (m g / 2) ẑ`` (the palm contact site's translational Jacobian over the waist
  pitch and that arm's joints, :func:`mujoco.mj_jacSite`);
- **squeeze**: each palm pushes along its inward normal ``n`` (fixed in the torso frame from the switch on) with the
  force ``N`` that :class:`CarryArmGains` sizes as ``safety · m g / (2 μ)`` (at least ``min_squeeze_n``) plus the
  integral of the error between it and the mean normal force read back from MuJoCo's contacts (what wrist force
  sensors would give, :func:`~.grasp.read_hand_contacts`), clipped to ``[min_squeeze_n, max_squeeze_n]``:
  ``τ += J_iᵀ N n_i``;
- **palm impedance** relative to the torso: a spring-damper toward the palm contact frames' poses in the torso frame
  measured at the switch (:meth:`CarryArmController.reset`), with the palms' separation along the squeeze axis left
  free (the squeeze, not a position, sets it): the common motion of the two palms and their relative tangential
  offset are servoed, ``F = K_p e − K_d v`` (``v`` the palm velocity the arm joints make), the orientation likewise;
  the forces through the arm joints' columns only (the waist pitch holds its own posture);
- **waist pitch**: a PD toward its angle at the switch;
- small joint damping on the arms.

Forces N, torques N·m, lengths m; every quantity world frame unless named ``_torso``. Torques are not clipped here
(the caller clips the whole vector to ``ctrlrange``). Nothing is applied to the object: it is held by contact only.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import mujoco
import numpy as np

from ...errors import InvalidInputError, ShapeError
from ...validation import require_at_most, require_non_negative_fields, require_positive
from ..bindings import SceneBindings
from ..policy import G1_POLICY_DEFAULT_ANGLES, REFERENCE_JOINTS
from .frames import rotation_errors
from .grasp import GRAVITY, HandContactReading, unit_inward_normals

#: the torso body the arms hang from (the G1's), whose frame holds the palm targets
TORSO_BODY = "torso_link"
#: the waist pitch and each arm's joints, as indices into the robot's 29 joints (G1 order)
WAIST_PITCH = int(REFERENCE_JOINTS[0])
ARM_JOINTS = (np.arange(15, 22), np.arange(22, 29))


class Squeeze(enum.Enum):
    """Whether the palms hold the object (:meth:`CarryArmController.torques`)."""

    HOLD = "hold"  #: squeeze along the inward normals, carry the weight
    RELEASE = "release"  #: no squeeze, no weight: the palms follow their targets on every axis


class WaistLean(enum.Enum):
    """The waist pitch the carry holds."""

    #: as measured at the switch
    MEASURED = "measured"
    #: leaned back (about the waist pitch joint, the object moving with the torso) until the horizontal centre of
    #: mass of robot + object sits as far ahead of the pelvis as the robot's own at the locomotion policy's default
    #: pose: the policy was trained without a load in front, which it otherwise walks after (measured: a
    #: 0.25 m/s forward drift under zero command with the 2 kg box held at the chest)
    BALANCE = "balance"


@dataclass(frozen=True)
class CarryArmGains:
    """Gains of :class:`CarryArmController` (module docstring).

    Attributes:
        position_kp, position_kd: palm position stiffness (N/m) and damping (N·s/m), relative to the torso.
        orientation_kp, orientation_kd: palm orientation stiffness (N·m/rad) and damping (N·m·s/rad). Measured on
            the true carry trajectory (10 seeds): (16, 0.8) 10/10, the box 0.09–0.11 m from the target, tilt ≤ 5°;
            (8, 0.4) 10/10, 0.11–0.18 m, tilt ≤ 7° (through the pipeline a box tipped from 15° to 30° in the palms
            as the robot bent down with (8, 0.4)).
        joint_damping: arm joint damping (N·m·s/rad).
        waist_kp, waist_kd: waist pitch PD (N·m/rad, N·m·s/rad).
        safety_factor: the squeeze target is this multiple of the no-slip force ``m g / (2 μ)`` (-). The squeeze
            also sets how much moment about the squeeze axis the palms' contacts can hold (the object's weight
            hangs off the contact line): measured on the true carry trajectory (10 seeds), 7/10 at 2.0, 9/10 at
            3.5, 0/3 of the 2.0-misses at 5.0.
        min_squeeze_n, max_squeeze_n: bounds of the commanded squeeze per palm (N).
        integral_gain: integral gain on the squeeze error (1/s).
        integral_limit_n: bound of the integral correction (N).
        lean: how the waist pitch target is chosen at the switch (:class:`WaistLean`).
        max_lean_rad: the largest backward lean :attr:`WaistLean.BALANCE` may add to the measured waist pitch (rad).
        lean_ramp_s: the waist pitch target moves from the measured angle to the lean's by a smoothstep over this
            time (s; 0: at once).
    """

    position_kp: float = 400.0
    position_kd: float = 25.0
    orientation_kp: float = 16.0
    orientation_kd: float = 0.8
    joint_damping: float = 0.5
    waist_kp: float = 200.0
    waist_kd: float = 10.0
    safety_factor: float = 3.5
    min_squeeze_n: float = 15.0
    max_squeeze_n: float = 60.0
    integral_gain: float = 2.0
    integral_limit_n: float = 15.0
    lean: WaistLean = WaistLean.BALANCE
    max_lean_rad: float = 0.4
    lean_ramp_s: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "lean", WaistLean(self.lean))
        names = ("max_lean_rad", "lean_ramp_s", "position_kd", "orientation_kp", "orientation_kd", "joint_damping",
                 "waist_kd", "integral_gain", "integral_limit_n")  # fmt: skip
        require_non_negative_fields(self, names)
        for name in ("position_kp", "waist_kp", "safety_factor", "min_squeeze_n"):
            require_positive(name, getattr(self, name))
        require_at_most("min_squeeze_n", self.min_squeeze_n, "max_squeeze_n", self.max_squeeze_n)


class CarryArmController:
    """Waist pitch + arm torques that hold an object between the palms while the legs walk (module docstring).

    Args:
        model: the simulated model.
        bindings: the scene's indices.
        mass_kg: the held object's mass (kg; the task's digital twin).
        friction: hand–object friction assumed for the squeeze (-).
        gains: the gains.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        bindings: SceneBindings,
        mass_kg: float,
        friction: float,
        gains: CarryArmGains = CarryArmGains(),
    ):
        require_positive("friction", friction)
        if not np.isfinite(mass_kg) or mass_kg < 0:
            raise InvalidInputError(f"mass_kg: must be finite and >= 0, got {mass_kg}")
        self.model, self.bindings, self.gains = model, bindings, gains
        self.mass_kg, self.friction = float(mass_kg), float(friction)
        self.torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        if self.torso < 0:
            raise InvalidInputError(f"model: no body named '{TORSO_BODY}' (the arms' parent)")
        dof = bindings.joint_dof
        self._waist_dof = int(dof[WAIST_PITCH])
        self._arm_dofs = [dof[joints] for joints in ARM_JOINTS]
        self._jac_p = np.zeros((3, model.nv))
        self._jac_r = np.zeros((3, model.nv))
        self._integral = 0.0
        self._started = False
        #: the last step's squeeze command per palm (N) and the measured normal forces (N)
        self.squeeze_command = 0.0
        self.squeeze_measured = np.zeros(2)

    @property
    def squeeze_target(self) -> float:
        """``safety · m g / (2 μ)`` clipped to ``[min_squeeze_n, max_squeeze_n]`` (N)."""
        g = self.gains
        needed = g.safety_factor * self.mass_kg * GRAVITY / (2.0 * self.friction)
        return float(min(max(needed, g.min_squeeze_n), g.max_squeeze_n))

    def reset(self, data: mujoco.MjData, inward_normals: np.ndarray) -> None:
        """Takes the palms' current poses and ``inward_normals (2, 3)`` (world unit vectors from each palm into the
        object, [left, right]) into the torso frame: the targets of the hold; the waist pitch target is its
        current angle."""
        normals = unit_inward_normals(inward_normals)
        b = self.bindings
        rotation, origin = self._torso_frame(data)
        self.palm_position_torso = (data.site_xpos[b.hand_sites] - origin) @ rotation
        self.palm_rotation_torso = np.einsum("ji,hjk->hik", rotation, data.site_xmat[b.hand_sites].reshape(2, 3, 3))
        self.normals_torso = normals @ rotation
        self.waist_start = float(data.qpos[b.joint_qpos[WAIST_PITCH]])
        self.waist_target = self.waist_start
        if self.gains.lean is WaistLean.BALANCE:
            self.waist_target = self._balanced_waist(data)
        self._elapsed = 0.0
        self._integral = 0.0
        self._started = True

    def _balanced_waist(self, data: mujoco.MjData) -> float:
        """The waist pitch (rad) of :attr:`WaistLean.BALANCE`, by bisection between the measured angle and
        ``max_lean_rad`` behind it (a scratch copy of the state; the object's pose fixed in the torso frame)."""
        model, b = self.model, self.bindings
        scratch = mujoco.MjData(model)
        scratch.qpos[:] = data.qpos
        rotation, origin = self._torso_frame(data)
        has_object = b.has_object
        object_torso = (data.xipos[b.object_body] - origin) @ rotation if has_object else np.zeros(3)
        object_mass = float(model.body_mass[b.object_body]) if has_object else 0.0
        robot_mass = b.robot_mass
        yaw = data.xmat[b.root_body].reshape(3, 3)[:, 0]
        forward = np.array([yaw[0], yaw[1], 0.0]) / max(float(np.hypot(yaw[0], yaw[1])), 1e-9)
        waist_qpos = b.joint_qpos[WAIST_PITCH]

        def ahead(waist: float, joints: np.ndarray | None = None, load: bool = True) -> float:
            if joints is not None:
                scratch.qpos[b.joint_qpos] = joints
            scratch.qpos[waist_qpos] = waist
            mujoco.mj_kinematics(model, scratch)
            mujoco.mj_comPos(model, scratch)
            com = scratch.subtree_com[b.root_body] * robot_mass
            mass = robot_mass
            if load and has_object:
                torso_rotation = scratch.xmat[self.torso].reshape(3, 3)
                com = com + object_mass * (torso_rotation @ object_torso + scratch.xpos[self.torso])
                mass += object_mass
            return float((com / mass - scratch.xpos[b.root_body]) @ forward)

        measured = float(data.qpos[waist_qpos])
        target = ahead(float(G1_POLICY_DEFAULT_ANGLES[WAIST_PITCH]), G1_POLICY_DEFAULT_ANGLES, load=False)
        scratch.qpos[:] = data.qpos
        low = max(measured - self.gains.max_lean_rad, float(model.jnt_range[model.dof_jntid[self._waist_dof], 0]))
        high = measured
        if ahead(high) <= target:
            return measured
        if ahead(low) >= target:
            return low
        for _ in range(30):
            middle = 0.5 * (low + high)
            if ahead(middle) > target:
                high = middle
            else:
                low = middle
        return 0.5 * (low + high)

    def _torso_frame(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        return data.xmat[self.torso].reshape(3, 3), data.xpos[self.torso]

    def inward_normals(self, data: mujoco.MjData) -> np.ndarray:
        """``(2, 3)`` the squeeze directions now (world): the reset's normals carried with the torso."""
        rotation, _ = self._torso_frame(data)
        return self.normals_torso @ rotation.T

    def torques(
        self,
        data: mujoco.MjData,
        reading: HandContactReading,
        dt: float,
        palm_targets: np.ndarray | None = None,
        squeeze: Squeeze = Squeeze.HOLD,
    ) -> np.ndarray:
        """``(15,)`` torques (N·m, unclipped) of :data:`REFERENCE_JOINTS` for this physics step, given this step's
        hand–object contact ``reading`` and the physics timestep ``dt`` (s). Needs :meth:`reset` first; reads
        ``data``'s kinematics and ``qfrc_bias`` as the last ``mj_step`` left them.

        ``palm_targets (2, 4, 4)``: world poses of the palm contact frames to hold instead of the reset's (the
        put-down's moving targets). ``squeeze``: :attr:`Squeeze.HOLD` (default) or :attr:`Squeeze.RELEASE` (no
        squeeze and no weight feed-forward, the palms' separation servoed too: they open as the targets do)."""
        squeeze = Squeeze(squeeze)
        if not self._started:
            raise InvalidInputError("reset: call CarryArmController.reset before torques")
        model, b, g = self.model, self.bindings, self.gains
        rotation, origin = self._torso_frame(data)
        normals = self.normals_torso @ rotation.T
        # the squeeze: target + integral of (target − measured mean normal force), only while the palms touch
        for side in range(2):
            self.squeeze_measured[side] = max(0.0, -float(reading.force_on_hand[side] @ normals[side]))
        target = self.squeeze_target
        if reading.touching.any():
            force_error = target - float(self.squeeze_measured[reading.touching].mean())
            limit = g.integral_limit_n
            self._integral = float(np.clip(self._integral + g.integral_gain * force_error * dt, -limit, limit))
        holding = squeeze is Squeeze.HOLD
        force_n = float(np.clip(target + self._integral, g.min_squeeze_n, g.max_squeeze_n)) if holding else 0.0
        self.squeeze_command = force_n
        # palm impedance relative to the torso, the squeeze axis of the palms' separation left free while holding
        position = data.site_xpos[b.hand_sites]
        if palm_targets is None:
            target_position = self.palm_position_torso @ rotation.T + origin
            target_rotation = np.einsum("ij,hjk->hik", rotation, self.palm_rotation_torso)
        else:
            palm_targets = np.asarray(palm_targets, dtype=float)
            if palm_targets.shape != (2, 4, 4):
                raise ShapeError(f"palm_targets: expected (2, 4, 4), got {palm_targets.shape}")
            target_position, target_rotation = palm_targets[:, :3, 3], palm_targets[:, :3, :3]
        error = target_position - position
        if holding:
            common = 0.5 * (error[0] + error[1])
            difference = error[0] - error[1]
            axis = normals[0] - normals[1]
            axis /= max(float(np.linalg.norm(axis)), 1e-9)
            difference -= (difference @ axis) * axis
            error = np.stack([common + 0.5 * difference, common - 0.5 * difference])
        rotation_error = rotation_errors(target_rotation, data.site_xmat[b.hand_sites].reshape(2, 3, 3))
        qvel = data.qvel
        torque = np.zeros(len(REFERENCE_JOINTS))
        waist_column = 0
        weight = np.array([0.0, 0.0, 0.5 * self.mass_kg * GRAVITY if holding else 0.0])
        for side, site in enumerate(b.hand_sites):
            mujoco.mj_jacSite(model, data, self._jac_p, self._jac_r, int(site))
            arm = self._arm_dofs[side]
            jac_p, jac_r = self._jac_p[:, arm], self._jac_r[:, arm]
            velocity = jac_p @ qvel[arm]
            spin = jac_r @ qvel[arm]
            force = g.position_kp * error[side] - g.position_kd * velocity + force_n * normals[side] + weight
            moment = g.orientation_kp * rotation_error[side] - g.orientation_kd * spin
            columns = slice(1 + 7 * side, 8 + 7 * side)
            torque[columns] += jac_p.T @ force + jac_r.T @ moment
            torque[waist_column] += float(self._jac_p[:, self._waist_dof] @ weight)
        dofs = b.joint_dof[REFERENCE_JOINTS]
        torque += data.qfrc_bias[dofs]
        torque[1:] -= g.joint_damping * qvel[dofs[1:]]
        waist = float(data.qpos[b.joint_qpos[WAIST_PITCH]])
        self._elapsed += dt
        x = 1.0 if g.lean_ramp_s <= 0 else min(1.0, self._elapsed / g.lean_ramp_s)
        waist_target = self.waist_start + x * x * (3.0 - 2.0 * x) * (self.waist_target - self.waist_start)
        torque[waist_column] += g.waist_kp * (waist_target - waist) - g.waist_kd * float(qvel[self._waist_dof])
        return torque


__all__ = ["CarryArmController", "CarryArmGains", "Squeeze", "WaistLean"]
