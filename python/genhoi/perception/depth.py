"""Monocular depth of the key frame and its metric scale from the digital twin (paper Sec. III-B).

A :class:`DepthEstimator` predicts **relative inverse depth** (larger = nearer, defined up to an unknown
positive scale and a shift, like Depth Anything's output). :func:`fit_depth_scale` recovers the affine map
to true inverse depth from the object's pixels — the object rendered alone at its known pose through the
known camera gives their true metric depth — robustly (RANSAC or Huber IRLS in inverse-depth space), and
:meth:`DepthFit.metric_depth` turns the whole prediction into metric depth.

Backends (chosen by name with :func:`get_depth_estimator`):

- ``onnx`` (:class:`OnnxDepthEstimator`): a Depth Anything (V2) ONNX export supplied by the user, run with
  onnxruntime.
- ``sim`` (:class:`SimDepthEstimator`): the offline emulator, from the rendered metric depth.
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import DepthFitError, InvalidInputError, ShapeError
from ..registry import Registry
from .image import check_rgb_image
from .onnx import open_image_network


__all__ = [
    "PATCH_SIZE",
    "DepthEstimator",
    "OnnxDepthEstimator",
    "network_input_size",
    "FitMethod",
    "DepthFit",
    "fit_depth_scale",
    "DEPTH_ESTIMATORS",
    "get_depth_estimator",
]

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)
#: Depth Anything's ViT patch size: network input sides are multiples of it.
PATCH_SIZE = 14
_MIN_SLOPE_T = 4.0  # the fit is de-attenuated only where its reverse slope's t-statistic reaches this (±25 %)


class DepthEstimator(ABC):
    """Predicts relative inverse depth for an RGB frame."""

    @abstractmethod
    def predict(self, image: np.ndarray, *, frame_index: int | None = None) -> np.ndarray:
        """``(H, W)`` float32 relative inverse depth of ``image`` (``(H, W, 3)`` uint8 RGB): an unknown
        ``a · (1 / depth) + b`` with ``a > 0``. ``frame_index`` (which video frame ``image`` is) is used only
        by emulators."""


# -------------------------------------------------------------------------------------------- onnx


def network_input_size(height: int, width: int, target: int = 518, multiple: int = PATCH_SIZE) -> tuple[int, int]:
    """Depth Anything's resize rule (``keep_aspect_ratio``, ``lower_bound``, ``ensure_multiple_of=14``): scale
    so the shorter side is ``target``, then round each side to the nearest multiple of ``multiple``, rounding
    up instead when that would fall below ``target``. Returns ``(height, width)``; 480×640 → 518×686."""
    scale = target / min(height, width)

    def fit(side: float) -> int:
        value = int(round(side / multiple)) * multiple
        if value < target:
            value = int(np.ceil(side / multiple)) * multiple
        return max(multiple, value)

    return fit(height * scale), fit(width * scale)


class OnnxDepthEstimator(DepthEstimator):
    """Depth Anything (V2) ONNX export run with onnxruntime.

    Preprocessing (as the reference implementation): RGB ``/255``, resized with bicubic interpolation so the
    shorter side is ``input_size`` (518) and both sides are multiples of 14 (or to the model's fixed input
    size when its graph has one), ImageNet mean/std normalisation, NCHW float32. The model's single output
    (``(1, h, w)`` or ``(1, 1, h, w)``, relative inverse depth) is resized back to the image size
    (bilinear).
    """

    def __init__(self, model_path: str | Path, *, input_size: int = 518, providers: list[str] | None = None) -> None:
        if not Path(model_path).is_file():
            raise InvalidInputError(f"model_path: no Depth Anything ONNX file at {model_path}")
        if input_size < PATCH_SIZE or input_size % PATCH_SIZE:
            raise InvalidInputError(f"input_size: must be a positive multiple of {PATCH_SIZE}, got {input_size}")
        self.session, self.input_name, shape = open_image_network(model_path, "Depth Anything", providers)
        self.fixed_size = (shape[2], shape[3]) if isinstance(shape[2], int) and isinstance(shape[3], int) else None
        self.input_size = int(input_size)

    def preprocess(self, image: np.ndarray) -> np.ndarray:
        """The network input ``(1, 3, h, w)`` float32 for ``image``."""
        image = check_rgb_image(image)
        height, width = image.shape[:2]
        size = self.fixed_size or network_input_size(height, width, self.input_size)
        resized = cv2.resize(
            image.astype(np.float32) / 255.0, (int(size[1]), int(size[0])), interpolation=cv2.INTER_CUBIC
        )
        normalised = (resized - IMAGENET_MEAN) / IMAGENET_STD
        return np.ascontiguousarray(normalised.transpose(2, 0, 1)[None], dtype=np.float32)

    def predict(self, image: np.ndarray, *, frame_index: int | None = None) -> np.ndarray:
        image = check_rgb_image(image)
        output = np.asarray(self.session.run(None, {self.input_name: self.preprocess(image)})[0], dtype=np.float32)
        output = np.squeeze(output)
        if output.ndim != 2:
            raise InvalidInputError(f"model_path: expected a (1, h, w) depth output, got {output.shape}")
        return cv2.resize(output, (image.shape[1], image.shape[0]), interpolation=cv2.INTER_LINEAR)


# ---------------------------------------------------------------------------------------- scale fit


class FitMethod(enum.Enum):
    """Robust estimator of the scale/shift fit."""

    RANSAC = "ransac"  #: 2-point RANSAC, then least squares on the inliers
    #: iteratively reweighted least squares with Huber weights (k = 1.345 · MAD scale) over the RANSAC
    #: inlier band, started from the RANSAC fit (an M-estimator alone is not robust to the high-leverage
    #: pixels of a near occluder: they have far larger inverse depth than the object)
    HUBER = "huber"


@dataclass(frozen=True)
class DepthFit:
    """Affine map from relative to true inverse depth: ``1 / depth = scale · prediction + shift``.

    Attributes:
        scale, shift: the fitted map (1/m per prediction unit, 1/m).
        residual_inverse_rms: RMS of the inverse-depth residual over the inlier object pixels (1/m).
        residual_depth_median_m: median absolute metric depth error over the inlier object pixels (m).
        inlier_fraction: share of object pixels consistent with the fit (RANSAC) or with Huber weight 1.
        pixel_count: object pixels used.
        method: the estimator.
    """

    scale: float
    shift: float
    residual_inverse_rms: float
    residual_depth_median_m: float
    inlier_fraction: float
    pixel_count: int
    method: FitMethod

    def inverse_depth(self, prediction: np.ndarray) -> np.ndarray:
        return self.scale * np.asarray(prediction, dtype=np.float64) + self.shift

    def metric_depth(self, prediction: np.ndarray) -> np.ndarray:
        """``(H, W)`` float64 metric depth (m) of a prediction; ``inf`` where the fitted inverse depth ≤ 0."""
        inverse = self.inverse_depth(prediction)
        depth = np.full(inverse.shape, np.inf)
        positive = inverse > 1e-9
        depth[positive] = 1.0 / inverse[positive]
        return depth

    def to_json(self) -> dict:
        return {
            "scale": self.scale,
            "shift": self.shift,
            "residual_inverse_rms": self.residual_inverse_rms,
            "residual_depth_median_m": self.residual_depth_median_m,
            "inlier_fraction": self.inlier_fraction,
            "pixel_count": self.pixel_count,
            "method": self.method.value,
        }

    @classmethod
    def from_json(cls, record: dict) -> DepthFit:
        return cls(
            float(record["scale"]),
            float(record["shift"]),
            float(record["residual_inverse_rms"]),
            float(record["residual_depth_median_m"]),
            float(record["inlier_fraction"]),
            int(record["pixel_count"]),
            FitMethod(record["method"]),
        )


def _least_squares(x: np.ndarray, y: np.ndarray, weights: np.ndarray | None = None) -> tuple[float, float]:
    w = np.ones_like(x) if weights is None else weights
    sw = w.sum()
    mx, my = (w * x).sum() / sw, (w * y).sum() / sw
    dx = x - mx
    variance = (w * dx * dx).sum()
    if variance <= 1e-18 * max(1.0, mx * mx) * sw:
        raise DepthFitError("prediction: constant over the object pixels; the depth scale is unobservable")
    scale = float((w * dx * (y - my)).sum() / variance)
    return scale, float(my - scale * mx)


def _deattenuate(x: np.ndarray, y: np.ndarray, scale: float, shift: float) -> tuple[float, float]:
    """Undoes the regression dilution of the least-squares line ``y ≈ scale · x + shift`` (twin's inverse depth
    ``y`` on the prediction ``x``) when the data determine the reverse slope.

    The twin's depth is exact and the prediction carries the noise, so the forward regression's scale is the true
    one times ``r² = var(signal) / (var(signal) + var(noise))``: on an object spanning a short depth range (the box
    seen from 120°: ±1.5 % of inverse depth, r² 0.14 over 1631 pixels) the metric depth flattens toward its mean
    and a hand in front of the object reads too far. Dividing by ``r²`` (the least-squares line of ``x`` on ``y``,
    inverted, through the same means) is unbiased. Its relative standard error is ``sqrt((1 - r²) / (r² (n - 2)))``:
    where that exceeds ``1 / _MIN_SLOPE_T`` (t-statistic below 4: the chair seen from behind, r² 0.008 over 258
    pixels) the prediction does not resolve the object's depth variation, ``1 / r²`` would be noise, and the
    forward line (near-flat: every pixel at about the object's mean depth, its minimum-variance reading) is kept.
    """
    count = len(x)
    dx = x - float(x.mean())
    dy = y - float(y.mean())
    sxx, syy = float(dx @ dx), float(dy @ dy)
    if not (scale > 0 and sxx > 0 and syy > 0 and count > 2):
        return scale, shift
    r2 = min(float(dx @ dy) ** 2 / (sxx * syy), 1.0)
    if r2 >= 1.0 or r2 * (count - 2) < _MIN_SLOPE_T**2 * (1.0 - r2):
        return scale, shift
    corrected = scale / r2
    return corrected, float(y.mean()) - corrected * float(x.mean())


def fit_depth_scale(
    prediction: np.ndarray,
    true_depth: np.ndarray,
    mask: np.ndarray,
    *,
    method: FitMethod = FitMethod.RANSAC,
    min_pixels: int = 100,
    inlier_threshold: float = 0.03,
    iterations: int = 200,
    seed: int = 0,
) -> DepthFit:
    """Fits ``1 / true_depth ≈ scale · prediction + shift`` on the object's pixels.

    Args:
        prediction: ``(H, W)`` relative inverse depth of the key frame.
        true_depth: ``(H, W)`` metric depth (m) of the object rendered alone at its known pose (``inf`` off it).
        mask: ``(H, W)`` bool pixels to use (the object's silhouette, optionally minus known occluders); pixels
            with non-finite values are dropped.
        method: :class:`FitMethod`.
        min_pixels: fewer usable pixels → :class:`~genhoi.errors.DepthFitError`.
        inlier_threshold: RANSAC inlier band, relative to the median true inverse depth (3 %).
        iterations: RANSAC hypotheses (2-point samples, seeded by ``seed``).

    Pixels where the robot occludes the object are outliers (nearer than the object); RANSAC tolerates
    them as long as most object pixels are unoccluded. Exact on noise-free affine predictions. The inliers'
    least-squares line is de-attenuated (:func:`_deattenuate`): the prediction's noise would otherwise shrink the
    scale on an object spanning a short depth range; where the pixels do not determine the slope (t < 4) the
    forward line is kept.
    """
    prediction = np.asarray(prediction, dtype=np.float64)
    true_depth = np.asarray(true_depth, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    if prediction.shape != true_depth.shape or mask.shape != prediction.shape or prediction.ndim != 2:
        raise ShapeError(
            f"prediction/true_depth/mask: expected one (H, W) shape, got {prediction.shape}, "
            f"{true_depth.shape}, {mask.shape}"
        )
    usable = mask & np.isfinite(prediction) & np.isfinite(true_depth) & (true_depth > 0)
    count = int(np.count_nonzero(usable))
    if count < min_pixels:
        raise DepthFitError(
            f"mask: only {count} object pixels with a true depth are visible (need ≥ {min_pixels}); "
            "is the object in view of the camera?"
        )
    x = prediction[usable]
    y = 1.0 / true_depth[usable]
    if method is FitMethod.RANSAC:
        scale, shift, inliers = _ransac(x, y, inlier_threshold * float(np.median(y)), iterations, seed)
    elif method is FitMethod.HUBER:
        threshold = inlier_threshold * float(np.median(y))
        start_scale, start_shift, band = _ransac(x, y, threshold, iterations, seed)
        scale, shift, _ = _huber(x[band], y[band], (start_scale, start_shift))
        inliers = np.abs(y - (scale * x + shift)) <= threshold
    else:  # pragma: no cover - exhaustive over the enum
        raise InvalidInputError(f"method: unknown fit method {method}")
    scale, shift = _deattenuate(x[inliers], y[inliers], scale, shift)
    if not scale > 0:
        raise DepthFitError(
            f"prediction: fitted scale {scale:.3g} is not positive (the prediction does not grow "
            "with inverse depth on the object)"
        )
    residual = y[inliers] - (scale * x[inliers] + shift)
    fitted = scale * x[inliers] + shift
    with np.errstate(divide="ignore"):
        depth_error = np.abs(np.where(fitted > 0, 1.0 / fitted, np.inf) - 1.0 / y[inliers])
    return DepthFit(
        scale=scale,
        shift=shift,
        residual_inverse_rms=float(np.sqrt(np.mean(residual**2))),
        residual_depth_median_m=float(np.median(depth_error)),
        inlier_fraction=float(np.count_nonzero(inliers) / count),
        pixel_count=count,
        method=method,
    )


def _ransac(x: np.ndarray, y: np.ndarray, threshold: float, iterations: int, seed: int):
    rng = np.random.default_rng(seed)
    count = len(x)
    subset = rng.choice(count, size=min(count, 4000), replace=False) if count > 4000 else np.arange(count)
    xs, ys = x[subset], y[subset]
    first = rng.integers(0, count, size=iterations)
    second = rng.integers(0, count, size=iterations)
    dx = x[second] - x[first]
    valid = np.abs(dx) > 1e-12 * max(1.0, float(np.abs(x).max()))
    if not valid.any():
        raise DepthFitError("prediction: constant over the object pixels; the depth scale is unobservable")
    slopes = (y[second][valid] - y[first][valid]) / dx[valid]
    intercepts = y[first][valid] - slopes * x[first][valid]
    residuals = np.abs(ys[None, :] - (slopes[:, None] * xs[None, :] + intercepts[:, None]))
    support = (residuals <= threshold).sum(axis=1)
    support[slopes <= 0] = -1
    best = int(np.argmax(support))
    inliers = np.abs(y - (slopes[best] * x + intercepts[best])) <= threshold
    if np.count_nonzero(inliers) < 2:
        inliers = np.ones(count, dtype=bool)
    scale, shift = _least_squares(x[inliers], y[inliers])
    for _ in range(3):  # re-select inliers around the refined line
        refined = np.abs(y - (scale * x + shift)) <= threshold
        if np.count_nonzero(refined) < 2 or np.array_equal(refined, inliers):
            break
        inliers = refined
        scale, shift = _least_squares(x[inliers], y[inliers])
    return scale, shift, inliers


def _huber(x: np.ndarray, y: np.ndarray, start: tuple[float, float], k: float = 1.345, iterations: int = 30):
    scale, shift = start
    weights = np.ones_like(x)
    floor = 1e-6 * float(np.median(np.abs(y)))  # residuals below this are rounding, not outliers
    for _ in range(iterations):
        residual = y - (scale * x + shift)
        sigma = max(1.4826 * float(np.median(np.abs(residual - np.median(residual)))), floor)
        magnitude = np.abs(residual) / (k * sigma)
        weights = np.where(magnitude <= 1.0, 1.0, 1.0 / np.maximum(magnitude, 1e-300))
        new_scale, new_shift = _least_squares(x, y, weights)
        converged = abs(new_scale - scale) <= 1e-12 * abs(scale) and abs(new_shift - shift) <= 1e-12 * max(
            1, abs(shift)
        )
        scale, shift = new_scale, new_shift
        if converged:
            break
    return scale, shift, weights >= 1.0


#: the depth estimators by name; ``get_depth_estimator(name, **config)`` builds one
DEPTH_ESTIMATORS: Registry[DepthEstimator] = Registry(
    "depth estimator",
    {
        "onnx": "genhoi.perception.depth:OnnxDepthEstimator",
        "sim": "genhoi.sim.depth:SimDepthEstimator",
    },
)
get_depth_estimator = DEPTH_ESTIMATORS.create
