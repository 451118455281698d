"""Which motion format a file is in, decided by its content (never by its suffix alone):

- a zip archive (``PK\\x03\\x04``) is an ``.npz``: with ``qpos`` a genhoi motion, with ``joint_pos`` a
  whole-body-tracking motion;
- a binary pickle (protocol ≥ 2 opens with ``\\x80``) is a GMR motion pickle;
- text whose first line is comma-separated numbers is a LAFAN1/GMR CSV;
- an old text-protocol pickle is only recognised by its ``.pkl`` / ``.pickle`` suffix.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import FileFormatError
from ...trajectory import GMR_PICKLE_SUFFIXES
from .arrays import read_npz
from .genhoi_npz import is_genhoi_npz
from .records import MotionFormat
from .whole_body_npz import is_whole_body_npz

ZIP_MAGIC = b"PK\x03\x04"
PICKLE_PROTOCOL_2_OR_LATER = b"\x80"
KNOWN = "genhoi .npz (qpos), whole-body-tracking .npz (joint_pos), GMR .pkl/.pickle or LAFAN1/GMR .csv"


def detect_format(path: str | Path) -> MotionFormat:
    """The :class:`MotionFormat` of the file at ``path``, from its content.

    Raises:
        FileFormatError: a missing or unreadable file, or content that is none of the formats.
    """
    path = Path(path)
    head = _head(path)
    if head.startswith(ZIP_MAGIC):
        return _npz_format(path, read_npz(path))
    if head.startswith(PICKLE_PROTOCOL_2_OR_LATER):
        return MotionFormat.GMR_PICKLE
    if _looks_like_csv(head):
        return MotionFormat.GMR_CSV
    if path.suffix.lower() in GMR_PICKLE_SUFFIXES:
        return MotionFormat.GMR_PICKLE
    raise FileFormatError(f"path: {path} is not a motion file genhoi reads ({KNOWN})")


def _npz_format(path: Path, arrays: dict[str, np.ndarray]) -> MotionFormat:
    if is_genhoi_npz(arrays):
        return MotionFormat.GENHOI_NPZ
    if is_whole_body_npz(arrays):
        return MotionFormat.WHOLE_BODY_NPZ
    raise FileFormatError(f"path: {path} is an .npz with neither 'qpos' (genhoi) nor 'joint_pos' (whole-body "
                          f"tracking); it holds {sorted(arrays)}")  # fmt: skip


def _head(path: Path, size: int = 4096) -> bytes:
    if not path.is_file():
        raise FileFormatError(f"path: motion file {path} not found")
    try:
        with open(path, "rb") as handle:
            return handle.read(size)
    except OSError as error:
        raise FileFormatError(f"path: cannot read {path}: {error.strerror or error}") from None


def _looks_like_csv(head: bytes) -> bool:
    """True if the first line of ``head`` is at least two comma-separated numbers."""
    try:
        line = head.decode("ascii").splitlines()[0]
    except (UnicodeDecodeError, IndexError):
        return False
    fields = line.split(",")
    if len(fields) < 2:
        return False
    try:
        [float(field) for field in fields]
    except ValueError:
        return False
    return True


__all__ = ["detect_format", "GMR_PICKLE_SUFFIXES"]
