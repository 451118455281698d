"""``genhoi bench --tasks`` (issue 14): one video per task and seed through the whole pipeline, and the per-task
table of successes, falls and drops. The planning and the table are checked on hand-built records (the real job
function is covered by the tiny-grid bench of test_pipeline and by the floor-pickup rollout of test_floor_pickup)."""

from __future__ import annotations

from dataclasses import asdict

import pytest
from genhoi import bench
from genhoi.cli import _name_list, build_parser
from genhoi.config import TaskName
from genhoi.errors import InvalidInputError


def test_tasks_plan_one_full_job_per_task_and_seed_instead_of_the_tables():
    config = bench.BenchConfig(tasks=("lift", "floor-pickup"), task_seeds=3, seed=5, task_object_yaw_deg=30.0)
    jobs = bench.plan(config)
    assert [(job.task, job.seed) for job in jobs] == [
        (TaskName.LIFT, 5), (TaskName.LIFT, 6), (TaskName.LIFT, 7),
        (TaskName.FLOOR_PICKUP, 5), (TaskName.FLOOR_PICKUP, 6), (TaskName.FLOOR_PICKUP, 7),
    ]  # fmt: skip
    assert all(job.table == "tasks" and job.methods == ("full",) and job.trials == 1 for job in jobs)
    assert len({job.key for job in jobs}) == len(jobs)  # distinct cache entries
    scene = jobs[3].run_config().scene
    assert scene.task is TaskName.FLOOR_PICKUP and scene.object_yaw_deg == 30.0 and scene.distance == 1.8
    assert not any(job.table == "tasks" for job in bench.plan(bench.BenchConfig(objects=("box",), table4=False)))


def _record(task: str, seed: int, success: bool, fell: bool = False, drops: int = 0, error: str | None = None):
    record = bench.TrialRecord("tasks", "box", 1.8, "full", 0, seed, success, 2.0 if success else 0.3, 0.05, fell,
                               0.01, 30.0, 1.8, {}, error, "whole_body", object_drops=drops, task=task)  # fmt: skip
    return asdict(record)


def test_the_task_table_counts_successes_falls_and_drops_per_task():
    records = [
        _record("lift", 0, True), _record("lift", 1, False, fell=True), _record("lift", 2, True, drops=1),
        _record("floor-pickup", 0, True), _record("floor-pickup", 1, False, error="ExtractionError: no contact"),
    ]  # fmt: skip
    rows = bench.task_table(records, (TaskName.LIFT, TaskName.FLOOR_PICKUP))
    assert rows[0] == {"task": "lift", "success": "2/3", "falls": 1, "drops": 1, "not_run": 0,
                       "mean_lift_s": round((2.0 + 0.3 + 2.0) / 3, 2)}  # fmt: skip
    assert rows[1] == {"task": "floor-pickup", "success": "1/2", "falls": 0, "drops": 0, "not_run": 1,
                       "mean_lift_s": round((2.0 + 0.3) / 2, 2)}  # fmt: skip


def test_tasks_table_is_written(tmp_path):
    config = bench.BenchConfig(tasks=("floor-pickup",), task_seeds=2)
    result = bench.write_tables([_record("floor-pickup", 0, True), _record("floor-pickup", 1, True)], config,
                                tmp_path)  # fmt: skip
    assert result["tasks"][0]["success"] == "2/2"
    text = (tmp_path / "tasks.md").read_text()
    assert "| floor-pickup | 2/2 | 0 | 0 | 0 |" in text
    assert (tmp_path / "tasks.csv").read_text().splitlines()[0] == "task,success,falls,drops,not_run,mean_lift_s"


def test_bad_task_settings_are_refused():
    with pytest.raises(InvalidInputError, match="tasks"):
        bench.BenchConfig(tasks=("carry-on",))
    with pytest.raises(InvalidInputError, match="task_seeds"):
        bench.BenchConfig(tasks=("lift",), task_seeds=0)
    with pytest.raises(InvalidInputError, match="task_distance"):
        bench.BenchConfig(tasks=("lift",), task_distance=-1.0)


def test_the_cli_reads_the_task_options():
    args = build_parser().parse_args(["bench", "--tasks", "lift,floor-pickup", "--task-seeds", "4",
                                      "--task-object-yaw", "30", "--out", "unused"])  # fmt: skip
    assert args.tasks == ("lift", "floor-pickup") and args.task_seeds == 4 and args.task_object_yaw == 30.0
    with pytest.raises(Exception):
        _name_list(("lift",))("carry-on")
