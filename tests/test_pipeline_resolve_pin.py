"""The handover re-solve's pelvis pin per task (:func:`genhoi.pipeline.controller_options`): the floor pick-up
and the carry (which starts with one) pin the key frame's pelvis over the measured feet, the lift (Tables II and IV)
keeps the standing pelvis."""

from __future__ import annotations

import pytest

from genhoi.config import RunConfig, SceneConfig, TaskName
from genhoi.pipeline import controller_options
from genhoi.tracking import get_controller
from genhoi.tracking.whole_body.resolve_pin import ResolvePin


@pytest.mark.parametrize(
    ("task", "pin"),
    [(TaskName.LIFT, ResolvePin.MEASURED_PELVIS), (TaskName.FLOOR_PICKUP, ResolvePin.FEET),
     (TaskName.CARRY, ResolvePin.FEET)],
)  # fmt: skip
def test_each_task_gets_its_pin(task, pin):
    options = controller_options(RunConfig(scene=SceneConfig(task=task)))
    assert options["resolve_pin"] is pin
    if task is not TaskName.CARRY:  # the carry runs whole_body_carry (its schedule comes from the motion)
        assert get_controller("whole_body", **options).config()["resolve_pin"] == pin.value
