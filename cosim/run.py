"""One run: a resolved scenario in, a result folder out; and the ``cosim run`` command.

:func:`run_scenario` builds everything a run needs from the scenario alone (plant,
design model, controller, signal blocks, observers), runs the master and writes the
result folder. It keeps no global state and shares nothing between calls, so sweeps
can run many scenarios at once in separate processes.

On a failure midway, what was recorded is written (timeseries.csv, summary.json,
figures) and metadata.json says ``"status": "failed"`` with the time and the
reason; then the error propagates (``cosim run`` exits non-zero). metadata.json's
``failure.stage`` says where it happened: ``"setup"`` (scenario, FMU, mapping,
design model, controller: before the master started), ``"initialisation"`` (the
plant refused a parameter or start value or failed to initialise:
:class:`~cosim.errors.PlantSetupError`, bad input, exit code 2) or ``"simulation"``
(midway: :class:`~cosim.errors.SimulationError`, exit code 3).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import importlib.metadata
import os
import platform
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from cosim.blocks import ActuatorFault, Disturbance, ReferenceModel, Sinusoid, SinusoidSum
from cosim.errors import CosimError, OutputError, PlantSetupError, ScenarioError, SimulationError
from cosim.master import Master
from cosim.metrics import (
    METRIC_NAMES,
    METRIC_UNITS,
    MetricOptions,
    compute_metrics,
    extract_T_max,
    metric_notes,
    missing_metric_word,
)
from cosim.observers import ProgressBar, Recorder
from cosim.results import (
    FIGURE_STEMS,
    FINAL_ROW_NOTE,
    column_metadata,
    write_figures,
    write_json,
    write_timeseries_csv,
)
from cosim.scenario import STATE_NAMES, load_scenario, n_steps, validate_scenario

_PACKAGES = ("cartpendulum-cosim", "numpy", "scipy", "fmpy", "cvxpy", "pandas", "matplotlib", "numba")


@dataclass(frozen=True)
class RunResult:
    """What :func:`run_scenario` produced.

    Attributes
    ----------
    out_dir : Path
        The result folder.
    status : str
        ``"completed"`` (a failed run raises instead of returning).
    summary : dict
        The metrics (summary.json).
    metadata : dict
        metadata.json's content.
    files : tuple of Path
        Every file written.
    result : numpy.ndarray
        The recorded rows (structured array, ``time`` first).
    """

    out_dir: Path
    status: str
    summary: dict
    metadata: dict
    files: tuple[Path, ...]
    result: np.ndarray


def _utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def package_versions() -> dict[str, str | None]:
    """Versions of Python and of the packages a result depends on."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def prepare_output_dir(path: str | os.PathLike) -> Path:
    """Create the result folder ``path`` (with its parents) and check that files can be written in it.

    Meant to be called before anything runs, so that a run never computes results it
    cannot keep. An existing folder is used as it is (its files are replaced later,
    atomically, one at a time).

    Parameters
    ----------
    path : path-like
        The result folder.

    Returns
    -------
    Path
        ``path`` as a :class:`pathlib.Path`.

    Raises
    ------
    cosim.errors.OutputError
        If ``path`` (or a parent) exists and is not a folder, cannot be created, or
        no file can be created in it; the message names the folder and the reason.
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise OutputError(f"result folder {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        blocking = next((p for p in out.parents if p.exists() and not p.is_dir()), None)
        if blocking is not None:
            raise OutputError(f"result folder {out}: cannot be created: {blocking} is a file, "
                              "not a folder") from exc
        # e.g. a read-only or virtual file system (/proc), no permission
        raise OutputError(f"result folder {out}: cannot be created: {exc.strerror or exc}") from exc
    # The results are written atomically through a temporary file next to each result:
    # make sure such a file can be created here at all, before the run.
    try:
        fd, probe = tempfile.mkstemp(dir=out, prefix=".cosim-write-check-", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"result folder {out}: no file can be written in it: {exc.strerror or exc}") from exc
    os.close(fd)
    os.unlink(probe)
    return out


def _source(scenario: Mapping[str, Any]) -> str:
    return scenario["scenario"].get("file") or "scenario"


# --------------------------------------------------------------------------- building blocks


def reference_signal(scenario: Mapping[str, Any]) -> SinusoidSum:
    """The reference input r(t) of a resolved scenario."""
    ref = scenario["reference"]
    return SinusoidSum(terms=tuple(Sinusoid(**t) for t in ref["terms"]), offset=ref["offset"])


def disturbance_block(scenario: Mapping[str, Any]) -> Disturbance:
    """The disturbance block of a resolved scenario."""
    d = scenario["disturbance"]
    if d["type"] == "none":
        return Disturbance()
    return Disturbance(
        kind=d["type"],
        mass_matrix=d["mass_matrix"],
        amplitudes=tuple(d["amplitudes"]),
        coefficients=tuple(d["coefficients"]),
        random_gain=d["random_gain"],
        seed=d["seed"],
    )


def fault_block(scenario: Mapping[str, Any]) -> ActuatorFault:
    """The actuator-fault block of a resolved scenario."""
    f = scenario["actuator_fault"]
    return ActuatorFault(
        effectiveness=f["effectiveness"],
        bias=f["bias"],
        error_gains=tuple(f["error_gains"]),
        sinusoids=tuple(Sinusoid(**s) for s in f["sinusoids"]),
    )


def fmu_path(scenario: Mapping[str, Any]) -> Path:
    """The plant FMU: the scenario's, or our own built on demand."""
    if scenario["plant"]["fmu"]:
        path = Path(scenario["plant"]["fmu"])
        if not path.is_file():
            raise ScenarioError(f"{_source(scenario)}: [plant].fmu = {str(path)!r}: no such file")
        return path
    from cosim.fmu_build import default_fmu_path

    return Path(default_fmu_path(scenario["plant"]["fmi"]))


def fmu_parameters(scenario: Mapping[str, Any]) -> dict[str, Any]:
    """FMU parameters to set: ``[plant.parameters]`` plus the initial state in FMU units."""
    plant = scenario["plant"]
    params = dict(plant["parameters"])
    for name in STATE_NAMES:
        if name not in plant["initial_state"]:
            continue
        entry = plant["initial_state_parameters"][name]
        variable = entry["variable"]
        if variable in params:
            raise ScenarioError(
                f"{_source(scenario)}: [plant.initial_state].{name} sets the FMU parameter "
                f"{variable!r}, which [plant.parameters] sets too: give it in one place only"
            )
        params[variable] = (plant["initial_state"][name] - entry["offset"]) / entry["scale"]
    return params


def plant_mapping(scenario: Mapping[str, Any]):
    """The :class:`cosim.fmu_plant.PlantMapping` of a resolved scenario, parameters included."""
    from cosim.fmu_plant import PlantMapping

    mapping = scenario["plant"]["mapping"]
    if mapping is None:
        base = PlantMapping.default()
    elif isinstance(mapping, str):
        base = PlantMapping.from_toml(mapping)
    else:
        base = PlantMapping.from_dict(mapping, source=f"{_source(scenario)}: [plant].mapping")
    extra = fmu_parameters(scenario)
    if not extra:
        return base
    return dataclasses.replace(base, parameters={**dict(base.parameters), **extra})


def design_model(scenario: Mapping[str, Any], *, fmu: Path | None = None, mapping=None) -> tuple[np.ndarray, np.ndarray]:
    """The controller's design model (A, B) from parameters, matrices or the FMU itself."""
    design = scenario["design"]
    if design["source"] == "parameters":
        from controller.design import linear_model

        A, B = linear_model(**design["parameters"])
    elif design["source"] == "matrices":
        A, B = design["A"], design["B"]
    else:
        from cosim.linearize import linearize_fmu

        if fmu is None:
            raise ScenarioError(f'{_source(scenario)}: [design].source = "linearize" needs a plant FMU')
        A, B = linearize_fmu(
            fmu, mapping, operating_point=design["operating_point"], input_point=design["input_point"]
        )
    return np.asarray(A, dtype=float).reshape(4, 4), np.asarray(B, dtype=float).reshape(4)


def build_controller(scenario: Mapping[str, Any], A: np.ndarray, B: np.ndarray):
    """The scenario's controller, its ``[controller]`` options validated by the controller package."""
    from controller import make_controller

    options = {k: v for k, v in scenario["controller"].items() if k != "method"}
    table = options.get("u")  # open-loop input table: its csv path is relative to the scenario file
    if isinstance(table, Mapping) and isinstance(table.get("csv"), str) and scenario["scenario"].get("file"):
        options["u"] = {**table, "csv": str(Path(scenario["scenario"]["file"]).parent / table["csv"])}
    try:
        return make_controller(
            scenario["controller"]["method"], A=A, B=B.reshape(4, 1), h=scenario["simulation"]["step"], options=options
        )
    except ValueError as exc:  # ControllerConfigError, DesignError: the user's [controller] table
        raise ScenarioError(f"{_source(scenario)}: [controller]: {exc}") from exc


def build_master(scenario: Mapping[str, Any], plant, controller, A: np.ndarray, B: np.ndarray) -> Master:
    """The scenario's master loop around a plant and a controller (reference, disturbance, fault)."""
    sim = scenario["simulation"]
    return Master(
        plant,
        controller,
        ReferenceModel(A, B, reference_signal(scenario)),
        t0=sim["start"],
        h=sim["step"],
        n_steps=n_steps(scenario),
        disturbance=disturbance_block(scenario),
        fault=fault_block(scenario),
    )


def _default_plant(scenario: Mapping[str, Any], context: dict) -> Any:
    from cosim.fmu_plant import FmuPlant

    plant = FmuPlant(context["fmu_path"], context["mapping"], interface=scenario["plant"]["interface"])
    context["fmu_info"] = {
        **{k: (str(v) if isinstance(v, Path) else v) for k, v in dataclasses.asdict(plant.info).items()},
        "interface_used": plant.interface_used,
    }
    return plant


# --------------------------------------------------------------------------- the run


def run_scenario(
    scenario: Mapping[str, Any],
    out_dir: str | os.PathLike,
    *,
    progress: bool | None = None,
    plant_factory: Callable[[Mapping[str, Any], dict], Any] | None = None,
    controller_factory: Callable[[Mapping[str, Any], np.ndarray, np.ndarray], Any] | None = None,
) -> RunResult:
    """Run one resolved scenario and write its result folder.

    Parameters
    ----------
    scenario : mapping
        A resolved scenario (:func:`cosim.scenario.load_scenario`); validated again here.
    out_dir : path-like
        The result folder; created if missing (:func:`prepare_output_dir`, before
        anything runs); files in it are replaced atomically.
    progress : bool, optional
        Progress bar on stderr; by default exactly when stderr is a terminal.
    plant_factory : callable, optional
        ``f(scenario, context) -> Plant`` replacing the FMU plant (tests, other
        plants); ``context`` holds ``fmu_path`` and ``mapping`` (None here).
    controller_factory : callable, optional
        ``f(scenario, A, B) -> Controller`` replacing :func:`controller.make_controller`.

    Returns
    -------
    RunResult

    Raises
    ------
    cosim.errors.OutputError
        The result folder cannot be created or written (before anything runs).
    cosim.errors.CosimError
        Bad scenario, FMU or mapping (before the run), or SimulationError midway;
        in the latter case the files hold what was recorded and metadata says failed.
    """
    wall_start = time.perf_counter()
    started = _utc_now()
    scenario = validate_scenario(scenario, source=scenario.get("scenario", {}).get("file"))
    out = prepare_output_dir(out_dir)
    context: dict[str, Any] = {"fmu_path": None, "mapping": None, "fmu_info": None}
    recorder = Recorder()
    controller = None
    A = B = None
    failure: BaseException | None = None
    outcome = None
    try:
        if plant_factory is None:
            context["fmu_path"] = fmu_path(scenario)
            context["mapping"] = plant_mapping(scenario)
            context["fmu_info"] = {"path": str(context["fmu_path"])}
        A, B = design_model(scenario, fmu=context["fmu_path"], mapping=context["mapping"])
        controller = (controller_factory or build_controller)(scenario, A, B)
        plant = (plant_factory or _default_plant)(scenario, context)
        try:
            master = build_master(scenario, plant, controller, A, B)
            outcome = master.run([recorder, ProgressBar(enabled=progress)])
        finally:
            plant.close()
    except BaseException as exc:  # noqa: BLE001 - record, then re-raise below
        failure = exc

    result = recorder.result()
    status = "failed" if failure is not None else "completed"
    report: dict | None = None
    if controller is not None:
        try:
            report = controller.report()
        except Exception as exc:  # a report failure must not hide the run's outcome
            report = {"error": f"report() failed: {exc}"}
    metric_options = MetricOptions(**scenario["metrics"])
    summary: dict[str, Any] = {"scenario": scenario["scenario"]["name"], "status": status, "rows": int(len(result))}
    if len(result):
        summary.update(
            compute_metrics(result, options=metric_options, T_max=extract_T_max(report), completed=failure is None)
        )
    else:
        summary.update({name: None for name in METRIC_NAMES})
    summary["metric_notes"] = metric_notes(result, summary, options=metric_options, report=report,
                                           completed=failure is None)
    summary["units"] = {name: METRIC_UNITS[name] for name in METRIC_NAMES}
    summary["metric_options"] = dataclasses.asdict(metric_options)

    files: list[Path] = []
    write_errors: list[str] = []

    def _attempt(fn, *args, **kwargs):
        try:
            value = fn(*args, **kwargs)
        except Exception as exc:  # keep going: the other files and the metadata still matter
            write_errors.append(f"{getattr(fn, '__name__', fn)}: {exc}")
            return None
        return value

    if len(result):  # a run that failed before its first row has no time series, not an empty one
        path = _attempt(write_timeseries_csv, result, out / "timeseries.csv")
        if path:
            files.append(path)
    path = _attempt(write_json, out / "summary.json", summary)
    if path:
        files.append(path)
    if scenario["output"]["figures"] and len(result) >= 2:
        figures = _attempt(
            write_figures,
            result,
            out,
            label=scenario["scenario"]["name"],
            tolerances=(metric_options.tolerance_e_d, metric_options.tolerance_e_theta),
            formats=scenario["output"].get("formats", ("png",)),
            dpi=scenario["output"].get("dpi", 110),
            width=scenario["output"].get("width", 8.0),
        )
        files.extend(figures or [])

    # A result file of an earlier run in the same folder that this run did not write
    # would be read as this run's: remove it (metadata.json is always rewritten below).
    written = {p.name for p in files}
    for stale in ("timeseries.csv", "summary.json", "report.html",
                  *(f"{stem}.{fmt}" for stem in FIGURE_STEMS for fmt in ("png", "pdf", "svg"))):
        if stale not in written:
            try:
                (out / stale).unlink()
            except FileNotFoundError:
                pass

    failure_info = None
    if failure is not None:
        rec_outcome = recorder.outcome
        failure_info = {
            "time": rec_outcome.failure_time if rec_outcome is not None else None,
            "reason": str(failure) or type(failure).__name__,
            "error_type": type(failure).__name__,
            # "setup": before the master started (scenario, FMU, mapping, design model,
            # controller); else the master's stage, "initialisation" or "simulation".
            "stage": (rec_outcome.stage or "simulation") if rec_outcome is not None else "setup",
        }
    seeds = {"disturbance": scenario["disturbance"]["seed"]} if scenario["disturbance"]["type"] == "paper-random" else {}
    metadata = {
        "status": status,
        "failure": failure_info,
        "rows": int(len(result)),
        "column_order": list(recorder.columns),
        "columns": column_metadata(recorder.columns, signal_info=getattr(controller, "signal_info", None)),
        "notes": {
            "timing": "row k holds the outputs read at t_k and the inputs applied over [t_k, t_k + h) (zero-order hold)",
            "final_row": FINAL_ROW_NOTE,
        },
        "scenario": scenario,
        "fmu": context["fmu_info"],
        "design_model": {"A": A, "B": B},
        "controller": {
            "method": scenario["controller"]["method"],
            "name": getattr(controller, "name", None),
            "signal_names": list(getattr(controller, "signal_names", ())),
            "report": report,
        },
        "seeds": seeds,
        "packages": package_versions(),
        "platform": platform.platform(),
        "started_utc": started,
        "finished_utc": _utc_now(),
        "wall_time_s": time.perf_counter() - wall_start,
        "files": sorted(p.name for p in files) + ["metadata.json"],
        "write_errors": write_errors,
    }
    write_json(out / "metadata.json", metadata)
    files.append(out / "metadata.json")
    if scenario["output"].get("report", True):  # issue 12: report.html, failures included
        from cosim.report import write_report

        path = _attempt(write_report, out)
        if path:
            files.append(path)
    if failure is not None:
        raise failure
    if write_errors:
        raise CosimError(f"{out}: the run completed but writing failed: " + "; ".join(write_errors))
    return RunResult(
        out_dir=out,
        status=outcome.status if outcome else status,
        summary=summary,
        metadata=metadata,
        files=tuple(files),
        result=result,
    )


# --------------------------------------------------------------------------- CLI


def format_summary(summary: Mapping[str, Any]) -> str:
    """The summary as aligned ``name = value unit`` lines."""
    lines = [f"scenario {summary.get('scenario')}: {summary.get('status')} ({summary.get('rows')} rows)"]
    units = summary.get("units", {})
    for name in METRIC_NAMES:
        value = summary.get(name)
        text = missing_metric_word(name, value) or f"{value:.6g} {units.get(name, '')}".rstrip()
        lines.append(f"  {name:<22} {text}")
    return "\n".join(lines)


def _handle(args) -> int:
    scenario = load_scenario(args.scenario, args.overrides or ())
    out_dir = Path(args.output) if args.output else Path("results") / Path(args.scenario).stem
    progress = False if args.quiet else None
    try:
        result = run_scenario(scenario, out_dir, progress=progress)
    except PlantSetupError:
        raise  # bad input: nothing was stepped, the error names the value the plant refused
    except SimulationError:
        print(f"cosim run: the run failed midway; what was recorded is in {out_dir}/ "
              "(metadata.json says when and why)", file=sys.stderr)
        raise
    print(format_summary(result.summary))
    print(f"results written to {out_dir}/: " + ", ".join(p.name for p in result.files))
    return 0


def register(subparsers) -> None:
    """Add ``cosim run`` to the CLI."""
    parser = subparsers.add_parser(
        "run",
        help="run a scenario (TOML) and write timeseries.csv, metadata.json, summary.json and figures",
        description="Run a co-simulation scenario and write its result folder.",
    )
    parser.add_argument("scenario", help="scenario TOML file, e.g. scenarios/paper-s1.toml")
    parser.add_argument("-o", "--output", metavar="DIR", help="result folder (default: results/<scenario name>)")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario key (dotted path, TOML value), e.g. --set simulation.stop=10; repeatable",
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=_handle)
