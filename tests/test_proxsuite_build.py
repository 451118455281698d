"""proxsuite's portable build (genhoi.tracking.whole_body.proxsuite_build), in fresh interpreters:
a process that has not imported proxsuite gets the portable build, whose solve of one QP is the
same to the bit whatever memory its workspace lands in; a later ``import proxsuite`` or
``qpsolvers`` shares that build (a second build in one process would abort it); and a process that
imported proxsuite first keeps the build it loaded."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def _run(code: str) -> str:
    result = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                            timeout=120)  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout.strip()


def test_fresh_process_solves_with_the_portable_build_bit_for_bit():
    out = _run("""
        import numpy as np
        from genhoi.tracking.whole_body.proxsuite_build import loaded_build
        from genhoi.tracking.whole_body.qp import ProxsuiteBackend, QpMatrices

        rng = np.random.default_rng(0)
        n, ne, ni = 70, 30, 40
        root = rng.normal(size=(n, n))
        m = QpMatrices(root @ root.T + np.eye(n), rng.normal(size=n), rng.normal(size=(ne, n)),
                       rng.normal(size=ne), rng.normal(size=(ni, n)), -1 - np.abs(rng.normal(size=ni)),
                       1 + np.abs(rng.normal(size=ni)))
        solutions, kept = set(), []
        for _ in range(16):  # fresh QP objects, their workspaces at other addresses
            x, status, _ = ProxsuiteBackend().solve(m)
            solutions.add(x.tobytes())
            kept.append(np.empty(int(rng.integers(1, 300))))
        import proxsuite, qpsolvers  # the same build: no second one loaded (that would abort)
        y = qpsolvers.solve_qp(m.H, m.g, None, None, m.A, m.b, solver="proxqp")
        print(len(solutions), loaded_build(), status.name, y is not None, hasattr(proxsuite, "proxqp"))
    """)
    assert out == "1 proxsuite_pywrap SOLVED True True"


def test_a_process_that_imported_proxsuite_first_keeps_its_build():
    out = _run("""
        import proxsuite
        import proxsuite.instructionset as probe
        from genhoi.tracking.whole_body.proxsuite_build import loaded_build, proxqp_module
        before = loaded_build()
        proxqp_module()
        widest = "proxsuite_pywrap_avx512" if probe.has_AVX512F() else (
            "proxsuite_pywrap_avx2" if probe.has_AVX2() else "proxsuite_pywrap")
        print(before == loaded_build() == widest)
    """)
    assert out == "True"
