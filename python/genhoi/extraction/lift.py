"""Lifting a hand keypoint to 3D: robust depth around the keypoint, keypoint track fit, visibility by colour."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..camera import Camera
from ..errors import HandDetectionError
from ..robot import G1_WRIST_RGB
from ..perception.image import pixel_window
from ..perception.visibility import Visibility, VisibilityThresholds, colour_matches


def hand_colour_visibility(
    image: np.ndarray,
    region: np.ndarray,
    hand_rgb: np.ndarray,
    object_rgb: np.ndarray,
    thresholds: VisibilityThresholds = VisibilityThresholds(),
    depth_ok: np.ndarray | None = None,
) -> Visibility:
    """:func:`genhoi.perception.visibility.hand_visibility` for a hand of several colours: the hand fraction counts the
    region's pixels matching any of ``hand_rgb (k, 3)`` (and, given ``depth_ok (H, W)`` bool, whose depth is
    consistent with a hand touching the object); visible iff that fraction ≥ ``thresholds.min_hand_fraction``
    and ≥ the object-colour fraction."""
    pixels = np.asarray(image)[region]
    if len(pixels) == 0:
        return Visibility(visible=False, confidence=0.0, object_fraction=0.0, pixel_count=0)
    matches = np.zeros(len(pixels), dtype=bool)
    for colour in np.atleast_2d(hand_rgb):
        matches |= colour_matches(pixels, colour, thresholds.colour)
    if depth_ok is not None:
        matches &= np.asarray(depth_ok, dtype=bool)[region]
    hand_fraction = float(matches.mean())
    object_fraction = float(colour_matches(pixels, object_rgb, thresholds.colour).mean())
    visible = hand_fraction >= thresholds.min_hand_fraction and hand_fraction >= object_fraction
    return Visibility(
        visible=visible, confidence=hand_fraction, object_fraction=object_fraction, pixel_count=len(pixels)
    )


def mask_interior(mask: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool: the pixels of ``mask`` at least 2 px from its border (a 5×5 erosion), whose depth a
    monocular network does not smear with what lies beside the hand."""
    return cv2.erode(np.asarray(mask, dtype=np.uint8), np.ones((5, 5), np.uint8)).astype(bool)


def sliver_depth(
    mask: np.ndarray,
    metric_depth: np.ndarray,
    mask_depth: float,
    *,
    min_pixels: int,
    percentile: float,
    depth_sigma_m: float,
    smeared_depth_sigma_m: float,
) -> tuple[float, float | None]:
    """The surface search's depth and its standard deviation (m) for a visible hand of ``mask (H, W)`` bool whose
    depth :func:`lift_keypoint` measured as ``mask_depth`` (m) on ``metric_depth (H, W)`` (m).

    - At least ``min_pixels`` pixels in :func:`mask_interior`: not a sliver, ``(mask_depth, None)`` (the
      calibrated ``depth_sigma_m``).
    - None: a sliver every pixel of which lies within 2 px of the mask's border, where a monocular network
      smears the hand's depth with its neighbours' (the robot's nearer arm beside a hidden hand's edge):
      ``(mask_depth, max(depth_sigma_m, smeared_depth_sigma_m))``.
    - ``0 < n < min_pixels`` (a narrow hand, e.g. one seen edge-on on a face seen obliquely): its core is clear
      of the border, so the ``percentile`` of the core's ``n`` depths is the hand's depth, with
      ``depth_sigma_m · √(min_pixels / n)`` (the calibrated σ, measured with ``min_pixels`` pixels or more,
      widened as a standard error of fewer pixels; at most the smeared σ). Without it a 107 px hand on the
      carried box's side (turned 30°, incidence 79°: 1 px there is 3.6 cm along the face) with a 6 px core lost
      its depth term and slid 5 cm along the face after its keypoint.
    """
    smeared = max(depth_sigma_m, smeared_depth_sigma_m)
    core = mask_interior(mask)
    values = np.asarray(metric_depth)[core]
    values = values[np.isfinite(values) & (values > 0)]
    if len(values) >= min_pixels:
        return mask_depth, None
    if len(values) == 0:
        return mask_depth, smeared
    return float(np.percentile(values, percentile)), min(
        smeared, depth_sigma_m * float(np.sqrt(min_pixels / len(values)))
    )


def lift_keypoint(
    camera: Camera,
    metric_depth: np.ndarray,
    point: np.ndarray,
    *,
    window_px: int = 3,
    mask: np.ndarray | None = None,
    min_mask_pixels: int = 8,
    mask_percentile: float = 50.0,
) -> tuple[np.ndarray, float]:
    """Back-projects a pixel with a robust depth: the median of the finite metric depths in a
    ``(2·window_px+1)²`` window around ``point``. With a ``mask`` (eroded by 2 px when enough survives), the
    ``mask_percentile`` percentile (default the median) is over mask pixels only, the window doubling up to 3
    times until ``min_mask_pixels`` of them are in it; without one (or with none near), the median over every
    finite pixel, the window doubling until it has one.

    Returns ``((3,) world point, depth used (m))``; :class:`~genhoi.errors.HandDetectionError` if no depth.
    """
    height, width = metric_depth.shape
    if mask is not None:  # drop the mask's border: depth there is smeared with what lies beside the hand
        eroded = mask_interior(mask)
        mask = eroded if np.count_nonzero(eroded) >= min_mask_pixels else mask
    u, v = float(point[0]), float(point[1])
    if not (np.isfinite(u) and np.isfinite(v)) or not (-0.5 <= u < width - 0.5 and -0.5 <= v < height - 0.5):
        raise HandDetectionError(f"point: hand keypoint ({u:.1f}, {v:.1f}) lies outside the {width}×{height} image")
    column, row = int(round(u)), int(round(v))

    def window(radius: int, within: np.ndarray | None) -> np.ndarray:
        r0, r1, c0, c1 = pixel_window(column, row, radius, metric_depth.shape)
        values = metric_depth[r0:r1, c0:c1]
        keep = np.isfinite(values) & (values > 0)
        if within is not None:
            keep &= within[r0:r1, c0:c1]
        return values[keep]

    base = max(1, int(window_px))
    if mask is not None:  # the hand's own pixels, searched up to 8× the window (a keypoint just off the mask)
        for radius in (base, 2 * base, 4 * base, 8 * base):
            values = window(radius, mask)
            if len(values) >= min_mask_pixels:
                depth = float(np.percentile(values, mask_percentile))
                return camera.unproject(np.array([[u, v]]), np.array([depth]))[0], depth
    for radius in (base, 2 * base, 4 * base, 8 * base):
        values = window(radius, None)
        if len(values):
            depth = float(np.median(values))
            return camera.unproject(np.array([[u, v]]), np.array([depth]))[0], depth
    raise HandDetectionError(f"metric depth: no finite depth around the hand keypoint ({u:.1f}, {v:.1f})")


def fit_keypoint_track(frames: np.ndarray, points: np.ndarray, confidences: np.ndarray, key_frame: int) -> np.ndarray:
    """Confidence-weighted least-squares line through ``points (n, 2)`` over ``frames (n,)``, evaluated at
    ``key_frame`` (with one frame, that frame's point)."""
    frames = np.asarray(frames, dtype=float)
    weights = np.maximum(np.asarray(confidences, dtype=float), 1e-6)
    if len(frames) < 3 or np.ptp(frames) == 0:
        return (points * weights[:, None]).sum(0) / weights.sum()
    design = np.column_stack([np.ones_like(frames), frames - key_frame])
    sqrt_w = np.sqrt(weights)[:, None]
    coefficients, *_ = np.linalg.lstsq(design * sqrt_w, points * sqrt_w, rcond=None)
    return coefficients[0]


@dataclass
class HandLift:
    """One hand after lifting: its keypoint (px), coarse point (world), visibility, the depth of its mask (m;
    the window's when it has none; a narrow visible hand's core's, :func:`sliver_depth`), the depth seen at the
    keypoint (m) and the standard deviation of the surface search's depth term for this hand (m; None: the
    config's ``depth_sigma_m``)."""

    keypoint: np.ndarray
    coarse: np.ndarray
    visibility: Visibility
    hand_depth: float
    seen_depth: float
    depth_sigma_m: float | None = None


__all__ = [
    "HandLift",
    "G1_WRIST_RGB",
    "hand_colour_visibility",
    "lift_keypoint",
    "mask_interior",
    "sliver_depth",
    "fit_keypoint_track",
]
