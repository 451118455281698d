"""A restricted unpickler for GMR motion files: no code runs while a pickle is read.

``pickle.load`` calls whatever callable a file names, so a hostile ``.pkl`` can run any code
(``os.system`` through ``__reduce__``). GMR writes a plain dict of numpy arrays, numbers,
strings, lists and ``None``; :func:`load_restricted` admits exactly that and refuses every other
global with :class:`~genhoi.errors.UnsafePickleError`, before anything is called.

Admitted globals (what numpy's own pickling of arrays, scalars and dtypes names):

- ``numpy.ndarray``, ``numpy.dtype``;
- ``numpy.core.multiarray._reconstruct`` / ``scalar`` and ``numpy.core.numeric._frombuffer``
  (numpy 1.x module paths), and the same names under ``numpy._core`` (numpy 2.x): both
  resolve to the installed numpy's functions, so files from either numpy major load;
- ``_codecs.encode`` (how protocols 0–2 store the raw bytes of an array).

Builtin containers and scalars (dict, list, tuple, str, bytes, int, float, bool, None) need no
global and are always admitted.
"""

from __future__ import annotations

import io
import pickle
from typing import Any, BinaryIO

from .errors import UnsafePickleError

#: ``(module suffix after numpy.core / numpy._core, name)`` pairs numpy's pickles name.
_NUMPY_CORE_NAMES = frozenset({("multiarray", "_reconstruct"), ("multiarray", "scalar"), ("numeric", "_frombuffer")})
_NUMPY_NAMES = frozenset({"ndarray", "dtype"})
_CORE_PREFIXES = ("numpy.core.", "numpy._core.")


def _numpy_core_attribute(submodule: str, name: str) -> Any:
    """``name`` from the installed numpy's core ``submodule`` (numpy 2: ``numpy._core``, 1: ``numpy.core``)."""
    import importlib

    try:
        module = importlib.import_module(f"numpy._core.{submodule}")
    except ImportError:  # numpy 1.x
        module = importlib.import_module(f"numpy.core.{submodule}")
    return getattr(module, name)


class RestrictedUnpickler(pickle.Unpickler):
    """An unpickler that resolves only the globals listed in the module docstring."""

    def find_class(self, module: str, name: str) -> Any:
        for prefix in _CORE_PREFIXES:
            if module.startswith(prefix) and (module[len(prefix) :], name) in _NUMPY_CORE_NAMES:
                return _numpy_core_attribute(module[len(prefix) :], name)
        if module == "numpy" and name in _NUMPY_NAMES:
            import numpy

            return getattr(numpy, name)
        if module == "_codecs" and name == "encode":
            import _codecs

            return _codecs.encode
        raise UnsafePickleError(
            f"refusing to load the global '{module}.{name}': a GMR motion pickle holds only numpy arrays and "
            "plain Python values (this file may try to run code)"
        )

    def persistent_load(self, pid: Any) -> Any:
        raise UnsafePickleError("refusing a pickle with persistent ids (not written by GMR)")


def load_restricted(handle: BinaryIO) -> Any:
    """Reads one pickle from ``handle`` with :class:`RestrictedUnpickler`.

    Raises:
        UnsafePickleError: the pickle names a global outside the admitted set.
        pickle.UnpicklingError, EOFError, ValueError, TypeError, ...: a malformed stream (the caller
            maps these to :class:`~genhoi.errors.FileFormatError`).
    """
    return RestrictedUnpickler(handle).load()


def loads_restricted(data: bytes) -> Any:
    """:func:`load_restricted` on bytes."""
    return load_restricted(io.BytesIO(data))


__all__ = ["RestrictedUnpickler", "load_restricted", "loads_restricted"]
