"""``sim`` motion source: emulates GVHMR + GMR recovering the demonstrator's motion from video.

It reads the simulated demonstrator's **true** trajectory (``ground_truth.json``, which only
emulators and evaluation may read) and corrupts it with the seeded **monocular recovery error
model** :class:`MonocularErrorModel`. This is the raw motion that a raw-tracking baseline
(ExoActor-style) would track; genhoi's optimizer then corrects the terminal hand poses.

Error model (all random draws from ``numpy.random.default_rng(seed)``; frame ``t``, true root
position ``p_t``, true planar root path ``xy_t``, arc length travelled ``a_t = Σ_k≤t |xy_k − xy_k−1|``
(m), true root yaw ``ψ_t``):

- **global root-path scale** ``s ~ U(scale_range)`` (default 0.7–1.3): the depth/scale
  ambiguity of monocular video. Only the horizontal root displacement from the first frame is
  scaled; the root height and the hand heights are not, because the recovered body keeps its
  (prior) size and stands on the estimated ground plane: a monocular method mis-judges *how far*
  the person walked, not how tall they are.
- **yaw drift growing along the path** ``δψ_t = ω a_t`` with ``ω ~ N(0, yaw_drift_std)`` (rad per
  metre walked): added to the root yaw, and the path increments are rotated by it
  (``xy'_t = xy_0 + s Σ_k≤t R(δψ_k)(xy_k − xy_k−1)``), like heading drift in odometry.
- **lateral drift growing along the path** ``ℓ_t = κ a_t`` with ``κ ~ N(0, lateral_drift_std)`` (m
  per metre walked), along the true heading's left normal ``(−sin ψ_t, cos ψ_t)``.
- **root height bias** ``~ N(0, root_height_bias_std)`` (m), constant.
- **per-frame jitter** of the root position ``~ N(0, root_jitter_std)`` per axis (m) and of the root
  orientation, a rotation vector ``~ N(0, root_rotation_jitter_std)`` per axis (rad, body frame).
- **per-joint noise**: a constant bias per joint ``~ N(0, joint_bias_std)`` plus per-frame jitter
  ``~ N(0, joint_jitter_std)`` (rad); then, if joint limits are given, clipping to them (GMR
  respects the robot's limits).

The first frame's horizontal position is kept (the start pose is known in the digital twin).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidInputError
from ..robot import Robot
from ..trajectory import Trajectory
from ..rotations import path_length, quat_from_rotvec, quat_from_yaw, quat_multiply, rotate_xy, yaw_of_quat
from .ground_truth import GroundTruth
from ..sources.motion_source import MotionSource
from ..trajectory import MOTION_FPS
from ..validation import require_non_negative_fields

if TYPE_CHECKING:  # pragma: no cover
    from ..video import Video


class JointLimitHandling(Enum):
    """What :class:`SimMotionSource` does with joints pushed past the robot's limits by the noise."""

    CLIP = "clip"  #: clip to the limits (GMR respects them)
    KEEP = "keep"  #: leave them (e.g. to measure the raw noise)


@dataclass(frozen=True)
class MonocularErrorModel:
    """Parameters of the monocular recovery error model (see the module docstring).

    Units: ``scale_range`` unitless; ``yaw_drift_std`` rad/m; ``lateral_drift_std`` m/m;
    heights and jitter of the root m; rotations and joints rad.
    """

    scale_range: tuple[float, float] = (0.7, 1.3)
    yaw_drift_std: float = 0.05
    lateral_drift_std: float = 0.05
    root_height_bias_std: float = 0.02
    root_jitter_std: float = 0.005
    root_rotation_jitter_std: float = 0.01
    joint_bias_std: float = 0.03
    joint_jitter_std: float = 0.01

    def __post_init__(self) -> None:
        low, high = self.scale_range
        if not (0 < low <= high) or not np.isfinite(high):
            raise InvalidInputError(f"scale_range: need 0 < low <= high, got {self.scale_range}")
        require_non_negative_fields(
            self,
            (
                "yaw_drift_std",
                "lateral_drift_std",
                "root_height_bias_std",
                "root_jitter_std",
                "root_rotation_jitter_std",
                "joint_bias_std",
                "joint_jitter_std",
            ),
        )

    @classmethod
    def exact(cls) -> MonocularErrorModel:
        """No error at all (scale 1, every deviation 0)."""
        return cls((1.0, 1.0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class SampledErrors:
    """The error values one emulation drew.

    Attributes:
        scale: root-path scale ``s``.
        yaw_drift: ``ω`` (rad per metre walked).
        lateral_drift: ``κ`` (m per metre walked).
        root_height_bias: m.
        joint_bias: ``(n,)`` rad.
        path_length: true arc length ``a_T`` of the root path (m).
    """

    scale: float
    yaw_drift: float
    lateral_drift: float
    root_height_bias: float
    joint_bias: np.ndarray = field(repr=False)
    path_length: float = 0.0


def emulate_recovery(
    trajectory: Trajectory,
    model: MonocularErrorModel = MonocularErrorModel(),
    rng: np.random.Generator | int = 0,
    joint_limits: np.ndarray | None = None,
) -> tuple[Trajectory, SampledErrors]:
    """Corrupts a true trajectory with ``model`` (module docstring); returns the recovered
    trajectory (same fps and length) and the sampled error values.

    Args:
        trajectory: true motion ``qpos (T, 7 + n)``.
        model: the error model.
        rng: a generator or a seed.
        joint_limits: ``(n, 2)`` [low, high] rad to clip the joints to, or ``None``.
    """
    rng = np.random.default_rng(rng)
    qpos = trajectory.qpos
    count, joints = len(qpos), qpos.shape[1] - 7
    scale = float(rng.uniform(*model.scale_range))
    yaw_drift = float(rng.normal(0.0, model.yaw_drift_std))
    lateral_drift = float(rng.normal(0.0, model.lateral_drift_std))
    height_bias = float(rng.normal(0.0, model.root_height_bias_std))
    joint_bias = rng.normal(0.0, model.joint_bias_std, joints)
    root_jitter = rng.normal(0.0, model.root_jitter_std, (count, 3))
    rotation_jitter = rng.normal(0.0, model.root_rotation_jitter_std, (count, 3))
    joint_jitter = rng.normal(0.0, model.joint_jitter_std, (count, joints))

    xy = qpos[:, :2]
    travelled = path_length(xy)
    yaw_error = yaw_drift * travelled
    increments = rotate_xy(np.diff(xy, axis=0), yaw_error[1:])
    displacement = scale * np.concatenate([np.zeros((1, 2)), np.cumsum(increments, axis=0)])
    heading = yaw_of_quat(qpos[:, 3:7])
    left_normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)

    out = qpos.copy()
    out[:, :2] = xy[0] + displacement + (lateral_drift * travelled)[:, None] * left_normal
    out[:, 2] += height_bias
    out[:, :3] += root_jitter
    quat = quat_multiply(quat_from_yaw(yaw_error), qpos[:, 3:7])
    out[:, 3:7] = quat_multiply(quat, quat_from_rotvec(rotation_jitter))
    out[:, 7:] += joint_bias + joint_jitter
    if joint_limits is not None:
        limits = np.asarray(joint_limits, dtype=float)
        if limits.shape != (joints, 2):
            raise InvalidInputError(f"joint_limits: expected ({joints}, 2), got {limits.shape}")
        out[:, 7:] = np.clip(out[:, 7:], limits[:, 0], limits[:, 1])
    errors = SampledErrors(scale, yaw_drift, lateral_drift, height_bias, joint_bias, float(travelled[-1]))
    return Trajectory(out, trajectory.fps, trajectory.joint_names), errors


class SimMotionSource(MotionSource):
    """Offline emulator of GVHMR + GMR (module docstring: what it emulates, the error model).

    Args:
        ground_truth: the demonstrator's :class:`GroundTruth`, or the path of its
            ``ground_truth.json`` (or of the folder holding it).
        trajectory: alternatively, the true trajectory itself.
        errors: the :class:`MonocularErrorModel` (default parameters as documented).
        seed: seed of the error draws; every :meth:`recover` call with the same seed returns the
            same motion.
        robot: whose joint limits clip the result (default: the G1).
        limits: :class:`JointLimitHandling` (``CLIP`` by default).
    """

    def __init__(
        self,
        ground_truth: GroundTruth | str | Path | None = None,
        *,
        trajectory: Trajectory | None = None,
        errors: MonocularErrorModel | None = None,
        seed: int = 0,
        robot: Robot | None = None,
        limits: JointLimitHandling = JointLimitHandling.CLIP,
    ):
        if (ground_truth is None) == (trajectory is None):
            raise InvalidInputError("ground_truth/trajectory: give exactly one of them")
        if trajectory is None:
            assert ground_truth is not None  # exactly one of them was given
            truth = ground_truth if isinstance(ground_truth, GroundTruth) else GroundTruth.load(ground_truth)
            trajectory = truth.trajectory
        self.trajectory = trajectory
        self.errors = errors or MonocularErrorModel()
        self.seed = int(seed)
        clip = JointLimitHandling(limits) is JointLimitHandling.CLIP
        self.joint_limits = (robot or Robot.g1()).joint_limits if clip else None
        #: the error values drawn by the last :meth:`recover` call
        self.last_errors: SampledErrors | None = None

    def recover(self, video: Video | None = None) -> Trajectory:
        """The corrupted true motion at 30 fps (``video`` is not looked at: the truth is known)."""
        truth = self.trajectory
        if abs(truth.fps - MOTION_FPS) > 1e-6:
            truth = truth.resample(MOTION_FPS)
        recovered, self.last_errors = emulate_recovery(truth, self.errors, self.seed, self.joint_limits)
        return recovered


__all__ = ["JointLimitHandling", "MonocularErrorModel", "SampledErrors", "SimMotionSource", "emulate_recovery"]
