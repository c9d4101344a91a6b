"""What the driver sends: the session start, and the outbox the writer takes each frame from.

:func:`session_commands` is the session start of PROTOCOL.md, made from the driver's settings.

In the :class:`Outbox`, session and setting commands go out in the order they were queued.
Motion (TRANS_VEL, ROT_VEL, STOP) is one slot holding the newest request: a velocity not yet
sent is replaced by a newer one, and only the frames the board does not already have go out.
A STOP goes ahead of everything else and is never dropped; only a later request of the caller
replaces it. When nothing else is due, the current motion is sent again every ``refresh_s``, so
that a frame lost on the line is repaired, a lost STOP too.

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

__all__ = ["Outbox", "session_commands"]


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

    Attributes:
        last_motion_sent_s: when the last motion frame was written (clock seconds).
    """

    def __init__(self, refresh_s: float) -> None:
        self.refresh_s = refresh_s
        self.last_motion_sent_s = 0.0
        self._queue: deque[Command] = deque()
        self._motion: list[Command] = []
        self._current: tuple[Command, ...] = (Stop(),)
        self._on_wire: dict[type, Command] = {}  # last velocity frames sent, none after a stop

    @property
    def pending(self) -> bool:
        """Frames wait: queued commands, or motion not yet sent."""
        return bool(self._queue or self._motion)

    @property
    def refresh_due_s(self) -> float:
        """When the current motion is due again, if nothing else is sent."""
        return self.last_motion_sent_s + self.refresh_s

    def put(self, command: Command) -> None:
        """Queue a command, sent after those queued before it."""
        self._queue.append(command)

    def move(self, motion: tuple[Command, ...]) -> None:
        """Make ``motion`` the current motion (newest wins): it replaces whatever motion is
        pending, a pending STOP included, with the frames the board has not got yet."""
        self._current = motion
        self._motion = [m for m in motion if self._on_wire.get(type(m)) != m]

    def stop(self) -> None:
        """Make STOP the current motion; it goes out in the next slot, ahead of anything."""
        self._current = (Stop(),)
        self._motion = [Stop()]

    def restart(self, commands: list[Command]) -> None:
        """A new session: queue its ``commands``; the board has no motion frames, and the
        current motion is a STOP (refreshed as such until the caller commands again)."""
        self._queue.extend(commands)
        self._on_wire.clear()
        self._motion = []
        self._current = (Stop(),)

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
            else:
                self._on_wire[type(command)] = command
