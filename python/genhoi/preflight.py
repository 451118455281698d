"""Checks run before the first expensive stage: output folders that can be written, input files
that exist and parse. Each raises :class:`~genhoi.errors.InvalidInputError` (or a subclass)
naming the argument, so a bad flag fails in milliseconds instead of after rendering."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import InvalidInputError


def writable_folder(path: str | os.PathLike[str], name: str = "out") -> Path:
    """Creates ``path`` if needed and proves it writable (a probe file is created and removed).

    Raises:
        InvalidInputError: ``path`` is an existing file, or cannot be created or written.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise InvalidInputError(f"{name}: {folder} exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".genhoi-write-probe-"):
            pass
    except OSError as error:
        raise InvalidInputError(f"{name}: cannot write to {folder} ({error.strerror or error})") from None
    return folder


def existing_file(path: str | os.PathLike[str] | None, name: str) -> Path:
    """``path`` as a :class:`Path`, or :class:`InvalidInputError` naming ``name`` when it is not a file."""
    if not path:
        raise InvalidInputError(f"{name}: a file is required")
    file = Path(path)
    if not file.is_file():
        raise InvalidInputError(f"{name}: {file} not found (or not a file)")
    return file


def check_run(config, out: str | os.PathLike[str] | None) -> None:
    """What :func:`genhoi.pipeline.run` checks before its scene stage: the run folder is
    writable, the object mesh and ONNX model files exist, and a ``gmr`` motion file exists and
    parses (read with the restricted unpickler: a hostile pickle is refused here, before any work)."""
    if out is not None:
        writable_folder(out, "out")
    if config.object_mesh:
        existing_file(config.object_mesh, "object_mesh")
    for stage in ("depth", "hands"):
        if getattr(config, stage) == "onnx":
            existing_file(getattr(config, f"{stage}_model"), f"{stage}_model")
    if config.motion == "gmr":
        from .sources import get_motion_source

        existing_file(config.motion_file, "motion_file")
        get_motion_source("gmr", path=config.motion_file).load()


__all__ = ["check_run", "existing_file", "writable_folder"]
