"""Telling systemd how the daemon is doing: the ``sd_notify`` protocol, by hand.

Under ``Type=notify`` systemd passes the service a datagram socket in ``$NOTIFY_SOCKET`` (a path,
or ``@name`` for Linux's abstract namespace) and waits for ``READY=1`` before it counts the
service as started; with ``WatchdogSec=`` it also passes ``$WATCHDOG_USEC`` and restarts the
service when no ``WATCHDOG=1`` came for that long. Each message is one datagram of
``KEY=value`` lines, so no library is needed::

    notifier = Notifier.from_environment()
    notifier.ready("base and camera up")     # after the base and the camera answer
    while running:
        notifier.watchdog()                  # every control tick: sent at most every 1/4 period
    notifier.stopping()
    notifier.close()

Without ``$NOTIFY_SOCKET`` (run by hand, in tests) every call does nothing. Sending never raises
and never blocks: the socket is non-blocking, and a failed send (nobody listening, a full queue)
is logged once as a warning, since the control loop is the caller and must go on either way.
"""

import logging
import os
import socket
import threading
import time
from collections.abc import Callable, Mapping
from types import TracebackType

from navigation.errors import DaemonError

__all__ = ["Notifier"]

logger = logging.getLogger(__name__)


class Notifier:
    """Sends systemd's notifications over ``$NOTIFY_SOCKET`` (see the module docstring).

    Args:
        address: the socket as ``$NOTIFY_SOCKET`` writes it: an absolute path, or ``@name`` for
            the abstract namespace; None or "" for a notifier that does nothing.
        watchdog_s: the service's watchdog period (``WatchdogSec=``), seconds; None for none.
        clock: monotonic seconds, for the watchdog's rate limit (a test passes its own).

    Raises:
        DaemonError: an address that is neither, a watchdog period that is not positive, or a
            socket that cannot be made.

    Also a context manager that closes the socket.
    """

    def __init__(
        self,
        address: str | None = None,
        *,
        watchdog_s: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if address and not (address.startswith("/") or (address.startswith("@") and address[1:])):
            raise DaemonError(
                f"NOTIFY_SOCKET={address!r}: not an absolute path or an abstract socket name "
                "(@name); run the daemon under systemd, or unset NOTIFY_SOCKET"
            )
        if watchdog_s is not None and not watchdog_s > 0:
            raise DaemonError(
                f"watchdog period {watchdog_s!r} s: give a positive number of seconds, or None"
            )
        self.enabled = bool(address)
        self.watchdog_s = watchdog_s if self.enabled else None
        self._clock = clock
        self._lock = threading.Lock()
        self._last_watchdog: float | None = None
        self._warned = False
        self._sock: socket.socket | None = None
        # an abstract name is the path with a leading NUL byte instead of "@"
        self._address = "\0" + address[1:] if address and address.startswith("@") else address
        if self.enabled:
            try:
                sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            except OSError as err:
                raise DaemonError(
                    f"cannot make a socket to notify systemd at {address} ({err.strerror}); "
                    "check the process's open-file limit"
                ) from err
            sock.setblocking(False)
            self._sock = sock

    @classmethod
    def from_environment(cls, environ: Mapping[str, str] = os.environ) -> "Notifier":
        """The notifier systemd set up for this process.

        Args:
            environ: the environment: ``NOTIFY_SOCKET``, ``WATCHDOG_USEC`` and ``WATCHDOG_PID``
                (the watchdog is this process's only when ``WATCHDOG_PID`` is absent or is its
                pid; a child inheriting the environment does not feed its parent's watchdog).

        Returns:
            The notifier; one that does nothing without ``NOTIFY_SOCKET``.

        Raises:
            DaemonError: a value that is malformed (named, with what to do).
        """
        address = environ.get("NOTIFY_SOCKET") or None
        watchdog_s = None
        usec = environ.get("WATCHDOG_USEC")
        pid = environ.get("WATCHDOG_PID")
        if usec is not None and (pid is None or _number(pid, "WATCHDOG_PID") == os.getpid()):
            watchdog_s = _number(usec, "WATCHDOG_USEC") / 1e6
        return cls(address, watchdog_s=watchdog_s)

    # --- messages ------------------------------------------------------------------------

    def ready(self, status: str = "") -> None:
        """The service is up: ``READY=1``, the status line if given, and ``MAINPID``.

        Args:
            status: a line for ``systemctl status`` ("" for none).
        """
        lines = ["READY=1"]
        if status:
            lines.append(f"STATUS={_one_line(status)}")
        lines.append(f"MAINPID={os.getpid()}")
        self._send("\n".join(lines))

    def status(self, text: str) -> None:
        """A new line for ``systemctl status``: ``STATUS=text`` (newlines become spaces)."""
        self._send(f"STATUS={_one_line(text)}")

    def watchdog(self) -> None:
        """Feed the watchdog: ``WATCHDOG=1``, at most once per ``watchdog_s / 4``, so it may be
        called every control tick. Does nothing without a watchdog."""
        if self.watchdog_s is None:
            return
        now = self._clock()
        with self._lock:
            last = self._last_watchdog
            if last is not None and now - last < self.watchdog_s / 4:
                return
            self._last_watchdog = now
        self._send("WATCHDOG=1")

    def stopping(self) -> None:
        """The service is stopping: ``STOPPING=1``."""
        self._send("STOPPING=1")

    def close(self) -> None:
        """Close the socket (idempotent); later calls do nothing."""
        with self._lock:
            sock, self._sock = self._sock, None
        if sock is not None:
            sock.close()

    def __enter__(self) -> "Notifier":
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _send(self, message: str) -> None:
        with self._lock:
            sock = self._sock
            if sock is None:
                return
            try:
                sock.sendto(message.encode("utf-8"), self._address)
            except OSError as err:
                first, self._warned = not self._warned, True
                log = logger.warning if first else logger.debug
                log(
                    "cannot notify systemd at %s (%s); the service manager may count the "
                    "daemon as not started or hung",
                    self._address.replace("\0", "@", 1),
                    err.strerror or err,
                )


def _number(text: str, name: str) -> int:
    """A positive whole number from the environment (DaemonError naming the variable)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value <= 0:
        raise DaemonError(
            f"{name}={text!r}: not a positive whole number; systemd sets it, so unset it when "
            "the daemon is run by hand"
        )
    return value


def _one_line(text: str) -> str:
    """``text`` without line breaks, which would start another assignment of the message."""
    return " ".join(text.splitlines())
