"""The bench cache (issue 13, defects 2 and 3): keyed by everything that defines a job, every
entry validated on resume; a stale or corrupt entry is reported and recomputed, never trusted.

The job function is replaced by a recorder that returns well-formed records (what the real one
returns is covered by test_pipeline's tiny-grid bench); the tests check which jobs run again."""

from __future__ import annotations

import json
from dataclasses import asdict

import pytest
from genhoi import bench, bench_cache


def _records(job: bench.Job) -> list[dict]:
    distances = job.eval_distances if job.table == "table4" else (job.distance,)
    records = []
    for distance in distances:
        for method in job.methods:
            for trial in range(job.trials):
                records.append(asdict(bench.TrialRecord(
                    job.table, job.object_name, float(distance), method, trial, job.seed * 100 + trial,
                    method == "full", 1.5 if method == "full" else 0.0, 0.05, False, 0.01, job.azimuth,
                    job.distance, {"video": 0.1}, None, job.controller)))  # fmt: skip
    return records


@pytest.fixture
def ran(monkeypatch):
    calls: list[bench.Job] = []

    def fake_run_job(job):
        calls.append(job)
        return _records(job)

    monkeypatch.setattr(bench, "run_job", fake_run_job)
    monkeypatch.setattr(bench, "write_tables", lambda records, config, out: {"records": records})
    return calls


def _config(**changes) -> bench.BenchConfig:
    settings = dict(objects=("cylinder",), distances=(1.5,), trials=1, methods=("full",), table4=False, workers=1,
                    width=160, height=120)  # fmt: skip
    settings.update(changes)
    return bench.BenchConfig(**settings)


def _results(out) -> list[dict]:
    return json.loads((out / "results.json").read_text())


def test_a_job_with_other_settings_is_recomputed(tmp_path, ran):
    bench.run_bench(_config(trials=1, methods=("full",)), tmp_path)
    assert len(ran) == 1
    messages = []
    bench.run_bench(_config(trials=2, methods=("full", "raw")), tmp_path, progress=messages.append)
    assert len(ran) == 2 and ran[-1].trials == 2 and ran[-1].methods == ("full", "raw")
    assert messages[0].startswith("1 jobs (0 cached)")
    records = _results(tmp_path)
    assert sorted((r["method"], r["trial"]) for r in records) == [("full", 0), ("full", 1), ("raw", 0), ("raw", 1)]
    # and the first settings are still cached beside them: no recomputation
    bench.run_bench(_config(trials=1, methods=("full",)), tmp_path)
    assert len(ran) == 2


@pytest.mark.parametrize(
    "changes",
    [
        dict(seed=1),
        dict(width=200),
        dict(height=100),
        dict(root_path="offset"),
        dict(azimuth=45.0),
        dict(distances=(1.25,)),
        dict(objects=("box",)),
        dict(controller="assisted"),
        dict(resolve="off"),
    ],
    ids=["seed", "width", "height", "root_path", "azimuth", "distance", "object", "controller", "resolve"],
)
def test_every_setting_is_part_of_the_key(tmp_path, ran, changes):
    bench.run_bench(_config(), tmp_path)
    bench.run_bench(_config(**changes), tmp_path)
    assert len(ran) == 2
    bench.run_bench(_config(**changes), tmp_path)
    assert len(ran) == 2  # the new settings' entry is reused


def test_the_genhoi_version_is_part_of_the_key(tmp_path, ran, monkeypatch):
    import genhoi

    bench.run_bench(_config(), tmp_path)
    monkeypatch.setattr(genhoi, "__version__", genhoi.__version__ + ".post1")
    bench.run_bench(_config(), tmp_path)
    assert len(ran) == 2


def test_table4_evaluation_distances_are_part_of_the_key(tmp_path, ran):
    bench.run_bench(_config(table4=True, table4_distances=(2.0,), table4_trials=1), tmp_path)
    bench.run_bench(_config(table4=True, table4_distances=(2.0, 2.5), table4_trials=1), tmp_path)
    table4 = [job for job in ran if job.table == "table4"]
    assert [job.eval_distances for job in table4] == [(2.0,), (2.0, 2.5)]
    assert len([r for r in _results(tmp_path) if r["table"] == "table4"]) == 2 * 2  # raw, full × 2 distances


def _corrupt(tmp_path, content: str | bytes) -> None:
    (entry,) = (tmp_path / "cache").glob("*.json")
    if isinstance(content, bytes):
        entry.write_bytes(content)
    else:
        entry.write_text(content)


def _truncated(tmp_path) -> bytes:
    (entry,) = (tmp_path / "cache").glob("*.json")
    return entry.read_bytes()[:100]


@pytest.mark.parametrize("kind", ["truncated", "empty", "foreign record", "empty list", "empty object", "binary",
                                  "bare list", "wrong labels", "bad types", "missing record"])  # fmt: skip
def test_a_corrupt_entry_is_reported_and_recomputed(tmp_path, ran, kind):
    config = _config(trials=2)
    bench.run_bench(config, tmp_path)
    (entry,) = (tmp_path / "cache").glob("*.json")
    good = json.loads(entry.read_text())
    if kind == "truncated":
        _corrupt(tmp_path, _truncated(tmp_path))
    elif kind == "empty":
        _corrupt(tmp_path, "")
    elif kind == "foreign record":
        _corrupt(tmp_path, json.dumps({**good, "records": [{"foo": 1}, {"foo": 2}]}))
    elif kind == "empty list":
        _corrupt(tmp_path, "[]")
    elif kind == "empty object":
        _corrupt(tmp_path, "{}")
    elif kind == "binary":
        _corrupt(tmp_path, b"\xff\xfe\x00garbage")
    elif kind == "bare list":  # the old layout: the records alone
        _corrupt(tmp_path, json.dumps(good["records"]))
    elif kind == "wrong labels":
        records = [{**r, "object": "box"} for r in good["records"]]
        _corrupt(tmp_path, json.dumps({**good, "records": records}))
    elif kind == "bad types":
        records = [{**r, "success": "yes"} for r in good["records"]]
        _corrupt(tmp_path, json.dumps({**good, "records": records}))
    elif kind == "missing record":
        _corrupt(tmp_path, json.dumps({**good, "records": good["records"][:1]}))
    messages = []
    bench.run_bench(config, tmp_path, progress=messages.append)
    assert len(ran) == 2, "the corrupt entry must be recomputed"
    assert any("recomputing" in m for m in messages), messages
    records = _results(tmp_path)
    assert sorted(r["trial"] for r in records) == [0, 1]  # no finished trial missing
    # the rewritten entry is valid again
    bench.run_bench(config, tmp_path)
    assert len(ran) == 2


def test_record_validation_against_the_trial_record_fields():
    job = bench.Job("table2", "cylinder", 1.5, 30.0, 3, ("full",), 1)
    (record,) = _records(job)
    assert bench_cache.record_problem(record, job) is None
    assert "missing" in bench_cache.record_problem({k: v for k, v in record.items() if k != "fell"}, job)
    assert "trial" in bench_cache.record_problem({**record, "trial": 5}, job)
    assert "method" in bench_cache.record_problem({**record, "method": "raw"}, job)
    assert "lift_duration_s" in bench_cache.record_problem({**record, "lift_duration_s": float("nan")}, job)


def test_a_changed_run_configuration_default_is_part_of_the_key(tmp_path, ran, monkeypatch):
    """A default that shapes the records but is no bench option (here the terminal problem's waist bound) must not
    be answered from an entry computed with the old default."""
    from dataclasses import replace

    from genhoi.optimize import PIPELINE_TERMINAL_PARAMS

    bench.run_bench(_config(), tmp_path)
    original = bench.Job.run_config

    def changed(self, distance=None, seed=None):
        config = original(self, distance, seed)
        return replace(config, optimization=PIPELINE_TERMINAL_PARAMS.replace(waist_pitch_min=0.1))

    monkeypatch.setattr(bench.Job, "run_config", changed)
    bench.run_bench(_config(), tmp_path)
    assert len(ran) == 2
    bench.run_bench(_config(), tmp_path)
    assert len(ran) == 2  # the new default's entry is reused
