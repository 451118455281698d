"""Geometry-guided trajectory optimization (paper Sec. III-C and Appendix C), on the Rust core.

- :func:`solve_ik` (from :mod:`genhoi.ik`, re-exported): general multi-frame inverse
  kinematics solved by the core's bounded Levenberg–Marquardt.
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
from dataclasses import dataclass

import numpy as np

from . import _core
from .errors import InvalidInputError, ShapeError
from .ik import (
    ROOT_DOF_NAMES,
    ActiveBound,
    IKResult,
    IKTarget,
    SolveReport,
    SolverOptions,
    SolveStatus,
    _vector,
    solve_report_fields,
    resolve_dofs,
    solve_ik,
)

# The online re-solve and the contact-locked reference (issue 11) live in genhoi.resolve (which
# reads this module's records when called); re-exported here (Contract 3 of the whole-body interface).
from .resolve import (
    ContactLocked,
    ContactLockSettings,
    PostContact,
    ResolveResult,
    contact_locked_reference,
    contact_locked_reference_with_result,
    resolve_from_state,
)
from .result_part import returning_part
from .retime import RetargetTiming, RetimeSettings, retime_walk
from .robot import Robot
from .trajectory import Trajectory
from .validation import require_integer, require_real_array

# -- the terminal problem ------------------------------------------------------------------


#: The core's defaults of every :class:`TerminalParams` field (the one source of them).
_CORE_DEFAULTS: dict = _core.TerminalParams().fields()


class Balance(str, enum.Enum):
    """The static-balance term of the terminal problem (not in the paper; issue 11 item 6).

    ``OFF``: none (the paper). ``INSIDE``: a hinge ``√w_balance · max(0, d + margin)`` on the
    signed distance ``d`` (m, negative inside) of the ground projection of the CoM of robot +
    held object to the feet's support polygon — zero while the CoM is at least ``margin`` inside.
    ``CENTRE``: ``√w_balance`` times the CoM projection's offset from the centre of the sole points.
    """

    OFF = "off"
    INSIDE = "inside"
    CENTRE = "centre"


_DEFAULT_BALANCE = Balance(_CORE_DEFAULTS["balance"])


@dataclass(frozen=True)
class TerminalParams:
    """Parameters of the terminal problem (paper Sec. III-C); defaults are the paper's, read from
    the Rust core (``genhoi_core::terminal::TerminalParams::default``).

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
        balance: :class:`Balance` term (default ``OFF``, the paper's problem).
        balance_weight: ``w_balance`` (per m²).
        balance_margin: margin (m) inside the support polygon for :attr:`Balance.INSIDE`.
        object_mass: mass (kg) of the held object, a point at the hands' midpoint, in the CoM
            (the balance term and :attr:`TerminalResult.center_of_mass`).

    The params cross into Rust by field name (:meth:`as_core`); invalid values raise
    :class:`~genhoi.errors.InvalidInputError` when a solve first uses them.
    """

    left_position_weight: float = _CORE_DEFAULTS["left_position_weight"]
    left_rotation_weight: float = _CORE_DEFAULTS["left_rotation_weight"]
    right_position_weight: float = _CORE_DEFAULTS["right_position_weight"]
    right_rotation_weight: float = _CORE_DEFAULTS["right_rotation_weight"]
    regularization: float = _CORE_DEFAULTS["regularization"]
    inward_bias: float = _CORE_DEFAULTS["inward_bias"]
    z_min: float = _CORE_DEFAULTS["z_min"]
    z_max: float = _CORE_DEFAULTS["z_max"]
    yaw_min: float = _CORE_DEFAULTS["yaw_min"]
    yaw_max: float = _CORE_DEFAULTS["yaw_max"]
    waist_pitch_min: float = _CORE_DEFAULTS["waist_pitch_min"]
    waist_pitch_max: float = _CORE_DEFAULTS["waist_pitch_max"]
    position_tolerance: float = _CORE_DEFAULTS["position_tolerance"]
    rotation_tolerance: float = _CORE_DEFAULTS["rotation_tolerance"]
    max_iterations: int = _CORE_DEFAULTS["max_iterations"]
    gradient_tolerance: float = _CORE_DEFAULTS["gradient_tolerance"]
    step_tolerance: float = _CORE_DEFAULTS["step_tolerance"]
    cost_tolerance: float = _CORE_DEFAULTS["cost_tolerance"]
    balance: Balance = _DEFAULT_BALANCE
    balance_weight: float = _CORE_DEFAULTS["balance_weight"]
    balance_margin: float = _CORE_DEFAULTS["balance_margin"]
    object_mass: float = _CORE_DEFAULTS["object_mass"]

    def __post_init__(self) -> None:
        object.__setattr__(self, "balance", Balance(self.balance))

    def replace(self, **changes) -> TerminalParams:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def as_core(self) -> _core.TerminalParams:
        """The validated core params (``genhoi._core.TerminalParams``), built by field name and
        cached per distinct value."""
        return _core_params(self)


@functools.lru_cache(maxsize=256)
def _core_params(params: TerminalParams) -> _core.TerminalParams:
    fields = {}
    for field in dataclasses.fields(params):
        value = getattr(params, field.name)
        fields[field.name] = value.value if isinstance(value, enum.Enum) else value
    return _core.TerminalParams(**fields)


_DEFAULT_PARAMS = TerminalParams()

#: The terminal problem of a genhoi ``lift`` run (the default task: ``RunConfig.optimization`` ``None`` resolves to
#: it, :data:`genhoi.presets.TASK_TERMINAL_PARAMS`; ``genhoi run``, Tables II and IV of ``genhoi bench``;
#: ``--preset paper`` keeps :class:`TerminalParams`' defaults, the paper's): the paper's problem plus the
#: static-balance hinge :attr:`Balance.INSIDE` (issue 11 item 6) at ``balance_weight`` 100 per m²
#: (``balance_margin`` 0.02 m) with the held object's mass from the digital twin
#: (:func:`genhoi.pipeline.terminal_params` fills ``object_mass``), and the waist pitch bounded to
#: ``[0.25, 0.58]`` rad instead of ``[0, 0.58]``.
#:
#: Why: the paper's grasp postures under the table top bend the waist to its 0.52 rad joint limit with the palms
#: ~0.6 m ahead of the pelvis; holding the 4 kg table there needs a static 52 N·m of the 50 N·m waist-pitch
#: motor (MuJoCo's gravity torque + the palms' load, ``tests/test_pipeline_terminal.py``), the motor saturates
#: and the table tips off the palms (lift 0.5–0.6 s). The hinge moves the stance ~6 cm nearer and trades waist
#: bend for squat: 43–45 N·m at the four table placements. Its weight is weak on purpose (100, against the
#: hands' 20): at the core's 1e4 the stance came so near that the walk knocked the table over (pelvis 0.21–0.27 m
#: from its centre) or the squat went deep enough to fall (pelvis 0.41 m high). The waist's lower bound 0.25 rad
#: keeps the squat shallower (pelvis 0.43–0.48 m instead of 0.38–0.40 m at the table), where the arms reach under
#: the top without catching on the legs. Measured on the whole Table II grid (``genhoi bench --no-table4
#: --methods full --trials 3 --workers 1``, default image size, load ~8): the paper's problem without the
#: support/hook engage gate (main at e50cf3b) 49/60 (box 15, chair 9, table 10, cylinder 15 of 15; 0.093 m); with
#: the gate, the hinge alone 52/60 (table 13; 0.078 m), hinge + waist bound 54/60 = 90 % (box 15, chair 10,
#: table 14, cylinder 15; mean contact error 0.072 m); 0 falls in each.
PIPELINE_TERMINAL_PARAMS = TerminalParams(balance=Balance.INSIDE, balance_weight=100.0, waist_pitch_min=0.25)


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


def _params_core(params: TerminalParams | None) -> _core.TerminalParams:
    return (params or _DEFAULT_PARAMS).as_core()


class Reach(str, enum.Enum):
    """Whether both hands ended within the tolerances of :class:`TerminalParams`."""

    REACHED = "reached"
    OUT_OF_REACH = "out_of_reach"


@dataclass
class TerminalResult(SolveReport):
    """Solution of :func:`solve_terminal`: the :class:`~genhoi.ik.SolveReport` fields, with

    Attributes:
        qpos: ``(36,)`` optimised terminal configuration.
        state: ``(19,)`` ``h_opt = [x, y, z, yaw, waist_pitch, q_L (7), q_R (7)]``.
        initial_cost, cost: ``½‖r‖²`` at ``h_ref`` (projected on the box) and at ``h_opt``.
        position_errors: ``(2,)`` [left, right] ``‖p − p̄*‖`` (m) to the biased targets.
        rotation_errors: ``(2,)`` rotation error angles (rad).
        active_bounds: reduced-state coordinates on a bound (names as in
            :attr:`RobotSpec.reduced_state_names`).
        reach: :attr:`Reach.OUT_OF_REACH` when a hand misses its target by more than the
            tolerances — the solve is then the closest feasible posture, not a contact.
        targets: ``(2, 4, 4)`` biased world targets ``T̄*_L, T̄*_R`` actually solved for.
        center_of_mass: ``(3,)`` world CoM (m) of robot + ``params.object_mass`` at the hands'
            midpoint, at :attr:`qpos`.
        support_distance: signed distance (m, negative inside) of its ground projection to the
            feet's support polygon; ``None`` for a robot without sole points.
    """

    reach: Reach
    targets: np.ndarray
    center_of_mass: np.ndarray
    support_distance: float | None

    @property
    def reached(self) -> bool:
        return self.reach is Reach.REACHED


_REACH = {reach.value: reach for reach in Reach}


def _terminal_result(robot: Robot, output) -> TerminalResult:
    (qpos, state), summary, errors, active, reach, targets, com = output
    if active:
        names = robot.spec.reduced_state_names
        active_bounds = tuple(ActiveBound(names[index], side) for index, side in active)
    else:
        active_bounds = ()
    report = solve_report_fields(qpos, state, summary, np.array(errors[0]), np.array(errors[1]), active_bounds)
    return TerminalResult(
        **report,
        reach=_REACH[reach],
        targets=targets,
        center_of_mass=np.array(com[0]),
        support_distance=com[1],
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
        require_real_array("qpos_ref", qpos_ref, 1),
        require_real_array("targets", targets, 3),
        _params_core(params),
    )
    return _terminal_result(robot, output)


@functools.lru_cache(maxsize=1)
def _default_robot() -> Robot:
    return Robot.g1()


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
    window, key_frame = require_integer("window", window), require_integer("key_frame", key_frame)
    if window < 1:
        raise InvalidInputError(f"window: must be at least 1, got {window}")
    if key_frame < 0:
        raise InvalidInputError(f"key_frame: must be >= 0, got {key_frame}")
    trajectory = require_real_array("qpos_traj", qpos_traj, 2)
    optimum = require_real_array("qpos_opt", qpos_opt, 1)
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
    """A re-targeted trajectory and the terminal solve behind it.

    Attributes:
        trajectory: the re-targeted trajectory (more or fewer frames than the recorded one when re-timed).
        terminal: the terminal solve.
        key_frame: the key frame's index in :attr:`trajectory` (the recorded one unless re-timed).
        cycles: gait cycles the re-timing inserted (> 0) or removed (< 0) (:func:`genhoi.retime.retime_walk`).
        source_frames: ``(len(trajectory),)`` the recorded frame each frame comes from when re-timed
            (:attr:`genhoi.retime.Retimed.source_frames`); ``None``: frame for frame.
    """

    trajectory: Trajectory
    terminal: TerminalResult
    key_frame: int
    cycles: int = 0
    source_frames: np.ndarray | None = None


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
        Retargeted(
            Trajectory(q, trajectory.fps, trajectory.joint_names), _terminal_result(robot, output), int(key_frame)
        )
        for q, output in zip(qpos, outputs)
    ]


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
    recorded_object_pose: np.ndarray | None = None,
    timing: RetargetTiming = RetargetTiming.BLEND,
    retime_settings: RetimeSettings | None = None,
) -> Retargeted:
    """:func:`retarget`, also returning the :class:`TerminalResult`, the key frame and the re-timing's cycles
    (``retime_settings``: :class:`~genhoi.retime.RetimeSettings` of ``RETIMED``, default its defaults)."""
    pose = _vector(object_pose, "object_pose", (4, 4))
    robot = robot or _default_robot()
    timing = RetargetTiming(timing)
    if recorded_object_pose is None and timing is RetargetTiming.BLEND:
        return _retarget(robot, trajectory, key_frame, constraints, pose[None], params, window, root_path)[0]
    key = constraints.key_frame if key_frame is None else require_integer("key_frame", key_frame)
    if not 0 <= key < len(trajectory.qpos):
        raise InvalidInputError(f"key_frame: {key} outside the trajectory's {len(trajectory.qpos)} frames")
    if recorded_object_pose is None:
        reference = trajectory.qpos[key]
    else:
        reference = object_aligned_reference(trajectory.qpos[key], recorded_object_pose, pose)
    terminal = solve_terminal(robot, reference, constraints.world_targets(pose), params)
    qpos, cycles, source = trajectory.qpos, 0, None
    if timing is RetargetTiming.RETIMED:
        retimed = retime_walk(qpos, trajectory.fps, key, terminal.qpos[:2], retime_settings)
        qpos, key, cycles, source = retimed.qpos, retimed.key_frame, retimed.cycles, retimed.source_frames
    qpos = smooth_tail(qpos, key, terminal.qpos, window, robot=robot, params=params, root_path=root_path)
    return Retargeted(Trajectory(qpos, trajectory.fps, trajectory.joint_names), terminal, key, cycles, source)


retarget = returning_part(
    retarget_with_result,
    lambda result: result.trajectory,
    name="retarget",
    returns="Trajectory",
    doc="""Re-optimises ``trajectory`` for an object at ``object_pose`` (``world_from_object``,
    4×4): world targets = ``object_pose @ constraints.object_from_hands``, then
    :func:`solve_terminal` at the key frame (``None`` = ``constraints.key_frame``) and
    :func:`smooth_tail` (with ``root_path``). See :func:`retarget_with_result` for the solver report.

    ``recorded_object_pose`` (4×4, the object's pose in the recorded motion; default ``None``, the paper's): the
    terminal problem's reference ``h_N`` (its regularisation target and start) is the key frame moved with the
    object (:func:`object_aligned_reference`) instead of the recorded key frame, so the re-targeted terminal
    posture relative to the object does not depend on how far the object moved; the tail smoothing still blends
    from the recorded motion.

    ``timing`` (:class:`~genhoi.retime.RetargetTiming`; default ``BLEND``, the paper's): with ``RETIMED`` the walk
    first gains or loses whole gait cycles (:func:`~genhoi.retime.retime_walk`) so that it reaches the solved
    terminal root at the video's speed and cadence, then the tail smoothing blends the remaining correction over
    the ``window`` before the shifted key frame; the returned trajectory then has more (fewer) frames and its key
    frame is :attr:`Retargeted.key_frame` of :func:`retarget_with_result`.""",
)


def object_aligned_reference(qpos: np.ndarray, recorded_object_pose: np.ndarray, object_pose: np.ndarray) -> np.ndarray:
    """``qpos`` (36,: root position m, root quaternion **wxyz**, 29 joints) moved by the planar rigid motion that
    takes the object from ``recorded_object_pose`` to ``object_pose`` (both ``world_from_object`` 4×4): the
    rotation about world +z by the change of the object's heading (the yaw of
    ``object_pose · recorded_object_pose⁻¹``) and that motion's horizontal translation. Root height, roll, pitch
    and the joints are kept. Returns ``(36,)``."""
    reference = require_real_array("qpos", qpos, 1).copy()
    if reference.shape != (36,):
        raise ShapeError(f"qpos: expected (36,), got {reference.shape}")
    recorded = _vector(recorded_object_pose, "recorded_object_pose", (4, 4))
    moved = _vector(object_pose, "object_pose", (4, 4))
    motion = moved @ np.linalg.inv(recorded)
    turn = float(np.arctan2(motion[1, 0], motion[0, 0]))
    cos, sin = np.cos(turn), np.sin(turn)
    rotation = np.array([[cos, -sin], [sin, cos]])
    reference[:2] = rotation @ reference[:2] + motion[:2, 3]
    w, x, y, z = reference[3:7]
    half_cos, half_sin = np.cos(turn / 2), np.sin(turn / 2)  # q_turn = (cos, 0, 0, sin) ⊗ q
    reference[3:7] = [half_cos * w - half_sin * z, half_cos * x - half_sin * y, half_cos * y + half_sin * x,
                      half_cos * z + half_sin * w]  # fmt: skip
    return reference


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
    recorded_object_pose: np.ndarray | None = None,
) -> list[Retargeted]:
    """:func:`retarget_with_result` for ``(P, 4, 4)`` object poses; results in input order.

    Without ``recorded_object_pose`` (the paper's re-targeting) the poses are solved in parallel in the core (GIL
    released). With it (4×4, the object's pose in the recorded motion) each pose's terminal reference is the key
    frame moved with the object (:func:`object_aligned_reference`, as in :func:`retarget`): a different reference
    per pose, solved one after the other."""
    poses = np.ascontiguousarray(object_poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ShapeError(f"object_poses: expected (P, 4, 4), got {poses.shape}")
    robot = robot or _default_robot()
    if recorded_object_pose is None:
        return _retarget(robot, trajectory, key_frame, constraints, poses, params, window, root_path)
    recorded = _vector(recorded_object_pose, "recorded_object_pose", (4, 4))
    results = []
    for pose in poses:
        results.append(retarget_with_result(trajectory, key_frame, constraints, pose, robot=robot, params=params,
                                            window=window, root_path=root_path,
                                            recorded_object_pose=recorded))  # fmt: skip
    return results


__all__ = [
    "PIPELINE_TERMINAL_PARAMS",
    "ROOT_DOF_NAMES",
    "ActiveBound",
    "Balance",
    "ContactLockSettings",
    "ContactLocked",
    "IKResult",
    "IKTarget",
    "PostContact",
    "Reach",
    "ResolveResult",
    "RetargetTiming",
    "Retargeted",
    "RootPath",
    "SolveStatus",
    "SolverOptions",
    "TerminalConstraints",
    "TerminalParams",
    "TerminalResult",
    "contact_locked_reference",
    "contact_locked_reference_with_result",
    "object_aligned_reference",
    "resolve_dofs",
    "resolve_from_state",
    "retarget",
    "retarget_batch",
    "retarget_with_result",
    "smooth_tail",
    "solve_ik",
    "solve_terminal",
]
