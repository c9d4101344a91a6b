"""The ``mailbot`` command: one module per subcommand group, each adding its parsers."""

from navigation.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
