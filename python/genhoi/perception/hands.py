"""Hand keypoints: the 2D left/right hand points of the robot in a video frame, with a hand mask.

Backends (chosen by name with :func:`get_hand_detector`) share :class:`HandDetector`:

- ``onnx`` (:class:`OnnxHandDetector`): a ViTPose COCO-WholeBody (133 keypoints) ONNX export supplied by
  the user, run with onnxruntime top-down: the image is cropped around the robot (a person box given to
  :meth:`~HandDetector.detect`, or the whole frame), warped to the network input, the heatmaps decoded
  with DARK sub-pixel refinement, and mapped back to image pixels.
- ``sim`` (:class:`SimHandDetector`): the offline emulator: true palm points projected through the camera
  plus Gaussian pixel noise, mask from the rendered segmentation.

"Left" and "right" are the robot's own hands (COCO's person-left is the robot's left).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import HandDetectionError, InvalidInputError, ShapeError
from ..registry import Registry
from .image import check_rgb_image, disc_mask
from .onnx import open_image_network


__all__ = [
    "LEFT_HAND_LABEL",
    "RIGHT_HAND_LABEL",
    "PALM_KEYPOINTS",
    "HandKeypoint",
    "HandDetections",
    "HandDetector",
    "OnnxHandDetector",
    "dark_refine",
    "disc_mask",
    "HAND_DETECTORS",
    "get_hand_detector",
]

#: Segmentation labels of the hands (genhoi.scene.SegmentLabel LEFT_HAND / RIGHT_HAND).
LEFT_HAND_LABEL = 2
RIGHT_HAND_LABEL = 3

# COCO-WholeBody keypoint layout (133): 0–16 body (9 left wrist, 10 right wrist), 17–22 feet, 23–90 face,
# 91–111 left hand, 112–132 right hand; each hand: 0 wrist, 1–4 thumb, 5–8 index, 9–12 middle, 13–16 ring,
# 17–20 little finger (the first of each finger is its MCP joint).
WHOLEBODY_KEYPOINT_COUNT = 133
BODY_WRIST = {"left": 9, "right": 10}
HAND_OFFSET = {"left": 91, "right": 112}
#: The hand keypoints whose confidence-weighted mean is the palm point: hand wrist + the four finger MCPs.
PALM_KEYPOINTS = (0, 5, 9, 13, 17)


@dataclass
class HandKeypoint:
    """One detected hand.

    Attributes:
        point: ``(2,)`` pixel position ``(u, v)`` of the palm (x right, y down; pixel centres at integers).
        confidence: detector confidence in ``[0, 1]``.
        mask: ``(H, W)`` bool pixels attributed to the hand (may be empty when the hand is hidden).
    """

    point: np.ndarray
    confidence: float
    mask: np.ndarray

    def __post_init__(self) -> None:
        self.point = np.asarray(self.point, dtype=float).reshape(-1)
        if self.point.shape != (2,):
            raise ShapeError(f"point: expected (2,), got {self.point.shape}")
        self.mask = np.asarray(self.mask, dtype=bool)
        if self.mask.ndim != 2:
            raise ShapeError(f"mask: expected (H, W), got {self.mask.shape}")
        self.confidence = float(self.confidence)

    @property
    def mask_pixels(self) -> int:
        return int(np.count_nonzero(self.mask))


@dataclass
class HandDetections:
    """Both hands in one frame: ``left`` and ``right`` (the robot's own sides)."""

    left: HandKeypoint
    right: HandKeypoint

    def __iter__(self):
        return iter((self.left, self.right))


class HandDetector(ABC):
    """Detects the robot's two hands in an RGB frame."""

    @abstractmethod
    def detect(
        self, image: np.ndarray, *, frame_index: int | None = None, person_box: np.ndarray | None = None
    ) -> HandDetections:
        """The hands in ``image`` (``(H, W, 3)`` uint8 RGB).

        Args:
            frame_index: which video frame ``image`` is; only emulators use it (to read the simulation truth).
            person_box: ``[x0, y0, x1, y1]`` box around the robot for top-down detectors, in pixel
                coordinates with pixel centres at integers (default: the whole frame,
                ``[-0.5, -0.5, W - 0.5, H - 0.5]``); emulators ignore it.
        """


# -------------------------------------------------------------------------------------------- onnx


def dark_refine(heatmap: np.ndarray, kernel: int = 11) -> tuple[np.ndarray, float]:
    """Sub-pixel peak of one heatmap with DARK (Zhang et al. 2020): Gaussian-smooth, take ``log``, and
    step ``-H⁻¹ g`` from the argmax using the finite-difference gradient and Hessian (step clipped to
    ±1 px). Returns ``((x, y) in heatmap pixels, peak value)``."""
    heatmap = np.asarray(heatmap, dtype=np.float64)
    height, width = heatmap.shape
    row, column = np.unravel_index(int(np.argmax(heatmap)), heatmap.shape)
    peak = float(heatmap[row, column])
    location = np.array([column, row], dtype=float)
    if not (1 <= row < height - 1 and 1 <= column < width - 1) or peak <= 0:
        return location, peak
    smooth = cv2.GaussianBlur(heatmap, (kernel, kernel), 0)
    smooth = smooth * (peak / max(float(smooth.max()), 1e-12))
    log = np.log(np.maximum(smooth, 1e-10))
    dx = 0.5 * (log[row, column + 1] - log[row, column - 1])
    dy = 0.5 * (log[row + 1, column] - log[row - 1, column])
    dxx = log[row, column + 1] - 2 * log[row, column] + log[row, column - 1]
    dyy = log[row + 1, column] - 2 * log[row, column] + log[row - 1, column]
    dxy = 0.25 * (
        log[row + 1, column + 1] - log[row + 1, column - 1] - log[row - 1, column + 1] + log[row - 1, column - 1]
    )
    hessian = np.array([[dxx, dxy], [dxy, dyy]])
    if abs(np.linalg.det(hessian)) > 1e-12:
        offset = -np.linalg.solve(hessian, np.array([dx, dy]))
        location += np.clip(offset, -1.0, 1.0)
    return location, peak


class OnnxHandDetector(HandDetector):
    """ViTPose (COCO-WholeBody, 133 keypoints) ONNX export, top-down, run with onnxruntime.

    Input: one float32 tensor ``(1, 3, H_in, W_in)`` (RGB, ``/255``, ImageNet mean/std normalised; the
    size is read from the model, ViTPose's default 256×192). Output: heatmaps ``(1, 133, H_in/4, W_in/4)``.

    The person box (default: the whole frame) is enlarged by ``padding`` (1.25), grown to the input's
    aspect ratio and warped to the input size (pixel-centre exact affine). Each heatmap peak is refined
    with DARK (:func:`dark_refine`) and mapped back through the inverse affine. The hand point is the
    confidence-weighted mean of the hand's wrist and four finger-MCP keypoints (:data:`PALM_KEYPOINTS`,
    indices 91/96/100/104/108 left and 112/117/121/125/129 right) whose score ≥ ``keypoint_threshold``;
    if none passes, the body wrist (9 left, 10 right). Confidence: the mean score used. The mask is a
    disc around the point whose radius is the largest distance from the palm to a confident hand
    keypoint, at least ``min_mask_radius_px``.
    """

    def __init__(
        self,
        model_path: str | Path,
        *,
        padding: float = 1.25,
        keypoint_threshold: float = 0.3,
        min_mask_radius_px: float = 6.0,
        providers: list[str] | None = None,
    ) -> None:
        self.session, self.input_name, shape = open_image_network(model_path, "ViTPose", providers)
        self.input_height = int(shape[2]) if isinstance(shape[2], int) else 256
        self.input_width = int(shape[3]) if isinstance(shape[3], int) else 192
        self.padding = float(padding)
        self.keypoint_threshold = float(keypoint_threshold)
        self.min_mask_radius_px = float(min_mask_radius_px)

    def _crop_affine(self, box: np.ndarray) -> np.ndarray:
        """2×3 affine image → network input for ``box``."""
        x0, y0, x1, y1 = (float(v) for v in box)
        center = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        width, height = (x1 - x0) * self.padding, (y1 - y0) * self.padding
        aspect = self.input_width / self.input_height
        if width / max(height, 1e-9) > aspect:
            height = width / aspect
        else:
            width = height * aspect
        scale = self.input_width / width
        # pixel centres at integers, so the region's left edge cx - w/2 maps to the input's left edge -0.5:
        # x_in = scale (x_img - (cx - w/2)) - 0.5
        affine = np.array(
            [
                [scale, 0.0, scale * (width / 2 - center[0]) - 0.5],
                [0.0, scale, scale * (height / 2 - center[1]) - 0.5],
            ]
        )
        return affine

    def keypoints(self, image: np.ndarray, person_box: np.ndarray | None = None) -> np.ndarray:
        """All 133 keypoints ``(133, 3)``: ``u, v`` image pixels and score."""
        image = check_rgb_image(image)
        height, width = image.shape[:2]
        whole = np.array([-0.5, -0.5, width - 0.5, height - 0.5])
        box = whole if person_box is None else np.asarray(person_box, float)
        if box.shape != (4,) or not np.all(np.isfinite(box)) or box[2] <= box[0] or box[3] <= box[1]:
            raise InvalidInputError(f"person_box: expected [x0, y0, x1, y1] with x1 > x0, y1 > y0, got {box}")
        affine = self._crop_affine(box)
        crop = cv2.warpAffine(
            np.ascontiguousarray(image, dtype=np.uint8),
            affine,
            (self.input_width, self.input_height),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(0, 0, 0),
        )
        tensor = (crop.astype(np.float32) / 255.0 - np.array([0.485, 0.456, 0.406], np.float32)) / np.array(
            [0.229, 0.224, 0.225], np.float32
        )
        tensor = np.ascontiguousarray(tensor.transpose(2, 0, 1)[None])
        heatmaps = np.asarray(self.session.run(None, {self.input_name: tensor})[0])
        if heatmaps.ndim != 4 or heatmaps.shape[1] != WHOLEBODY_KEYPOINT_COUNT:
            raise HandDetectionError(
                f"model: expected heatmaps (1, {WHOLEBODY_KEYPOINT_COUNT}, h, w), got {heatmaps.shape}"
            )
        heatmap_height, heatmap_width = heatmaps.shape[2:]
        stride = np.array([self.input_width / heatmap_width, self.input_height / heatmap_height])
        inverse = cv2.invertAffineTransform(affine)
        result = np.zeros((WHOLEBODY_KEYPOINT_COUNT, 3))
        for index in range(WHOLEBODY_KEYPOINT_COUNT):
            location, score = dark_refine(heatmaps[0, index])
            in_input = (location + 0.5) * stride - 0.5
            result[index, :2] = inverse[:, :2] @ in_input + inverse[:, 2]
            result[index, 2] = score
        return result

    def detect(
        self, image: np.ndarray, *, frame_index: int | None = None, person_box: np.ndarray | None = None
    ) -> HandDetections:
        image = check_rgb_image(image)
        keypoints = self.keypoints(image, person_box)
        hands = []
        for side in ("left", "right"):
            indices = [HAND_OFFSET[side] + k for k in PALM_KEYPOINTS]
            scores = keypoints[indices, 2]
            good = scores >= self.keypoint_threshold
            if good.any():
                weights = scores[good]
                point = (keypoints[indices][good, :2] * weights[:, None]).sum(0) / weights.sum()
                confidence = float(np.clip(weights.mean(), 0.0, 1.0))
                hand_all = keypoints[HAND_OFFSET[side] : HAND_OFFSET[side] + 21]
                confident = hand_all[hand_all[:, 2] >= self.keypoint_threshold, :2]
                radius = max(self.min_mask_radius_px, float(np.linalg.norm(confident - point, axis=1).max()))
            else:
                wrist = keypoints[BODY_WRIST[side]]
                if wrist[2] < self.keypoint_threshold:
                    raise HandDetectionError(
                        f"image: no {side} hand or wrist keypoint above score "
                        f"{self.keypoint_threshold} (best {max(scores.max(), wrist[2]):.2f})"
                    )
                point, confidence, radius = wrist[:2], float(np.clip(wrist[2], 0, 1)), self.min_mask_radius_px
            hands.append(HandKeypoint(point, confidence, disc_mask(image.shape[:2], point, radius)))
        return HandDetections(*hands)


#: the hand detectors by name; ``get_hand_detector(name, **config)`` builds one
HAND_DETECTORS: Registry[HandDetector] = Registry(
    "hand detector",
    {
        "onnx": "genhoi.perception.hands:OnnxHandDetector",
        "sim": "genhoi.sim.hands:SimHandDetector",
    },
)
get_hand_detector = HAND_DETECTORS.create
