"""The record of one closed-loop simulation: :class:`Rollout`."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, ShapeError
from ..trajectory import atomic_write

_ARRAY_FIELDS = (
    "times",
    "qpos",
    "reference_qpos",
    "object_pose",
    "object_lowest_height",
    "hand_positions",
    "hand_object_contact",
    "hand_object_force",
)


@dataclass
class Rollout:
    """States recorded during a MuJoCo rollout, at ``record_hz``.

    Attributes:
        times: ``(T,)`` simulated time of each record (s), starting at 0.
        qpos: ``(T, 36)`` robot configuration (MuJoCo layout: root position m, root quaternion
            **wxyz**, 29 joints rad).
        reference_qpos: ``(T, 36)`` the reference the controller tracked at the same times.
        object_pose: ``(T, 7)`` object body pose: position (m, world) + quaternion **wxyz**.
        object_lowest_height: ``(T,)`` world height of the object's lowest point (m).
        hand_positions: ``(T, 2, 3)`` world positions of the [left, right] hand contact frames (m).
        hand_object_contact: ``(T, 2)`` whether the [left, right] hand touches the object.
        hand_object_force: ``(T, 2)`` summed normal contact force of each hand on the object (N).
        object_support_height: height of the surface the object rests on at the start (m).
        fell: whether the robot fell (see the controller's fall rule).
        fall_time: time of the fall (s), or ``None``.
        controller: name of the controller that produced the rollout.
        seed: seed of the controller's randomness.
        timestep: physics timestep used (s).
        control_hz: control rate (Hz).
        wall_time_s: wall-clock time of the simulation (s), for real-time-factor reports.
        config: the controller's configuration (plain values), for reports.
    """

    times: np.ndarray
    qpos: np.ndarray
    reference_qpos: np.ndarray
    object_pose: np.ndarray
    object_lowest_height: np.ndarray
    hand_positions: np.ndarray
    hand_object_contact: np.ndarray
    hand_object_force: np.ndarray
    object_support_height: float
    fell: bool = False
    fall_time: float | None = None
    controller: str = ""
    seed: int = 0
    timestep: float = 0.002
    control_hz: float = 500.0
    wall_time_s: float = 0.0
    config: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        count = len(self.times)
        width = np.asarray(self.qpos).shape[1] if np.ndim(self.qpos) == 2 else -1
        expected = {
            "qpos": (count, width),
            "reference_qpos": (count, width),
            "object_pose": (count, 7),
            "object_lowest_height": (count,),
            "hand_positions": (count, 2, 3),
            "hand_object_contact": (count, 2),
            "hand_object_force": (count, 2),
        }
        for name, shape in expected.items():
            value = np.asarray(getattr(self, name))
            if value.shape != shape:
                raise ShapeError(f"Rollout.{name}: expected shape {shape}, got {value.shape}")

    # -- derived quantities --------------------------------------------------------------
    @property
    def duration(self) -> float:
        """Simulated duration covered by the records (s)."""
        return float(self.times[-1]) if len(self.times) else 0.0

    @property
    def record_hz(self) -> float:
        """Recording rate (Hz)."""
        return 1.0 / float(self.times[1] - self.times[0]) if len(self.times) > 1 else 0.0

    @property
    def root_error(self) -> np.ndarray:
        """``(T, 3)`` root position minus reference root position (m, world)."""
        return self.qpos[:, :3] - self.reference_qpos[:, :3]

    @property
    def object_lift_height(self) -> np.ndarray:
        """``(T,)`` height of the object's lowest point above its support (m)."""
        return self.object_lowest_height - self.object_support_height

    @property
    def object_centroid_rise(self) -> np.ndarray:
        """``(T,)`` height of the object's body origin (its centroid, for scene-module objects)
        above where it started (m)."""
        return self.object_pose[:, 2] - self.object_pose[0, 2]

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.duration / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    # -- files ---------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Writes an ``.npz`` (atomically)."""
        scalars = {
            "object_support_height": self.object_support_height,
            "fell": self.fell,
            "fall_time": np.nan if self.fall_time is None else self.fall_time,
            "controller": self.controller,
            "seed": self.seed,
            "timestep": self.timestep,
            "control_hz": self.control_hz,
            "wall_time_s": self.wall_time_s,
            "config_json": json.dumps(self.config),
        }

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as handle:
                np.savez_compressed(handle, **{name: getattr(self, name) for name in _ARRAY_FIELDS}, **scalars)

        return atomic_write(path, write)

    @classmethod
    def load(cls, path: str | Path) -> Rollout:
        """Reads a file written by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {name: data[name] for name in _ARRAY_FIELDS}
                fall_time = float(data["fall_time"])
                return cls(
                    **arrays,
                    object_support_height=float(data["object_support_height"]),
                    fell=bool(data["fell"]),
                    fall_time=None if np.isnan(fall_time) else fall_time,
                    controller=str(data["controller"]),
                    seed=int(data["seed"]),
                    timestep=float(data["timestep"]),
                    control_hz=float(data["control_hz"]),
                    wall_time_s=float(data["wall_time_s"]),
                    config=json.loads(str(data["config_json"])),
                )
        except (OSError, KeyError, ValueError) as error:
            raise FileFormatError(f"path: {path} is not a genhoi rollout ({error})") from error


__all__ = ["Rollout"]
