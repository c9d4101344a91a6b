"""The robot: world, simulation, perception glue, mission and the `mailbot` command line.

Errors derive from :class:`navigation.NavigationError` (see :mod:`navigation.errors`).
"""

from navigation.config import Config, TextureConfig, load_config
from navigation.errors import ConfigError, DatasetWriteError, NavigationError

__all__ = [
    "Config",
    "ConfigError",
    "DatasetWriteError",
    "NavigationError",
    "TextureConfig",
    "load_config",
]
