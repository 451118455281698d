"""The reference after the key frame and at the walk → stance handover (issue 11), on the Rust core.

- :func:`contact_locked_reference` (item 4b): from the key frame on, the palms' targets are the
  inward-biased contacts fixed in the object frame and carried along the object's intended
  motion; waist pitch and arms are regenerated per frame by the core's multi-frame IK.
- :func:`resolve_from_state` (item 5): the terminal problem solved again with the root x, y and
  yaw pinned to the measured pelvis, and the rest of the reference re-blended from the current
  state to the new optimum with a quintic lasting at least ``blend_s``.

Both are re-exported by :mod:`genhoi.optimize`. Conventions: SI units; ``qpos`` rows are
MuJoCo's layout ``(36,)`` (root position, root quaternion **wxyz**, 29 joints); poses are 4×4
world-frame matrices.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import _core
from .errors import InvalidInputError, ShapeError
from .result_part import returning_part
from .robot import Robot

if TYPE_CHECKING:  # genhoi.optimize imports this module to re-export it: its records are read when called
    from .optimize import TerminalParams, TerminalResult

_LOCK_DEFAULTS: dict = _core.contact_lock_defaults()


class PostContact(str, enum.Enum):
    """What the frames after the key frame do in :func:`resolve_from_state`.

    ``OFFSET``: the key frame's correction as a constant offset (the paper's smoothing).
    ``CONTACT_LOCKED``: the palms held on the contacts carried with the object
    (:func:`contact_locked_reference`).
    """

    OFFSET = "offset"
    CONTACT_LOCKED = "contact_locked"


@dataclass(frozen=True)
class ContactLockSettings:
    """Weights of the per-frame IK of :func:`contact_locked_reference` (defaults from the core).

    Attributes:
        position_weight: ``w_p`` of each palm's position error (per m²).
        rotation_weight: ``w_R`` of each palm's rotation error (per rad²).
        regularization: ``w_reg`` toward the previous frame's solution (per rad²): temporal
            smoothness of the regenerated joints.
        max_iterations: LM iteration cap per frame.
    """

    position_weight: float = _LOCK_DEFAULTS["position_weight"]
    rotation_weight: float = _LOCK_DEFAULTS["rotation_weight"]
    regularization: float = _LOCK_DEFAULTS["regularization"]
    max_iterations: int = _LOCK_DEFAULTS["max_iterations"]


@dataclass
class ContactLocked:
    """A contact-locked reference and the IK behind it (:func:`contact_locked_reference_with_result`).

    Attributes:
        qpos: ``(T, 36)`` trajectory; frames before the key frame unchanged.
        targets: ``(T − N, 2, 4, 4)`` world palm-contact targets ``[left, right]`` of frames ``N … T−1``
            (inward bias included).
        position_errors: ``(T − N, 2)`` ``‖p − p̄*‖`` (m) per frame and hand after the IK.
        rotation_errors: ``(T − N, 2)`` rotation error angles (rad).
    """

    qpos: np.ndarray
    targets: np.ndarray
    position_errors: np.ndarray
    rotation_errors: np.ndarray


def _trajectory(qpos, name: str, width: int) -> np.ndarray:
    array = np.ascontiguousarray(qpos, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != width or len(array) == 0:
        raise ShapeError(f"{name}: expected (T, {width}) with T >= 1, got {array.shape}")
    return array


def _check_fps(fps: float) -> float:
    if not (np.isfinite(fps) and fps > 0):
        raise InvalidInputError(f"fps: must be > 0, got {fps}")
    return float(fps)


def _check_key_frame(key_frame: int, frames: int) -> int:
    if not 0 <= int(key_frame) < frames:
        raise InvalidInputError(f"key_frame: {key_frame} is not a frame of a {frames}-frame trajectory")
    return int(key_frame)


def contact_locked_reference_with_result(
    robot: Robot,
    qpos: np.ndarray,
    fps: float,
    key_frame: int,
    targets: np.ndarray,
    object_path: np.ndarray | None = None,
    *,
    params: TerminalParams | None = None,
    settings: ContactLockSettings = ContactLockSettings(),
) -> ContactLocked:
    """:func:`contact_locked_reference`, also returning the per-frame targets and IK errors."""
    from .optimize import _params_core

    _check_fps(fps)
    qpos = _trajectory(qpos, "qpos", robot.qpos_len)
    key_frame = _check_key_frame(key_frame, len(qpos))
    path = None
    if object_path is not None:
        path = np.ascontiguousarray(object_path, dtype=np.float64)
        if path.shape != (len(qpos), 4, 4):
            raise ShapeError(f"object_path: expected ({len(qpos)}, 4, 4), got {path.shape}")
    if int(settings.max_iterations) < 1:
        raise InvalidInputError(f"max_iterations: must be at least 1, got {settings.max_iterations}")
    out, poses, position_errors, rotation_errors = _core.contact_locked_reference(
        robot._core,
        qpos,
        key_frame,
        np.ascontiguousarray(targets, dtype=np.float64),
        path,
        _params_core(params),
        float(settings.position_weight),
        float(settings.rotation_weight),
        float(settings.regularization),
        int(settings.max_iterations),
    )
    return ContactLocked(out, poses, position_errors, rotation_errors)


contact_locked_reference = returning_part(
    contact_locked_reference_with_result,
    lambda result: result.qpos,
    name="contact_locked_reference",
    returns="np.ndarray",
    doc="""Contact-locked reference after the key frame (issue 11 item 4b).

    From ``key_frame`` ``N`` on, the palm-contact targets are
    ``T̄*_e(t) = W(t) W(N)⁻¹ T̄*_e`` with ``T̄*_e`` the contacts moved inward by
    ``params.inward_bias`` (paper eq. 6–8) and ``W(t)`` the object's intended
    ``world_from_object`` path; waist pitch and both arms (the reduced-state joints) are
    regenerated per frame by the core's multi-frame IK (both palms, position and rotation),
    warm-started from and regularised toward the previous frame's solution, inside the terminal
    box (waist pitch ``[φ_min, φ_max] ∩ URDF``, arms URDF). Root, legs and the other joints keep
    each frame's values; frames before ``N`` are unchanged.

    Args:
        robot: the model.
        qpos: ``(T, 36)`` trajectory (typically the smoothed one).
        fps: its frame rate (Hz; validated, the lock itself is per frame).
        key_frame: ``N``, the first contact frame.
        targets: ``(2, 4, 4)`` un-biased world palm-contact poses ``[T*_L, T*_R]`` at ``N``.
        object_path: ``(T, 4, 4)`` intended ``world_from_object`` poses, or ``None`` for a
            pure translation following the midpoint of the trajectory's two palm-contact frames
            (the recovered hands' midpoint path relative to its key-frame value).
        params: :class:`TerminalParams` (inward bias and waist box; default the paper's).
        settings: IK weights (:class:`ContactLockSettings`).

    Returns:
        ``(T, 36)`` trajectory.

    Raises:
        ShapeError, NonFiniteError, InvalidInputError on bad input (e.g. hand targets closer than
        ``2δ``).
    """,
)


@dataclass
class ResolveResult:
    """Result of :func:`resolve_from_state`.

    Attributes:
        qpos: ``(T', 36)`` new reference, ``T' = T + inserted_frames``.
        key_frame: frame of :attr:`qpos` that holds the new optimum (``N + inserted_frames``).
        inserted_frames: frames inserted so that the blend lasts at least ``blend_s`` (0 unless the
            handover leaves less than ``blend_s`` before the key frame).
        terminal: the pinned terminal solve (``None`` when :attr:`ran` is false).
        root_correction: ``(3,)`` measured minus reference key-frame root ``[dx, dy]`` (m) and
            ``dyaw`` (rad, wrapped).
        ran: whether the re-solve ran (false for :meth:`skipped`).
    """

    qpos: np.ndarray
    key_frame: int
    inserted_frames: int
    terminal: TerminalResult | None
    root_correction: np.ndarray
    ran: bool

    @classmethod
    def skipped(cls, reference_qpos: np.ndarray, key_frame: int) -> ResolveResult:
        """The record of a handover without a re-solve (``--no-resolve``): the reference unchanged."""
        return cls(np.array(reference_qpos, dtype=np.float64), int(key_frame), 0, None, np.zeros(3), False)


def resolve_from_state(
    robot: Robot,
    reference_qpos: np.ndarray,
    fps: float,
    key_frame: int,
    now_frame: float,
    measured_qpos: np.ndarray,
    targets: np.ndarray,
    params: TerminalParams | None = None,
    blend_s: float = 0.5,
    *,
    post_contact: PostContact = PostContact.CONTACT_LOCKED,
) -> ResolveResult:
    """Online terminal re-solve at the walk → stance handover (issue 11 item 5).

    1. :func:`~genhoi.optimize.solve_terminal` from the reference's key frame ``N`` with the root
       x, y and yaw replaced by the measured pelvis's and their bounds collapsed to those values
       (so they are exact in the solution); z, waist pitch and arms solved as usual, toward the
       same (un-biased) ``targets``.
    2. The reference re-blended from the current state: with ``g`` the generalised coordinates
       ``[x, y, z, roll, pitch, yaw, 29 joints]`` (ZYX Euler), ``n = now_frame``, the new key frame
       ``N' = max(N, ⌈n + blend_s·fps⌉)``, ``s = (i − n)/(N' − n)`` and
       ``α = 10s³ − 15s⁴ + 6s⁵``: frames ``i < n`` unchanged; frames ``n ≤ i ≤ N'``
       ``g_i = g_ref(τ) + (1 − α) E + α Δ`` with ``τ = τ₀ + s (N − τ₀)``, ``τ₀ = min(n, N)``,
       ``E = g_measured − g_ref(τ₀)`` and ``Δ = g_opt − g_ref(N)``; frames after ``N'`` replay
       the reference after ``N`` plus ``Δ``. The blend starts at the measured state, ends at the
       optimum at ``N'`` and is C² at both ends (``α' = α'' = 0``).
    3. With ``post_contact = CONTACT_LOCKED`` (default) the frames from ``N'`` on are then
       contact-locked (:func:`contact_locked_reference`) to the same targets.

    Args:
        robot: the model.
        reference_qpos: ``(T, 36)`` reference being tracked.
        fps: its frame rate (Hz).
        key_frame: ``N`` (0-based).
        now_frame: the reference frame the controller is at (fractional, ``0 ≤ n ≤ T−1``).
        measured_qpos: ``(36,)`` measured configuration (wxyz root quaternion).
        targets: ``(2, 4, 4)`` un-biased world palm-contact poses (the extracted contacts).
        params: :class:`TerminalParams` (default the paper's).
        blend_s: minimum blend duration (s, > 0).
        post_contact: :class:`PostContact`.

    Raises:
        ShapeError, NonFiniteError, InvalidInputError on bad input (also when the measured yaw
        lies outside ``params``' yaw bounds).
    """
    from .optimize import _params_core, _terminal_result

    fps = _check_fps(fps)
    reference = _trajectory(reference_qpos, "reference_qpos", robot.qpos_len)
    key_frame = _check_key_frame(key_frame, len(reference))
    measured = np.ascontiguousarray(measured_qpos, dtype=np.float64)
    if measured.shape != (robot.qpos_len,):
        raise ShapeError(f"measured_qpos: expected ({robot.qpos_len},), got {measured.shape}")
    qpos, new_key, inserted, terminal, correction = _core.resolve_from_state(
        robot._core,
        reference,
        key_frame,
        float(now_frame),
        measured,
        np.ascontiguousarray(targets, dtype=np.float64),
        _params_core(params),
        fps,
        float(blend_s),
        PostContact(post_contact).value,
    )
    return ResolveResult(qpos, new_key, inserted, _terminal_result(robot, terminal), np.array(correction), True)


__all__ = [
    "ContactLockSettings",
    "ContactLocked",
    "PostContact",
    "ResolveResult",
    "contact_locked_reference",
    "contact_locked_reference_with_result",
    "resolve_from_state",
]
