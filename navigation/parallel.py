"""Running a function over many jobs on every core, in worker processes that die with the run.

:func:`run_all` is the one place the project makes worker processes. They must not outlive the
command that made them, whatever ends it:

- an exception in the caller (a job's error, Ctrl-C, SIGTERM or SIGHUP, which the CLI turns
  into exceptions in its main thread): pending jobs are cancelled, the workers are terminated
  (killed if they do not go) and joined, within a bound;
- the parent's death without unwinding (``kill -9``, the OOM killer): on Linux each worker
  asks the kernel for SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``), and checks
  that the parent it was forked from is still there, since that parent may have died before
  the request was made; elsewhere this is silently left out;
- Ctrl-C at a terminal signals the whole process group: workers ignore SIGINT, the parent
  handles it and tears them down. SIGTERM and SIGHUP end a worker as they end any process.
"""

import contextlib
import ctypes
import logging
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from navigation.errors import DatasetError

__all__ = ["run_all"]

log = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>
# the parent's share of the tear-down: terminated workers are joined for this long, then the
# ones left are killed and joined for as long again
_TEAR_DOWN_S = 2.0


def run_all(
    func: Callable[[Any], Any],
    jobs: Sequence[Any],
    workers: int | None = None,
    progress: Callable[[Iterable, int], Iterable] | None = None,
) -> list[Any]:
    """``[func(job) for job in jobs]``, on ``workers`` processes (default: every core).

    ``func`` and the jobs must be picklable (a module-level function, frozen dataclasses). An
    exception in a job stops the run and is raised here; so does any exception in the caller
    while it waits (KeyboardInterrupt, the CLI's SIGTERM). Either way the other jobs are
    cancelled and the workers terminated before it propagates (see the module docstring).
    Call it from a thread that lives until it returns (the main thread, say): on Linux a
    worker dies with the thread that started it.

    Raises:
        DatasetError: workers < 1.
    """
    if workers is None:
        workers = os.cpu_count() or 1
    if workers < 1:
        raise DatasetError(f"workers = {workers}: use at least 1")
    wrap = progress or (lambda items, total: items)
    if workers == 1 or len(jobs) == 1:
        return [func(job) for job in wrap(jobs, len(jobs))]
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=_context(),
        initializer=_start_worker,
        initargs=(os.getpid(),),
    )
    try:
        chunk = max(1, len(jobs) // (8 * workers))
        results = list(wrap(pool.map(func, jobs, chunksize=chunk), len(jobs)))
    except BaseException:
        _tear_down(pool)
        raise
    pool.shutdown(wait=True)
    return results


def _context() -> multiprocessing.context.BaseContext:
    """Forked workers on Linux, whose parent is this process (the death signal and its check
    depend on it; a fork server would be their parent instead); the platform's default
    elsewhere."""
    if sys.platform == "linux":
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context()


def _start_worker(parent_pid: int) -> None:
    """A worker's first act: ignore Ctrl-C, end on SIGTERM and SIGHUP, die with the parent.

    The signal handlers inherited from the parent are replaced: the CLI's would turn SIGTERM
    into an exception, which the pool hands back as a job's result, and the worker lives on.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
    if _die_with_parent() and os.getppid() != parent_pid:
        os._exit(1)  # the parent died before the request: nobody left to send the signal


def _die_with_parent() -> bool:
    """Ask the kernel for SIGKILL when the parent dies (Linux); whether it was granted."""
    if sys.platform != "linux":
        return False
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return False
    granted = prctl(
        ctypes.c_int(_PR_SET_PDEATHSIG),
        ctypes.c_ulong(signal.SIGKILL),
        ctypes.c_ulong(0),
        ctypes.c_ulong(0),
        ctypes.c_ulong(0),
    )
    return granted == 0


def _tear_down(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started, terminate the workers, join them within a bound (killing
    the ones that stay), without waiting for the jobs they were running."""
    # the pool has no public list of its processes before Python 3.14 (terminate_workers)
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for ending in ("terminate", "kill"):
        for p in processes:
            with contextlib.suppress(OSError, ValueError):  # gone already, or closed
                getattr(p, ending)()
        deadline = time.monotonic() + _TEAR_DOWN_S
        for p in processes:
            p.join(max(0.0, deadline - time.monotonic()))
        processes = [p for p in processes if p.exitcode is None]
        if not processes:
            return
    log.warning("worker processes %s did not end", ", ".join(str(p.pid) for p in processes))
