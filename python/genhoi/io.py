"""File output and input in one place: atomic writes (temp file + rename), PNG images and JSON records.

Every file genhoi writes goes through :func:`atomic_write`, so a crash never leaves a half-written file.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FileFormatError, ShapeError


def atomic_write(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Writes through a temporary file in the same folder, then renames it into place, so
    a crash never leaves a half-written ``path``. ``write(tmp_path)`` does the writing."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600: give the mode any new file gets
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    """The process umask (read from /proc on Linux; elsewhere set and restored)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Writes an ``(H, W, 3) uint8`` RGB image as PNG, atomically."""
    import cv2

    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ShapeError(f"rgb: expected (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")

    def write(tmp: Path) -> None:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
            raise OSError(f"cannot write {tmp}")

    return atomic_write(path, write)


def write_json(path: str | Path, record: Any, indent: int | None = 2) -> Path:
    """Writes ``record`` (JSON-serialisable) as JSON text with ``indent``, atomically."""
    text = json.dumps(record, indent=indent)
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def read_json(path: str | Path, what: str = "file") -> Any:
    """The JSON record in ``path``; :class:`~genhoi.errors.FileFormatError` naming ``what`` if it cannot be read
    or parsed."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise FileFormatError(f"{what}: cannot read {path} as JSON ({error})") from error


def to_jsonable(value: Any) -> Any:
    """``value`` with numpy arrays and scalars, tuples and enums turned into plain JSON types (recursively)."""
    import enum

    if isinstance(value, dict):
        return {k: to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, enum.Enum):
        return value.value
    return value


__all__ = ["atomic_write", "write_png", "write_json", "read_json", "to_jsonable"]
