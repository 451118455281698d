"""``ground_truth.json``: what the simulated demonstrator really did.

Written beside a ``sim`` video by :class:`~genhoi.sim.demonstrator.SimDemonstratorSource`.
**Only emulators** (the ``sim`` motion source, hand-detector or key-frame emulators) **and the
evaluation may read it**; the pipeline's real stages never do.

Layout: ``ground_truth.json`` holds the scalars and small arrays and names (by file name, in the
same folder) an ``.npz`` with the true trajectory ``qpos (T, 36)`` (root position m, root
quaternion **wxyz**, joints rad), its ``fps`` and ``joint_names``, and the object's world pose per
frame ``object_poses (T, 4, 4)``. Contact points are per hand, ordered ``[left, right]``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FileFormatError
from ..io import atomic_write, write_json
from ..trajectory import Trajectory

GROUND_TRUTH_FILE = "ground_truth.json"
MOTION_FILE = "ground_truth_motion.npz"
FORMAT_VERSION = 1


@dataclass
class GroundTruth:
    """The demonstrator's truth for one video.

    Attributes:
        trajectory: true robot motion, ``qpos (T, 36)`` at ``fps``.
        object_poses: ``(T, 4, 4)`` world pose of the object per frame.
        fps: video frame rate (frames/s).
        seed: seed of the demonstrator.
        contact_frame: index of the first frame at which both palms touch the object.
        contact_time: ``contact_frame / fps`` (s).
        contact_points_world: ``(2, 3)`` [left, right] true contact points at the contact frame (m, world).
        contact_points_object: ``(2, 3)`` the same in the object frame (m).
        contact_normals_object: ``(2, 3)`` outward surface normals at the contact points (object frame).
        hand_visible: ``(left, right)``: whether the hand shows in the contact frame's segmentation.
        hand_pixels: ``(left, right)`` pixel counts of each hand's label in that segmentation
            (``-1`` when no video was rendered).
        object_name: name of the object model.
        prompt: the text prompt the video was generated for.
        lift_height: how far the object is raised at the end (m).
        video_file: file name of the video in the same folder (``""`` if none).
    """

    trajectory: Trajectory
    object_poses: np.ndarray
    fps: float
    seed: int
    contact_frame: int
    contact_time: float
    contact_points_world: np.ndarray
    contact_points_object: np.ndarray
    contact_normals_object: np.ndarray
    hand_visible: tuple[bool, bool] = (True, True)
    hand_pixels: tuple[int, int] = (-1, -1)
    object_name: str = ""
    prompt: str = ""
    lift_height: float = 0.0
    video_file: str = ""

    @property
    def frame_count(self) -> int:
        return len(self.trajectory)

    def save(self, folder: str | Path) -> Path:
        """Writes ``folder/ground_truth.json`` and ``folder/ground_truth_motion.npz`` (atomically);
        returns the JSON path."""
        folder = Path(folder)

        def write_motion(tmp: Path) -> None:
            with open(tmp, "wb") as handle:
                np.savez(
                    handle,
                    qpos=self.trajectory.qpos,
                    fps=np.float64(self.trajectory.fps),
                    joint_names=np.array(self.trajectory.joint_names),
                    object_poses=np.asarray(self.object_poses, dtype=float),
                )

        atomic_write(folder / MOTION_FILE, write_motion)
        record = {
            "format_version": FORMAT_VERSION,
            "note": "ground truth of the simulated demonstrator: for emulators and evaluation only",
            "motion_file": MOTION_FILE,
            "video_file": self.video_file,
            "fps": self.fps,
            "frame_count": self.frame_count,
            "seed": self.seed,
            "contact_frame": self.contact_frame,
            "contact_time": self.contact_time,
            "hands": ["left", "right"],
            "contact_points_world": np.asarray(self.contact_points_world).tolist(),
            "contact_points_object": np.asarray(self.contact_points_object).tolist(),
            "contact_normals_object": np.asarray(self.contact_normals_object).tolist(),
            "hand_visible": [bool(v) for v in self.hand_visible],
            "hand_pixels": [int(v) for v in self.hand_pixels],
            "object_name": self.object_name,
            "object_pose_initial": np.asarray(self.object_poses[0]).tolist(),
            "object_pose_contact": np.asarray(self.object_poses[self.contact_frame]).tolist(),
            "prompt": self.prompt,
            "lift_height": self.lift_height,
        }
        return write_json(folder / GROUND_TRUTH_FILE, record)

    @classmethod
    def load(cls, path: str | Path) -> GroundTruth:
        """Reads ``ground_truth.json`` (or the folder holding it) and its motion file."""
        path = Path(path)
        if path.is_dir():
            path = path / GROUND_TRUTH_FILE
        try:
            record = json.loads(path.read_text())
            with np.load(path.parent / record["motion_file"], allow_pickle=False) as data:
                trajectory = Trajectory(data["qpos"], float(data["fps"]), tuple(str(n) for n in data["joint_names"]))
                object_poses = np.array(data["object_poses"], dtype=float)
            return cls(
                trajectory=trajectory,
                object_poses=object_poses,
                fps=float(record["fps"]),
                seed=int(record["seed"]),
                contact_frame=int(record["contact_frame"]),
                contact_time=float(record["contact_time"]),
                contact_points_world=np.array(record["contact_points_world"], dtype=float),
                contact_points_object=np.array(record["contact_points_object"], dtype=float),
                contact_normals_object=np.array(record["contact_normals_object"], dtype=float),
                hand_visible=(bool(record["hand_visible"][0]), bool(record["hand_visible"][1])),
                hand_pixels=(int(record["hand_pixels"][0]), int(record["hand_pixels"][1])),
                object_name=str(record.get("object_name", "")),
                prompt=str(record.get("prompt", "")),
                lift_height=float(record.get("lift_height", 0.0)),
                video_file=str(record.get("video_file", "")),
            )
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise FileFormatError(f"path: cannot read {path} as a genhoi ground truth: {error}") from error


__all__ = ["GroundTruth", "GROUND_TRUTH_FILE", "MOTION_FILE"]
