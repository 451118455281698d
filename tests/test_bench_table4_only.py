"""``genhoi bench --no-table2`` (Table IV alone), ``--table4-methods`` and ``--table4-timing`` (issue 15 item 1):
what the CLI hands to the bench, the jobs it plans (Table IV's seeds as in the full protocol) and the tables it
writes."""

from __future__ import annotations

import pytest

from genhoi import bench, cli
from genhoi.errors import InvalidInputError
from genhoi.retime import RetargetTiming


def test_the_cli_passes_table4_only_settings_to_the_bench(monkeypatch, tmp_path, capsys):
    seen = {}

    def fake_run_bench(config, out, progress=None):
        seen["config"] = config
        (tmp_path / "table4.md").write_text("TABLE FOUR\n")
        return {"wall_time_s": 0.0}

    monkeypatch.setattr(bench, "run_bench", fake_run_bench)
    code = cli.main(["bench", "--objects", "chair", "--no-table2", "--table4-methods", "full", "--table4-timing",
                     "blend", "--table4-trials", "2", "--out", str(tmp_path)])  # fmt: skip
    assert code == 0
    config = seen["config"]
    assert config.table2 is False and config.table4 is True
    assert config.table4_methods == ("full",) and config.table4_timing is RetargetTiming.BLEND
    assert "TABLE FOUR" in capsys.readouterr().out  # no table2.md to print
    defaults = bench.BenchConfig()
    assert defaults.table2 and defaults.table4_methods == ("raw", "full")
    assert defaults.table4_timing is RetargetTiming.RETIMED


def test_the_cli_refuses_unknown_table4_settings(capsys):
    with pytest.raises(SystemExit):
        cli.main(["bench", "--table4-methods", "no-smoothing"])
    with pytest.raises(SystemExit):
        cli.main(["bench", "--table4-timing", "warp"])
    with pytest.raises(InvalidInputError, match="table4_methods"):
        bench.BenchConfig(table4_methods=())
    with pytest.raises(ValueError, match="table4_timing"):
        bench.BenchConfig(table4_timing="warp")


def test_without_table2_only_table4_jobs_are_planned_with_the_full_protocols_seeds():
    objects = ("box", "chair", "table", "cylinder")
    only = bench.plan(bench.BenchConfig(objects=objects, table2=False, table4_methods=("full",)))
    assert [job.table for job in only] == ["table4"] * 4
    assert [job.seed for job in only] == [500, 1500, 2500, 3500]
    assert all(job.methods == ("full",) and job.timing is RetargetTiming.RETIMED for job in only)
    full = bench.plan(bench.BenchConfig(objects=objects))
    assert [job.seed for job in full if job.table == "table4"] == [500, 1500, 2500, 3500]
    assert sum(job.table == "table2" for job in full) == 4 * 5


def test_without_table2_no_table2_files_are_written(tmp_path):
    config = bench.BenchConfig(objects=("chair",), table2=False, table4_distances=(2.0,))
    record = {"table": "table4", "object": "chair", "method": "full", "distance": 2.0, "success": True, "fell": False}
    tables = bench.write_tables([record], config, tmp_path)
    assert not (tmp_path / "table2.md").exists() and (tmp_path / "table4.md").exists()
    assert tables["table2"] == []
    assert [row["2m"] for row in tables["table4"]] == ["0/0", "1/1"]
