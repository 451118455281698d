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
import threading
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


def _cache_files(out: Path) -> list[Path]:
    return sorted((out / "cache").iterdir()) if (out / "cache").is_dir() else []


def _cache_entries(out: Path) -> list[Path]:
    """The finished entries (not the ``.<name>.<random>.json`` temporary file of one being written)."""
    return [path for path in _cache_files(out) if path.suffix == ".json" and not path.name.startswith(".")]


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
        assert _cache_files(tmp_path) == finished, "no temporary file is left behind"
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


def _signal_self(signum: int) -> None:
    """Sends ``signum`` to this process and waits until its Python handler has run (or been deferred)."""
    os.kill(os.getpid(), signum)
    for _ in range(100):  # the handler runs between bytecodes of the main thread; give it a few
        time.sleep(0.001)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_while_a_finished_job_is_handed_over_waits_for_it(tmp_path, signum):
    """The race behind the flaky subprocess test: a signal landing in ``finished`` (the bench writing a job's cache
    entry) used to abort that write, losing the finished job (and, between ``mkstemp`` and its ``try``, leaving the
    temporary file). Now ``finished`` completes, the entry is whole, and the signal stops the pool right after."""
    from genhoi.errors import Interrupted
    from genhoi.io import atomic_write
    from genhoi.worker_pool import run_in_pool

    handed: list[int] = []

    def finished(item: int, result: int) -> None:
        _signal_self(signum)  # mid-way: before the entry is written
        atomic_write(tmp_path / f"{item}.json", lambda tmp: tmp.write_text(str(result)))
        _signal_self(signum)  # a repeated signal (a second Ctrl-C) changes nothing
        handed.append(item)

    before = {number: signal.getsignal(number) for number in (signal.SIGTERM, signal.SIGINT)}
    with pytest.raises(Interrupted) as caught:
        run_in_pool(abs, [-1, -2, -3, -4], 1, finished)
    assert caught.value.signal_number == signum
    assert len(handed) == 1, "the first finished item is handed over whole, then the pool stops"
    assert [path.name for path in tmp_path.iterdir()] == [f"{handed[0]}.json"]  # no temporary file left
    assert (tmp_path / f"{handed[0]}.json").read_text() == str(abs(handed[0]))
    assert {number: signal.getsignal(number) for number in before} == before
    # the pool is wound down before the error propagates: its manager thread, still closing the pool's pipes at
    # interpreter exit, raced concurrent.futures' exit hook ("Exception ignored ... Bad file descriptor")
    from concurrent.futures.process import _ExecutorManagerThread

    assert not [thread for thread in threading.enumerate() if isinstance(thread, _ExecutorManagerThread)]


def test_signals_deferred_raises_the_first_held_signal_once_at_its_end():
    from genhoi.errors import Interrupted
    from genhoi.worker_pool import signals_deferred, signals_raise

    steps = []
    with signals_raise():
        with pytest.raises(Interrupted) as caught:
            with signals_deferred():
                with signals_deferred():  # nested: held until the outermost block ends
                    _signal_self(signal.SIGINT)
                    steps.append("inner")
                _signal_self(signal.SIGTERM)
                steps.append("outer")
        assert caught.value.signal_number == signal.SIGINT and steps == ["inner", "outer"]
        _signal_self(signal.SIGTERM)  # one stop per block: a later signal is ignored
    with signals_raise():  # a new block raises again
        with pytest.raises(Interrupted):
            _signal_self(signal.SIGTERM)
    with signals_raise():
        with pytest.raises(ValueError):  # the block's own error wins; the held signal is dropped with it
            with signals_deferred():
                _signal_self(signal.SIGTERM)
                raise ValueError("own error")
        steps.append("after")  # not raised later ...
        with pytest.raises(Interrupted):  # ... but a new signal stops the block
            _signal_self(signal.SIGINT)
    assert steps[-1] == "after"
