"""A scenario run in an isolated child process: the job handler, and the parent's side of it.

:func:`run_isolated` sends a resolved scenario to a :class:`cosim.runner.Runner`,
whose child calls :func:`cosim.run.scenario_run.run_scenario` (handler
:data:`RUN_SCENARIO_HANDLER`) with a progress observer. What the child writes
follows :mod:`cosim.results.folder`. When the child dies (a crash in the FMU: SIGSEGV,
SIGABRT) or is killed by the watchdog (a hang, the timeout), the parent finishes
the run's staging folder in its place (:func:`finish_abandoned_run`): the streamed
rows up to the crash are kept (a torn last line cut), metadata.json says
``"status": "crashed"`` (or ``"hung"``, ``"timed out"``) with the failure record
and the child's log tail, summary.json holds the metrics of the rows there are,
and the folder is published as a run that did not complete (an earlier complete
result goes to ``previous/``). A child that died before the first plant step
leaves the folder as it was, like any failure before stepping. A child that died
at stage ``"freeing"`` (a crash in ``fmi2FreeInstance``: the run frees the FMU only
after publishing its folder) leaves a complete result: it stays as the run wrote it,
``metadata.json`` gains ``"closing_failure"``, and a completed run is returned as
completed (:func:`record_crash_while_freeing`).

The outcome is an :class:`IsolatedRunError` (exit code 3; 2 when the failure was bad
input in the child: a :class:`cosim.errors.CosimError` subclass with that code) or
the run's summary.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import json
import logging
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cosim.errors as _errors
from cosim.errors import OutputError, SimulationError
from cosim.loop.compiled import ensure_kernels_built
from cosim.results.csv_format import csv_library
from cosim.results.folder import STAGING_PREFIX, ResultFolder, find_staging, hold_result_folder, report_left_behind
from cosim.results.streaming import repair_torn_csv
from cosim.runner import JobFailure, JobResult, Runner
from cosim.status import STATUS_LOGGER

if TYPE_CHECKING:
    from cosim.runner.child import JobContext

RUN_SCENARIO_HANDLER = "cosim.run.isolated:run_scenario_job"

_STATUS_OF_KIND = {
    "crash": "crashed",
    "hang": "hung",
    "timeout": "timed out",
    "interrupted": "interrupted",
    "corrupt": "failed",
}
#: The stages of a run before its first plant step: a failure there publishes nothing.
BEFORE_STEPPING = ("idle", "job", "setup", "initialisation")


def ensure_libraries_built() -> None:
    """Build the C libraries a run loads, where they are missing: the compiled loop's
    (:func:`cosim.loop.compiled.ensure_kernels_built`) and the CSV rows' C pass; the
    parent of isolated runs calls it before a child gets its first job."""
    ensure_kernels_built()
    csv_library()


class IsolatedRunError(SimulationError):
    """An isolated run that crashed, hung, timed out or raised; ``failure`` is the runner's record."""

    def __init__(self, message: str, *, failure: JobFailure, exit_code: int = 3) -> None:
        super().__init__(message)
        self.failure = failure
        self.exit_code = exit_code
        #: The cosim.errors class the child raised (None for a crash, hang or other error).
        self.original_class: type[BaseException] | None = None


def run_scenario_job(payload: Mapping[str, Any], context: JobContext) -> dict[str, Any]:
    """The child's handler:
    ``payload = {"scenario": Scenario.to_dict(), "out_dir": path, "realtime": None | {...}}``."""
    context.stage("setup")
    log_fmu_to_stderr()
    status_to_parent(context)
    # the run's stack (fmpy, scipy, the controller) only in the child: the parent imports this module too
    from cosim.run.scenario_run import RunOptions, run_scenario

    observers: list[Any] = [context.observer()]
    if payload.get("realtime"):
        from cosim.loop.pacing import RealtimePacer

        observers.append(RealtimePacer(**payload["realtime"]))
    warnings = _WarningLines(sys.stderr)
    with contextlib.redirect_stderr(warnings):
        result = run_scenario(
            payload["scenario"],
            payload["out_dir"],
            progress=False,
            observers=observers,
            # the parent holds the folder for the run (run_isolated): the child must not try again
            options=RunOptions(before_free=lambda: context.stage("freeing"), lock_folder=False),
        )
    return {
        "status": result.status,
        "summary": result.summary,
        "files": [p.name for p in result.files],
        "out_dir": str(result.out_dir),
        "warnings": warnings.kept,
    }


class _WarningLines:
    """The child's stderr during a run: passed through, and the warnings a user reads in an
    in-process run (``warning: ...`` lines and their indented continuation, e.g. a mapping
    accepted with ``plausibility = "warn"``, a real-time overrun) kept for the parent to print:
    the child's own output is kept only as a log tail."""

    def __init__(self, stream: Any) -> None:
        self.stream = stream
        self.kept: list[str] = []
        self._partial, self._in_warning = "", False

    def write(self, text: str) -> int:
        self.stream.write(text)
        *lines, self._partial = (self._partial + text).split("\n")
        for line in lines:
            self._in_warning = line.startswith(("warning:", "cosim run: warning:")) or (
                self._in_warning and line.startswith("  ")
            )
            if self._in_warning:
                self.kept.append(line)
        return len(text)

    def __getattr__(self, name: str) -> Any:  # flush, fileno, isatty, ...: the real stream's
        return getattr(self.stream, name)


class _StatusToParent(logging.Handler):
    """In the child: each status line (:mod:`cosim.status`) goes to the parent, which shows it."""

    def __init__(self, context: Any) -> None:
        super().__init__(logging.INFO)
        self.context = context

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self.context.status(record.getMessage())
        except Exception:  # a status line must never end a run
            self.handleError(record)


def status_to_parent(context: Any) -> None:
    """Send this job's status lines to the parent (a handler per job: each has its context)."""
    logger = logging.getLogger(STATUS_LOGGER)
    for handler in [h for h in logger.handlers if isinstance(h, _StatusToParent)]:
        logger.removeHandler(handler)
    logger.addHandler(_StatusToParent(context))
    logger.setLevel(logging.INFO)
    logger.propagate = False  # the child's stderr keeps the FMU's log, not these


def log_fmu_to_stderr() -> None:
    """In the child: every FMU log line (logger ``cosim.fmi``, all levels) goes to stderr.

    The parent keeps the child's last output lines as the log tail of a crash, so the
    FMU's own last words ("faulty FMU: SIGSEGV in fmi2DoStep ...") are in the record
    even when the process dies before any Python error could quote them. stderr is
    line-buffered, so a line written before the crash is not lost with the process.
    """
    logger = logging.getLogger("cosim.fmi")
    if any(h.get_name() == "cosim.child" for h in logger.handlers):
        return
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("FMU log: %(message)s"))
    handler.set_name("cosim.child")
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG)


def build_our_fmu(scenario: Mapping[str, Any]) -> None:
    """Build our CartPendulum FMU here, before the child's job, when the scenario uses it
    and it is not built yet: its status line is this process's, on the user's terminal,
    and the child finds it built instead of spending the first ~20 s under the stall
    watchdog. A failed build raises here (bad set-up, nothing started)."""
    plant = scenario.get("plant") or {}
    if not plant.get("fmu"):
        from cosim.plant_fmu.build import default_fmu_path

        default_fmu_path(int(plant.get("fmi", 2)))


def _as_dict(scenario: Any) -> Mapping[str, Any]:
    to_dict = getattr(scenario, "to_dict", None)
    return to_dict() if callable(to_dict) else scenario


def describe_failure(failure: JobFailure) -> str:
    """One line for a user: "the FMU crashed (SIGSEGV) during doStep at t = 3.0 s", "... hung ...", ..."""
    t = failure.last_time
    where = {
        "idle": " while its child process was starting",  # a stall timeout shorter than Python's start-up
        "job": " while its child process was starting",
        "setup": " during set-up (loading, instantiating or designing)",
        "initialisation": " during initialisation",
        "simulation": f" during doStep at t = {t!r} s" if t is not None else " during the simulation",
        "closing": f" after the last step (t = {t!r} s), while closing the FMU",
        "freeing": " while its instance was freed (fmi2FreeInstance / fmi3FreeInstance), "
        "after the results were written",
        "writing": " while writing the results",
    }.get(failure.stage or "", "")
    if failure.kind == "crash":
        how = f"crashed ({failure.signal})" if failure.signal else f"ended its process (exit code {failure.returncode})"
        return f"the FMU {how}{where}"
    if failure.kind == "hang":
        return f"the run hung{where}: no progress for the stall timeout; killed"
    if failure.kind == "timeout":
        return f"the run passed its timeout{where}; killed"
    if failure.kind == "interrupted":
        return f"the run was interrupted{where}"
    if failure.kind == "corrupt":
        # the message says what was read (the runner's record); the line for a user says who
        what = failure.message.split("found ", 1)[-1].split(" on the runner's channel", 1)[0]
        return f"the FMU's process corrupted the runner's channel{where} (it wrote {what}); killed"
    return failure.message


def _metrics_of_rows(csv_path: Path, scenario: Mapping[str, Any]) -> dict[str, Any]:
    import numpy as np
    import pandas as pd

    from cosim.metrics import METRIC_NAMES, METRIC_UNITS, MetricOptions, compute_metrics

    options = MetricOptions(**scenario["metrics"])
    summary: dict[str, Any] = {name: None for name in METRIC_NAMES}
    try:
        frame = pd.read_csv(csv_path)
        if len(frame):
            rows = np.zeros(len(frame), dtype=[(c, np.float64) for c in frame.columns])
            for column in frame.columns:
                rows[column] = frame[column].to_numpy(dtype=float)
            summary.update(compute_metrics(rows, options=options, T_max=None, completed=False))
    except Exception as exc:  # the record of the crash matters more than its metrics
        summary["metrics_error"] = f"{type(exc).__name__}: {exc}"
    summary["units"] = {name: METRIC_UNITS[name] for name in METRIC_NAMES}
    summary["metric_options"] = dataclasses.asdict(options)
    return summary


def finish_abandoned_run(out_dir: str | os.PathLike, failure: JobFailure) -> Path | None:
    """Finish the staging folder a dead child left in ``out_dir`` (see the module docstring).

    Returns the published folder, or None when there was nothing to publish (no
    staging folder, or the child died before the first step: then it is removed).
    """
    from cosim.results.writes import write_json

    if failure.pid is None:
        return None
    staging = find_staging(out_dir, failure.pid)
    if staging is None:
        return None
    folder = ResultFolder.adopt(staging)
    if failure.stage in BEFORE_STEPPING or failure.last_step is None:
        folder.discard()
        return None
    try:
        with open(staging / "metadata.json", encoding="utf-8") as handle:
            metadata = json.load(handle)
    except (OSError, ValueError):
        metadata = {}
    csv_path = staging / "timeseries.csv"
    rows = repair_torn_csv(csv_path) if csv_path.exists() else 0
    columns: list[str] = []
    if csv_path.exists():
        with open(csv_path, encoding="utf-8") as handle:
            columns = handle.readline().strip().split(",")
    status = _STATUS_OF_KIND.get(failure.kind, "failed")
    scenario = metadata.get("scenario") or {}
    summary = {"scenario": (scenario.get("scenario") or {}).get("name"), "status": status, "rows": rows}
    if scenario.get("metrics") is not None and rows:
        summary.update(_metrics_of_rows(csv_path, scenario))
    if scenario.get("requirements"):  # judged on whole runs only: this one ended with its process
        summary["requirements"] = {
            name: {
                "formula": formula,
                "robustness": None,
                "verdict": "not judged",
                "note": f"the run did not complete ({status}): a requirement is judged on a whole run",
            }
            for name, formula in scenario["requirements"].items()
        }
    files = ["metadata.json", "summary.json"] + (["timeseries.csv"] if rows or csv_path.exists() else [])
    write_json(staging / "summary.json", summary)
    metadata.update(
        {
            "status": status,
            "failure": {
                "time": failure.last_time,
                "reason": describe_failure(failure),
                "error_type": failure.kind,
                "stage": failure.stage,
                "signal": failure.signal,
                "signal_number": failure.signal_number,
                "returncode": failure.returncode,
                "last_step": failure.last_step,
                "log_tail": list(failure.log_tail),
            },
            "rows": rows,
            "column_order": columns,
            "finished_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "files": sorted(files),
        }
    )
    metadata.get("notes", {}).pop("running", None)
    write_json(staging / "metadata.json", metadata)
    folder.publish(complete=False)
    return folder.target


def finish_interrupted_runs(out_dir: str | os.PathLike, *, since_ns: int) -> None:
    """Publish as "interrupted" each staging folder that a child killed on Ctrl-C or SIGTERM left in ``out_dir``.

    For a study's cells: its pool ends the children without a record of where they
    were, so the rows streamed so far give the last step and time. Only staging
    folders begun at or after ``since_ns`` (:func:`time.time_ns`; their names carry
    it) are this study's; an older one (a ``kill -9`` of an earlier run) is left alone.
    A staging folder without a row is removed, as for any run stopped before stepping.
    """
    for staging in sorted(Path(out_dir).glob(f"{STAGING_PREFIX}*-*")):
        pid_text, _, ns_text = staging.name[len(STAGING_PREFIX) :].partition("-")
        try:
            pid, begun_ns = int(pid_text), int(ns_text, 16)
        except ValueError:
            continue
        if begun_ns < since_ns:
            continue
        csv_path = staging / "timeseries.csv"
        rows = repair_torn_csv(csv_path) if csv_path.exists() else 0
        last_time = None
        if rows:
            with open(csv_path, "rb") as handle:
                last_time = float(handle.read().rstrip(b"\n").rsplit(b"\n", 1)[-1].split(b",", 1)[0])
        stage, last_step = ("simulation", rows - 1) if rows else ("setup", None)
        failure = JobFailure(
            kind="interrupted", message="interrupted", stage=stage, last_step=last_step, last_time=last_time, pid=pid
        )
        finish_abandoned_run(out_dir, failure)


def record_crash_while_freeing(out_dir: str | os.PathLike, failure: JobFailure) -> dict[str, Any] | None:
    """A child that died at stage ``"freeing"``: its folder was published; add the crash to it.

    The run wrote and published its whole folder before freeing the FMU instance
    (:func:`cosim.run.scenario_run.run_scenario`), so its results stand as they are, "completed"
    included: every row is there and was checked. The crash is recorded, not hidden:
    ``metadata.json`` gets ``"closing_failure"`` (the reason, signal and log tail) and
    the caller prints a warning. Returns the job's value as a healthy run gives it
    (plus ``"closing_failure"``), or None when the stage was another one or the
    folder holds no result of this run.
    """
    from cosim.results.writes import write_json

    if failure.stage != "freeing" or failure.kind not in ("crash", "hang", "timeout", "corrupt"):
        return None
    out = Path(out_dir)
    try:
        with open(out / "metadata.json", encoding="utf-8") as handle:
            metadata = json.load(handle)
        with open(out / "summary.json", encoding="utf-8") as handle:
            summary = json.load(handle)
    except (OSError, ValueError):
        return None
    reason = describe_failure(failure)
    record = {
        "reason": reason,
        "error_type": failure.kind,
        "stage": "freeing",
        "signal": failure.signal,
        "returncode": failure.returncode,
        "log_tail": list(failure.log_tail),
    }
    metadata["closing_failure"] = record
    write_json(out / "metadata.json", metadata)
    return {
        "status": metadata.get("status"),
        "summary": summary,
        "files": list(metadata.get("files") or []),
        "out_dir": str(out),
        "closing_failure": record,
    }


def describe_strays(strays: Sequence[Mapping[str, Any]]) -> str:
    """One line for a user: what the FMU left running, and that it was ended."""
    named = ", ".join(f"pid {s.get('pid')} ({s.get('name')})" for s in strays[:5])
    more = f" and {len(strays) - 5} more" if len(strays) > 5 else ""
    processes = "process" if len(strays) == 1 else "processes"
    return f"the FMU left {len(strays)} {processes} running after its run: {named}{more}; ended"


def record_stray_processes(out_dir: str | os.PathLike, strays: Sequence[Mapping[str, Any]]) -> None:
    """Add ``"stray_processes"`` to the run's ``metadata.json`` in ``out_dir``: the processes its
    FMU left running (ended by the runner, :func:`cosim.runner.child.end_descendants`). Call it
    only for a folder this run published."""
    from cosim.results.writes import write_json

    path = Path(out_dir) / "metadata.json"
    try:
        with open(path, encoding="utf-8") as handle:
            metadata = json.load(handle)
    except (OSError, ValueError):
        return
    metadata["stray_processes"] = {
        "count": len(strays),
        "processes": [dict(s) for s in strays],
        "note": describe_strays(strays),
    }
    write_json(path, metadata)


def error_of(result: JobResult, out_dir: str | os.PathLike) -> IsolatedRunError:
    """The error a failed isolated run raises, after finishing its folder if the child died."""
    failure = result.failure
    assert failure is not None
    if failure.kind == "error":
        exit_code = failure.exit_code if isinstance(failure.exit_code, int) else 3
        # a CosimError raised in the child is raised again as its own class (exit code, message)
        cls = getattr(_errors, failure.error_type or "", None) if failure.error_module == "cosim.errors" else None
        message = failure.message.split(": ", 1)[1] if cls is not None else failure.message
        if cls is not None:
            error = IsolatedRunError(message, failure=failure, exit_code=exit_code)
            error.original_class = cls
            return error
        tb = (failure.traceback or "").strip().splitlines()
        detail = ("\n" + "\n".join(tb[-6:])) if tb else ""
        strays = f"; {describe_strays(failure.stray_processes)}" if failure.stray_processes else ""
        return IsolatedRunError(
            f"the run raised {failure.message}{strays}{detail}", failure=failure, exit_code=exit_code
        )
    message = describe_failure(failure)
    try:
        published = finish_abandoned_run(out_dir, failure)
    except OSError as exc:  # e.g. out of disk: the staging folder keeps the rows
        published, message = None, f"{message}; its rows could not be published: {exc}"
    if published is not None:
        if failure.stray_processes:
            record_stray_processes(published, failure.stray_processes)
        message += f"; the rows up to then are in {published}/ (metadata.json says {_STATUS_OF_KIND[failure.kind]})"
    if failure.stray_processes:
        message += f"; {describe_strays(failure.stray_processes)}"
    if failure.log_tail:
        message += "\nlast lines of the FMU's log and the run's output:\n  " + "\n  ".join(failure.log_tail[-15:])
    return IsolatedRunError(message, failure=failure, exit_code=3)  # a broken FMU, not the user's input


def run_isolated(
    scenario: Any,
    out_dir: str | os.PathLike,
    *,
    runner: Runner | None = None,
    timeout: float | None = None,
    stall_timeout: float | None = None,
    on_progress: Callable[[dict], None] | None = None,
    handler: str = RUN_SCENARIO_HANDLER,
    realtime: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Run a resolved scenario in a child process; return its summary (``{"status", "summary", "files", "out_dir"}``).

    ``scenario`` is a :class:`cosim.scenario.Scenario` (or its ``to_dict()``): it travels
    to the child as JSON. ``handler`` replaces :func:`run_scenario_job` (same payload;
    tests use it to run a scenario with a plant that crashes on purpose). ``realtime``
    (``{"factor", "overrun"}``) paces the child's loop (:class:`cosim.loop.pacing.RealtimePacer`).

    Raises
    ------
    IsolatedRunError
        The run failed in the child (its error, exit code 2 or 3), crashed, hung or
        timed out (exit code 3; 2 before the first step). The message says what,
        where and when, with the log tail; the folder follows the module docstring.
    """
    out_dir = Path(out_dir).absolute()
    created = not out_dir.exists()
    try:  # to hold it; removed again below if the run leaves it empty
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"result folder {out_dir}: cannot be created: {exc.strerror or exc}") from exc
    try:
        with hold_result_folder(out_dir) as left_behind:
            report_left_behind(left_behind)
            return _run_held(scenario, out_dir, runner, timeout, stall_timeout, on_progress, handler, realtime)
    finally:
        if created:
            with contextlib.suppress(OSError):
                out_dir.rmdir()  # only if the run left nothing in it


def _run_held(
    scenario: Any,
    out_dir: Path,
    runner: Runner | None,
    timeout: float | None,
    stall_timeout: float | None,
    on_progress: Callable[[dict], None] | None,
    handler: str,
    realtime: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """:func:`run_isolated` once ``out_dir`` is held by this process."""
    scenario_tables = _as_dict(scenario)
    build_our_fmu(scenario_tables)
    own = runner is None
    runner = runner or Runner(prepare=ensure_libraries_built)
    try:
        payload = {"scenario": scenario_tables, "out_dir": str(out_dir), "realtime": dict(realtime or {}) or None}
        result = runner.run(handler, payload, timeout=timeout, stall_timeout=stall_timeout, on_progress=on_progress)
    except BaseException as exc:  # interrupted: the child is dead; its staging folder must not stay behind
        failure = getattr(exc, "job_failure", None)
        if failure is not None:
            try:
                finish_abandoned_run(out_dir, failure)
            except Exception:  # the interruption is what the caller must see
                pass
        raise
    finally:
        if own:
            runner.close()
    if result.ok:
        value = dict(result.value)
        if result.stray_processes:  # the run completed; what its FMU left running is on its record
            record_stray_processes(out_dir, result.stray_processes)
            value["stray_processes"] = list(result.stray_processes)
        return value
    assert result.failure is not None
    if result.failure.kind == "error" and result.stray_processes and result.failure.stage not in BEFORE_STEPPING:
        record_stray_processes(out_dir, result.stray_processes)  # published as failed: say it there too
    after_free = record_crash_while_freeing(out_dir, result.failure)
    if after_free is not None:
        if result.failure.stray_processes:
            record_stray_processes(out_dir, result.failure.stray_processes)
            after_free["stray_processes"] = list(result.failure.stray_processes)
        if after_free["status"] == "completed":
            return after_free
        raise IsolatedRunError(
            f"the run ended {after_free['status']} (metadata.json in {out_dir}/ says why), "
            f"and then {after_free['closing_failure']['reason']}",
            failure=result.failure,
            exit_code=3,
        )
    raise error_of(result, out_dir)
