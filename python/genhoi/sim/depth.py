"""The ``sim`` depth backend: an offline emulator of a relative monocular depth network (Depth Anything) on
simulated frames, from their rendered metric depth."""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import InvalidInputError, ShapeError
from ..perception.depth import DepthEstimator
from ..perception.image import check_rgb_image
from .truth import FrameTruthSource, require_frame_index


class SimDepthEstimator(DepthEstimator):
    """Offline emulator of a relative monocular depth network on simulated frames.

    Error model, from the frame's rendered metric depth ``D`` (``inf`` on background):

    1. true inverse depth ``I = 1 / D`` (0 on background);
    2. edge blur: ``I`` convolved with a Gaussian of σ = ``edge_blur_px`` (networks smear depth
       discontinuities; on smooth surfaces a Gaussian barely changes it);
    3. multiplicative noise: ``I · exp(ε)``, ``ε ~ N(0, noise²)`` i.i.d. per pixel;
    4. affine ambiguity: ``a · I + b`` with ``a`` log-uniform in ``scale_range`` and ``b`` uniform in
       ``shift_range``.

    Randomness is drawn from a generator seeded by ``(seed, frame_index)``. With ``noise = 0`` and
    ``edge_blur_px = 0`` the output is exactly affine in true inverse depth.
    """

    def __init__(
        self,
        truth: FrameTruthSource,
        *,
        noise: float = 0.01,
        edge_blur_px: float = 1.0,
        scale_range: tuple[float, float] = (0.5, 20.0),
        shift_range: tuple[float, float] = (-0.2, 0.5),
        seed: int = 0,
    ) -> None:
        if noise < 0 or edge_blur_px < 0:
            raise InvalidInputError(f"noise/edge_blur_px: must be ≥ 0, got {noise}, {edge_blur_px}")
        if not 0 < scale_range[0] <= scale_range[1]:
            raise InvalidInputError(f"scale_range: expected 0 < low ≤ high, got {scale_range}")
        self.truth = truth
        self.noise = float(noise)
        self.edge_blur_px = float(edge_blur_px)
        self.scale_range = (float(scale_range[0]), float(scale_range[1]))
        self.shift_range = (float(shift_range[0]), float(shift_range[1]))
        self.seed = int(seed)
        self.last_scale_shift: tuple[float, float] | None = None

    def predict(self, image: np.ndarray, *, frame_index: int | None = None) -> np.ndarray:
        image = check_rgb_image(image)
        index = require_frame_index(frame_index, "sim depth")
        depth = self.truth.frame(index).depth
        if depth.shape != image.shape[:2]:
            raise ShapeError(f"image: shape {image.shape[:2]} differs from the truth's depth {depth.shape}")
        return self.from_metric_depth(depth, index)

    def from_metric_depth(self, depth: np.ndarray, frame_index: int = 0) -> np.ndarray:
        """The emulated prediction for a metric depth map (see the class docstring)."""
        depth = np.asarray(depth, dtype=np.float64)
        rng = np.random.default_rng([self.seed, int(frame_index)])
        inverse = np.zeros_like(depth)
        finite = np.isfinite(depth) & (depth > 0)
        inverse[finite] = 1.0 / depth[finite]
        if self.edge_blur_px > 0:
            inverse = cv2.GaussianBlur(inverse, (0, 0), self.edge_blur_px)
        if self.noise > 0:
            inverse = inverse * np.exp(rng.normal(0.0, self.noise, size=inverse.shape))
        else:
            rng.normal(size=1)  # keep the draws below identical whatever the noise
        scale = float(np.exp(rng.uniform(np.log(self.scale_range[0]), np.log(self.scale_range[1]))))
        shift = float(rng.uniform(*self.shift_range))
        self.last_scale_shift = (scale, shift)
        return (scale * inverse + shift).astype(np.float32)


__all__ = ["SimDepthEstimator"]
