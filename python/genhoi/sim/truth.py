"""What the offline perception emulators may look at: the simulation's truth for one video frame.

The ``sim`` depth and hand-detector backends emulate Depth Anything and ViTPose on a simulated
demonstrator video. They cannot infer anything from pixels; instead they read the true state of the
frame (metric depth, segmentation, palm positions) from a :class:`FrameTruthSource` and corrupt it with a
documented error model. The pipeline's real stages never read this.

:class:`RenderedTruth` re-renders the demonstrator's true state (``ground_truth.json``) through the scene
camera on demand and caches the frames; :class:`StaticTruth` serves precomputed frames (tests).
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError, ShapeError


@dataclass
class FrameTruth:
    """The simulation's truth for one video frame.

    Attributes:
        depth: ``(H, W)`` float32 metric depth along the optical axis (m); ``inf`` where nothing is hit.
        segmentation: ``(H, W)`` uint8 labels (:class:`genhoi.scene.SegmentLabel`: 0 background, 1 robot,
            2 left hand, 3 right hand, 4 object, 5 support).
        palm_points_world: ``(2, 3)`` [left, right] hand contact-frame (palm site) positions (m, world).
    """

    depth: np.ndarray
    segmentation: np.ndarray
    palm_points_world: np.ndarray

    def __post_init__(self) -> None:
        self.depth = np.asarray(self.depth, dtype=np.float32)
        self.segmentation = np.asarray(self.segmentation, dtype=np.uint8)
        self.palm_points_world = np.asarray(self.palm_points_world, dtype=float)
        if self.depth.ndim != 2 or self.segmentation.shape != self.depth.shape:
            raise ShapeError(
                f"depth/segmentation: expected two (H, W) arrays of one shape, got {self.depth.shape} "
                f"and {self.segmentation.shape}"
            )
        if self.palm_points_world.shape != (2, 3):
            raise ShapeError(f"palm_points_world: expected (2, 3), got {self.palm_points_world.shape}")


class FrameTruthSource(ABC):
    """Gives the simulation truth of a video frame by index."""

    @abstractmethod
    def frame(self, frame_index: int) -> FrameTruth:
        """The truth of video frame ``frame_index`` (0-based)."""


class StaticTruth(FrameTruthSource):
    """Precomputed truths, ``{frame_index: FrameTruth}``."""

    def __init__(self, frames: dict[int, FrameTruth]) -> None:
        self.frames = dict(frames)

    def frame(self, frame_index: int) -> FrameTruth:
        try:
            return self.frames[int(frame_index)]
        except KeyError:
            raise InvalidInputError(
                f"frame_index: no truth for frame {frame_index} (have {sorted(self.frames)})"
            ) from None


class TruthQuality(str, enum.Enum):
    """How :class:`RenderedTruth` renders."""

    FULL = "full"  #: the scene model as built (shadows, multisampling): the demonstrator's look
    FAST = "fast"  #: no shadows and no multisampling (about 10× faster on a CPU renderer; same depth/labels)


class RenderedTruth(FrameTruthSource):
    """Truth of a simulated demonstrator video, re-rendered on demand through the scene camera.

    Args:
        scene: the :class:`genhoi.scene.Scene` the video was rendered from.
        qpos: ``(T, 36)`` true robot configuration per video frame (root quaternion wxyz).
        object_poses: ``(T, 4, 4)`` true object pose per video frame (default: the scene's pose throughout).
        robot: the :class:`genhoi.robot.Robot` (palm sites = its hand contact frames); default the G1.
        quality: :class:`TruthQuality`.

    Frames are rendered once (RGB, depth, segmentation) and cached; :meth:`rgb` gives the colour image,
    which equals the demonstrator's frame before video compression.
    """

    def __init__(
        self,
        scene,
        qpos: np.ndarray,
        object_poses: np.ndarray | None = None,
        robot=None,
        quality: TruthQuality = TruthQuality.FULL,
    ) -> None:
        from ..scene import build_model

        if object_poses is None:
            object_poses = np.repeat(np.asarray(scene.object_pose, dtype=float)[None], len(np.atleast_2d(qpos)), axis=0)
        self._setup(
            build_model(scene),
            scene.camera.name,
            scene.camera.width,
            scene.camera.height,
            qpos,
            object_poses,
            robot,
            quality,
        )

    @classmethod
    def from_model(
        cls,
        model,
        camera_name: str,
        width: int,
        height: int,
        qpos: np.ndarray,
        object_poses: np.ndarray,
        robot=None,
        quality: TruthQuality = TruthQuality.FULL,
    ) -> RenderedTruth:
        """From a compiled scene model (e.g. an exported ``scene.xml``) and its camera name and image size."""
        truth = cls.__new__(cls)
        truth._setup(model, camera_name, width, height, qpos, object_poses, robot, quality)
        return truth

    @classmethod
    def from_scene_dir(
        cls, scene_dir, camera, ground_truth, quality: TruthQuality = TruthQuality.FULL
    ) -> RenderedTruth:
        """From an exported scene folder (``scene.xml``, written by ``genhoi scene``), the twin's
        ``camera`` (name, width, height) and the demonstrator's ``ground_truth`` (true trajectory and
        object poses)."""
        import mujoco
        from pathlib import Path

        model = mujoco.MjModel.from_xml_path(str(Path(scene_dir) / "scene.xml"))
        return cls.from_model(
            model,
            camera.name,
            camera.width,
            camera.height,
            ground_truth.trajectory.qpos,
            ground_truth.object_poses,
            quality=quality,
        )

    def _setup(self, model, camera_name, width, height, qpos, object_poses, robot, quality) -> None:
        from ..robot import Robot
        from ..scene import SceneRenderer

        self.qpos = np.asarray(qpos, dtype=float)
        if self.qpos.ndim != 2:
            raise ShapeError(f"qpos: expected (T, 36), got {self.qpos.shape}")
        count = len(self.qpos)
        self.object_poses = np.asarray(object_poses, dtype=float)
        if self.object_poses.shape != (count, 4, 4):
            raise ShapeError(f"object_poses: expected ({count}, 4, 4), got {self.object_poses.shape}")
        self.robot = robot or Robot.g1()
        if quality is TruthQuality.FAST:
            model.light_castshadow[:] = 0
            model.vis.quality.offsamples = 0
        self.renderer = SceneRenderer(model, int(width), int(height), camera_name, self.robot.spec)
        self.camera = self.renderer.camera()
        self._frames: dict[int, tuple[np.ndarray, FrameTruth]] = {}

    @classmethod
    def from_ground_truth(
        cls, scene, ground_truth, robot=None, quality: TruthQuality = TruthQuality.FULL
    ) -> RenderedTruth:
        """From a :class:`genhoi.sim.ground_truth.GroundTruth` (trajectory at the video's fps)."""
        return cls(scene, ground_truth.trajectory.qpos, ground_truth.object_poses, robot, quality)

    def __len__(self) -> int:
        return len(self.qpos)

    def _render(self, frame_index: int) -> tuple[np.ndarray, FrameTruth]:
        index = int(frame_index)
        if not 0 <= index < len(self.qpos):
            raise InvalidInputError(f"frame_index: must lie in [0, {len(self.qpos) - 1}], got {frame_index}")
        if index not in self._frames:
            data = self.renderer.set_state(self.qpos[index], self.object_poses[index])
            rendered = self.renderer.render(data)
            palms = np.asarray(self.robot.hand_poses(self.qpos[index]))[:, :3, 3]
            self._frames[index] = (rendered.rgb, FrameTruth(rendered.depth, rendered.segmentation, palms))
        return self._frames[index]

    def frame(self, frame_index: int) -> FrameTruth:
        return self._render(frame_index)[1]

    def rgb(self, frame_index: int) -> np.ndarray:
        """``(H, W, 3)`` uint8 render of frame ``frame_index``."""
        return self._render(frame_index)[0]

    def close(self) -> None:
        self.renderer.close()


class RenderedFrames:
    """A lazily rendered stand-in for ``Video.frames`` (``len``, ``shape``, integer indexing): frame ``i`` is
    :meth:`RenderedTruth.rgb` of ``i``. Lets short tests and benches touch only the frames a stage reads."""

    def __init__(self, truth: RenderedTruth) -> None:
        self.truth = truth
        self.shape = (len(truth), truth.camera.height, truth.camera.width, 3)
        self.ndim = 4
        self.dtype = np.dtype(np.uint8)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, index):
        if isinstance(index, (int, np.integer)):
            index = int(index)
            return self.truth.rgb(index + len(self) if index < 0 else index)
        raise TypeError("RenderedFrames: only integer indexing is supported")


def require_frame_index(frame_index: int | None, backend: str) -> int:
    """Emulators need to know which frame an image is; real backends ignore the index."""
    if frame_index is None:
        raise InvalidInputError(
            f"frame_index: the {backend} emulator reads the simulation truth of the frame "
            "and needs its video frame index (pass frame_index=...)"
        )
    return int(frame_index)


__all__ = [
    "FrameTruth",
    "FrameTruthSource",
    "StaticTruth",
    "TruthQuality",
    "RenderedTruth",
    "RenderedFrames",
    "require_frame_index",
]
