"""What every ``cosim`` command shares in its output: ``--json``, ``-v`` / ``--log-level``
and the status lines.

``--json``
    A command that takes it prints one JSON document on stdout instead of its text
    (:func:`print_json`: UTF-8, sorted keys, NaN and infinities as null, paths as
    strings), and nothing else there; messages and progress stay on stderr. Every
    command's document comes through here, so they all read alike.
``-v`` / ``--log-level LEVEL``
    Python logging on stderr, for the loggers ``cosim`` (the FMU's own log is
    ``cosim.fmi``: its OK lines at DEBUG, warnings at WARNING) and ``controller``.
    ``-v`` is INFO, ``-vv`` DEBUG; ``--log-level`` takes debug, info, warning, error
    or critical. Accepted before or after the command. Without either, nothing is
    logged but the status lines.
Status lines (:mod:`cosim.status`)
    What a phase of over a second is doing ("building the CartPendulum FMU ...",
    "compiling ...", "drawing the figures ..."), on stderr when stderr is a
    terminal, like the progress bars; on a pipe or a file only with ``-v`` (INFO).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, TextIO

from cosim.status import STATUS_LOGGER

#: The ``--log-level`` choices, lowest first (the options are in :mod:`cosim.cli.parser`).
LOG_LEVELS = ("debug", "info", "warning", "error", "critical")
#: The package loggers the command line shows.
LOGGERS = ("cosim", "controller")


def log_level(args: argparse.Namespace) -> int | None:
    """The logging level the arguments ask for (``--log-level`` wins over ``-v``), or None."""
    named = getattr(args, "log_level", None)
    if named:
        return int(getattr(logging, named.upper()))
    verbose = int(getattr(args, "verbose", 0) or 0)
    if verbose >= 2:
        return logging.DEBUG
    if verbose == 1:
        return logging.INFO
    return None


class _CommandLineFilter(logging.Filter):
    """Records at ``level`` and above; status lines (INFO on :data:`STATUS_LOGGER`) also when ``status`` is on."""

    def __init__(self, level: int | None, status: bool) -> None:
        super().__init__()
        self.level, self.status = level, status

    def filter(self, record: logging.LogRecord) -> bool:
        if self.level is not None and record.levelno >= self.level:
            return True
        return self.status and record.name == STATUS_LOGGER and record.levelno >= logging.INFO


class _CommandLineFormatter(logging.Formatter):
    """A status line as it is; any other record as ``LEVEL logger: message``."""

    def format(self, record: logging.LogRecord) -> str:
        if record.name == STATUS_LOGGER:
            return record.getMessage()
        return f"{record.levelname} {record.name}: {record.getMessage()}"


@contextlib.contextmanager
def command_line_logging(args: argparse.Namespace, stream: TextIO | None = None) -> Iterator[logging.Handler]:
    """While a command runs: one handler on ``stream`` (stderr) for the loggers
    :data:`LOGGERS`, as the module docstring says; the loggers are as they were after.

    The loggers' levels are set only as far as asked (``-v``, ``--log-level``; the
    status logger's to INFO where status lines show), so a library's own logging set-up
    in the same process is left alone otherwise.
    """
    stream = stream if stream is not None else sys.stderr
    level = log_level(args)
    isatty = getattr(stream, "isatty", None)
    status = bool(isatty and isatty()) if level is None else level <= logging.INFO
    handler = logging.StreamHandler(stream)
    handler.addFilter(_CommandLineFilter(level, status))
    handler.setFormatter(_CommandLineFormatter())
    levels = {name: logging.getLogger(name).level for name in (*LOGGERS, STATUS_LOGGER)}
    for name in LOGGERS:
        logger = logging.getLogger(name)
        logger.addHandler(handler)
        if level is not None:
            logger.setLevel(level)
    if status:
        logging.getLogger(STATUS_LOGGER).setLevel(logging.INFO)
    try:
        yield handler
    finally:
        for name, previous in levels.items():
            logging.getLogger(name).setLevel(previous)
        for name in LOGGERS:
            logging.getLogger(name).removeHandler(handler)


def _plain(value: Any) -> Any:
    """``value`` with what JSON has no form for made plain: NaN and infinities null,
    paths and other objects strings, numpy scalars and arrays Python values."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [_plain(v) for v in value]
    if isinstance(value, (Path, os.PathLike)):
        return os.fspath(value)
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        return _plain(tolist())
    return str(value)


def json_text(data: Any) -> str:
    """The JSON document of ``data`` as :func:`print_json` prints it (without the newline)."""
    return json.dumps(_plain(data), indent=2, sort_keys=True, ensure_ascii=False, allow_nan=False)


def print_json(data: Any, stream: TextIO | None = None) -> None:
    """Print ``data`` as one JSON document on stdout (see the module docstring)."""
    stream = stream if stream is not None else sys.stdout
    stream.write(json_text(data) + "\n")
    stream.flush()
