"""A drive recorded from the bytes of the base's link and the camera's frames, for ``mailbot
record`` (a drive done by hand through :class:`mbase_driver.passthrough.Passthrough`): what the
driver would make of the bytes (odometry, IR, battery, the commands in force), on the
recording's channels, with the time of each from the recording's start.

:class:`DriveRecorder` is a tap of the relay (its threads call it, each direction from its
own); :class:`FrameRecorder` wraps the camera source the grabber opens, so every frame it reads
is recorded from the grabber's thread.
"""

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from mbase_driver import BaseConfig, codec
from mbase_driver.capture import TO_BOARD, TO_HOST
from mbase_driver.codec import AnalogReport, FrameDecoder, MotorReport, RotVel, Stop, TransVel
from mbase_driver.errors import CodecError
from mbase_driver.state import ir_state, motor_state
from navigation.geometry import Pose, compose, invert
from navigation.record.writer import Recording

__all__ = ["DriveRecorder", "FrameRecorder"]

_BATTERY_PERIOD_S = 1.0


class DriveRecorder:
    """The relay's bytes as the recording's messages: a tap of the relay, called on its
    threads, each direction from its own (each decoder, and what it keeps, is one thread's).

    Args:
        recording: where the messages go.
        config: the driver's settings (wheel order, yaw-rate sign, wheelbase, IR threshold).
        zero_s: the recording's start, ``time.monotonic()`` seconds (mission time 0).
        start: the robot's pose in the map at the first motor report.
        truth: the robot's true pose in the map now (simulation), or None.
    """

    def __init__(
        self,
        recording: Recording,
        config: BaseConfig,
        zero_s: float,
        start: Pose,
        truth: Callable[[], Pose] | None = None,
    ) -> None:
        self.recording = recording
        self.config = config
        self.zero_s = zero_s
        self.start = start
        self.truth = truth
        self._decoders = {TO_BOARD: FrameDecoder(), TO_HOST: FrameDecoder()}
        self.undecodable = {TO_BOARD: 0, TO_HOST: 0}  # whole frames that are no command/report
        self._v_m_s = 0.0
        self._w_rad_s = 0.0
        self._origin: Pose | None = None  # the odometry's origin in the map
        self._battery_t_s = -math.inf

    def __call__(self, stamp_s: float, direction: bytes, data: bytes) -> None:
        t_s = stamp_s - self.zero_s
        self.recording.serial(t_s, direction, data)
        for payload in self._decoders[direction].feed(data):
            try:
                if direction == TO_BOARD:
                    self._command(t_s, codec.decode_command(payload))
                else:
                    self._report(t_s, stamp_s, codec.decode_report(payload))
            except CodecError:
                self.undecodable[direction] += 1

    def _command(self, t_s: float, command: object) -> None:
        if isinstance(command, TransVel):
            self._v_m_s = command.value / 1000  # mm/s
        elif isinstance(command, RotVel):
            self._w_rad_s = math.radians(command.value)  # deg/s
        elif isinstance(command, Stop):
            self._v_m_s = self._w_rad_s = 0.0
        else:
            return
        self.recording.cmd_vel(t_s, self._v_m_s, self._w_rad_s)

    def _report(self, t_s: float, stamp_s: float, report: object) -> None:
        rec = self.recording
        if isinstance(report, MotorReport):
            odometry, _, battery = motor_state(report, stamp_s, self.config)
            odom = Pose(odometry.x_m, odometry.y_m, odometry.yaw_rad)
            if self._origin is None:  # the board's odometry goes on from where it is
                self._origin = compose(self.start, invert(odom))
            rec.pose("/odom", t_s, compose(self._origin, odom))
            if self.truth is not None:
                rec.pose("/truth", t_s, self.truth())
            if t_s - self._battery_t_s >= _BATTERY_PERIOD_S:
                self._battery_t_s = t_s
                rec.battery(t_s, battery.volts)
        elif isinstance(report, AnalogReport):
            rec.ir(t_s, ir_state(report, stamp_s, self.config))


class FrameRecorder:
    """Every frame the grabber reads, to the recording, from the grabber's thread: the source
    the grabber opens is wrapped (:meth:`opener`), so no frame is missed and none is taken
    twice. Frames before :meth:`record` (the first, which shows that the camera works) are
    not recorded."""

    def __init__(self, size_px: tuple[int, int]) -> None:
        self.size_px = size_px
        self._recording: Recording | None = None
        self._zero_s = 0.0
        self._seq = 0

    def record(self, recording: Recording, zero_s: float) -> None:
        """Record the frames from now on, stamped from ``zero_s`` (``time.monotonic()``)."""
        self._zero_s = zero_s
        self._recording = recording

    def opener(self, open_: Callable[[], Any]) -> Callable[[], Any]:
        """``open_``, its source wrapped."""
        return lambda: _Tee(open_(), self)

    def take(self, image: np.ndarray) -> None:
        recording = self._recording
        width, height = self.size_px
        # a frame of another size stops the grabber (its error says what to do): not recorded
        if recording is None or image.shape[:2] != (height, width):
            return
        recording.image(time.monotonic() - self._zero_s, image, self._seq)
        self._seq += 1


class _Tee:
    """A frame source whose frames also go to :class:`FrameRecorder` (the source's own shape)."""

    def __init__(self, source: Any, frames: FrameRecorder) -> None:
        self.source = source
        self.frames = frames
        self.finite = getattr(source, "finite", False)

    def read(self) -> tuple[bool, np.ndarray | None]:
        ok, image = self.source.read()
        if ok and image is not None:
            self.frames.take(image)
        return ok, image

    def release(self) -> None:
        self.source.release()
