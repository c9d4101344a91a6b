# Longer than STYLE.md's ~500 lines on purpose: one class, whose three threads share one lock and
# one session's state (link, motion, deadlines, the STOP awaiting its confirmation), which a
# split would hand across modules. What is pure lives apart: outbox.py (what is sent, and when a
# STOP is confirmed), state.py (what a report means), link.py (ports and whole writes),
# priority.py (the threads' scheduling).
"""The mBase-MR5 driver: session, paced and coalesced commands, host-side watchdogs, reconnects.

Three named threads share one port:

* ``mbase-reader`` owns reading: it feeds the frame decoder, keeps the latest state and calls
  subscribers (an exception in a subscriber is logged and counted, never lost or fatal).
* ``mbase-writer`` owns writing: at most one frame per ``pacing_s`` slot, taken from the
  :class:`~mbase_driver.outbox.Outbox`: session and setting commands in order, and one motion
  slot holding the newest request (a stop is never dropped; the current motion is resent every
  ``refresh_s``, so a frame lost on the line is repaired, and a lost STOP too). A STOP is
  repeated until the board's reports show both wheels at rest (see the outbox). The writer is
  also the command watchdog: when the caller sends no velocity for ``command_timeout_s`` it
  stops the base, and writes that STOP in the same wake-up (no hand-over to another thread
  that could be scheduled late).
* ``mbase-watchdog`` stops the base when no report arrives for ``report_timeout_s``; then it
  marks the link down and reconnects with doubling back-off, running the session start again.
  After a reconnect the base stays stopped until the caller commands it again.

In real time the writer and the watchdog ask the OS to run them ahead of ordinary work
(:func:`~mbase_driver.priority.raise_thread_priority`): on a loaded machine a STOP then does
not wait for a busy core.
:meth:`MBase.ensure_stopped` waits until the reports confirm a STOP and raises
:class:`~mbase_driver.errors.LinkLostError` when the link is lost and does not come back, since
the board, as far as is known, keeps its last velocity while it hears nothing.

Speeds are SI at this interface (m/s, rad/s, counter-clockwise positive); the codec's mm/s and
deg/s are rounded to whole units on the wire.
"""

import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path

import serial

from mbase_driver import codec
from mbase_driver.capture import TO_BOARD, TO_HOST, CaptureWriter
from mbase_driver.clock import EPS_S, Clock
from mbase_driver.codec import (
    AnalogReport,
    CloseController,
    Command,
    FrameDecoder,
    MotorReport,
    Report,
    RotVel,
    TransVel,
)
from mbase_driver.config import BaseConfig, SimBoardConfig
from mbase_driver.errors import (
    BaseTimeout,
    CodecError,
    CommandError,
    LinkLostError,
    MBaseError,
    PortError,
    StopNotConfirmed,
)
from mbase_driver.link import PortServer, open_port, resolve_url, write_all
from mbase_driver.outbox import Outbox, session_commands
from mbase_driver.priority import raise_thread_priority
from mbase_driver.state import (
    BatteryState,
    IrState,
    LinkStats,
    Odometry,
    WheelSpeeds,
    ir_state,
    motor_state,
)

__all__ = ["MBase", "ReportCallback"]

log = logging.getLogger(__name__)

ReportCallback = Callable[[float, Report], None]
TapCallback = Callable[[float, bytes, bytes], None]  # (stamp_s, TO_BOARD or TO_HOST, data)

_PORT_ERRORS = (serial.SerialException, OSError, TypeError, AttributeError)
_PAST_S = 2e-6  # a watchdog wakes just past its deadline: its tests are "more than"


class MBase:
    """A session with an mBase-MR5 board; use :meth:`open` as a context manager::

        with MBase.open("/dev/ttyUSB0", BaseConfig()) as base:
            base.set_velocity(0.2, 0.0)
            print(base.odometry())

    The URL is resolved by :func:`mbase_driver.link.resolve_url`: ``sim://`` starts a simulated
    board in this process, whose pty is opened like any device.
    """

    def __init__(
        self, config: BaseConfig, url: str | None = None, clock: Clock | None = None
    ) -> None:
        self.config = config
        self.url = url or config.port
        self._clock = clock or Clock()
        self._server: PortServer | None = None
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._port: serial.SerialBase | None = None
        self._decoder = FrameDecoder()
        self._capture = CaptureWriter(Path(config.capture)) if config.capture else None
        self._outbox = Outbox(config.refresh_s, config.pacing_s)
        self._started = False
        self._moving = False
        self._last_sent_s = 0.0
        self._last_command_s = self._clock.now()
        self._last_report_s = 0.0
        self._motor_event = threading.Event()
        self._link_up = False
        self._forced_stop = False
        self._closing = False
        self._next_attempt_s = 0.0
        self._backoff_s = config.reconnect_min_s
        self._lost_reason = ""
        self._subscribers: list[ReportCallback] = []
        self._taps: list[TapCallback] = []
        self._odometry: Odometry | None = None
        self._wheels: WheelSpeeds | None = None
        self._battery: BatteryState | None = None
        self._ir: IrState | None = None
        self._counts = dict.fromkeys(
            (
                "frames_sent",
                "bytes_sent",
                "bytes_received",
                "unknown_reports",
                "reconnects",
                "command_timeouts",
                "report_timeouts",
                "callback_errors",
            ),
            0,
        )
        self._threads: list[threading.Thread] = []
        self._thread_errors: list[BaseException] = []

    # --- opening and closing -------------------------------------------------------------

    @classmethod
    def open(
        cls,
        url: str | None = None,
        config: BaseConfig = BaseConfig(),
        sim_config: SimBoardConfig | None = None,
        clock: Clock | None = None,
    ) -> "MBase":
        """Open the port, run the session start, and start the threads.

        Args:
            url: a device path or port URL (see :mod:`mbase_driver.link`); ``config.port``
                if None.
            config: the driver's settings.
            sim_config: the simulated board's settings, for ``sim://`` (ignored otherwise).
            clock: real time by default; a :class:`~mbase_driver.clock.VirtualClock` runs
                the driver (and a ``sim://`` board) in virtual time.

        Raises:
            PortError: the port cannot be opened (or its URL scheme is unknown).
            BaseTimeout: no motor report within ``open_timeout_s`` (names the port).
        """
        base = cls(config, url, clock)
        try:
            endpoint = resolve_url(base.url, base._clock, sim_config)
            base._server = endpoint.server
            base._port_url = endpoint.port_url
            base._start_threads()
            base._session_start()
        except BaseException:
            base.close()
            raise
        return base

    @property
    def simulated_board(self) -> PortServer | None:
        """What serves the port in this process (the simulated board behind ``sim://``), else
        None."""
        return self._server

    def __enter__(self) -> "MBase":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self, timeout_s: float = 2.0) -> None:
        """Send STOP, wait (at most half of ``timeout_s``) for the reports to confirm it, send
        CLOSE_CONTROLLER, stop the threads, close the port (idempotent). An unconfirmed STOP
        is logged as a warning: :meth:`ensure_stopped` is the call that raises."""
        deadline = time.monotonic() + timeout_s  # real: the threads' joins
        with self._lock:
            already = self._closing
            up = self._link_up
            if not already and up:
                self._stop_locked()
        if not already and up:
            if not self._wait_at_rest(self._clock.now() + timeout_s / 2):
                log.warning("closing %s: %s", self.url, self._not_at_rest_words())
            with self._lock:
                self._outbox.put(CloseController())
                self._clock.notify(self._wake)
            self._wait_sent(self._clock.now() + min(0.5, timeout_s))
        with self._lock:
            self._closing = True
            self._link_up = False
            self._lost_reason = self._lost_reason or "the driver was closed"
            self._clock.notify(self._wake)
        self._motor_event.set()
        for t in self._threads:
            t.join(max(0.0, deadline - time.monotonic()))
        with self._lock:
            self._close_port()
        if self._capture is not None:
            self._capture.close()
        if self._server is not None:
            self._server.stop(max(0.1, deadline - time.monotonic()))
            self._server = None
        for t in self._threads:
            if t.is_alive():
                log.warning("thread %s did not stop within %.1f s", t.name, timeout_s)

    def _close_port(self) -> None:
        if self._port is not None:
            with contextlib.suppress(*_PORT_ERRORS):
                self._port.close()
            self._port = None

    def _start_threads(self) -> None:
        # the writer and the watchdog act on time and take part in virtual time; the reader
        # acts on bytes, which the clock accounts for (see mbase_driver.clock). Each has
        # joined the clock before the next starts, so time never runs on without it.
        for name, target, timed in (
            ("mbase-reader", self._read_loop, False),
            ("mbase-writer", self._write_loop, True),
            ("mbase-watchdog", self._watch_loop, True),
        ):
            ready = threading.Event()
            t = threading.Thread(target=self._guard(target, timed, ready), name=name, daemon=True)
            self._threads.append(t)
            t.start()
            ready.wait(2.0)

    def _guard(
        self, target: Callable[[], None], timed: bool, ready: threading.Event
    ) -> Callable[[], None]:
        def run() -> None:
            try:
                if timed and not self._clock.virtual:
                    got = raise_thread_priority()
                    log.debug("%s scheduling: %s", threading.current_thread().name, got)
                with self._clock.participant() if timed else contextlib.nullcontext():
                    ready.set()
                    target()
            except BaseException as err:
                log.exception("%s failed", threading.current_thread().name)
                # without its traceback (logged above): its frames hold this driver, a cycle
                # that only the collector would free
                self._thread_errors.append(err.with_traceback(None))
                with self._lock:
                    self._link_up = False

        return run

    # --- session ---------------------------------------------------------------------------

    def _session_start(self) -> None:
        """Open the port, wait for a motor report, send the session commands."""
        port = open_port(self._port_url, self.config.baud)
        with contextlib.suppress(*_PORT_ERRORS):
            port.reset_input_buffer()
            port.reset_output_buffer()
        self._clock.discard(TO_HOST)  # what the board said before is thrown away
        self._motor_event.clear()
        with self._lock:
            self._decoder = FrameDecoder()
            self._port = port
            self._clock.notify(self._wake)
        received_before = self._counts["bytes_received"]
        got_report = self._clock.wait_event(self._motor_event, self.config.open_timeout_s)
        if not got_report or self._closing:
            got = self._counts["bytes_received"] - received_before
            with self._lock:
                if self._port is port:
                    self._close_port()
            detail = f"{got} bytes arrived, none a valid report" if got else "nothing arrived"
            raise BaseTimeout(
                f"no mBase report on {self.url} within {self.config.open_timeout_s:g} s "
                f"({detail}); check the cable, the port name and that the base is switched on"
            )
        now = self._clock.now()
        with self._lock:
            self._outbox.restart(session_commands(self.config))
            self._moving = False
            self._last_command_s = now
            self._last_report_s = now
            self._clock.notify(self._wake)
        if not self._wait_sent(self._clock.now() + 2.0):
            raise BaseTimeout(f"{self.url}: the session commands could not be written in 2 s")
        with self._lock:
            self._link_up = True
            self._forced_stop = False
            self._started = True
            self._backoff_s = self.config.reconnect_min_s
        log.info("mBase session started on %s", self.url)

    def _wait_sent(self, deadline: float) -> bool:
        """Wait until the writer has sent everything queued; False at the deadline."""
        with self._lock:
            while self._outbox.pending:
                left = deadline - self._clock.now()
                if left <= 0 or self._port is None or self._closing:
                    return False
                self._clock.wait(self._wake, min(left, 0.01))
        return True

    def _wait_at_rest(self, deadline: float) -> bool:
        """Wait until the reports confirm the STOP; False at the deadline (clock seconds) or
        when the driver closes."""
        with self._lock:
            while not self._outbox.at_rest:
                left = deadline - self._clock.now()
                if left <= 0 or self._closing:
                    return False
                self._clock.wait(self._wake, min(left, 0.05))
        return True

    def _not_at_rest_words(self) -> str:
        """Why a STOP is not confirmed, and what the last report showed, for a message
        (called with the lock held)."""
        w = self._wheels
        if w is None:
            last = "no motor report was ever received"
        else:
            last = (
                f"the last report, {self._clock.now() - w.stamp_s:.1f} s ago, showed the "
                f"wheels at {w.left_m_s:+.2f} and {w.right_m_s:+.2f} m/s"
            )
        if not self._link_up:
            return (
                f"the link to the base is lost ({self._lost_reason or 'not up'}): the STOP "
                f"was not confirmed, and the base may still be moving at its last velocity "
                f"({last})"
            )
        return f"no report showed both wheels at rest after the STOP ({last})"

    # --- commands ------------------------------------------------------------------------

    def set_velocity(self, v_m_s: float, w_rad_s: float) -> tuple[float, float]:
        """Command a forward speed (m/s) and a turn rate (rad/s, counter-clockwise positive).

        Values are clamped to ``max_speed_m_s`` and ``max_turn_rad_s``. The command must be
        repeated within ``command_timeout_s`` or the watchdog stops the base.

        Returns:
            The (speed, turn rate) actually commanded, after clamping and the wire's rounding
            ((0, 0) while the STOP for a silent board is going out, before the reconnect).

        Raises:
            CommandError: for a speed or turn rate that is not a finite number.
        """
        if not (math.isfinite(v_m_s) and math.isfinite(w_rad_s)):
            raise CommandError(f"velocity ({v_m_s}, {w_rad_s}) must be finite numbers")
        c = self.config
        v = min(max(v_m_s, -c.max_speed_m_s), c.max_speed_m_s)
        w = min(max(w_rad_s, -c.max_turn_rad_s), c.max_turn_rad_s)
        mm_s = round(v * 1000)
        deg_s = round(math.degrees(w))
        motion = (TransVel(mm_s), RotVel(deg_s))
        with self._lock:
            self._last_command_s = self._clock.now()
            if self._forced_stop:  # the board went silent: its STOP goes out, then a reconnect
                return 0.0, 0.0
            self._outbox.move(motion)  # newest wins, a pending stop included
            self._moving = mm_s != 0 or deg_s != 0
            self._clock.notify(self._wake)
        return mm_s / 1000, math.radians(deg_s)

    def stop(self) -> None:
        """Stop both wheels now: STOP goes out in the next slot, ahead of anything else, and
        is repeated until the board's reports show both wheels at rest. Does not wait: see
        :meth:`ensure_stopped`."""
        with self._lock:
            self._stop_locked()

    def ensure_stopped(self, timeout_s: float | None = None) -> None:
        """Stop, and wait until the board's reports show both wheels at rest.

        The STOP is repeated until then; if the link is lost meanwhile, the reconnect's
        session start sends STOP again, and its confirmation counts.

        Args:
            timeout_s: how long to wait, seconds on the driver's clock; ``stop_confirm_s``
                of the configuration if None.

        Raises:
            LinkLostError: the link is down at the end: the STOP was not confirmed, and the
                base may still be moving at its last velocity (the board, as far as is known,
                keeps it while it hears nothing).
            StopNotConfirmed: the link is up, but no report showed both wheels at rest.
        """
        wait_s = self.config.stop_confirm_s if timeout_s is None else timeout_s
        with self._lock:
            self._stop_locked()
        if self._wait_at_rest(self._clock.now() + wait_s):
            return
        with self._lock:
            up, words = self._link_up, self._not_at_rest_words()
        if not up:
            raise LinkLostError(
                f"{self.url}: {words}, and it was not back within {wait_s:g} s. Stop the base "
                "with its emergency stop switch, then check the cable, the port and the "
                "board's power"
            )
        raise StopNotConfirmed(
            f"{self.url}: in {wait_s:g} s {words}: the base may still be moving; stop it "
            "with its emergency stop switch"
        )

    @property
    def at_rest(self) -> bool:
        """The board's reports confirmed the last STOP, and no motion was commanded since."""
        return self._outbox.at_rest

    def _stop_locked(self) -> None:
        self._last_command_s = self._clock.now()
        self._outbox.stop()
        self._moving = False
        self._clock.notify(self._wake)

    def send(self, command: Command) -> None:
        """Queue any other command (SET_ODOM, RESET_ORIGO, PID gains, ...), sent in order."""
        codec.encode_command(command)  # fail here, in the caller, on a bad value
        with self._lock:
            self._outbox.put(command)
            self._clock.notify(self._wake)

    # --- state -----------------------------------------------------------------------------

    def odometry(self) -> Odometry | None:
        """The latest odometry from the board, or None before the first report."""
        return self._odometry

    def wheel_speeds(self) -> WheelSpeeds | None:
        """The latest wheel speeds and yaw rate, or None before the first report."""
        return self._wheels

    def battery(self) -> BatteryState | None:
        """The latest battery voltage, or None before the first report."""
        return self._battery

    def ir(self) -> IrState | None:
        """The latest IR readings, or None before the first analog report."""
        return self._ir

    @property
    def link_up(self) -> bool:
        """A session is running: the board reports and the commands go out."""
        return self._link_up

    def wait_for_report(self, timeout_s: float) -> bool:
        """Wait for the next motor report; False if none arrived in time."""
        self._motor_event.clear()
        return self._clock.wait_event(self._motor_event, timeout_s) and not self._closing

    def subscribe(self, callback: ReportCallback) -> Callable[[], None]:
        """Call ``callback(stamp_s, report)`` for every report, from the reader thread.

        Returns:
            A function that unsubscribes.
        """
        with self._lock:
            self._subscribers.append(callback)

        def unsubscribe() -> None:
            with self._lock, contextlib.suppress(ValueError):
                self._subscribers.remove(callback)

        return unsubscribe

    def tap(self, callback: TapCallback) -> Callable[[], None]:
        """Call ``callback(stamp_s, direction, data)`` with the bytes of the link each way as
        they pass (``TO_BOARD`` from the writer thread, ``TO_HOST`` from the reader thread),
        as the capture file records them. The callback must not block: it runs on the link's
        threads (a recorder puts the bytes on its own queue).

        Returns:
            A function that removes the tap.
        """
        with self._lock:
            self._taps.append(callback)

        def untap() -> None:
            with self._lock, contextlib.suppress(ValueError):
                self._taps.remove(callback)

        return untap

    def _bytes(self, direction: bytes, data: bytes) -> None:
        """The link's bytes to the capture file and the taps."""
        if self._capture is not None:
            self._capture.write(direction, data)
        if not self._taps:
            return
        now = self._clock.now()
        for callback in list(self._taps):
            try:
                callback(now, direction, data)
            except Exception:
                self._counts["callback_errors"] += 1
                log.exception("link tap %r failed", callback)

    def stats(self) -> LinkStats:
        """The link's counters since the driver was opened."""
        d = self._decoder.stats
        c = self._counts
        return LinkStats(
            self._link_up,
            c["frames_sent"],
            c["bytes_sent"],
            d.frames,
            c["bytes_received"],
            d.bad_checksum,
            d.bad_length,
            d.skipped_bytes,
            c["unknown_reports"],
            c["reconnects"],
            c["command_timeouts"],
            c["report_timeouts"],
            c["callback_errors"],
        )

    # --- the threads -----------------------------------------------------------------------

    def _link_lost(self, port: serial.SerialBase | None, reason: str) -> None:
        with self._lock:
            if port is not None and port is not self._port:
                return
            was_up = self._link_up
            self._link_up = False
            self._lost_reason = reason
            self._close_port()
            self._outbox.drop()
            self._next_attempt_s = self._clock.now() + self._backoff_s
            self._clock.notify(self._wake)
        if was_up:
            log.warning("mBase link on %s lost: %s", self.url, reason)

    def _read_loop(self) -> None:
        while not self._closing:
            port = self._port
            if port is None:
                with self._lock:
                    self._clock.wait(self._wake, 0.02)
                continue
            try:
                data = port.read(max(1, port.in_waiting))
            except _PORT_ERRORS as err:
                if not self._closing:
                    self._link_lost(port, f"read failed ({err})")
                continue
            if not data:
                continue
            self._counts["bytes_received"] += len(data)
            self._bytes(TO_HOST, data)
            for payload in self._decoder.feed(data):
                self._handle(payload)
            self._clock.received(len(data), TO_HOST)

    def _handle(self, payload: bytes) -> None:
        now = self._clock.now()
        try:
            report = codec.decode_report(payload)
        except CodecError as err:
            self._counts["unknown_reports"] += 1
            log.debug("ignored frame: %s", err)
            return
        if isinstance(report, MotorReport):
            self._odometry, self._wheels, self._battery = motor_state(report, now, self.config)
            self._last_report_s = now
            with self._lock:
                if self._outbox.reported(report.left_raw == 0 and report.right_raw == 0):
                    self._clock.notify(self._wake)  # ensure_stopped and close wait for it
            self._motor_event.set()
        elif isinstance(report, AnalogReport):
            self._ir = ir_state(report, now, self.config)
        for callback in list(self._subscribers):
            try:
                callback(now, report)
            except Exception:
                self._counts["callback_errors"] += 1
                log.exception("report subscriber %r failed", callback)

    def _write_loop(self) -> None:
        c = self.config
        while True:
            silent_s = None  # set when the command watchdog stops the base
            with self._lock:
                while True:
                    if self._closing and not self._outbox.pending:
                        return
                    now = self._clock.now()
                    watching = self._link_up and self._moving
                    due = self._last_command_s + c.command_timeout_s
                    if watching and now > due:
                        silent_s = now - self._last_command_s
                        self._counts["command_timeouts"] += 1
                        self._stop_locked()
                        watching = False
                    slot = self._last_sent_s + c.pacing_s
                    port = self._port
                    if port is not None and now >= slot - EPS_S:
                        command = self._outbox.next_frame(now, refresh=self._link_up)
                        if command is not None:
                            break
                        wait = self._outbox.due_s - now
                    else:
                        wait = slot - now if port is not None else 0.05
                    wait = max(0.0005, min(wait, 0.05))
                    if watching:  # wake at the command watchdog's deadline
                        wait = min(wait, max(1e-6, due - now + _PAST_S))
                    self._clock.wait(self._wake, wait)
                    if self._closing and port is None:
                        return
            data = codec.frame(codec.encode_command(command))
            try:
                write_all(port, data)
            except _PORT_ERRORS as err:
                self._link_lost(port, f"write failed ({err})")
                continue
            sent = self._clock.now()
            self._clock.sent(len(data), TO_BOARD)
            self._bytes(TO_BOARD, data)
            with self._lock:
                self._last_sent_s = sent
                self._outbox.sent(command, sent)
                self._counts["frames_sent"] += 1
                self._counts["bytes_sent"] += len(data)
                self._clock.notify(self._wake)
            if silent_s is not None:  # logged once the STOP is on the line, not before
                log.warning("no velocity for %.2f s: stopped the base", silent_s)

    def _watch_wait_s(self) -> float:
        """How long the watchdog may sleep (called with the lock held): until the first of its
        deadlines can pass, at most 1 s (it is woken early by every frame sent). Polling
        instead, every 10 ms, cost most of a simulation's steps in virtual time, and in real
        time 100 wake-ups a second, each wanting the GIL that a STOP may be waiting for."""
        c, now = self.config, self._clock.now()
        due = [now + 1.0]
        if self._link_up:
            due.append(self._last_report_s + c.report_timeout_s)
        elif self._started and self._port is None:
            due.append(self._next_attempt_s)
        return max(1e-6, min(due) - now + _PAST_S)

    def _watch_loop(self) -> None:
        c = self.config
        while not self._closing:
            with self._lock:
                self._clock.wait(self._wake, self._watch_wait_s())
                now = self._clock.now()
                up = self._link_up
                silent = up and now - self._last_report_s > c.report_timeout_s
                if silent:
                    self._counts["report_timeouts"] += 1
                    self._stop_locked()
                    self._forced_stop = True  # the caller may not replace this STOP
            if silent:
                # give the STOP its slot on the line, then drop the link and reconnect
                self._wait_sent(self._clock.now() + 2 * c.pacing_s + 0.005)
                self._link_lost(None, f"no report for more than {c.report_timeout_s:g} s")
            elif (
                not up
                and not self._closing
                and self._port is None
                and self._started
                and now >= self._next_attempt_s
            ):
                self._reconnect()

    def _reconnect(self) -> None:
        try:
            self._session_start()
        except (MBaseError, *_PORT_ERRORS) as err:
            with self._lock:
                self._backoff_s = min(self._backoff_s * 2, self.config.reconnect_max_s)
                self._next_attempt_s = self._clock.now() + self._backoff_s
            log.info(
                "reconnect to %s failed (%s); next try in %.1f s", self.url, err, self._backoff_s
            )
            return
        self._counts["reconnects"] += 1
        log.warning("mBase link on %s is back; the base stays stopped until commanded", self.url)


# PortError is re-exported for callers that only import the driver.
__all__ += ["PortError"]
