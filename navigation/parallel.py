"""Running a function over many jobs: on every core, in worker processes that die with the run,
or on a Dask cluster's workers.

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

Given a scheduler's address (``run_all(..., scheduler="tcp://host:8786")``), the jobs run on
that Dask cluster's workers instead (the optional extra ``mailbot[cluster]``). Those workers
are not the run's: they were started apart (``dask worker``) and outlive it. What the run
guarantees there:

- the same results in the same order as the local processes give: each job is sent whole
  (the function by reference, so every worker needs the same mailbot installed, which is
  checked when the run connects; the job's data by value: a map, a configuration), and its
  result comes back to the caller, which writes the reports. A job that reads or writes files
  by their paths (an evaluation's images) needs those paths on every worker;
- a job's exception is raised here with its own type and message, as the local path raises it;
- a scheduler that does not answer (nobody listens, or something takes the connection and
  never answers), or has no workers, is a :class:`~navigation.errors.UsageError` naming the
  address within ``connect_timeout_s`` (10 s);
- an exception in the caller (a job's error, Ctrl-C, SIGTERM) cancels every job of the run
  on the cluster and closes the connection within a bound before it propagates; a caller that
  dies without unwinding (``kill -9``) closes its connection all the same, and the scheduler
  drops the jobs of a client that is gone. A job already running on a worker runs to its end
  there (Dask cannot stop a worker's thread) and its result is dropped; no other job of the
  run starts.

The jobs go in batches of consecutive ones, about 32 batches to a worker thread when there
are jobs enough: a million short jobs do not cost the scheduler a million tasks, and a hundred
long ones stay a task each, which the scheduler spreads evenly.
"""

import contextlib
import ctypes
import importlib.metadata
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import CancelledError, ProcessPoolExecutor
from typing import Any

from navigation.errors import DatasetError, UsageError

__all__ = ["CONNECT_TIMEOUT_S", "run_all"]

log = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # from <malloc.h>
# the parent's share of the tear-down: terminated workers are joined for this long, then the
# ones left are killed and joined for as long again
_TEAR_DOWN_S = 2.0
CONNECT_TIMEOUT_S = 10.0
"""How long a run waits for a Dask scheduler to answer, and for it to have a worker."""
# how long closing the connection to a scheduler may take before the run goes on without it
_CLOSE_S = 5.0
# tasks sent to a cluster per worker thread (when there are jobs enough): enough for the
# scheduler to even out jobs of different lengths, few enough to cost it little
_TASKS_PER_THREAD = 32
_INSTALL = "pip install 'mailbot[cluster]'"


def run_all(
    func: Callable[[Any], Any],
    jobs: Sequence[Any],
    workers: int | None = None,
    progress: Callable[[Iterable, int], Iterable] | None = None,
    *,
    scheduler: str | None = None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
) -> list[Any]:
    """``[func(job) for job in jobs]``, on ``workers`` processes (default: every core), or on
    the workers of the Dask cluster whose scheduler is at ``scheduler``.

    ``func`` and the jobs must be picklable (a module-level function, frozen dataclasses). An
    exception in a job stops the run and is raised here; so does any exception in the caller
    while it waits (KeyboardInterrupt, the CLI's SIGTERM). Either way the other jobs are
    cancelled and the workers terminated (on a cluster: the run's jobs cancelled there) before
    it propagates (see the module docstring). Call it from a thread that lives until it
    returns (the main thread, say): on Linux a worker dies with the thread that started it.

    Args:
        func: the function each job is given to.
        jobs: its arguments, one per call.
        workers: local processes (default: one per core); not with ``scheduler``.
        progress: wraps the iterable of results as they come, given their count (a progress
            bar); the results are returned in the order of the jobs whatever order they came
            in.
        scheduler: a Dask scheduler's address (``tcp://host:8786``), to run the jobs on its
            workers (which need the same mailbot installed); None: local processes.
        connect_timeout_s: how long to wait for that scheduler to answer and to have a worker.

    Returns:
        The results, in the order of ``jobs``.

    Raises:
        DatasetError: workers < 1.
        UsageError: ``scheduler`` given with ``workers``, or not an address; Dask distributed
            not installed; the scheduler does not answer within ``connect_timeout_s``, has no
            worker by then, or its workers run another mailbot; the cluster lost the run (its
            scheduler went away, or a job ended a worker again and again).
    """
    if workers is not None and workers < 1:
        raise DatasetError(f"workers = {workers}: use at least 1")
    wrap = progress or (lambda items, total: items)
    if scheduler is not None:
        if workers is not None:
            raise UsageError(
                f"workers = {workers} and scheduler {scheduler!r}: jobs run on local processes "
                "or on the cluster's workers; give one of them (on the command line: --workers "
                "or --scheduler, or DASK_SCHEDULER_ADDRESS)"
            )
        return _run_on_cluster(func, jobs, wrap, scheduler, connect_timeout_s)
    if workers is None:
        workers = os.cpu_count() or 1
    if workers == 1 or len(jobs) <= 1:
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


# --- local processes -------------------------------------------------------------------------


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


# --- a Dask cluster --------------------------------------------------------------------------


def _run_on_cluster(
    func: Callable[[Any], Any],
    jobs: Sequence[Any],
    wrap: Callable[[Iterable, int], Iterable],
    address: str,
    connect_timeout_s: float,
) -> list[Any]:
    """:func:`run_all` on the workers of the scheduler at ``address``."""
    distributed = _import_distributed(address)
    client = _connect(distributed, address, connect_timeout_s)
    futures: list = []
    try:
        _check_versions(client, address)
        threads = max(1, sum(client.nthreads().values()))
        size = max(1, len(jobs) // (_TASKS_PER_THREAD * threads))
        starts = range(0, len(jobs), size)
        run = uuid.uuid4().hex  # the keys of this run, and no other's
        name = f"{getattr(func, '__module__', None)}.{getattr(func, '__qualname__', 'job')}"
        futures = client.map(
            _run_batch,
            [func] * len(starts),
            [jobs[i : i + size] for i in starts],
            key=[f"{name}-{i}-{run}" for i in starts],
        )
        first = {f.key: i for f, i in zip(futures, starts, strict=True)}
        results: list[Any] = [None] * len(jobs)
        for _ in wrap(_completed(distributed, client, futures, first, results, address), len(jobs)):
            pass
    except BaseException:
        with contextlib.suppress(Exception):  # a connection already gone: nothing to cancel
            client.cancel(futures)
        raise
    finally:
        _close(client, address)
    return results


def _import_distributed(address: str):
    """The ``distributed`` module, or the error that says how to install it."""
    try:
        import distributed
    except ImportError as err:
        raise UsageError(
            f"scheduler {address!r}: running on a Dask cluster needs Dask distributed, which "
            f"cannot be imported here ({err}); {_INSTALL}"
        ) from err
    return distributed


def _connect(distributed, address: str, timeout_s: float):
    """A client of the scheduler at ``address`` that has at least one worker.

    Raises:
        UsageError: not an address, no answer within ``timeout_s``, or no worker by then.
    """
    try:
        # checked before connecting: a client made with a bad address waits out its timeout
        # again when the interpreter exits
        scheme, location = distributed.comm.parse_address(address)
        backend = distributed.comm.registry.get_backend(scheme)
        with contextlib.suppress(NotImplementedError):  # inproc://: no host and port
            backend.get_address_host_port(location)
    except ValueError as err:
        raise UsageError(
            f"scheduler {address!r} is not a scheduler's address ({err}); give one like "
            "tcp://HOST:8786, as `dask scheduler` prints it"
        ) from err
    client = _start_client(distributed, address, timeout_s)
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except BaseException as err:
        _close(client, address)
        if not isinstance(err, TimeoutError):
            raise
        raise UsageError(
            f"scheduler {address} has no workers (none joined within {timeout_s:g} s); start "
            f"some: `dask worker {address}` on each machine"
        ) from err
    return client


def _start_client(distributed, address: str, timeout_s: float):
    """A client connected to the scheduler at ``address`` within ``timeout_s``.

    The client is made in a thread of its own, waited for here with a bound, and closed when
    it does not come: Dask's own timeout does not cover a port that takes the connection and
    never answers (a stuck scheduler, another service), where the client would wait for ever.
    It is made in two steps, so that one still connecting can be closed, when the bound passes
    or when this thread is interrupted (Ctrl-C, SIGTERM): left to the interpreter's exit, it
    would wait out twice its timeout there.

    Raises:
        UsageError: no answer within ``timeout_s``.
    """
    client = distributed.Client.__new__(distributed.Client)
    failed: list[BaseException] = []

    def start() -> None:
        try:
            client.__init__(address, timeout=timeout_s, set_as_default=False, name="mailbot")
        except BaseException as err:  # raised by the thread that waits
            failed.append(err)

    starting = threading.Thread(target=start, name="mailbot-dask-connect", daemon=True)
    starting.start()
    try:
        starting.join(timeout_s)
    except BaseException:
        _abandon(client)
        raise
    timed_out = starting.is_alive()  # what it does once abandoned does not count
    if not timed_out and not failed:
        return client
    _abandon(client)
    cause = None if timed_out else failed[0]
    if cause is not None and not isinstance(cause, OSError):  # TimeoutError too
        raise cause
    raise UsageError(
        f"scheduler {address}: no answer within {timeout_s:g} s (connect timeout); start one "
        "there (`dask scheduler`), or check the address and DASK_SCHEDULER_ADDRESS"
    ) from cause


def _abandon(client) -> None:
    """Close a client that is not (or not yet) connected."""
    with contextlib.suppress(Exception):  # one interrupted before it was whole
        client.close(timeout=_CLOSE_S)


def _check_versions(client, address: str) -> None:
    """The cluster's workers run the mailbot installed here (when it is installed: a source
    tree on ``PYTHONPATH`` has no version to compare)."""
    try:
        here = importlib.metadata.version("mailbot")
    except importlib.metadata.PackageNotFoundError:
        log.debug("mailbot is not installed here: the workers' version is not checked")
        return
    theirs = client.run(importlib.metadata.version, "mailbot", on_error="return")
    other = {
        worker: "not installed" if isinstance(v, Exception) else v
        for worker, v in theirs.items()
        if v != here
    }
    if other:
        listed = ", ".join(f"{w} ({v})" for w, v in sorted(other.items()))
        raise UsageError(
            f"scheduler {address}: workers {listed} do not run mailbot {here} as this machine "
            f"does; install the same version on every worker ({_INSTALL})"
        )


def _run_batch(func: Callable[[Any], Any], jobs: Sequence[Any]) -> list[Any]:
    """One task on a worker: ``func`` over a batch of consecutive jobs."""
    _restore_malloc()
    _one_thread_each()
    return [func(job) for job in jobs]


_threads_set = False  # in this worker process


def _one_thread_each() -> None:
    """OpenCV and numpy's BLAS on one thread each in a worker, as ``mailbot`` runs them
    (navigation/cli/entry.py), so that a job gives what it gives in the local processes:
    OpenCV's Canny finds a pixel more or less with another number of threads. Once per
    process."""
    global _threads_set
    if _threads_set:
        return
    _threads_set = True
    import cv2
    from threadpoolctl import threadpool_limits

    cv2.setNumThreads(1)
    threadpool_limits(1, user_api="blas")


_malloc_restored = False  # in this worker process


def _restore_malloc() -> None:
    """Give a worker that Dask's nanny started glibc's own handling of large blocks back.

    The nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536``, so that freed memory goes
    back to the system. Setting it also stops glibc from raising its mmap threshold as large
    blocks are freed: every array over 128 KiB is then mapped afresh and faulted in page by
    page, and a simulated trial (whose every frame makes several) takes 2.3 times as long
    (bench/cluster.py). The thresholds set here are those glibc's own rule reaches for such
    arrays: blocks up to 32 MiB come from the heap, which keeps up to 64 MiB free. Once per
    process, and only where that variable is set and glibc's ``mallopt`` exists.
    """
    global _malloc_restored
    if _malloc_restored or "MALLOC_TRIM_THRESHOLD_" not in os.environ:
        return
    _malloc_restored = True
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc
        return
    if mallopt(_M_MMAP_THRESHOLD, 32 << 20) and mallopt(_M_TRIM_THRESHOLD, 64 << 20):
        log.info("worker %d: glibc's thresholds for large blocks restored", os.getpid())


def _completed(
    distributed, client, futures: list, first: dict, results: list, address: str
) -> Iterator[Any]:
    """Each job's result as its batch ends, put in its place in ``results`` as it goes.

    Raises:
        The exception a job raised, as it raised it.
        UsageError: the cluster lost the run.
    """
    for future in distributed.as_completed(futures, loop=client.loop):
        try:
            batch = future.result()
        except distributed.KilledWorker as err:
            raise UsageError(
                f"scheduler {address}: a job ended the worker that ran it, again on every "
                f"retry (killed, out of memory, or crashed: see the workers' logs): {err}"
            ) from err
        except CancelledError as err:
            if not future.cancelled():
                raise  # a job's own
            raise UsageError(
                f"scheduler {address}: the run's jobs were cancelled on the cluster ({err}); "
                "is the scheduler still there?"
            ) from err
        future.release()  # the workers need not keep what is here now
        start = first[future.key]
        results[start : start + len(batch)] = batch
        yield from batch


def _close(client, address: str) -> None:
    """Close the client within a bound; a scheduler that does not answer is left behind."""
    try:
        client.close(timeout=_CLOSE_S)
    except Exception as err:  # a scheduler gone or stuck: its jobs end with its connection
        log.warning("scheduler %s: the connection did not close (%s)", address, err)
