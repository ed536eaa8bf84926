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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import PlantTerminated
from cosim.loop.observers import Recorder
from cosim.metrics import METRIC_COLUMNS, METRIC_NAMES, METRIC_UNITS, compute_metrics, extract_T_max, metric_notes
from cosim.report.html import REPORT_FIGURE_RENDER
from cosim.report.run_figures import render_run_figures, write_figures
from cosim.report.run_page import write_run_report
from cosim.results.columns import FINAL_ROW_NOTE, column_metadata
from cosim.results.writes import write_json, write_text, write_timeseries_csv
from cosim.run.assemble import RunParts
from cosim.scenario import Scenario

_PACKAGES = ("cartpendulum-cosim", "numpy", "scipy", "fmpy", "cvxpy", "pandas", "matplotlib", "numba")


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second (metadata.json's ``started_utc``, ``finished_utc``)."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


#: metadata.json's notes.timeseries of a run written without timeseries.csv.
NO_TIMESERIES_NOTE = (
    "no timeseries.csv: written without one on purpose (a lean sweep sample, --timeseries none); "
    "the metrics come from the rows the run held in memory"
)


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
    rows: Any = result
    if len(result):
        # each column gathered out of the rows once, for both functions below (a strided
        # gather of one column of a 60 001-row run costs about 1 ms)
        rows = {name: np.ascontiguousarray(result[name], dtype=float) for name in METRIC_COLUMNS}
        completed = status == "completed"
        summary.update(compute_metrics(rows, options=metric_options, T_max=extract_T_max(report), completed=completed))
    else:
        summary.update({name: None for name in METRIC_NAMES})
    summary["metric_notes"] = metric_notes(
        rows, summary, options=metric_options, report=report, completed=status == "completed"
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
    timeseries: bool = True,
    result: np.ndarray | None = None,
    scenario_file: bool = True,
) -> tuple[dict, dict, list[Path], list[str]]:
    """Step 3 of a run: write what was recorded into ``out``; return (summary, metadata, files, write errors).

    Writes timeseries.csv (if any row, unless ``streamed_rows`` says every row is
    already there: :class:`cosim.results.streaming.CsvStreamWriter` writes the same bytes; none
    with ``timeseries=False``, which metadata.json's ``notes.timeseries`` says),
    summary.json, the figures, scenario.toml (unless ``scenario_file=False``) and
    metadata.json (always, last).
    :func:`cosim.run.scenario_run.run_scenario` calls it on its staging folder (:mod:`cosim.results.folder`),
    with ``result``, the recorder's rows it has already taken (``recorder.result()`` if None).
    """
    result = recorder.result() if result is None else result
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

    if not timeseries:
        pass  # the caller asked for none (a lean sweep sample): the metrics come from the rows in memory
    elif len(result) and streamed_rows == len(result):
        files.append(out / "timeseries.csv")
    elif len(result):  # a run that failed before its first row has no time series, not an empty one
        path = _attempt(write_timeseries_csv, result, out / "timeseries.csv")
        if path:
            files.append(path)
    path = _attempt(write_json, out / "summary.json", summary)
    if path:
        files.append(path)
    drawn = None  # the figures, drawn once (on both cores) and rendered for their files and report.html
    dpi = scenario.output.dpi
    if scenario.output.figures and len(result) >= 2:
        renders = [(fmt, dpi) for fmt in scenario.output.formats]
        if scenario.output.report:
            renders.append(REPORT_FIGURE_RENDER)  # report.html's inlined SVG
        drawn = _attempt(
            render_run_figures,
            result,
            renders,
            label=scenario.name,
            tolerances=(scenario.metrics.tolerance_e_d, scenario.metrics.tolerance_e_theta),
            width=scenario.output.width,
            dpi=dpi,
        )
    if drawn is not None:
        figures = _attempt(write_figures, result, out, formats=scenario.output.formats, dpi=dpi, figures=drawn)
        files.extend(figures or [])
    path = (
        _attempt(write_text, out / "scenario.toml", scenario.to_toml(header=_scenario_toml_header(scenario)))
        if scenario_file
        else None
    )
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
        "column_order": list(recorder.run_columns),
        "columns": column_metadata(recorder.run_columns, signal_info=getattr(controller, "signal_info", None)),
        "notes": {
            "timing": "row k holds the outputs read at t_k and the inputs applied over [t_k, t_k + h) (zero-order hold)",
            "final_row": FINAL_ROW_NOTE,
            **({} if timeseries else {"timeseries": NO_TIMESERIES_NOTE}),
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
        "seeds": {
            **({"disturbance": disturbance.seed} if disturbance.type == "paper-random" else {}),
            **({"sensor_noise": scenario.hardware.sensors.seed} if scenario.hardware.sensors.noise_sd else {}),
        },
        "packages": package_versions(),
        "platform": platform.platform(),
        "started_utc": started,
        "finished_utc": utc_now(),
        "wall_time_s": time.perf_counter() - wall_start,
        # which loop stepped the run: "compiled" (cosim.loop.compiled) or "python" (the reference)
        "master_loop": getattr(parts.master, "loop_used", None),
        "files": sorted(p.name for p in files) + ["metadata.json"],
        "write_errors": write_errors,
    }
    write_json(out / "metadata.json", metadata)
    files.append(out / "metadata.json")
    if scenario.output.report:  # report.html reads the folder: after metadata.json, failures included
        data = {name: result[name] for name in result.dtype.names or ()} if len(result) else None
        # the rows in memory, not timeseries.csv read back, and the figures drawn above
        path = _attempt(write_run_report, out, data=data, drawn_figures=drawn)
        if path:
            files.append(path)
            metadata["files"] = sorted({*metadata["files"], path.name})
            write_json(out / "metadata.json", metadata)
    return summary, metadata, files, write_errors
