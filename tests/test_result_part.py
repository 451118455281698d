"""genhoi.result_part.returning_part: the short form of a ``*_with_result`` function."""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np
import pytest

import genhoi
from genhoi.errors import InvalidInputError
from genhoi.optimize import contact_locked_reference, contact_locked_reference_with_result
from genhoi.result_part import returning_part


@dataclass
class _Pair:
    total: float
    count: int


def _summed(values: list[float], *, scale: float = 1.0) -> _Pair:
    """Full form."""
    if scale <= 0:
        raise InvalidInputError(f"scale: must be positive, got {scale}")
    return _Pair(scale * sum(values), len(values))


def test_calls_through_and_keeps_parameters_and_checks():
    total = returning_part(_summed, lambda pair: pair.total, name="total", returns="float", doc="The total.")
    assert total([1.0, 2.0, 4.0], scale=0.5) == 3.5
    assert total([]) == 0.0
    with pytest.raises(InvalidInputError, match="scale"):
        total([1.0], scale=0.0)
    with pytest.raises(TypeError):
        total([1.0], 2.0)  # scale is keyword-only, as on the full form
    full = inspect.signature(_summed)
    short = inspect.signature(total)
    assert list(short.parameters.values()) == list(full.parameters.values())
    assert short.return_annotation == "float"
    assert (total.__name__, total.__qualname__, total.__doc__) == ("total", "total", "The total.")
    assert total.__module__ == _summed.__module__


def test_public_short_forms_match_their_full_forms():
    signature = inspect.signature(genhoi.retarget)
    assert list(signature.parameters) == list(inspect.signature(genhoi.retarget_with_result).parameters)
    assert signature.return_annotation == "Trajectory"
    assert genhoi.retarget.__name__ == "retarget" and "Re-optimises" in (genhoi.retarget.__doc__ or "")
    robot = genhoi.Robot.g1()
    qpos = np.tile(robot.default_qpos(), (40, 1))
    targets = robot.hand_poses(qpos[10])
    targets[0, 1, 3] += 0.1  # the palms 0.2 m farther apart: the lock has work to do
    targets[1, 1, 3] -= 0.1
    full = contact_locked_reference_with_result(robot, qpos, 30.0, 10, targets)
    np.testing.assert_array_equal(contact_locked_reference(robot, qpos, 30.0, 10, targets), full.qpos)
