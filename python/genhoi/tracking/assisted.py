"""The ``assisted`` controller: joint-space PD on every joint plus a spring–damper wrench that
holds the pelvis on the reference root pose.

**This is an evaluation aid, not a balance controller.** The root wrench is an external force
that no real robot has; it makes any reference (walking, squatting, kneeling, bending) trackable
so that what is evaluated is the *trajectory* — whether the hands reach the object, squeeze it
and lift it — rather than a locomotion policy. Use the ``policy`` controller for a real lower
body.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from ..errors import InvalidInputError
from .controller import register_controller
from .reference import RootNoise, quat_multiply, yaw_quat
from .simulation import LoopContext, SimulatedController
from ..validation import require_non_negative_array, require_non_negative_fields

GRAVITY = 9.81


def _g1_joint_gains() -> tuple[np.ndarray, np.ndarray]:
    """Default PD gains for the 29 G1 joints (N·m/rad, N·m·s/rad), by group:
    legs hip/knee 300/10, ankles 120/4, waist 300/10, shoulders/elbows 250/5, wrist roll 80/2,
    wrist pitch/yaw 40/1 (their motors saturate at 5 N·m); the motors' ``ctrlrange`` (25 N·m at
    the shoulders) is the real limit.

    The arm damping is deliberately low: the damping is explicit, and against a squeezed object
    the hand's effective inertia is small, so shoulder/elbow damping of 10 made the hand–object
    normal force chatter between 0 and 80 N and the scripted box squeeze-and-lift (tests) failed
    in 5 of 6 grip variants; 250/5 lifted in 5 of 6 (the sixth lifted 2.4 cm)."""
    leg = [300, 300, 300, 300, 120, 120]
    arm = [250, 250, 250, 250, 80, 40, 40]
    kp = np.array(leg + leg + [300, 300, 300] + arm + arm, dtype=float)
    kd = np.array([10, 10, 10, 10, 4, 4] * 2 + [10, 10, 10] + [5, 5, 5, 5, 2, 1, 1] * 2, dtype=float)
    return kp, kd


@dataclass(frozen=True)
class RootSpringGains:
    """Spring–damper wrench on the pelvis toward the reference root pose.

    force = position_stiffness · (p_ref − p) + position_damping · (v_ref − v) + weight_support · m g ẑ
    torque = orientation_stiffness · rotvec(R_ref Rᵀ) + orientation_damping · (ω_ref − ω)

    Units: N/m, N·s/m, N·m/rad, N·m·s/rad; ``weight_support`` is the fraction of the robot's
    weight (m g, m = total robot mass) carried as a constant upward feed-forward force. The
    wrench is applied at the pelvis frame origin. The damping is explicit (applied before
    each step), so it is bounded by the small effective inertia of the PD-held pelvis: with the
    500 Hz physics an orientation damping of 60 N·m·s/rad already oscillates; 25 is stable.
    """

    position_stiffness: float = 3000.0
    position_damping: float = 600.0
    orientation_stiffness: float = 1000.0
    orientation_damping: float = 25.0
    weight_support: float = 1.0

    def __post_init__(self) -> None:
        require_non_negative_fields(self, asdict(self))


@dataclass
class AssistedController(SimulatedController):
    """Joint PD toward the reference + root spring–damper wrench (an evaluation aid, not a
    balance controller; see the module docstring).

    Every physics step (the MJCF's 500 Hz): joint torques
    ``τ = kp (q_ref − q) + kd (q̇_ref − q̇) + τ_bias`` through the model's motors, clipped to their
    ``ctrlrange``, where ``τ_bias`` is MuJoCo's gravity/Coriolis term of each joint (``qfrc_bias``);
    and the :class:`RootSpringGains` wrench on the pelvis (``qfrc_applied``). With ``root_noise``
    the root target is offset by seeded Ornstein–Uhlenbeck noise (:class:`RootNoise`), the
    root-tracking error the paper names as its main failure cause.

    Attributes:
        joint_kp, joint_kd: ``(29,)`` gains (default :func:`_g1_joint_gains`).
        root_gains: the root wrench gains.
        root_noise: root-tracking noise (default none).
        hold_s: simulated time after the trajectory's end, holding its last frame (s).
        record_hz: rate of the recorded rollout (Hz).
        stop_on_fall: stop simulating once the fall rule triggers.
    """

    joint_kp: np.ndarray | None = None
    joint_kd: np.ndarray | None = None
    root_gains: RootSpringGains = field(default_factory=RootSpringGains)
    root_noise: RootNoise = field(default_factory=RootNoise)
    hold_s: float = 2.0
    record_hz: float = 100.0
    stop_on_fall: bool = True

    name = "assisted"

    def __post_init__(self) -> None:
        self._dataclass_post_init(root_gains=RootSpringGains, root_noise=RootNoise)
        default_kp, default_kd = _g1_joint_gains()
        self.joint_kp = default_kp if self.joint_kp is None else require_non_negative_array("joint_kp", self.joint_kp)
        self.joint_kd = default_kd if self.joint_kd is None else require_non_negative_array("joint_kd", self.joint_kd)

    def joint_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """``(joint_kp, joint_kd)``, each ``(29,)``: set by ``__post_init__`` (defaults filled in)."""
        if self.joint_kp is None or self.joint_kd is None:
            raise InvalidInputError("joint_kp, joint_kd: unset (the dataclass was not initialised)")
        return self.joint_kp, self.joint_kd

    def config(self) -> dict:
        joint_kp, joint_kd = self.joint_gains()
        return {
            **super().config(),
            "joint_kp": joint_kp.tolist(),
            "joint_kd": joint_kd.tolist(),
            "root_gains": asdict(self.root_gains),
            "root_noise": asdict(self.root_noise),
        }

    # -- hooks -----------------------------------------------------------------------------
    def start(self, context: LoopContext) -> None:
        b, data, reference = context.bindings, context.data, context.reference
        joint_kp, joint_kd = self.joint_gains()
        if len(joint_kp) != len(b.joint_dof) or len(joint_kd) != len(b.joint_dof):
            raise InvalidInputError(f"joint_kp, joint_kd: expected {len(b.joint_dof)} gains each")
        data.qpos[b.robot_qpos] = reference.qpos[0]
        data.qvel[b.root_dof[:3]] = reference.root_velocity[0]
        data.qvel[b.root_dof[3:]] = _world_to_local(reference.qpos[0, 3:7], reference.root_angular_velocity[0])
        data.qvel[b.joint_dof] = reference.joint_velocity[0]
        count = len(reference.times)
        dt = float(context.model.opt.timestep)
        offsets = self.root_noise.sample(context.rng, dt, count)
        target_position = reference.qpos[:, :3].copy()
        target_position[:, :2] += offsets[:, :2]
        target_quat = quat_multiply(yaw_quat(offsets[:, 2]), reference.qpos[:, 3:7])
        self._target_position = target_position
        self._target_quat = np.ascontiguousarray(target_quat)
        self._weight = np.array([0.0, 0.0, self.root_gains.weight_support * context.bindings.robot_mass * GRAVITY])
        self._error = np.zeros(3)

    def control(self, context: LoopContext, step: int) -> None:
        model, data, b, reference = context.model, context.data, context.bindings, context.reference
        # joints
        q = data.qpos[b.joint_qpos]
        qd = data.qvel[b.joint_dof]
        torque = (
            self.joint_kp * (reference.qpos[step, 7:] - q)
            + self.joint_kd * (reference.joint_velocity[step] - qd)
            + data.qfrc_bias[b.joint_dof]
        )
        data.ctrl[b.actuator] = np.clip(torque, b.ctrl_low, b.ctrl_high)
        # root wrench
        gains = self.root_gains
        position = data.qpos[b.root_qpos[:3]]
        quat = data.qpos[b.root_qpos[3:]]
        velocity = data.qvel[b.root_dof[:3]]
        rotation = data.xmat[b.root_body].reshape(3, 3)
        angular = rotation @ data.qvel[b.root_dof[3:]]  # free-joint angular velocity is body-frame
        force = (
            gains.position_stiffness * (self._target_position[step] - position)
            + gains.position_damping * (reference.root_velocity[step] - velocity)
            + self._weight
        )
        mujoco.mju_subQuat(self._error, self._target_quat[step], quat)  # current · exp(error) = target
        error = rotation @ self._error  # body → world frame
        torque = gains.orientation_stiffness * error + gains.orientation_damping * (
            reference.root_angular_velocity[step] - angular
        )
        data.qfrc_applied[:] = 0.0
        mujoco.mj_applyFT(model, data, force, torque, data.xpos[b.root_body], b.root_body, data.qfrc_applied)


def _world_to_local(quat: np.ndarray, vector: np.ndarray) -> np.ndarray:
    w, x, y, z = quat
    rotation = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return rotation.T @ vector


register_controller("assisted", AssistedController)

__all__ = ["AssistedController", "RootSpringGains"]
