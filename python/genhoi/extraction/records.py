"""The extraction's output records: :class:`HandConstraint` and :class:`Constraints` (``constraints.json``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, ShapeError
from ..validation import require_shape
from ..perception.depth import DepthFit
from ..io import read_json, write_json

CONSTRAINTS_FILE = "constraints.json"
FORMAT_VERSION = 1
HANDS = ("left", "right")


# ------------------------------------------------------------------------------------------ records


@dataclass
class HandConstraint:
    """One hand's terminal constraint (all positions m, world frame unless named otherwise).

    Attributes:
        coarse: ``(3,)`` coarse contact lifted from the key frame's keypoint and metric depth.
        visible: whether the hand is visible (not occluded) in the key frame, from the hand-mask colour.
        visibility_confidence: fraction of hand-coloured pixels in the mask, ``[0, 1]``.
        target: ``(3,)`` the target contact position ``p*`` (refined on the mesh, or the coarse point when
            contact detection is off).
        target_in_object: ``(3,)`` ``target`` in the object frame.
        rotation: ``(3, 3)`` world rotation ``R*`` of the hand contact frame from the recovered trajectory.
        keypoint: ``(2,)`` the 2D hand point used (px).
        rule: how ``target`` was obtained (a :class:`genhoi.perception.contacts.RefinementRule` value, or ``"coarse"``).
    """

    coarse: np.ndarray
    visible: bool
    visibility_confidence: float
    target: np.ndarray
    target_in_object: np.ndarray
    rotation: np.ndarray
    keypoint: np.ndarray
    rule: str

    def __post_init__(self) -> None:
        for name, shape in (
            ("coarse", (3,)),
            ("target", (3,)),
            ("target_in_object", (3,)),
            ("rotation", (3, 3)),
            ("keypoint", (2,)),
        ):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise ShapeError(f"{name}: expected {shape}, got {value.shape}")
            setattr(self, name, value)
        self.visible = bool(self.visible)
        self.visibility_confidence = float(self.visibility_confidence)

    @property
    def target_pose(self) -> np.ndarray:
        """4×4 world target pose ``T*`` of the hand contact frame (``R*``, ``p*``)."""
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = self.rotation, self.target
        return pose

    def to_json(self) -> dict:
        return {
            "coarse": self.coarse.tolist(),
            "visible": self.visible,
            "visibility_confidence": self.visibility_confidence,
            "target": self.target.tolist(),
            "target_in_object": self.target_in_object.tolist(),
            "rotation": self.rotation.tolist(),
            "keypoint": self.keypoint.tolist(),
            "rule": self.rule,
        }

    @classmethod
    def from_json(cls, record: dict) -> HandConstraint:
        return cls(
            coarse=record["coarse"],
            visible=record["visible"],
            visibility_confidence=record["visibility_confidence"],
            target=record["target"],
            target_in_object=record["target_in_object"],
            rotation=record["rotation"],
            keypoint=record.get("keypoint", [np.nan, np.nan]),
            rule=str(record.get("rule", "")),
        )


@dataclass
class Constraints:
    """The object-centric terminal constraints the optimizer consumes (``constraints.json``).

    Attributes:
        key_frame: index of the key (terminal interaction) frame in the recovered trajectory (30 fps).
        key_time_s: its time in the video (s).
        video_frame: its index in the video.
        left, right: the two hands' constraints.
        object_pose: 4×4 ``world_from_object`` at the key frame (the digital twin's pose).
        depth_fit: the metric-depth fit (its residuals are the ``depth_fit_residual`` of the file).
        contact_detection: whether targets were refined on the mesh (False: the coarse points).
        notes: what the extraction fell back on, in words (e.g. the robot's silhouette excluded from the depth
            fit, both hands hidden); empty when nothing was unusual.
    """

    key_frame: int
    key_time_s: float
    video_frame: int
    left: HandConstraint
    right: HandConstraint
    object_pose: np.ndarray
    depth_fit: DepthFit
    contact_detection: bool = True
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.object_pose = require_shape("object_pose", self.object_pose, (4, 4))

    @property
    def hands(self) -> tuple[HandConstraint, HandConstraint]:
        return self.left, self.right

    def target_poses(self) -> np.ndarray:
        """``(2, 4, 4)`` [left, right] world target poses ``T*`` (``R*``, ``p*``)."""
        return np.stack([hand.target_pose for hand in self.hands])

    def target_poses_in_object(self) -> np.ndarray:
        """``(2, 4, 4)`` [left, right] target poses in the object frame (``object_from_hand``), the form
        that steerable re-targeting moves with a new object pose."""
        return np.linalg.inv(self.object_pose)[None] @ self.target_poses()

    def target_poses_for(self, object_pose: np.ndarray) -> np.ndarray:
        """``(2, 4, 4)`` world target poses for the object placed at ``object_pose`` (re-targeting)."""
        return np.asarray(object_pose, dtype=float)[None] @ self.target_poses_in_object()

    def to_terminal_constraints(self):
        """The optimizer's :class:`genhoi.optimize.TerminalConstraints` (object-frame hand poses + key frame)."""
        from ..optimize import TerminalConstraints

        return TerminalConstraints(self.target_poses_in_object(), self.key_frame)

    def to_json(self) -> dict:
        return {
            "format_version": FORMAT_VERSION,
            "key_frame": int(self.key_frame),
            "key_time_s": float(self.key_time_s),
            "video_frame": int(self.video_frame),
            "hands": {name: hand.to_json() for name, hand in zip(HANDS, self.hands)},
            "object_pose": self.object_pose.tolist(),
            "depth_fit_residual": {
                "inverse_rms": self.depth_fit.residual_inverse_rms,
                "depth_median_m": self.depth_fit.residual_depth_median_m,
            },
            "depth_fit": self.depth_fit.to_json(),
            "contact_detection": bool(self.contact_detection),
            "notes": list(self.notes),
        }

    @classmethod
    def from_json(cls, record: dict) -> Constraints:
        try:
            return cls(
                key_frame=int(record["key_frame"]),
                key_time_s=float(record["key_time_s"]),
                video_frame=int(record.get("video_frame", -1)),
                left=HandConstraint.from_json(record["hands"]["left"]),
                right=HandConstraint.from_json(record["hands"]["right"]),
                object_pose=np.array(record["object_pose"], dtype=float),
                depth_fit=DepthFit.from_json(record["depth_fit"]),
                contact_detection=bool(record.get("contact_detection", True)),
                notes=tuple(str(note) for note in record.get("notes", ())),
            )
        except (KeyError, TypeError, ValueError) as error:
            raise FileFormatError(f"constraints: not a genhoi constraints record ({error!r})") from error

    def save(self, path: str | Path) -> Path:
        """Writes ``constraints.json`` (``path`` a file, or a folder to hold it), atomically."""
        path = Path(path)
        if path.is_dir() or not path.suffix:
            path = path / CONSTRAINTS_FILE
        return write_json(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> Constraints:
        path = Path(path)
        if path.is_dir():
            path = path / CONSTRAINTS_FILE
        return cls.from_json(read_json(path, "path"))


__all__ = ["CONSTRAINTS_FILE", "FORMAT_VERSION", "HANDS", "HandConstraint", "Constraints"]
