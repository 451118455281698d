"""The options of the carry's put-down (:mod:`.carry`, moved here from it): which point of the reference is placed
onto the robot's (:class:`PutDownAnchor`), whether the stance QP keeps its palm tasks (:class:`StancePalms`) and who
drives the arms (:class:`ArmControl`); the measurements behind their defaults are in
:class:`~.carry.CarryingWholeBodyController`'s attributes."""

from __future__ import annotations

import enum


class PutDownAnchor(enum.Enum):
    """Which point of the reference is moved onto the robot's for the put-down (:func:`~.carry._placed_at`)."""

    PELVIS = "pelvis"  #: the root (the robot's pelvis sways over its feet as it stops)
    FEET = "feet"  #: the midpoint of the two feet bodies (where the stance's support is)


class StancePalms(enum.Enum):
    """Whether the put-down's stance QP keeps its palm tasks when the carry's arm controller drives the arms
    (``put_down_arms`` = :attr:`ArmControl.CARRY_ARMS`)."""

    #: the palm tasks stay in the QP: the arms' torques it plans are replaced by the arm controller's, so the
    #: palm errors it sees persist and it moves the palms through the waist and the legs (measured with a box
    #: turned 30°: the waist yaw ran to −40° and the roll to −30° as the robot bent down, the box turned 40° in the
    #: palms and fell on its side)
    TRACK = "track"
    #: none: the QP tracks the posture, the balance and the grasp forces; the palms are the arm controller's
    #: (measured: the straight carry's robot fell in 2 of 10 seeds standing up after the release)
    OFF = "off"
    #: none until the reference's touch-down (the palms hold the object: the arm controller's), the palm tasks back
    #: from then on (the palms let go and the robot stands up)
    AFTER_TOUCH_DOWN = "after-touch-down"


class ArmControl(enum.Enum):
    """Who drives the arms during the put-down."""

    STANCE = "stance"  #: the stance QP (palm tasks in its inverse dynamics)
    CARRY_ARMS = "carry-arms"  #: the carry's torque-level arm controller, toward the stance's palm targets


__all__ = ["ArmControl", "PutDownAnchor", "StancePalms"]
