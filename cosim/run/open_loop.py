"""``cosim simulate``'s job: an open-loop run of any FMU (:mod:`cosim.fmi.open_loop`),
isolated in the runner's child as ``cosim run`` is, its rows written to a CSV atomically.

The child steps the FMU and appends its rows, a block at a time, to a staging file
next to the output (``.NAME.cosim-simulate-*.csv``); when the run ends well the staging
file replaces the output in one rename, so the output path only ever holds a whole
result. A run that fails midway (an FMU error status), or whose child crashes or
hangs, keeps the rows written up to then in ``NAME.partial.csv`` beside the output (a
line torn by a crash cut off), and the error says so (exit code 3). Without an output
file the rows go to stdout once the run has ended well.

The CSV: a header of the column names (``time``, then the recorded variables, quoted
only where a name holds a comma or a quote), then one row per communication point, each
value the shortest text that reads back to the same double (:mod:`cosim.results.csv_format`).
"""

from __future__ import annotations

import csv
import io
import os
import secrets
import shutil
import sys
import tempfile
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.errors import CosimError, SimulationError
from cosim.fmi.open_loop import InputTable, OpenLoopRun, OpenLoopSettings
from cosim.results.csv_format import csv_rows
from cosim.results.streaming import repair_torn_csv
from cosim.results.whole_writes import writing
from cosim.results.writes import durable_writes
from cosim.runner import JobFailure, Runner
from cosim.status import status

if TYPE_CHECKING:
    from cosim.runner.child import JobContext

SIMULATE_HANDLER = "cosim.run.open_loop:simulate_job"
#: The most rows per block appended to the staging file; a block also ends at each second
#: of simulated time, as ``cosim run``'s streamed CSV does (a crash loses at most the block
#: being filled: none of the rows before a step that fails on a whole second).
BLOCK_ROWS = 1000
#: Simulated time per block (s).
BLOCK_SECONDS = 1.0
_STAGING_MARK = ".cosim-simulate-"


class OpenLoopError(SimulationError):
    """An open-loop run that failed midway, crashed or hung (exit code 3), or whose child
    raised bad input (exit code 2); the message says where the rows up to then are."""

    def __init__(self, message: str, *, exit_code: int = 3, failure: JobFailure | None = None) -> None:
        super().__init__(message)
        self.exit_code = exit_code
        self.failure = failure


def header_line(columns: tuple[str, ...] | list[str]) -> str:
    """The CSV header of ``columns`` (quoted only where needed)."""
    text = io.StringIO()
    csv.writer(text, lineterminator="\n").writerow(columns)
    return text.getvalue()


class _RowWriter:
    """Rows appended to the staging file a block at a time (whole lines on each write)."""

    def __init__(self, path: Path, columns: tuple[str, ...], *, step: float) -> None:
        self.path = path
        self.rows = 0
        self.block_rows = max(1, min(BLOCK_ROWS, round(BLOCK_SECONDS / step)))
        self._block: list[list[float]] = []
        self._handle = open(path, "wb", buffering=0)
        self._write(header_line(columns).encode("utf-8"))

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        with writing():  # an exit on purpose waits for the block to be whole
            while view:
                view = view[self._handle.write(view) :]

    def add(self, row: list[float]) -> None:
        self._block.append(row)
        if len(self._block) >= self.block_rows:
            self.flush()

    def flush(self) -> None:
        if self._block:
            self._write(csv_rows(np.asarray(self._block, dtype=float)).encode("ascii"))
            self.rows += len(self._block)
            self._block = []

    def close(self) -> None:
        if self._handle.closed:
            return
        try:
            self.flush()
            if durable_writes():
                os.fsync(self._handle.fileno())
        finally:
            self._handle.close()


def _settings_payload(settings: OpenLoopSettings) -> dict[str, Any]:
    data = asdict(settings)
    data["start_values"] = [list(pair) for pair in settings.start_values]
    table = settings.inputs
    data["inputs"] = (
        None
        if table is None
        else {
            "time": table.time.tolist(),
            "columns": {k: np.asarray(v).tolist() for k, v in table.columns.items()},
            "source": table.source,
        }
    )
    return data


def _settings_of(data: Mapping[str, Any]) -> OpenLoopSettings:
    table = data.get("inputs")
    inputs = (
        None
        if table is None
        else InputTable(
            time=np.asarray(table["time"], dtype=float),
            columns={k: np.asarray(v, dtype=float) for k, v in table["columns"].items()},
            source=table["source"],
        )
    )
    return OpenLoopSettings(
        start_time=data.get("start_time"),
        stop_time=data.get("stop_time"),
        step=data.get("step"),
        start_values=[tuple(pair) for pair in data.get("start_values", ())],
        inputs=inputs,
        output_variables=data.get("output_variables"),
        interface=data.get("interface", "auto"),
        me_rtol=float(data.get("me_rtol", 1e-10)),
    )


class _InProcess:
    """What :func:`simulate_job` reports, when it runs in this process (``--no-isolation``)."""

    def stage(self, name: str) -> None:
        pass

    def progress(self, k: int, t: float) -> None:
        pass

    def status(self, text: str) -> None:
        status(text)

    def note(self, **facts: Any) -> None:
        pass


def simulate_job(payload: Mapping[str, Any], context: JobContext | _InProcess) -> dict[str, Any]:
    """The child's handler: ``payload = {"fmu", "settings", "staging"}``; rows to ``staging``."""
    context.stage("setup")
    if not isinstance(context, _InProcess):
        from cosim.run.isolated import log_fmu_to_stderr, status_to_parent

        log_fmu_to_stderr()  # the FMU's last words reach the parent's log tail, even in a crash
        status_to_parent(context)
    settings = _settings_of(payload["settings"])
    staging = Path(payload["staging"])
    with OpenLoopRun(payload["fmu"], settings) as run:
        writer = _RowWriter(staging, run.columns, step=run.step)
        kind = "Co-Simulation" if run.interface_used == "cs" else "Model Exchange (cosim's integrator)"
        context.status(
            f"simulating {run.info.path.name} ({kind}): {len(run.times) - 1} steps of {run.step:g} s "
            f"from t = {run.start_time:g} s to {run.times[-1]:g} s ..."
        )

        def on_row(k: int, row: list[float]) -> None:
            writer.add(row)
            context.progress(k, row[0])

        try:
            rows = run.run(on_row, on_stage=context.stage)
        finally:
            writer.close()
        record = {
            "rows": rows,
            "columns": list(run.columns),
            "interface": run.interface_used,
            "terminated_at": run.terminated_at,
            "warning_count": run.warning_count,
            "last_time": run.times[rows - 1],
        }
        # every row is in the staging file: a crash while the FMU is freed leaves the run whole,
        # as cosim run and a sweep take it (completed, with the crash on record)
        context.note(record=record)
        context.stage("freeing")
    return record


def _staging_path(output: Path | None) -> tuple[Path, Path | None]:
    """``(staging file, its temporary folder or None)``: beside the output, so the rename is atomic."""
    if output is None:
        folder = Path(tempfile.mkdtemp(prefix="cosim-simulate-"))
        return folder / "rows.csv", folder
    for _ in range(100):
        name = output.parent / f".{output.name}{_STAGING_MARK}{secrets.token_hex(6)}.csv"
        try:  # 0666 minus the umask, as an ordinary open(path, "w") gives (not mkstemp's 0600)
            os.close(os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            continue
        return name, None
    raise FileExistsError(f"no free staging name next to {output} after 100 tries")


def partial_path(output: Path) -> Path:
    """Where a run that did not end well keeps its rows: ``NAME.partial.csv`` beside ``output``."""
    return output.with_name(f"{output.stem}.partial{output.suffix or '.csv'}")


def _keep_partial(staging: Path, output: Path | None) -> str:
    """Move the rows of a run that did not end well aside; the sentence the error ends with."""
    if not staging.exists():
        return "; no row was written"
    rows = repair_torn_csv(staging)
    if output is None:
        return "; its rows are not kept (give --output-file to keep the rows of a failed run)"
    if rows == 0:
        staging.unlink(missing_ok=True)
        return "; no row was written"
    target = partial_path(output)
    os.replace(staging, target)
    return f"; the {rows} rows up to then are in {target} (not {output.name}: it holds only whole runs)"


def simulate_open_loop(
    fmu: str | os.PathLike,
    settings: OpenLoopSettings,
    output: str | os.PathLike | None,
    *,
    isolated: bool = True,
    timeout: float | None = None,
    stall_timeout: float | None = None,
    runner: Runner | None = None,
    stdout: Any = None,
) -> dict[str, Any]:
    """Run the FMU open loop and write its rows to ``output`` (a CSV, atomically) or to ``stdout``.

    Returns the job's record (``rows``, ``columns``, ``interface``, ``terminated_at``,
    ``warning_count``, ``last_time``) with ``output``, and ``stray_processes`` when the
    FMU left processes running in an isolated run (each ``{"pid", "name"}``; ended), and
    ``closing_failure`` (``{"reason", "log_tail"}``) when the FMU crashed or hung while it
    was freed after the last row: the rows are whole, and written as a healthy run's.

    Raises
    ------
    cosim.errors.CosimError
        Bad input found before anything ran (the FMU file, a start value, the input
        table, the times: exit code 2).
    OpenLoopError
        A failure midway, a crash, a hang or the timeout (exit code 3); the message says
        where the rows up to then are.
    """
    target = Path(output).absolute() if output is not None else None
    if target is not None:
        if target.is_dir():
            raise CosimError(f"--output-file {target}: is a folder; expected a CSV file's path")
        if not target.parent.is_dir():
            raise CosimError(f"--output-file {target}: the folder {target.parent} does not exist")
    try:
        staging, scratch = _staging_path(target)
    except OSError as exc:
        raise CosimError(f"--output-file {target}: no file can be written there: {exc.strerror or exc}") from exc
    payload = {"fmu": str(Path(fmu).absolute()), "settings": _settings_payload(settings), "staging": str(staging)}
    try:
        if isolated:
            value = _run_isolated(payload, staging, target, runner, timeout, stall_timeout)
        else:
            try:
                value = simulate_job(payload, _InProcess())
            except SimulationError as exc:
                if exc.exit_code != 3:  # PlantSetupError: bad input, nothing stepped
                    raise
                raise OpenLoopError(f"{exc}{_keep_partial(staging, target)}") from exc
        if target is not None:
            os.replace(staging, target)
        else:
            with open(staging, encoding="utf-8") as handle:
                shutil.copyfileobj(handle, stdout or sys.stdout)
        value["output"] = str(target) if target is not None else None
        return value
    finally:
        if target is not None and staging.exists() and staging.name.startswith(f".{target.name}{_STAGING_MARK}"):
            staging.unlink()  # bad input before the first row: nothing to keep
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


def _run_isolated(
    payload: dict[str, Any],
    staging: Path,
    target: Path | None,
    runner: Runner | None,
    timeout: float | None,
    stall_timeout: float | None,
) -> dict[str, Any]:
    """The job in a child (a new runner unless one is given); its failure as an error."""
    import cosim.errors as errors
    from cosim.loop.compiled import ensure_kernels_built
    from cosim.run.isolated import describe_failure

    def on_progress(message: dict) -> None:
        if message.get("type") == "status":
            status(str(message.get("text", "")))

    own = runner is None
    runner = runner or Runner(prepare=ensure_kernels_built)
    try:
        result = runner.run(
            SIMULATE_HANDLER, payload, timeout=timeout, stall_timeout=stall_timeout, on_progress=on_progress
        )
    finally:
        if own:
            runner.close()
    if result.ok:
        value = dict(result.value)
        if result.stray_processes:  # ended by the runner; the user is told (cosim simulate warns)
            value["stray_processes"] = list(result.stray_processes)
        return value
    failure = result.failure
    assert failure is not None
    record = failure.notes.get("record")
    if failure.stage == "freeing" and failure.kind in ("crash", "hang", "timeout", "corrupt") and record:
        value = dict(record)  # the rows were whole before the FMU was freed: the run stands
        value["closing_failure"] = {"reason": describe_failure(failure), "log_tail": list(failure.log_tail[-15:])}
        if failure.stray_processes:
            value["stray_processes"] = list(failure.stray_processes)
        return value
    if failure.kind == "error":
        cls = getattr(errors, failure.error_type or "", None) if failure.error_module == "cosim.errors" else None
        message = failure.message.split(": ", 1)[1] if cls is not None else failure.message
        exit_code = failure.exit_code if isinstance(failure.exit_code, int) else 3
        if exit_code == 2:  # bad input found in the child (a start value the FMU refused, ...)
            if cls is not None and issubclass(cls, CosimError):
                try:
                    error = cls(message)
                except TypeError:  # a class whose constructor takes more
                    error = None
                if error is not None:
                    raise error
            raise OpenLoopError(message, exit_code=2, failure=failure)
        if cls is None:
            tb = (failure.traceback or "").strip().splitlines()
            message = f"the run raised {failure.message}" + ("\n" + "\n".join(tb[-6:]) if tb else "")
        raise OpenLoopError(f"{message}{_keep_partial(staging, target)}", failure=failure)
    message = describe_failure(failure) + _keep_partial(staging, target)
    if failure.log_tail:
        message += "\nlast lines of the FMU's log and the run's output:\n  " + "\n  ".join(failure.log_tail[-15:])
    raise OpenLoopError(message, failure=failure)
