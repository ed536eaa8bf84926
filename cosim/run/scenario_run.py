"""One run: a :class:`~cosim.scenario.Scenario` in, a result folder out.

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

import os
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import CosimError, OutputError, ResultWriteError
from cosim.loop.observers import ProgressBar, Recorder
from cosim.metrics import METRIC_COLUMNS, METRIC_NAMES, missing_metric_word
from cosim.results.folder import ResultFolder
from cosim.results.streaming import CsvStreamWriter
from cosim.results.writes import write_json
from cosim.run.assemble import RunParts, assemble
from cosim.run.files import NO_TIMESERIES_NOTE, utc_now, write_result_folder
from cosim.scenario import Scenario, validate_scenario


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
    timeseries: bool = True,
    before_free: Callable[[], None] | None = None,
    plausibility: Mapping[str, Any] | None = None,
    scenario_file: bool = True,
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
        Extra master observers (e.g. :class:`cosim.loop.pacing.RealtimePacer`); one with a
        ``summary()`` method adds its entries to summary.json.
    stream_block_seconds : float
        Simulated time (s) per block of rows appended to timeseries.csv while the run goes.
    timeseries : bool
        False writes no timeseries.csv: the rows are kept in memory for the metrics
        only, so a crash of the process leaves none of them (metadata.json's
        ``notes.timeseries`` says so). For lean sweep samples (``--timeseries none``),
        where formatting the CSV was most of a sample's cost. With no figures and no
        report either, only the metrics' columns (:data:`cosim.metrics.METRIC_COLUMNS`)
        are kept, and :attr:`RunResult.result` holds those.
    before_free : callable, optional
        Called after the result folder is published, just before the FMU instance is
        freed (the FMU is terminated when the loop ends, freed last): the isolated
        runner marks the stage ``"freeing"`` with it, so a crash in
        ``fmi2FreeInstance`` is known to have happened after a complete result.
    plausibility : mapping, optional
        The mapping's plausibility record (:func:`cosim.run.plausibility.check_plausibility`)
        already made for this scenario's FMU, mapping and design model: kept in
        metadata.json as it is instead of checking again. A sweep checks once, on its
        nominal scenario (:func:`cosim.sweep.campaign.campaign_plausibility`).
    scenario_file : bool
        False writes no scenario.toml (metadata.json holds the same scenario): a sweep
        sample's folder ships metadata.json and summary.json only, and its FMU path
        is the worker's own copy, which a scenario.toml on the client would name in vain.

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
    wall_start = time.perf_counter()
    started = utc_now()
    if not isinstance(scenario, Scenario):
        scenario = validate_scenario(scenario, source=scenario.get("scenario", {}).get("file"))
    existed = Path(out_dir).exists()
    out = prepare_output_dir(out_dir)
    folder = ResultFolder.begin(out)
    folder.created_target = not existed  # a folder this run created goes again if nothing is stepped
    stage_dir = folder.staging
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
    stream = CsvStreamWriter(stage_dir / "timeseries.csv", block_seconds=stream_block_seconds) if timeseries else None
    parts = RunParts()
    # a run that writes neither rows nor figures needs only the metrics' columns in memory
    lean = not timeseries and not scenario.output.figures and not scenario.output.report
    recorder = Recorder(columns=METRIC_COLUMNS if lean else None)
    failure: BaseException | None = None
    outcome = None
    try:
        assemble(
            scenario,
            parts,
            plant_factory=plant_factory,
            controller_factory=controller_factory,
            controller=controller,
            plausibility=plausibility,
        )
        try:
            assert parts.master is not None
            streams = [stream] if stream is not None else []
            outcome = parts.master.run([recorder, *streams, *observers, ProgressBar(enabled=progress)])
        finally:
            # terminated now, freed after the folder is published (a crash in FreeInstance loses nothing)
            getattr(parts.plant, "terminate", parts.plant.close)()
    except BaseException as exc:  # record, then re-raise below
        if parts.plant is not None and parts.master is None:
            parts.plant.close()  # made, but the master around it could not be
        failure = exc
    if stream is not None:
        stream.close()
    try:
        return _write_and_publish(
            out,
            folder,
            scenario,
            parts,
            recorder,
            stream,
            failure,
            outcome,
            started=started,
            wall_start=wall_start,
            observers=observers,
            scenario_file=scenario_file,
        )
    finally:
        if parts.plant is not None:
            if before_free is not None:
                before_free()
            parts.plant.close()


def _write_and_publish(
    out, folder, scenario, parts, recorder, stream, failure, outcome, *, started, wall_start, observers, scenario_file
) -> RunResult:
    """Step 3 of :func:`run_scenario`: write the staging folder, publish it (or discard it), raise the failure."""
    stage_dir = folder.staging

    def unwritten(exc: OSError) -> ResultWriteError:
        why = f"{exc}" + (f", after the run failed with {type(failure).__name__}: {failure}" if failure else "")
        return ResultWriteError(
            f"{out}: the run's results could not be written ({why}); what was written is in {stage_dir}"
        )

    result = recorder.result()  # one copy of the rows, for the files and the caller
    try:
        summary, metadata, files, write_errors = write_result_folder(
            stage_dir,
            scenario,
            parts,
            recorder,
            failure,
            started=started,
            wall_start=wall_start,
            observers=observers,
            streamed_rows=stream.rows_written if stream is not None else 0,
            timeseries=stream is not None,
            result=result,
            scenario_file=scenario_file,
        )
    except OSError as exc:  # e.g. out of disk: out_dir is left as it was, never claimed by this run
        raise unwritten(exc) from (failure or exc)
    before_stepping = metadata["failure"] is not None and metadata["failure"]["stage"] in ("setup", "initialisation")
    if before_stepping:
        folder.discard()  # nothing was stepped: the folder stays exactly as it was
    else:
        try:
            folder.publish(complete=failure is None and not write_errors)
        except OSError as exc:  # e.g. out of disk while publishing
            raise unwritten(exc) from (failure or exc)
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
        result=result,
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
    return "\n".join(lines)
