"""Which of proxsuite's compiled builds solves the stance QP, for run-to-run reproducibility.

The ``proxsuite`` wheel ships three builds of the same solver: ``proxsuite_pywrap_avx512``,
``proxsuite_pywrap_avx2`` and the portable ``proxsuite_pywrap``; ``import proxsuite`` loads the
widest the CPU supports. The two vectorized builds are not bit-reproducible: the same dense QP,
solved by a fresh ``proxqp.dense.QP`` object with the same inputs, gives one of two results that
differ in the last bits, depending on where the solver's workspace lands in memory (measured on
this project's 2-core x86-64 machine, proxsuite 0.8.0: 16 fresh solves of one 70-variable QP gave
2 distinct solutions with the AVX-512 and the AVX2 build, 1 with the portable build, at 0.92,
1.04 and 0.86 ms each). A whole-body rollout amplifies a last-bit difference, so a bench cell run
twice on the same code gave different outcomes now and then (±1 trial); with the portable build
two runs of ``genhoi bench --objects box,chair,table --distances 1.5 --trials 1 --methods full
--no-table4`` gave the same ``results.json`` but for timings (main's AVX-512 build: two fields
differed). The cost, ``benches/bench_whole_body_qp.py --proxsuite-build portable|widest`` (stance
box hold, load ~2.3 on 2 cores): warm stance solve median 0.164 vs 0.154 ms, the rollout's
real-time factor 8.1× vs 8.7× CPU time.

:func:`proxqp_module` therefore imports proxsuite with its portable build
(:attr:`ProxsuiteBuild.PORTABLE`, the default) when the process has not imported proxsuite yet.
Only one build can live in a process (their nanobind types share names: importing a second one
aborts the interpreter), so if proxsuite was imported before — by the user, or by ``qpsolvers``
— the build already loaded is used and :func:`loaded_build` says which.
"""

from __future__ import annotations

import enum
import importlib
import sys
import types
from typing import Any

__all__ = ["ProxsuiteBuild", "loaded_build", "proxqp_module"]


class ProxsuiteBuild(enum.Enum):
    """A proxsuite build to load (only chosen if proxsuite is not imported yet)."""

    #: ``proxsuite_pywrap``: no AVX, bit-reproducible run to run (the default)
    PORTABLE = "portable"
    #: whatever ``import proxsuite`` picks for this CPU (AVX-512, else AVX2, else portable)
    WIDEST = "widest"


#: the compiled submodule of each build, widest first
_SUBMODULES = ("proxsuite_pywrap_avx512", "proxsuite_pywrap_avx2", "proxsuite_pywrap")


def _no_vector_instructions() -> types.ModuleType:
    """A stand-in for ``proxsuite.instructionset`` that reports no AVX, so that proxsuite's own
    ``__init__`` (which asks that module) loads its portable build."""
    stand_in = types.ModuleType("proxsuite.instructionset")
    for name in ("has_AVX512F", "has_AVX2"):
        setattr(stand_in, name, lambda: False)
    return stand_in


def proxqp_module(build: ProxsuiteBuild = ProxsuiteBuild.PORTABLE) -> Any:
    """proxsuite's ``proxqp`` module, loading ``build`` if proxsuite is not imported yet.

    Raises:
        ImportError: proxsuite is not installed.
    """
    if "proxsuite" not in sys.modules and build is ProxsuiteBuild.PORTABLE:
        key = "proxsuite.instructionset"
        sys.modules[key] = _no_vector_instructions()
        try:
            importlib.import_module("proxsuite")
        finally:
            # the real instruction-set probe stays importable for anyone who asks later
            del sys.modules[key]
            package = sys.modules.get("proxsuite")
            if package is not None and getattr(package, "instructionset", None) is not None:
                delattr(package, "instructionset")
    from proxsuite import proxqp

    return proxqp


def loaded_build() -> str | None:
    """The name of the proxsuite build loaded in this process (e.g. ``"proxsuite_pywrap"``), or
    ``None`` if proxsuite is not imported."""
    for name in _SUBMODULES:
        if f"proxsuite.{name}" in sys.modules:
            return name
    return None
