"""The ``sim`` hand-detector backend: an offline emulator of a 2D hand-keypoint detector (ViTPose) on
simulated frames, from their true palm points and rendered segmentation."""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError, ShapeError
from ..perception.hands import LEFT_HAND_LABEL, RIGHT_HAND_LABEL, HandDetections, HandDetector, HandKeypoint
from ..perception.image import check_rgb_image
from .truth import FrameTruthSource, require_frame_index
from ..validation import require_non_negative


class SimHandDetector(HandDetector):
    """Offline emulator of a 2D hand-keypoint detector on simulated frames.

    Error model: the point is the true palm-site position (the robot's hand contact frame) projected
    through the pinhole camera, plus i.i.d. Gaussian pixel noise of ``pixel_noise_px`` (σ, default 4 px)
    per axis, drawn from a generator seeded by ``(seed, frame_index)`` (so a frame always gets the same
    noise). The mask is the hand's label in the rendered segmentation — the hand pixels that are visible;
    empty when the hand is hidden. Confidence: 1.0 when at least ``visible_pixels`` hand pixels show,
    else 0.3 (a keypoint network still places hidden joints, with low confidence).

    Args:
        truth: where the frame's true palm points and segmentation come from.
        camera: ``K (3, 3)`` and ``world_from_camera (4, 4)`` (OpenCV convention) of the video.
    """

    def __init__(
        self, truth: FrameTruthSource, camera, *, pixel_noise_px: float = 4.0, seed: int = 0, visible_pixels: int = 20
    ) -> None:
        require_non_negative("pixel_noise_px", pixel_noise_px)
        self.truth = truth
        self.camera = camera
        self.pixel_noise_px = float(pixel_noise_px)
        self.seed = int(seed)
        self.visible_pixels = int(visible_pixels)

    def detect(
        self, image: np.ndarray, *, frame_index: int | None = None, person_box: np.ndarray | None = None
    ) -> HandDetections:
        image = check_rgb_image(image)
        index = require_frame_index(frame_index, "sim hand-detector")
        truth = self.truth.frame(index)
        if truth.segmentation.shape != image.shape[:2]:
            raise ShapeError(f"image: shape {image.shape[:2]} differs from the truth's {truth.segmentation.shape}")
        pixels = project_points(self.camera, truth.palm_points_world)
        rng = np.random.default_rng([self.seed, index])
        pixels = pixels + rng.normal(0.0, self.pixel_noise_px, size=pixels.shape)
        hands = []
        for pixel, label in zip(pixels, (LEFT_HAND_LABEL, RIGHT_HAND_LABEL)):
            mask = truth.segmentation == label
            confidence = 1.0 if np.count_nonzero(mask) >= self.visible_pixels else 0.3
            hands.append(HandKeypoint(pixel, confidence, mask))
        return HandDetections(*hands)


def project_points(camera, points_world: np.ndarray) -> np.ndarray:
    """Pixels ``(N, 2)`` of world points ``(N, 3)`` through ``camera`` (``K``, ``world_from_camera``, OpenCV)."""
    points_world = np.asarray(points_world, dtype=float).reshape(-1, 3)
    world_from_camera = np.asarray(camera.world_from_camera, dtype=float)
    camera_from_world = np.linalg.inv(world_from_camera)
    in_camera = points_world @ camera_from_world[:3, :3].T + camera_from_world[:3, 3]
    if np.any(in_camera[:, 2] <= 1e-9):
        raise InvalidInputError("points_world: a point lies behind the camera")
    homogeneous = in_camera @ np.asarray(camera.K, dtype=float).T
    return homogeneous[:, :2] / homogeneous[:, 2:3]


__all__ = ["SimHandDetector", "project_points"]
