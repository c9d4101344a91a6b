"""Waiting in tests for what another thread or process does: poll for the event with a bound.

A test that sleeps a fixed time "to let something happen" passes on an idle machine and fails on
a loaded one; a test that asserts right after an asynchronous action races it. Both wait here
instead, for the event itself, and fail with a message when it does not come in time. The bounds
are generous on purpose: they cost nothing when the event comes, and only a broken test waits
them out.
"""

import time
from collections.abc import Callable

import pytest

__all__ = ["wait_until"]


def wait_until(
    predicate: Callable[[], object], timeout_s: float, step_s: float = 0.005, what: str = ""
) -> float:
    """Poll ``predicate()`` until it is true.

    Args:
        predicate: the event waited for, checked every ``step_s``.
        timeout_s: the bound, in real seconds.
        step_s: seconds between checks.
        what: the event in words, for the failure message.

    Returns:
        Seconds it took (real time, measured here).

    Raises:
        pytest.fail.Exception: the event did not come within ``timeout_s``.
    """
    start = time.monotonic()
    while not predicate():
        if time.monotonic() - start > timeout_s:
            pytest.fail(f"{what or 'condition'} not met within {timeout_s} s")
        time.sleep(step_s)
    return time.monotonic() - start
