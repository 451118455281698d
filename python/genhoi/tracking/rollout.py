"""The record of one closed-loop simulation: :class:`Rollout`."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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
    "reference_times",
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
        reference_times: ``(T,)`` the reference time each record's ``reference_qpos`` belongs to
            (s); equals ``times`` unless the controller time-scales the reference (``whole_body``
            runs it on a progress clock). Default: ``times``.
        handover_time: time of the walk → stance handover (s; ``whole_body``), or ``None``.
        arrival_root_error_m: horizontal distance between the pelvis and the reference's stopped
            root at the handover (m), or ``None``.
        resolve_ran: whether the online terminal re-solve ran at the handover.
        root_correction: ``[dx (m), dy (m), dyaw (rad)]`` the re-solve moved the terminal root by,
            or ``None``.
        torque_saturation: fraction of control steps in which at least one motor's commanded
            torque was clipped to its ``ctrlrange`` (-).
        key_frame_time: the time (s) at which the controller's reference clock reached the task's
            key frame (``whole_body``: the key frame of the re-solved reference), or ``None``
            (no task, never reached, or a controller that does not report it). The hand–contact
            error is measured there (:func:`genhoi.metrics.key_frame_contact_time`).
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
    reference_times: np.ndarray | None = None
    handover_time: float | None = None
    arrival_root_error_m: float | None = None
    resolve_ran: bool = False
    root_correction: list[float] | None = None
    torque_saturation: float = 0.0
    key_frame_time: float | None = None

    def __post_init__(self) -> None:
        count = len(self.times)
        if self.reference_times is None:
            self.reference_times = np.asarray(self.times, dtype=float).copy()
        width = np.asarray(self.qpos).shape[1] if np.ndim(self.qpos) == 2 else -1
        expected = {
            "qpos": (count, width),
            "reference_qpos": (count, width),
            "object_pose": (count, 7),
            "object_lowest_height": (count,),
            "hand_positions": (count, 2, 3),
            "hand_object_contact": (count, 2),
            "hand_object_force": (count, 2),
            "reference_times": (count,),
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

    def time_at_reference(self, reference_time_s: float) -> float:
        """The rollout time (s) at which the tracked reference reached ``reference_time_s``
        (the first record at or past it; the last record if never)."""
        reached = np.flatnonzero(np.asarray(self.reference_times) >= reference_time_s - 1e-9)
        return float(self.times[reached[0]] if len(reached) else self.times[-1])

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
        scalars: dict[str, Any] = {
            "object_support_height": self.object_support_height,
            "fell": self.fell,
            "fall_time": np.nan if self.fall_time is None else self.fall_time,
            "controller": self.controller,
            "seed": self.seed,
            "timestep": self.timestep,
            "control_hz": self.control_hz,
            "wall_time_s": self.wall_time_s,
            "config_json": json.dumps(self.config),
            "handover_time": np.nan if self.handover_time is None else self.handover_time,
            "arrival_root_error_m": np.nan if self.arrival_root_error_m is None else self.arrival_root_error_m,
            "resolve_ran": self.resolve_ran,
            "root_correction": np.full(3, np.nan) if self.root_correction is None else np.asarray(self.root_correction),
            "torque_saturation": self.torque_saturation,
            "key_frame_time": np.nan if self.key_frame_time is None else self.key_frame_time,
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
                arrays = {name: data[name] for name in _ARRAY_FIELDS if name in data}
                fall_time = float(data["fall_time"])
                extras: dict[str, Any] = {}
                if "handover_time" in data:
                    handover, arrival = float(data["handover_time"]), float(data["arrival_root_error_m"])
                    correction = np.asarray(data["root_correction"], dtype=float)
                    extras = {
                        "handover_time": None if np.isnan(handover) else handover,
                        "arrival_root_error_m": None if np.isnan(arrival) else arrival,
                        "resolve_ran": bool(data["resolve_ran"]),
                        "root_correction": None if np.isnan(correction).any() else correction.tolist(),
                        "torque_saturation": float(data["torque_saturation"]),
                    }
                if "key_frame_time" in data:
                    key_time = float(data["key_frame_time"])
                    extras["key_frame_time"] = None if np.isnan(key_time) else key_time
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
                    **extras,
                )
        except (OSError, KeyError, ValueError) as error:
            raise FileFormatError(f"path: {path} is not a genhoi rollout ({error})") from error


__all__ = ["Rollout"]
