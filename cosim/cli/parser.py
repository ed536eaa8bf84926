"""The `cosim` command line: every subcommand's arguments are parsed here, and only here
(the argument types and the shared options in :mod:`cosim.cli.arguments`, the exports' and
plot, diff and report's parsers in :mod:`cosim.cli.report_parsers`).

Each subcommand's parser names its handler as ``"module:function"``
(:mod:`cosim.cli.commands`, :mod:`cosim.cli.report_commands`), imported only when that
subcommand runs, so ``cosim --help`` loads none of the numerical stack's heavy parts.

Exit codes: 0 success; 2 bad input (:class:`~cosim.errors.CosimError` and
argparse's usage errors); 3 a run that failed midway
(:class:`~cosim.errors.SimulationError`); 130 interrupted; 141 stdout's reader closed
the pipe early (``cosim scenarios | head``), without a traceback. A run the FMU terminated
(discard with terminate, :class:`~cosim.errors.PlantTerminated`) exits 0 with a note on
stderr; its folder says "terminated".
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.cli.arguments import (
    _add_isolation_arguments,
    _add_override_arguments,
    _add_realtime_arguments,
    _add_timeout_arguments,
    _jobs,
    _nonnegative_int,
    _positive,
    add_json_argument,
    add_output_arguments,
)
from cosim.cli.output import command_line_logging
from cosim.cli.report_parsers import _register_exports, _register_report_commands
from cosim.errors import CosimError, UsageError
from cosim.version import __version__

if TYPE_CHECKING:
    from cosim.cli.arguments import _Subparsers

#: Exit code when stdout's reader closed the pipe early (128 + SIGPIPE, as a shell reports it).
BROKEN_PIPE_EXIT = 141

# --------------------------------------------------------------------------- FMU and scenario files


#: cosim.plant_fmu.description.SUPPORTED_VERSIONS, written out so that building the parser
#: (every command) does not import the FMU builder (tests/test_cli_parser.py: they agree).
FMI_VERSIONS = (2, 3)


def _register_build_fmu(subparsers: _Subparsers) -> None:
    parser = subparsers.add_parser(
        "build-fmu",
        help="build (or reuse) the CartPendulum FMU; prints its path as the last line",
        description="Build the CartPendulum FMU from its shipped sources (fmu/ in a checkout) with CMake "
        "and the C compiler, or reuse an up-to-date build. Prints the .fmu path as the last line.",
    )
    parser.add_argument("--fmi", type=int, choices=FMI_VERSIONS, default=2, help="FMI version (default: 2)")
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        help="write the .fmu here (default: <build root>/fmi<version>/CartPendulum.fmu; "
        "the build root is build/fmu in a checkout, else ~/.cache/cartpendulum-cosim/fmu, "
        "or $COSIM_FMU_BUILD_DIR)",
    )
    parser.set_defaults(handler="cosim.cli.commands:build_fmu")


def _register_inspect(subparsers: _Subparsers) -> None:
    parser = subparsers.add_parser(
        "inspect",
        help="list an FMU's variables (type, causality, variability, initial, value reference, start, unit, "
        "derivative, description)",
        description="List the variables of any FMI 2.0 / 3.0 FMU: name, type, causality, variability, initial, "
        "value reference, start value, unit, for a continuous state its derivative, and the description. "
        "Listing reads the model description only: what would matter only for running the FMU (no binary for "
        "this platform, a description that strays from the schema, unsafe or repeated archive entries) is a "
        "warning on stderr, not an error.",
    )
    parser.add_argument("fmu", type=Path, metavar="PATH.fmu", help="the FMU file")
    parser.add_argument(
        "--json",
        action="store_true",
        help="print the listing as JSON (model, interfaces, warnings, and each variable with typed fields) for scripts",
    )
    parser.set_defaults(handler="cosim.cli.commands:inspect_fmu")


def _register_scenarios(subparsers: _Subparsers) -> None:
    parser = subparsers.add_parser(
        "scenarios",
        help="list the shipped scenarios, or print the path of one",
        description="List the scenarios shipped with the package (name and description). "
        "With NAME, print the path of that scenario file (to copy and edit it). "
        "`cosim run NAME` (also compare, sweep and the exports) runs a shipped scenario when no file NAME exists.",
    )
    parser.add_argument("name", nargs="?", metavar="NAME", help="print the path of this shipped scenario")
    add_json_argument(parser, "the scenarios (name, path, description), or the one NAME names")
    parser.set_defaults(handler="cosim.cli.commands:scenarios")


def _register_validate(subparsers: _Subparsers) -> None:
    parser = subparsers.add_parser(
        "validate",
        help="check an FMU as the loader does (archive, model description, platform), without running it",
        description="Check an FMU file the way a run's loader does, without loading its binary: the zip "
        "archive (integrity, safe entry names, size caps), modelDescription.xml (well-formed, the FMI schema, "
        "FMI 2.0 or 3.x) and a binary for this platform for each interface. Exit 0: it can run here; "
        "2: a finding says why not. (fmpy validate, libcosim's FMU checks.)",
    )
    parser.add_argument("fmu", type=Path, metavar="PATH.fmu", help="the FMU file")
    add_json_argument(parser, "the findings")
    parser.set_defaults(handler="cosim.cli.commands:validate")


def _start_value_pairs(values: list[str]) -> list[tuple[str, str]]:
    if len(values) % 2:
        raise UsageError(f"--start-values takes NAME VALUE pairs; got {len(values)} words: {' '.join(values)}")
    return list(zip(values[::2], values[1::2], strict=True))


def _register_simulate(subparsers: _Subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="an open-loop run of any FMU (no scenario, no mapping), FMPy's options; rows to a CSV",
        description="Simulate any FMI 2.0 / 3.0 FMU open loop, stepped by cosim's FMI layer at a fixed "
        "communication step (Co-Simulation; Model Exchange through cosim's integrator), in an isolated child "
        "process (a crash or hang is a recorded failure, exit 3). The options are FMPy's (fmpy simulate); "
        "libcosim's equivalent is `cosim run-single`. The rows (time, then the recorded variables) go to "
        "--output-file, written atomically, or to stdout.",
    )
    parser.add_argument("fmu", type=Path, metavar="PATH.fmu", help="the FMU file")
    parser.add_argument(
        "--start-values",
        nargs="+",
        default=[],
        metavar="NAME VALUE",
        help="start values of parameters, inputs and states: NAME VALUE pairs, e.g. --start-values m 2.5 k 10",
    )
    parser.add_argument("--start-time", type=float, metavar="SECONDS", help="default: the FMU's or 0")
    parser.add_argument("--stop-time", type=float, metavar="SECONDS", help="default: the FMU's or start + 1")
    parser.add_argument(
        "--step",
        "--output-interval",
        dest="step",
        type=_positive,
        metavar="SECONDS",
        help="the communication step, one row each (default: the FMU's step size, as FMPy chooses it)",
    )
    parser.add_argument(
        "--input-file",
        type=Path,
        metavar="CSV",
        help="inputs: a CSV with time first, then one column per FMU input (by name); linear between rows "
        "(Real), the last row's value held (others), as FMPy applies it",
    )
    parser.add_argument(
        "--output-variables",
        nargs="+",
        metavar="NAME",
        help="variables to record (default: the outputs, else the continuous states, as FMPy)",
    )
    parser.add_argument("--output-file", type=Path, metavar="CSV", help="where the rows go (default: stdout)")
    parser.add_argument(
        "--interface-type",
        type=_interface_type,
        default="auto",
        metavar="TYPE",
        help="CoSimulation (cs) or ModelExchange (me); default Co-Simulation when the FMU has it",
    )
    parser.add_argument("--no-isolation", action="store_true", help="step the FMU in this process")
    _add_timeout_arguments(parser, what="run")
    parser.set_defaults(handler="cosim.cli.commands:simulate")


def _interface_type(text: str) -> str:
    known = {"cs": "cs", "cosimulation": "cs", "me": "me", "modelexchange": "me", "auto": "auto"}
    value = known.get(text.strip().lower().replace("-", "").replace("_", ""))
    if value is None:
        raise argparse.ArgumentTypeError(f"{text!r}: expected CoSimulation (cs), ModelExchange (me) or auto")
    return value


# --------------------------------------------------------------------------- run, compare, sweep


def _register_run(subparsers: _Subparsers) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run a scenario (TOML) and write timeseries.csv, metadata.json, summary.json, scenario.toml and figures",
        description="Run a co-simulation scenario and write its result folder. The folder's scenario.toml "
        "is the resolved scenario: `cosim run RESULT/scenario.toml -o OTHER` reproduces the run.",
    )
    parser.add_argument("scenario", help="scenario TOML file, e.g. scenarios/paper-s1.toml")
    parser.add_argument("-o", "--output", metavar="DIR", help="result folder (default: results/<scenario name>)")
    _add_override_arguments(parser)
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_json_argument(parser, "the run's summary (metrics, status, folder, files)")
    _add_realtime_arguments(parser)
    _add_isolation_arguments(parser)
    parser.set_defaults(handler="cosim.cli.commands:run")


def _register_compare(subparsers: _Subparsers) -> None:
    parser = subparsers.add_parser(
        "compare",
        help="run every method on every scenario; write comparison.csv/.md, overlay figures and run folders",
        description="The comparison study: each method of cosim/study/methods.py on each scenario, same plant "
        "FMU and metrics.",
    )
    parser.add_argument(
        "scenarios", nargs="*", metavar="SCENARIO.toml", help="scenario files, e.g. scenarios/paper-s1.toml"
    )
    parser.add_argument(
        "-o", "--output", metavar="DIR", default="results/comparison", help="study folder (default: results/comparison)"
    )
    parser.add_argument(
        "--methods",
        nargs="+",
        metavar="ID",
        # the ids are not listed here: the registry imports the controllers (numba), which
        # every cosim command would then pay for; an unknown id's error lists them
        help="method ids to run (default: all; --list-methods lists them)",
    )
    _add_override_arguments(parser, what="a key of every scenario")
    parser.add_argument("--jobs", type=_jobs, default=1, metavar="N", help="worker processes (default 1)")
    page = parser.add_mutually_exclusive_group()
    page.add_argument(
        "--results-page",
        metavar="PAGE.md",
        help="regenerate the results block of this Markdown page (docs/comparison.md), the figure next to it",
    )
    page.add_argument(
        "--readme",
        metavar="README.md",
        help="regenerate the results block of this README, the figure in its docs/ folder",
    )
    parser.add_argument(
        "--results-figure",
        "--readme-figure",
        dest="readme_figure",
        metavar="PNG",
        help="where the overlay figure goes (default: comparison-<first scenario>.png next to the page; "
        "docs/ next to a --readme)",
    )
    parser.add_argument("--no-figures", action="store_true", help="no overlay figures (and no results block)")
    parser.add_argument("--list-methods", action="store_true", help="list the methods and exit")
    _add_isolation_arguments(parser)
    parser.set_defaults(handler="cosim.cli.commands:compare")


def _register_sweep(subparsers: _Subparsers) -> None:
    from cosim.sweep.engine import TIMESERIES_CHOICES
    from cosim.sweep.spec import DESIGNS

    parser = subparsers.add_parser(
        "sweep",
        help="a robustness campaign: many samples of a scenario on Dask, each run isolated; resumable",
        description="Run samples of a scenario with swept keys (--param KEY=DIST or the file's [sweep] table) "
        "on a Dask cluster, each in an isolated child process. The same command into the same DIR runs only "
        "the missing samples. Exit 0: all completed; 3: some failed (their rows are kept); 2: bad input.",
    )
    parser.add_argument("scenario", help="scenario TOML file, e.g. scenarios/robustness-s1.toml")
    parser.add_argument("-o", "--output", metavar="DIR", required=True, help="the sweep folder")
    parser.add_argument(
        "--param",
        dest="params",
        action="append",
        default=[],
        metavar="KEY=DIST",
        help="a swept key: uniform(a,b), normal(mean,sd), choice(v1,...), [v1,...] or seed(); "
        "repeatable; adds to / replaces the file's [sweep.parameters]",
    )
    _add_override_arguments(parser, what="a key of every sample")
    parser.add_argument(
        "--samples",
        type=_jobs,
        metavar="N",
        help="number of samples (sobol: base points, N (D + 2) runs; grid: ignored); default [sweep].samples or 64",
    )
    parser.add_argument("--design", choices=DESIGNS, help="sampling design (default [sweep].design or random)")
    parser.add_argument("--seed", type=_nonnegative_int, metavar="S", help="campaign seed (default [sweep].seed or 0)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=_jobs, default=1, metavar="N", help="local Dask worker processes (default 1)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="join a running Dask scheduler, e.g. tcp://host:8786")
    _add_timeout_arguments(parser, what="sample")  # every sample runs isolated: no --no-isolation
    parser.add_argument(
        "--timeseries",
        choices=TIMESERIES_CHOICES,
        default="none",
        help="which samples keep timeseries.csv (default none)",
    )
    parser.add_argument("--retry-failed", action="store_true", help="run the failed samples again too")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler="cosim.cli.commands:sweep")


#: cosim.falsify.search.OPTIMISERS, written out so that building the parser does not
#: import numpy (tests/cli/test_cli_falsify.py: they agree).
FALSIFY_OPTIMIZERS = ("random", "cmaes")


def _register_falsify(subparsers: _Subparsers) -> None:
    parser = subparsers.add_parser(
        "falsify",
        help="search a box of scenario keys for a violation of a requirement (random or CMA-ES); resumable",
        description="Search the box of --param KEY=uniform(a,b) for the smallest robustness of one of the "
        "scenario's [requirements], each evaluation an isolated sample on Dask as in cosim sweep. A trial stops "
        "at its first violation or at its budget; the same command into the same DIR resumes. Writes the "
        "counterexample as a scenario file that cosim run replays. Exit 0: the search ended (falsified or "
        "not: falsification.json says); 2: bad input.",
    )
    parser.add_argument("scenario", help="scenario TOML file with [requirements] (or a shipped one's name)")
    parser.add_argument("-o", "--output", metavar="DIR", required=True, help="the falsification folder")
    parser.add_argument(
        "--param",
        dest="params",
        action="append",
        default=[],
        metavar="KEY=uniform(a,b)",
        help="a searched key and its range; repeatable (adds to the file's [sweep.parameters])",
    )
    parser.add_argument(
        "--requirement", metavar="NAME", help="the requirement to falsify (default: the scenario's only one)"
    )
    _add_override_arguments(parser, what="a key of every evaluation")
    parser.add_argument(
        "--optimizer", choices=FALSIFY_OPTIMIZERS, default="cmaes", help="search method (default cmaes)"
    )
    parser.add_argument(
        "--budget", type=_jobs, default=100, metavar="N", help="simulations per trial, at most (default 100)"
    )
    parser.add_argument("--seed", type=_nonnegative_int, default=0, metavar="S", help="seed of trial 0 (default 0)")
    parser.add_argument(
        "--trials",
        type=_jobs,
        default=1,
        metavar="N",
        help="repeat the search with seeds S, S+1, ...: ARCH-COMP's falsification rate and simulations needed",
    )
    parser.add_argument(
        "--population",
        type=_jobs,
        metavar="N",
        help="points per generation (default: random 8, cmaes pycma's 4 + 3 ln d)",
    )
    parser.add_argument(
        "--sigma0", type=_positive, default=0.3, metavar="X", help="CMA-ES initial step, share of the box (default 0.3)"
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=_jobs, default=1, metavar="N", help="local Dask worker processes (default 1)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="join a running Dask scheduler, e.g. tcp://host:8786")
    _add_timeout_arguments(parser, what="evaluation")
    parser.add_argument("-q", "--quiet", action="store_true", help="no line per evaluation")
    parser.set_defaults(handler="cosim.cli.commands:falsify")


# --------------------------------------------------------------------------- main


def build_parser() -> argparse.ArgumentParser:
    """The ``cosim`` parser, every subcommand included."""
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="Co-simulate a plant FMU with the adaptive fixed-time sliding-mode controller.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    add_output_arguments(parser, top=True)
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    _register_build_fmu(subparsers)
    _register_inspect(subparsers)
    _register_scenarios(subparsers)
    _register_validate(subparsers)
    _register_simulate(subparsers)
    _register_exports(subparsers)
    _register_report_commands(subparsers)
    _register_run(subparsers)
    _register_compare(subparsers)
    _register_sweep(subparsers)
    _register_falsify(subparsers)
    for command in _subparser_choices(subparsers).values():
        add_output_arguments(command, top=False)  # -v and --log-level after the command too
    return parser


def _subparser_choices(subparsers: _Subparsers) -> dict[str, argparse.ArgumentParser]:
    return dict(subparsers.choices)


def resolve_handler(name: str) -> Callable[[argparse.Namespace], int]:
    """The handler a subcommand's parser names as ``"module:function"``."""
    module_name, _, function = name.partition(":")
    return getattr(importlib.import_module(module_name), function)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "handler", None):
        parser.print_help()
        return 2
    try:
        if args.command == "simulate":  # checked here: argparse's nargs="+" cannot pair them
            args.start_values = _start_value_pairs(args.start_values)
        with command_line_logging(args):
            return int(resolve_handler(args.handler)(args) or 0)
    except CosimError as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"cosim {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`cosim scenarios | head -3`): stop quietly, as a shell tool
        # ended by SIGPIPE does; stdout goes to /dev/null so the exit flush cannot fail again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return BROKEN_PIPE_EXIT


if __name__ == "__main__":
    sys.exit(main())
