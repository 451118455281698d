"""argparse value types of the ``genhoi`` command line: every flag is parsed and validated by its
type before any work starts, and a bad value is argparse's usage error naming the flag."""

from __future__ import annotations

import argparse

import numpy as np


def _integer(text: str, expected: str) -> int:
    """``int(text)``, or argparse's error saying what was ``expected``."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None


def frame_index_or_auto(text: str) -> str:
    """``auto`` or a frame index ≥ 0."""
    if text == "auto":
        return text
    value = _integer(text, "a frame index or 'auto'")
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a frame index ≥ 0, got {value}")
    return str(value)


def positive_int(text: str) -> int:
    value = _integer(text, "a positive integer")
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def image_size(text: str) -> int:
    value = positive_int(text)
    if not 16 <= value <= 8192:
        raise argparse.ArgumentTypeError(f"expected an image size of 16 to 8192 px, got {value}")
    return value


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def non_negative_float(text: str) -> float:
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number ≥ 0, got {text!r}")
    return value


def distance_list(text: str) -> tuple[float, ...]:
    """Comma-separated positive distances (m), at least one."""
    values = tuple(positive_float(part.strip()) for part in text.split(",") if part.strip())
    if not values:
        raise argparse.ArgumentTypeError("expected at least one distance, e.g. 1.0,1.5")
    return values


def angle_list(text: str) -> tuple[float, ...]:
    """Comma-separated finite angles (deg); may be empty."""
    return tuple(finite_float(part.strip()) for part in text.split(",") if part.strip())


def name_list(choices: tuple[str, ...]):
    """An argparse type: comma-separated names, each one of ``choices``, at least one, no repeats."""

    def parse(text: str) -> tuple[str, ...]:
        names = tuple(part.strip() for part in text.split(",") if part.strip())
        unknown = [name for name in names if name not in choices]
        if unknown:
            raise argparse.ArgumentTypeError(f"unknown {unknown}; choose from {', '.join(choices)}")
        if not names:
            raise argparse.ArgumentTypeError(f"expected at least one of {', '.join(choices)}")
        if len(set(names)) != len(names):
            raise argparse.ArgumentTypeError(f"repeated names in {text!r}")
        return names

    return parse


__all__ = [
    "frame_index_or_auto",
    "positive_int",
    "image_size",
    "finite_float",
    "positive_float",
    "non_negative_float",
    "distance_list",
    "angle_list",
    "name_list",
]
