"""The argument types and the options several ``cosim`` subcommands share (:mod:`cosim.cli.parser`)."""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING, Any

from cosim.cli.output import LOG_LEVELS

if TYPE_CHECKING:
    from typing import TypeAlias

    #: What ``ArgumentParser.add_subparsers`` returns: each command is registered on it.
    _Subparsers: TypeAlias = argparse._SubParsersAction[argparse.ArgumentParser]  # noqa: SLF001 - argparse's only name for it


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number > 0")
    return value


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number of seconds > 0")
    return value


def _jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= 1")
    return value


def _nonnegative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= 0")
    return value


def add_output_arguments(parser: argparse.ArgumentParser, *, top: bool) -> None:
    """``-v`` and ``--log-level`` on ``parser``: the main parser (``top``) holds the
    defaults, each command's parser takes them too without resetting them."""
    default: Any = None if top else argparse.SUPPRESS
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0 if top else argparse.SUPPRESS,
        help="log more on stderr: -v the status lines and INFO, -vv DEBUG (the FMU's log)",
    )
    parser.add_argument(
        "--log-level",
        type=str.lower,
        choices=LOG_LEVELS,
        default=default,
        metavar="LEVEL",
        help=f"Python logging level on stderr: {', '.join(LOG_LEVELS)} (default: none, only status lines on a "
        "terminal)",
    )


def add_json_argument(parser: argparse.ArgumentParser, what: str) -> None:
    """``--json``: print ``what`` as one JSON document on stdout."""
    parser.add_argument("--json", action="store_true", help=f"print {what} as JSON on stdout (for scripts)")


_SET_HELP = (
    "override a scenario key (dotted path, TOML value), e.g. --set simulation.stop=10; "
    "a TOML inline table replaces a whole table, e.g. --set 'controller={method = \"lqr\"}'; repeatable"
)
_UNSET_HELP = "remove a scenario key or table (applied before every --set), e.g. --unset controller.H; repeatable"


def _add_override_arguments(parser: argparse.ArgumentParser, *, what: str = "a scenario key") -> None:
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=_SET_HELP.replace("a scenario key", what),
    )
    parser.add_argument("--unset", dest="unset", action="append", default=[], metavar="KEY", help=_UNSET_HELP)


def _add_timeout_arguments(parser: argparse.ArgumentParser, *, what: str) -> None:
    """``--timeout`` and ``--stall-timeout`` of one isolated ``what`` ("run", "sample")."""
    from cosim.runner import STALL_TIMEOUT

    parser.add_argument(
        "--timeout",
        type=_seconds,
        metavar="SECONDS",
        default=None,
        help=f"kill a {what} that takes longer than this (wall time); default none",
    )
    parser.add_argument(
        "--stall-timeout",
        type=_seconds,
        metavar="SECONDS",
        default=STALL_TIMEOUT,
        help=f"kill a {what} that makes no step progress for this long (default {STALL_TIMEOUT:g} s: "
        "more than the FMU set-up and the controller design take)",
    )


def _add_isolation_arguments(parser: argparse.ArgumentParser) -> None:
    """``--no-isolation``, ``--timeout`` and ``--stall-timeout`` (shared by run and compare)."""
    parser.add_argument(
        "--no-isolation",
        action="store_true",
        help="run the FMU in this process (default: in a child process, so a crash or hang "
        "of the FMU is recorded instead of taking the tool down)",
    )
    _add_timeout_arguments(parser, what="run")


def _add_realtime_arguments(parser: argparse.ArgumentParser) -> None:
    """``--realtime [FACTOR]`` and ``--overrun warn|fail`` (cosim run)."""
    from cosim.loop.pacing import OVERRUN_POLICIES

    parser.add_argument(
        "--realtime",
        nargs="?",
        const=1.0,
        type=float,
        metavar="FACTOR",
        help="pace the steps to wall-clock time, FACTOR times real time (default 1)",
    )
    parser.add_argument(
        "--overrun",
        choices=OVERRUN_POLICIES,
        default="warn",
        help="with --realtime: on a step that misses its deadline, warn (default) or fail",
    )
