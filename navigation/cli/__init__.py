"""The ``mailbot`` command: one module per subcommand group, each adding its parsers.

The console script is :func:`navigation.cli.entry.main` (signals handled before anything
imports); :func:`navigation.cli.main.main` runs a command line in-process::

    from navigation.cli.main import main

    main(["config"])

Importing this package imports nothing else, so the console script starts at once.
"""
