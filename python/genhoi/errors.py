"""The exception hierarchy of genhoi.

Every error genhoi raises derives from :class:`GenhoiError`. Errors about bad arguments
derive from :class:`InvalidInputError`, which is also a :class:`ValueError`, and name the
offending input in their message. The Rust core's error enum maps onto these classes one
variant to one class (``crates/genhoi_py/src/errors.rs``).
"""

from __future__ import annotations


class GenhoiError(Exception):
    """Base of every genhoi error."""


class InvalidInputError(GenhoiError, ValueError):
    """An argument is unacceptable; the message names it."""


class ShapeError(InvalidInputError):
    """An array has the wrong shape or length."""


class NonFiniteError(InvalidInputError):
    """An array holds NaN or infinity."""


class UrdfError(GenhoiError, ValueError):
    """A robot description could not be read or is not a usable kinematic tree."""


class UnknownNameError(InvalidInputError, KeyError):
    """A link, joint or frame name that the model does not have."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0]) if self.args else ""


class FileFormatError(InvalidInputError):
    """A file could not be parsed in the expected format."""


class UnknownJointNameError(FileFormatError, UnknownNameError):
    """A motion file names a joint the robot does not have (its columns cannot be put in the robot's order)."""


class UnsafePickleError(FileFormatError):
    """A pickle names a global outside what GMR motion files hold (numpy arrays and plain values):
    it is refused unread, since loading it could run arbitrary code."""


class MeshError(InvalidInputError):
    """A triangle mesh is unusable (empty, an index out of range, only degenerate faces) or lacks a
    property a query needs (``contains`` / ``signed_distance`` need a closed mesh)."""


class ExtractionError(GenhoiError):
    """Constraint extraction (key frame, depth, hands, contacts) could not produce a trustworthy answer."""


class KeyframeSelectionError(ExtractionError):
    """No key frame could be chosen (e.g. a VLM kept answering with no usable frame index)."""


class NoContactInWindowError(KeyframeSelectionError):
    """No sampled frame of a key-frame window shows the hands at the object (the contact may precede the window)."""


class DepthFitError(ExtractionError):
    """The metric scale of a relative depth map could not be recovered (e.g. too few object pixels)."""


class HandDetectionError(ExtractionError):
    """The hands could not be located in a frame (e.g. an empty hand mask, no hand keypoints)."""


class Interrupted(GenhoiError):
    """A long command (``genhoi bench``) was stopped by SIGTERM or SIGINT; work finished before the
    signal is kept (the bench's cache)."""

    def __init__(self, signal_number: int):
        import signal

        self.signal_number = int(signal_number)
        super().__init__(f"interrupted by {signal.Signals(self.signal_number).name}")


__all__ = [
    "NoContactInWindowError",
    "GenhoiError",
    "InvalidInputError",
    "ShapeError",
    "NonFiniteError",
    "UrdfError",
    "UnknownNameError",
    "FileFormatError",
    "UnsafePickleError",
    "UnknownJointNameError",
    "MeshError",
    "ExtractionError",
    "KeyframeSelectionError",
    "DepthFitError",
    "HandDetectionError",
    "Interrupted",
]
