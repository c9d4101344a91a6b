"""Running a function over many jobs on every core."""

import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from navigation.errors import DatasetError

__all__ = ["run_all"]


def run_all(
    func: Callable[[Any], Any],
    jobs: Sequence[Any],
    workers: int | None = None,
    progress: Callable[[Iterable, int], Iterable] | None = None,
) -> list[Any]:
    """``[func(job) for job in jobs]``, on ``workers`` processes (default: every core).

    ``func`` and the jobs must be picklable (a module-level function, frozen dataclasses). An
    exception in a job stops the run and is raised here, the other jobs cancelled.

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
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
        try:
            chunk = max(1, len(jobs) // (8 * workers))
            return list(wrap(pool.map(func, jobs, chunksize=chunk), len(jobs)))
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise
