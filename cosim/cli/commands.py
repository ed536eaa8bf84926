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
from typing import TYPE_CHECKING, Any

from cosim.cli.output import print_json
from cosim.errors import PlantSetupError, PlantTerminated, ResultWriteError, ScenarioError, SimulationError
from cosim.results.folder import hold_result_folder, report_left_behind
from cosim.status import phase, status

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
    from cosim.run.scenario_run import run_scenario
    from cosim.runner import install_signal_handlers

    scenario, out_dir, progress, pacers = _scenario_of(args)
    install_signal_handlers()
    try:
        result = run_scenario(scenario, out_dir, progress=progress, observers=pacers)
    except PlantSetupError:
        raise  # bad input: nothing was stepped, the error names the value the plant refused
    except PlantTerminated as exc:
        return _report_terminated(str(exc), out_dir, args)
    except SimulationError:
        print(
            f"cosim run: the run failed midway; what was recorded is in {out_dir}/ (metadata.json says when and why)",
            file=sys.stderr,
        )
        raise
    _print_run_summary(args, result.summary, out_dir, [p.name for p in result.files])
    return 0


def _print_run_summary(
    args: argparse.Namespace, summary: dict, out_dir: Path, files: list[str], *, extra: dict | None = None
) -> None:
    """The run's summary on stdout: the aligned metrics and the files, or (``--json``) one document."""
    from cosim.run.scenario_run import format_summary

    if getattr(args, "json", False):
        print_json(
            {"status": summary.get("status"), "summary": summary, "out_dir": out_dir, "files": files, **(extra or {})}
        )
        return
    print(format_summary(summary))
    print(f"results written to {out_dir}/: " + ", ".join(files))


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
    from cosim.run.scenario_run import prepare_output_dir

    existed = out_dir.exists()
    prepare_output_dir(out_dir)  # before the child starts: a folder that cannot be written is bad input
    # held from here to the end: a second run into the folder meanwhile is refused (exit 2)
    with hold_result_folder(out_dir) as left_behind:
        report_left_behind(left_behind)
        return _run_isolated_held(args, scenario, out_dir, progress, runner, existed)


def _run_isolated_held(
    args: argparse.Namespace, scenario: Scenario, out_dir: Path, progress: bool | None, runner: Runner, existed: bool
) -> int:
    """:func:`_run_isolated` once ``out_dir`` is held by this process."""
    from cosim.loop.events import RunInfo, RunOutcome
    from cosim.loop.observers import ProgressBar
    from cosim.run.isolated import BEFORE_STEPPING, IsolatedRunError, run_isolated

    bar = ProgressBar(enabled=progress)
    sim = scenario.simulation
    bar.on_start(RunInfo(columns=(), t0=sim.start, h=sim.step, n_steps=sim.n_steps))

    def on_progress(message: dict) -> None:
        if message.get("type") == "status":  # the child's status line ("drawing the figures ...")
            bar.end_line()
            status(str(message.get("text", "")))
        elif message.get("k", -1) >= 0:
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
            return _report_terminated(str(exc), out_dir, args)
        midway = (
            isinstance(exc, IsolatedRunError)
            and exc.exit_code == 3
            and exc.failure.kind == "error"
            # an error before the first step publishes nothing: no folder to point to
            and exc.failure.stage not in BEFORE_STEPPING
        )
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
    if value.get("closing_failure"):
        print(
            f"cosim run: warning: {value['closing_failure']['reason']}; the results are complete "
            f"(metadata.json: closing_failure)",
            file=sys.stderr,
        )
    if value.get("stray_processes"):
        from cosim.run.isolated import describe_strays

        print(
            f"cosim run: warning: {describe_strays(value['stray_processes'])} (metadata.json: stray_processes)",
            file=sys.stderr,
        )
    extra: dict[str, Any] = {}
    if value.get("closing_failure"):
        extra["closing_failure"] = value["closing_failure"]
    if value.get("stray_processes"):
        extra["stray_processes"] = value["stray_processes"]
    _print_run_summary(args, value["summary"], out_dir, list(value["files"]), extra=extra or None)
    return 0


def _report_terminated(message: str, out_dir: Path, args: argparse.Namespace | None = None) -> int:
    """Discard with terminate: not a failure (exit code 0), but never taken for a completed run."""
    if args is not None and getattr(args, "json", False):
        _print_terminated_json(out_dir)
    print(
        f"cosim run: {message}\ncosim run: the run was terminated by the FMU before its stop time; "
        f"the rows up to then are in {out_dir}/ (metadata.json says terminated)",
        file=sys.stderr,
    )
    return PlantTerminated.exit_code


def _print_terminated_json(out_dir: Path) -> None:
    """``--json`` of a run the FMU terminated: its folder's summary and files, as a completed run's."""
    try:
        summary = json.loads((out_dir / "summary.json").read_text(encoding="utf-8"))
        files = json.loads((out_dir / "metadata.json").read_text(encoding="utf-8")).get("files", [])
    except (OSError, ValueError):
        summary, files = {"status": "terminated"}, []
    print_json({"status": "terminated", "summary": summary, "out_dir": out_dir, "files": files})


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
    """``cosim compare``: every selected method on every scenario; tables, figures, the results block."""
    from cosim.package_data import resolve_scenario_argument
    from cosim.scenario import load_scenario
    from cosim.study import COMPARISON_METHODS, run_comparison, select_methods, update_readme, update_results_page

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
    if args.results_page or args.readme:
        option, page = ("--results-page", args.results_page) if args.results_page else ("--readme", args.readme)
        command = "cosim compare " + " ".join(args.scenarios) + f" -o {args.output}"
        command += (f" --jobs {args.jobs}" if args.jobs > 1 else "") + f" {option} {page}"
        update = update_results_page if args.results_page else update_readme
        path = update(page, result, command=command, figure_path=args.readme_figure)
        print(f"results block regenerated in {path}")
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
    from cosim.sweep.progress import SweepProgress
    from cosim.sweep.report import format_robustness, robustness_table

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
    bar: list[SweepProgress] = []  # made when the campaign knows how many samples it runs now
    failures: list[dict] = []

    def on_plan(n_to_run: int) -> None:
        if n_to_run < total:
            status(f"{total} samples: {total - n_to_run} done in {args.output}/ already, {n_to_run} to run")
        bar.append(SweepProgress(n_to_run, enabled=False if args.quiet else None).__enter__())

    def on_record(line: dict) -> None:
        if line.get("status") != "completed":
            failures.append(line)
        if bar:
            bar[0].sample_done(line)

    try:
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
            on_plan=on_plan,
        )
    finally:
        if bar:
            bar[0].__exit__(None, None, None)
    with phase("drawing the sweep's figures and writing its report"):
        files = write_sweep_report(Path(args.output), prepared.spec, outcome.frame)
    print(
        f"sweep written to {args.output}/: {total} samples, {outcome.ran} run now, {outcome.completed} completed, "
        f"{outcome.failed} failed" + (f", {outcome.missing} missing" if outcome.missing else "")
    )
    print("files: " + ", ".join(p.name for p in files))
    print()
    print(format_robustness(robustness_table(outcome.frame, prepared.spec, prepared.requirements)), end="")
    for line in failures[:_FAILURES_LISTED]:
        failure = line.get("failure") or {}
        print(f"failed: sample {line['index']} ({line['key']}): {failure.get('message', line.get('status'))}")
    if len(failures) > _FAILURES_LISTED:
        print(f"... and {len(failures) - _FAILURES_LISTED} more failed samples: see {args.output}/report.html")
    return outcome.exit_code


#: Failed samples of this run listed after the robustness table (the page lists them all).
_FAILURES_LISTED = 10


# --------------------------------------------------------------------------- cosim falsify


def falsify(args: argparse.Namespace) -> int:
    """``cosim falsify``: check the search (exit 2 before anything runs), run or resume its trials,
    write the counterexamples, falsification.json/.md and report.html."""
    from cosim.falsify.campaign import prepare_falsification
    from cosim.falsify.page import write_falsification_report
    from cosim.falsify.trials import run_falsification
    from cosim.package_data import resolve_scenario_argument
    from cosim.runner import install_signal_handlers

    prepared = prepare_falsification(
        resolve_scenario_argument(args.scenario),
        params=args.params,
        requirement=args.requirement,
        overrides=args.overrides,
        unset=args.unset,
        optimiser=args.optimizer,
        budget=args.budget,
        seed=args.seed,
        trials=args.trials,
        population=args.population,
        sigma0=args.sigma0,
    )
    install_signal_handlers()  # SIGTERM unwinds like Ctrl-C: workers and their children are ended
    stall = args.stall_timeout if args.timeout is None else min(args.stall_timeout, args.timeout)
    unit = prepared.requirement.unit

    def on_evaluation(evaluation: Any, ran_now: bool) -> None:
        if args.quiet:
            return
        rho = evaluation.robustness
        shown = f"robustness {rho:.6g} {unit}".rstrip() if rho is not None else evaluation.status
        failure = f": {evaluation.failure}" if evaluation.failure and rho is None else ""
        print(
            f"trial {evaluation.trial} evaluation {evaluation.evaluation:>4} {evaluation.key} "
            f"{evaluation.verdict}, {shown}{failure}" + ("" if ran_now else " (from the journal)"),
            flush=True,
        )

    outcome = run_falsification(
        prepared,
        Path(args.output),
        jobs=args.jobs,
        scheduler=args.scheduler,
        timeout=args.timeout,
        stall_timeout=stall,
        on_evaluation=on_evaluation,
    )
    files = write_falsification_report(prepared, outcome, Path(args.output))
    arch = outcome.arch_comp()
    name = prepared.requirement.name
    for trial in outcome.trials:
        least = trial.least
        found = "falsified" if trial.falsified else "not falsified"
        where = ""
        if least is not None:
            values = ", ".join(
                f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}" for k, v in least.values.items()
            )
            where = f"; least robustness {least.robustness:.6g} {unit}".rstrip() + f" ({values})"
        print(
            f"trial {trial.trial} (seed {trial.seed}): {name} {found} after {trial.simulations} simulations"
            + where
            + (f"; scenario: {Path(args.output) / trial.scenario_file}" if trial.scenario_file else "")
        )
    if arch["trials"] > 1:
        mean = "n/a" if arch["mean_simulations"] is None else f"{arch['mean_simulations']:.4g}"
        median = "n/a" if arch["median_simulations"] is None else f"{arch['median_simulations']:.4g}"
        print(
            f"ARCH-COMP: {arch['falsified']} of {arch['trials']} trials falsified; simulations needed: "
            f"mean {mean}, median {median}"
        )
    print(
        f"falsification written to {args.output}/ ({outcome.ran} simulations run now): "
        + ", ".join(p.name for p in files)
    )
    return 0


# --------------------------------------------------------------------------- FMU, scenarios, exports


def build_fmu(args: argparse.Namespace) -> int:
    """``cosim build-fmu``: build (or reuse) the CartPendulum FMU; its path is the last line printed."""
    from cosim.plant_fmu.build import build_fmu as build

    print(build(args.fmi, output=args.output))
    return 0


def inspect_fmu(args: argparse.Namespace) -> int:
    """``cosim inspect PATH.fmu [--json]``: the FMU's variable table (or JSON); what would
    matter only for running it is a warning on stderr."""
    from cosim.fmi.variables import format_variable_table, read_fmu_variables, summary_to_dict

    summary = read_fmu_variables(args.fmu)
    for warning in summary.warnings:
        print(f"cosim inspect: warning: {warning}", file=sys.stderr)
    if args.json:
        print(json.dumps(summary_to_dict(summary), indent=2))
    else:
        print(format_variable_table(summary))
    return 0


def scenarios(args: argparse.Namespace) -> int:
    """``cosim scenarios [NAME]``: the shipped scenarios with their descriptions, or one's path."""
    from cosim.package_data import scenario_description, scenario_dir, shipped_scenario, shipped_scenarios

    if args.name:
        path = shipped_scenario(args.name)
        if args.json:
            print_json({"name": path.stem, "path": path, "description": scenario_description(path)})
        else:
            print(path)
        return 0
    shipped = shipped_scenarios()
    if args.json:
        print_json(
            {
                "folder": scenario_dir(),
                "scenarios": [
                    {"name": name, "path": path, "description": scenario_description(path)}
                    for name, path in shipped.items()
                ],
            }
        )
        return 0
    width = max(len(name) for name in shipped)
    for name, path in shipped.items():
        print(f"{name:<{width}}  {scenario_description(path)}")
    print(f"(files in {scenario_dir()}; run one with `cosim run NAME -o DIR`)")
    return 0


def validate(args: argparse.Namespace) -> int:
    """``cosim validate PATH.fmu``: the loader's checks, each reported; exit 0, or 2 with an error finding."""
    from cosim.fmi.archive import validate_fmu

    found = validate_fmu(args.fmu)
    if args.json:
        print_json(found.to_dict())
    else:
        print(f"{found.path}:")
        for finding in found.findings:
            print(f"  {finding.status:<7} {finding.check}: {finding.message}")
        print("valid: a run's loader takes it" if found.ok else "not valid: a run refuses it (the error above)")
    return 0 if found.ok else 2


def simulate(args: argparse.Namespace) -> int:
    """``cosim simulate PATH.fmu``: an open-loop run of any FMU, FMPy's options; rows to a CSV or stdout."""
    from cosim.fmi.open_loop import OpenLoopSettings, read_input_csv
    from cosim.run.open_loop import simulate_open_loop
    from cosim.runner import install_signal_handlers

    settings = OpenLoopSettings(
        start_time=args.start_time,
        stop_time=args.stop_time,
        step=args.step,
        start_values=args.start_values,
        inputs=read_input_csv(args.input_file) if args.input_file else None,
        output_variables=args.output_variables,
        interface=args.interface_type,
    )
    install_signal_handlers()
    stall = args.stall_timeout if args.timeout is None else min(args.stall_timeout, args.timeout)
    record = simulate_open_loop(
        args.fmu,
        settings,
        args.output_file,
        isolated=not args.no_isolation,
        timeout=args.timeout,
        stall_timeout=stall,
    )
    where = record["output"] or "stdout"
    line = f"cosim simulate: {record['rows']} rows of {', '.join(record['columns'])} written to {where}"
    if record.get("terminated_at") is not None:
        line += f"; the FMU terminated the simulation at t = {record['terminated_at']!r} s, before the stop time"
    if record.get("warning_count"):
        line += f"; the FMU gave {record['warning_count']} warnings (-v shows its log)"
    print(line, file=sys.stderr)
    if record.get("closing_failure"):
        reason = record["closing_failure"]["reason"]
        print(f"cosim simulate: warning: {reason}; the rows are complete", file=sys.stderr)
    if record.get("stray_processes"):
        from cosim.run.isolated import describe_strays

        print(f"cosim simulate: warning: {describe_strays(record['stray_processes'])}", file=sys.stderr)
    return 0


def _load_for_export(args: argparse.Namespace) -> Scenario:
    from cosim.package_data import resolve_scenario_argument
    from cosim.scenario import load_scenario

    return load_scenario(resolve_scenario_argument(args.scenario), args.overrides, unset=args.unset)


def export_controller(args: argparse.Namespace) -> int:
    """``cosim export-controller``: the scenario's controller, designed now, as a Co-Simulation FMU."""
    from cosim.export.controller_fmu import export_controller_fmu

    print(export_controller_fmu(_load_for_export(args), args.output, form=args.form, fmi_version=args.fmi))
    return 0


def export_ssp(args: argparse.Namespace) -> int:
    """``cosim export-ssp``: plant FMU, controller FMU, connections and parameters as an SSP 1.0 package."""
    from cosim.export.ssp import export_ssp as export

    print(export(_load_for_export(args), args.output, controller_fmu=args.controller_fmu))
    return 0
