"""The comparison study's runs: one cell per (scenario, method), through a pool, then the files.

:func:`run_comparison` turns each (scenario, method) pair into a :class:`RunTask`,
runs the tasks (:func:`run_tasks_isolated` by default, :func:`run_tasks_unisolated`
for ``--no-isolation``), reads each outcome back from its run folder as a
:class:`RunRecord`, and writes the study's files with :mod:`cosim.study.tables`,
:mod:`cosim.study.figures` and :func:`cosim.report.collection_page.write_collection_report`.

A failed run is a row with ``status = failed`` and its reason; its metrics are those of
the rows it recorded (see :mod:`cosim.metrics`). With ``--jobs N`` the runs are
distributed over N worker processes; the files do not depend on N.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import multiprocessing
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Generator, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO, cast

from cosim.errors import ScenarioError, UsageError
from cosim.metrics import METRIC_NAMES
from cosim.report.collection_page import write_collection_report
from cosim.report.folders import RunFolder, is_run_folder
from cosim.results.writes import write_json, write_text
from cosim.run.isolated import (
    RUN_SCENARIO_HANDLER,
    _as_dict,
    build_our_fmu,
    describe_failure,
    ensure_libraries_built,
    finish_abandoned_run,
    finish_interrupted_runs,
    record_crash_while_freeing,
)
from cosim.run.scenario_run import prepare_output_dir, run_scenario
from cosim.runner import STALL_TIMEOUT, JobResult, run_jobs
from cosim.scenario import Scenario
from cosim.study.figures import overlay_figures
from cosim.study.methods import COMPARISON_METHODS, METHOD_IDS, ComparisonMethod, method_scenario
from cosim.study.records import ComparisonResult, RunRecord, RunTask
from cosim.study.tables import csv_row, csv_text, markdown_tables


def _record_summary(summary: Mapping[str, Any]) -> dict[str, Any]:
    """What a record keeps of summary.json: every metric, and the requirements' judgements if any."""
    kept = {name: summary.get(name) for name in METRIC_NAMES}
    if summary.get("requirements"):
        kept["requirements"] = summary["requirements"]
    return kept


def _read_json(path: Path) -> dict | None:
    try:
        with open(path, encoding="utf-8") as handle:
            return json.load(handle)
    except (OSError, ValueError):
        return None


def run_one(task: RunTask) -> RunRecord:
    """Run one method on one scenario; never raises for a failed run (it is recorded).

    The record is read back from the run folder's summary.json and metadata.json,
    so the table shows exactly what the folder holds.
    """
    start = time.perf_counter()
    run_dir = Path(task.run_dir)
    error: BaseException | None = None
    try:
        run_scenario(task.scenario, run_dir, progress=False)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a failed method is a row, the study goes on
        error = exc
    wall = time.perf_counter() - start
    summary = _read_json(run_dir / "summary.json") or {}
    metadata = _read_json(run_dir / "metadata.json") or {}
    controller = metadata.get("controller") or {}
    report = controller.get("report") or {}
    status = "failed" if error is not None else "completed"
    failure = None
    if error is not None:
        info = metadata.get("failure") or {}
        reason = info.get("reason") or str(error) or type(error).__name__
        when = info.get("time")
        failure = (
            f"{type(error).__name__} at t = {when:g} s: {reason}"
            if isinstance(when, (int, float))
            else (f"{type(error).__name__}: {reason}")
        )
    return RunRecord(
        scenario_name=task.scenario_name,
        method_id=task.method_id,
        status=status,
        failure=failure,
        summary=_record_summary(summary),
        report=report,
        run_dir=str(run_dir),
        wall_time_s=wall,
        notes=summary.get("metric_notes") or {},
    )


def _isolated_record(task: RunTask, result: JobResult) -> RunRecord:
    """The record of a cell run by an isolated runner; a dead child's folder is finished here first."""
    run_dir = Path(task.run_dir)
    failure_text = None
    after_free = None
    if not result.ok:
        assert result.failure is not None  # a failed JobResult always carries its JobFailure
        after_free = record_crash_while_freeing(run_dir, result.failure)
    if after_free is not None and after_free["status"] == "completed":
        result = dataclasses.replace(result, ok=True)  # complete and published; the crash is in metadata.json
    terminated = not result.ok and result.failure is not None and result.failure.error_type == "PlantTerminated"
    if not result.ok:
        failure = result.failure
        assert failure is not None
        if failure.kind != "error":  # the child died: finish its folder in its place
            finish_abandoned_run(run_dir, failure)
        meta = _read_json(run_dir / "metadata.json") or {}
        info = meta.get("failure") or {}
        if failure.kind == "error":
            when = info.get("time")
            reason = failure.message.split(": ", 1)[-1]
            failure_text = (
                f"{failure.error_type} at t = {when:g} s: {reason}"
                if isinstance(when, (int, float)) and meta.get("status") == "failed"
                else f"{failure.error_type}: {reason}"
            )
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
        summary=_record_summary(summary),
        notes=summary.get("metric_notes") or {},
        report=report,
        run_dir=str(run_dir),
        wall_time_s=result.wall_time_s,
    )


def _report_run(record: RunRecord) -> Path | RunFolder:
    """The cell's folder for the study's report.html, or its record when the folder is not
    this cell's run (it failed before writing one, or an earlier run's result is left)."""
    run_dir = Path(record.run_dir)
    status = (_read_json(run_dir / "metadata.json") or {}).get("status")
    if is_run_folder(run_dir) and (status == record.status or record.status == "completed"):
        return run_dir
    summary = {} if status == "completed" else _read_json(run_dir / "summary.json") or {}
    metadata = {"status": record.status, "failure": {"reason": record.failure} if record.failure else None}
    return RunFolder(path=run_dir, data={}, columns=(), metadata=metadata, summary=summary)


def run_tasks_isolated(
    tasks: Iterable[RunTask], *, jobs: int, timeout: float | None = None, stall_timeout: float = STALL_TIMEOUT
) -> Iterator[RunRecord]:
    """Yield a :class:`RunRecord` for each task as it ends (in completion order), each task run
    in a pool of ``jobs`` isolated runners (:func:`cosim.runner.run_jobs`).

    One runner (one child process, reused) per worker: a cell whose FMU crashes or hangs
    becomes a failed row (its folder finished by the parent, see :mod:`cosim.run.isolated`)
    and costs no other cell.
    """
    tasks = list(tasks)
    payloads = [
        (RUN_SCENARIO_HANDLER, {"scenario": _as_dict(t.scenario), "out_dir": str(Path(t.run_dir).absolute())})
        for t in tasks
    ]
    for task in tasks:  # our FMU built here, with its status line, not silently in a child
        build_our_fmu(_as_dict(task.scenario))
    results = cast(
        Generator[tuple[int, JobResult], None, None],
        run_jobs(payloads, workers=jobs, timeout=timeout, stall_timeout=stall_timeout, prepare=ensure_libraries_built),
    )
    try:
        for index, result in results:
            yield _isolated_record(tasks[index], result)
    finally:  # leaving early (Ctrl-C, SIGTERM): run_jobs, a generator, ends every child when closed
        results.close()


def run_tasks_unisolated(tasks: Iterable[RunTask], *, jobs: int) -> Iterator[RunRecord]:
    """Yield a :class:`RunRecord` for each task as it ends, without isolated runners (``--no-isolation``).

    ``jobs`` = 1 runs the tasks one after the other in this process (in order); more
    distributes them over a ``ProcessPoolExecutor`` of worker processes started with
    ``spawn`` (completion order), where a worker that dies is still a failed row.
    """
    tasks = list(tasks)
    if jobs == 1:
        for task in tasks:
            yield run_one(task)
        return
    context = multiprocessing.get_context("spawn")
    # the workers' own temporary folder: what a killed worker extracted goes with it
    workers_tmp = tempfile.mkdtemp(prefix="cosim-workers-")
    try:
        with concurrent.futures.ProcessPoolExecutor(
            max_workers=min(jobs, len(tasks)), mp_context=context, initializer=_use_tempdir, initargs=(workers_tmp,)
        ) as pool:
            futures = {pool.submit(run_one, task): task for task in tasks}
            try:
                yield from _records_as_completed(futures)
            except BaseException:  # Ctrl-C, SIGTERM: leaving the block would wait for a hung worker forever
                workers = getattr(pool, "_processes", None) or {}  # Python 3.11's pool cannot end them publicly
                for process in list(workers.values()):
                    process.kill()
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    finally:
        shutil.rmtree(workers_tmp, ignore_errors=True)


def _use_tempdir(path: str) -> None:
    tempfile.tempdir = path


def _records_as_completed(futures: Mapping[concurrent.futures.Future, RunTask]) -> Iterator[RunRecord]:
    for future in concurrent.futures.as_completed(futures):
        task = futures[future]
        try:
            record = future.result()
        except Exception as exc:  # the worker itself died: still a row
            record = RunRecord(
                task.scenario_name,
                task.method_id,
                "failed",
                f"worker process failed: {type(exc).__name__}: {exc}",
                {name: None for name in METRIC_NAMES},
                {},
                task.run_dir,
                0.0,
            )
        yield record


def _check_study(scenarios: Sequence[Scenario], methods: Sequence[ComparisonMethod], jobs: int) -> None:
    """Refuse a study that cannot run: no scenario or method, two scenarios of one name, bad ``jobs``."""
    if not scenarios:
        raise ScenarioError("no scenario given; expected one or more scenario TOML files")
    if not methods:
        raise ScenarioError("no method selected; expected some of: " + ", ".join(METHOD_IDS))
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise UsageError(f"--jobs {jobs!r}: expected an integer >= 1")
    names = [s.name for s in scenarios]
    for name in names:
        if names.count(name) > 1:
            scenario_files = [s.info.file or "?" for s in scenarios if s.name == name]
            raise ScenarioError(
                f"two scenarios are named {name!r} ({', '.join(scenario_files)}); their run folders would collide"
            )
        if any(c in name for c in "/\\") or name in (".", ".."):
            raise ScenarioError(f"[scenario].name = {name!r}: cannot be used as a folder name")


def _collect(
    tasks: Sequence[RunTask], finished: Iterator[RunRecord], *, log: TextIO, started_ns: int
) -> tuple[RunRecord, ...]:
    """The records of every task, in task order, one log line as each ends. Interrupted
    (Ctrl-C, SIGTERM): the children end, then what the unfinished cells streamed since
    ``started_ns`` (``time.time_ns()`` before the first cell) is published."""
    by_key: dict[tuple[str, str], RunRecord] = {}
    try:
        for record in finished:
            by_key[(record.scenario_name, record.method_id)] = record
            extra = "" if record.failure is None else f": {record.failure}"
            print(
                f"[{len(by_key)}/{len(tasks)}] {record.scenario_name} / {record.method_id}: "
                f"{record.status} in {record.wall_time_s:.1f} s{extra}",
                file=log,
                flush=True,
            )
    except BaseException:
        close = getattr(finished, "close", None)
        if close is not None:
            close()
        for task in tasks:
            if (task.scenario_name, task.method_id) not in by_key:
                finish_interrupted_runs(task.run_dir, since_ns=started_ns)
        raise
    return tuple(by_key[(t.scenario_name, t.method_id)] for t in tasks)


def _write_study_files(
    out: Path,
    scenarios: Sequence[Scenario],
    methods: Sequence[ComparisonMethod],
    records: Sequence[RunRecord],
    rows: Sequence[dict[str, str]],
    *,
    jobs: int,
    figures: bool,
) -> tuple[list[Path], str]:
    """comparison.csv, .md and .json, the overlay figures and report.html; (files, the Markdown)."""
    files = [write_text(out / "comparison.csv", csv_text(rows))]
    markdown = markdown_tables(
        records,
        methods,
        scenario_descriptions={s.name: s.info.description for s in scenarios},
        metric_options={s.name: dataclasses.asdict(s.metrics) for s in scenarios},
    )
    files.append(write_text(out / "comparison.md", markdown))
    if figures:
        for scenario in scenarios:
            files.extend(overlay_figures(scenario.name, records, out / scenario.name))
    files.append(
        write_json(
            out / "comparison.json",
            {
                "scenarios": {s.name: s.info.file for s in scenarios},
                "methods": [
                    {"id": m.id, "controller": m.controller_table(), "description": m.description, "group": m.group}
                    for m in methods
                ],
                "jobs": jobs,
            },
        )
    )
    files.append(write_collection_report(out, figures=figures, runs=[_report_run(r) for r in records]))
    return files, markdown


def run_comparison(
    scenarios: Sequence[Scenario],
    out_dir: str | os.PathLike,
    *,
    methods: Sequence[ComparisonMethod] | None = None,
    jobs: int = 1,
    figures: bool = True,
    log: TextIO | None = None,
    isolation: bool = True,
    timeout: float | None = None,
    stall_timeout: float | None = None,
) -> ComparisonResult:
    """Run every method on every scenario and write the comparison files.

    Parameters
    ----------
    scenarios : sequence of Scenario
        From :func:`cosim.scenario.load_scenario`; their names must differ.
    out_dir : path-like
        Folder of the study; run folders go to ``out_dir/<scenario>/<method>/``.
    methods : sequence of ComparisonMethod, optional
        Default :data:`COMPARISON_METHODS`.
    jobs : int
        Number of worker processes (>= 1); 1 runs in this process.
    figures : bool
        Write the overlay figures (the run folders follow each scenario's ``[output].figures``).
    log : text stream, optional
        One line per finished run; ``sys.stderr`` by default.
    isolation : bool
        Run each cell in a child process of a pool of ``jobs`` isolated runners
        (:func:`run_tasks_isolated`; default): a crash or hang is a failed row.
        False: :func:`run_tasks_unisolated`, in this process (``jobs`` = 1) or a
        ``ProcessPoolExecutor``.
    timeout, stall_timeout : float, optional
        Per cell, with isolation: total wall time and time without progress (s)
        after which the cell's child is killed (see :mod:`cosim.runner`).

    Notes
    -----
    With ``jobs > 1`` the workers are started with ``spawn``, which re-imports the
    caller's main module: a script calling this must do so under
    ``if __name__ == "__main__":`` (and cannot be fed through stdin).

    Returns
    -------
    ComparisonResult

    Raises
    ------
    cosim.errors.ScenarioError
        No scenario, two scenarios with the same name, no method.
    cosim.errors.UsageError
        ``jobs`` is not an integer >= 1.
    cosim.errors.OutputError
        ``out_dir`` is a file, or cannot be created or written (checked before any run).
    """
    methods = tuple(methods) if methods is not None else COMPARISON_METHODS
    _check_study(scenarios, methods, jobs)
    out = prepare_output_dir(out_dir)  # before any run: a study whose files cannot be kept is not started
    tasks = [
        RunTask(scenario.name, method.id, method_scenario(scenario, method), str(out / scenario.name / method.id))
        for scenario in scenarios
        for method in methods
    ]
    started_ns = time.time_ns()  # the staging folders of this study's cells are named after this
    if isolation:  # a pool of isolated runners: one crashing cell is one failed row
        stall = STALL_TIMEOUT if stall_timeout is None else stall_timeout
        finished = run_tasks_isolated(tasks, jobs=jobs, timeout=timeout, stall_timeout=stall)
    else:
        finished = run_tasks_unisolated(tasks, jobs=jobs)
    records = _collect(tasks, finished, log=sys.stderr if log is None else log, started_ns=started_ns)
    method_by_id = {m.id: m for m in methods}
    rows = tuple(csv_row(r, method_by_id[r.method_id], base_dir=out) for r in records)
    files, markdown = _write_study_files(out, scenarios, methods, records, rows, jobs=jobs, figures=figures)
    return ComparisonResult(out_dir=out, records=records, rows=rows, files=tuple(files), markdown=markdown)
