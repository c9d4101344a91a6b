"""The cycle collector off for a block of a test: what goes in it went by reference counts alone.

An object in a reference cycle is freed only by the collector, whose full collections a long
run of deliveries may never reach; a test that drops the last reference to an object inside
``collector_off()`` and finds its weak reference dead has shown that no cycle holds it.
"""

import contextlib
import gc
from collections.abc import Iterator

__all__ = ["collector_off"]


@contextlib.contextmanager
def collector_off() -> Iterator[None]:
    """No collection runs in the block (after one that clears what came before it)."""
    was_on = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if was_on:
            gc.enable()
