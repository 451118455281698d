"""The inverse-dynamics QP (genhoi.tracking.whole_body.qp) on its own: the proxsuite backend
against an active-set solver (daqp through qpsolvers) on the same matrices, the solution's
constraints (floating-base dynamics, friction pyramids, torque limits with slack), and the
squeeze variable staying at its target unless a torque limit needs less."""

from __future__ import annotations

import numpy as np
import pytest
from genhoi.errors import InvalidInputError, ShapeError
from genhoi.tracking.whole_body.qp import (
    InverseDynamicsQp,
    ProxsuiteBackend,
    QpProblem,
    QpsolversBackend,
    QpStatus,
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
