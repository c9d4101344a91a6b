"""Errors raised by the mbase_driver package.

The tree::

    MBaseError
     ├── CodecError(MBaseError, ValueError)             a value that the wire format cannot carry
     ├── CommandError(MBaseError, ValueError)           a velocity that is not a finite number
     ├── BaseConfigError(MBaseError, ValueError)        a driver or simulator setting out of range
     ├── PortError(MBaseError, ConnectionError)         a port that cannot be opened or was lost
     │    └── LinkLostError                             lost, and not back: a STOP not delivered
     ├── BaseTimeout(MBaseError, TimeoutError)          the board did not answer in time
     │    └── StopNotConfirmed                          STOP sent, the wheels still reported turning
     └── CaptureError(MBaseError, ValueError)           a capture file that cannot be read

Every message names the port, value or file, and says what to do.
"""


class MBaseError(Exception):
    """Base of every error raised by :mod:`mbase_driver`."""


class CodecError(MBaseError, ValueError):
    """A command or report field is out of the range its wire field can carry."""


class CommandError(MBaseError, ValueError):
    """A command the driver refuses before it reaches the wire (NaN or infinite velocities)."""


class BaseConfigError(MBaseError, ValueError):
    """A configuration value of the driver or the simulated board is invalid."""


class PortError(MBaseError, ConnectionError):
    """The serial port does not exist, is not permitted, or failed while in use."""


class LinkLostError(PortError):
    """The link was lost and did not come back in time, so a STOP could not be delivered: the
    base may still be moving at its last velocity."""


class BaseTimeout(MBaseError, TimeoutError):
    """The board sent no report within the time allowed."""


class StopNotConfirmed(BaseTimeout):
    """A STOP went out, but within the time allowed no report showed both wheels at rest."""


class CaptureError(MBaseError, ValueError):
    """A raw capture file is missing, truncated or of another format."""
