"""What each ``cosim`` subcommand does once :mod:`cosim.cli.parser` has parsed its arguments.

A handler takes the parsed :class:`argparse.Namespace`, calls the library, prints
what the user reads, and returns the exit code; :mod:`cosim.cli.parser` maps the errors it
raises to exit codes. ``plot``, ``diff`` and ``report`` are in
:mod:`cosim.cli.report_commands`. Everything heavy is imported inside the handler that
needs it, so ``cosim --help`` and the other commands stay quick.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.errors import PlantSetupError, PlantTerminated, ResultWriteError, ScenarioError, SimulationError

if TYPE_CHECKING:
    from cosim.loop.pacing import RealtimePacer
    from cosim.runner import Runner
    from cosim.scenario import Scenario

# --------------------------------------------------------------------------- cosim run


def run(args: argparse.Namespace) -> int:
    """``cosim run``: load the scenario, run it (isolated unless --no-isolation), print the summary."""
    if not args.no_isolation:
        from cosim.run.isolated import ensure_libraries_built
        from cosim.runner import Runner, install_signal_handlers

        install_signal_handlers()  # SIGTERM unwinds like Ctrl-C: children ended, the folder finished
        # The child starts first and imports what every run needs while this process
        # loads and checks the scenario; bad input ends it unused.
        with Runner(preload=RUN_PRELOAD, prepare=ensure_libraries_built) as runner:
            runner.start()
            scenario, out_dir, progress, _ = _scenario_of(args)
            return _run_isolated(args, scenario, out_dir, progress, runner)
    from cosim.run.scenario_run import format_summary, run_scenario
    from cosim.runner import install_signal_handlers

    scenario, out_dir, progress, pacers = _scenario_of(args)
    install_signal_handlers()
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


#: What the isolated child of ``cosim run`` imports before its job arrives.
RUN_PRELOAD = ("cosim.run.isolated", "cosim.run.scenario_run", "cosim.run.assemble", "fmpy", "pyarrow.compute")


def _scenario_of(args: argparse.Namespace) -> tuple[Scenario, Path, bool | None, tuple[RealtimePacer, ...]]:
    """``(scenario, out_dir, progress, pacers)`` of ``cosim run``'s arguments (bad input raises)."""
    from cosim.loop.pacing import realtime_pacers
    from cosim.package_data import resolve_scenario_argument
    from cosim.scenario import load_scenario

    scenario = load_scenario(resolve_scenario_argument(args.scenario), args.overrides, unset=args.unset)
    out_dir = Path(args.output) if args.output else Path("results") / Path(args.scenario).stem
    progress = False if args.quiet else None
    pacers = realtime_pacers(args.realtime, args.overrun)  # checks --realtime before anything runs
    return scenario, out_dir, progress, pacers


def _run_isolated(
    args: argparse.Namespace, scenario: Scenario, out_dir: Path, progress: bool | None, runner: Runner
) -> int:
    """``cosim run`` in a child process (:func:`cosim.run.isolated.run_isolated`); the progress bar drawn here."""
    from cosim.loop.events import RunInfo, RunOutcome
    from cosim.loop.observers import ProgressBar
    from cosim.run.isolated import IsolatedRunError, run_isolated
    from cosim.run.scenario_run import format_summary, prepare_output_dir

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
            runner=runner,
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
        midway = isinstance(exc, IsolatedRunError) and exc.exit_code == 3 and exc.failure.kind == "error"
        if midway and getattr(exc, "original_class", None) is not ResultWriteError:  # it says where its files are
            print(
                f"cosim run: the run failed midway; what was recorded is in {out_dir}/ "
                "(metadata.json says when and why)",
                file=sys.stderr,
            )
        raise
    bar.on_finish(RunOutcome(status="completed", n_rows=sim.n_steps + 1))
    for line in value.get("warnings", ()):  # the child's warnings, as an in-process run prints them
        print(line, file=sys.stderr)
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


def compare(args: argparse.Namespace) -> int:
    """``cosim compare``: every selected method on every scenario; tables, figures, README block."""
    from cosim.package_data import resolve_scenario_argument
    from cosim.scenario import load_scenario
    from cosim.study import COMPARISON_METHODS, run_comparison, select_methods, update_readme

    if args.list_methods:
        for method in COMPARISON_METHODS:
            print(f"{method.id:<30} {json.dumps(method.controller_table())}  {method.description}")
        return 0
    _check_compare_overrides(args.overrides, args.unset)
    scenarios = [
        load_scenario(resolve_scenario_argument(path), args.overrides, unset=args.unset) for path in args.scenarios
    ]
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


# --------------------------------------------------------------------------- cosim sweep


def sweep(args: argparse.Namespace) -> int:
    """``cosim sweep``: check every sample (exit 2 before anything runs), run the missing ones, report
    (robustness table, figures, ``report.html``: :func:`cosim.sweep.page.write_sweep_report`), failed
    samples included."""
    from cosim.package_data import resolve_scenario_argument
    from cosim.runner import install_signal_handlers
    from cosim.sweep import prepare_sweep, run_sweep
    from cosim.sweep.page import write_sweep_report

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


# --------------------------------------------------------------------------- FMU, scenarios, exports


def build_fmu(args: argparse.Namespace) -> int:
    """``cosim build-fmu``: build (or reuse) the CartPendulum FMU; its path is the last line printed."""
    from cosim.plant_fmu.build import build_fmu as build

    print(build(args.fmi, output=args.output))
    return 0


def inspect_fmu(args: argparse.Namespace) -> int:
    """``cosim inspect PATH.fmu``: the FMU's variable table."""
    from cosim.fmi.variables import format_variable_table, read_fmu_variables

    print(format_variable_table(read_fmu_variables(args.fmu)))
    return 0


def scenarios(args: argparse.Namespace) -> int:
    """``cosim scenarios [NAME]``: the shipped scenarios with their descriptions, or one's path."""
    from cosim.package_data import scenario_description, scenario_dir, shipped_scenario, shipped_scenarios

    if args.name:
        print(shipped_scenario(args.name))
        return 0
    shipped = shipped_scenarios()
    width = max(len(name) for name in shipped)
    for name, path in shipped.items():
        print(f"{name:<{width}}  {scenario_description(path)}")
    print(f"(files in {scenario_dir()}; run one with `cosim run NAME -o DIR`)")
    return 0


def _load_for_export(args: argparse.Namespace) -> Scenario:
    from cosim.package_data import resolve_scenario_argument
    from cosim.scenario import load_scenario

    return load_scenario(resolve_scenario_argument(args.scenario), args.overrides, unset=args.unset)


def export_controller(args: argparse.Namespace) -> int:
    """``cosim export-controller``: the scenario's controller, designed now, as an FMI 2.0 CS FMU."""
    from cosim.export.controller_fmu import export_controller_fmu

    print(export_controller_fmu(_load_for_export(args), args.output))
    return 0


def export_ssp(args: argparse.Namespace) -> int:
    """``cosim export-ssp``: plant FMU, controller FMU, connections and parameters as an SSP 1.0 package."""
    from cosim.export.ssp import export_ssp as export

    print(export(_load_for_export(args), args.output, controller_fmu=args.controller_fmu))
    return 0
