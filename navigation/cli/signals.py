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

import _thread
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


def _unraisable(unraisable: "sys.UnraisableHookArgs") -> None:
    """Python's hook for an exception it cannot raise (one in a finaliser or a weakref's
    callback, which it prints and drops): a signal's interrupt that landed there is delivered
    again, to be raised where it can unwind (its handler had set the signals to be ignored, so
    nothing else would end the command: a daemon would then wait for SIGKILL)."""
    err = unraisable.exc_value
    if isinstance(err, KeyboardInterrupt):
        signum = getattr(err, "signum", signal.SIGINT)
        if threading.current_thread() is threading.main_thread():
            signal.signal(signum, _on_signal)
        # from another thread, a moment later: raised here, in the hook, it would be dropped too
        again = threading.Timer(_AGAIN_S, _thread.interrupt_main, (signum,))
        again.name, again.daemon = "mailbot-signal-again", True
        again.start()
        return
    _hooks[-1](unraisable)


_hooks: list = []  # the unraisable hooks found by handled(), innermost last
_AGAIN_S = 0.01  # how soon a dropped signal is delivered again


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Handle the three signals inside the block (in the main thread; elsewhere Python allows
    no handlers, and the block runs as it is), then put back the handlers found before."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, _on_signal) for sig in SIGNALS}
    _hooks.append(sys.unraisablehook)
    sys.unraisablehook = _unraisable
    try:
        yield
    finally:
        sys.unraisablehook = _hooks.pop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def report(err: KeyboardInterrupt) -> int:
    """Say on stderr which signal ended the command; its exit code, 128 + the signal's number."""
    signum = getattr(err, "signum", signal.SIGINT)
    what = "interrupted" if signum == signal.SIGINT else f"terminated by {err}"
    print(f"error: {what}", file=sys.stderr)
    return 128 + signum
