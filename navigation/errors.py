"""Errors raised by the navigation package.

The tree::

    NavigationError
     ├── ConfigError(NavigationError, ValueError)    a bad mailbot.toml key or value
     ├── UsageError(NavigationError, ValueError)     a command-line or call argument out of range
     │    └── ArgumentTypeError(UsageError, TypeError)  an argument of the wrong type
     ├── DatasetError(NavigationError, ValueError)   a data set to evaluate that cannot be used
     ├── DatasetWriteError(NavigationError, OSError) a data set, run folder or report that
     │                                               cannot be written
     ├── WorldError(NavigationError, ValueError)     a map file that cannot be used
     ├── InvalidTransition(NavigationError, ValueError)  an event the mission's table does not
     │                                                   allow in its state (a bug, not input)
     ├── QueueError(NavigationError, ValueError)     a delivery request or database the queue
     │                                               refuses
     ├── CameraError(NavigationError, OSError)       a camera source that cannot be opened, or
     │                                               that stopped delivering frames
     └── DaemonError(NavigationError, RuntimeError)  the daemon cannot start or go on
"""


class NavigationError(Exception):
    """Base of every error raised by :mod:`navigation`."""


class ConfigError(NavigationError, ValueError):
    """A configuration file, key or value that cannot be used."""


class DatasetError(NavigationError, ValueError):
    """A folder of images to evaluate that cannot be used: empty, a labels file that is not
    JSON lines, names a missing image or has a malformed field."""


class DatasetWriteError(NavigationError, OSError):
    """A file or folder that navigation writes (a simulated data set, a run folder, a report)
    cannot be written where it was asked to go."""


class UsageError(NavigationError, ValueError):
    """An argument out of range: a frame count, a seed, a duration."""


class ArgumentTypeError(UsageError, TypeError):
    """An argument of the wrong type: a float where a whole number of pixels is needed, a
    legacy ``RandomState`` where a ``numpy.random.Generator`` is. Also a :class:`TypeError`,
    so callers that catch that still do."""


class WorldError(NavigationError, ValueError):
    """A map file that is missing, not TOML, or has a missing or contradictory field."""


class InvalidTransition(NavigationError, ValueError):
    """An event that the mission's table does not allow in the current state."""


class QueueError(NavigationError, ValueError):
    """The delivery queue refused a request: an unknown recipient, an unknown job, a state
    change its table does not allow, or a database it cannot use (named, with what to do)."""


class CameraError(NavigationError, OSError):
    """A camera source (a V4L2 device, a video file, a folder of images, a URL) that cannot be
    opened, delivers frames of another size than its camera model, or stopped delivering them
    (named, with what to do)."""


class RecordError(NavigationError, OSError):
    """A recording that cannot be written (its file, its writer's thread) or read (not MCAP,
    not a mailbot recording), named, with what to do."""


class DaemonError(NavigationError, RuntimeError):
    """The onboard daemon cannot start or go on: its base, camera, database or service manager
    (named, with what to do)."""
