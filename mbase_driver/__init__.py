"""Driver of the MoviRobotics mBase-MR5 base over RS232, and a simulated board.

* :mod:`mbase_driver.codec`: the wire format, pure (frames, commands, reports, a stream decoder).
* :class:`MBase`: the driver (session, pacing, coalescing, watchdogs, reconnects).
* :class:`SimulatedBoard`: the board, over a pseudo-terminal, with fault injection.
* :class:`Passthrough`: a relay of the base's port to a pseudo-terminal, every byte tapped (a
  drive by another program recorded), STOP whenever that program goes.
* :mod:`mbase_driver.capture`: raw byte capture and its replay.
* :mod:`mbase_driver.clock`: real time, and virtual time in lock-step for simulations.

Errors derive from :class:`MBaseError` (see :mod:`mbase_driver.errors`).

The driver, the clock and the simulator (:class:`MBase`, :class:`Clock`,
:class:`VirtualClock`, :class:`SimulatedBoard`, :class:`Faults`, :class:`IrReading`,
:class:`Pose2D`) are imported on first use: the driver on a robot never loads the simulator
(nor numpy, which only the simulator needs), and a program that only reads the configuration
(``mailbot config``) loads neither pyserial nor the threads.
"""

import importlib
from typing import TYPE_CHECKING

from mbase_driver.config import BaseConfig, SimBoardConfig
from mbase_driver.errors import (
    BaseConfigError,
    BaseTimeout,
    CaptureError,
    CodecError,
    CommandError,
    LinkLostError,
    MBaseError,
    PortError,
    StopNotConfirmed,
)
from mbase_driver.state import BatteryState, IrState, LinkStats, Odometry, WheelSpeeds

if TYPE_CHECKING:  # for type checkers and editors; at run time, __getattr__ below
    from mbase_driver.clock import Clock, VirtualClock
    from mbase_driver.driver import MBase, ReportCallback
    from mbase_driver.passthrough import Passthrough
    from mbase_driver.sim_board import Faults, IrReading, SimulatedBoard
    from mbase_driver.sim_kinematics import Pose2D

_LAZY = {
    **dict.fromkeys(("Clock", "VirtualClock"), "mbase_driver.clock"),
    **dict.fromkeys(("MBase", "ReportCallback"), "mbase_driver.driver"),
    "Passthrough": "mbase_driver.passthrough",
    **dict.fromkeys(("Faults", "IrReading", "SimulatedBoard"), "mbase_driver.sim_board"),
    "Pose2D": "mbase_driver.sim_kinematics",
}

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
    "LinkLostError",
    "LinkStats",
    "MBase",
    "MBaseError",
    "Odometry",
    "Passthrough",
    "PortError",
    "Pose2D",
    "ReportCallback",
    "SimBoardConfig",
    "SimulatedBoard",
    "StopNotConfirmed",
    "VirtualClock",
    "WheelSpeeds",
]


def __getattr__(name: str) -> object:
    """Import a driver, clock or simulator name on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
