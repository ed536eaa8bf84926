"""The `cosim` command line: thin; parses arguments, calls the library, maps errors to exit codes.

The argument parsing of ``cosim run`` and ``cosim compare`` is here; the FMU
commands (``build-fmu``, ``inspect``) still register themselves through a
``register(subparsers)`` function of their modules (``_SUBCOMMAND_MODULES``).

Exit codes: 0 success; 2 bad input (:class:`~cosim.errors.CosimError` and
argparse's usage errors); 3 a run that failed midway
(:class:`~cosim.errors.SimulationError`); 130 interrupted. A run the FMU terminated
(discard with terminate, :class:`~cosim.errors.PlantTerminated`) exits 0 with a note on
stderr; its folder says "terminated".
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

from cosim.errors import CosimError, PlantSetupError, PlantTerminated, ScenarioError, SimulationError
from cosim.version import __version__

# module path -> defines register(subparsers) that adds one or more subcommands
_SUBCOMMAND_MODULES = (
    "cosim.fmu_build",
    "cosim.fmi.variables",
    "cosim.package_data",
    # issue 11 (handoff): export-controller, export-ssp
    "cosim.export.controller_fmu",
    "cosim.export.ssp",
    "cosim.report.commands",  # plot, diff, report
)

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


# --------------------------------------------------------------------------- cosim run


def _run_command(args: argparse.Namespace) -> int:
    from cosim.pacing import pacers_from_args
    from cosim.package_data import resolve_scenario_argument
    from cosim.run import format_summary, run_scenario
    from cosim.runner import install_signal_handlers
    from cosim.scenario import load_scenario

    scenario = load_scenario(resolve_scenario_argument(args.scenario), args.overrides, unset=args.unset)
    out_dir = Path(args.output) if args.output else Path("results") / Path(args.scenario).stem
    progress = False if args.quiet else None
    pacers = pacers_from_args(args)  # checks --realtime before anything runs
    install_signal_handlers()  # SIGTERM unwinds like Ctrl-C: children ended, the folder finished
    if not args.no_isolation:
        return _run_isolated(args, scenario, out_dir, progress)
    try:
        result = run_scenario(scenario, out_dir, progress=progress, observers=pacers)
    except PlantSetupError:
        raise  # bad input: nothing was stepped, the error names the value the plant refused
    except PlantTerminated as exc:
        return _report_terminated(str(exc), out_dir)
    except SimulationError:
        print(
            f"cosim run: the run failed midway; what was recorded is in {out_dir}/ (metadata.json says when and why)",
            file=sys.stderr,
        )
        raise
    print(format_summary(result.summary))
    print(f"results written to {out_dir}/: " + ", ".join(p.name for p in result.files))
    return 0


def _run_isolated(args: argparse.Namespace, scenario, out_dir: Path, progress: bool | None) -> int:
    """``cosim run`` in a child process (:func:`cosim.isolated_run.run_isolated`); the progress bar drawn here."""
    from cosim.isolated_run import IsolatedRunError, run_isolated
    from cosim.master import RunInfo, RunOutcome
    from cosim.observers import ProgressBar
    from cosim.run import format_summary, prepare_output_dir

    existed = out_dir.exists()
    prepare_output_dir(out_dir)  # before the child starts: a folder that cannot be written is bad input
    bar = ProgressBar(enabled=progress)
    sim = scenario.simulation
    bar.on_start(RunInfo(columns=(), t0=sim.start, h=sim.step, n_steps=sim.n_steps))

    def on_progress(message: dict) -> None:
        if message.get("k", -1) >= 0:
            bar.on_step(int(message["k"]), None)

    realtime = None if args.realtime is None else {"factor": args.realtime, "overrun": args.overrun}
    try:
        value = run_isolated(
            scenario,
            out_dir,
            timeout=args.timeout,
            stall_timeout=args.stall_timeout,
            on_progress=on_progress,
            realtime=realtime,
        )
    except BaseException as exc:
        if bar.enabled:
            sys.stderr.write("\n")  # end the bar's line before the message
        bar.enabled = False
        if not existed:
            try:
                out_dir.rmdir()  # created above for a run that left nothing in it
            except OSError:
                pass
        if isinstance(exc, IsolatedRunError) and getattr(exc, "original_class", None) is PlantTerminated:
            return _report_terminated(str(exc), out_dir)
        if isinstance(exc, IsolatedRunError) and exc.exit_code == 3 and exc.failure.kind == "error":
            print(
                f"cosim run: the run failed midway; what was recorded is in {out_dir}/ "
                "(metadata.json says when and why)",
                file=sys.stderr,
            )
        raise
    bar.on_finish(RunOutcome(status="completed", n_rows=sim.n_steps + 1))
    print(format_summary(value["summary"]))
    if value.get("closing_failure"):
        print(
            f"cosim run: warning: {value['closing_failure']['reason']}; the results are complete "
            f"(metadata.json: closing_failure)",
            file=sys.stderr,
        )
    print(f"results written to {out_dir}/: " + ", ".join(value["files"]))
    return 0


def _report_terminated(message: str, out_dir: Path) -> int:
    """Discard with terminate: not a failure (exit code 0), but never taken for a completed run."""
    print(
        f"cosim run: {message}\ncosim run: the run was terminated by the FMU before its stop time; "
        f"the rows up to then are in {out_dir}/ (metadata.json says terminated)",
        file=sys.stderr,
    )
    return PlantTerminated.exit_code


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number of seconds > 0")
    return value


def _add_isolation_arguments(parser: argparse.ArgumentParser) -> None:
    """``--no-isolation``, ``--timeout`` and ``--stall-timeout`` (shared by run and compare)."""
    from cosim.runner import STALL_TIMEOUT

    parser.add_argument(
        "--no-isolation",
        action="store_true",
        help="run the FMU in this process (default: in a child process, so a crash or hang "
        "of the FMU is recorded instead of taking the tool down)",
    )
    parser.add_argument(
        "--timeout",
        type=_seconds,
        metavar="SECONDS",
        default=None,
        help="kill a run that takes longer than this (wall time); default none",
    )
    parser.add_argument(
        "--stall-timeout",
        type=_seconds,
        metavar="SECONDS",
        default=STALL_TIMEOUT,
        help=f"kill a run that makes no step progress for this long (default {STALL_TIMEOUT:g} s: "
        "more than the FMU set-up and the controller design take)",
    )


def _register_run(subparsers) -> None:
    from cosim.pacing import add_realtime_arguments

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
    add_realtime_arguments(parser)
    _add_isolation_arguments(parser)
    parser.set_defaults(handler=_run_command)


# --------------------------------------------------------------------------- cosim compare


def _check_compare_overrides(overrides: list[str], unset: list[str]) -> None:
    from cosim.scenario import parse_override

    paths = [(f"--set {text!r}", parse_override(text)[0]) for text in overrides]
    paths += [(f"--unset {text!r}", tuple(text.strip().split("."))) for text in unset]
    for option, path in paths:
        if path[0] == "controller":
            raise ScenarioError(
                f"{option}: cosim compare sets [controller] per method (cosim/study/methods.py, COMPARISON_METHODS); "
                "use cosim run to try other controller options"
            )


def _compare_command(args: argparse.Namespace) -> int:
    from cosim.scenario import load_scenario
    from cosim.study import COMPARISON_METHODS, run_comparison, select_methods, update_readme

    if args.list_methods:
        for method in COMPARISON_METHODS:
            print(f"{method.id:<30} {json.dumps(method.controller_table())}  {method.description}")
        return 0
    _check_compare_overrides(args.overrides, args.unset)
    scenarios = [load_scenario(path, args.overrides, unset=args.unset) for path in args.scenarios]
    methods = select_methods(args.methods)
    out_dir = Path(args.output)
    from cosim.runner import install_signal_handlers

    install_signal_handlers()  # SIGTERM unwinds like Ctrl-C: every child is ended
    result = run_comparison(
        scenarios,
        out_dir,
        methods=methods,
        jobs=args.jobs,
        figures=not args.no_figures,
        isolation=not args.no_isolation,
        timeout=args.timeout,
        stall_timeout=args.stall_timeout,
    )
    print(result.markdown)
    if args.readme:
        command = "cosim compare " + " ".join(args.scenarios) + f" -o {args.output}"
        command += (f" --jobs {args.jobs}" if args.jobs > 1 else "") + f" --readme {args.readme}"
        path = update_readme(args.readme, result, command=command, figure_path=args.readme_figure)
        print(f"README block regenerated in {path}")
    failed = sum(1 for r in result.records if r.status != "completed")
    print(
        f"comparison written to {out_dir}/ ({len(result.records)} runs, {failed} failed): "
        + ", ".join(p.name for p in result.files if p.parent == out_dir)
    )
    return 0


def _jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= 1")
    return value


def _register_compare(subparsers) -> None:
    from cosim.study.methods import METHOD_IDS

    parser = subparsers.add_parser(
        "compare",
        help="run every method on every scenario; write comparison.csv/.md, overlay figures and run folders",
        description="The comparison study: each method of cosim/study/methods.py on each scenario, same plant FMU and metrics.",
    )
    parser.add_argument(
        "scenarios", nargs="*", metavar="SCENARIO.toml", help="scenario files, e.g. scenarios/paper-s1.toml"
    )
    parser.add_argument(
        "-o", "--output", metavar="DIR", default="results/comparison", help="study folder (default: results/comparison)"
    )
    parser.add_argument(
        "--methods", nargs="+", metavar="ID", help=f"method ids to run (default: all): {', '.join(METHOD_IDS)}"
    )
    _add_override_arguments(parser, what="a key of every scenario")
    parser.add_argument("--jobs", type=_jobs, default=1, metavar="N", help="worker processes (default 1)")
    parser.add_argument("--readme", metavar="README.md", help="regenerate the results block of this README")
    parser.add_argument(
        "--readme-figure",
        metavar="PNG",
        help="where the README's overlay figure goes (default: docs/comparison-<first scenario>.png next to the README)",
    )
    parser.add_argument("--no-figures", action="store_true", help="no overlay figures (and no --readme)")
    parser.add_argument("--list-methods", action="store_true", help="list the methods and exit")
    _add_isolation_arguments(parser)
    parser.set_defaults(handler=_compare_command)


# --------------------------------------------------------------------------- cosim sweep


def _sweep_command(args: argparse.Namespace) -> int:
    """``cosim sweep``: check every sample (exit 2 before anything runs), run the missing ones, report."""
    from cosim.package_data import resolve_scenario_argument
    from cosim.runner import install_signal_handlers
    from cosim.sweep import prepare_sweep, run_sweep
    from cosim.sweep.report import write_sweep_report

    prepared = prepare_sweep(
        resolve_scenario_argument(args.scenario),
        params=args.params,
        overrides=args.overrides,
        unset=args.unset,
        samples=args.samples,
        design=args.design,
        seed=args.seed,
    )
    install_signal_handlers()  # SIGTERM unwinds like Ctrl-C: workers and their children are ended
    stall = args.stall_timeout
    if args.timeout is not None:
        stall = min(stall, args.timeout)
    total = len(prepared.samples)

    def on_record(line: dict) -> None:
        if not args.quiet:
            failure = line.get("failure") or {}
            print(
                f"sample {line['index']:>5} {line['key']} {line['status']}"
                + (f": {failure.get('message')}" if failure else ""),
                flush=True,
            )

    outcome = run_sweep(
        prepared,
        Path(args.output),
        jobs=args.jobs,
        scheduler=args.scheduler,
        timeout=args.timeout,
        stall_timeout=stall,
        timeseries=args.timeseries,
        retry_failed=args.retry_failed,
        on_record=on_record,
    )
    files = write_sweep_report(Path(args.output), prepared.spec, outcome.frame)
    print(
        f"sweep written to {args.output}/: {total} samples, {outcome.ran} run now, {outcome.completed} completed, "
        f"{outcome.failed} failed" + (f", {outcome.missing} missing" if outcome.missing else "")
    )
    print("files: " + ", ".join(p.name for p in files))
    return outcome.exit_code


def _nonnegative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= 0")
    return value


def _register_sweep(subparsers) -> None:
    from cosim.runner import STALL_TIMEOUT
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
    parser.add_argument(
        "--timeout",
        type=_seconds,
        metavar="SECONDS",
        default=None,
        help="kill a sample that takes longer than this (wall time); default none",
    )
    parser.add_argument(
        "--stall-timeout",
        type=_seconds,
        metavar="SECONDS",
        default=STALL_TIMEOUT,
        help=f"kill a sample that makes no step progress for this long (default {STALL_TIMEOUT:g} s)",
    )
    parser.add_argument(
        "--timeseries",
        choices=TIMESERIES_CHOICES,
        default="none",
        help="which samples keep timeseries.csv (default none)",
    )
    parser.add_argument("--retry-failed", action="store_true", help="run the failed samples again too")
    parser.add_argument("-q", "--quiet", action="store_true", help="no line per finished sample")
    parser.set_defaults(handler=_sweep_command)


# --------------------------------------------------------------------------- main


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="Co-simulate a plant FMU with the adaptive fixed-time sliding-mode controller.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in _SUBCOMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    _register_run(subparsers)
    _register_compare(subparsers)
    _register_sweep(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "handler", None):
        parser.print_help()
        return 2
    try:
        return int(args.handler(args) or 0)
    except CosimError as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"cosim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
