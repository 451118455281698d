"""Backends chosen by name: each stage keeps a table ``name → "module:Class"`` and builds the
chosen backend on first use, so optional dependencies (onnxruntime, openai, …) are imported
only by the backend that needs them."""

from __future__ import annotations

from importlib import import_module

from .errors import UnknownNameError


def build_backend(table: dict[str, str], name: str, kind: str, **config):
    """``table[name]`` instantiated with ``config``; an unknown ``name`` raises
    :class:`~genhoi.errors.UnknownNameError` naming ``kind`` and the known names."""
    try:
        target = table[name]
    except KeyError:
        raise UnknownNameError(f"name: unknown {kind} '{name}' (known: {sorted(table)})") from None
    module_name, class_name = target.split(":")
    return getattr(import_module(module_name), class_name)(**config)
