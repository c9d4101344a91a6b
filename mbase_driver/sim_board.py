"""A simulated mBase IOM board that speaks the wire protocol over a pseudo-terminal.

The board owns the master side of a pty; the driver opens the slave side by its path with
pyserial, exactly as it opens ``/dev/ttyUSB0``. A stable symlink (:attr:`SimulatedBoard.port`)
points at the current slave, so a driver can reconnect after a simulated disconnect, when the
board comes back on a new pty.

One thread (``mbase-sim-board``) reads commands, steps the kinematics and sends motor reports
(and IR reports once SET_ANALOG 1 arrived) at the configured rate; motor reports flow from the
start, before any session, as the session start of PROTOCOL.md expects.

Faults: :meth:`SimulatedBoard.set_faults` flips bits, drops or delays bytes (each direction),
or silences the board; :meth:`SimulatedBoard.disconnect` closes the pty and comes back later.

:func:`open_sim_url` is the ``sim://`` handler of :data:`mbase_driver.link.URL_HANDLERS`.
"""

import contextlib
import logging
import math
import os
import tempfile
import threading
import tty
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mbase_driver import codec
from mbase_driver.capture import TO_BOARD, TO_HOST
from mbase_driver.clock import EPS_S, Clock
from mbase_driver.codec import (
    BATTERY_V_PER_COUNT,
    WHEEL_MM_S_PER_RAW,
    AnalogReport,
    Command,
    EnableMotors,
    FrameDecoder,
    MotorReport,
    ResetOrigo,
    RotVel,
    SetAnalog,
    SetDriftFactor,
    SetOdom,
    SetRobotWheel,
    SetRobotWidth,
    SetTransAccel,
    Stop,
    TransVel,
)
from mbase_driver.config import SimBoardConfig
from mbase_driver.errors import CodecError, PortError
from mbase_driver.link import Endpoint
from mbase_driver.sim_kinematics import Kinematics, Pose2D

__all__ = ["Faults", "IrReading", "SimulatedBoard", "open_sim_url"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Faults:
    """Faults to inject; probabilities are per byte.

    Attributes:
        flip_prob: chance that a byte has one random bit flipped.
        drop_prob: chance that a byte is lost.
        delay_s: extra latency of every byte the board sends.
        silent: the board sends nothing (it still obeys what it receives).
        deaf: the board ignores everything it receives.
        to_host: apply flips and drops to the bytes the board sends.
        to_board: apply flips and drops to the bytes the board receives.
    """

    flip_prob: float = 0.0
    drop_prob: float = 0.0
    delay_s: float = 0.0
    silent: bool = False
    deaf: bool = False
    to_host: bool = True
    to_board: bool = True


@dataclass(frozen=True)
class IrReading:
    """Three analog IR readings (raw 12-bit counts) and two digital IR flags."""

    analog_raw: tuple[int, int, int] = (200, 200, 200)
    digital: tuple[int, int] = (0, 0)


@dataclass(frozen=True)
class ReceivedCommand:
    """A command the board received, with its monotonic arrival time."""

    stamp_s: float
    command: Command


class _Pty:
    """A pseudo-terminal pair whose master is non-blocking."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)

    def close(self) -> None:
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)


class SimulatedBoard:
    """The simulated board; a context manager. Start it, then open :attr:`port` with the driver.

    Args:
        cfg: simulation settings.
        ir_source: world model callback, true pose -> :class:`IrReading`.
        start_pose: the robot's true pose at the start (the board's odometry starts at zero).
    """

    def __init__(
        self,
        cfg: SimBoardConfig = SimBoardConfig(),
        ir_source: Callable[[Pose2D], IrReading] | None = None,
        start_pose: Pose2D = Pose2D(0.0, 0.0, 0.0),
        clock: Clock | None = None,
    ) -> None:
        self.cfg = cfg
        self._clock = clock or Clock()
        self._ir_source = ir_source or (lambda pose: IrReading())
        self._kin = Kinematics(cfg)
        self._kin.set_true_pose(start_pose)
        self._lock = threading.Lock()
        self._rng = np.random.default_rng(cfg.seed + 1)
        self._faults = Faults()
        self._dir = Path(tempfile.mkdtemp(prefix="mailbot-sim-"))
        self._link = self._dir / "tty"
        self._pty: _Pty | None = None
        self._decoder = FrameDecoder()
        self._analog_on = False
        self._out: deque[tuple[float, bytes]] = deque()
        self._received: list[ReceivedCommand] = []
        self._bad_commands = 0
        self._reports_sent = 0
        self._down_until = 0.0
        self._stop = threading.Event()
        # stop() writes here to wake the board's wait at once: a caller that takes part in
        # virtual time holds time still while it joins, so a wait for a deadline never ends
        self._wake: tuple[int, int] | None = None
        self._joined = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._dt = 1.0 / cfg.physics_rate_hz
        self._next_step_s = self._clock.now()

    # --- life cycle -----------------------------------------------------------------------

    @property
    def port(self) -> str:
        """Path the driver opens: a symlink to the current pty slave."""
        return str(self._link)

    def start(self) -> "SimulatedBoard":
        if self._thread is not None:
            return self
        self._wake = os.pipe()
        os.set_blocking(self._wake[0], False)
        self._connect()
        self._thread = threading.Thread(target=self._run, name="mbase-sim-board", daemon=True)
        self._thread.start()
        self._joined.wait(2.0)  # on the clock before anyone can let time run on
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the board thread and close the pty (idempotent)."""
        self._stop.set()
        if self._wake is not None:
            with contextlib.suppress(OSError):
                os.write(self._wake[1], b"!")
        if self._thread is not None:
            self._thread.join(timeout_s)
        with self._lock:
            self._close_pty()
        if self._wake is not None and not (self._thread and self._thread.is_alive()):
            for fd in self._wake:
                with contextlib.suppress(OSError):
                    os.close(fd)
            self._wake = None
        with contextlib.suppress(OSError):
            self._link.unlink()
        with contextlib.suppress(OSError):
            self._dir.rmdir()
        if self._error is not None:
            raise PortError(f"simulated board failed: {self._error}") from self._error

    def __enter__(self) -> "SimulatedBoard":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _connect(self) -> None:
        self._pty = _Pty()
        tmp = self._dir / "tty.new"
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        tmp.symlink_to(self._pty.path)
        tmp.replace(self._link)
        self._decoder = FrameDecoder()
        log.info("simulated mBase board on %s (%s)", self._link, self._pty.path)

    def _close_pty(self) -> None:
        if self._pty is not None:
            self._pty.close()
            self._pty = None

    # --- what tests and the world see ------------------------------------------------------

    def set_faults(self, faults: Faults) -> None:
        with self._lock:
            self._faults = faults

    def disconnect(self, down_s: float) -> None:
        """Close the pty now and come back on a new one after ``down_s`` seconds."""
        with self._lock:
            self._close_pty()
            with contextlib.suppress(OSError):
                self._link.unlink()
            self._down_until = self._clock.now() + down_s
            self._out.clear()

    def true_pose(self) -> Pose2D:
        """The robot's true pose now."""
        with self._lock:
            self._catch_up(self._clock.now())
            return self._kin.true_pose()

    def place(self, pose: Pose2D) -> None:
        """Put the robot at ``pose``, as someone carrying it there would (its odometry does
        not see the move)."""
        with self._lock:
            self._catch_up(self._clock.now())
            self._kin.set_true_pose(pose)

    def odometry(self) -> Pose2D:
        """The board's own odometry, in SI, before the wire rounds it."""
        with self._lock:
            x, y, th = self._kin.odom
        return Pose2D(x / 1000, y / 1000, math.atan2(math.sin(th), math.cos(th)))

    def wheel_speeds_m_s(self) -> tuple[float, float]:
        with self._lock:
            left, right = self._kin.wheel_speeds_mm_s()
        return left / 1000, right / 1000

    def battery_v(self) -> float:
        with self._lock:
            return self._kin.battery_v

    def received(self) -> list[ReceivedCommand]:
        """Every command received so far, in order."""
        with self._lock:
            return list(self._received)

    @property
    def bad_commands(self) -> int:
        return self._bad_commands + self._decoder.stats.bad_checksum

    @property
    def moving(self) -> bool:
        with self._lock:
            return any(abs(w) > 1e-9 for w in self._kin.wheel_rev_s)

    # --- the board's loop -----------------------------------------------------------------

    def _run(self) -> None:
        try:
            with self._clock.participant():
                self._joined.set()
                self._loop()
        except BaseException as err:  # reported by stop()
            log.exception("simulated board thread failed")
            # without its traceback (logged above): its frames hold this board, a cycle that
            # only the collector would free
            self._error = err.with_traceback(None)

    def _catch_up(self, now: float) -> None:
        """Step the kinematics up to ``now`` in fixed steps (called with the lock held), so
        that the motion is the same whoever asks and when."""
        while self._next_step_s <= now:
            self._kin.step(self._dt)
            self._next_step_s += self._dt

    def _loop(self) -> None:
        period = 1.0 / self.cfg.report_rate_hz
        now = self._clock.now()
        # the first report one period after the start: a driver opening the port at the start
        # then always hears the same first report (in virtual time, the same run every time)
        next_report = now + period
        with self._lock:
            self._next_step_s = now
        while not self._stop.is_set():
            now = self._clock.now()
            with self._lock:
                pty = self._pty
                if pty is None and self._down_until and now >= self._down_until:
                    self._down_until = 0.0
                    self._connect()
                    pty = self._pty
                self._catch_up(now)
                if now >= next_report - EPS_S:
                    next_report += period
                    if next_report < now:
                        next_report = now + period
                    if pty is not None and not self._faults.silent:
                        self._queue_reports(now)
                self._flush(now)
                # in real time the kinematics step at their rate, for whoever looks at the
                # truth; in virtual time they catch up when asked
                due = [next_report, *((self._out[0][0],) if self._out else ())]
                if not self._clock.virtual:
                    due.append(self._next_step_s)
                if pty is None:
                    due.append(self._down_until or now + 0.01)
            if pty is None:
                self._clock.sleep(max(0.0, min(due) - now))
                continue
            try:
                fds = [pty.master, self._wake[0]]  # the second, readable once stop() is called
                ready = self._clock.wait_readable(fds, max(0.0, min(due) - now))
            except (OSError, ValueError):
                continue  # the pty was closed under us by disconnect()
            if pty.master in ready:
                self._read(pty)

    def _read(self, pty: _Pty) -> None:
        try:
            data = os.read(pty.master, 4096)
        except BlockingIOError:
            return
        except OSError:
            return  # EIO: nobody holds the slave open right now
        self._clock.received(len(data), TO_BOARD)
        with self._lock:
            self._catch_up(self._clock.now())  # commands act from the moment they arrive
            faults = self._faults
            if faults.deaf:
                return
            if faults.to_board:
                data = self._corrupt(data, faults)
            for payload in self._decoder.feed(data):
                try:
                    command = codec.decode_command(payload)
                except CodecError as err:
                    self._bad_commands += 1
                    log.debug("simulated board ignores %s", err)
                    continue
                self._received.append(ReceivedCommand(self._clock.now(), command))
                self._apply(command)

    def _apply(self, c: Command) -> None:
        k = self._kin
        if isinstance(c, TransVel):
            k.target_mm_s = float(c.value)
            k.stopping = False
        elif isinstance(c, RotVel):
            k.target_deg_s = float(c.value)
            k.stopping = False
        elif isinstance(c, Stop):
            k.target_mm_s = k.target_deg_s = 0.0
            k.stopping = True
        elif isinstance(c, SetTransAccel):
            k.accel_mm_s2 = float(min(c.value, 1500))
        elif isinstance(c, EnableMotors):
            k.motors_enabled = bool(c.value)
        elif isinstance(c, SetRobotWheel):
            k.board_wheel_mm = float(max(c.value, 1))
        elif isinstance(c, SetRobotWidth):
            k.board_width_mm = float(max(c.value, 1))
        elif isinstance(c, SetDriftFactor):
            k.drift_factor = c.value
        elif isinstance(c, SetAnalog):
            self._analog_on = bool(c.value)
        elif isinstance(c, ResetOrigo):
            k.set_odometry(0, 0, 0)
        elif isinstance(c, SetOdom):
            k.set_odometry(c.x_mm, c.y_mm, c.heading_deg)
        # OPEN/CLOSE_CONTROLLER, PID gains, sonar, rotational acceleration: accepted, no effect

    def _queue_reports(self, now: float) -> None:
        k = self._kin
        left, right = k.wheel_speeds_mm_s()
        heading = round(math.degrees(math.atan2(math.sin(k.odom[2]), math.cos(k.odom[2]))))
        motor = MotorReport(
            y_mm=round(k.odom[1]),
            x_mm=round(k.odom[0]),
            heading_deg=heading,
            left_raw=int(np.clip(round(left / WHEEL_MM_S_PER_RAW), -32768, 32767)),
            right_raw=int(np.clip(round(right / WHEEL_MM_S_PER_RAW), -32768, 32767)),
            battery_raw=int(np.clip(round(k.battery_v / BATTERY_V_PER_COUNT), 0, 4095)),
        )
        payloads = [codec.encode_report(motor)]
        if self._analog_on:
            ir = self._ir_source(k.true_pose())
            payloads.append(codec.encode_report(AnalogReport(ir.analog_raw, ir.digital)))
        data = b"".join(codec.frame(p) for p in payloads)
        if self._faults.to_host:
            data = self._corrupt(data, self._faults)
        self._out.append((now + self._faults.delay_s, data))
        self._reports_sent += 1

    def _flush(self, now: float) -> None:
        if self._pty is None:
            return
        # with the clock's slack: a delayed report is due at now + delay_s, off the virtual
        # clock's microsecond grid, and the board wakes at the grid point just before it
        while self._out and self._out[0][0] <= now + EPS_S:
            _, data = self._out.popleft()
            try:
                self._clock.sent(os.write(self._pty.master, data), TO_HOST)
            except BlockingIOError:
                pass  # nobody reads: a serial line loses the bytes too
            except OSError:
                self._out.clear()
                return

    def _corrupt(self, data: bytes, faults: Faults) -> bytes:
        if not data or (faults.flip_prob <= 0 and faults.drop_prob <= 0):
            return data
        arr = np.frombuffer(data, dtype=np.uint8).copy()
        if faults.flip_prob > 0:
            flips = self._rng.random(len(arr)) < faults.flip_prob
            bits = self._rng.integers(0, 8, len(arr)).astype(np.uint8)
            arr[flips] ^= (np.uint8(1) << bits[flips]).astype(np.uint8)
        if faults.drop_prob > 0:
            arr = arr[self._rng.random(len(arr)) >= faults.drop_prob]
        return arr.tobytes()


def open_sim_url(url: str, clock: Clock, sim_config: SimBoardConfig | None = None) -> Endpoint:
    """The ``sim://`` handler of :mod:`mbase_driver.link`: start a board in this process.

    Args:
        url: ``sim://`` (anything after it is ignored).
        clock: the clock the board runs on.
        sim_config: the board's settings (default settings if None).

    Returns:
        The board's pty link to open, and the board, which the driver stops when it closes.
    """
    board = SimulatedBoard(sim_config or SimBoardConfig(), clock=clock)
    return Endpoint(board.start().port, board)
