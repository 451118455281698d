"""Argument checks shared by the config types' ``__post_init__`` and the public functions.

Each check raises a typed error from :mod:`genhoi.errors` (an :class:`~genhoi.errors.InvalidInputError`
unless ``error`` names a subclass) whose message starts with the argument's name, and returns the
checked value (arrays as float ``numpy`` arrays) so a caller can check and convert in one step.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from .errors import InvalidInputError, NonFiniteError, ShapeError


#: scalar types accepted without the general test below (config values; per-step value types)
_PLAIN_NUMBERS = (float, int, np.float64, np.int64)


def _is_number(value: Any) -> bool:
    """A real scalar (Python or numpy number, 0-d array), not a bool or a string."""
    if type(value) in _PLAIN_NUMBERS:  # exact types: bool (an int subclass) takes the general test
        return True
    if isinstance(value, (bool, np.bool_, str, bytes)):
        return False
    return np.ndim(value) == 0 and np.isrealobj(value) and np.issubdtype(np.asarray(value).dtype, np.number)


def _shown(value: Any) -> str:
    return repr(value) if isinstance(value, (str, bytes)) else str(value)


def require_positive(name: str, value: Any, *, error: type[InvalidInputError] = InvalidInputError) -> float:
    """``value`` as a float if it is a finite number > 0, else ``error`` naming ``name``."""
    if not (_is_number(value) and math.isfinite(value) and value > 0):
        raise error(f"{name}: must be positive, got {_shown(value)}")
    return float(value)


def require_non_negative(name: str, value: Any, *, error: type[InvalidInputError] = InvalidInputError) -> float:
    """``value`` as a float if it is a finite number ≥ 0, else ``error`` naming ``name``."""
    if not (_is_number(value) and math.isfinite(value) and value >= 0):
        raise error(f"{name}: must be ≥ 0, got {_shown(value)}")
    return float(value)


def require_optional_non_negative(name: str, value: Any) -> float | None:
    """``None`` or a finite number ≥ 0 (:func:`require_non_negative`)."""
    return None if value is None else require_non_negative(name, value)


def require_non_negative_fields(owner: object, names: Iterable[str]) -> None:
    """:func:`require_non_negative` on each attribute ``names`` of ``owner`` (a config dataclass)."""
    for name in names:
        require_non_negative(name, getattr(owner, name))


def require_positive_fields(owner: object, names: Iterable[str]) -> None:
    """:func:`require_positive` on each attribute ``names`` of ``owner`` (a config dataclass)."""
    for name in names:
        require_positive(name, getattr(owner, name))


def require_in_range(name: str, value: Any, low: float, high: float) -> float:
    """``value`` as a float if it is a finite number with ``low ≤ value ≤ high``."""
    if not (_is_number(value) and math.isfinite(value) and low <= value <= high):
        raise InvalidInputError(f"{name}: must be in [{low}, {high}], got {_shown(value)}")
    return float(value)


def require_less(low_name: str, low: float, high_name: str, high: float) -> None:
    """``low < high`` (two numbers checked on their own), else an
    :class:`~genhoi.errors.InvalidInputError` naming both arguments."""
    if not low < high:
        raise InvalidInputError(f"{low_name}, {high_name}: need {low_name} < {high_name}, got {low}, {high}")


def require_at_most(low_name: str, low: float, high_name: str, high: float) -> None:
    """``low ≤ high`` (two numbers checked on their own), else an
    :class:`~genhoi.errors.InvalidInputError` naming both arguments."""
    if not low <= high:
        raise InvalidInputError(f"{low_name}, {high_name}: need {low_name} <= {high_name}, got {low}, {high}")


def require_band(low_name: str, low: float, high_name: str, high: float) -> None:
    """``0 ≤ low < high`` (e.g. the errors over which a rate falls from 1): :func:`require_non_negative` on
    ``low``, then :func:`require_less`."""
    require_non_negative(low_name, low)
    require_less(low_name, low, high_name, high)


def require_finite_array(name: str, value: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``value`` as a float array of ``shape`` (``None``: any) with only finite entries:
    :class:`~genhoi.errors.ShapeError` / :class:`~genhoi.errors.NonFiniteError` otherwise."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name}: expected numbers, got {type(value).__name__}") from exc
    if shape is not None and array.shape != tuple(shape):
        raise ShapeError(f"{name}: expected shape {tuple(shape)}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise NonFiniteError(f"{name}: has non-finite entries")
    return array


def require_shape(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float array of ``shape`` (e.g. ``(4, 4)`` for a pose), else a
    :class:`~genhoi.errors.ShapeError` naming ``name`` (values are not checked)."""
    array = np.asarray(value, dtype=float)
    if array.shape != tuple(shape):
        raise ShapeError(f"{name}: expected {tuple(shape)}, got {array.shape}")
    return array


def require_non_negative_array(name: str, value: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """:func:`require_finite_array` with every entry ≥ 0."""
    array = require_finite_array(name, value, shape)
    if np.any(array < 0):
        raise InvalidInputError(f"{name}: must be finite and ≥ 0 everywhere")
    return array


def require_integer(name: str, value: Any) -> int:
    """``value`` as an int: an integer, or a float with an integral value; anything else (2.9, NaN,
    a bool, a string) is an :class:`InvalidInputError` naming ``name``."""
    if isinstance(value, (bool, np.bool_)):
        raise InvalidInputError(f"{name}: must be an integer, got {value!r}")
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)) and np.isfinite(value) and float(value).is_integer():
        return int(value)
    raise InvalidInputError(f"{name}: must be an integer, got {type(value).__name__} {value!r}")


def require_real_array(name: str, value: Any, ndim: int | None = None) -> np.ndarray:
    """A C-contiguous float64 copy of ``value`` (with ``ndim`` dimensions when given), else a typed
    error naming ``name``; strings, objects and complex numbers are refused."""
    try:
        raw = np.asarray(value)
        if raw.dtype.kind not in "biuf":
            raise TypeError
        array = np.ascontiguousarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name}: expected a real numeric array, got {type(value).__name__}") from None
    if ndim is not None and array.ndim != ndim:
        raise ShapeError(f"{name}: expected {ndim} dimension(s), got shape {array.shape}")
    return array


__all__ = [
    "require_positive",
    "require_non_negative",
    "require_optional_non_negative",
    "require_non_negative_fields",
    "require_positive_fields",
    "require_in_range",
    "require_less",
    "require_at_most",
    "require_band",
    "require_finite_array",
    "require_non_negative_array",
    "require_integer",
    "require_real_array",
]
