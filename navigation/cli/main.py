"""The ``mailbot`` command: one subcommand group per capability.

Each group lives in its own module (``cli_texture``, ``cli_sim``) that adds its parsers and
handlers; this module parses, loads the configuration, dispatches, and turns the packages' errors
into one ``error: ...`` line on stderr and a non-zero exit code (a traceback only with
``--debug``).

Exit codes: 0 success, 1 an error in the input or the environment, 2 a usage error, 130
interrupted.
"""

import argparse
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from mbase_driver.errors import MBaseError
from navigation.cli import base, camera, datasets, evaluate, read, simulate
from navigation.cli import texture as texture_cmd
from navigation.config import default_toml, load_config
from navigation.errors import NavigationError
from texture.errors import TextureError
from vision.errors import VisionError

__all__ = ["build_parser", "main"]

_HANDLED = (TextureError, VisionError, NavigationError, MBaseError, OSError, ValueError)


def _message(err: BaseException) -> str:
    if (
        isinstance(err, OSError)
        and err.filename
        and err.strerror
        and type(err)
        in (
            OSError,
            FileNotFoundError,
            PermissionError,
            IsADirectoryError,
            NotADirectoryError,
        )
    ):
        return f"{err.filename}: {err.strerror.lower()}; check the path and its permissions"
    return str(err)


def _config_show(args: argparse.Namespace) -> int:
    sys.stdout.write(default_toml())
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    simulate.add_parsers(groups)
    show = groups.add_parser(
        "config",
        help="print the default configuration, every key documented",
        description="Print mailbot.toml with every key at its default and what it means.",
    )
    show.set_defaults(handler=_config_show)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.DEBUG if args.debug else logging.INFO if args.verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        args.config_data = load_config(args.config)
        return int(args.handler(args) or 0)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except _HANDLED as err:
        if args.debug:
            raise
        print(f"error: {_message(err)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
