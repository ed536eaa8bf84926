"""Step 3 of a run: what it writes into its result folder.

timeseries.csv (unless the rows were already streamed), summary.json (the metrics
and why any is missing), the figures, ``scenario.toml`` (the resolved scenario, so
``cosim run RESULT/scenario.toml`` reproduces the run) and metadata.json, always
last: status and failure (time, reason, stage), columns, scenario and overrides, the
plant's provenance, design model, controller report, seeds, package versions. The
staging and publishing of the folder is :mod:`cosim.results.folder`.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, TypeVar

import numpy as np

from cosim.errors import PlantTerminated
from cosim.loop.observers import Recorder
from cosim.metrics import (
    INITIAL_ERROR_COLUMNS,
    METRIC_COLUMNS,
    METRIC_NAMES,
    METRIC_UNITS,
    PhysicalLimit,
    compute_metrics,
    extract_T_max,
    metric_notes,
    physical_limit,
)
from cosim.report.page_kit import REPORT_FIGURE_RENDER
from cosim.report.run_figures import render_run_figures, write_figures
from cosim.report.run_page import write_run_report
from cosim.results.columns import FINAL_ROW_NOTE, column_metadata
from cosim.results.formats import TIMESERIES_FILES, n_written, write_timeseries, written_columns, written_rows
from cosim.results.writes import write_json, write_text
from cosim.run.assemble import RunParts
from cosim.scenario import Scenario
from cosim.status import phase

if TYPE_CHECKING:
    from controller.base import Controller

_T = TypeVar("_T")

_PACKAGES = ("cartpendulum-cosim", "numpy", "scipy", "fmpy", "cvxpy", "pandas", "matplotlib")


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second (metadata.json's ``started_utc``, ``finished_utc``)."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


#: The metadata's notes.timeseries of a run held in memory (:func:`cosim.run.scenario_run.run` without a folder).
IN_MEMORY_NOTE = "run in memory: no result folder was written; the rows are the record's DataFrame"

#: metadata.json's notes.timeseries of a run written without timeseries.csv.
NO_TIMESERIES_NOTE = (
    "no timeseries.csv: written without one on purpose (a lean sweep sample, --timeseries none); "
    "the metrics come from the rows the run held in memory"
)


@dataclass(frozen=True)
class FinishedRun:
    """A run that has ended (completed or not), as its folder's files are written from it.

    Attributes
    ----------
    scenario : Scenario
    parts : RunParts
        What :func:`cosim.run.assemble.assemble` built (parts missing after a failure).
    recorder : Recorder
        The recorder of the run (its outcome says where a failed run stopped).
    result : numpy.ndarray
        The recorded rows (``recorder.result()``), a structured array.
    failure : BaseException or None
        What ended the run, if it did not complete.
    started_utc : str
        When it started (:func:`utc_now`).
    wall_start : float
        ``time.perf_counter()`` at its start.
    observers : tuple
        The caller's observers; one with ``summary()`` adds its entries to summary.json.
    timeseries : bool
        Whether the run writes its time series file (``[output] format``: timeseries.csv,
        .parquet or .mat); False for a lean sweep sample.
    streamed_rows : int or None
        Rows already streamed to timeseries.csv by :class:`cosim.results.streaming.CsvStreamWriter`
        (which writes the same bytes), or None when the CSV is not streamed.
    """

    scenario: Scenario
    parts: RunParts
    recorder: Recorder
    result: np.ndarray
    failure: BaseException | None
    started_utc: str
    wall_start: float
    observers: tuple[Any, ...] = ()
    timeseries: bool = True
    streamed_rows: int | None = None


class WrittenFolder(NamedTuple):
    """What :func:`write_result_folder` wrote: the summary and metadata, the files, the write errors."""

    summary: dict[str, Any]
    metadata: dict[str, Any]
    files: list[Path]
    write_errors: list[str]


class _Attempts:
    """Writes that must not stop the others: each failure is kept as a write error."""

    def __init__(self) -> None:
        self.errors: list[str] = []

    def __call__(self, fn: Callable[..., _T], *args: Any, **kwargs: Any) -> _T | None:
        try:
            return fn(*args, **kwargs)
        except Exception as exc:  # keep going: the other files and the metadata still matter
            self.errors.append(f"{getattr(fn, '__name__', fn)}: {exc}")
            return None


def package_versions() -> dict[str, str | None]:
    """Versions of Python and of the packages a result depends on."""
    return dict(_package_versions())


@functools.lru_cache(maxsize=1)
def _package_versions() -> dict[str, str | None]:
    from controller.lmi_cache import package_version  # read once per process, as the caches' keys do

    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in _PACKAGES:
        version = package_version(name)
        versions[name] = None if version == "absent" else version
    return versions


def _controller_report(controller: Controller | None) -> dict | None:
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


def _summary(run: FinishedRun, report: dict | None) -> dict[str, Any]:
    scenario, result, status = run.scenario, run.result, run_status(run.failure)
    metric_options = scenario.metrics
    summary: dict[str, Any] = {"scenario": scenario.name, "status": status, "rows": len(result)}
    rows: Any = result
    floor = _physical_limit(run)
    if len(result):
        # each column gathered out of the rows once, for both functions below (a strided
        # gather of one column of a 60 001-row run costs about 1 ms)
        rows = {name: np.ascontiguousarray(result[name], dtype=float) for name in METRIC_COLUMNS}
        completed = status == "completed"
        summary.update(
            compute_metrics(
                rows, options=metric_options, T_max=extract_T_max(report), completed=completed, t_floor=floor.t_floor
            )
        )
    else:
        summary.update({name: None for name in METRIC_NAMES})
    summary["metric_notes"] = metric_notes(
        rows, summary, options=metric_options, report=report, completed=status == "completed", floor_note=floor.note
    )
    summary["physical_limit"] = floor.facts
    for obs in run.observers:
        summary.update(obs.summary() if hasattr(obs, "summary") else {})
    summary["units"] = {name: METRIC_UNITS[name] for name in METRIC_NAMES}
    summary["metric_options"] = dataclasses.asdict(metric_options)
    if scenario.requirements:
        summary["requirements"] = judge_requirements(scenario, result, status)
    return summary


def judge_requirements(scenario: Scenario, result: np.ndarray, status: str) -> dict[str, dict[str, Any]]:
    """summary.json's ``requirements``: each requirement's robustness (its unit; > 0 met) and verdict.

    A requirement is judged on a whole run: a run that did not complete (failed, crashed,
    terminated by the FMU) gets no robustness and the verdict ``"not judged"``, with
    the reason. See :mod:`cosim.requirements` for the semantics.
    """
    from cosim.requirements import VERDICTS, evaluate

    out: dict[str, dict[str, Any]] = {}
    for requirement in scenario.requirements:
        entry: dict[str, Any] = {"formula": requirement.formula, "unit": requirement.unit}
        if status != "completed":
            judgement = None
            note = f"the run did not complete ({status}): a requirement is judged on a whole run"
        else:
            columns = {name: result[name] for name in requirement.signals if name in (result.dtype.names or ())}
            judgement = evaluate(requirement.parsed, columns, scenario.simulation.step)
            note = judgement.note
        rho = None if judgement is None else judgement.robustness
        satisfied = None if judgement is None else judgement.satisfied
        entry["robustness"] = rho
        entry["verdict"] = VERDICTS[satisfied]
        if note:
            entry["note"] = note
        out[requirement.name] = entry
    return out


def _physical_limit(run: FinishedRun) -> PhysicalLimit:
    """``t_floor`` of the run: its design model, its first row's error, the scenario's bound."""
    result, parts = run.result, run.parts
    if not len(result) or parts.A is None or parts.B is None:
        return PhysicalLimit(None, {}, note="the run recorded no row (it failed before its first step)")
    actuator = run.scenario.hardware.actuator
    return physical_limit(
        parts.A,
        parts.B,
        [float(result[name][0]) for name in INITIAL_ERROR_COLUMNS],
        h=run.scenario.simulation.step,
        options=run.scenario.metrics,
        u_max=actuator.u_max,
        rate_max=actuator.rate_max,
    )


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


def write_result_folder(out: Path, run: FinishedRun, *, scenario_file: bool = True) -> WrittenFolder:
    """Step 3 of a run: write what was recorded into ``out``.

    Writes timeseries.csv (if any row, unless every row is already streamed there;
    none when the run writes no time series, which metadata.json's
    ``notes.timeseries`` says), summary.json, the figures, scenario.toml (unless
    ``scenario_file=False``) and metadata.json (always, last), then report.html.
    :func:`cosim.run.scenario_run.run_scenario` calls it on its staging folder
    (:mod:`cosim.results.folder`). A file that cannot be written is a write error in
    the result (and in metadata.json), not an exception; only metadata.json's own
    failure raises (OSError).
    """
    scenario, result = run.scenario, run.result
    report = _controller_report(run.parts.controller)
    summary = _summary(run, report)
    attempt = _Attempts()
    files = [
        path for path in (_write_rows(out, run, attempt), attempt(write_json, out / "summary.json", summary)) if path
    ]
    drawn = _draw_figures(run, attempt)
    if drawn is not None:
        files.extend(
            attempt(write_figures, result, out, formats=scenario.output.formats, dpi=scenario.output.dpi, figures=drawn)
            or []
        )
    if scenario_file:
        path = attempt(write_text, out / "scenario.toml", scenario.to_toml(header=_scenario_toml_header(scenario)))
        files.extend([path] if path else [])
    metadata = _metadata(run, summary, report, files, attempt.errors)
    write_json(out / "metadata.json", metadata)
    files.append(out / "metadata.json")
    if scenario.output.report:  # report.html reads the folder: after metadata.json, failures included
        data = {name: result[name] for name in result.dtype.names or ()} if len(result) else None
        # the rows in memory, not timeseries.csv read back, and the figures drawn above
        path = attempt(write_run_report, out, data=data, drawn_figures=drawn)
        if path:
            files.append(path)
            metadata["files"] = sorted({*metadata["files"], path.name})
            write_json(out / "metadata.json", metadata)
    return WrittenFolder(summary, metadata, files, attempt.errors)


def describe_run(run: FinishedRun) -> tuple[dict[str, Any], dict[str, Any]]:
    """The summary and the metadata of a run held in memory, as :func:`write_result_folder`
    would write them, with no file: ``files`` is empty and ``notes.timeseries`` says so."""
    report = _controller_report(run.parts.controller)
    summary = _summary(run, report)
    metadata = _metadata(run, summary, report, [], [])
    metadata["files"] = []
    metadata["notes"]["timeseries"] = IN_MEMORY_NOTE
    return summary, metadata


def _write_rows(out: Path, run: FinishedRun, attempt: _Attempts) -> Path | None:
    """The time series file in ``[output] format`` (every ``interval``-th row, the ``variables``),
    unless the rows are streamed to timeseries.csv already or the run writes none."""
    result, output = run.result, run.scenario.output
    if not run.timeseries or not len(result):
        # none asked for (a lean sweep sample), or a run that failed before its first row:
        # no time series, not an empty one
        return None
    if output.format == "csv" and run.streamed_rows == n_written(len(result), output.interval):
        return out / TIMESERIES_FILES["csv"]
    columns = written_columns(run.recorder.run_columns, output.variables)
    info = column_metadata(run.recorder.run_columns, signal_info=getattr(run.parts.controller, "signal_info", None))
    return attempt(
        write_timeseries,
        written_rows(result, columns, output.interval),
        out,
        output.format,
        units={name: entry["unit"] for name, entry in info.items()},
        descriptions={name: entry["description"] for name, entry in info.items()},
    )


def _draw_figures(run: FinishedRun, attempt: _Attempts) -> Any:
    """The figures, drawn once (on both cores) and rendered for their files and report.html; None if none."""
    scenario, result = run.scenario, run.result
    if not scenario.output.figures or len(result) < 2:
        return None
    renders = [(fmt, scenario.output.dpi) for fmt in scenario.output.formats]
    if scenario.output.report:
        renders.append(REPORT_FIGURE_RENDER)  # report.html's inlined SVG
    # a few seconds for every run with figures: said, so that the run does not seem to hang
    with phase(f"drawing the figures ({', '.join(fmt for fmt, _ in renders)})"):
        return attempt(
            render_run_figures,
            result,
            renders,
            label=scenario.name,
            tolerances=(scenario.metrics.tolerance_e_d, scenario.metrics.tolerance_e_theta),
            width=scenario.output.width,
            dpi=scenario.output.dpi,
        )


def _failure_info(run: FinishedRun) -> dict[str, Any] | None:
    """metadata.json's ``failure``: time, reason, error type and stage; None for a completed run."""
    failure = run.failure
    if failure is None:
        return None
    outcome = run.recorder.outcome
    info = {
        "time": outcome.failure_time if outcome is not None else None,
        "reason": str(failure) or type(failure).__name__,
        "error_type": type(failure).__name__,
        # "setup": before the master started (scenario, FMU, mapping, design model,
        # controller); else the master's stage, "initialisation" or "simulation".
        "stage": (outcome.stage or "simulation") if outcome is not None else "setup",
    }
    if isinstance(failure, PlantTerminated):  # not a failure: the FMU's model ends there
        info.update(time=failure.time, reason=f"terminated by the FMU at t = {failure.time!r} s: {failure}")
    return info


def _timeseries_info(run: FinishedRun) -> dict[str, Any] | None:
    """metadata.json's ``timeseries``: the file, its format, the interval, its columns and rows
    (None when the run writes none)."""
    if not run.timeseries:
        return None
    output = run.scenario.output
    return {
        "file": TIMESERIES_FILES[output.format],
        "format": output.format,
        "interval": output.interval,
        "columns": list(written_columns(run.recorder.run_columns, output.variables)),
        "rows": n_written(len(run.result), output.interval),
        "note": "the metrics come from every row the run held in memory, whatever the file holds",
    }


def _fallback(parts: RunParts) -> dict[str, str] | None:
    """metadata.json's ``master_loop_fallback``: the part without a compiled form and the
    reason, when the Python loop ran; None when the compiled loop did (or nothing ran)."""
    master = parts.master
    fallback = getattr(master, "loop_fallback", None)
    if master is None or master.loop_used != "python" or fallback is None:
        return None
    return fallback.to_dict()


def _metadata(
    run: FinishedRun, summary: dict[str, Any], report: dict | None, files: Sequence[Path], write_errors: list[str]
) -> dict[str, Any]:
    """metadata.json: status and failure, columns, scenario and overrides, provenance, seeds, packages."""
    scenario, parts = run.scenario, run.parts
    controller = parts.controller
    recorder = run.recorder
    return {
        "status": summary["status"],
        "failure": _failure_info(run),
        "rows": len(run.result),
        "column_order": list(recorder.run_columns),
        "columns": column_metadata(recorder.run_columns, signal_info=getattr(controller, "signal_info", None)),
        "notes": {
            "timing": "row k holds the outputs read at t_k and the inputs applied over [t_k, t_k + h) "
            "(zero-order hold)",
            "final_row": FINAL_ROW_NOTE,
            **({} if run.timeseries else {"timeseries": NO_TIMESERIES_NOTE}),
        },
        "timeseries": _timeseries_info(run),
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
        "seeds": {
            **({"disturbance": scenario.disturbance.seed} if scenario.disturbance.type == "paper-random" else {}),
            **({"sensor_noise": scenario.hardware.sensors.seed} if scenario.hardware.sensors.noise_sd else {}),
        },
        "packages": package_versions(),
        "platform": platform.platform(),
        "started_utc": run.started_utc,
        "finished_utc": utc_now(),
        "wall_time_s": time.perf_counter() - run.wall_start,
        # which loop stepped the run: "compiled" (cosim.loop.compiled) or "python" (the reference)
        "master_loop": getattr(parts.master, "loop_used", None),
        # the part that had no compiled form and why, when the Python loop ran
        "master_loop_fallback": _fallback(parts),
        "files": [*sorted(p.name for p in files), "metadata.json"],
        "write_errors": write_errors,
    }
