"""Checked reading of the arrays inside motion files: every failure is a typed error naming the field."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import FileFormatError, InvalidInputError, ShapeError


def read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` archive, read without pickle (object arrays are refused with
    genhoi's own message, never numpy's advice to load them unsafely)."""
    try:
        archive = np.load(path, allow_pickle=False)
    except OSError as error:
        raise FileFormatError(f"path: cannot read {path}: {error.strerror or error}") from None
    except Exception:  # numpy's ValueError for text / pickled content, zipfile errors, ...
        raise FileFormatError(f"path: {path} is not an .npz archive of numeric arrays") from None
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise FileFormatError(f"path: {path} holds a single array (.npy), not an .npz archive of named arrays")
    with archive:
        arrays = {}
        for name in archive.files:
            try:
                arrays[name] = archive[name]
            except ValueError:
                raise FileFormatError(f"{name} (in {path}): holds Python objects; only numeric and string arrays "
                                      "are read") from None  # fmt: skip
            except Exception as error:
                raise FileFormatError(f"{name} (in {path}): unreadable ({type(error).__name__})") from None
    return arrays


def numeric(value, name: str) -> np.ndarray:
    """``value`` as a float64 array, or :class:`FileFormatError` naming ``name`` (complex values are refused,
    not silently cut to their real part)."""
    if np.iscomplexobj(value):
        raise FileFormatError(f"{name}: expected a real numeric array, got complex values")
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise FileFormatError(f"{name}: expected a numeric array, got dtype {np.asarray(value).dtype}") from None


def table(value, name: str, width: int | tuple[int, ...]) -> np.ndarray:
    """``value`` as a float64 ``(T, width)`` array (``width`` one of several when a tuple), else a typed error."""
    widths = (width,) if isinstance(width, int) else tuple(width)
    array = numeric(value, name)
    if array.ndim != 2 or array.shape[1] not in widths:
        expected = " or ".join(f"(T, {w})" for w in widths)
        raise ShapeError(f"{name}: expected {expected}, got {array.shape}")
    return array


def frame_rate(value, name: str, one_element_array: bool = True) -> float:
    """A file's frame rate: a positive finite number stored as a scalar or (``one_element_array``) a
    one-element array such as BeyondMimic's ``fps (1,)``."""
    from ...trajectory import _fps_value

    if not one_element_array or not isinstance(value, np.ndarray):
        return _fps_value(value, name)
    array = np.asarray(value)
    if array.dtype.kind not in "iuf" or array.size != 1:
        raise InvalidInputError(f"{name}: must be one real number of frames per second, got {array.dtype} "
                                f"{array.shape}")  # fmt: skip
    return _fps_value(array.reshape(()).item(), name)


def names(value, name: str) -> tuple[str, ...]:
    """A ``(n,)`` array of strings as a tuple of ``str`` (typed error for anything else)."""
    array = np.asarray(value)
    if array.dtype.kind not in "US" or array.ndim != 1:
        raise FileFormatError(f"{name}: expected a (n,) array of strings, got {array.dtype} {array.shape}")
    return tuple(item.decode() if isinstance(item, bytes) else str(item) for item in array.tolist())


__all__ = ["read_npz", "numeric", "table", "frame_rate", "names"]
