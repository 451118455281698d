"""Geometry-guided trajectory optimization (paper Sec. III-C and Appendix C), on the Rust core.

- :func:`solve_ik`: general multi-frame inverse kinematics (any frames, position and/or
  rotation targets, any subset of DoFs, box bounds, optional regularisation), solved by the
  core's bounded Levenberg–Marquardt.
- :func:`solve_terminal`: the paper's terminal problem (eq. 2–10) with :class:`TerminalParams`
  (the paper's defaults).
- :func:`smooth_tail`: the quintic tail smoothing of Appendix C (with the documented
  extensions: frames after the key frame get the full correction, yaw wrapped, short
  trajectories use the frames available).
- :func:`retarget` / :func:`retarget_batch`: re-optimise a trajectory for new object poses from
  object-frame :class:`TerminalConstraints` (paper Sec. IV-D).

Conventions: SI units; ``qpos`` is MuJoCo's layout ``(36,)`` (root position, root quaternion
**wxyz**, 29 joints); poses are 4×4 world-frame matrices; rotation errors are
``‖Log(R*ᵀ R)‖`` in rad. Root rotation DoFs are ZYX-Euler angles
(``R = Rz(yaw) Ry(pitch) Rx(roll)``).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import _core
from .errors import InvalidInputError, ShapeError
from .robot import Robot
from .trajectory import Trajectory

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
class IKResult:
    """Solution of :func:`solve_ik`.

    Attributes:
        qpos: ``(36,)`` solved configuration.
        state: ``(n,)`` solved DoF values in :attr:`dofs` order (root rotations ZYX Euler, rad).
        dofs: DoF names solved for.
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
    dofs: tuple[str, ...]
    initial_cost: float
    cost: float
    status: SolveStatus
    iterations: int
    evaluations: int
    projected_gradient: float
    position_errors: np.ndarray
    rotation_errors: np.ndarray
    active_bounds: tuple[ActiveBound, ...]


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
        offsets[i] = np.eye(4) if target.link_from_frame is None else _vector(
            target.link_from_frame, f"targets[{i}].link_from_frame", (4, 4)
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
    (qpos, state, initial_cost, cost, status, iterations, evaluations, gradient) = output[:8]
    position_errors, rotation_errors, active = output[8:]
    return IKResult(
        qpos=qpos,
        state=state,
        dofs=names,
        initial_cost=initial_cost,
        cost=cost,
        status=_STATUS[status],
        iterations=iterations,
        evaluations=evaluations,
        projected_gradient=gradient,
        position_errors=position_errors,
        rotation_errors=rotation_errors,
        active_bounds=tuple(ActiveBound(names[index], side) for index, side in active),
    )


# -- the terminal problem ------------------------------------------------------------------


@dataclass(frozen=True)
class TerminalParams:
    """Parameters of the terminal problem (paper Sec. III-C); defaults are the paper's.

    Attributes:
        left_position_weight, right_position_weight: ``w_p`` per hand (per m²). Paper: 20.
        left_rotation_weight, right_rotation_weight: ``w_R`` per hand (per rad²). Paper: 5.
        regularization: ``w_reg`` of ``h − h_ref``. Paper: 0.25.
        inward_bias: ``δ`` (m), hands' targets moved toward each other. Paper: 0.06.
        z_min, z_max: root height bounds (m). Paper: 0.3, 0.8.
        yaw_min, yaw_max: root yaw bounds (rad). Paper: ±π.
        waist_pitch_min, waist_pitch_max: ``[φ_min, φ_max]`` (rad), intersected with the URDF
            limits. Paper: 0, 0.58.
        position_tolerance, rotation_tolerance: hand errors (m, rad) above which the result is
            flagged :attr:`Reach.OUT_OF_REACH` (not in the paper).
        max_iterations, gradient_tolerance, step_tolerance, cost_tolerance: LM stopping rules.
    """

    left_position_weight: float = 20.0
    left_rotation_weight: float = 5.0
    right_position_weight: float = 20.0
    right_rotation_weight: float = 5.0
    regularization: float = 0.25
    inward_bias: float = 0.06
    z_min: float = 0.3
    z_max: float = 0.8
    yaw_min: float = -math.pi
    yaw_max: float = math.pi
    waist_pitch_min: float = 0.0
    waist_pitch_max: float = 0.58
    position_tolerance: float = 0.05
    rotation_tolerance: float = 0.35
    max_iterations: int = 100
    gradient_tolerance: float = 1e-10
    step_tolerance: float = 1e-12
    cost_tolerance: float = 1e-12

    def replace(self, **changes) -> TerminalParams:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def as_core(self) -> list[float]:
        """The flat vector the Rust binding reads (field order)."""
        return [float(getattr(self, f.name)) for f in dataclasses.fields(self)]


_DEFAULT_PARAMS = TerminalParams()
_DEFAULT_PARAMS_CORE = _DEFAULT_PARAMS.as_core()


class RootPath(str, enum.Enum):
    """How the root's horizontal position takes the terminal correction in :func:`smooth_tail`.

    ``OFFSET`` (the paper, Appendix C): the quintic blend ``α_i Δh`` like every other coordinate,
    over the window only. ``SIMILARITY`` (genhoi's extension for the monocular scale error): the
    whole raw horizontal path, from frame 0 on, mapped through the 2-D similarity (scale ``k`` and
    turn ``θ`` about the first frame's position) that takes the raw key-frame position to the
    optimised one — the walk is re-scaled rather than shifted late, so a reconstruction that
    overshoots the object no longer walks the robot into it. Height, yaw, waist pitch and arms
    keep the quintic blend. Falls back to ``OFFSET`` when the raw root moves less than 0.1 m.
    """

    OFFSET = "offset"
    SIMILARITY = "similarity"


def _params_core(params: TerminalParams | None) -> list[float]:
    return _DEFAULT_PARAMS_CORE if params is None or params is _DEFAULT_PARAMS else params.as_core()


class Reach(str, enum.Enum):
    """Whether both hands ended within the tolerances of :class:`TerminalParams`."""

    REACHED = "reached"
    OUT_OF_REACH = "out_of_reach"


@dataclass
class TerminalResult:
    """Solution of :func:`solve_terminal`.

    Attributes:
        qpos: ``(36,)`` optimised terminal configuration.
        state: ``(19,)`` ``h_opt = [x, y, z, yaw, waist_pitch, q_L (7), q_R (7)]``.
        initial_cost, cost: ``½‖r‖²`` at ``h_ref`` (projected on the box) and at ``h_opt``.
        status, iterations, evaluations, projected_gradient: solver report.
        position_errors: ``(2,)`` [left, right] ``‖p − p̄*‖`` (m) to the biased targets.
        rotation_errors: ``(2,)`` rotation error angles (rad).
        active_bounds: reduced-state coordinates on a bound (names as in
            :attr:`RobotSpec.reduced_state_names`).
        reach: :attr:`Reach.OUT_OF_REACH` when a hand misses its target by more than the
            tolerances — the solve is then the closest feasible posture, not a contact.
        targets: ``(2, 4, 4)`` biased world targets ``T̄*_L, T̄*_R`` actually solved for.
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
    reach: Reach
    targets: np.ndarray

    @property
    def reached(self) -> bool:
        return self.reach is Reach.REACHED


_STATUS = {status.value: status for status in SolveStatus}
_REACH = {reach.value: reach for reach in Reach}


def _terminal_result(robot: Robot, output) -> TerminalResult:
    (qpos, state), (initial, cost, status, iterations, evaluations, gradient), errors, active, reach, targets = output
    if active:
        names = robot.spec.reduced_state_names
        active_bounds = tuple(ActiveBound(names[index], side) for index, side in active)
    else:
        active_bounds = ()
    return TerminalResult(
        qpos=qpos,
        state=state,
        initial_cost=initial,
        cost=cost,
        status=_STATUS[status],
        iterations=iterations,
        evaluations=evaluations,
        projected_gradient=gradient,
        position_errors=np.array(errors[0]),
        rotation_errors=np.array(errors[1]),
        active_bounds=active_bounds,
        reach=_REACH[reach],
        targets=targets,
    )


def solve_terminal(
    robot: Robot, qpos_ref: np.ndarray, targets: np.ndarray, params: TerminalParams | None = None
) -> TerminalResult:
    """The terminal problem of paper eq. 10.

    Args:
        robot: the model (its reduced state defines ``h``).
        qpos_ref: ``(36,)`` reference terminal frame ``h_N`` of the recovered trajectory (root
            roll/pitch, legs, waist yaw/roll are held at it).
        targets: ``(2, 4, 4)`` world contact poses ``[T*_L, T*_R]``.
        params: :class:`TerminalParams` (default: the paper's).

    Raises:
        NonFiniteError: NaN/inf in the inputs.
        InvalidInputError: hand targets closer than ``2δ`` (coincident targets leave the
            inter-hand direction undefined), rotations that are not orthonormal, bad params.
        ShapeError: wrong shapes.

    Targets out of reach do not raise: the result is flagged ``reach = OUT_OF_REACH``.
    """
    output = _core.solve_terminal(
        robot._core,
        np.ascontiguousarray(qpos_ref, dtype=np.float64),
        np.ascontiguousarray(targets, dtype=np.float64),
        _params_core(params),
    )
    return _terminal_result(robot, output)


@functools.lru_cache(maxsize=1)
def _default_robot() -> Robot:
    return Robot.g1()


def _integer(value, name: str) -> int:
    """``value`` as an int: an integer, or a float with an integral value; anything else (2.9, NaN,
    a bool, a string) is an :class:`InvalidInputError` naming ``name``."""
    if isinstance(value, (bool, np.bool_)):
        raise InvalidInputError(f"{name}: must be an integer, got {value!r}")
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)) and np.isfinite(value) and float(value).is_integer():
        return int(value)
    raise InvalidInputError(f"{name}: must be an integer, got {type(value).__name__} {value!r}")


def _float_array(value, name: str, ndim: int) -> np.ndarray:
    """A C-contiguous float64 copy of ``value`` with ``ndim`` dimensions, else a typed error naming ``name``."""
    try:
        array = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name}: expected a numeric array, got {type(value).__name__}") from None
    if array.ndim != ndim:
        raise ShapeError(f"{name}: expected {ndim} dimension(s), got shape {array.shape}")
    return array


def smooth_tail(
    qpos_traj: np.ndarray,
    key_frame: int,
    qpos_opt: np.ndarray,
    window: int = 90,
    *,
    robot: Robot | None = None,
    params: TerminalParams | None = None,
    root_path: RootPath = RootPath.OFFSET,
) -> np.ndarray:
    """Quintic tail smoothing (paper Appendix C).

    With ``h`` the reduced states of the frames, ``Δh = h_opt − h_N`` (yaw wrapped) and, for
    the frames ``i = N−K+1 … N`` (0-based, ``K = window``), ``s_i = (i − (N−K+1))/(K−1)``,
    ``α_i = 10s³ − 15s⁴ + 6s⁵``: ``h̃_i = h_i + α_i Δh``, projected on the box of
    :class:`TerminalParams` (yaw wrapped to ``[−π, π)``, the rest clipped). Frames after ``N``
    get ``α = 1`` (the lift after contact keeps the correction); frames before the window are
    unchanged; if ``N < K−1`` the window is frames ``0 … N``. Each corrected ``qpos`` keeps
    its own root roll/pitch and non-reduced joints.

    Args:
        qpos_traj: ``(T, 36)``.
        key_frame: ``N`` (0-based).
        qpos_opt: ``(36,)`` optimised terminal configuration (e.g. ``TerminalResult.qpos``).
        window: ``K`` (90 = 3 s at 30 fps).
        robot: the model (default: the G1).
        params: the box (default: the paper's).
        root_path: :class:`RootPath` (default: the paper's offset blend).

    Returns:
        ``(T, 36)`` smoothed trajectory.
    """
    robot = robot or _default_robot()
    window, key_frame = _integer(window, "window"), _integer(key_frame, "key_frame")
    if window < 1:
        raise InvalidInputError(f"window: must be at least 1, got {window}")
    if key_frame < 0:
        raise InvalidInputError(f"key_frame: must be >= 0, got {key_frame}")
    trajectory = _float_array(qpos_traj, "qpos_traj", 2)
    optimum = _float_array(qpos_opt, "qpos_opt", 1)
    return _core.smooth_tail(
        robot._core,
        trajectory,
        key_frame,
        optimum,
        window,
        _params_core(params),
        RootPath(root_path).value,
    )


# -- re-targeting -------------------------------------------------------------------------


@dataclass(frozen=True)
class TerminalConstraints:
    """Contact constraints in the **object frame**, so one trajectory can be re-targeted to a
    new object pose (paper Sec. IV-D).

    Attributes:
        object_from_hands: ``(2, 4, 4)`` [left, right] hand contact poses in the object frame.
        key_frame: index of the terminal interaction frame.
    """

    object_from_hands: np.ndarray
    key_frame: int

    def __post_init__(self) -> None:
        array = np.array(self.object_from_hands, dtype=np.float64)
        if array.shape != (2, 4, 4):
            raise ShapeError(f"object_from_hands: expected (2, 4, 4), got {array.shape}")
        if int(self.key_frame) < 0:
            raise InvalidInputError(f"key_frame: must be >= 0, got {self.key_frame}")
        object.__setattr__(self, "object_from_hands", array)
        object.__setattr__(self, "key_frame", int(self.key_frame))

    @classmethod
    def from_world(
        cls, world_targets: np.ndarray, world_from_object: np.ndarray, key_frame: int
    ) -> TerminalConstraints:
        """Constraints from world hand targets ``(2, 4, 4)`` and the object pose ``(4, 4)``."""
        world_from_object = _vector(world_from_object, "world_from_object", (4, 4))
        object_from_world = np.linalg.inv(world_from_object)
        return cls(object_from_world @ _vector(world_targets, "world_targets", (2, 4, 4)), key_frame)

    def world_targets(self, world_from_object: np.ndarray) -> np.ndarray:
        """``(2, 4, 4)`` world hand targets for an object at ``world_from_object``."""
        return _vector(world_from_object, "world_from_object", (4, 4)) @ self.object_from_hands


@dataclass
class Retargeted:
    """A re-targeted trajectory and the terminal solve behind it."""

    trajectory: Trajectory
    terminal: TerminalResult


def _retarget(robot, trajectory, key_frame, constraints, object_poses, params, window, root_path):
    if key_frame is None:
        key_frame = constraints.key_frame
    if int(key_frame) < 0:
        raise InvalidInputError(f"key_frame: must be >= 0, got {key_frame}")
    if int(window) < 1:
        raise InvalidInputError(f"window: must be at least 1, got {window}")
    qpos, outputs = _core.retarget(
        robot._core,
        np.ascontiguousarray(trajectory.qpos, dtype=np.float64),
        int(key_frame),
        constraints.object_from_hands,
        object_poses,
        _params_core(params),
        int(window),
        RootPath(root_path).value,
    )
    return [
        Retargeted(Trajectory(q, trajectory.fps, trajectory.joint_names), _terminal_result(robot, output))
        for q, output in zip(qpos, outputs)
    ]


def retarget(
    trajectory: Trajectory,
    key_frame: int | None,
    constraints: TerminalConstraints,
    object_pose: np.ndarray,
    *,
    robot: Robot | None = None,
    params: TerminalParams | None = None,
    window: int = 90,
    root_path: RootPath = RootPath.OFFSET,
) -> Trajectory:
    """Re-optimises ``trajectory`` for an object at ``object_pose`` (``world_from_object``,
    4×4): world targets = ``object_pose @ constraints.object_from_hands``, then
    :func:`solve_terminal` at the key frame (``None`` = ``constraints.key_frame``) and
    :func:`smooth_tail` (with ``root_path``). See :func:`retarget_with_result` for the solver report."""
    return retarget_with_result(
        trajectory, key_frame, constraints, object_pose, robot=robot, params=params, window=window,
        root_path=root_path,
    ).trajectory


def retarget_with_result(
    trajectory: Trajectory,
    key_frame: int | None,
    constraints: TerminalConstraints,
    object_pose: np.ndarray,
    *,
    robot: Robot | None = None,
    params: TerminalParams | None = None,
    window: int = 90,
    root_path: RootPath = RootPath.OFFSET,
) -> Retargeted:
    """:func:`retarget`, also returning the :class:`TerminalResult`."""
    pose = _vector(object_pose, "object_pose", (4, 4))[None]
    return _retarget(robot or _default_robot(), trajectory, key_frame, constraints, pose, params, window,
                     root_path)[0]


def retarget_batch(
    trajectory: Trajectory,
    key_frame: int | None,
    constraints: TerminalConstraints,
    object_poses: np.ndarray,
    *,
    robot: Robot | None = None,
    params: TerminalParams | None = None,
    window: int = 90,
    root_path: RootPath = RootPath.OFFSET,
) -> list[Retargeted]:
    """:func:`retarget_with_result` for ``(P, 4, 4)`` object poses, solved in parallel in the
    core (GIL released); results in input order."""
    poses = np.ascontiguousarray(object_poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ShapeError(f"object_poses: expected (P, 4, 4), got {poses.shape}")
    return _retarget(robot or _default_robot(), trajectory, key_frame, constraints, poses, params, window, root_path)


__all__ = [
    "ROOT_DOF_NAMES",
    "SolveStatus",
    "SolverOptions",
    "ActiveBound",
    "IKTarget",
    "IKResult",
    "resolve_dofs",
    "solve_ik",
    "TerminalParams",
    "TerminalResult",
    "RootPath",
    "Reach",
    "solve_terminal",
    "smooth_tail",
    "TerminalConstraints",
    "Retargeted",
    "retarget",
    "retarget_with_result",
    "retarget_batch",
]
