"""What the driver sends: the session start, and the outbox the writer takes each frame from.

:func:`session_commands` is the session start of PROTOCOL.md, made from the driver's settings.

In the :class:`Outbox`, session and setting commands go out in the order they were queued.
Motion (TRANS_VEL, ROT_VEL, STOP) is one slot holding the newest request: a velocity not yet
sent is replaced by a newer one, and only the frames the board does not already have go out.
A STOP goes ahead of everything else and is never dropped; only a later request of the caller
replaces it. When nothing else is due, the current motion is sent again every ``refresh_s``, so
that a frame lost on the line is repaired, a lost STOP too.

A STOP is not trusted until the board's reports show it: it is repeated, ahead of the queue,
until a motor report shows both wheels at rest (:meth:`Outbox.reported`). The first
:data:`STOP_BURST` go out in consecutive slots (on a line that corrupts one frame in four, one
of five is lost within 75 ms less than once in a thousand), then the gap doubles up to
``refresh_s``, where the refresh takes over: the repeats are bounded by the refresh's rate, and
last until the reports confirm the stop or the caller commands motion again. The report that
confirms is the second motor report decoded after the first STOP went out, or a later one: the
first may have left the board before the STOP arrived.

Pure state: no threads, no I/O, no clock (times are passed in). Not thread-safe: the driver's
lock guards it.
"""

import math
from collections import deque

from mbase_driver.clock import EPS_S
from mbase_driver.codec import (
    Command,
    EnableMotors,
    OpenController,
    RotVel,
    SetAnalog,
    SetDriftFactor,
    SetPidD,
    SetPidI,
    SetPidP,
    SetRobotWheel,
    SetRobotWidth,
    SetRotAccel,
    SetTransAccel,
    Stop,
    TransVel,
)
from mbase_driver.config import BaseConfig

__all__ = ["STOP_BURST", "Outbox", "session_commands"]

STOP_BURST = 4  # STOPs in consecutive slots before the repeats back off
_MIN_GAP_S = 0.005  # the repeats' first gap when there is no pacing (pacing_s = 0)


def session_commands(config: BaseConfig) -> list[Command]:
    """The session start: open the controller, stop, send the settings, enable the motors and
    the IR reports. SI settings are rounded to the wire's whole mm, mm/s^2 and degrees.

    Args:
        config: the driver's settings.

    Returns:
        The commands, in the order they are sent.
    """
    c = config
    return [
        OpenController(),
        Stop(),
        SetTransAccel(round(c.trans_accel_m_s2 * 1000)),
        SetRotAccel(round(math.degrees(c.rot_accel_rad_s2))),
        SetDriftFactor(c.drift_factor),
        SetRobotWidth(round(c.wheelbase_m * 1000)),
        SetRobotWheel(round(c.wheel_diameter_m * 1000)),
        SetPidP(c.pid_p),
        SetPidD(c.pid_d),
        SetPidI(c.pid_i),
        EnableMotors(1),
        SetAnalog(1),
    ]


class Outbox:
    """The frames waiting for the writer, and the motion to refresh.

    Args:
        refresh_s: resend the current motion when none was sent for this long.
        pacing_s: the writer's slot: the first gap between repeated STOPs.

    Attributes:
        last_motion_sent_s: when the last motion frame was written (clock seconds).
        at_rest: the reports confirmed the last STOP, and no motion was commanded since.
        stops_sent: STOP frames written, first ones and repeats.
    """

    def __init__(self, refresh_s: float, pacing_s: float = 0.015) -> None:
        self.refresh_s = refresh_s
        self.pacing_s = pacing_s
        self.last_motion_sent_s = 0.0
        self.at_rest = False
        self.stops_sent = 0
        self._queue: deque[Command] = deque()
        self._motion: list[Command] = []
        self._current: tuple[Command, ...] = (Stop(),)
        self._on_wire: dict[type, Command] = {}  # last velocity frames sent, none after a stop
        # the STOP waiting for the reports to confirm it
        self._stop_open = False
        self._stop_count = 0  # its STOP frames written so far
        self._stop_next_s = math.inf  # when the next repeat is due
        self._reports_after_stop = 0  # motor reports since its first STOP was written

    @property
    def pending(self) -> bool:
        """Frames wait: queued commands, or motion not yet sent."""
        return bool(self._queue or self._motion)

    @property
    def refresh_due_s(self) -> float:
        """When the current motion is due again, if nothing else is sent."""
        return self.last_motion_sent_s + self.refresh_s

    @property
    def due_s(self) -> float:
        """When a frame is due next, if nothing is queued: a STOP repeat, or the refresh."""
        return min(self.refresh_due_s, self._stop_next_s if self._stop_open else math.inf)

    @property
    def stop_unconfirmed(self) -> bool:
        """A STOP waits for the reports to show the wheels at rest (it is being repeated)."""
        return self._stop_open

    def put(self, command: Command) -> None:
        """Queue a command, sent after those queued before it."""
        self._queue.append(command)

    def move(self, motion: tuple[Command, ...]) -> None:
        """Make ``motion`` the current motion (newest wins): it replaces whatever motion is
        pending, a pending STOP included, with the frames the board has not got yet."""
        self._current = motion
        self._motion = [m for m in motion if self._on_wire.get(type(m)) != m]
        self._stop_open = False  # the caller's newer request: no STOP to confirm
        if any(m.value != 0 for m in motion if isinstance(m, TransVel | RotVel)):
            self.at_rest = False

    def stop(self) -> None:
        """Make STOP the current motion; it goes out in the next slot, ahead of anything, and
        is repeated until the reports confirm it (unless they already did, and no motion was
        commanded since)."""
        self._current = (Stop(),)
        self._motion = [Stop()]
        if not (self._stop_open or self.at_rest):
            self._open_stop()

    def _open_stop(self) -> None:
        self._stop_open = True
        self._stop_count = 0
        self._stop_next_s = math.inf  # due only once the first has gone out
        self._reports_after_stop = 0

    def reported(self, at_rest: bool) -> bool:
        """A motor report was decoded; ``at_rest``: it shows both wheels at zero speed.

        Returns:
            True if this report confirms the STOP (its repeats end, :attr:`at_rest` is set).
        """
        if not self._stop_open:
            if not at_rest:
                self.at_rest = False  # moving after all: whatever moved it, it is not at rest
            return False
        if self._stop_count == 0:
            return False  # the STOP has not gone out yet
        self._reports_after_stop += 1
        if at_rest and self._reports_after_stop >= 2:
            self._stop_open = False
            self.at_rest = True
            return True
        return False

    def restart(self, commands: list[Command]) -> None:
        """A new session: queue its ``commands``; the board has no motion frames, and the
        current motion is a STOP (refreshed as such until the caller commands again), which
        the reports must confirm: the session's own STOP (in ``commands``) counts as its
        first, the repeats follow once the link is up."""
        self._queue.extend(commands)
        self._on_wire.clear()
        self._motion = []
        self._current = (Stop(),)
        self.at_rest = False
        self._open_stop()

    def drop(self) -> None:
        """The link is lost: forget everything not yet sent (the current motion stays)."""
        self._queue.clear()
        self._motion = []

    def next_frame(self, now: float, refresh: bool) -> Command | None:
        """The frame for this slot, taken out of the outbox; None if nothing is due.

        Args:
            now: the time of the slot, clock seconds.
            refresh: the current motion may be resent (the link is up).
        """
        if self._motion and isinstance(self._motion[0], Stop):
            return self._motion.pop(0)
        if refresh and self._stop_open and now >= self._stop_next_s - EPS_S:
            return Stop()  # a repeat, ahead of the queue
        if self._queue:
            return self._queue.popleft()
        if self._motion:
            return self._motion.pop(0)
        if refresh and now - self.last_motion_sent_s >= self.refresh_s - EPS_S:
            self._motion = list(self._current)
            return self._motion.pop(0)
        return None

    def sent(self, command: Command, stamp_s: float) -> None:
        """``command`` (a frame from :meth:`next_frame`) was written at ``stamp_s``."""
        if isinstance(command, TransVel | RotVel | Stop):
            self.last_motion_sent_s = stamp_s
            if isinstance(command, Stop):
                self._on_wire.clear()
                self.stops_sent += 1
                if self._stop_open:
                    self._stop_count += 1
                    self._stop_next_s = stamp_s + self._stop_gap_s(self._stop_count)
            else:
                self._on_wire[type(command)] = command

    def _stop_gap_s(self, count: int) -> float:
        """The gap after the ``count``-th STOP: one slot for the first :data:`STOP_BURST`, then
        doubling, at most ``refresh_s``."""
        slot = max(self.pacing_s, _MIN_GAP_S)
        return min(self.refresh_s, slot * 2 ** max(0, count - STOP_BURST + 1))
