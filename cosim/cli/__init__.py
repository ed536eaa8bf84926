"""The ``cosim`` command line: thin, it parses arguments, calls the packages below and
maps their errors to messages and exit codes.

* :mod:`cosim.cli.parser`: every subcommand's arguments and :func:`main`;
* :mod:`cosim.cli.commands`: the run, study, sweep, FMU and export commands;
* :mod:`cosim.cli.report_commands`: ``plot``, ``diff`` and ``report``.

May import every other package of :mod:`cosim`; nothing imports it.
"""

from cosim.cli.parser import build_parser, main

__all__ = ["build_parser", "main"]
