"""General multi-frame inverse kinematics on the Rust core's bounded Levenberg–Marquardt
(any frames, position and/or rotation targets, any subset of DoFs, box bounds, optional
regularisation), and the solver records shared with :mod:`genhoi.optimize`.

Conventions: SI units; ``qpos`` is MuJoCo's layout ``(36,)`` (root position, root quaternion
**wxyz**, 29 joints); poses are 4×4 world-frame matrices; rotation errors are
``‖Log(R*ᵀ R)‖`` in rad. Root rotation DoFs are ZYX-Euler angles
(``R = Rz(yaw) Ry(pitch) Rx(roll)``).
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _core
from .errors import InvalidInputError, ShapeError
from .robot import Robot

#: Names of the root DoFs accepted in ``dofs`` lists.
ROOT_DOF_NAMES: tuple[str, ...] = ("root_x", "root_y", "root_z", "root_roll", "root_pitch", "root_yaw")


class SolveStatus(str, enum.Enum):
    """How a bounded LM solve ended."""

    #: first-order optimality on the box: ``‖x − P(x − ∇F)‖∞ ≤ gradient_tolerance``
    CONVERGED_GRADIENT = "converged_gradient"
    #: an accepted step shorter than ``step_tolerance`` (relative)
    CONVERGED_STEP = "converged_step"
    #: an accepted step lowered the cost by less than ``cost_tolerance`` (relative), or the
    #: linear model predicts less than that for the next (nearly Gauss–Newton) step
    CONVERGED_COST_CHANGE = "converged_cost_change"
    MAX_ITERATIONS = "max_iterations"
    #: the damping ran away without a descent step
    STALLED = "stalled"

    @property
    def converged(self) -> bool:
        return self.value.startswith("converged")


@dataclass(frozen=True)
class SolverOptions:
    """Stopping rules of the bounded LM (gradient tolerance absolute, others relative)."""

    max_iterations: int = 100
    gradient_tolerance: float = 1e-10
    step_tolerance: float = 1e-12
    cost_tolerance: float = 1e-14


@dataclass(frozen=True)
class ActiveBound:
    """A coordinate that ended on a bound: its name (DoF or reduced-state name) and side."""

    name: str
    side: str  # "lower" | "upper"


@dataclass
class IKTarget:
    """One frame to place.

    Attributes:
        link: link name.
        link_from_frame: 4×4 offset of the frame in the link (default identity).
        position: world target position ``(3,)`` (m) of the frame origin, or ``None``.
        rotation: world target rotation ``(3, 3)``, or ``None``.
        position_weight: ``w_p`` (per m²) of ``p − p*``.
        rotation_weight: ``w_R`` (per rad²) of ``Log(R*ᵀ R)``.
    """

    link: str
    link_from_frame: np.ndarray | None = None
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    position_weight: float = 1.0
    rotation_weight: float = 1.0


@dataclass
class SolveReport:
    """What every bounded-LM solve reports (:class:`IKResult`, :class:`~genhoi.optimize.TerminalResult`).

    Attributes:
        qpos: ``(36,)`` solved configuration.
        state: ``(n,)`` solved coordinates (root rotations ZYX Euler, rad).
        initial_cost, cost: ``½‖r‖²`` at the (projected) start and at the solution.
        status: how the solve ended.
        iterations, evaluations: LM iterations and residual+Jacobian evaluations.
        projected_gradient: ``‖x − P(x − ∇F)‖∞`` at the solution.
        position_errors: ``(k,)`` per target ``‖p − p*‖`` (m), 0 without a position target.
        rotation_errors: ``(k,)`` per target rotation error angle (rad), 0 without one.
        active_bounds: coordinates on a bound at the solution.
    """

    qpos: np.ndarray
    state: np.ndarray
    initial_cost: float
    cost: float
    status: SolveStatus
    iterations: int
    evaluations: int
    projected_gradient: float
    position_errors: np.ndarray
    rotation_errors: np.ndarray
    active_bounds: tuple[ActiveBound, ...]


def solve_report_fields(
    qpos: np.ndarray,
    state: np.ndarray,
    summary: Sequence,
    position_errors: np.ndarray,
    rotation_errors: np.ndarray,
    active_bounds: tuple[ActiveBound, ...],
) -> dict[str, Any]:
    """The :class:`SolveReport` fields, by name, of a core solve: ``summary`` is the core's
    ``(initial_cost, cost, status name, iterations, evaluations, projected_gradient)``."""
    initial_cost, cost, status, iterations, evaluations, projected_gradient = summary
    return {
        "qpos": qpos,
        "state": state,
        "initial_cost": initial_cost,
        "cost": cost,
        "status": _STATUS[status],
        "iterations": iterations,
        "evaluations": evaluations,
        "projected_gradient": projected_gradient,
        "position_errors": position_errors,
        "rotation_errors": rotation_errors,
        "active_bounds": active_bounds,
    }


@dataclass
class IKResult(SolveReport):
    """Solution of :func:`solve_ik` (the fields of :class:`SolveReport`; ``state`` in :attr:`dofs` order).

    Attributes:
        dofs: DoF names solved for.
    """

    dofs: tuple[str, ...]


def resolve_dofs(robot: Robot, dofs: Sequence[str | int] | str) -> tuple[str, ...]:
    """DoF names from ``"all"`` (6 root + every joint), ``"joints"``, or a list of root DoF
    names, joint names and joint indices."""
    if isinstance(dofs, str):
        if dofs == "all":
            return ROOT_DOF_NAMES + tuple(robot.joint_names)
        if dofs == "joints":
            return tuple(robot.joint_names)
        dofs = [dofs]
    names = []
    for dof in dofs:
        if isinstance(dof, (int, np.integer)):
            if not 0 <= int(dof) < len(robot.joint_names):
                raise InvalidInputError(f"dofs: joint index {dof} out of range ({len(robot.joint_names)} joints)")
            names.append(robot.joint_names[int(dof)])
        else:
            names.append(str(dof))
    return tuple(names)


def _vector(value, name: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ShapeError(f"{name}: not a numeric array ({error})") from error
    if array.shape != shape:
        raise ShapeError(f"{name}: expected {shape}, got {array.shape}")
    return array


def solve_ik(
    robot: Robot,
    qpos_init: np.ndarray,
    targets: Sequence[IKTarget],
    dofs: Sequence[str | int] | str = "all",
    bounds: np.ndarray | None = None,
    *,
    regularization: float = 0.0,
    reference: np.ndarray | None = None,
    max_iterations: int = 100,
    options: SolverOptions | None = None,
) -> IKResult:
    """Multi-frame IK by bounded Levenberg–Marquardt.

    Minimises ``½ Σ_k (w_p,k ‖p_k − p*_k‖² + w_R,k ‖Log(R*_kᵀ R_k)‖²) + ½ w_reg ‖x − x_ref‖²``
    over the chosen DoFs ``x`` subject to ``bounds``; every other coordinate stays at
    ``qpos_init``.

    Args:
        robot: the model.
        qpos_init: ``(36,)`` start configuration (wxyz root quaternion).
        targets: frames to place (at least one, or a positive ``regularization``).
        dofs: ``"all"`` (root x, y, z, roll, pitch, yaw + all joints), ``"joints"``, or names
            (``root_x`` … ``root_yaw``, joint names) / joint indices.
        bounds: ``(n, 2)`` lower/upper per DoF (±inf allowed); default URDF limits for
            joints, unbounded root coordinates. The start is projected onto them.
        regularization: ``w_reg`` (≥ 0) pulling the DoFs toward ``reference``.
        reference: ``(36,)`` configuration of the regularisation (default ``qpos_init``).
        max_iterations: LM iteration cap (overrides ``options.max_iterations``).
        options: other stopping tolerances.

    Raises:
        ShapeError, NonFiniteError, InvalidInputError, UnknownNameError on bad input
        (e.g. a rotation that is not orthonormal, a DoF listed twice, lower > upper).
    """
    options = options or SolverOptions()
    qpos_init = _vector(qpos_init, "qpos_init", (robot.qpos_len,))
    names = resolve_dofs(robot, dofs)
    k = len(targets)
    links = [robot.link_index(t.link) for t in targets]
    offsets = np.zeros((k, 4, 4))
    positions = np.zeros((k, 3))
    rotations = np.zeros((k, 3, 3))
    rotations[:] = np.eye(3)
    weights = np.zeros((k, 2))
    for i, target in enumerate(targets):
        offsets[i] = (
            np.eye(4)
            if target.link_from_frame is None
            else _vector(target.link_from_frame, f"targets[{i}].link_from_frame", (4, 4))
        )
        if target.position is not None:
            positions[i] = _vector(target.position, f"targets[{i}].position", (3,))
        if target.rotation is not None:
            rotations[i] = _vector(target.rotation, f"targets[{i}].rotation", (3, 3))
        weights[i] = (target.position_weight, target.rotation_weight)
    if bounds is not None:
        bounds = _vector(bounds, "bounds", (len(names), 2))
    if reference is not None:
        reference = _vector(reference, "reference", (robot.qpos_len,))
    if int(max_iterations) < 1:
        raise InvalidInputError(f"max_iterations: must be at least 1, got {max_iterations}")
    output = _core.solve_ik(
        robot._core,
        qpos_init,
        links,
        offsets,
        positions,
        [t.position is not None for t in targets],
        rotations,
        [t.rotation is not None for t in targets],
        weights,
        list(names),
        bounds,
        float(regularization),
        reference,
        int(max_iterations),
        float(options.gradient_tolerance),
        float(options.step_tolerance),
        float(options.cost_tolerance),
    )
    qpos, state, summary, position_errors, rotation_errors, active = output
    active_bounds = tuple(ActiveBound(names[index], side) for index, side in active)
    report = solve_report_fields(qpos, state, summary, position_errors, rotation_errors, active_bounds)
    return IKResult(**report, dofs=names)


_STATUS = {status.value: status for status in SolveStatus}

__all__ = [
    "ROOT_DOF_NAMES",
    "ActiveBound",
    "IKResult",
    "IKTarget",
    "SolveReport",
    "SolveStatus",
    "SolverOptions",
    "resolve_dofs",
    "solve_ik",
]
