"""Hand visibility from the colour inside the hand mask (paper Sec. III-B: "The hand visibility can
be determined based on the color region within the hand mask").

The robot's hands have a known colour (the G1's rubber hands: MJCF material ``rubber_hand``, rgba
``(0.12, 0.12, 0.12)``, dark grey) that differs from the object's. Inside the hand's image region
— a boolean mask, or a disk of ``radius`` pixels around a 2D keypoint — we count the pixels whose
HSV colour matches the hand colour. If the hand is in front of the object most of them do; if the
object occludes it, they show the object's colour instead.

Colour matching (:class:`ColourThresholds`, HSV with H in degrees, S and V in [0, 1], computed
with OpenCV from RGB):

- **achromatic** reference (S < ``achromatic_saturation``, e.g. the dark-grey hand): a pixel
  matches if it is grey too — its saturation below ``achromatic_saturation`` or its chroma
  ``max(R, G, B) − min(R, G, B)`` below ``achromatic_chroma`` (the saturation of a dark pixel is a
  ratio of small numbers: a few levels of codec noise on a 0.12-grey hand give S > 0.25) — and its
  value lies within ``value_ratio`` times the reference value (shading scales brightness; hue is
  meaningless);
- **chromatic** reference (e.g. a cardboard-brown box): a pixel matches if it is not grey, its hue
  is within ``hue_tolerance`` degrees (circularly), its saturation within ``saturation_tolerance``
  of the reference's, and its value within ``value_ratio``.

Decision (:class:`VisibilityThresholds`): ``confidence`` = fraction of mask pixels matching the
hand colour; the hand is visible iff ``confidence ≥ min_hand_fraction`` and, when an object
colour is given, ``confidence ≥ object_fraction`` (the fraction matching the object colour).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import InvalidInputError, ShapeError
from ..robot import G1_HAND_RGB
from .image import disc_mask

__all__ = [
    "G1_HAND_RGB",
    "ColourThresholds",
    "VisibilityThresholds",
    "Visibility",
    "hand_visibility",
    "colour_matches",
    "disk_mask",
    "disc_mask",
]


@dataclass(frozen=True)
class ColourThresholds:
    """When a pixel "has" a reference colour (see the module docstring).

    Attributes:
        hue_tolerance: max circular hue difference for chromatic colours (degrees).
        saturation_tolerance: max saturation difference for chromatic colours.
        achromatic_saturation: saturation below which a colour counts as grey (no hue).
        achromatic_chroma: chroma (``max − min`` of R, G, B in [0, 1]) below which a pixel counts as grey
            whatever its saturation (dark pixels).
        value_ratio: (min, max) of pixel value / reference value accepted (shading, lighting).
    """

    hue_tolerance: float = 20.0
    saturation_tolerance: float = 0.35
    achromatic_saturation: float = 0.25
    value_ratio: tuple[float, float] = (0.3, 2.5)
    achromatic_chroma: float = 0.05


@dataclass(frozen=True)
class VisibilityThresholds:
    """The visible/occluded decision (see the module docstring).

    Attributes:
        min_hand_fraction: least fraction of mask pixels matching the hand colour for "visible".
        colour: the per-pixel colour test.
    """

    min_hand_fraction: float = 0.35
    colour: ColourThresholds = field(default_factory=ColourThresholds)


@dataclass(frozen=True)
class Visibility:
    """Whether a hand is visible (not occluded by the object) in a frame.

    Attributes:
        visible: the decision.
        confidence: fraction of the mask's pixels matching the hand colour, in [0, 1].
        object_fraction: fraction matching the object colour (0 when none was given).
        pixel_count: number of pixels in the mask (0: the mask is empty or off-image, and the
            hand is reported not visible).
    """

    visible: bool
    confidence: float
    object_fraction: float
    pixel_count: int


def _rgb_unit(colour, name: str) -> np.ndarray:
    values = np.asarray(colour, dtype=np.float64).reshape(-1)
    if values.shape not in ((3,), (4,)):
        raise ShapeError(f"{name}: expected RGB or RGBA, got {values.shape}")
    rgb = values[:3]
    if rgb.max() > 1.0:  # 0-255 given
        rgb = rgb / 255.0
    if not np.all((rgb >= 0) & (rgb <= 1)):
        raise InvalidInputError(f"{name}: colour components must be in [0, 1] or [0, 255], got {values}")
    return rgb


def _hsv(rgb_unit: np.ndarray) -> np.ndarray:
    """HSV of `(K, 3)` RGB in [0, 1]: H in degrees [0, 360), S and V in [0, 1]."""
    pixels = np.ascontiguousarray(rgb_unit, dtype=np.float32).reshape(-1, 1, 3)
    if len(pixels) == 0:  # OpenCV refuses an empty image
        return np.zeros((0, 3))
    return cv2.cvtColor(pixels, cv2.COLOR_RGB2HSV).reshape(-1, 3).astype(np.float64)


def colour_matches(
    pixels_rgb: np.ndarray, reference_rgb, thresholds: ColourThresholds = ColourThresholds()
) -> np.ndarray:
    """Which of `(K, 3)` RGB pixels (uint8, or floats in [0, 1]) match `reference_rgb` (in [0, 1]
    or 0–255): a `(K,)` bool array (see the module docstring for the rule)."""
    pixels = np.asarray(pixels_rgb)
    if pixels.ndim != 2 or pixels.shape[1] != 3:
        raise ShapeError(f"pixels_rgb: expected (K, 3), got {pixels.shape}")
    unit = pixels / 255.0 if pixels.dtype == np.uint8 else pixels.astype(np.float64)
    hue, saturation, value = _hsv(unit).T
    ref_hue, ref_saturation, ref_value = _hsv(_rgb_unit(reference_rgb, "reference_rgb")[None])[0]
    low, high = thresholds.value_ratio
    ref_value = max(ref_value, 1.0 / 255.0)
    value_ok = (value >= low * ref_value) & (value <= high * ref_value)
    grey = thresholds.achromatic_saturation
    is_grey = (saturation < grey) | (np.ptp(unit, axis=1) < thresholds.achromatic_chroma)
    if ref_saturation < grey:
        return value_ok & is_grey
    hue_difference = np.abs((hue - ref_hue + 180.0) % 360.0 - 180.0)
    return (
        value_ok
        & ~is_grey
        & (np.abs(saturation - ref_saturation) <= thresholds.saturation_tolerance)
        & (hue_difference <= thresholds.hue_tolerance)
    )


def hand_visibility(
    frame: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    keypoint=None,
    radius: float | None = None,
    hand_rgb=G1_HAND_RGB,
    object_rgb=None,
    thresholds: VisibilityThresholds = VisibilityThresholds(),
) -> Visibility:
    """Decides whether a hand is visible from the colour inside its mask.

    Args:
        frame: `(H, W, 3)` RGB image, uint8 (or floats in [0, 1]).
        mask: `(H, W)` bool hand mask; or give `keypoint` (u, v) px and `radius` px instead.
        hand_rgb: the robot hand colour, RGB(A) in [0, 1] (or 0–255); default the G1's.
        object_rgb: the object colour, or None to decide on the hand fraction alone.
        thresholds: see :class:`VisibilityThresholds`.

    Returns:
        :class:`Visibility` with the decision and the matching fractions.
    """
    image = np.asarray(frame)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ShapeError(f"frame: expected (H, W, 3) RGB, got {image.shape}")
    if mask is None:
        if keypoint is None or radius is None:
            raise InvalidInputError("mask: give a (H, W) bool mask, or keypoint and radius")
        mask = disc_mask(image.shape[:2], keypoint, radius)
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != image.shape[:2]:
        raise ShapeError(f"mask: expected {image.shape[:2]}, got {mask.shape}")
    pixels = image[mask]
    count = int(len(pixels))
    if count == 0:
        return Visibility(visible=False, confidence=0.0, object_fraction=0.0, pixel_count=0)
    hand_fraction = float(colour_matches(pixels, hand_rgb, thresholds.colour).mean())
    object_fraction = 0.0
    if object_rgb is not None:
        object_fraction = float(colour_matches(pixels, object_rgb, thresholds.colour).mean())
    visible = hand_fraction >= thresholds.min_hand_fraction and hand_fraction >= object_fraction
    return Visibility(visible=visible, confidence=hand_fraction, object_fraction=object_fraction, pixel_count=count)


#: Former name of :func:`genhoi.perception.image.disc_mask`.
disk_mask = disc_mask
