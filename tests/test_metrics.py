"""Metrics against hand-computed synthetic rollouts."""

from __future__ import annotations

import numpy as np
import pytest

from genhoi import metrics
from genhoi.errors import ShapeError
from genhoi.metrics import PointFrame
from genhoi.tracking import Rollout
from genhoi.tracking.reference import yaw_quat

HZ = 100.0


def synthetic(lift_height: np.ndarray, contact: np.ndarray | None = None, support: float = 0.7) -> Rollout:
    """A rollout with the object's lowest point at ``support + lift_height`` (m) at 100 Hz."""
    count = len(lift_height)
    qpos = np.zeros((count, 36))
    qpos[:, 3] = 1.0
    qpos[:, 2] = 0.79
    object_pose = np.zeros((count, 7))
    object_pose[:, 3] = 1.0
    object_pose[:, 2] = support + 0.2 + lift_height
    if contact is None:
        contact = np.ones((count, 2), dtype=bool)
    return Rollout(
        times=np.arange(count) / HZ,
        qpos=qpos,
        reference_qpos=qpos.copy(),
        object_pose=object_pose,
        object_lowest_height=support + lift_height,
        hand_positions=np.zeros((count, 2, 3)),
        hand_object_contact=contact,
        hand_object_force=contact.astype(float) * 10.0,
        object_support_height=support,
    )


def test_success_needs_one_continuous_second_above_three_centimetres():
    # lifted 5 cm for records 100..200 inclusive: exactly 1.00 s
    height = np.zeros(400)
    height[100:201] = 0.05
    rollout = synthetic(height)
    assert metrics.lift_duration(rollout) == pytest.approx(1.0)
    assert metrics.is_success(rollout)
    # one record short: 0.99 s
    height[200] = 0.0
    assert not metrics.is_success(synthetic(height))
    # two 0.6 s intervals do not add up
    height = np.zeros(400)
    height[50:111] = 0.05
    height[200:261] = 0.05
    rollout = synthetic(height)
    assert [i.duration_s for i in metrics.lifted_intervals(rollout)] == pytest.approx([0.6, 0.6])
    assert not metrics.is_success(rollout)
    # 2.9 cm is not lifted
    assert metrics.lift_duration(synthetic(np.full(300, 0.029))) == 0.0
    assert metrics.lift_duration(synthetic(np.full(300, 0.031))) == pytest.approx(2.99)


def test_drop_counts_lifts_that_end_without_hand_contact():
    height = np.zeros(300)
    height[50:150] = 0.1
    contact = np.ones((300, 2), dtype=bool)
    assert metrics.object_drops(synthetic(height, contact)) == 0  # set down while held
    contact[140:] = False  # hands opened while lifted
    assert metrics.object_drops(synthetic(height, contact)) == 1
    height[200:] = 0.1  # lifted until the end: not a drop
    assert metrics.object_drops(synthetic(height, contact)) == 1


def test_hand_contact_error_world_and_object_frames():
    rollout = synthetic(np.zeros(100))
    rollout.hand_positions[50] = [[0.4, 0.2, 0.9], [0.4, -0.2, 0.9]]
    points = np.array([[0.4, 0.17, 0.9], [0.44, -0.2, 0.87]])  # 0.03 + 0.05 away
    assert metrics.hand_contact_error(rollout, points, 0.5) == pytest.approx(0.08)
    assert metrics.hand_contact_error(rollout, points, 0.504) == pytest.approx(0.08)  # nearest record
    # object frame: object at (1, 0, 0.9) yawed 90°, local point (0.2, 0, 0) → world (1, 0.2, 0.9)
    rollout.object_pose[50] = [1.0, 0.0, 0.9, *yaw_quat(np.pi / 2)]
    rollout.hand_positions[50] = [[1.0, 0.25, 0.9], [1.0, -0.2, 0.9]]
    local = np.array([[0.2, 0.0, 0.0], [-0.2, 0.0, 0.0]])
    assert metrics.hand_contact_error(rollout, local, 0.5, PointFrame.OBJECT) == pytest.approx(0.05)
    with pytest.raises(ShapeError):
        metrics.hand_contact_error(rollout, np.zeros(3), 0.5)


def test_root_tracking_error_statistics():
    rollout = synthetic(np.zeros(4))
    rollout.qpos[:, :3] += np.array([[0.0, 0.0, 0.0], [0.3, 0.4, 0.0], [0.0, 0.0, 0.1], [0.06, 0.08, 0.0]])
    error = metrics.root_tracking_error(rollout)
    assert error.horizontal_max_m == pytest.approx(0.5)
    assert error.horizontal_mean_m == pytest.approx((0.5 + 0.1) / 4)
    assert error.mean_m == pytest.approx((0.5 + 0.1 + 0.1) / 4)
    assert error.final_horizontal_m == pytest.approx(0.1)


def test_evaluate_collects_everything():
    height = np.zeros(300)
    height[20:200] = 0.06
    contact = np.zeros((300, 2), dtype=bool)
    contact[10:] = True
    rollout = synthetic(height, contact)
    rollout.hand_positions[10] = [[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]]
    evaluation = metrics.evaluate(rollout, contact_points=np.zeros((2, 3)))
    assert evaluation.success and evaluation.lift_duration_s == pytest.approx(1.79)
    assert evaluation.contact_time_s == pytest.approx(0.1)
    assert evaluation.hand_contact_error_m == pytest.approx(0.2)
    assert evaluation.max_lift_height_m == pytest.approx(0.06)
    assert not evaluation.fell and evaluation.object_drops == 0
    assert evaluation.to_dict()["root"]["max_m"] == 0.0


def test_centroid_measure_counts_an_object_tipped_up_on_one_side():
    # the lowest point stays on the support (a table tipped up by its near edge) while the
    # centroid rises 5 cm for 1.5 s
    rollout = synthetic(np.zeros(300))
    rollout.object_pose[100:251, 2] += 0.05
    assert not metrics.is_success(rollout)
    assert metrics.is_success(rollout, measure=metrics.LiftMeasure.CENTROID)
    evaluation = metrics.evaluate(rollout, measure=metrics.LiftMeasure.CENTROID)
    assert evaluation.lift_duration_s == pytest.approx(1.5) and evaluation.max_lift_height_m == pytest.approx(0.05)


def test_a_fall_is_a_failure_even_after_a_lift():
    lift = np.concatenate([np.zeros(50), np.full(200, 0.1)])  # 2 s lifted 10 cm
    rollout = synthetic(lift)
    assert metrics.evaluate(rollout).success
    rollout.fell, rollout.fall_time = True, 2.4
    evaluation = metrics.evaluate(rollout)
    assert evaluation.lift_duration_s >= 1.0 and evaluation.fell and not evaluation.success
