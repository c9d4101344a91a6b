"""The console script ``mailbot``: signals are handled before anything is imported.

A SIGTERM or Ctrl-C that lands while the command's modules import (a few tens of ms) ends it
with the same exit code as one that lands later, and never lets it go on to drive. Before
Python runs this module's first line, a signal ends the process the system's way; the base
has not been opened then, so there is nothing to stop.

numpy's BLAS and OpenCV are told to use one thread each, before they are imported: BLAS's
threads spin on a core for a while after each call (the renderer's and the fusion's small
products, many a second); OpenCV's Canny gives another edge pixel or two with another number
of threads (so a recording would not replay to the same decisions on another machine), and a
frame's perception is faster on one thread here (6.4 against 11 ms on a busy 2-core machine).
The robot's programs have threads and processes of their own to use the cores with.
"""

import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OPENCV_FOR_THREADS_NUM", "1")
from collections.abc import Sequence

from navigation.cli.signals import handled, report

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Install the signal handlers, then import and run the command line."""
    with handled():
        try:
            from navigation.cli.main import main as run
        except KeyboardInterrupt as err:
            return report(err)
        return run(argv)


if __name__ == "__main__":
    sys.exit(main())
