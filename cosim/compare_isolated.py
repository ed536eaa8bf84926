"""The comparison study's cells run through a pool of isolated runners (:func:`cosim.runner.run_jobs`).

One runner (one child process, reused) per ``--jobs`` worker: a cell whose FMU
crashes or hangs becomes a failed row (its folder finished by the parent, see
:mod:`cosim.isolated_run`) and costs no other cell.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator
from pathlib import Path

from cosim.isolated_run import (
    RUN_SCENARIO_HANDLER,
    _as_dict,
    describe_failure,
    finish_abandoned_run,
    record_crash_while_freeing,
)
from cosim.metrics import METRIC_NAMES
from cosim.runner import STALL_TIMEOUT, JobResult, run_jobs


def _record(task, result: JobResult):
    from cosim.compare import RunRecord, _read_json

    run_dir = Path(task.run_dir)
    failure_text = None
    after_free = None if result.ok else record_crash_while_freeing(run_dir, result.failure)
    if after_free is not None and after_free["status"] == "completed":
        result = dataclasses.replace(result, ok=True)  # complete and published; the crash is in metadata.json
    terminated = not result.ok and result.failure.error_type == "PlantTerminated"
    if not result.ok:
        failure = result.failure
        if failure.kind != "error":  # the child died: finish its folder in its place
            finish_abandoned_run(run_dir, failure)
        meta = _read_json(run_dir / "metadata.json") or {}
        info = meta.get("failure") or {}
        if failure.kind == "error":
            when = info.get("time")
            reason = failure.message.split(": ", 1)[-1]
            failure_text = (f"{failure.error_type} at t = {when:g} s: {reason}"
                            if isinstance(when, (int, float)) and meta.get("status") == "failed"
                            else f"{failure.error_type}: {reason}")
        else:
            failure_text = describe_failure(failure)
    summary = _read_json(run_dir / "summary.json") or {}
    metadata = _read_json(run_dir / "metadata.json") or {}
    ok_meta = result.ok or (metadata.get("status") not in (None, "completed"))
    report = ((metadata.get("controller") or {}).get("report") or {}) if ok_meta else {}
    if not result.ok and metadata.get("status") == "completed":
        summary = {}  # an earlier run's folder: not this cell's numbers
    return RunRecord(
        scenario_name=task.scenario_name,
        method_id=task.method_id,
        status="completed" if result.ok else "terminated" if terminated else "failed",
        failure=failure_text,
        summary={name: summary.get(name) for name in METRIC_NAMES},
        notes=summary.get("metric_notes") or {},
        report=report,
        run_dir=str(run_dir),
        wall_time_s=result.wall_time_s,
    )


def run_tasks_isolated(tasks: Iterable, *, jobs: int, timeout: float | None = None,
                       stall_timeout: float = STALL_TIMEOUT) -> Iterator:
    """Yield a :class:`cosim.compare.RunRecord` for each task as it ends (in completion order)."""
    tasks = list(tasks)
    payloads = [(RUN_SCENARIO_HANDLER, {"scenario": _as_dict(t.scenario), "out_dir": str(Path(t.run_dir).absolute())})
                for t in tasks]
    for index, result in run_jobs(payloads, workers=jobs, timeout=timeout, stall_timeout=stall_timeout):
        yield _record(tasks[index], result)
