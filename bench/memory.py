"""Measurement: memory and open descriptors over many simulated deliveries in one process.

Each delivery is one trial of `mailbot simulate --trials N --workers 1`, the same function
(navigation.cli.simulate's trial job: board on a pty, driver, rendered camera, OCR, mission,
the record kept without its images), seeds 0, 1, 2, ... with the default configuration. The
cycle collector runs as it does in the daemon (enabled, never forced). Printed: the resident
set (VmRSS of /proc/self/status) and the open descriptors (/proc/self/fd) at the start, after
the first five deliveries and at the end; and, per delivery, what the automatic collections
freed. At the end one forced collection shows whether any garbage (reference cycles) is left,
and how many bytes of numpy arrays it held.

Bars (issue 11): RSS growth <= 50 MB from the fifth delivery to the last; open descriptors
constant (the same after the fifth and after the last).

    .venv/bin/python bench/memory.py [--deliveries 100] [--engine tesseract]
"""

import argparse
import gc
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from navigation.cli.simulate import _trial
from navigation.config import Config
from navigation.world import default_world

WARM_UP = 5
RSS_BAR_MB = 50.0


def rss_mb() -> float:
    """The resident set of this process, MB (VmRSS, reported in kB)."""
    for line in Path("/proc/self/status").read_text(encoding="ascii").splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def open_fds() -> int:
    """Open descriptors of this process (less the one listing them)."""
    return sum(1 for _ in Path("/proc/self/fd").iterdir()) - 1


class Collections:
    """Counts what the automatic collections free (gc.callbacks), without forcing any."""

    def __init__(self) -> None:
        self.collected = 0
        self.full = 0

    def __call__(self, phase: str, info: dict) -> None:
        if phase == "stop":
            self.collected += info["collected"]
            self.full += info["generation"] == 2

    def take(self) -> tuple[int, int]:
        """(objects freed, full collections) since the last take."""
        counts = (self.collected, self.full)
        self.collected = self.full = 0
        return counts


def leftover_garbage() -> tuple[int, Counter, int]:
    """One forced collection that keeps what it finds: (objects, their types, bytes of the
    numpy arrays they refer to). Arrays are not tracked by the collector themselves; they
    count here when a cyclic object refers to them."""
    gc.set_debug(gc.DEBUG_SAVEALL)
    try:
        found = gc.collect()
        garbage = list(gc.garbage)
        gc.garbage.clear()
    finally:
        gc.set_debug(0)
    types = Counter(type(o).__qualname__ for o in garbage)
    arrays = {
        id(r): r.nbytes
        for o in garbage
        for r in gc.get_referents(*([o] + ([o.__dict__] if hasattr(o, "__dict__") else [])))
        if isinstance(r, np.ndarray)
    }
    return found, types, sum(arrays.values())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--deliveries", type=int, default=100, help="deliveries (default 100)")
    parser.add_argument(
        "--engine", choices=("tesseract", "template"), default="tesseract", help="OCR engine"
    )
    args = parser.parse_args()
    if args.deliveries <= WARM_UP:
        parser.error(f"--deliveries {args.deliveries}: give more than {WARM_UP}")
    world, cfg = default_world(), Config()
    counter = Collections()
    gc.callbacks.append(counter)
    start = (rss_mb(), open_fds())
    print(f"start: RSS {start[0]:.1f} MB, {start[1]} open descriptors")
    delivered, t0 = 0, time.perf_counter()
    for i in range(args.deliveries):
        record = _trial((world, i, args.engine, cfg))
        delivered += record.success
        freed, full = counter.take()
        rss, fds = rss_mb(), open_fds()
        print(
            f"  delivery {i + 1:3d} (seed {i}, {'delivered' if record.success else 'not'}): "
            f"RSS {rss:7.1f} MB, {fds} fds; the collector freed {freed} objects "
            f"({full} full collections)",
            flush=True,
        )
        if i + 1 == WARM_UP:
            warm = (rss, fds)
    end = (rss_mb(), open_fds())
    wall = time.perf_counter() - t0
    found, types, array_bytes = leftover_garbage()
    print(f"after the first {WARM_UP}: RSS {warm[0]:.1f} MB, {warm[1]} open descriptors")
    print(
        f"end, after {args.deliveries} ({delivered} delivered, {wall:.0f} s): "
        f"RSS {end[0]:.1f} MB, {end[1]} open descriptors"
    )
    print(
        f"left for a forced collection at the end: {found} objects "
        f"({', '.join(f'{n} {t}' for t, n in types.most_common(8)) or 'none'}), "
        f"holding {array_bytes / 1e6:.1f} MB of numpy arrays"
    )
    growth = end[0] - warm[0]
    rss_ok = growth <= RSS_BAR_MB
    fds_ok = end[1] == warm[1]
    print(
        f"bar: RSS growth after the first {WARM_UP} {growth:+.1f} MB <= {RSS_BAR_MB:g} MB: "
        f"{'PASS' if rss_ok else 'FAIL'}"
    )
    print(
        f"bar: open descriptors constant ({warm[1]} -> {end[1]}, "
        f"{(end[1] - warm[1]) / (args.deliveries - WARM_UP):+.2f} per delivery): "
        f"{'PASS' if fds_ok else 'FAIL'}"
    )
    return 0 if rss_ok and fds_ok else 1


if __name__ == "__main__":
    sys.exit(main())
