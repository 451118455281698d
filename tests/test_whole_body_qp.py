"""The inverse-dynamics QP (genhoi.tracking.whole_body.qp) on its own: the proxsuite backend
against an active-set solver (daqp through qpsolvers) on the same matrices, the solution's
constraints (floating-base dynamics, friction pyramids, torque limits with slack), and the
squeeze variable staying at its target unless a torque limit needs less."""

from __future__ import annotations

import numpy as np
import pytest
from genhoi.errors import InvalidInputError, NonFiniteError, ShapeError
from genhoi.tracking.whole_body.qp import (
    InverseDynamicsQp,
    ProxsuiteBackend,
    QpProblem,
    QpsolversBackend,
    QpStatus,
    QpWeights,
    TorqueLimitRows,
)

NV, POINTS, MU = 10, 4, 0.5


def _problem(rng, torque_limit=200.0, squeeze=None) -> QpProblem:
    """A random floating-base-like problem: SPD mass matrix, contact points whose Jacobians act
    on every dof, two acceleration-constraint rows and a few task rows; gravity-like bias."""
    root = rng.normal(size=(NV, NV))
    mass = root @ root.T + NV * np.eye(NV)
    bias = np.zeros(NV)
    bias[2] = 300.0  # "weight" on the vertical base dof
    bias[6:] += rng.normal(0, 5, NV - 6)
    contact = rng.normal(0, 0.3, (3 * POINTS, NV))
    contact[2::3, 2] = 1.0  # normal forces hold up the vertical dof
    problem = QpProblem(
        mass=mass,
        bias=bias,
        contact_jacobian=contact,
        constraint_matrix=rng.normal(size=(2, NV)),
        constraint_target=rng.normal(size=2),
        task_matrix=rng.normal(size=(4, NV)),
        task_target=rng.normal(size=4),
        task_weight=np.array([10.0, 10.0, 1.0, 1.0]),
        diagonal_weight=np.full(NV, 0.1),
        diagonal_target=rng.normal(size=NV),
        torque_low=np.full(NV - 6, -torque_limit),
        torque_high=np.full(NV - 6, torque_limit),
    )
    if squeeze is not None:
        problem.directed_jacobian = rng.normal(0, 0.2, (1, NV))
        problem.directed_target = np.array([squeeze])
        problem.directed_weight = np.array([10.0])
        problem.directed_low = np.array([0.5 * squeeze])
        problem.directed_high = np.array([2.0 * squeeze])
    return problem


def _qp(backend, directed=0):
    return InverseDynamicsQp(NV, POINTS, MU, 1.0, 2, backend=backend, directed_forces=directed)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_proxsuite_matches_daqp_and_satisfies_the_constraints(seed):
    problem = _problem(np.random.default_rng(seed))
    ours = _qp(ProxsuiteBackend(eps_abs=1e-9)).solve(problem)
    oracle = _qp(QpsolversBackend("daqp")).solve(problem)
    assert ours.status is QpStatus.SOLVED and oracle.status is QpStatus.SOLVED
    np.testing.assert_allclose(ours.acceleration, oracle.acceleration, atol=1e-5)
    np.testing.assert_allclose(ours.contact_forces, oracle.contact_forces, atol=1e-4)
    # floating-base rows of M q̈ + b = Jᵀ f and the acceleration constraints
    forces = ours.contact_forces.reshape(-1)
    residual = problem.mass[:6] @ ours.acceleration + problem.bias[:6] - problem.contact_jacobian[:, :6].T @ forces
    np.testing.assert_allclose(residual, 0.0, atol=1e-6)
    np.testing.assert_allclose(problem.constraint_matrix @ ours.acceleration, problem.constraint_target, atol=1e-6)
    # the torque is the actuated rows of the same equation
    torque = problem.mass[6:] @ ours.acceleration + problem.bias[6:] - problem.contact_jacobian[:, 6:].T @ forces
    np.testing.assert_allclose(ours.torque, torque, atol=1e-9)
    # friction pyramids and the minimum normal force
    f = ours.contact_forces
    assert np.all(f[:, 2] >= 1.0 - 1e-6)
    assert np.all(np.abs(f[:, :2]) <= MU * f[:, 2:3] + 1e-6)


def test_tight_torque_limits_are_soft_through_the_slack():
    rng = np.random.default_rng(4)
    loose = _qp(QpsolversBackend("daqp")).solve(_problem(rng))
    limit = 0.5 * np.abs(loose.torque).max()
    tight = _qp(QpsolversBackend("daqp")).solve(_problem(np.random.default_rng(4), torque_limit=limit))
    assert tight.status is QpStatus.SOLVED
    # inside the limits up to the slack, and the slack is what exceeds them
    np.testing.assert_array_less(np.abs(tight.torque - tight.slack), limit + 1e-6)
    assert np.abs(tight.torque).max() < np.abs(loose.torque).max()


def test_squeeze_stays_at_its_target_unless_a_torque_limit_needs_less():
    rng = np.random.default_rng(5)
    free = _qp(QpsolversBackend("daqp"), directed=1).solve(_problem(rng, squeeze=40.0))
    np.testing.assert_allclose(free.directed_forces, 40.0, atol=0.5)
    # its generalized force enters the torque: τ = M_a q̈ + b_a − J_aᵀ f − D_aᵀ λ
    problem = _problem(np.random.default_rng(5), squeeze=40.0)
    expected = (
        problem.mass[6:] @ free.acceleration
        + problem.bias[6:]
        - problem.contact_jacobian[:, 6:].T @ free.contact_forces.reshape(-1)
        - problem.directed_jacobian[:, 6:].T @ free.directed_forces
    )
    np.testing.assert_allclose(free.torque, expected, atol=1e-9)


def test_squeeze_is_lowered_where_a_torque_limit_binds():
    """The squeeze pushes on one joint only (``D = e_6``), accelerations are pinned by heavy
    diagonal rows and the contacts do not act on the joints: the joint's torque is
    ``τ_6 = (M q̈ + b)_6 − λ``; with the limit 10 N·m below what λ = 40 N needs, the QP trades
    squeeze (weight 10/N²) for torque (slack weight 1000/(N·m)²): λ falls by ~10 N (closed form
    of the weighted trade: Δλ = 1000 · 10 / (10 + 1000) ≈ 9.9 N), not below its lower bound."""
    problem = _problem(np.random.default_rng(6), squeeze=40.0)
    problem.contact_jacobian[:, 6:] = 0.0
    problem.diagonal_weight[:] = 1e8
    problem.directed_jacobian = np.zeros((1, NV))
    problem.directed_jacobian[0, 6] = 1.0
    free = _qp(QpsolversBackend("daqp"), directed=1).solve(problem)
    np.testing.assert_allclose(free.directed_forces, 40.0, atol=1e-3)
    needed = free.torque[0]
    problem.torque_low[0], problem.torque_high[0] = needed + 10.0, needed + 100.0  # λ must drop by 10 N
    limited = _qp(QpsolversBackend("daqp"), directed=1).solve(problem)
    np.testing.assert_allclose(40.0 - limited.directed_forces[0], 10.0 * 1000.0 / 1010.0, atol=0.05)
    np.testing.assert_allclose(limited.slack[0], limited.torque[0] - (needed + 10.0), atol=1e-6)


def test_bad_sizes_are_rejected():
    with pytest.raises(InvalidInputError, match="nv"):
        InverseDynamicsQp(5, POINTS, MU, 1.0, 2)
    problem = _problem(np.random.default_rng(0))
    problem.bias = np.zeros(NV + 1)
    with pytest.raises(ShapeError, match="bias"):
        _qp(QpsolversBackend("daqp")).solve(problem)


@pytest.mark.parametrize("output", list("hgabclu"))
def test_a_non_contiguous_output_buffer_is_named_by_its_argument(output):
    from genhoi import _core

    nv, contacts = 8, 1
    layout = _core.InverseDynamicsQpLayout(nv, contacts, 0, 0, MU, 1.0, 1e-5, 1e3)
    n, eq, ineq = layout.variables, layout.equality_rows, layout.inequality_rows
    inputs = (
        np.eye(nv),
        np.zeros(nv),
        np.zeros((3 * contacts, nv)),
        np.zeros((0, nv)),
        np.zeros(0),
        np.zeros((1, nv)),
        np.zeros(1),
        np.ones(1),
        np.ones(nv),
        np.zeros(nv),
        -np.ones(nv - 6),
        np.ones(nv - 6),
        np.zeros((0, nv)),
        np.zeros(0),
        np.zeros(0),
        np.zeros(0),
        np.zeros(0),
    )
    outputs = {
        "h": np.zeros((n, n)),
        "g": np.zeros(n),
        "a": np.zeros((eq, n)),
        "b": np.zeros(eq),
        "c": np.zeros((ineq, n)),
        "l": np.zeros(ineq),
        "u": np.zeros(ineq),
    }
    layout.assemble(*inputs, *outputs.values())  # every buffer C-contiguous: accepted
    outputs[output] = np.zeros((2 * len(outputs[output]),) + outputs[output].shape[1:])[::2]
    with pytest.raises(InvalidInputError, match=f"^{output}: must be a C-contiguous"):
        layout.assemble(*inputs, *outputs.values())


def _numpy_matrices(problem: QpProblem, nc: int, nd: int, mu: float, f_min: float, w_f: float, w_s: float):
    """An independent numpy construction of the documented QP (block form, module docstring of
    ``qp``): cost ``Σ w (T q̈ − t)² + Σ d (q̈ − t_d)² + w_f ‖f‖² + Σ w_λ (λ − λ*)² + w_s ‖s‖²``
    (Gauss–Newton H = TᵀWT + …, g = −TᵀWt − …), the floating-base and constraint equalities, and
    the pyramid, directed-bound and torque-with-slack inequalities."""
    from scipy.linalg import block_diag

    nv = problem.mass.shape[0]
    na = nv - 6
    jacobian = problem.contact_jacobian
    if nd:
        jacobian = np.vstack([jacobian, problem.directed_jacobian])
    nf = 3 * nc + nd
    t, w = problem.task_matrix, problem.task_weight
    directed_weight = np.asarray(problem.directed_weight) if nd else np.zeros(0)
    directed_target = np.asarray(problem.directed_target) if nd else np.zeros(0)
    H = block_diag(
        t.T @ np.diag(w) @ t + np.diag(problem.diagonal_weight),
        w_f * np.eye(3 * nc),
        np.diag(directed_weight),
        w_s * np.eye(na),
    )
    g = np.concatenate(
        [
            -t.T @ (w * problem.task_target) - problem.diagonal_weight * problem.diagonal_target,
            np.zeros(3 * nc),
            -directed_weight * directed_target,
            np.zeros(na),
        ]
    )
    ne = problem.constraint_matrix.shape[0]
    A = np.block(
        [
            [problem.mass[:6], -jacobian[:, :6].T, np.zeros((6, na))],
            [problem.constraint_matrix, np.zeros((ne, nf)), np.zeros((ne, na))],
        ]
    )
    b = np.concatenate([-problem.bias[:6], problem.constraint_target])
    face = np.array([[1, 0, -mu], [-1, 0, -mu], [0, 1, -mu], [0, -1, -mu], [0, 0, 1.0]])
    pyramid = np.hstack([np.zeros((5 * nc, nv)), np.kron(np.eye(nc), face), np.zeros((5 * nc, nd + na))])
    bounds = np.hstack([np.zeros((nd, nv + 3 * nc)), np.eye(nd), np.zeros((nd, na))])
    torque = np.hstack([problem.mass[6:], -jacobian[:, 6:].T, -np.eye(na)])
    C = np.vstack([pyramid, bounds, torque])
    big = 1e20
    lower = np.concatenate(
        [
            np.tile([-big, -big, -big, -big, f_min], nc),
            np.asarray(problem.directed_low) if nd else np.zeros(0),
            problem.torque_low - problem.bias[6:],
        ]
    )
    upper = np.concatenate(
        [
            np.tile([0.0, 0.0, 0.0, 0.0, big], nc),
            np.asarray(problem.directed_high) if nd else np.zeros(0),
            problem.torque_high - problem.bias[6:],
        ]
    )
    return H, g, A, b, C, lower, upper


def _g1_sized_problem(rng, nd: int) -> QpProblem:
    """Random data at the stance QP's sizes: 35 dofs, 8 foot corners, 12 foot rows, 17 task rows."""
    nv, nc, ne, k = 35, 8, 12, 17
    root = rng.normal(size=(nv, nv))
    problem = QpProblem(
        mass=root @ root.T + np.eye(nv),
        bias=rng.normal(0, 50, nv),
        # a non-contiguous view, as the controller passes its Jacobian buffers
        contact_jacobian=rng.normal(size=(3 * nc, nv + 6))[:, 3 : 3 + nv],
        constraint_matrix=rng.normal(size=(ne, nv)),
        constraint_target=rng.normal(size=ne),
        task_matrix=rng.normal(size=(k, nv)),
        task_target=rng.normal(size=k),
        task_weight=rng.uniform(0.1, 100, k),
        diagonal_weight=rng.uniform(1e-4, 3, nv),
        diagonal_target=rng.normal(size=nv),
        torque_low=-rng.uniform(5, 100, nv - 6),
        torque_high=rng.uniform(5, 100, nv - 6),
    )
    if nd:
        problem.directed_jacobian = rng.normal(size=(nd, nv))
        problem.directed_target = rng.uniform(10, 40, nd)
        problem.directed_weight = rng.uniform(1, 10, nd)
        problem.directed_low = rng.uniform(0, 10, nd)
        problem.directed_high = rng.uniform(40, 80, nd)
    return problem


@pytest.mark.parametrize("seed, nd", [(0, 1), (1, 1), (2, 0), (3, 2)])
def test_core_assembly_matches_an_independent_numpy_construction(seed, nd):
    problem = _g1_sized_problem(np.random.default_rng(seed), nd)
    mu, f_min, w_f, w_s = 0.55, 1.0, 1e-5, 1e3
    qp = InverseDynamicsQp(35, 8, mu, f_min, 12, QpWeights(w_f, w_s), QpsolversBackend("daqp"), directed_forces=nd)
    ours = qp.matrices(problem)
    expected = _numpy_matrices(problem, 8, nd, mu, f_min, w_f, w_s)
    for name, got, want in zip("HgAbClu", (ours.H, ours.g, ours.A, ours.b, ours.C, ours.lower, ours.upper), expected):
        assert got.shape == want.shape, name
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * max(1.0, np.abs(want[np.abs(want) < 1e19]).max()))


def test_non_finite_input_is_named_and_makes_the_solve_fail():
    problem = _problem(np.random.default_rng(0))
    problem.mass[3, 4] = np.nan
    qp = _qp(QpsolversBackend("daqp"))
    with pytest.raises(NonFiniteError, match="mass"):
        qp.matrices(problem)
    assert qp.solve(problem).status is QpStatus.FAILED


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("limit_fraction", [None, 0.5])
def test_solving_without_the_torque_rows_first_gives_the_full_qps_optimum(seed, limit_fraction):
    """``WHEN_EXCEEDED`` against ``ALWAYS`` (both daqp, an exact active-set solver): the same
    q̈, forces, squeeze, slack and torque; with loose limits (10⁴ N·m) the torque rows are never
    needed, with limits at half the free torque the full QP is solved and a limit binds."""
    problem = _problem(np.random.default_rng(seed), torque_limit=1e4, squeeze=30.0)
    if limit_fraction is not None:
        free = _qp(QpsolversBackend("daqp"), directed=1).solve(problem)
        limit = limit_fraction * np.abs(free.torque).max()
        problem.torque_low[:], problem.torque_high[:] = -limit, limit
    results = {}
    for mode in TorqueLimitRows:
        qp = InverseDynamicsQp(
            NV, POINTS, MU, 1.0, 2, backend=QpsolversBackend("daqp"), directed_forces=1, torque_limit_rows=mode
        )
        results[mode] = qp.solve(problem)
    full, first = results[TorqueLimitRows.ALWAYS], results[TorqueLimitRows.WHEN_EXCEEDED]
    assert full.status is QpStatus.SOLVED and first.status is QpStatus.SOLVED
    assert full.torque_rows and first.torque_rows == (limit_fraction is not None)
    for name in ("acceleration", "contact_forces", "directed_forces", "slack", "torque"):
        np.testing.assert_allclose(getattr(first, name), getattr(full, name), atol=1e-6, err_msg=name)
    if limit_fraction is None:
        np.testing.assert_array_equal(first.slack, 0.0)
    else:
        assert np.isclose(np.abs(full.torque - full.slack), limit, atol=1e-6).any()


class _CountingBackend(QpsolversBackend):
    """daqp that records the variable count of every QP it solves."""

    def __init__(self):
        super().__init__("daqp")
        self.sizes: list[int] = []

    def solve(self, matrices):
        self.sizes.append(matrices.H.shape[0])
        return super().solve(matrices)


def test_a_binding_limit_sends_the_next_solve_to_the_full_qp_directly():
    """Tight limits: the first solve tries the reduced QP, then the full one; the next solve
    (limits still binding) goes to the full QP only. Loose limits again: one more full solve
    (it finds the limits clear), then the reduced QP alone. Every answer equals ALWAYS's."""
    loose = _problem(np.random.default_rng(7), torque_limit=1e4, squeeze=30.0)
    free = _qp(QpsolversBackend("daqp"), directed=1).solve(loose)
    tight = _problem(np.random.default_rng(7), torque_limit=0.5 * np.abs(free.torque).max(), squeeze=30.0)
    backend = _CountingBackend()
    qp = InverseDynamicsQp(NV, POINTS, MU, 1.0, 2, backend=backend, directed_forces=1)
    full_size, reduced_size = qp.n, qp.n - qp.na
    expected = []
    for problem, calls in (
        (tight, [reduced_size, full_size]),
        (tight, [full_size]),
        (loose, [full_size]),
        (loose, [reduced_size]),
    ):
        backend.sizes.clear()
        solution = qp.solve(problem)
        assert backend.sizes == calls
        expected.append((problem, solution))
    for problem, solution in expected:
        reference = _qp(QpsolversBackend("daqp"), directed=1)
        reference.torque_limit_rows = TorqueLimitRows.ALWAYS
        np.testing.assert_allclose(solution.acceleration, reference.solve(problem).acceleration, atol=1e-6)
