"""Small image helpers shared by the perception backends and their emulators."""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError, ShapeError


def check_rgb_image(image: np.ndarray) -> np.ndarray:
    """``image`` as an array, checked to be ``(H, W, 3)`` RGB (:class:`~genhoi.errors.ShapeError` otherwise)."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ShapeError(f"image: expected (H, W, 3) RGB, got {image.shape}")
    return image


def disc_mask(shape: tuple[int, int], center, radius: float) -> np.ndarray:
    """``(H, W)`` bool mask of the pixels within ``radius`` px (> 0) of ``center = (u, v)`` = (column, row),
    clipped to the image."""
    if radius <= 0:
        raise InvalidInputError(f"radius: must be > 0 pixels, got {radius}")
    u, v = (float(c) for c in np.asarray(center, dtype=np.float64).reshape(2))
    rows, columns = np.ogrid[: shape[0], : shape[1]]
    return (columns - u) ** 2 + (rows - v) ** 2 <= radius**2


def pixel_window(column: int, row: int, radius: int, shape: tuple[int, ...]) -> tuple[int, int, int, int]:
    """``(r0, r1, c0, c1)``: rows ``r0:r1`` and columns ``c0:c1`` of the ``(2·radius + 1)²`` px square around the
    pixel ``(column, row)``, clipped to an image of ``shape`` ``(H, W, ...)`` (an empty range where it is off it)."""
    r0, r1 = max(row - radius, 0), min(row + radius + 1, shape[0])
    c0, c1 = max(column - radius, 0), min(column + radius + 1, shape[1])
    return r0, r1, c0, c1


__all__ = ["check_rgb_image", "disc_mask", "pixel_window"]
