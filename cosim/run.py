"""One run: a :class:`~cosim.scenario.Scenario` in, a result folder out.

:func:`run_scenario` takes three plain steps: :func:`assemble` builds the parts from
the scenario alone (plant, design model, controller, signal blocks, master),
``Master.run`` runs them with the observers, :func:`write_result_folder` writes
timeseries.csv, summary.json, the figures, ``scenario.toml`` (the resolved scenario:
``cosim run RESULT/scenario.toml`` reproduces the run) and metadata.json. It keeps
no global state and shares nothing between calls, so sweeps can run many scenarios
at once in separate processes. The ``cosim run`` command is in :mod:`cosim.cli`.

metadata.json's ``fmu`` block is what the plant says of itself: its ``provenance``
property (FMU name, FMI version, SHA-256, interface used), read with ``getattr`` so a
plant without one (a mock) gives ``null``; no side channel between factory and run.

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
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from cosim.blocks import ActuatorFault, Disturbance, ReferenceModel, SinusoidSum
from cosim.errors import CosimError, OutputError, PlantTerminated, ScenarioError
from cosim.master import Master
from cosim.metrics import (
    METRIC_NAMES,
    METRIC_UNITS,
    compute_metrics,
    extract_T_max,
    metric_notes,
    missing_metric_word,
)
from cosim.observers import ProgressBar, Recorder
from cosim.result_folder import ResultFolder
from cosim.results import (
    FINAL_ROW_NOTE,
    column_metadata,
    write_figures,
    write_json,
    write_text,
    write_timeseries_csv,
)
from cosim.streaming import CsvStreamWriter
from cosim.scenario import Scenario, validate_scenario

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

    def dataframe(self):
        """The recorded rows as a :class:`pandas.DataFrame` (columns as in timeseries.csv)."""
        import pandas as pd

        return pd.DataFrame.from_records(self.result)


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


def _source(scenario: Scenario) -> str:
    return scenario.info.file or "scenario"


# --------------------------------------------------------------------------- the parts


def reference_signal(scenario: Scenario) -> SinusoidSum:
    """The reference input r(t) of a scenario."""
    return SinusoidSum(terms=scenario.reference.terms, offset=scenario.reference.offset)


def disturbance_block(scenario: Scenario) -> Disturbance:
    """The disturbance block of a scenario."""
    d = scenario.disturbance
    if d.type == "none":
        return Disturbance()
    assert d.mass_matrix is not None  # the loader requires it for an active disturbance
    return Disturbance(
        kind=d.type,
        mass_matrix=d.mass_matrix,
        amplitudes=d.amplitudes,
        coefficients=d.coefficients,
        random_gain=d.random_gain,
        seed=d.seed,
    )


def fault_block(scenario: Scenario) -> ActuatorFault:
    """The actuator-fault block of a scenario."""
    f = scenario.actuator_fault
    return ActuatorFault(effectiveness=f.effectiveness, bias=f.bias, error_gains=f.error_gains, sinusoids=f.sinusoids)


def fmu_path(scenario: Scenario) -> Path:
    """The plant FMU: the scenario's, or our own built on demand."""
    if scenario.plant.fmu:
        path = Path(scenario.plant.fmu)
        if not path.is_file():
            raise ScenarioError(f"{_source(scenario)}: [plant].fmu = {str(path)!r}: no such file")
        return path
    from cosim.fmu_build import default_fmu_path

    return Path(default_fmu_path(scenario.plant.fmi))


def plant_mapping(scenario: Scenario):
    """The :class:`cosim.fmi.PlantMapping` of a scenario, its parameters and initial state included."""
    from cosim.fmi import PlantMapping

    base = scenario.plant.mapping if scenario.plant.mapping is not None else PlantMapping.default()
    extra = scenario.plant.start_values()
    if not extra:
        return base
    return dataclasses.replace(base, parameters={**dict(base.parameters), **extra})


def design_model(scenario: Scenario, *, fmu: Path | None = None, mapping=None) -> tuple[np.ndarray, np.ndarray]:
    """The controller's design model (A, B) from parameters, matrices or the FMU itself."""
    design = scenario.design
    A: Any
    B: Any
    if design.source == "parameters":
        from controller.design import linear_model

        assert design.parameters is not None  # the loader fills them in for this source
        A, B = linear_model(**design.parameters)
    elif design.source == "matrices":
        A, B = design.A, design.B
    else:
        from cosim.fmi import linearize_fmu

        if fmu is None:
            raise ScenarioError(f'{_source(scenario)}: [design].source = "linearize" needs a plant FMU')
        A, B = linearize_fmu(
            fmu, mapping, operating_point=list(design.operating_point), input_point=design.input_point
        )
    return np.asarray(A, dtype=float).reshape(4, 4), np.asarray(B, dtype=float).reshape(4)


def build_controller(scenario: Scenario, A: np.ndarray, B: np.ndarray):
    """The scenario's controller from its ``[controller]`` table (checked on load)."""
    from controller import make_controller

    if scenario.controller.method == "fmu":  # a controller FMU in the loop (cosim.export.fmu_controller)
        from cosim.export.fmu_controller import build_fmu_controller

        return build_fmu_controller(scenario, A, B)
    try:
        return make_controller(
            scenario.controller.method, A=A, B=B.reshape(4, 1), h=scenario.simulation.step,
            options=dict(scenario.controller.options),
        )  # fmt: skip
    except ValueError as exc:  # ControllerConfigError, DesignError: the user's [controller] table
        raise ScenarioError(f"{_source(scenario)}: [controller]: {exc}") from exc


def build_master(scenario: Scenario, plant, controller, A: np.ndarray, B: np.ndarray) -> Master:
    """The scenario's master loop around a plant and a controller (reference, disturbance, fault)."""
    sim = scenario.simulation
    return Master(
        plant,
        controller,
        ReferenceModel(A, B, reference_signal(scenario)),
        t0=sim.start,
        h=sim.step,
        n_steps=sim.n_steps,
        disturbance=disturbance_block(scenario),
        fault=fault_block(scenario),
    )


def plant_provenance(plant) -> dict | None:
    """What a plant says of itself (FMU name, FMI version, SHA-256, interface used); None if nothing.

    Read from the plant's ``provenance`` property; a mock plant without one gives None.
    """
    provenance = getattr(plant, "provenance", None)
    return dict(provenance) if provenance is not None else None


@dataclass
class RunParts:
    """What :func:`assemble` built, filled in as it goes (a failed assembly keeps the parts it made)."""

    fmu_path: Path | None = None
    mapping: Any = None
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    controller: Any = None
    plant: Any = None
    master: Master | None = None
    fmu_info: dict | None = None
    plausibility: dict | None = None


def assemble(
    scenario: Scenario,
    parts: RunParts,
    *,
    plant_factory: Callable[[Scenario], Any] | None = None,
    controller_factory: Callable[[Scenario, np.ndarray, np.ndarray], Any] | None = None,
    controller: Any = None,
) -> RunParts:
    """Step 1 of a run: build the parts from the scenario into ``parts`` (see :func:`run_scenario`)."""
    if plant_factory is None:
        parts.fmu_path = fmu_path(scenario)
        parts.mapping = plant_mapping(scenario)
        parts.fmu_info = {"path": str(parts.fmu_path)}
    parts.A, parts.B = design_model(scenario, fmu=parts.fmu_path, mapping=parts.mapping)
    if controller is not None:
        parts.controller = controller
    else:
        parts.controller = (controller_factory or build_controller)(scenario, parts.A, parts.B)
    if plant_factory is None:
        from cosim.fmi import FmuPlant

        assert parts.fmu_path is not None
        parts.plant = FmuPlant(parts.fmu_path, parts.mapping, interface=scenario.plant.interface)
    else:
        parts.plant = plant_factory(scenario)
    parts.fmu_info = plant_provenance(parts.plant) or parts.fmu_info
    if plant_factory is None:  # after FmuPlant checked the mapping's names, causalities and types
        from cosim.plausibility import check_plausibility, initial_operating_point

        assert parts.fmu_path is not None
        parts.plausibility = check_plausibility(
            parts.fmu_path, parts.mapping, parts.A, parts.B, mode=scenario.plant.plausibility,
            operating_point=initial_operating_point(scenario.plant.initial_state), source=_source(scenario),
            design_is_fmu=scenario.design.source == "linearize")  # fmt: skip
    parts.master = build_master(scenario, parts.plant, parts.controller, parts.A, parts.B)
    return parts


# --------------------------------------------------------------------------- the result folder


def _controller_report(controller) -> dict | None:
    if controller is None:
        return None
    try:
        return controller.report()
    except Exception as exc:  # a report failure must not hide the run's outcome
        return {"error": f"report() failed: {exc}"}


def run_status(failure: BaseException | None) -> str:
    """What a run's folder says it is: completed, terminated (by the FMU), interrupted or failed."""
    if failure is None:
        return "completed"
    if isinstance(failure, (KeyboardInterrupt, SystemExit)):
        return "interrupted"
    if isinstance(failure, PlantTerminated):
        return "terminated"
    return "failed"


def _summary(
    scenario: Scenario, result: np.ndarray, report: dict | None, status: str, observers: Sequence[Any] = ()
) -> dict[str, Any]:
    metric_options = scenario.metrics
    summary: dict[str, Any] = {"scenario": scenario.name, "status": status, "rows": int(len(result))}
    if len(result):
        completed = status == "completed"
        summary.update(compute_metrics(result, options=metric_options, T_max=extract_T_max(report), completed=completed))
    else:
        summary.update({name: None for name in METRIC_NAMES})
    summary["metric_notes"] = metric_notes(
        result, summary, options=metric_options, report=report, completed=status == "completed"
    )
    for obs in observers:
        summary.update(obs.summary() if hasattr(obs, "summary") else {})
    summary["units"] = {name: METRIC_UNITS[name] for name in METRIC_NAMES}
    summary["metric_options"] = dataclasses.asdict(metric_options)
    return summary


def _scenario_toml_header(scenario: Scenario) -> str:
    lines = ["The resolved scenario of this run: cosim run scenario.toml -o OTHER reproduces it."]
    if scenario.info.file:
        lines.append(f"Loaded from {scenario.info.file}")
    lines += [f"  --unset {text}" for text in scenario.info.unset]
    lines += [f"  --set {text}" for text in scenario.info.overrides]
    return "\n".join(lines)


def _fmu_warnings(plant: Any) -> dict[str, Any] | None:
    """The FMU's warnings (count, and the first ones kept with time and log lines), if the plant counts them."""
    if plant is None or not hasattr(plant, "warning_count"):
        return None
    return {"count": int(plant.warning_count), "kept": [w.to_dict() for w in plant.warnings]}


def write_result_folder(
    out: Path,
    scenario: Scenario,
    parts: RunParts,
    recorder: Recorder,
    failure: BaseException | None,
    *,
    started: str,
    wall_start: float,
    observers: Sequence[Any] = (),
    streamed_rows: int = 0,
) -> tuple[dict, dict, list[Path], list[str]]:
    """Step 3 of a run: write what was recorded into ``out``; return (summary, metadata, files, write errors).

    Writes timeseries.csv (if any row, unless ``streamed_rows`` says every row is
    already there: :class:`cosim.streaming.CsvStreamWriter` writes the same bytes),
    summary.json, the figures, scenario.toml and metadata.json (always, last).
    :func:`run_scenario` calls it on its staging folder (:mod:`cosim.result_folder`).
    """
    result = recorder.result()
    report = _controller_report(parts.controller)
    summary = _summary(scenario, result, report, run_status(failure), observers)
    files: list[Path] = []
    write_errors: list[str] = []

    def _attempt(fn, *args, **kwargs):
        try:
            value = fn(*args, **kwargs)
        except Exception as exc:  # keep going: the other files and the metadata still matter
            write_errors.append(f"{getattr(fn, '__name__', fn)}: {exc}")
            return None
        return value

    if len(result) and streamed_rows == len(result):
        files.append(out / "timeseries.csv")
    elif len(result):  # a run that failed before its first row has no time series, not an empty one
        path = _attempt(write_timeseries_csv, result, out / "timeseries.csv")
        if path:
            files.append(path)
    path = _attempt(write_json, out / "summary.json", summary)
    if path:
        files.append(path)
    if scenario.output.figures and len(result) >= 2:
        figures = _attempt(
            write_figures,
            result,
            out,
            label=scenario.name,
            tolerances=(scenario.metrics.tolerance_e_d, scenario.metrics.tolerance_e_theta),
            formats=scenario.output.formats,
            dpi=scenario.output.dpi,
            width=scenario.output.width,
        )
        files.extend(figures or [])
    path = _attempt(write_text, out / "scenario.toml", scenario.to_toml(header=_scenario_toml_header(scenario)))
    if path:
        files.append(path)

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
        if isinstance(failure, PlantTerminated):  # not a failure: the FMU's model ends there
            failure_info.update(time=failure.time, reason=f"terminated by the FMU at t = {failure.time!r} s: {failure}")
    disturbance = scenario.disturbance
    controller = parts.controller
    metadata = {
        "status": summary["status"],
        "failure": failure_info,
        "rows": int(len(result)),
        "column_order": list(recorder.columns),
        "columns": column_metadata(recorder.columns, signal_info=getattr(controller, "signal_info", None)),
        "notes": {
            "timing": "row k holds the outputs read at t_k and the inputs applied over [t_k, t_k + h) (zero-order hold)",
            "final_row": FINAL_ROW_NOTE,
        },
        "scenario": scenario.to_dict(),
        "overrides": {"set": list(scenario.info.overrides), "unset": list(scenario.info.unset)},
        "fmu": parts.fmu_info,
        "fmu_warnings": _fmu_warnings(parts.plant),
        "plausibility": parts.plausibility,
        "design_model": {"A": parts.A, "B": parts.B},
        "controller": {
            "method": scenario.controller.method,
            "name": getattr(controller, "name", None),
            "signal_names": list(getattr(controller, "signal_names", ())),
            "report": report,
        },
        "seeds": {"disturbance": disturbance.seed} if disturbance.type == "paper-random" else {},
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
    if scenario.output.report:  # report.html reads the folder: after metadata.json, failures included
        from cosim.report import write_report

        path = _attempt(write_report, out)
        if path:
            files.append(path)
    return summary, metadata, files, write_errors


# --------------------------------------------------------------------------- the run


def run_scenario(
    scenario: Scenario | Mapping[str, Any],
    out_dir: str | os.PathLike,
    *,
    progress: bool | None = None,
    plant_factory: Callable[[Scenario], Any] | None = None,
    controller_factory: Callable[[Scenario, np.ndarray, np.ndarray], Any] | None = None,
    controller: Any = None,
    observers: Sequence[Any] = (),
    stream_block_seconds: float = 1.0,
    before_free: Callable[[], None] | None = None,
) -> RunResult:
    """Run one scenario and write its result folder.

    Parameters
    ----------
    scenario : Scenario
        From :func:`cosim.scenario.load_scenario` (a mapping of tables is validated first).
    out_dir : path-like
        The result folder; created if missing (:func:`prepare_output_dir`, before
        anything runs); files in it are replaced atomically.
    progress : bool, optional
        Progress bar on stderr; by default exactly when stderr is a terminal.
    plant_factory : callable, optional
        ``f(scenario) -> Plant`` replacing the FMU plant (tests, other plants). The
        plant's ``provenance`` (if it has one) goes to metadata.json's ``fmu``.
    controller_factory : callable, optional
        ``f(scenario, A, B) -> Controller`` replacing :func:`controller.make_controller`.
    controller : object, optional
        A controller object to use as it is (``reset``, ``step``, ``signals``, see
        :class:`controller.base.Controller`); ``[controller]`` is then only recorded.
    observers : sequence, optional
        Extra master observers (e.g. :class:`cosim.pacing.RealtimePacer`); one with a
        ``summary()`` method adds its entries to summary.json.
    stream_block_seconds : float
        Simulated time (s) per block of rows appended to timeseries.csv while the run goes.
    before_free : callable, optional
        Called after the result folder is published, just before the FMU instance is
        freed (the FMU is terminated when the loop ends, freed last): the isolated
        runner marks the stage ``"freeing"`` with it, so a crash in
        ``fmi2FreeInstance`` is known to have happened after a complete result.

    Notes
    -----
    The folder follows :mod:`cosim.result_folder`: the run writes into a staging folder
    inside ``out_dir`` (metadata.json first, ``"status": "running"``; rows streamed by
    :class:`cosim.streaming.CsvStreamWriter`), which replaces the folder's result
    files only when the run ends. A failure before the first plant step (stage
    ``"setup"`` or ``"initialisation"``) leaves ``out_dir`` exactly as it was; a run
    that ends otherwise without completing keeps a complete earlier result in
    ``out_dir/previous/``. A run the FMU terminated (discard with terminate) is
    ``"terminated"``: rows kept, :class:`cosim.errors.PlantTerminated` raised.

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
    if not isinstance(scenario, Scenario):
        scenario = validate_scenario(scenario, source=scenario.get("scenario", {}).get("file"))
    existed = Path(out_dir).exists()
    out = prepare_output_dir(out_dir)
    folder = ResultFolder.begin(out)
    folder.created_target = not existed  # a folder this run created goes again if nothing is stepped
    stage_dir = folder.staging
    write_json(stage_dir / "metadata.json", {
        "status": "running", "pid": os.getpid(), "started_utc": started, "scenario": scenario.to_dict(),
        "notes": {"running": "the run has not ended (or was killed): timeseries.csv holds the rows up to "
                             "the last block written"},
    })  # fmt: skip
    stream = CsvStreamWriter(stage_dir / "timeseries.csv", block_seconds=stream_block_seconds)
    parts = RunParts()
    recorder = Recorder()
    failure: BaseException | None = None
    outcome = None
    try:
        assemble(scenario, parts, plant_factory=plant_factory, controller_factory=controller_factory, controller=controller)
        try:
            assert parts.master is not None
            outcome = parts.master.run([recorder, stream, *observers, ProgressBar(enabled=progress)])
        finally:
            # terminated now, freed after the folder is published (a crash in FreeInstance loses nothing)
            getattr(parts.plant, "terminate", parts.plant.close)()
    except BaseException as exc:  # noqa: BLE001 - record, then re-raise below
        if parts.plant is not None and parts.master is None:
            parts.plant.close()  # made, but the master around it could not be
        failure = exc
    stream.close()
    try:
        return _write_and_publish(out, folder, scenario, parts, recorder, stream, failure, outcome,
                                  started=started, wall_start=wall_start, observers=observers)
    finally:
        if parts.plant is not None:
            if before_free is not None:
                before_free()
            parts.plant.close()


def _write_and_publish(out, folder, scenario, parts, recorder, stream, failure, outcome, *,
                       started, wall_start, observers) -> RunResult:
    """Step 3 of :func:`run_scenario`: write the staging folder, publish it (or discard it), raise the failure."""
    stage_dir = folder.staging

    summary, metadata, files, write_errors = write_result_folder(
        stage_dir, scenario, parts, recorder, failure, started=started, wall_start=wall_start,
        observers=observers, streamed_rows=stream.rows_written,
    )  # fmt: skip
    before_stepping = metadata["failure"] is not None and metadata["failure"]["stage"] in ("setup", "initialisation")
    if before_stepping:
        folder.discard()  # nothing was stepped: the folder stays exactly as it was
    else:
        try:
            folder.publish(complete=failure is None and not write_errors)
        except OSError as exc:  # e.g. out of disk: the staging folder keeps "running", never "completed"
            raise OutputError(
                f"{out}: the run's results could not be written ({exc}); what was written is in {stage_dir}"
            ) from (failure or exc)
        files = [out / p.name for p in files]
    if failure is not None:
        raise failure
    if write_errors:
        raise CosimError(f"{out}: the run completed but writing failed: " + "; ".join(write_errors))
    return RunResult(
        out_dir=out,
        status=outcome.status if outcome else summary["status"],
        summary=summary,
        metadata=metadata,
        files=tuple(files),
        result=recorder.result(),
    )


def format_summary(summary: Mapping[str, Any]) -> str:
    """The summary as aligned ``name = value unit`` lines."""
    lines = [f"scenario {summary.get('scenario')}: {summary.get('status')} ({summary.get('rows')} rows)"]
    units = summary.get("units", {})
    for name in METRIC_NAMES:
        value = summary.get(name)
        text = missing_metric_word(name, value) or f"{value:.6g} {units.get(name, '')}".rstrip()
        lines.append(f"  {name:<22} {text}")
    return "\n".join(lines)
