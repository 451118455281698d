"""The stance controller's gains and weights (:class:`StanceGains`, a config type of
:class:`~.stance.StanceController`)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, fields

from ...validation import require_in_range, require_non_negative_fields, require_positive
from .grasp import GraspForceGains


class ComTarget(enum.Enum):
    """Where the stance servos the horizontal CoM of robot (+ the carried part of the object) to."""

    #: the centre of the frozen feet's contact corners
    SUPPORT_CENTRE = "support-centre"
    #: the reference's own CoM (robot; at its root placement), pulled toward the support centre until it lies
    #: :attr:`StanceGains.com_reference_margin_m` inside the feet's support polygon (:mod:`.support_polygon`)
    REFERENCE = "reference"
    #: ``REFERENCE`` when the task's planned grasp (:attr:`~.stance.StanceController.planned_grasp`, set by the
    #: caller from the contacts' normals) is a squeeze between the palms, else ``SUPPORT_CENTRE``
    REFERENCE_FOR_SQUEEZE = "reference-for-squeeze"


@dataclass(frozen=True)
class StanceGains:
    """Gains and weights of the stance QP. Task PD gains act on accelerations:
    ``a_des = kp · error + kd · (v_ref − v)`` (kp 1/s², kd 1/s; errors m or rad). Weights
    multiply squared acceleration residuals ((m/s²)⁻² or (rad/s²)⁻²).

    Attributes:
        com_kp, com_kd, com_weight: horizontal CoM over the support centre.
        pelvis_kp, pelvis_kd, pelvis_weight: pelvis orientation (3 rows).
        hand_kp, hand_kd, hand_weight: palm contact-frame position (3 rows per hand).
        hand_orientation_kp, hand_orientation_kd, hand_orientation_weight: palm orientation.
        carried_orientation_weight: palm orientation weight while the palms carry the object from
            below or hook it (support, hook modes): the palms must not tip under the load.
        balance_margin_m, balance_span_m, balance_min_hand_scale: balance first: once the
            horizontal CoM error exceeds ``balance_margin_m`` (m) the palms' task weights scale
            down linearly, to ``balance_min_hand_scale`` at ``balance_margin_m + balance_span_m``:
            a reach or a load that drags the CoM toward the support polygon's edge yields to the
            CoM task instead of tipping the robot (measured: the table at 1.5–2 m reached with the
            CoM 9 cm ahead of its target, then the feet slid as the robot tipped).
        hand_velocity_limit: cap of the palm targets' finite-difference velocity fed forward to
            the damping term (m/s; 4× this in rad/s): a jump of the targets is not a velocity.
        posture_kp, posture_kd: joint posture toward the target.
        leg_posture_weight, waist_posture_weight, arm_posture_weight: posture weights by group
            (arm weight used without hand targets).
        arm_posture_weight_with_hands: arm posture weight while hand targets are given.
        base_regularization: weight on the floating-base accelerations.
        foot_kp, foot_kd: Baumgarte correction of the frozen feet (1/s², 1/s).
        friction_margin: fraction of the model's feet–floor friction used (before the
            inscribed-pyramid factor of :func:`~.feet.inscribed_pyramid_factor`).
        min_normal_force: lower bound of every corner's normal force (N).
        force_regularization: QP weight on contact forces (1/N²).
        torque_slack_weight: QP weight on torque-limit slack (1/(N·m)²).
        grasp: the grasp normal-force regulation.
        com_target: where the CoM row servos the CoM (:class:`ComTarget`). Default ``SUPPORT_CENTRE``: the
            reference's CoM sits 7–10 cm ahead of it in the reach (its terminal problem only keeps the CoM inside
            the polygon), so the pelvis backs off 9–14 cm from the reference and the palms stop short (the table's
            palms under its near half, the box squeezed 5–7 cm behind its centre). ``REFERENCE`` (leaning back to
            the centre with the carried share of the weight) measured with ``genhoi bench --objects
            box,chair,table,cylinder --distances 1,1.25,1.5,1.75,2 --trials 3 --methods full --no-table4 --azimuths
            0,30,60,90,120,150,180``: Table II 54/60 with 3 falls (support centre: 59/60, 0 falls), the azimuth sweep
            59/84 with 4 falls (support centre 59/84, 0 falls; the box's and table's misses become lifts, the chair at
            150–180° and the cylinder at 2 m and 150–180° lose theirs). Default ``REFERENCE_FOR_SQUEEZE`` (with the
            reach's :class:`~.body_clearance.BodyClearance` and ``com_reference_margin_m`` 0.075): a squeeze must
            close at the object's centre or the object tips between the palms, so those palms get the lean; hook and
            support grasps keep the support centre. Measured (same commands, BodyClearance on): ``REFERENCE`` at
            0.075 m the sweep 82/84 (support centre 79/84), Table II 58/60 (support centre 59/60; chair 1.0 m and
            1.75 m 2/3 each), 0 falls in each; at 0.06 m the sweep 76/84 with 2 falls; ``REFERENCE_FOR_SQUEEZE`` at
            0.075 m the sweep 82/84 (box 20/21: 150° 2/3; chair 20/21: 0° 2/3; table and cylinder 21/21), Table II
            59/60 (table 1.75 m 2/3), 0 falls.
        com_reference_margin_m: ``REFERENCE``: how far inside the support polygon's edges the target stays (m).
    """

    com_kp: float = 40.0
    com_kd: float = 12.0
    com_weight: float = 100.0
    pelvis_kp: float = 100.0
    pelvis_kd: float = 20.0
    pelvis_weight: float = 20.0
    hand_kp: float = 100.0
    hand_kd: float = 20.0
    hand_weight: float = 30.0
    hand_orientation_kp: float = 60.0
    hand_orientation_kd: float = 15.0
    hand_orientation_weight: float = 3.0
    hand_velocity_limit: float = 0.5
    carried_orientation_weight: float = 30.0
    balance_margin_m: float = 0.04
    balance_span_m: float = 0.04
    balance_min_hand_scale: float = 0.05
    posture_kp: float = 100.0
    posture_kd: float = 20.0
    leg_posture_weight: float = 0.1
    waist_posture_weight: float = 3.0
    arm_posture_weight: float = 3.0
    arm_posture_weight_with_hands: float = 0.02
    base_regularization: float = 1e-4
    foot_kp: float = 100.0
    foot_kd: float = 20.0
    friction_margin: float = 0.8
    min_normal_force: float = 1.0
    force_regularization: float = 1e-5
    torque_slack_weight: float = 1e3
    grasp: GraspForceGains = field(default_factory=GraspForceGains)
    com_target: ComTarget = ComTarget.REFERENCE_FOR_SQUEEZE
    com_reference_margin_m: float = 0.075

    def __post_init__(self) -> None:
        if isinstance(self.grasp, dict):  # from a plain-value configuration (dataclasses.asdict)
            object.__setattr__(self, "grasp", GraspForceGains(**self.grasp))
        object.__setattr__(self, "com_target", ComTarget(self.com_target))
        require_non_negative_fields(
            self, (item.name for item in fields(self) if item.name not in ("grasp", "com_target"))
        )
        require_positive("friction_margin", self.friction_margin)
        require_in_range("friction_margin", self.friction_margin, 0.0, 1.0)


__all__ = ["ComTarget", "StanceGains"]
