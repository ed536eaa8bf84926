"""One run: a :class:`~cosim.scenario.Scenario` in, a result folder (or a record in memory) out.

:func:`run` is the Python API's run: in memory by default (the rows as a pandas
DataFrame, with the summary and the metadata beside them, in a :class:`RunRecord`),
into a result folder only when one is given (then through :func:`run_scenario`).

:func:`run_scenario` takes three plain steps: :func:`cosim.run.assemble.assemble` builds the parts from
the scenario alone (plant, design model, controller, signal blocks, master),
``Master.run`` runs them with the observers, :func:`cosim.run.files.write_result_folder` writes
timeseries.csv, summary.json, the figures, ``scenario.toml`` (the resolved scenario:
``cosim run RESULT/scenario.toml`` reproduces the run) and metadata.json. It keeps
no global state and shares nothing between calls, so sweeps can run many scenarios
at once in separate processes. The ``cosim run`` command is in :mod:`cosim.cli.parser`.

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

import contextlib
import os
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.errors import CosimError, OutputError, ResultWriteError, ScenarioError
from cosim.loop.compiled import ensure_kernels_built
from cosim.loop.observers import ProgressBar, Recorder
from cosim.loop.pacing import RealtimePacer
from cosim.metrics import METRIC_COLUMNS, METRIC_NAMES, missing_metric_word
from cosim.results.folder import LeftBehind, ResultFolder, hold_result_folder, report_left_behind
from cosim.results.streaming import CsvStreamWriter
from cosim.results.writes import write_json
from cosim.run.assemble import RunParts, assemble
from cosim.run.files import NO_TIMESERIES_NOTE, FinishedRun, describe_run, utc_now, write_result_folder
from cosim.scenario import Scenario, load_scenario, validate_scenario

if TYPE_CHECKING:
    from pandas import DataFrame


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

    def dataframe(self) -> DataFrame:
        """The recorded rows as a :class:`pandas.DataFrame` (columns as in timeseries.csv)."""
        import pandas as pd

        return pd.DataFrame.from_records(self.result)


@dataclass(frozen=True)
class RunRecord:
    """What :func:`run` gives back: the rows, the summary and the metadata of one run.

    Attributes
    ----------
    rows : pandas.DataFrame
        One row per communication point, ``time`` (s) first, the columns of
        timeseries.csv (SI units; ``metadata["columns"]`` gives each one's unit).
    summary : dict
        The metrics, as summary.json holds them (``summary["status"]``, ``"rows"``,
        ``"units"``, and why a metric is missing in ``"metric_notes"``).
    metadata : dict
        As metadata.json holds it: the resolved scenario, the overrides, the plant
        FMU's provenance, the design model, the controller's report, package versions.
    out_dir : Path or None
        The result folder, when one was written; None for a run held in memory.
    files : tuple of Path
        The files written (empty in memory).
    """

    rows: DataFrame
    summary: dict[str, Any]
    metadata: dict[str, Any]
    out_dir: Path | None = None
    files: tuple[Path, ...] = ()

    @property
    def status(self) -> str:
        """``"completed"``, or (with ``check=False``) ``"failed"``, ``"terminated"``, ``"interrupted"``."""
        return str(self.summary["status"])

    def __repr__(self) -> str:
        where = f"out_dir={str(self.out_dir)!r}" if self.out_dir is not None else "in memory"
        return (
            f"RunRecord(scenario={self.summary.get('scenario')!r}, status={self.status!r}, "
            f"rows={len(self.rows)}, {where})"
        )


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
            raise OutputError(f"result folder {out}: cannot be created: {blocking} is a file, not a folder") from exc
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


# --------------------------------------------------------------------------- the run


@dataclass(frozen=True)
class RunOptions:
    """How :func:`run_scenario` runs and writes, beyond the scenario itself.

    Attributes
    ----------
    plant_factory : callable, optional
        ``f(scenario) -> Plant`` replacing the FMU plant (tests, other plants). The
        plant's ``provenance`` (if it has one) goes to metadata.json's ``fmu``.
    controller_factory : callable, optional
        ``f(scenario, A, B) -> Controller`` replacing :func:`controller.make_controller`.
    plausibility : mapping, optional
        The mapping's plausibility record (:func:`cosim.run.plausibility.check_plausibility`)
        already made for this scenario's FMU, mapping and design model: kept in
        metadata.json as it is instead of checking again. A sweep checks once, on its
        nominal scenario (:func:`cosim.sweep.campaign.campaign_plausibility`).
    stream_block_seconds : float
        Simulated time (s) per block of rows appended to timeseries.csv while the run goes.
    timeseries : bool
        False writes no timeseries.csv: the rows are kept in memory for the metrics
        only, so a crash of the process leaves none of them (metadata.json's
        ``notes.timeseries`` says so). For lean sweep samples (``--timeseries none``),
        where formatting the CSV was most of a sample's cost. With no figures and no
        report either, only the metrics' columns (:data:`cosim.metrics.METRIC_COLUMNS`)
        and the signals of the scenario's requirements are kept, and
        :attr:`RunResult.result` holds those.
    scenario_file : bool
        False writes no scenario.toml (metadata.json holds the same scenario): a sweep
        sample's folder ships metadata.json and summary.json only, and its FMU path
        is the worker's own copy, which a scenario.toml on the client would name in vain.
    before_free : callable, optional
        Called after the result folder is published, just before the FMU instance is
        freed (the FMU is terminated when the loop ends, freed last): the isolated
        runner marks the stage ``"freeing"`` with it, so a crash in
        ``fmi2FreeInstance`` is known to have happened after a complete result.
    lock_folder : bool
        Hold the result folder for the run (:func:`cosim.results.folder.hold_result_folder`):
        a second run into it meanwhile is refused. False where the caller holds it (the
        isolated run's parent) or the folder is the run's own (a sweep sample's).
    """

    plant_factory: Callable[[Scenario], Any] | None = None
    controller_factory: Callable[[Scenario, np.ndarray, np.ndarray], Any] | None = None
    plausibility: Mapping[str, Any] | None = None
    stream_block_seconds: float = 1.0
    timeseries: bool = True
    scenario_file: bool = True
    before_free: Callable[[], None] | None = None
    lock_folder: bool = True


def run_scenario(
    scenario: Scenario | Mapping[str, Any],
    out_dir: str | os.PathLike,
    *,
    controller: Any = None,
    observers: Sequence[Any] = (),
    progress: bool | None = None,
    options: RunOptions | None = None,
) -> RunResult:
    """Run one scenario and write its result folder.

    Parameters
    ----------
    scenario : Scenario
        From :func:`cosim.scenario.load_scenario` (a mapping of tables is validated first).
    out_dir : path-like
        The result folder; created if missing (:func:`prepare_output_dir`, before
        anything runs); files in it are replaced atomically.
    controller : object, optional, keyword-only
        A controller object to use as it is (``reset``, ``step``, ``signals``, see
        :class:`controller.base.Controller`); ``[controller]`` is then only recorded.
    observers : sequence, optional, keyword-only
        Extra master observers (e.g. :class:`cosim.loop.pacing.RealtimePacer`); one with a
        ``summary()`` method adds its entries to summary.json.
    progress : bool, optional, keyword-only
        Progress bar on stderr; by default exactly when stderr is a terminal.
    options : RunOptions, optional, keyword-only
        Replacement parts, what to write and the runner's hook (:class:`RunOptions`).

    Notes
    -----
    The folder follows :mod:`cosim.results.folder`: the run writes into a staging folder
    inside ``out_dir`` (metadata.json first, ``"status": "running"``; rows streamed by
    :class:`cosim.results.streaming.CsvStreamWriter`), which replaces the folder's result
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
    options = options or RunOptions()
    wall_start = time.perf_counter()
    started = utc_now()
    if not isinstance(scenario, Scenario):
        scenario = validate_scenario(scenario, source=scenario.get("scenario", {}).get("file"))
    # absolute before the FMU is loaded: its code may change the working directory (the
    # scenario's own paths are absolute already, cosim.scenario.checks.resolve_path)
    out_dir = Path(out_dir).absolute()
    existed = out_dir.exists()
    out = prepare_output_dir(out_dir)
    hold: contextlib.AbstractContextManager[list[LeftBehind]] = (
        hold_result_folder(out) if options.lock_folder else contextlib.nullcontext([])
    )
    with hold as left_behind:
        report_left_behind(left_behind)
        return _run_into(scenario, out, existed, options, controller, observers, progress, wall_start, started)


def _run_into(
    scenario: Scenario,
    out: Path,
    existed: bool,
    options: RunOptions,
    controller: Any,
    observers: Sequence[Any],
    progress: bool | None,
    wall_start: float,
    started: str,
) -> RunResult:
    """:func:`run_scenario` once its folder ``out`` is ready and held."""
    folder = ResultFolder.begin(out)
    folder.created_target = not existed  # a folder this run created goes again if nothing is stepped
    _write_running_metadata(folder.staging, scenario, started, timeseries=options.timeseries)
    output = scenario.output
    # a paced run's loop never waits on the disk: its blocks are written by a thread of their own
    paced = any(isinstance(obs, RealtimePacer) for obs in observers)
    # the CSV is streamed while the run goes; Parquet and MAT are written when it ends
    stream = (
        CsvStreamWriter(
            folder.staging / "timeseries.csv",
            block_seconds=options.stream_block_seconds,
            background=paced,
            variables=output.variables,
            interval=output.interval,
        )
        if options.timeseries and output.format == "csv"
        else None
    )
    parts = RunParts()
    recorder = Recorder(columns=_recorded_columns(scenario, timeseries=options.timeseries))
    streams = [stream] if stream is not None else []
    failure = _assemble_and_run(
        scenario, parts, controller, options, [recorder, *streams, *observers, ProgressBar(enabled=progress)]
    )
    if stream is not None:
        stream.close()
    _say_why_python(parts)
    finished = FinishedRun(
        scenario=scenario,
        parts=parts,
        recorder=recorder,
        result=recorder.result(),  # one copy of the rows, for the files and the caller
        failure=failure,
        started_utc=started,
        wall_start=wall_start,
        observers=tuple(observers),
        timeseries=options.timeseries,
        streamed_rows=stream.rows_written if stream is not None else None,
    )
    try:
        return _write_and_publish(out, folder, finished, scenario_file=options.scenario_file)
    finally:
        if parts.plant is not None:
            if options.before_free is not None:
                options.before_free()
            parts.plant.close()


def _recorded_columns(scenario: Scenario, *, timeseries: bool) -> tuple[str, ...] | None:
    """The columns the recorder holds (None: every one): every row of them, for the metrics
    and for what is written. Figures and report.html read many columns: all are kept for
    them; otherwise the metrics' columns, the signals the requirements judge and the time
    series' ``[output] variables``."""
    output = scenario.output
    if output.figures or output.report or (timeseries and output.variables is None):
        return None
    written = output.variables if timeseries and output.variables is not None else ()
    judged = (name for requirement in scenario.requirements for name in requirement.signals)
    return tuple(dict.fromkeys((*METRIC_COLUMNS, *judged, *written)))


def check_output_variables(scenario: Scenario, columns: Sequence[str]) -> None:
    """Refuse ``[output].variables`` naming a column the run does not have (bad input, before it runs)."""
    variables = scenario.output.variables
    unknown = [name for name in variables or () if name not in columns]
    if unknown:
        source = scenario.info.file or "scenario"
        raise ScenarioError(
            f"{source}: [output].variables = {list(variables or ())}: this run has no column "
            f"{', '.join(repr(n) for n in unknown)}; expected some of: {', '.join(columns)}"
        )


def _say_why_python(parts: RunParts) -> None:
    """On stderr: the part that sent the run to the Python loop, and why (metadata.json has it too)."""
    master = parts.master
    fallback = getattr(master, "loop_fallback", None) if master is not None else None
    if master is None or master.loop_used != "python" or fallback is None or master.loop == "python":
        return
    print(
        f"cosim run: warning: the Python loop ran this scenario, about 20 times slower than the compiled "
        f"loop: {fallback.part} has no compiled form ({fallback.reason})",
        file=sys.stderr,
    )


def run(
    scenario: Scenario | Mapping[str, Any] | str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    *,
    controller: Any = None,
    observers: Sequence[Any] = (),
    progress: bool | None = False,
    check: bool = True,
    options: RunOptions | None = None,
) -> RunRecord:
    """Run one scenario; in memory unless ``out_dir`` is given.

    Parameters
    ----------
    scenario : Scenario, mapping, str or path-like
        From :func:`cosim.load_scenario`; a file or a shipped scenario's name is
        loaded first (``run("paper-s1")``), a mapping of tables validated first.
    out_dir : path-like, optional
        Write the result folder there (as :func:`run_scenario` does: timeseries.csv,
        summary.json, metadata.json, scenario.toml, the figures, report.html). Without
        it nothing is written: no folder, no figures (the FMU is unpacked into a
        temporary folder, removed when the run ends).
    controller : object, optional, keyword-only
        A controller object used as it is (see :func:`run_scenario`).
    observers : sequence, optional, keyword-only
        Extra master observers (see :func:`run_scenario`).
    progress : bool or None, keyword-only
        The progress bar on stderr: off by default; None draws it when stderr is a terminal.
    check : bool, keyword-only
        Raise when the run does not complete (default). With False a run that failed
        midway, or that the FMU terminated, is returned with the rows it recorded,
        ``status`` saying so and ``metadata["failure"]`` saying when and why. A
        failure before the first step (bad scenario, FMU, mapping, a value the
        plant refused) always raises: nothing ran.
    options : RunOptions, optional, keyword-only
        Replacement parts (``plant_factory``, ``controller_factory``, ...).

    Returns
    -------
    RunRecord
        ``rows`` (a pandas DataFrame), ``summary``, ``metadata``; ``out_dir`` and
        ``files`` when a folder was written.

    Raises
    ------
    cosim.errors.CosimError
        Bad input before the run (exit code 2 on the command line), or, with
        ``check=True``, a :class:`~cosim.errors.SimulationError` midway.
    """
    import pandas as pd

    if isinstance(scenario, (str, os.PathLike)):
        scenario = load_scenario(scenario)
    if out_dir is not None:
        written = run_scenario(
            scenario, out_dir, controller=controller, observers=observers, progress=progress, options=options
        )
        return RunRecord(
            rows=written.dataframe(),
            summary=written.summary,
            metadata=written.metadata,
            out_dir=written.out_dir,
            files=written.files,
        )
    options = options or RunOptions()
    wall_start, started = time.perf_counter(), utc_now()
    if not isinstance(scenario, Scenario):
        scenario = validate_scenario(scenario, source=scenario.get("scenario", {}).get("file"))
    parts = RunParts()
    recorder = Recorder()
    try:
        failure = _assemble_and_run(
            scenario, parts, controller, options, [recorder, *observers, ProgressBar(enabled=progress)]
        )
        _say_why_python(parts)
        finished = FinishedRun(
            scenario=scenario,
            parts=parts,
            recorder=recorder,
            result=recorder.result(),
            failure=failure,
            started_utc=started,
            wall_start=wall_start,
            observers=tuple(observers),
        )
        summary, metadata = describe_run(finished)
    finally:
        if parts.plant is not None:
            parts.plant.close()
    stage = (metadata["failure"] or {}).get("stage")
    if failure is not None and (check or stage in ("setup", "initialisation")):
        raise failure
    return RunRecord(rows=pd.DataFrame.from_records(finished.result), summary=summary, metadata=metadata)


def _write_running_metadata(stage_dir: Path, scenario: Scenario, started: str, *, timeseries: bool) -> None:
    """The staging folder's first file: a metadata.json that says the run has not ended."""
    write_json(
        stage_dir / "metadata.json",
        {
            "status": "running",
            "pid": os.getpid(),
            "started_utc": started,
            "scenario": scenario.to_dict(),
            "notes": {
                "running": "the run has not ended (or was killed): "
                + (
                    "timeseries.csv holds the rows up to the last block written"
                    if timeseries
                    else "no timeseries.csv is written (timeseries=False): no row survives a crash"
                ),
                **({} if timeseries else {"timeseries": NO_TIMESERIES_NOTE}),
            },
        },
    )


def _assemble_and_run(
    scenario: Scenario, parts: RunParts, controller: Any, options: RunOptions, observers: Sequence[Any]
) -> BaseException | None:
    """Steps 1 and 2: build the parts into ``parts`` and run the master; the failure, if any
    (kept to be recorded, then raised). The plant is terminated when the loop ends."""
    try:
        # the C libraries first, with a status line if one has to be compiled (else
        # the controller's set-up would spend those seconds without a word)
        ensure_kernels_built()
        assemble(
            scenario,
            parts,
            plant_factory=options.plant_factory,
            controller_factory=options.controller_factory,
            controller=controller,
            plausibility=options.plausibility,
        )
        try:
            assert parts.master is not None
            check_output_variables(scenario, parts.master.columns)
            parts.master.run(observers)
        finally:
            # terminated now, freed after the folder is published (a crash in FreeInstance loses nothing)
            getattr(parts.plant, "terminate", parts.plant.close)()
    except BaseException as exc:  # record, then re-raise after writing
        if parts.plant is not None and parts.master is None:
            parts.plant.close()  # made, but the master around it could not be
        return exc
    return None


def _write_and_publish(out: Path, folder: ResultFolder, run: FinishedRun, *, scenario_file: bool) -> RunResult:
    """Step 3 of :func:`run_scenario`: write the staging folder, publish it (or discard it), raise the failure."""
    stage_dir, failure = folder.staging, run.failure

    def unwritten(exc: OSError) -> ResultWriteError:
        why = f"{exc}" + (f", after the run failed with {type(failure).__name__}: {failure}" if failure else "")
        return ResultWriteError(
            f"{out}: the run's results could not be written ({why}); what was written is in {stage_dir}"
        )

    try:
        written = write_result_folder(stage_dir, run, scenario_file=scenario_file)
    except OSError as exc:  # e.g. out of disk: out_dir is left as it was, never claimed by this run
        raise unwritten(exc) from (failure or exc)
    files = written.files
    stage = (written.metadata["failure"] or {}).get("stage")
    if stage in ("setup", "initialisation"):
        folder.discard()  # nothing was stepped: the folder stays exactly as it was
    else:
        try:
            folder.publish(complete=failure is None and not written.write_errors)
        except OSError as exc:  # e.g. out of disk while publishing
            raise unwritten(exc) from (failure or exc)
        files = [out / p.name for p in files]
    if failure is not None:
        raise failure
    if written.write_errors:
        raise CosimError(f"{out}: the run completed but writing failed: " + "; ".join(written.write_errors))
    return RunResult(
        out_dir=out,
        status=written.summary["status"],
        summary=written.summary,
        metadata=written.metadata,
        files=tuple(files),
        result=run.result,
    )


def format_summary(summary: Mapping[str, Any]) -> str:
    """The summary as aligned ``name = value unit`` lines; a missing metric with its reason
    (``metric_notes``), so that a short run's "n/a" says why."""
    lines = [f"scenario {summary.get('scenario')}: {summary.get('status')} ({summary.get('rows')} rows)"]
    units = summary.get("units", {})
    notes = summary.get("metric_notes") or {}
    for name in METRIC_NAMES:
        value = summary.get(name)
        word = missing_metric_word(name, value)
        text = (f"{word} ({notes[name]})" if name in notes else word) if word else f"{value:.6g} {units.get(name, '')}"
        lines.append(f"  {name:<22} {text}".rstrip())
    for name, entry in (summary.get("requirements") or {}).items():
        rho = entry.get("robustness")
        margin = "" if rho is None else f", robustness {rho:.6g} {entry.get('unit') or ''}".rstrip()
        note = f" ({entry['note']})" if entry.get("note") else ""
        lines.append(f"  requirement {name}: {entry.get('verdict')}{margin}{note}")
    return "\n".join(lines)
