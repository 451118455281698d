"""Bench workers end with their parent (issue 13, defect 4): SIGTERM or SIGINT to ``genhoi bench
--workers 2`` ends the workers and cancels the queued jobs while every finished job stays cached;
after a SIGKILL of the parent the workers notice and exit.

The bench runs as a subprocess on a tiny grid. Everything is polled with generous timeouts (the
machine may be loaded); no sleep is an assertion."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

TIMEOUT_S = 900.0  # a tiny bench job takes ~30 s alone, minutes on a loaded 2-core machine


def _state(pid: int) -> str | None:
    """The /proc state letter of ``pid`` (None when gone; 'Z' for a zombie)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return text.rsplit(")", 1)[1].split()[0]


def _alive(pid: int) -> bool:
    return _state(pid) not in (None, "Z", "X")


def _descendants(root: int) -> set[int]:
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = set(), {root}
    while frontier:
        children = {pid for pid, parent in parents.items() if parent in frontier} - found
        found |= children
        frontier = children
    return {pid for pid in found if _alive(pid)}


def _wait(condition, what: str, timeout: float = TIMEOUT_S, period: float = 0.2):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(period)
    pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}")


def _start_bench(out: Path, distances: str) -> subprocess.Popen:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    command = [sys.executable, "-m", "genhoi.cli", "bench", "--objects", "cylinder", "--distances", distances,
               "--trials", "1", "--methods", "raw", "--no-table4", "--workers", "2", "--width", "160",
               "--height", "120", "--controller", "assisted", "--out", str(out)]  # fmt: skip
    return subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _workers(process: subprocess.Popen) -> set[int]:
    def two_or_more() -> set[int] | None:
        found = _descendants(process.pid)
        return found if len(found) >= 2 else None

    return _wait(two_or_more, "two worker processes")


def _cache_entries(out: Path) -> list[Path]:
    return sorted((out / "cache").glob("*.json")) if (out / "cache").is_dir() else []


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signalled_bench_ends_its_workers_and_keeps_finished_jobs(tmp_path, signum):
    process = _start_bench(tmp_path, "1.25,1.5,1.75")  # three jobs on two workers: one stays queued
    try:
        workers = _workers(process)
        _wait(lambda: _cache_entries(tmp_path), "the first finished job")
        process.send_signal(signum)
        _, stderr = process.communicate(timeout=TIMEOUT_S)
        assert process.returncode == 128 + signum, stderr
        assert "interrupted" in stderr and "Traceback" not in stderr
        _wait(lambda: not any(_alive(pid) for pid in workers), "the workers to exit", timeout=60.0)
        finished = _cache_entries(tmp_path)
        assert 1 <= len(finished) < 3, "the queued job must be cancelled, the finished ones kept"
        # each kept entry is one a rerun uses (valid, of this job and settings)
        from genhoi import bench, bench_cache

        config = bench.BenchConfig(objects=("cylinder",), distances=(1.25, 1.5, 1.75), trials=1, methods=("raw",),
                                   table4=False, workers=2, width=160, height=120, controller="assisted")  # fmt: skip
        reusable = []
        for job in bench.plan(config):
            identity = bench_cache.job_identity(job, bench._job_settings(job))
            cached = bench_cache.read_entry(bench_cache.cache_path(tmp_path / "cache", job, identity), job, identity)
            assert cached is None or isinstance(cached, list), cached
            reusable += [] if cached is None else [job]
        assert len(reusable) == len(finished)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()


def test_workers_exit_when_the_parent_is_killed(tmp_path):
    process = _start_bench(tmp_path, "1.25,1.5")
    try:
        workers = _workers(process)
        process.kill()  # SIGKILL: the parent cannot clean up
        process.communicate(timeout=60)
        _wait(lambda: not any(_alive(pid) for pid in workers), "orphaned workers to exit", timeout=120.0)
    finally:
        if process.poll() is None:
            process.kill()
        for pid in _descendants(process.pid):
            os.kill(pid, signal.SIGKILL)
