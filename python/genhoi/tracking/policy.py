"""The ``policy`` controller: the pretrained holosoma G1 29-DoF locomotion policy (FastSAC,
ONNX, vendored in ``genhoi/assets/policies/g1_29dof_loco``) walks the lower body; a
closed-loop root-position tracking law turns the reference root path into its velocity
commands; the arms and the waist pitch track the reference.

The observation follows holosoma-inference 0.1.3 (``policies/base.py``, ``locomotion.py``): the
terms of ``actor_obs`` concatenated in alphabetical order, 100 values —
``actions`` (29, the last raw policy output), ``base_ang_vel`` (3, pelvis frame, ×0.25),
``command_ang_vel`` (1), ``command_lin_vel`` (2), ``cos_phase`` (2), ``dof_pos`` (29, q − q_default),
``dof_vel`` (29, ×0.05), ``projected_gravity`` (3, pelvis-frame [0, 0, −1]), ``sin_phase`` (2).
The gait phase starts at [0, π], advances 2π/(50 · 1 s) per policy step (wrapped to [−π, π)) and
is held at [π, π] while the command is below 0.01 (restarting from [0, π] when it rises again).
Joint targets are ``q_default + 0.25 · action`` (action clipped to ±100), tracked at the physics
rate by ``τ = kp (q_target − q) − kd q̇`` (kp, kd from the ONNX metadata) through the model's
motors, clipped to their ``ctrlrange``. The policy runs at 50 Hz, physics at 200 Hz.

Measured on the vendored G1 (``benches/bench_tracking.py``): with the arms raised forward
(hands ahead of the chest) and the waist pitched 0.2 rad it follows a 2 m straight root path and
stops without falling in 10/10 seeded trials, mean horizontal root error about 0.09 m (0.27 m
at most while walking, 0.03 m after stopping). Its limits: the policy was trained with the arms
at their defaults, so side-stepping degrades with the arms forward, and it falls within ~2 s
when the arms are stretched far forward (elbows straight, hands ~0.45 m ahead), and within
3–4 s in the tests' scripted squeeze-and-lift arm motion (with or without the box); use the
``assisted`` controller for those motions.
"""

from __future__ import annotations

import enum
import json
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from ..errors import FileFormatError, InvalidInputError
from .bindings import SceneBindings, lowest_point_height
from .controller import register_controller
from .reference import RootNoise, quat_to_matrix, wrap_angle, yaw_of
from .simulation import LoopContext, SimulatedController
from ..validation import require_non_negative, require_positive

POLICY_ASSETS = "assets/policies/g1_29dof_loco"
POLICY_FILE = "fastsac_g1_29dof.onnx"

#: holosoma's G1 default joint angles (``config_values/robot.py: g1_29dof.default_dof_angles``), rad.
G1_POLICY_DEFAULT_ANGLES = np.array(
    [-0.312, 0.0, 0.0, 0.669, -0.363, 0.0]
    + [-0.312, 0.0, 0.0, 0.669, -0.363, 0.0]
    + [0.0, 0.0, 0.0]
    + [0.2, 0.2, 0.0, 0.6, 0.0, 0.0, 0.0]
    + [0.2, -0.2, 0.0, 0.6, 0.0, 0.0, 0.0]
)
ACTION_SCALE = 0.25
POLICY_HZ = 50.0
PHYSICS_TIMESTEP = 0.005
GAIT_PERIOD_S = 1.0
STAND_COMMAND_THRESHOLD = 0.01
#: joint indices (G1 order) whose targets come from the reference: waist pitch + both arms
REFERENCE_JOINTS = np.array([14, *range(15, 29)])
#: the reference-driven joints whose gains ``upper_body_gain_scale`` multiplies: waist pitch,
#: shoulders and elbows (the wrists keep the metadata gains: stiffer, their explicit PD at 200 Hz
#: oscillates)
STIFFENED_JOINTS = np.array([14, 15, 16, 17, 18, 22, 23, 24, 25])


def default_policy_path() -> Path:
    """The vendored ONNX file."""
    return Path(str(resources.files("genhoi").joinpath(POLICY_ASSETS).joinpath(POLICY_FILE)))


@dataclass(frozen=True)
class PolicyModel:
    """An ONNX locomotion policy and the facts in its metadata.

    Attributes:
        path: the ONNX file.
        joint_names: ``dof_names`` of the metadata (29).
        kp, kd: ``(29,)`` PD gains of the metadata (N·m/rad, N·m·s/rad).
        command_ranges: ``command_ranges`` of the metadata, e.g. ``{"lin_vel_x": [-1, 1], ...}``.
    """

    path: Path
    joint_names: tuple[str, ...]
    kp: np.ndarray
    kd: np.ndarray
    command_ranges: dict

    @staticmethod
    def load(path: str | Path | None = None) -> PolicyModel:
        import onnxruntime

        path = Path(path) if path is not None else default_policy_path()
        try:
            options = onnxruntime.SessionOptions()
            options.intra_op_num_threads = 1
            options.inter_op_num_threads = 1
            session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
            metadata = session.get_modelmeta().custom_metadata_map
            model = PolicyModel(
                path=path,
                joint_names=tuple(json.loads(metadata["dof_names"])),
                kp=np.array(json.loads(metadata["kp"]), dtype=float),
                kd=np.array(json.loads(metadata["kd"]), dtype=float),
                command_ranges=json.loads(metadata["command_ranges"]),
            )
        except (OSError, KeyError, ValueError) as error:
            raise FileFormatError(f"policy_path: {path} is not a holosoma locomotion ONNX ({error})") from error
        except Exception as error:  # onnxruntime raises its own exception types
            raise FileFormatError(f"policy_path: {path} could not be loaded by onnxruntime ({error})") from error
        object.__setattr__(model, "_session", session)
        inputs = session.get_inputs()
        if len(inputs) != 1 or list(inputs[0].shape) != [1, 100]:
            raise FileFormatError(f"policy_path: expected one input of shape [1, 100], got {[i.shape for i in inputs]}")
        return model

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Raw action ``(29,)`` for an observation ``(100,)``."""
        session = self._session  # type: ignore[attr-defined]
        output = session.run(None, {"actor_obs": observation.astype(np.float32).reshape(1, -1)})[0]
        return np.asarray(output, dtype=float).reshape(-1)


class UpperBodyObservation(enum.Enum):
    """What the policy observes of the reference-driven joints (waist pitch, arms)."""

    #: their measured angles and velocities
    REAL = "real"
    #: the policy's default angles and zero velocity (the upper body is hidden from it)
    DEFAULT = "default"


@dataclass(frozen=True)
class RootTrackingLaw:
    """Velocity commands from the root-position error, in the pelvis yaw frame:

    e = R_yawᵀ (p_ref − p) (pelvis yaw frame), e_ψ = wrap(yaw_ref − yaw)
    v_cmd = clip(position_gain · e + integral_gain · ∫e dt + feedforward · R_yawᵀ v_ref, ±max_speed)
    ω_cmd = clip(yaw_gain · e_ψ + integral_gain · ∫e_ψ dt + feedforward · ω_ref,z, ±max_yaw_rate)

    and both zero while the horizontal error is below ``deadband_m``, the yaw error below
    ``yaw_deadband_rad`` and the reference is at rest (the policy then stands). Gains 1/s and
    1/s², speeds m/s and rad/s; the limits are also clipped to the policy's command ranges.

    The feed-forward gain above 1 compensates the policy walking slower than commanded with
    the arms raised (about 0.3 m/s at a 0.5 m/s command); with gains (2, 1) instead of
    (3, 1.5) the mean error on the 2 m path was 0.11 m instead of 0.08 m. The optional integral
    terms (each clamped to ±``integral_limit``) target the steady velocity bias the policy shows
    with the upper body away from its default; they are off by default (on the 2 m path they
    wound up and raised the mean error from 0.11 to 0.16 m). The integrals live in the caller's
    ``integral`` array ``[∫e_x, ∫e_y, ∫e_ψ]``, updated in place.
    """

    position_gain: float = 3.0
    yaw_gain: float = 1.5
    feedforward: float = 1.5
    max_speed: float = 1.0
    max_yaw_rate: float = 0.8
    deadband_m: float = 0.03
    yaw_deadband_rad: float = 0.05
    integral_gain: float = 0.0
    integral_limit: float = 0.3

    def command(
        self,
        position: np.ndarray,
        yaw: float,
        reference_position: np.ndarray,
        reference_yaw: float,
        reference_velocity: np.ndarray,
        reference_yaw_rate: float,
        ranges: dict,
        integral: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, float]:
        """``(command_lin_vel (2,), command_ang_vel)`` in the pelvis yaw frame; ``dt`` (s) since
        the previous call (for the integrals)."""
        cos, sin = np.cos(yaw), np.sin(yaw)
        to_body = np.array([[cos, sin], [-sin, cos]])
        error = to_body @ (reference_position[:2] - position[:2])
        yaw_error = float(wrap_angle(reference_yaw - yaw))
        feedforward = self.feedforward * (to_body @ reference_velocity[:2])
        at_rest = np.linalg.norm(reference_velocity[:2]) < STAND_COMMAND_THRESHOLD and abs(reference_yaw_rate) < 0.01
        if at_rest and np.linalg.norm(error) < self.deadband_m and abs(yaw_error) < self.yaw_deadband_rad:
            return np.zeros(2), 0.0
        if self.integral_gain > 0:
            limit = self.integral_limit / self.integral_gain
            integral[:2] = np.clip(integral[:2] + error * dt, -limit, limit)
            integral[2] = np.clip(integral[2] + yaw_error * dt, -limit, limit)
        linear = self.position_gain * error + self.integral_gain * integral[:2] + feedforward
        speed = np.linalg.norm(linear)
        if speed > self.max_speed:
            linear *= self.max_speed / speed
        linear[0] = np.clip(linear[0], *ranges.get("lin_vel_x", (-1.0, 1.0)))
        linear[1] = np.clip(linear[1], *ranges.get("lin_vel_y", (-1.0, 1.0)))
        angular = self.yaw_gain * yaw_error + self.integral_gain * integral[2] + self.feedforward * reference_yaw_rate
        angular = float(np.clip(angular, -self.max_yaw_rate, self.max_yaw_rate))
        angular = float(np.clip(angular, *ranges.get("ang_vel_yaw", (-1.0, 1.0))))
        return linear, angular


@dataclass
class PolicyController(SimulatedController):
    """Pretrained G1 locomotion policy for the lower body (see the module docstring).

    The robot starts at the reference's first root position and yaw, legs (and waist yaw/roll)
    at the policy's default angles, arms and waist pitch at the reference, lowered onto the
    floor; with a ``seed`` its joints are perturbed by up to ``initial_joint_noise_rad``.
    The policy commands legs and waist yaw/roll; waist pitch and arms get the reference, with
    the metadata PD gains times ``upper_body_gain_scale`` plus, if ``upper_body_gravity``,
    MuJoCo's gravity/bias torque of those joints (to hold an object).

    Attributes:
        policy_path: ONNX file (default: the vendored holosoma FastSAC policy).
        tracking: the root tracking law.
        root_noise: root-tracking noise added to the reference the law tracks (default none).
        initial_joint_noise_rad: uniform perturbation of the initial joints (rad).
        upper_body_gain_scale: multiplies kp/kd of waist pitch, shoulders and elbows
            (:data:`STIFFENED_JOINTS`).
        upper_body_gravity: add the gravity/bias feed-forward on the reference-driven joints.
    """

    policy_path: str | Path | None = None
    tracking: RootTrackingLaw = field(default_factory=RootTrackingLaw)
    root_noise: RootNoise = field(default_factory=RootNoise)
    initial_joint_noise_rad: float = 0.02
    upper_body_gain_scale: float = 2.0
    upper_body_gravity: bool = True
    upper_body_observation: UpperBodyObservation = UpperBodyObservation.REAL
    hold_s: float = 2.0
    record_hz: float = 100.0
    stop_on_fall: bool = True

    name = "policy"
    timestep = PHYSICS_TIMESTEP
    control_hz = POLICY_HZ

    def __post_init__(self) -> None:
        self._dataclass_post_init(tracking=RootTrackingLaw, root_noise=RootNoise)
        require_non_negative("initial_joint_noise_rad", self.initial_joint_noise_rad)
        require_positive("upper_body_gain_scale", self.upper_body_gain_scale)
        self.policy = PolicyModel.load(self.policy_path)

    def config(self) -> dict:
        return {
            **super().config(),
            "policy_path": str(self.policy.path),
            "tracking": asdict(self.tracking),
            "root_noise": asdict(self.root_noise),
            "initial_joint_noise_rad": self.initial_joint_noise_rad,
            "upper_body_gain_scale": self.upper_body_gain_scale,
            "upper_body_gravity": self.upper_body_gravity,
        }

    # -- hooks -----------------------------------------------------------------------------
    def start(self, context: LoopContext) -> None:
        model, data, b, reference = context.model, context.data, context.bindings, context.reference
        if tuple(context.spec.joint_names) != self.policy.joint_names:
            raise InvalidInputError("spec: the robot's joints differ from the policy's dof_names")
        self._decimation = max(1, round(1.0 / (POLICY_HZ * model.opt.timestep)))
        joints = G1_POLICY_DEFAULT_ANGLES.copy()
        joints[REFERENCE_JOINTS] = reference.qpos[0, 7:][REFERENCE_JOINTS]
        joints += context.rng.uniform(-1.0, 1.0, len(joints)) * self.initial_joint_noise_rad
        place_standing(model, data, b, reference.qpos[0], joints)
        count = len(reference.times)
        self._offsets = self.root_noise.sample(context.rng, float(model.opt.timestep), count)
        self.core = LocomotionCore(self.policy, self.upper_body_gain_scale, self.upper_body_observation)
        self.core.reset(joints)
        self._command = (np.zeros(2), 0.0)
        #: the last run's velocity commands, one ``(v_x, v_y, ω_z)`` per policy step
        self.commands: list[tuple[float, float, float]] = []
        self._integral = np.zeros(3)

    def control(self, context: LoopContext, step: int) -> None:
        data, b = context.data, context.bindings
        if step % self._decimation == 0:
            self._policy_step(context, step)
        torque = self.core.torques(data, b, self.upper_body_gravity)
        data.ctrl[b.actuator] = np.clip(torque, b.ctrl_low, b.ctrl_high)

    def _policy_step(self, context: LoopContext, step: int) -> None:
        data, b, reference = context.data, context.bindings, context.reference
        quat = data.qpos[b.root_qpos[3:]]
        position = data.qpos[b.root_qpos[:3]]
        offset = self._offsets[step]
        target_position = reference.qpos[step, :3] + np.array([offset[0], offset[1], 0.0])
        target_yaw = float(yaw_of(reference.qpos[step, 3:7])) + offset[2]
        linear, angular = self.tracking.command(
            position,
            float(yaw_of(quat)),
            target_position,
            target_yaw,
            reference.root_velocity[step],
            float(reference.root_angular_velocity[step, 2]),
            self.policy.command_ranges,
            self._integral,
            1.0 / POLICY_HZ,
        )
        self._command = (linear, angular)
        self.commands.append((float(linear[0]), float(linear[1]), angular))
        self.core.step(data, b, linear, angular, reference.qpos[step, 7:][REFERENCE_JOINTS])


class LocomotionCore:
    """The walking core of the holosoma policy, shared by the ``policy`` and ``whole_body``
    controllers: gait phase, the 100-value observation, the ONNX action and the joint PD torques
    (see the module docstring for the conventions).

    The policy commands the legs and the waist yaw/roll; the waist pitch and the arms
    (:data:`REFERENCE_JOINTS`) get targets from the caller, with the metadata gains times
    ``upper_body_gain_scale`` on :data:`STIFFENED_JOINTS`.

    Attributes:
        target: ``(29,)`` current joint targets (rad, G1 order).
        phase: ``(2,)`` gait phase (rad).
        standing: whether the phase is held (command below the stand threshold).
    """

    def __init__(
        self,
        policy: PolicyModel,
        upper_body_gain_scale: float = 2.0,
        upper_body_observation: UpperBodyObservation = UpperBodyObservation.REAL,
    ):
        self.policy = policy
        self.upper_body_observation = upper_body_observation
        self.kp = policy.kp.copy()
        self.kd = policy.kd.copy()
        self.kp[STIFFENED_JOINTS] *= upper_body_gain_scale
        self.kd[STIFFENED_JOINTS] *= upper_body_gain_scale
        self.phase_step = 2.0 * np.pi / (POLICY_HZ * GAIT_PERIOD_S)
        self.reset(G1_POLICY_DEFAULT_ANGLES)

    def reset(self, joints: np.ndarray) -> None:
        """Starts a walk from standing with joint targets ``joints (29,)`` (rad)."""
        self.target = np.array(joints, dtype=float)
        self.last_action = np.zeros(len(self.target))
        self.phase = np.array([0.0, np.pi])
        self.standing = False

    def step(
        self,
        data: mujoco.MjData,
        bindings: SceneBindings,
        linear: np.ndarray,
        angular: float,
        upper_body_targets: np.ndarray,
    ) -> None:
        """One policy step (at :data:`POLICY_HZ`): advances the phase for the command
        ``(linear (2,) m/s, angular rad/s)`` (pelvis yaw frame), runs the policy and sets
        :attr:`target`, with ``upper_body_targets (15,)`` (rad) on :data:`REFERENCE_JOINTS`."""
        b = bindings
        self._advance_phase(linear, angular)
        quat = data.qpos[b.root_qpos[3:]]
        rotation = quat_to_matrix(quat)
        q = data.qpos[b.joint_qpos].copy()
        qd = data.qvel[b.joint_dof].copy()
        if self.upper_body_observation is UpperBodyObservation.DEFAULT:
            q[REFERENCE_JOINTS] = G1_POLICY_DEFAULT_ANGLES[REFERENCE_JOINTS]
            qd[REFERENCE_JOINTS] = 0.0
        observation = np.concatenate(
            [
                self.last_action,  # actions
                data.qvel[b.root_dof[3:]] * 0.25,  # base_ang_vel (pelvis frame)
                [angular],  # command_ang_vel
                linear,  # command_lin_vel
                np.cos(self.phase),  # cos_phase
                q - G1_POLICY_DEFAULT_ANGLES,  # dof_pos
                qd * 0.05,  # dof_vel
                rotation.T @ np.array([0.0, 0.0, -1.0]),  # projected_gravity
                np.sin(self.phase),  # sin_phase
            ]
        )
        action = np.clip(self.policy.act(observation), -100.0, 100.0)
        self.last_action = action
        target = G1_POLICY_DEFAULT_ANGLES + ACTION_SCALE * action
        target[REFERENCE_JOINTS] = upper_body_targets
        self.target = target

    def torques(self, data: mujoco.MjData, bindings: SceneBindings, upper_body_gravity: bool = True) -> np.ndarray:
        """``(29,)`` PD torques toward :attr:`target` (N·m, G1 order, not clipped), plus MuJoCo's
        bias torque (``qfrc_bias``) on :data:`REFERENCE_JOINTS` if ``upper_body_gravity``."""
        b = bindings
        q = data.qpos[b.joint_qpos]
        qd = data.qvel[b.joint_dof]
        torque = self.kp * (self.target - q) - self.kd * qd
        if upper_body_gravity:
            torque[REFERENCE_JOINTS] += data.qfrc_bias[b.joint_dof[REFERENCE_JOINTS]]
        return torque

    def _advance_phase(self, linear: np.ndarray, angular: float) -> None:
        phase = self.phase + self.phase_step
        self.phase = np.fmod(phase + np.pi, 2.0 * np.pi) - np.pi
        if np.linalg.norm(linear) < STAND_COMMAND_THRESHOLD and abs(angular) < STAND_COMMAND_THRESHOLD:
            self.phase = np.array([np.pi, np.pi])
            self.standing = True
        elif self.standing:
            self.phase = np.array([0.0, np.pi])
            self.standing = False


def place_standing(
    model: mujoco.MjModel, data: mujoco.MjData, bindings: SceneBindings, root_qpos: np.ndarray, joints: np.ndarray
) -> None:
    """Sets the robot's start state: root at ``root_qpos[:3]`` with only its yaw kept
    (``root_qpos[3:7]`` wxyz), joints ``(29,)`` (rad), zero velocity, lowered so that its lowest
    colliding geom is 0.5 mm above the floor (z = 0)."""
    b = bindings
    start = np.array(root_qpos, dtype=float)[: 7 + len(joints)].copy()
    yaw = float(yaw_of(start[3:7]))
    start[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    start[7:] = joints
    data.qpos[b.robot_qpos] = start
    data.qvel[:] = 0.0
    # lower the robot onto the floor: its lowest colliding geom touches z = 0
    mujoco.mj_kinematics(model, data)
    robot_geoms = _robot_collision_geoms(model, b.root_body)
    data.qpos[b.root_qpos[2]] -= lowest_point_height(model, data, robot_geoms) - 0.0005


def _robot_collision_geoms(model, root_body: int) -> np.ndarray:
    bodies = [body for body in range(model.nbody) if _descends_from(model, body, root_body)]
    geoms = np.flatnonzero(np.isin(model.geom_bodyid, bodies) & ((model.geom_contype | model.geom_conaffinity) > 0))
    return geoms


def _descends_from(model, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = model.body_parentid[body]
    return body == ancestor


register_controller("policy", PolicyController)

__all__ = [
    "G1_POLICY_DEFAULT_ANGLES",
    "LocomotionCore",
    "PolicyController",
    "PolicyModel",
    "RootTrackingLaw",
    "default_policy_path",
    "place_standing",
]
