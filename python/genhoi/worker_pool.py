"""Local worker processes that end with their parent (``genhoi bench --workers N``).

- The parent turns SIGTERM and SIGINT into :class:`~genhoi.errors.Interrupted` while jobs run
  (:func:`signals_raise`); :func:`run_in_pool` then cancels the queued jobs and terminates the
  workers, so nothing keeps computing work that would be thrown away. Jobs that finished before
  the signal have already been handed to ``finished`` (the bench caches them): a signal that lands
  while ``finished`` runs is held until it returns (:func:`signals_deferred`), so a job whose
  result is in hand is never lost half-way through its cache write.
- Each worker ignores SIGINT (the parent decides), asks Linux to send it SIGTERM when its parent
  dies (``PR_SET_PDEATHSIG``), and runs a watchdog thread that exits the process when the parent
  is gone (re-parented or no longer alive) — this also covers a SIGKILLed parent and platforms
  without ``prctl``.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from typing import Any, TypeVar

from .errors import Interrupted

#: How often a worker checks that its parent is alive (s).
WATCHDOG_PERIOD_S = 0.25
#: Exit status of a worker that found its parent gone.
ORPHAN_EXIT_STATUS = 3
_PR_SET_PDEATHSIG = 1

Item = TypeVar("Item")


def _parent_alive(parent_pid: int, original_ppid: int) -> bool:
    if os.getppid() != original_ppid:
        return False
    try:
        os.kill(parent_pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, owned by someone else (cannot happen for our parent, but be safe)
        return True
    return True


def _watch_parent(parent_pid: int, original_ppid: int) -> None:
    while _parent_alive(parent_pid, original_ppid):
        time.sleep(WATCHDOG_PERIOD_S)
    os._exit(ORPHAN_EXIT_STATUS)


def worker_initializer(parent_pid: int) -> None:
    """Run in every worker at start: see the module docstring."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the watchdog still runs
            pass
    original_ppid = os.getppid()
    if not _parent_alive(parent_pid, original_ppid):  # the parent died before prctl took effect
        os._exit(ORPHAN_EXIT_STATUS)
    threading.Thread(target=_watch_parent, args=(parent_pid, original_ppid), name="genhoi-parent-watchdog",
                     daemon=True).start()  # fmt: skip


class _Signals:
    """State of :func:`signals_raise` and :func:`signals_deferred` (signal handlers run in the main
    thread only)."""

    #: open :func:`signals_deferred` blocks
    depth = 0
    #: the first signal that arrived while deferred (``None``: none)
    pending: int | None = None
    #: an :class:`Interrupted` was raised: a repeated signal (a second Ctrl-C) is then ignored
    stopping = False


@contextmanager
def signals_raise() -> Iterator[None]:
    """Within the block, SIGTERM and SIGINT raise :class:`Interrupted` in the main thread (no-op
    elsewhere); the previous handlers are restored afterwards. Inside :func:`signals_deferred` the
    signal is held and raised when that block ends. Only the first signal raises: one repeated while
    the block cleans up (ends the workers) is ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        if _Signals.stopping:
            return
        if _Signals.depth:
            if _Signals.pending is None:
                _Signals.pending = signum
            return
        _Signals.stopping = True
        raise Interrupted(signum)

    _Signals.stopping, _Signals.pending = False, None
    previous = {number: signal.signal(number, handler) for number in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for number, old in previous.items():
            signal.signal(number, old)
        _Signals.stopping, _Signals.pending = False, None


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Within the block (a critical section such as writing a finished job's cache entry), a SIGTERM
    or SIGINT handled by :func:`signals_raise` does not interrupt: the first one is raised as
    :class:`Interrupted` when the outermost deferred block ends (unless the block raised already)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _Signals.depth += 1
    try:
        yield
    finally:
        _Signals.depth -= 1
        signum = _Signals.pending if _Signals.depth == 0 else None
        if signum is not None:
            _Signals.pending = None
    if signum is not None:
        _Signals.stopping = True
        raise Interrupted(signum)


def terminate(pool: ProcessPoolExecutor, grace_s: float = 5.0) -> None:
    """Cancels the queued jobs of ``pool`` and ends its workers (SIGTERM, then SIGKILL after ``grace_s``), and
    returns once the pool's manager thread has finished with them.

    That wait matters for a clean exit: the manager thread notices the ended workers and closes the pool's pipes;
    one still doing so when the interpreter exits races ``concurrent.futures``' exit hook (``OSError: Bad file
    descriptor`` printed as "Exception ignored in threading._shutdown"). Meanwhile a copy of the call queue's read
    end is held open: the manager sends each worker it still counts alive a stop message, and with every reader
    gone that write fails with a broken pipe whose traceback the queue's feeder thread prints."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    reader = getattr(getattr(pool, "_call_queue", None), "_reader", None)
    held = os.dup(reader.fileno()) if reader is not None and not reader.closed else None
    try:
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()  # no-op for one already reaped
        deadline = time.monotonic() + grace_s
        if manager is not None:
            manager.join(grace_s)  # it reaps the workers (a second waitpid here would race it)
        for process in processes:
            process.join(max(deadline - time.monotonic(), 0.0))
            if process.is_alive():
                process.kill()
                process.join(1.0)
        if manager is not None:
            manager.join(1.0)
    finally:
        if held is not None:
            os.close(held)


def run_in_pool(function: Callable[[Item], Any], items: Iterable[Item], workers: int,
                finished: Callable[[Item, Any], None]) -> None:  # fmt: skip
    """Runs ``function(item)`` on ``workers`` processes, calling ``finished(item, result)`` in the
    parent as each completes (a signal waits for ``finished`` to return). SIGTERM/SIGINT raise
    :class:`Interrupted` after the workers were ended; a failing job ends the others too and re-raises
    its error."""
    pool = ProcessPoolExecutor(max_workers=workers, initializer=worker_initializer, initargs=(os.getpid(),))
    with signals_raise():
        try:
            futures: dict[Future, Item] = {pool.submit(function, item): item for item in items}
            for future in as_completed(futures):
                result = future.result()
                with signals_deferred():
                    finished(futures[future], result)
        except BaseException:
            with signals_deferred():  # a signal now (after a job's error) waits until the workers are ended
                terminate(pool)
            raise
    pool.shutdown(wait=True)


__all__ = ["WATCHDOG_PERIOD_S", "run_in_pool", "signals_deferred", "signals_raise", "terminate", "worker_initializer"]
