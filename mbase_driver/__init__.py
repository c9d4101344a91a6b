"""Driver of the MoviRobotics mBase-MR5 base over RS232, and a simulated board.

* :mod:`mbase_driver.codec`: the wire format, pure (frames, commands, reports, a stream decoder).
* :class:`MBase`: the driver (session, pacing, coalescing, watchdogs, reconnects).
* :class:`SimulatedBoard`: the board, over a pseudo-terminal, with fault injection.
* :mod:`mbase_driver.capture`: raw byte capture and its replay.
* :mod:`mbase_driver.clock`: real time, and virtual time in lock-step for simulations.

Errors derive from :class:`MBaseError` (see :mod:`mbase_driver.errors`).
"""

from mbase_driver.clock import Clock, VirtualClock
from mbase_driver.config import BaseConfig, SimBoardConfig
from mbase_driver.driver import MBase, ReportCallback
from mbase_driver.errors import (
    BaseConfigError,
    BaseTimeout,
    CaptureError,
    CodecError,
    CommandError,
    MBaseError,
    PortError,
)
from mbase_driver.sim_board import Faults, IrReading, SimulatedBoard
from mbase_driver.sim_kinematics import Pose2D
from mbase_driver.state import BatteryState, IrState, LinkStats, Odometry, WheelSpeeds

__all__ = [
    "BaseConfig",
    "BaseConfigError",
    "BaseTimeout",
    "BatteryState",
    "CaptureError",
    "Clock",
    "CodecError",
    "CommandError",
    "Faults",
    "IrReading",
    "IrState",
    "LinkStats",
    "MBase",
    "MBaseError",
    "Odometry",
    "PortError",
    "Pose2D",
    "ReportCallback",
    "SimBoardConfig",
    "SimulatedBoard",
    "VirtualClock",
    "WheelSpeeds",
]
