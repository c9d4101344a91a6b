"""SIGINT, SIGTERM and SIGHUP end every command the same way: unwound where they land.

``systemctl stop`` (SIGTERM), a closed SSH session (SIGHUP), ``timeout`` and Ctrl-C are all
raised in the main thread as :class:`KeyboardInterrupt` (SIGTERM and SIGHUP as its subclass
:class:`Terminated`), so every ``finally`` and ``with`` runs and a base the command opened gets
its STOP on the wire; further signals while it unwinds are ignored, so they cannot cut that
short. The command then exits with 128 + the signal's number (130, 143, 129)::

    with handled():
        try:
            return run()
        except KeyboardInterrupt as err:
            return report(err)

This module imports only the standard library: the console script (:mod:`navigation.cli.entry`)
installs the handlers before it imports anything else.
"""

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator

__all__ = ["SIGNALS", "Terminated", "handled", "report"]

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised in the main thread where the signal found it, so that it
    unwinds like Ctrl-C (every ``finally`` and ``with`` that stops the base runs)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _on_signal(signum: int, frame: object) -> None:
    # the first signal unwinds the command; one more while it sends STOP must not cut that short
    for sig in SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Handle the three signals inside the block (in the main thread; elsewhere Python allows
    no handlers, and the block runs as it is), then put back the handlers found before."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, _on_signal) for sig in SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def report(err: KeyboardInterrupt) -> int:
    """Say on stderr which signal ended the command; its exit code, 128 + the signal's number."""
    signum = getattr(err, "signum", signal.SIGINT)
    what = "interrupted" if signum == signal.SIGINT else f"terminated by {err}"
    print(f"error: {what}", file=sys.stderr)
    return 128 + signum
