"""Grasp normal-force regulation and the hand–object contact-force read-back (issue 11 item 4).

Once both palms touch the held object, the stance QP (:mod:`.stance`) no longer servos their
positions along the contacts' inward normals; instead the robot must *produce* hand forces: the
object's expected reaction on each hand enters the QP's dynamics as an external wrench
``J_handᵀ f_hand``. This module sizes those forces:

- **normal (squeeze)**: each hand presses along its inward unit normal ``n`` (world, pointing from
  the palm into the object) with ``N_des = safety · m g / (2 μ)`` (both hands share the weight
  through friction), at least ``min_normal_n``, corrected by an integral of the error between
  ``N_des`` and the normal force read back from MuJoCo (what a wrist force sensor would see), and
  clipped to ``[min_normal_n, max_normal_n]`` so the object is never crushed;
- **tangential (weight share)**: with :attr:`GraspState.weight_share` given (the fraction of the
  object's weight the hands carry, e.g. 1 once it is lifted), each hand carries
  ``weight_share · m g / 2`` (the object pulls the hand down); without it, the tangential part of
  the measured contact force on the hand (low-pass filtered, capped at the object's weight):
  while the object rests on its support this is ~0, once lifted it converges to the hand's
  share of ``m g``. The model-based share acts at once (no sag while the measured load builds up).
  Either is capped at what friction can carry at the commanded squeeze, ``μ N / safety``.
- **torsion** (with the palms' torsional friction ``μ_t``, :class:`GraspForceRegulator`): palms that
  grip beside the centre of mass (the box at azimuth 150°: 4–5 cm behind it) must also hold the
  weight's moment about the line through the contacts, by torsional friction about their normals:
  ``N_des = safety · √((m g / (2 μ))² + (τ / μ_t)²)`` (MuJoCo's elliptic condim-4 cone), ``τ`` each
  palm's half of that moment (:func:`squeeze_torsion`), which is also fed forward on the palms (times
  the palm's measured share of the weight) so that the wrists hold it instead of yielding with it.

Forces are newtons, world frame; the force *on the hand* (by the object) is what enters the
dynamics: ``f_hand = −N n + f_tangential``. The tangential part is fixed; the squeeze ``N`` is a
QP variable (:class:`HandForcePlan`; one magnitude for both palms, the object's internal force)
pulled to its target and bounded below by what friction needs to carry the tangential load, so
that where the 5 N·m wrists or 25 N·m shoulders cannot give the full squeeze the QP lowers it
(down to the no-slip bound) instead of exceeding a torque limit. A contact that flickers open
keeps its squeeze for :attr:`GraspForceGains.contact_hold_s` (:meth:`GraspForceRegulator.hold`).

That is the :attr:`GraspMode.SQUEEZE` of palms on opposing side faces. Palms *under* a surface
(:attr:`GraspMode.SUPPORT`, e.g. both palms up under a table top) or a palm hooked under an edge
against another on a side face (:attr:`GraspMode.HOOK`, the chair) carry the weight through their
normal forces, which a shared squeeze cannot size: there each hand's force on the object comes
from the static equilibrium of the object (force *and* moment about its centre of mass, the
measured palm contact points, :func:`~.load_share.share_load`), each inside its friction cone with
the safety factor; its normal part is that hand's own QP variable along its own inward normal
(target + the integral of its own measured-force error), its tangential part a known force. The
carried share ramps from 0 to 1 over :attr:`GraspForceGains.support_onset_s` once both palms
touch. A palm meant to hook (inward normal between :data:`LIFTING_NORMAL_Z` and
:data:`SUPPORT_NORMAL_Z` upward) carries only once its measured contact normal is at least
:data:`HOOK_UNDER_NORMAL_Z` upward, i.e. it is under its edge: pressing the edge's side face or its
lower corner it carries nothing (:attr:`GraspForceRegulator.carrying` false; the contact lock then
withholds the lift); once it has carried the full share under its edge it keeps carrying down to
:data:`HOOK_RELEASE_NORMAL_Z` (the held object rolling tilts the measured normal).
:func:`classify_grasp` picks the mode from the contacts' inward normals (not from object names).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, fields

import mujoco
import numpy as np

from ...errors import InvalidInputError, ShapeError
from ...validation import (
    require_at_most,
    require_in_range,
    require_non_negative,
    require_non_negative_fields,
    require_positive,
)
from .load_share import residual_moment, share_load

GRAVITY = 9.81
#: an inward normal whose upward component is at least this carries weight from below (sin 17°)
LIFTING_NORMAL_Z = 0.3
#: both inward normals at least this upward (cos 30°): palms under a surface
SUPPORT_NORMAL_Z = 0.866
#: a measured contact normal further than this (cos 60°) from the task's nominal normal is not
#: the face the palm is meant to press (an edge or a corner touched on the way): ignored
MEASURED_NORMAL_COS = 0.5
#: a hooking palm is under its edge (carries) once its measured contact normal is at least this
#: upward (cos 60°): a touch of the edge's side face or its lower corner (measured 0.0–0.42 upward)
#: carries nothing by its normal force
HOOK_UNDER_NORMAL_Z = 0.5
#: ... and, once it has carried the object's full share under its edge (the weight taken over
#: :attr:`GraspForceGains.support_onset_s`), stays under while its measured normal still lifts (at least
#: this upward, :data:`LIFTING_NORMAL_Z`): the held object rolling a few degrees tilts the contact
#: normal (the chair at azimuth 0°: the hook's normal went from 0.55 to 0.48 upward 1.4 s into the lift; the
#: single threshold then withdrew the hook's load and the chair dropped after 0.91 s lifted)
HOOK_RELEASE_NORMAL_Z = LIFTING_NORMAL_Z
#: support and hook modes: the internal force between the palms is searched up to this multiple
#: of the carried load (plus the least normal forces): no squeeze far beyond what the weight needs
MAX_INTERNAL_PER_LOAD = 1.5
#: side palms squeeze when cos(angle between n_left and −n_right) is above this
OPPOSING_NORMALS_COS = 0.5


class GraspMode(enum.Enum):
    """How the two palms hold the object (module docstring)."""

    SQUEEZE = "squeeze"  #: palms on opposing side faces: one shared squeeze, weight by friction
    SUPPORT = "support"  #: both palms under a downward-facing surface, lifting from below
    HOOK = "hook"  #: at least one palm under an edge or surface, the other anywhere: mixed


def unit_inward_normals(inward_normals: np.ndarray) -> np.ndarray:
    """``inward_normals (2, 3)`` scaled to unit length: :class:`ShapeError` for another shape,
    :class:`InvalidInputError` for a non-finite or zero vector."""
    normals = np.asarray(inward_normals, dtype=float)
    if normals.shape != (2, 3):
        raise ShapeError(f"inward_normals: expected shape (2, 3), got {normals.shape}")
    norms = np.linalg.norm(normals, axis=1)
    if not np.all(np.isfinite(norms)) or np.any(norms < 1e-9):
        raise InvalidInputError("inward_normals: must be finite non-zero vectors")
    return normals / norms[:, None]


def classify_grasp(inward_normals: np.ndarray) -> GraspMode | None:
    """The :class:`GraspMode` of ``inward_normals (2, 3)`` (world or object frame with z up; unit
    vectors from each palm into the object, [left, right]); ``None`` when the palms neither
    oppose nor lift (nothing to regulate: the position servo alone)."""
    normals = unit_inward_normals(inward_normals)
    upward = normals[:, 2]
    if np.all(upward >= SUPPORT_NORMAL_Z):
        return GraspMode.SUPPORT
    if np.any(upward >= LIFTING_NORMAL_Z):
        return GraspMode.HOOK
    if normals[0] @ normals[1] <= -OPPOSING_NORMALS_COS:
        return GraspMode.SQUEEZE
    return None


@dataclass
class GraspState:
    """What the stance controller knows of the held object once the hands reach it.

    Attributes:
        object_body: MuJoCo body id of the object.
        mass_kg: object mass (kg), known from the task (the object's digital twin).
        friction: hand–object friction coefficient assumed for sizing the squeeze (-).
        inward_normals: ``(2, 3)`` world unit vectors, [left, right], from each palm into the object.
        touching: ``(2,)`` bool, whether each hand touches the object (e.g. from
            :func:`read_hand_contacts`).
        weight_share: fraction in [0, 1] of the object's weight the hands carry (split equally
            when squeezing), or ``None`` to estimate it from the measured contact forces (squeeze)
            or ramp it in over :attr:`GraspForceGains.support_onset_s` (support, hook).
        mode: how the palms hold the object (:func:`classify_grasp`).
        reading: this physics step's :func:`read_hand_contacts` for ``object_body`` when the caller
            already took it (the stance controller then does not read the contacts again), else
            ``None``.
    """

    object_body: int
    mass_kg: float
    friction: float
    inward_normals: np.ndarray
    touching: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=bool))
    weight_share: float | None = None
    mode: GraspMode = GraspMode.SQUEEZE
    reading: HandContactReading | None = None

    def __post_init__(self) -> None:
        self.mode = GraspMode(self.mode)
        if self.weight_share is not None:
            require_in_range("weight_share", self.weight_share, 0.0, 1.0)
        require_non_negative("mass_kg", self.mass_kg)
        require_positive("friction", self.friction)
        self.inward_normals = unit_inward_normals(self.inward_normals)
        touching = np.asarray(self.touching, dtype=bool)
        if touching.shape != (2,):
            raise ShapeError(f"touching: expected shape (2,), got {touching.shape}")
        self.touching = touching


@dataclass(frozen=True)
class GraspForceGains:
    """Normal-force regulation.

    Attributes:
        safety_factor: multiplies the friction-limited minimum ``m g / (2 μ)`` (-).
        min_normal_n: lower bound of the commanded normal force per hand (N).
        max_normal_n: upper bound (crush limit) of the commanded normal force per hand (N).
        integral_gain: integral gain on the normal-force error (1/s: N of correction per N·s of error).
        integral_limit_n: bound of the integral correction (N).
        onset_s: ramp of the commanded force after a hand first touches (s).
        tangential_filter_s: time constant of the low-pass filter on the measured tangential force (s).
        normal_weight: QP weight pulling each squeeze to its target (1/N²); the torque slack's
            weight is much larger, so a torque limit lowers the squeeze first.
        slip_margin: the squeeze's lower bound is this multiple of the no-slip force
            ``|f_tangential| / μ`` (-): how far the QP may lower it for the torque limits.
        contact_hold_s: a hand that stops touching (or a grasp that disappears) keeps squeezing
            for this long (s): a contact flickering open for a step or two during a lift does not
            drop the squeeze and restart its onset ramp.
        support_onset_s: support and hook modes: the carried share of the weight ramps from 0 to 1
            over this time once both palms touch (s).
    """

    safety_factor: float = 1.5
    min_normal_n: float = 8.0
    max_normal_n: float = 120.0
    integral_gain: float = 2.0
    integral_limit_n: float = 20.0
    onset_s: float = 0.03
    tangential_filter_s: float = 0.05
    normal_weight: float = 10.0
    contact_hold_s: float = 0.1
    slip_margin: float = 1.5
    support_onset_s: float = 0.3

    def __post_init__(self) -> None:
        require_non_negative_fields(self, (item.name for item in fields(self)))
        require_at_most("min_normal_n", self.min_normal_n, "max_normal_n", self.max_normal_n)


@dataclass(frozen=True)
class HandContactReading:
    """Hand–object contact forces read back from MuJoCo (``mj_contactForce``).

    Attributes:
        touching: ``(2,)`` bool, [left, right] hand has at least one contact with the object.
        force_on_hand: ``(2, 3)`` total force the object exerts on each hand (N, world).
        count: ``(2,)`` number of contacts per hand.
        inward_normal: ``(2, 3)`` unit contact normal from each palm into the object, averaged
            over that hand's contacts weighted by their normal forces (world; zeros without
            contact): which face the palm actually presses, as a tactile sensor would report.
    """

    touching: np.ndarray
    force_on_hand: np.ndarray
    count: np.ndarray
    inward_normal: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))


def read_hand_contacts(
    model: mujoco.MjModel, data: mujoco.MjData, hand_bodies: np.ndarray, object_body: int
) -> HandContactReading:
    """Sums, per hand body, the contact forces between that body and ``object_body`` in the
    current ``data`` (after ``mj_forward``/``mj_step``): what a wrist force sensor would measure."""
    touching = np.zeros(2, dtype=bool)
    force = np.zeros((2, 3))
    count = np.zeros(2, dtype=int)
    ncon = data.ncon
    if ncon == 0 or object_body < 0:
        return HandContactReading(touching, force, count)
    contacts = data.contact
    bodies = model.geom_bodyid[contacts.geom[:ncon]]
    object_first = bodies[:, 0] == object_body
    other = np.where(object_first, bodies[:, 1], bodies[:, 0])
    involved = object_first | (bodies[:, 1] == object_body)
    hits = np.flatnonzero(involved & ((other == hand_bodies[0]) | (other == hand_bodies[1])))
    if len(hits) == 0:
        return HandContactReading(touching, force, count)
    frames = contacts.frame[hits].reshape(-1, 3, 3)  # rows: normal (geom1 → geom2), tangents
    local = np.zeros(6)
    normal = np.zeros((2, 3))
    for row, contact in enumerate(hits):
        mujoco.mj_contactForce(model, data, int(contact), local)
        on_second = local[:3] @ frames[row]  # force of geom1 on geom2, world
        side = 0 if other[contact] == hand_bodies[0] else 1
        # the hand is geom2 when the object is geom1
        force[side] += on_second if object_first[contact] else -on_second
        # the frame's normal points from geom1 to geom2: into the object when the hand is geom1
        normal[side] += max(float(local[0]), 1e-6) * (-frames[row, 0] if object_first[contact] else frames[row, 0])
        count[side] += 1
    touching = count > 0
    lengths = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.where(lengths > 0, normal / np.maximum(lengths, 1e-12), 0.0)
    return HandContactReading(touching, force, count, normal)


def squeeze_torsion(points: np.ndarray, center: np.ndarray, weight_n: float) -> np.ndarray:
    """``(3,)`` the moment (N·m, world) the object exerts on *each* palm of a squeeze carrying its whole
    weight ``weight_n`` (N) by friction: half the weight's moment about the line through the palm contact
    points ``points (2, 3)`` (m, world), the object's centre of mass at ``center (3,)`` (m, world). Point
    forces at the contacts cannot balance it (their moment about that line is zero); the palms' contact
    patches must, by torsional friction about their normals (the line's direction). Zero with the centre
    on the line; a centre ``d`` beside it horizontally gives ``weight_n · d / 2``, along the line."""
    axis = np.asarray(points[1], float) - np.asarray(points[0], float)
    length = float(np.linalg.norm(axis))
    if length < 1e-9:
        return np.zeros(3)
    unit = axis / length
    weight_moment = np.cross(np.asarray(center, float) - np.asarray(points[0], float), [0.0, 0.0, -weight_n])
    return 0.5 * float(weight_moment @ unit) * unit


@dataclass(frozen=True)
class HandForcePlan:
    """This step's hand forces for the QP (N, world; index 0 = left hand).

    Attributes:
        tangential: ``(2, 3)`` fixed tangential force of the object on each hand (the weight share).
        normal_target: ``(2,)`` squeeze each hand should produce along its inward normal.
        normal_low, normal_high: ``(2,)`` the squeeze's bounds: the QP may lower it toward
            ``normal_low`` (what friction needs to carry ``tangential``, no margin) only where the
            torque limits require; both 0 for a hand that does not touch.
        moment: ``(2, 3)`` fixed moment of the object on each palm (N·m, world; support and hook
            modes: the share of the moment about the contacts' line that point forces cannot make; a squeeze
            with :attr:`GraspForceRegulator.torsional_friction_m`: the weight's moment about that line,
            :func:`squeeze_torsion`, times the palm's measured share of the weight).
    """

    tangential: np.ndarray
    normal_target: np.ndarray
    normal_low: np.ndarray
    normal_high: np.ndarray
    moment: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))

    @staticmethod
    def none() -> HandForcePlan:
        zero = np.zeros(2)
        return HandForcePlan(np.zeros((2, 3)), zero, zero, zero)


class GraspForceRegulator:
    """Per-hand squeeze and weight share (see the module docstring); state: the integral of the
    normal-force error (desired − measured squeeze), the filtered tangential force, the time since
    touch and the squeeze the QP applied last (:meth:`applied`, for diagnostics)."""

    def __init__(self, gains: GraspForceGains = GraspForceGains(), torsional_friction_m: float | None = None):
        """``torsional_friction_m``: the palms' torsional friction coefficient (m; MuJoCo's condim-4
        ``friction[1]`` of the hand collision geoms, the G1's 0.05): with it (and the contact points and
        the object's centre given to :meth:`update`) a squeeze is also sized for the weight's moment about
        the line through the palm contacts and that moment is fed forward on the palms
        (:func:`squeeze_torsion`); ``None``: the weight by friction alone."""
        if torsional_friction_m is not None:
            require_positive("torsional_friction_m", torsional_friction_m)
        self.gains = gains
        self.torsional_friction_m = torsional_friction_m
        self.reset()

    def reset(self) -> None:
        self._held: GraspState | None = None
        self._since_touch = np.full(2, np.inf)
        self._integral = np.zeros(2)
        self._tangential = np.zeros((2, 3))
        self._touch_time = np.zeros(2)
        self._applied = np.zeros(2)
        self._carried_time = 0.0
        self._normals = np.zeros((2, 3))
        self._load_filtered = 0.0
        #: support and hook modes: the inward normals (world) the hand forces act along this step
        self.normals = np.zeros((2, 3))
        #: support and hook modes: both palms carry this step (touch the faces they are meant to)
        self.carrying = False
        #: support and hook modes: hooking palms that touch with their last measured contact normal not
        #: under their edge (its side face or lower corner); the contact lock slides them down
        self.beside_edge = np.zeros(2, dtype=bool)
        #: hooking palms last measured under their edge (the nominal normal, i.e. under, until measured)
        self._under = np.ones(2, dtype=bool)
        #: hooking palms measured under their edge while the palms carried the object's full share: they
        #: stay under down to :data:`HOOK_RELEASE_NORMAL_Z`
        self._under_carried = np.zeros(2, dtype=bool)
        #: last squeeze target per hand (N)
        self.normal_command = np.zeros(2)
        #: last measured normal force per hand along the inward normal (N)
        self.normal_measured = np.zeros(2)

    def desired_normal(self, grasp: GraspState, torsion_nm: float = 0.0) -> float:
        """``max(min_normal_n, safety · √((m g / (2 μ))² + (τ / μ_t)²))`` clipped to ``max_normal_n`` (N):
        each palm's share of the weight and, with :attr:`torsional_friction_m` ``μ_t``, its share ``τ``
        (``torsion_nm``, N·m) of the weight's moment about the line through the contacts inside MuJoCo's
        elliptic condim-4 friction cone ``(f_t / μ)² + (τ / μ_t)² ≤ N²``."""
        gains = self.gains
        sliding = grasp.mass_kg * GRAVITY / (2.0 * grasp.friction)
        twisting = 0.0 if self.torsional_friction_m is None else torsion_nm / self.torsional_friction_m
        needed = gains.safety_factor * math.hypot(sliding, twisting)
        return min(max(needed, gains.min_normal_n), gains.max_normal_n)

    def hold(self, grasp: GraspState | None, dt: float) -> GraspState | None:
        """The grasp to act on this step: ``grasp`` with each hand's ``touching`` kept true for
        :attr:`GraspForceGains.contact_hold_s` after its last reported touch; the last grasp while
        ``grasp`` is ``None`` within that time; ``None`` after it."""
        hold = self.gains.contact_hold_s
        if grasp is not None:
            self._since_touch = np.where(grasp.touching, 0.0, self._since_touch + dt)
            self._held = grasp
        else:
            self._since_touch = self._since_touch + dt
        if self._held is None:
            return None
        touching = self._since_touch <= hold
        if grasp is None and not touching.any():
            self._held = None
            return None
        base = grasp if grasp is not None else self._held
        if np.array_equal(touching, base.touching):
            return base
        return GraspState(
            base.object_body, base.mass_kg, base.friction, base.inward_normals, touching, base.weight_share, base.mode
        )

    def applied(self, normal: np.ndarray) -> None:
        """Reports the squeeze ``(2,)`` (N) the QP chose this step."""
        self._applied = np.asarray(normal, dtype=float).copy()

    def update(
        self,
        grasp: GraspState | None,
        reading: HandContactReading,
        dt: float,
        points: np.ndarray | None = None,
        center: np.ndarray | None = None,
    ) -> HandForcePlan:
        """The hand forces of this step: nothing for a hand that does not touch (or without a grasp).

        ``points (2, 3)`` (the palms' contact points) and ``center (3,)`` (the object's centre of
        mass), m, world, are needed by the support and hook modes."""
        gains = self.gains
        if grasp is None:
            held, since = self._held, self._since_touch
            self.reset()
            self._held, self._since_touch = held, since
            return HandForcePlan.none()
        if grasp.mode is not GraspMode.SQUEEZE:
            if points is None or center is None:
                raise InvalidInputError("points, center: needed by the support and hook grasp modes")
            return self._update_carried(grasp, reading, dt, np.asarray(points, float), np.asarray(center, float))
        weight = grasp.mass_kg * GRAVITY
        torque = np.zeros(3)  # the weight's moment about the contacts' line, per palm (N·m, world)
        if self.torsional_friction_m is not None and points is not None and center is not None:
            torque = squeeze_torsion(np.asarray(points, float), np.asarray(center, float), weight)
        torsion = math.sqrt(float(torque @ torque))
        desired = self.desired_normal(grasp, torsion)
        blend = 1.0 if gains.tangential_filter_s <= 0 else min(1.0, dt / gains.tangential_filter_s)
        target, low, high = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
        tangential_out, moment = np.zeros((2, 3)), np.zeros((2, 3))
        # per hand in Python floats (two 3-vectors: numpy's per-call cost would dominate)
        normals, forces = grasp.inward_normals.tolist(), reading.force_on_hand.tolist()
        for side, touching in enumerate(grasp.touching.tolist()):
            normal, measured = normals[side], forces[side]
            along = measured[0] * normal[0] + measured[1] * normal[1] + measured[2] * normal[2]
            # the object pushes the hand back along −n: the squeeze is −f·n
            squeeze = max(0.0, -along)
            self.normal_measured[side] = squeeze
            if not touching:
                self._integral[side] = 0.0
                self._tangential[side] = 0.0
                self._touch_time[side] = 0.0
                self._applied[side] = 0.0
                self.normal_command[side] = 0.0
                continue
            touch_time = float(self._touch_time[side]) + dt
            self._touch_time[side] = touch_time
            onset = 1.0 if gains.onset_s <= 0 else min(1.0, touch_time / gains.onset_s)
            integral = float(self._integral[side])
            if touch_time > gains.onset_s:
                error = desired - squeeze
                bound = gains.integral_limit_n
                value = integral + gains.integral_gain * error * dt
                integral = min(max(value, -bound), bound)
                self._integral[side] = integral
            command = min(max(desired + integral, gains.min_normal_n), gains.max_normal_n) * onset
            self.normal_command[side] = command
            if grasp.weight_share is not None:
                tangential = [0.0, 0.0, -0.5 * grasp.weight_share * weight]
            else:
                last = self._tangential[side].tolist()
                tangential = [value + blend * ((f - along * n) - value) for value, f, n in zip(last, measured, normal)]
            # never more tangential load than friction can carry at the commanded squeeze
            cap = min(weight, grasp.friction * command / max(gains.safety_factor, 1.0))
            x, y, z = tangential
            magnitude = math.sqrt(x * x + y * y + z * z)
            if magnitude > cap:
                scale = cap / magnitude
                tangential = [value * scale for value in tangential]
                magnitude = cap
            self._tangential[side] = tangential
            tangential_out[side] = tangential
            # the palm's torsion grows with the weight it carries (the measured share: nothing while the
            # object rests on its support)
            share = min(1.0, magnitude / (0.5 * weight)) if weight > 0 else 0.0
            twist = share * torsion
            moment[side] = share * torque
            no_slip = magnitude / grasp.friction
            if self.torsional_friction_m is not None:
                no_slip = math.hypot(no_slip, twist / self.torsional_friction_m)
            target[side] = command
            high[side] = max(command, gains.max_normal_n * onset)
            low[side] = min(command, max(gains.min_normal_n * onset, gains.slip_margin * no_slip))
        return HandForcePlan(tangential_out, np.array(target), np.array(low), np.array(high), moment)

    def _update_carried(
        self, grasp: GraspState, reading: HandContactReading, dt: float, points: np.ndarray, center: np.ndarray
    ) -> HandForcePlan:
        """Support and hook modes: each hand's force from the object's equilibrium (module docstring)."""
        gains = self.gains
        # a palm carries only where it presses the face it is meant to (its measured contact
        # normal near the nominal one): a palm on the wrong face (the top of a table it should be
        # under, the side of an edge) gets no load feed-forward, which would only throw the arm
        agreeing = np.einsum("ij,ij->i", reading.inward_normal, grasp.inward_normals) >= MEASURED_NORMAL_COS
        # a palm meant to hook under an edge carries only once it is under it (its measured normal
        # lifts): on the edge's side face its normal force is horizontal and friction alone would
        # drag it up over the edge as the lift starts
        hooking = (grasp.inward_normals[:, 2] >= LIFTING_NORMAL_Z) & (grasp.inward_normals[:, 2] < SUPPORT_NORMAL_Z)
        measured_any = reading.inward_normal.any(axis=1)
        # (between readings, e.g. a contact flickering open, the last reading holds); a palm that has
        # carried the full share under its edge keeps it down to the release threshold (hysteresis)
        threshold = np.where(self._under_carried, HOOK_RELEASE_NORMAL_Z, HOOK_UNDER_NORMAL_Z)
        self._under = np.where(measured_any, reading.inward_normal[:, 2] >= threshold, self._under)
        under = self._under
        full_share = gains.support_onset_s <= 0 or self._carried_time >= gains.support_onset_s
        self._under_carried = under & (self._under_carried | (measured_any & full_share))
        agreeing &= ~hooking | under
        hooking_not_under = hooking & ~under
        self.beside_edge = hooking_not_under & grasp.touching
        touching = grasp.touching & (agreeing | (~measured_any & ~hooking_not_under))
        both = bool(touching.all())
        self.carrying = both
        # each palm's force acts along the normal of the face it actually presses (the task's
        # nominal normal until it is measured): a palm meant to hook under an edge that lands on
        # the edge's side face must not push along the hook's diagonal, which slides it over
        blend = 1.0 if gains.tangential_filter_s <= 0 else min(1.0, dt / gains.tangential_filter_s)
        for side in range(2):
            measured = reading.inward_normal[side]
            if not touching[side] or not self._normals[side].any():
                self._normals[side] = grasp.inward_normals[side]
            if not touching[side] or not measured.any():
                continue
            if float(measured @ grasp.inward_normals[side]) < MEASURED_NORMAL_COS:
                continue  # a glancing touch of another face (an edge, a corner): keep the estimate
            value = self._normals[side] + blend * (measured - self._normals[side])
            self._normals[side] = value / max(float(np.linalg.norm(value)), 1e-9)
        normals = self._normals.copy()
        self.normals = normals
        self._carried_time = self._carried_time + dt if both else 0.0
        if grasp.weight_share is not None:
            share = grasp.weight_share
        elif gains.support_onset_s <= 0:
            share = 1.0
        else:
            share = min(1.0, self._carried_time / gains.support_onset_s)
        onset = np.zeros(2)
        forces = np.zeros((2, 3))
        moment = np.zeros((2, 3))
        for side in range(2):
            self.normal_measured[side] = max(0.0, -float(reading.force_on_hand[side] @ normals[side]))
            if touching[side]:
                self._touch_time[side] += dt
                onset[side] = 1.0 if gains.onset_s <= 0 else min(1.0, self._touch_time[side] / gains.onset_s)
            else:
                self._touch_time[side] = 0.0
        # the object's weight, not the robot, sets what the palms carry: where the wrists read
        # more upward force on the object than the model's share (the lift's acceleration, a
        # heavier or off-centre object) the load follows the low-passed reading (by at most
        # integral_limit_n more), so the palms do not sag under an uncompensated load; less (the
        # object still partly on its support) keeps the share. Only the vertical total is fed
        # back: the internal force between the palms is the robot's own and must not run away.
        carried_measured = -float(reading.force_on_hand[:, 2].sum()) if both else 0.0
        self._load_filtered += blend * (carried_measured - self._load_filtered)
        if both:
            usable = grasp.friction / max(gains.safety_factor, 1.0)
            model_load = share * grasp.mass_kg * GRAVITY
            load_z = max(model_load, min(self._load_filtered, model_load + gains.integral_limit_n))
            load = np.array([0.0, 0.0, load_z])
            limit = MAX_INTERNAL_PER_LOAD * load_z + 2.0 * gains.min_normal_n
            forces = share_load(points, normals, center, load, usable, gains.min_normal_n, limit)
            moment[:] = -0.5 * residual_moment(points, forces, center)  # on each palm, by the object
        target, low, high = np.zeros(2), np.zeros(2), np.zeros(2)
        tangential_out = np.zeros((2, 3))
        for side in range(2):
            if not touching[side]:
                self.normal_command[side] = 0.0
                continue
            normal = normals[side]
            desired = max(float(forces[side] @ normal), gains.min_normal_n)
            command = min(max(desired, gains.min_normal_n), gains.max_normal_n) * onset[side]
            tangential = forces[side] - (forces[side] @ normal) * normal
            tangential_out[side] = -tangential  # the object's reaction on the hand
            magnitude = math.sqrt(float(tangential @ tangential))
            self.normal_command[side] = command
            target[side] = command
            high[side] = max(command, gains.max_normal_n * onset[side])
            low[side] = min(
                command, max(gains.min_normal_n * onset[side], gains.slip_margin * magnitude / grasp.friction)
            )
        return HandForcePlan(tangential_out, target, low, high, moment)


__all__ = [
    "GRAVITY",
    "classify_grasp",
    "GraspForceGains",
    "GraspForceRegulator",
    "GraspMode",
    "GraspState",
    "HandContactReading",
    "HandForcePlan",
    "read_hand_contacts",
    "squeeze_torsion",
]
