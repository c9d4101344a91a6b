"""A relay between the base's serial port and a pseudo-terminal, for a second program to drive
the base through while this one listens: pyserial's ``spy://``, made a relay that another
process opens by its path.

A serial port has one owner. The relay owns the base's port and makes a pty; the program that
drives (``mailbot base drive``, any :class:`~mbase_driver.driver.MBase`) opens the pty's path
as it would open ``/dev/ttyUSB0``, and every byte passes unchanged, each way::

    with Passthrough("/dev/ttyUSB0", BaseConfig()) as relay:
        relay.tap(lambda stamp_s, direction, data: ...)   # the bytes as they pass
        print(relay.pty_path)                             # mailbot base drive --port /dev/pts/7

Two named threads, each the one reader of its side (pyserial's ReaderThread, once a way):

* ``mbase-relay-board`` reads what the client writes to the pty and writes it to the port;
* ``mbase-relay-host`` reads the port and writes it to the pty.

Both run ahead of ordinary work where the OS allows (:mod:`mbase_driver.priority`): the
client's watchdogs wait for what they carry. Writes to the port share one lock; taps see each
direction in order, from its own thread (the relay's own STOPs, written by
``mbase-relay-board`` or by :meth:`Passthrough.stop`, are tapped too).

Safety: the relay is what still hears the base when the client goes. While no client holds the
pty, the relay has the motion, and it is STOP: sent when the relay starts, and when a client
goes. The pty is held open by the client alone, so its closing (a driver that closed, crashed
or was killed) is seen as the pty's hang-up. The STOP is repeated as the driver repeats it
(:class:`~mbase_driver.outbox.Outbox`) until the board's motor reports show both wheels at
rest; the next client to open the pty has the motion again. :meth:`Passthrough.stop` stops
relaying the client, sends STOP and waits (bounded) for the reports to confirm it before it
closes the port. When the port fails, one STOP is tried, the relay ends, and
:attr:`Passthrough.error` says why.

The board's bytes go nowhere while no client holds the pty, as on a line nobody listens to
(they would wait in the pty, stale, for the next client); those a client does not read (the
pty's buffer is full) are dropped, as a serial line drops them, and counted.

Time stamps are ``time.monotonic()`` seconds (the driver's real-time clock).
"""

import contextlib
import errno
import logging
import os
import select
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass

import serial

from mbase_driver import codec
from mbase_driver.capture import TO_BOARD, TO_HOST
from mbase_driver.codec import FrameDecoder, MotorReport, Stop
from mbase_driver.config import BaseConfig
from mbase_driver.errors import CodecError, PortError
from mbase_driver.link import open_port, write_all
from mbase_driver.outbox import Outbox
from mbase_driver.priority import raise_thread_priority

__all__ = ["Passthrough", "RelayStats", "TapCallback"]

log = logging.getLogger(__name__)

TapCallback = Callable[[float, bytes, bytes], None]  # (stamp_s, TO_BOARD or TO_HOST, data)

_PORT_ERRORS = (serial.SerialException, OSError, TypeError, AttributeError)
_STOP_FRAME = codec.frame(codec.encode_command(Stop()))
_READ_BYTES = 4096
_IDLE_S = 0.02  # while no client holds the pty, the relay looks for one this often
_CLIENT_WAIT_S = 0.5  # the longest wait for the client's bytes (stop() wakes it at once)


@dataclass(frozen=True)
class RelayStats:
    """What the relay has done since it started.

    Attributes:
        client: a client holds the pty now.
        clients: clients that opened the pty (one per ``mailbot base drive``).
        bytes_to_board: bytes of the clients written to the port.
        bytes_to_host: bytes read from the port (relayed to the client, if one reads).
        bytes_dropped: bytes of the board a client's pty did not take (its buffer full).
        stops_sent: STOP frames the relay wrote on its own (at its start, after each client,
            at its end).
        tap_errors: exceptions raised by taps (logged, not propagated).
    """

    client: bool
    clients: int
    bytes_to_board: int
    bytes_to_host: int
    bytes_dropped: int
    stops_sent: int
    tap_errors: int


class Passthrough:
    """The relay between the base's port and a pty; a context manager (entering starts it).

    Args:
        port_url: the base's port: a device path, or a URL pyserial opens
            (:func:`mbase_driver.link.open_port`).
        config: the driver's settings the relay uses: ``baud``, and for its STOPs ``pacing_s``,
            ``refresh_s`` and ``stop_confirm_s`` (after which an unconfirmed STOP is warned
            of; it is repeated until confirmed).
    """

    def __init__(self, port_url: str, config: BaseConfig = BaseConfig()) -> None:
        self.port_url = port_url
        self.config = config
        self._lock = threading.Lock()  # the outbox, the counters, the taps, the flags
        self._cond = threading.Condition(self._lock)  # a motor report confirmed the STOP
        self._write_lock = threading.RLock()  # writes to the port, and their taps, in order
        self._port: serial.SerialBase | None = None
        self._master: int | None = None
        self._wake: tuple[int, int] | None = None  # a pipe: stop() wakes the client's reader
        self._pty_path = ""
        self._closing = threading.Event()  # stop() began: the client's bytes stop here
        self._halt = threading.Event()  # the threads end
        self._outbox = Outbox(config.refresh_s, config.pacing_s)
        self._stop_since_s: float | None = None  # the relay's STOP, while unconfirmed
        self._warned = False
        self._taps: list[TapCallback] = []
        self._threads: list[threading.Thread] = []
        self._error: PortError | None = None
        self._started = False
        self._stopped = False
        self._client = False
        self._counts = dict.fromkeys(
            ("clients", "bytes_to_board", "bytes_to_host", "bytes_dropped", "stops_sent"), 0
        )
        self._tap_errors = 0

    # --- life cycle ------------------------------------------------------------------------

    def start(self) -> "Passthrough":
        """Open the port, make the pty, start the threads, and send the base STOP (once;
        again does nothing).

        Raises:
            PortError: the port cannot be opened (named, with the remedy), or no pty can be
                made.
        """
        with self._lock:
            if self._started:
                return self
            self._started = True
        try:
            self._port = open_port(self.port_url, self.config.baud)
            self._open_pty()
        except BaseException:
            self._close_files()
            self._stopped = True  # nothing runs: stop() has nothing to do
            raise
        for name, target in (
            ("mbase-relay-host", self._host_loop),
            ("mbase-relay-board", self._board_loop),
        ):
            thread = threading.Thread(target=self._guard(target), name=name, daemon=True)
            self._threads.append(thread)
            thread.start()
        log.info("relay %s <-> %s", self.port_url, self._pty_path)
        with self._write_lock:  # nobody drives yet: whatever moved the base before, it stops
            self._own_stop()
        return self

    def _open_pty(self) -> None:
        """Make the pty (its master non-blocking) and the wake-up pipe.

        Raises:
            PortError: the system gives no pty or pipe.
        """
        try:
            self._master, slave = os.openpty()
            try:
                tty.setraw(slave)
                self._pty_path = os.ttyname(slave)
            finally:
                # the client's open is then the pty's only one: its close is a hang-up here
                os.close(slave)
            os.set_blocking(self._master, False)
            self._wake = os.pipe()
            for fd in self._wake:
                os.set_blocking(fd, False)
        except OSError as err:
            raise PortError(
                f"{self.port_url}: cannot make the relay's pseudo-terminal ({err}); check "
                "that /dev/pts is mounted and the limit of ptys (/proc/sys/kernel/pty/max)"
            ) from err

    def __enter__(self) -> "Passthrough":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop relaying the client, send STOP and wait (at most half of ``timeout_s``) for the
        board's reports to confirm it, stop the threads, close the port and the pty
        (idempotent). An unconfirmed STOP and a thread that does not end in time are logged
        as warnings.

        Args:
            timeout_s: the longest time this takes, s.
        """
        with self._lock:
            if self._stopped:
                return
            self._stopped = True
            started = self._started
        if not started:
            return
        deadline = time.monotonic() + timeout_s
        with self._write_lock:  # no byte of the client's after this STOP
            self._closing.set()
            self._own_stop()
        self._wake_up()
        confirmed = self._wait_confirmed(time.monotonic() + timeout_s / 2)
        if not confirmed and self._error is None:
            log.warning(
                "relay %s: no report showed the wheels at rest after the STOP within %.1f s: "
                "the base may still be moving",
                self.port_url,
                timeout_s / 2,
            )
        self._halt.set()
        self._wake_up()
        for thread in self._threads:
            thread.join(max(0.0, deadline - time.monotonic()))
        alive = [t.name for t in self._threads if t.is_alive()]
        if alive:
            log.warning("relay %s: %s did not stop in %g s", self.port_url, alive, timeout_s)
            return  # their descriptors stay open: closed under them, a number could be reused
        self._close_files()

    def _close_files(self) -> None:
        with self._write_lock:
            if self._port is not None:
                with contextlib.suppress(*_PORT_ERRORS):
                    self._port.close()
                self._port = None
        for fd in (self._master, *(self._wake or ())):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._wake = None

    def _guard(self, target: Callable[[], None]) -> Callable[[], None]:
        def run() -> None:
            try:
                # both carry what a watchdog waits for (the reports, a STOP): ahead of ordinary
                # work, as the driver's writer and watchdog (mbase_driver.priority)
                got = raise_thread_priority()
                log.debug("%s scheduling: %s", threading.current_thread().name, got)
                target()
            except BaseException as err:  # reported by error, never lost
                name = threading.current_thread().name
                log.exception("%s failed", name)
                # without its traceback (logged above): its frames hold this relay
                self._broke(
                    f"{name} failed ({type(err).__name__}: {err})", err.with_traceback(None)
                )

        return run

    # --- what callers see ----------------------------------------------------------------

    @property
    def pty_path(self) -> str:
        """The path the client opens (``/dev/pts/N``); "" before :meth:`start`."""
        return self._pty_path

    @property
    def error(self) -> PortError | None:
        """Why the relay ended (the port failed, or a thread did), or None while it runs."""
        return self._error

    def tap(self, callback: TapCallback) -> Callable[[], None]:
        """Call ``callback(stamp_s, direction, data)`` with the bytes each way as they pass:
        ``TO_BOARD`` the client's (and the relay's own STOPs) as written to the port,
        ``TO_HOST`` the board's as read from it, whether a client reads them or not. It runs
        on the relay's threads and must not block (a recorder queues the bytes).

        Returns:
            A function that removes the tap.
        """
        with self._lock:
            self._taps.append(callback)

        def untap() -> None:
            with self._lock, contextlib.suppress(ValueError):
                self._taps.remove(callback)

        return untap

    def stats(self) -> RelayStats:
        """The relay's counters now."""
        with self._lock:
            c = self._counts
            return RelayStats(
                self._client,
                c["clients"],
                c["bytes_to_board"],
                c["bytes_to_host"],
                c["bytes_dropped"],
                c["stops_sent"],
                self._tap_errors,
            )

    def _tap(self, stamp_s: float, direction: bytes, data: bytes) -> None:
        with self._lock:
            taps = list(self._taps)
        for callback in taps:
            try:
                callback(stamp_s, direction, data)
            except Exception:
                with self._lock:
                    self._tap_errors += 1
                log.exception("relay tap %r failed", callback)

    # --- the port ----------------------------------------------------------------------------

    def _write(self, data: bytes, own_stop: bool = False) -> bool:
        """Write to the port and tap it (with the write lock held); False once it failed."""
        port = self._port
        if port is None or self._error is not None:
            return False
        try:
            write_all(port, data)
        except _PORT_ERRORS as err:
            self._broke(f"writing to the port failed ({err})", err)
            return False
        stamp_s = time.monotonic()
        with self._lock:
            if own_stop:
                self._counts["stops_sent"] += 1
            else:
                self._counts["bytes_to_board"] += len(data)
        self._tap(stamp_s, TO_BOARD, data)
        return True

    def _broke(self, why: str, err: BaseException) -> None:
        """The relay cannot go on: keep why, try one STOP, end the threads."""
        with self._lock:
            first = self._error is None
            if first:
                self._error = PortError(
                    f"{self.port_url}: the relay stopped: {why}; check the cable and the "
                    "base's power (a STOP was tried)"
                )
                self._error.__cause__ = err
        if first:
            log.error("relay %s: %s; sending STOP", self.port_url, why)
            port = self._port
            with self._write_lock:
                if port is not None:
                    try:
                        write_all(port, _STOP_FRAME)
                    except _PORT_ERRORS as stop_err:
                        log.error("relay %s: the STOP did not go out (%s)", self.port_url, stop_err)
                    else:
                        with self._lock:
                            self._counts["stops_sent"] += 1
                        self._tap(time.monotonic(), TO_BOARD, _STOP_FRAME)
        self._halt.set()
        self._wake_up()

    # --- the relay's own STOP ------------------------------------------------------------------

    def _own_stop(self) -> None:
        """The relay takes the motion over: STOP now, repeated until the reports confirm it
        (a new outbox: what the client's session did is not the relay's to confirm)."""
        with self._lock:
            self._outbox = Outbox(self.config.refresh_s, self.config.pacing_s)
            self._outbox.stop()
            self._stop_since_s = time.monotonic()
            self._warned = False
        self._send_due_stops()

    def _send_due_stops(self) -> None:
        """Write the STOP the outbox has due, if any (repeats only while it is unconfirmed)."""
        with self._write_lock:
            with self._lock:
                now = time.monotonic()
                outbox = self._outbox
                command = outbox.next_frame(now, refresh=outbox.stop_unconfirmed)
                late = (
                    outbox.stop_unconfirmed
                    and not self._warned
                    and self._stop_since_s is not None
                    and now - self._stop_since_s > self.config.stop_confirm_s
                )
                if late:
                    self._warned = True
            if late:
                log.warning(
                    "relay %s: no report showed the wheels at rest %g s after the STOP: the "
                    "base may still be moving; the STOP is repeated every %g s",
                    self.port_url,
                    self.config.stop_confirm_s,
                    self.config.refresh_s,
                )
            if command is None:
                return
            if self._write(_STOP_FRAME, own_stop=True):
                with self._lock:
                    outbox.sent(command, time.monotonic())

    def _stop_wait_s(self, most_s: float) -> float:
        """How long the relay may wait before its next STOP is due, at most ``most_s``."""
        with self._lock:
            if not self._outbox.stop_unconfirmed:
                return most_s
            return min(most_s, max(0.0005, self._outbox.due_s - time.monotonic()))

    def _wait_confirmed(self, deadline: float) -> bool:
        """Repeat the STOP until the reports confirm it; False at the deadline or when the
        relay broke."""
        while self._error is None:
            self._send_due_stops()
            with self._lock:
                if self._outbox.at_rest:
                    return True
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                due = self._outbox.due_s - time.monotonic()
                self._cond.wait(max(0.0005, min(left, due)))
        return False

    # --- the threads -------------------------------------------------------------------------

    def _host_loop(self) -> None:
        """Board -> client: read the port, write the pty, tap, and watch the motor reports
        (they confirm the relay's STOPs)."""
        port = self._port
        decoder = FrameDecoder()
        while not self._halt.is_set():
            try:
                data = port.read(max(1, port.in_waiting))
            except _PORT_ERRORS as err:
                if not self._halt.is_set():
                    self._broke(f"reading the port failed ({err})", err)
                return
            if not data:
                continue
            stamp_s = time.monotonic()
            dropped = self._to_client(data)
            with self._lock:
                self._counts["bytes_to_host"] += len(data)
                self._counts["bytes_dropped"] += dropped
            self._tap(stamp_s, TO_HOST, data)
            for payload in decoder.feed(data):
                self._reported(payload)

    def _to_client(self, data: bytes) -> int:
        """Write the board's bytes to the pty, if a client holds it; the number it did not
        take."""
        if not self._client:
            return 0
        view = memoryview(data)
        while view:
            try:
                view = view[os.write(self._master, view) :]
            except BlockingIOError:  # nobody reads: a serial line loses the bytes too
                break
            except OSError as err:
                if err.errno != errno.EIO:
                    raise
                break  # EIO: nobody holds the pty
        return len(view)

    def _reported(self, payload: bytes) -> None:
        try:
            report = codec.decode_report(payload)
        except CodecError:
            return  # not a report the relay needs: relayed as it is
        if isinstance(report, MotorReport):
            at_rest = report.left_raw == 0 and report.right_raw == 0
            with self._lock:
                if self._outbox.reported(at_rest):
                    self._stop_since_s = None
                    self._cond.notify_all()

    def _board_loop(self) -> None:
        """Client -> board: read the pty, write the port; see the client come and go (the
        pty's hang-up), and send the relay's STOPs while no client holds it."""
        master, wake = self._master, self._wake[0]
        both = select.poll()
        both.register(master, select.POLLIN)
        both.register(wake, select.POLLIN)
        alone = select.poll()  # while nobody holds the pty: the master is hung up, always ready
        alone.register(wake, select.POLLIN)
        client = False
        while not (self._closing.is_set() or self._halt.is_set()):
            self._send_due_stops()
            wait_s = self._stop_wait_s(_CLIENT_WAIT_S) if client else 0.0
            events = dict(both.poll(wait_s * 1000))
            if wake in events:
                _drain(wake)
            ready = events.get(master, 0)
            data = self._read_client(master) if ready & select.POLLIN else b""
            if data:
                if not client:
                    client = self._client_opened()
                self._to_board(data)
            elif ready & (select.POLLHUP | select.POLLERR):
                if client:
                    client = self._client_closed()
                if dict(alone.poll(self._stop_wait_s(_IDLE_S) * 1000)):
                    _drain(wake)
            elif not client:  # no hang-up: someone holds the pty
                client = self._client_opened()

    @staticmethod
    def _read_client(master: int) -> bytes:
        try:
            return os.read(master, _READ_BYTES)
        except BlockingIOError:
            return b""
        except OSError as err:
            if err.errno == errno.EIO:  # the client has gone: the hang-up says so
                return b""
            raise

    def _to_board(self, data: bytes) -> None:
        with self._write_lock:
            if not self._closing.is_set():  # stop() has sent its STOP: nothing after it
                self._write(data)

    def _client_opened(self) -> bool:
        with self._lock:
            self._client = True
            self._counts["clients"] += 1
            # the client's driver has the motion now: the relay's STOP repeats end
            self._outbox = Outbox(self.config.refresh_s, self.config.pacing_s)
            self._stop_since_s = None
        log.info("relay %s: a client opened %s", self.port_url, self._pty_path)
        return True

    def _client_closed(self) -> bool:
        with self._lock:
            self._client = False
        log.warning(
            "relay %s: the client closed %s: STOP to the base", self.port_url, self._pty_path
        )
        with self._write_lock:
            if not self._closing.is_set():
                self._own_stop()
        return False

    def _wake_up(self) -> None:
        wake = self._wake
        if wake is not None:
            with contextlib.suppress(OSError):  # full: a wake-up is pending anyway
                os.write(wake[1], b"!")


def _drain(fd: int) -> None:
    with contextlib.suppress(OSError):
        os.read(fd, 4096)
