"""The ``mailbot`` command: one subcommand group per capability.

Which module holds which command (each adds its parsers and handlers with ``add_parsers``):

* :mod:`navigation.cli.texture`: ``texture report``, ``texture train``, ``texture classify``.
* :mod:`navigation.cli.datasets`: ``sim dataset``.
* :mod:`navigation.cli.base`: ``base sim``, ``base status``, ``base drive``, ``base replay``.
* :mod:`navigation.cli.camera`: ``calibrate``, ``measure``.
* :mod:`navigation.cli.evaluate`: ``eval positioning``, ``eval doorplates``.
* :mod:`navigation.cli.read`: ``read``.
* :mod:`navigation.cli.replay`: ``replay``, ``export`` (reading recordings).
* :mod:`navigation.cli.simulate`: ``mission diagram``, ``simulate``.
* :mod:`navigation.cli.queue`: ``queue add``, ``queue list``, ``queue show``, ``queue cancel``,
  ``robot homed``.
* :mod:`navigation.cli.serve`: ``serve`` (the onboard daemon, its HTTP API and page).
* :mod:`navigation.cli.token`: ``token create``, ``token list``, ``token revoke``.
* :mod:`navigation.cli.record`: ``record`` (a drive done by hand, recorded through a relay).
* this module: ``config``; and what every command shares: it parses, loads the configuration,
  dispatches, and turns the packages' errors into one ``error: ...`` line on stderr and a
  non-zero exit code (a traceback only with ``--debug``).
* :mod:`navigation.cli._common`: the argument types, :func:`~navigation.cli._common.emit`,
  progress bars and camera files the commands share.

The command starts at once: no module of :mod:`navigation.cli` imports the library at module
level, and the configuration is loaded only once argparse is done (``--help`` exits there).

Exit codes: 0 success, 1 an error in the input or the environment, 2 a usage error, 3 a
simulated mission that did not deliver (``simulate``) or a recording whose
decisions do not replay as recorded (``replay``), 128 + the signal's number when stopped
by SIGINT (130), SIGTERM (143) or SIGHUP (129).

Signals: SIGTERM and SIGHUP (``systemctl stop``, a closed SSH session, ``timeout``) are handled
as Ctrl-C is (:mod:`navigation.cli.signals`): the command unwinds from where it is, so a base it
opened gets its STOP on the wire before the process exits; further signals while it unwinds are
ignored.
"""

import argparse
import logging
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from navigation.cli import (
    base,
    camera,
    datasets,
    evaluate,
    queue,
    read,
    record,
    serve,
    simulate,
    token,
)
from navigation.cli import replay as replay_cmd
from navigation.cli import texture as texture_cmd
from navigation.cli._common import CommandParser
from navigation.cli.signals import handled, report
from navigation.errors import NavigationError

__all__ = ["build_parser", "main"]

# The packages' base errors, by module: looked up in sys.modules when an error arrives, since
# importing them up front would import the packages (OpenCV, SciPy, pyserial) for every
# command, and an error of a package can only be raised once that package is imported.
_PACKAGE_ERRORS = (
    ("texture.errors", "TextureError"),
    ("vision.errors", "VisionError"),
    ("mbase_driver.errors", "MBaseError"),
)

_PLAIN_OS_ERRORS = (
    OSError,
    FileNotFoundError,
    PermissionError,
    IsADirectoryError,
    NotADirectoryError,
)


def _handled() -> tuple[type[BaseException], ...]:
    """The errors that end in an ``error: ...`` line: the packages' (those imported so far),
    and the standard ones a bad input raises."""
    loaded = tuple(
        getattr(sys.modules[module], name)
        for module, name in _PACKAGE_ERRORS
        if module in sys.modules
    )
    return (*loaded, NavigationError, OSError, ValueError)


def _message(err: BaseException) -> str:
    if isinstance(err, OSError) and err.filename and err.strerror and type(err) in _PLAIN_OS_ERRORS:
        return f"{err.filename}: {err.strerror.lower()}; check the path and its permissions"
    return str(err)


def _config_show(args: argparse.Namespace) -> int:
    from navigation.config import default_toml

    sys.stdout.write(default_toml())
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command (building it imports no library)."""
    parser = CommandParser(
        prog="mailbot",
        description="Autonomous office mail-delivery robot: texture, vision, driver, mission.",
    )
    parser.add_argument(
        "--config",
        type=Path,
        default=os.environ.get("MAILBOT_CONFIG") or None,
        help="TOML configuration file (default: $MAILBOT_CONFIG, else built-in defaults; "
        "see `mailbot config`)",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress at INFO")
    groups = parser.add_subparsers(dest="group", metavar="COMMAND", required=True)
    texture_cmd.add_parsers(groups)
    datasets.add_parsers(groups)
    base.add_parsers(groups)
    camera.add_parsers(groups)
    evaluate.add_parsers(groups)
    read.add_parsers(groups)
    replay_cmd.add_parsers(groups)
    simulate.add_parsers(groups)
    queue.add_parsers(groups)
    token.add_parsers(groups)
    serve.add_parsers(groups)
    record.add_parsers(groups)
    show = groups.add_parser(
        "config",
        help="print the default configuration, every key documented",
        description="Print mailbot.toml with every key at its default and what it means.",
    )
    show.set_defaults(handler=_config_show)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    # a file name that is not UTF-8 prints as the bytes it is, as `ls` prints it, whatever
    # the locale (under a UTF-8 one the default is to raise on it)
    reconfigure = getattr(sys.stdout, "reconfigure", None)
    if reconfigure is not None:
        reconfigure(errors="surrogateescape")
    with handled():
        try:
            return _run(argv)
        except KeyboardInterrupt as err:  # also while the parser is built and reads argv
            return report(err)


def _run(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.DEBUG if args.debug else logging.INFO if args.verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        # after parsing: the configuration imports the mission's parameters
        from navigation.config import load_config

        args.config_data = load_config(args.config)
        return int(args.handler(args) or 0)
    except BrokenPipeError:
        # the reader went away (`| head`): say nothing more, and keep the interpreter's last
        # flush of stdout quiet; the exit code is a SIGPIPE's, as other tools in a pipe give
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except _handled() as err:  # evaluated when an error arrives, with the packages loaded by then
        if args.debug:
            raise
        print(f"error: {_message(err)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
