"""Task-space inverse-dynamics QP of a floating-base robot standing on point contacts.

Variables ``x = [q̈ (nv), f (3 n_c), λ (n_d), s (n_a)]``: generalized accelerations of the robot
block (floating base first, ``n_a = nv − 6`` actuated joints after), one world-frame force per
contact point (N), the magnitudes of ``n_d`` *directed* external forces (N: a hand's squeeze,
whose generalized force per newton is a row ``d_i`` of ``D``) and one torque slack per actuated
joint (N·m). With ``τ(x) = M_a q̈ + b_a − J_{c,a}ᵀ f − D_aᵀ λ`` (the actuated rows of the
equations of motion ``M q̈ + b = Sᵀ τ + J_cᵀ f + Dᵀ λ``, ``b`` = bias forces minus every known
external generalized force):

- equalities: the 6 floating-base rows ``M_u q̈ − J_{c,u}ᵀ f = −b_u`` and the contact-frame
  acceleration rows ``E q̈ = e`` (zero foot acceleration with Baumgarte correction);
- inequalities: a friction pyramid per point on a horizontal floor,
  ``|f_x|, |f_y| ≤ μ f_z``, ``f_z ≥ f_min``; bounds ``λ_lo ≤ λ ≤ λ_hi``; torque limits with
  slack, ``lo ≤ τ(x) − s ≤ hi``;
- cost: ``Σ_k w_k (A_k q̈ − a_k)²`` (task rows) ``+ Σ_i d_i (q̈_i − t_i)²`` (diagonal rows:
  posture and regularisation) ``+ w_f ‖f‖² + Σ_i w_{λ,i} (λ_i − λ*_i)² + w_s ‖s‖²``: the
  directed forces stay at their targets unless the torque limits need less.

The torque of the solution is computed from these same equations (so it is exact for the QP's
``q̈`` and ``f``, whatever the slack); the caller clips it to the actuator range.

The dense matrices are assembled in the Rust core (``genhoi_core::qp_assembly`` through
``genhoi._core.InverseDynamicsQpLayout``) into preallocated buffers. By default a step first
solves the QP without the torque-limit rows and the slack (:class:`TorqueLimitRows`; the same
optimum whenever that solution's torque is inside the limits, else the full QP is solved).

Backends (:class:`QpBackend`): :class:`ProxsuiteBackend` (dense proxsuite, one QP object per
problem shape, reused and warm-started across steps) and :class:`QpsolversBackend`
(any qpsolvers solver, for comparison).

Measured (``benches/bench_whole_body_qp.py``, stance box hold, G1): see that script's docstring.
"""

from __future__ import annotations

import enum
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from ... import _core
from ...errors import InvalidInputError, NonFiniteError, ShapeError
from ...validation import require_non_negative, require_positive, require_positive_fields
from .proxsuite_build import ProxsuiteBuild, proxqp_module

#: the floating base's dofs in front of the actuated ones
FLOATING_DOFS = 6
#: stands for an absent bound
INFINITY = 1e20


class QpStatus(enum.Enum):
    """Outcome of one solve."""

    SOLVED = "solved"
    #: the solver stopped early (iteration limit); its iterate is used
    INACCURATE = "inaccurate"
    #: no usable solution; the caller falls back
    FAILED = "failed"


class TorqueLimitRows(enum.Enum):
    """How the torque-limit rows (and their slack variables) enter a solve.

    ``WHEN_EXCEEDED`` gives the same optimum as ``ALWAYS``: if the QP without those rows and
    without the slack has a solution ``x*`` whose torque is inside ``[lo, hi]``, then ``(x*, s = 0)``
    is feasible for the full QP and no feasible point of the full QP has a lower cost (its ``q̈, f``
    part is feasible for the reduced QP, whose optimum is ``x*``, and the slack cost is ≥ 0).
    The reduced QP (the stance QP: 60 instead of 89 variables, 41 instead of 70 inequality rows)
    solves in about half the time; the full QP is solved only on the steps where a limit binds.
    """

    #: every solve carries the torque rows and the slack
    ALWAYS = "always"
    #: first solved without them; the full QP only when that solution's torque leaves the limits
    WHEN_EXCEEDED = "when_exceeded"


@dataclass(frozen=True)
class QpWeights:
    """Weights of the QP's own cost terms (the task weights come with each problem).

    Attributes:
        force_regularization: on every contact-force component (1/N²).
        slack: on every torque slack (1/(N·m)²): large, the torque limits are nearly hard.
    """

    force_regularization: float = 1e-5
    slack: float = 1e3

    def __post_init__(self) -> None:
        require_positive_fields(self, ("force_regularization", "slack"))


@dataclass
class QpProblem:
    """One step's data (robot block, floating base first).

    Attributes:
        mass: ``(nv, nv)`` joint-space inertia (kg·m², with armature).
        bias: ``(nv,)`` bias forces minus known external generalized forces (N, N·m).
        contact_jacobian: ``(3 n_c, nv)`` world-frame point Jacobians of the contact points.
        constraint_matrix, constraint_target: ``(n_e, nv)``, ``(n_e,)``: ``E q̈ = e``.
        task_matrix, task_target, task_weight: ``(k, nv)``, ``(k,)``, ``(k,)`` weighted rows.
        diagonal_weight, diagonal_target: ``(nv,)`` each: ``Σ d_i (q̈_i − t_i)²``.
        torque_low, torque_high: ``(n_a,)`` actuator limits (N·m).
        directed_jacobian: ``(n_d, nv)`` generalized force per newton of each directed force.
        directed_target, directed_weight, directed_low, directed_high: ``(n_d,)`` each: target
            (N), weight (1/N²) and bounds (N) of the directed forces.
    """

    mass: np.ndarray
    bias: np.ndarray
    contact_jacobian: np.ndarray
    constraint_matrix: np.ndarray
    constraint_target: np.ndarray
    task_matrix: np.ndarray
    task_target: np.ndarray
    task_weight: np.ndarray
    diagonal_weight: np.ndarray
    diagonal_target: np.ndarray
    torque_low: np.ndarray
    torque_high: np.ndarray
    directed_jacobian: np.ndarray | None = None
    directed_target: np.ndarray | None = None
    directed_weight: np.ndarray | None = None
    directed_low: np.ndarray | None = None
    directed_high: np.ndarray | None = None


@dataclass(frozen=True)
class QpSolution:
    """Result of :meth:`InverseDynamicsQp.solve`.

    Attributes:
        acceleration: ``(nv,)`` generalized accelerations.
        contact_forces: ``(n_c, 3)`` world-frame contact forces (N).
        torque: ``(n_a,)`` joint torques implied by ``acceleration`` and ``contact_forces`` (N·m),
            not clipped.
        slack: ``(n_a,)`` torque-limit slack (N·m).
        directed_forces: ``(n_d,)`` magnitudes of the directed forces (N).
        status: the solver's outcome.
        iterations: solver iterations (0 if the backend does not say).
        build_time_s, solve_time_s: wall time of the matrix build and of the solver(s) (s).
        torque_rows: the solution comes from the QP with the torque-limit rows (always with
            :attr:`TorqueLimitRows.ALWAYS`; with ``WHEN_EXCEEDED`` only where a limit binds).
    """

    acceleration: np.ndarray
    contact_forces: np.ndarray
    torque: np.ndarray
    slack: np.ndarray
    directed_forces: np.ndarray
    status: QpStatus
    iterations: int
    build_time_s: float
    solve_time_s: float
    torque_rows: bool = True


@dataclass
class QpMatrices:
    """``min ½ xᵀHx + gᵀx  s.t.  A x = b,  lower ≤ C x ≤ upper`` (dense)."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class QpBackend(ABC):
    """A dense QP solver."""

    name: str = "backend"

    @abstractmethod
    def solve(self, matrices: QpMatrices) -> tuple[np.ndarray | None, QpStatus, int]:
        """``(x or None, status, iterations)``."""


class ProxsuiteBackend(QpBackend):
    """proxsuite's dense ProxQP; one QP object per problem size, warm-started from the previous
    step's primal/dual solution. The Ruiz preconditioner is computed at the first solve and kept
    (recomputing it every step cost 0.6 ms of the 0.9 ms solve; the matrices change slowly); if a
    warm solve fails the QP is built afresh (:attr:`reinitialisations`). The infeasibility checks
    are made nearly inert (``infeasibility_tolerance``): this QP is always feasible (the torque
    limits have slack), and with the kept preconditioner the default 1e-4 checks reported false
    primal infeasibility on ~1 step in 7 of a box hold. ``max_iter`` is small: a normal step takes
    1–3 iterations, while a robot that is already falling made 200-iteration solves cost ~0.1 s.
    ``build``: which of proxsuite's compiled builds to load if the process has not imported
    proxsuite yet (:mod:`.proxsuite_build`: the portable one, the default, is bit-reproducible run
    to run; the AVX builds are not)."""

    name = "proxsuite"

    def __init__(
        self,
        eps_abs: float = 1e-6,
        max_iter: int = 30,
        infeasibility_tolerance: float = 1e-12,
        build: ProxsuiteBuild = ProxsuiteBuild.PORTABLE,
    ):
        self.build = ProxsuiteBuild(build)
        self.eps_abs = float(eps_abs)
        self.max_iter = int(max_iter)
        self.infeasibility_tolerance = float(infeasibility_tolerance)
        #: one warm-started QP object per problem shape ``(n, n_eq, n_in)`` (the stance QP solves
        #: two: without and with the torque-limit rows, :class:`TorqueLimitRows`)
        self._qps: dict[tuple[int, int, int], Any] = {}
        self._qp: Any = None
        self._proxqp: Any = None
        #: how often a warm solve failed and the QP was built afresh
        self.reinitialisations = 0

    def solve(self, matrices: QpMatrices) -> tuple[np.ndarray | None, QpStatus, int]:

        shape = (matrices.H.shape[0], matrices.A.shape[0], matrices.C.shape[0])
        m = matrices
        self._qp = self._qps.get(shape)
        if self._qp is None:
            self._initialise(m, shape)
        else:
            self._qp.update(m.H, m.g, m.A, m.b, m.C, m.lower, m.upper, update_preconditioner=False)
        self._qp.solve()
        outcome, iterations = self._outcome()
        if outcome is QpStatus.FAILED:
            # the kept preconditioner may no longer suit the problem (e.g. a squeeze appeared):
            # start over from a fresh, cold-started QP with its own preconditioner
            self.reinitialisations += 1
            self._initialise(m, shape)
            self._qp.solve()
            outcome, more = self._outcome()
            iterations += more
        if outcome is QpStatus.FAILED:
            return None, outcome, iterations
        x = np.array(self._qp.results.x)
        if not np.isfinite(x).all():
            return None, QpStatus.FAILED, iterations
        return x, outcome, iterations

    def _initialise(self, m: QpMatrices, shape: tuple[int, int, int]) -> None:
        proxqp = proxqp_module(self.build)
        self._proxqp = proxqp  # for :meth:`_outcome`, every step (no import statement there)
        qp = proxqp.dense.QP(*shape)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.max_iter
        qp.settings.verbose = False
        qp.settings.eps_primal_inf = self.infeasibility_tolerance
        qp.settings.eps_dual_inf = self.infeasibility_tolerance
        qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.init(m.H, m.g, m.A, m.b, m.C, m.lower, m.upper)
        self._qp = self._qps[shape] = qp

    def _outcome(self) -> tuple[QpStatus, int]:
        proxqp = self._proxqp
        info = self._qp.results.info
        if info.status == proxqp.PROXQP_SOLVED:
            return QpStatus.SOLVED, int(info.iter)
        if info.status in (proxqp.PROXQP_MAX_ITER_REACHED, proxqp.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE):
            return QpStatus.INACCURATE, int(info.iter)
        return QpStatus.FAILED, int(info.iter)


class QpsolversBackend(QpBackend):
    """Any solver of the ``qpsolvers`` package (``daqp``, ``quadprog``, ``osqp``, …), cold-started."""

    def __init__(self, solver: str = "daqp"):
        self.solver = solver
        self.name = f"qpsolvers:{solver}"

    def solve(self, matrices: QpMatrices) -> tuple[np.ndarray | None, QpStatus, int]:
        import qpsolvers

        # contiguous copies: qpsolvers' wrappers (daqp) misread strided views (InverseDynamicsQp.reduced's)
        m = QpMatrices(*(np.ascontiguousarray(value) for value in vars(matrices).values()))
        bounded_above = m.upper < INFINITY / 2
        bounded_below = m.lower > -INFINITY / 2
        G = np.vstack([m.C[bounded_above], -m.C[bounded_below]])
        h = np.concatenate([m.upper[bounded_above], -m.lower[bounded_below]])
        x = qpsolvers.solve_qp(m.H, m.g, G, h, m.A, m.b, solver=self.solver)
        if x is None or not np.all(np.isfinite(x)):
            return None, QpStatus.FAILED, 0
        return np.asarray(x, dtype=float), QpStatus.SOLVED, 0


class InverseDynamicsQp:
    """Builds and solves the QP of the module docstring for fixed sizes.

    With :attr:`TorqueLimitRows.WHEN_EXCEEDED`, after a full solve whose torque (minus its slack)
    is within :attr:`LIMIT_MARGIN` of a limit the next solve goes to the full QP directly (a
    binding limit usually binds for many steps: trying the reduced QP first would only add its
    cost); once a full solve leaves every limit clear, the reduced QP is tried first again.
    Either path returns the full QP's optimum.

    Args:
        nv: robot dofs (floating base first).
        contact_points: number of point contacts ``n_c``.
        friction: pyramid coefficient ``μ`` (already reduced by any margin).
        min_normal_force: ``f_min`` (N).
        constraint_rows: number of acceleration-constraint rows ``n_e``.
        directed_forces: number of directed force magnitudes ``n_d``.
        weights: the QP's own weights.
        backend: the solver (default :class:`ProxsuiteBackend`).
        torque_limit_rows: whether every solve carries the torque-limit rows
            (:class:`TorqueLimitRows`; the same optimum either way).
    """

    #: torque distance from a limit (N·m) under which a limit counts as binding for the next step
    LIMIT_MARGIN = 1e-3

    def __init__(
        self,
        nv: int,
        contact_points: int,
        friction: float,
        min_normal_force: float,
        constraint_rows: int,
        weights: QpWeights = QpWeights(),
        backend: QpBackend | None = None,
        directed_forces: int = 0,
        torque_limit_rows: TorqueLimitRows = TorqueLimitRows.WHEN_EXCEEDED,
    ):
        if nv <= FLOATING_DOFS or contact_points < 0 or constraint_rows < 0:
            raise InvalidInputError(
                f"nv, contact_points, constraint_rows: got {nv}, {contact_points}, {constraint_rows}"
            )
        require_positive("friction", friction)
        require_non_negative("min_normal_force", min_normal_force)
        self.nv, self.nc, self.ne = int(nv), int(contact_points), int(constraint_rows)
        self.na = self.nv - FLOATING_DOFS
        self.nd = int(directed_forces)
        self.nf = 3 * self.nc + self.nd  # contact forces, then the directed magnitudes
        self.n = self.nv + self.nf + self.na
        self.friction = float(friction)
        self.min_normal_force = float(min_normal_force)
        self.weights = weights
        self.backend = backend or ProxsuiteBackend()
        n, nv, nf, na, nc = self.n, self.nv, self.nf, self.na, self.nc
        self._force = slice(nv, nv + nf)
        self._slack = slice(nv + nf, n)
        #: the Rust assembly (``genhoi._core.InverseDynamicsQpLayout``): sizes and constants
        self._layout = _core.InverseDynamicsQpLayout(
            nv, nc, self.ne, self.nd, self.friction, self.min_normal_force, weights.force_regularization, weights.slack
        )
        rows_in = 5 * nc + self.nd + na
        # output buffers, every entry rewritten by each assembly
        self._H = np.zeros((n, n))
        self._g = np.zeros(n)
        self._A = np.zeros((FLOATING_DOFS + self.ne, n))
        self._b = np.zeros(FLOATING_DOFS + self.ne)
        self._C = np.zeros((rows_in, n))
        self._lower = np.zeros(rows_in)
        self._upper = np.zeros(rows_in)
        self._no_directed = (np.zeros((0, nv)), np.zeros(0))
        self.torque_limit_rows = TorqueLimitRows(torque_limit_rows)
        #: leading variables and inequality rows of the QP without the torque rows and the slack
        self._reduced_variables = nv + nf
        self._reduced_rows = 5 * nc + self.nd
        #: the assembled torque rows' ``[M_a, −J_aᵀ]`` (a view of ``C``, rewritten by each
        #: assembly): ``τ = [M_a, −J_aᵀ] [q̈; f; λ] + b_a`` in one product
        self._torque_block = self._C[self._reduced_rows :, : self._reduced_variables]
        #: the full and the reduced QP as views of the buffers, made once
        self._full = QpMatrices(self._H, self._g, self._A, self._b, self._C, self._lower, self._upper)
        self._reduced = self.reduced(self._full)
        #: the last full solve had a torque at (within :attr:`LIMIT_MARGIN` of) a limit
        self._limits_bound = False
        self._problem: QpProblem | None = None

    def matrices(self, problem: QpProblem) -> QpMatrices:
        """The dense QP matrices of ``problem`` (views of internal buffers, overwritten by the
        next call; the same object on every call), assembled in the Rust core
        (``genhoi_core::qp_assembly``).

        Raises:
            ShapeError: an input's shape does not match the sizes (the message names it).
            NonFiniteError: an input holds NaN or ±∞ (bounds may be ±∞).
        """
        self._check(problem)
        directed: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
        if self.nd:  # _check: all five are arrays when there are directed forces
            directed = cast(
                "tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]",
                (
                    problem.directed_jacobian,
                    problem.directed_target,
                    problem.directed_weight,
                    problem.directed_low,
                    problem.directed_high,
                ),
            )
        else:
            empty_matrix, empty = self._no_directed
            directed = (empty_matrix, empty, empty, empty, empty)
        inputs = (
            problem.mass,
            problem.bias,
            problem.contact_jacobian,
            problem.constraint_matrix,
            problem.constraint_target,
            problem.task_matrix,
            problem.task_target,
            problem.task_weight,
            problem.diagonal_weight,
            problem.diagonal_target,
            problem.torque_low,
            problem.torque_high,
            *directed,
        )
        outputs = (self._H, self._g, self._A, self._b, self._C, self._lower, self._upper)
        try:
            self._layout.assemble(*(inputs + outputs))
        except TypeError:  # not float64 (ints, lists): convert once and retry
            converted = tuple(np.asarray(value, dtype=float) for value in inputs)
            self._layout.assemble(*(converted + outputs))
        self._problem = problem
        return self._full

    def reduced(self, matrices: QpMatrices) -> QpMatrices:
        """The QP without the torque-limit rows and the slack variables (views of ``matrices``:
        the leading variables and inequality rows)."""
        m, rows = self._reduced_variables, self._reduced_rows
        M = matrices
        return QpMatrices(M.H[:m, :m], M.g[:m], M.A[:, :m], M.b, M.C[:rows, :m], M.lower[:rows], M.upper[:rows])

    def solve(self, problem: QpProblem) -> QpSolution:
        """Builds and solves (:class:`TorqueLimitRows`); on failure (also a non-finite input)
        returns the zero-acceleration, zero-force answer with :attr:`QpStatus.FAILED` (its torque
        is the bias compensation only)."""
        start = time.perf_counter()
        try:
            matrices: QpMatrices | None = self.matrices(problem)
        except NonFiniteError:
            matrices = None
        built = time.perf_counter()
        x, status, iterations, torque, torque_rows = None, QpStatus.FAILED, 0, None, True
        reduced_first = self.torque_limit_rows is TorqueLimitRows.WHEN_EXCEEDED and not self._limits_bound
        if matrices is not None and reduced_first:
            reduced, status, iterations = self.backend.solve(self._reduced)  # views of ``matrices``
            if reduced is not None and status is QpStatus.SOLVED:
                torque = self._torque_block @ reduced + problem.bias[FLOATING_DOFS:]
                if not ((torque < problem.torque_low) | (torque > problem.torque_high)).any():
                    x, torque_rows = np.concatenate([reduced, np.zeros(self.na)]), False
        if matrices is not None and x is None:
            x, status, more = self.backend.solve(matrices)
            iterations += more
            torque = None
            if x is not None:
                torque = self._torque_block @ x[: self._reduced_variables] + problem.bias[FLOATING_DOFS:]
                # a limit binds (slack, or the torque at a bound): the next step, a few ms later,
                # most likely too — go to the full QP directly until the limits are clear again
                applied = torque - x[self._slack]
                margin = self.LIMIT_MARGIN
                self._limits_bound = bool(
                    ((applied <= problem.torque_low + margin) | (applied >= problem.torque_high - margin)).any()
                )
        solved = time.perf_counter()
        if x is None:
            x = np.zeros(self.n)
        if torque is None:
            torque = self._torque(problem, x)
        contact = 3 * self.nc
        forces = x[self._force]
        return QpSolution(
            acceleration=x[: self.nv],
            contact_forces=forces[:contact].reshape(self.nc, 3),
            directed_forces=forces[contact:],
            torque=torque,
            slack=x[self._slack],
            status=status,
            iterations=iterations,
            build_time_s=built - start,
            solve_time_s=solved - built,
            torque_rows=torque_rows,
        )

    def _torque(self, problem: QpProblem, x: np.ndarray) -> np.ndarray:
        """``τ = M_a q̈ + b_a − J_{c,a}ᵀ f − D_aᵀ λ`` of the variables ``x`` (full or reduced)."""
        contact = 3 * self.nc
        acceleration = x[: self.nv]
        forces = x[self.nv : self.nv + self.nf]
        torque = (
            problem.mass[FLOATING_DOFS:] @ acceleration
            + problem.bias[FLOATING_DOFS:]
            - forces[:contact] @ problem.contact_jacobian[:, FLOATING_DOFS:]
        )
        if self.nd:
            torque -= forces[contact:] @ np.asarray(problem.directed_jacobian)[:, FLOATING_DOFS:]
        return torque

    def _check(self, p: QpProblem) -> None:
        """A missing directed-force input (the core checks every shape and value)."""
        if self.nd:
            for name in ("directed_jacobian", "directed_target", "directed_weight", "directed_low", "directed_high"):
                if getattr(p, name) is None:
                    raise ShapeError(f"{name}: expected an array for {self.nd} directed forces, got None")


__all__ = [
    "FLOATING_DOFS",
    "InverseDynamicsQp",
    "ProxsuiteBackend",
    "QpBackend",
    "QpMatrices",
    "QpProblem",
    "QpSolution",
    "QpStatus",
    "QpWeights",
    "QpsolversBackend",
    "TorqueLimitRows",
]
