"""The robot's silhouette in the key frame, rendered in the digital twin from the recovered pose
(:class:`RobotSilhouette`): the pixels where the robot may hide the object, excluded from the depth scale fit.

At camera azimuths near 180° the robot stands between the camera and the object; its pixels inside the
object's silhouette are nearer than the twin's object depth and, when they outnumber the visible object
pixels, the scale fit locks onto the robot (a negative or wrong scale). The recovered motion
(GVHMR + GMR) gives the robot's pose at the key frame with a root error of a few centimetres to decimetres,
so the rendered silhouette is dilated by ``margin_px``.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import ShapeError

#: segmentation labels of the robot (body and both hands; :class:`genhoi.scene.SegmentLabel`)
_ROBOT_LABELS = (1, 2, 3)


class RobotSilhouette:
    """Renders the robot alone at a ``(36,)`` qpos through a scene's camera (MuJoCo segmentation render).

    Args:
        scene: the :class:`genhoi.scene.Scene` the twin was built from (robot model, camera).
        width, height: image size (px); default the scene camera's.
    """

    def __init__(self, scene, width: int | None = None, height: int | None = None) -> None:
        self.scene = scene
        self.width = int(width if width is not None else scene.camera.width)
        self.height = int(height if height is not None else scene.camera.height)
        self._renderer = None

    def mask(self, robot_qpos: np.ndarray, margin_px: int = 0) -> np.ndarray:
        """``(H, W)`` bool: the pixels the robot covers at ``robot_qpos`` (``(36,)``, MuJoCo layout, root
        quaternion wxyz), dilated by ``margin_px`` (a disc)."""
        renderer, data = self._posed(robot_qpos)
        labels = renderer.render_segmentation(data)
        covered = np.isin(labels, _ROBOT_LABELS)
        if margin_px > 0:
            size = 2 * int(margin_px) + 1
            kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
            covered = cv2.dilate(covered.astype(np.uint8), kernel).astype(bool)
        return covered

    def depth(self, robot_qpos: np.ndarray) -> np.ndarray:
        """``(H, W)`` metric depth (m, optical axis) of the robot alone at ``robot_qpos``, ``inf`` off it."""
        renderer, data = self._posed(robot_qpos)
        depth = np.asarray(renderer.render_depth(data), dtype=float)
        depth[~np.isin(renderer.render_segmentation(data), _ROBOT_LABELS)] = np.inf
        return depth

    def _posed(self, robot_qpos: np.ndarray):
        """``(renderer, MjData)`` with the robot at ``robot_qpos`` (``(36,)``; a ShapeError otherwise)."""
        robot_qpos = np.asarray(robot_qpos, dtype=float).reshape(-1)
        if robot_qpos.shape != (self.scene.robot.qpos_len,):
            raise ShapeError(f"robot_qpos: expected ({self.scene.robot.qpos_len},), got {robot_qpos.shape}")
        renderer = self._ensure_renderer()
        return renderer, renderer.set_state(robot_qpos=robot_qpos)

    def _ensure_renderer(self):
        if self._renderer is None:
            from ..scene import build_model
            from ..scene.render import SceneRenderer

            self._renderer = SceneRenderer(
                build_model(self.scene), self.width, self.height, self.scene.camera.name, self.scene.robot
            )
        return self._renderer

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass


__all__ = ["RobotSilhouette"]
