"""Table IV's per-trial placement (:func:`genhoi.bench.table4_placement`): each trial's object is moved by a
seeded offset within the documented bounds, its stand follows it in the MuJoCo model, and the trials of one
Table IV job are evaluated at their own placements, the same for every method."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from genhoi import bench
from genhoi.pipeline import build_scene
from genhoi.scene import SUPPORT_BODY, build_model


def _yaw(rotation: np.ndarray) -> float:
    return float(np.degrees(np.arctan2(rotation[1, 0], rotation[0, 0])))


def test_placements_are_seeded_bounded_and_differ_between_trials():
    scene = build_scene(bench.Job("table4", "box", 1.5, 30.0, 500, ("full",), 1).run_config(distance=2.0))
    pose = scene.object_pose
    offsets = []
    for trial_seed in range(50000, 50040):
        placed, (dx, dy, yaw) = bench.table4_placement(pose, trial_seed)
        again, offset_again = bench.table4_placement(pose, trial_seed)
        np.testing.assert_array_equal(placed, again)
        assert offset_again == (dx, dy, yaw)
        assert abs(dx) <= bench.TABLE4_OFFSET_M and abs(dy) <= bench.TABLE4_OFFSET_M
        assert abs(yaw) <= bench.TABLE4_YAW_DEG
        np.testing.assert_allclose(placed[:3, 3], pose[:3, 3] + [dx, dy, 0.0], atol=1e-12)
        np.testing.assert_allclose(placed[:3, :3].T @ placed[:3, :3], np.eye(3), atol=1e-12)
        assert _yaw(placed[:3, :3]) - _yaw(pose[:3, :3]) == pytest.approx(yaw, abs=1e-9)
        offsets.append((dx, dy, yaw))
    spread = np.ptp(np.array(offsets), axis=0)  # 40 draws cover most of each range
    assert spread[0] > bench.TABLE4_OFFSET_M and spread[1] > bench.TABLE4_OFFSET_M and spread[2] > bench.TABLE4_YAW_DEG


def test_the_stand_follows_the_placed_object_in_the_model():
    scene = build_scene(bench.Job("table4", "box", 1.5, 30.0, 500, ("full",), 1).run_config(distance=2.5))
    placed, (dx, dy, _) = bench.table4_placement(scene.object_pose, 50001)
    model = build_model(replace(scene, object_pose=placed))
    original = build_model(scene)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, SUPPORT_BODY)
    np.testing.assert_allclose(model.body_pos[body][:2], original.body_pos[body][:2] + [dx, dy], atol=1e-9)


def test_a_table4_job_evaluates_each_trial_at_its_own_placement(monkeypatch):
    """The job's records carry each trial's offset (the same for raw and full), and the scene tracked is the
    moved one (the ``assisted`` aid at 160×120 keeps the four rollouts short). ``full``'s re-targeting and its
    handover re-solve get the pipeline's terminal problem, as Table II's optimization: the static-balance hinge
    with the twin's mass."""
    import genhoi.optimize as optimize
    import genhoi.pipeline as pipeline
    from genhoi.retime import RetargetTiming
    from genhoi.optimize import Balance

    tracked, retarget_params, task_params, timings = [], [], [], []
    real_track, real_retarget, real_task = pipeline.track, optimize.retarget_with_result, pipeline.tracking_task

    def recording_track(scene, trajectory, config, model, task):
        tracked.append(np.array(scene.object_pose))
        return real_track(scene, trajectory, config, model, task)

    def recording_retarget(*args, **kwargs):
        retarget_params.append(kwargs.get("params"))
        timings.append(kwargs.get("timing"))
        return real_retarget(*args, **kwargs)

    def recording_task(*args, **kwargs):
        task_params.append(kwargs.get("params"))
        return real_task(*args, **kwargs)

    monkeypatch.setattr(pipeline, "track", recording_track)
    monkeypatch.setattr(optimize, "retarget_with_result", recording_retarget)
    monkeypatch.setattr(pipeline, "tracking_task", recording_task)
    job = bench.Job("table4", "box", 1.5, 30.0, 500, ("raw", "full"), 2, (2.0,), 160, 120, controller="assisted")
    records = bench.run_job(job)
    assert len(records) == 4
    offsets = {(r["method"], r["trial"]): r["placement_offset"] for r in records}
    assert offsets[("raw", 0)] == offsets[("full", 0)] and offsets[("raw", 1)] == offsets[("full", 1)]
    assert offsets[("raw", 0)] != offsets[("raw", 1)]
    base = build_scene(job.run_config(distance=2.0)).object_pose
    for trial, pose in zip((0, 1, 0, 1), tracked):
        expected, _ = bench.table4_placement(base, job.seed * 100 + trial)
        np.testing.assert_allclose(pose, expected, atol=1e-12)
    mass = float(build_scene(job.run_config()).object.mass)
    assert len(retarget_params) == 2 and len(task_params) == 4  # one re-targeting per placement; every rollout
    assert timings == [RetargetTiming.RETIMED] * 2  # Table IV's default: the walk re-timed (issue 15 item 1)
    for params in retarget_params + task_params:
        assert params is not None and params.balance is Balance.INSIDE
        assert params.object_mass == pytest.approx(mass) and mass > 0
