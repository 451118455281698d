"""genhoi.validation: each check accepts what it names and raises the typed error naming the argument."""

import math

import numpy as np
import pytest

from genhoi.errors import InvalidInputError, NonFiniteError, ShapeError
from genhoi.extraction.config import ExtractionConfig
from genhoi.sim.motion import MonocularErrorModel
from genhoi.tracking.assisted import RootSpringGains
from genhoi.tracking.task import TrackingTask
from genhoi.tracking.whole_body.carry import CarryingWholeBodyController
from genhoi.tracking.whole_body.carry_schedule import CarrySchedule
from genhoi.tracking.whole_body.reach_pacing import ReachPacing
from genhoi.tracking.whole_body.handover import HandoverGains
from genhoi.tracking.whole_body.stance_gains import StanceGains
from genhoi.tracking.whole_body.walk import WalkGains
from genhoi.validation import (
    require_finite_array,
    require_at_most,
    require_band,
    require_in_range,
    require_less,
    require_non_negative,
    require_non_negative_array,
    require_non_negative_fields,
    require_optional_non_negative,
    require_positive,
    require_positive_fields,
)


@pytest.mark.parametrize("value", [1e-300, 2, np.float32(0.5), np.array(3.0)])
def test_positive_accepts_positive_numbers(value):
    assert require_positive("x", value) == float(value)


@pytest.mark.parametrize("value", [0, -1.0, math.nan, math.inf, True, "3", None, np.array([1.0])])
def test_positive_refuses_the_rest_naming_the_argument(value):
    with pytest.raises(InvalidInputError, match=r"^speed: must be positive"):
        require_positive("speed", value)


def test_non_negative_and_range_bounds_are_inclusive():
    assert require_non_negative("x", 0.0) == 0.0
    assert require_optional_non_negative("x", None) is None
    assert require_in_range("x", 1.0, 0.0, 1.0) == 1.0
    for check, value in ((require_non_negative, -1e-12), (require_non_negative, math.nan)):
        with pytest.raises(InvalidInputError, match="^x:"):
            check("x", value)
    with pytest.raises(InvalidInputError, match=r"^x: must be in \[0.0, 1.0\]"):
        require_in_range("x", 1.5, 0.0, 1.0)


def test_order_checks_name_both_arguments():
    require_less("low", 1.0, "high", 1.5)
    require_at_most("low", 1.0, "high", 1.0)
    with pytest.raises(InvalidInputError, match="^low, high: need low < high, got 1.0, 1.0"):
        require_less("low", 1.0, "high", 1.0)
    with pytest.raises(InvalidInputError, match="^low, high: need low <= high"):
        require_at_most("low", 2.0, "high", 1.0)
    with pytest.raises(InvalidInputError, match="^low, high:"):
        require_less("low", math.nan, "high", 1.0)
    require_band("low", 0.0, "high", 1e-9)
    with pytest.raises(InvalidInputError, match="^low: must be ≥ 0"):
        require_band("low", -1.0, "high", 1.0)
    with pytest.raises(InvalidInputError, match="^low, high:"):
        require_band("low", 1.0, "high", 0.5)


def test_arrays_are_checked_for_shape_and_finiteness():
    np.testing.assert_array_equal(require_finite_array("a", [[1, 2, 3]], (1, 3)), [[1.0, 2.0, 3.0]])
    with pytest.raises(ShapeError, match="^a: expected shape"):
        require_finite_array("a", [1.0, 2.0], (3,))
    with pytest.raises(NonFiniteError, match="^a:"):
        require_finite_array("a", [1.0, math.inf])
    with pytest.raises(InvalidInputError, match="^gains:"):
        require_non_negative_array("gains", [1.0, -0.1])


def test_fields_name_the_first_bad_field():
    class Owner:
        a = 1.0
        b = -2.0

    with pytest.raises(InvalidInputError, match="^b: must be ≥ 0, got -2.0"):
        require_non_negative_fields(Owner(), ("a", "b"))
    with pytest.raises(InvalidInputError, match="^b: must be positive, got -2.0"):
        require_positive_fields(Owner(), ("a", "b"))


def test_config_types_use_the_checks():
    with pytest.raises(InvalidInputError, match="^joint_jitter_std:"):
        MonocularErrorModel(joint_jitter_std=-0.1)
    with pytest.raises(InvalidInputError, match="^orientation_damping:"):
        RootSpringGains(orientation_damping=math.nan)
    with pytest.raises(InvalidInputError, match="^depth_sigma_m:"):
        ExtractionConfig(depth_sigma_m=0.0)
    with pytest.raises(InvalidInputError, match="^robot_margin_px:"):
        ExtractionConfig(robot_margin_px=-1)


@pytest.mark.parametrize(
    ("make", "argument"),
    [
        (lambda: WalkGains(full_rate_error_m=-0.01), "full_rate_error_m"),
        (lambda: WalkGains(full_rate_error_m=0.3, stop_error_m=0.2), "full_rate_error_m, stop_error_m"),
        (lambda: WalkGains(braking_m_s2=0.0), "braking_m_s2"),
        (lambda: ReachPacing(min_rate=0.0), "min_rate"),
        (lambda: ReachPacing(min_rate=1.01), "min_rate"),
        (lambda: HandoverGains(min_foot_load_fraction=0.5), "min_foot_load_fraction"),
        (lambda: HandoverGains(settle_s=-0.1), "settle_s"),
        (lambda: HandoverGains(timeout_s=math.nan), "timeout_s"),
        (lambda: StanceGains(hand_kp=-1.0), "hand_kp"),
        (lambda: StanceGains(friction_margin=0.0), "friction_margin"),
        (lambda: StanceGains(friction_margin=1.2), "friction_margin"),
        (lambda: CarrySchedule(-1.0, 2.0, 3.0), "carry_start_s"),
        (lambda: CarrySchedule(1.0, 3.0, 2.0), "put_down_s, release_s"),
        (lambda: CarryingWholeBodyController(ramp_s=0.0), "ramp_s"),
        (lambda: CarryingWholeBodyController(release_hold_s=-0.1), "release_hold_s"),
        (lambda: CarryingWholeBodyController(pick_up_reach_deadband_m=-0.01), "pick_up_reach_deadband_m"),
        (lambda: TrackingTask(0, np.full((2, 4, 4), math.nan), 1.0, 0.5), "contact_targets"),
        (lambda: TrackingTask(0, np.zeros((2, 4, 4)), -1.0, 0.5), "object_mass_kg"),
    ],
)
def test_whole_body_configs_name_the_bad_argument(make, argument):
    with pytest.raises(InvalidInputError, match=f"^{argument}:"):
        make()
