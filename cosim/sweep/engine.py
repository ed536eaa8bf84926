"""Dask runs the samples; each sample runs in an isolated child of its worker.

Where things run
----------------
The client (``cosim sweep``) starts a :class:`distributed.LocalCluster` (worker
processes, one thread each, no dashboard) sized by ``--jobs``, or joins a running
scheduler (``--scheduler tcp://HOST:PORT``, 10 s to answer). The FMU's bytes are
scattered to the workers once (:meth:`distributed.Client.scatter`), and each task
carries its sample's resolved scenario (``Scenario.to_dict()``): no shared disk.

On a worker, :func:`run_sample_task` writes the FMU to a local temporary file named
by its SHA-256 (once per worker machine), points the scenario at it, and runs it
through that worker thread's :class:`cosim.runner.Runner` (kept in a per-process
cache: one child process, reused across samples until it dies; a new child first
imports what a run needs, untimed, so ``--timeout`` bounds the sample alone). The child runs
:func:`sample_job` (:func:`cosim.run.scenario_run.run_scenario` into a local temporary folder, with the
campaign's plausibility record when the sample is covered by it, and no scenario.toml);
it checks and unpacks the FMU once and loads its library from that folder in every
later sample (:func:`cosim.fmi.extract_fmu` ``shared=True``).
A crash, a hang (no progress for the stall timeout), the ``--timeout``, an FMU
error status, a non-finite signal or an exception of the controller ends only that
sample: the task still returns, with the failure record, and the worker lives on.
The run folder comes back as bytes (``metadata.json``, ``summary.json`` and
``timeseries.csv`` as ``--timeseries`` says) for the client to write. With
``--timeseries none`` (the default) the sample writes no CSV at all: its metrics come
from the rows in memory, and a sample that crashes the child keeps its failure record
(stage, signal, last progress, log tail) but no metrics of its last rows. ``failed`` and
``all`` stream the CSV, as ``cosim run`` does.

Lean samples (``--timeseries none``, the default) travel in small batches
(:func:`plan_batches`: up to 4 per Dask task, single samples at the end of a campaign
and in campaigns of under 4 samples per worker), since
each Dask task costs the cluster's processes about 20 ms of CPU that, on a machine the
samples keep busy, is taken from them. A worker still sends each sample's record as it
ends (a Dask event, :func:`run_sample_batch`), and the client journals it then.

A worker process that dies (killed, out of memory) is replaced by its nanny, and
the scheduler reruns its task elsewhere (the samples of it that had finished run again;
their second records are dropped). A batch that kills
``distributed.scheduler.allowed-failures`` workers has its unfinished samples rerun one
per task, and a single sample that does becomes a failed row (``kind = "worker-lost"``).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.errors import CosimError

if TYPE_CHECKING:
    import numpy as np
    from distributed import Client

    from cosim.loop.events import RunInfo, RunOutcome
    from cosim.runner import Runner
    from cosim.runner.child import JobContext
    from cosim.runner.records import JobFailure

SAMPLE_HANDLER = "cosim.sweep.engine:sample_job"
WARM_UP_HANDLER = "cosim.sweep.engine:warm_up_job"
CONNECT_TIMEOUT_S = 10.0
TIMESERIES_CHOICES = ("none", "failed", "all")

_RUNNERS: dict[int, Runner] = {}  # thread id -> Runner, in each worker process
#: What a new sample child imports in its warm-up job: everything a sample imports
#: (measured: a child's first sample took 0.25 s and the next ones 0.12 s, 0.1 s of it
#: imports of the FMU's checks, the compiled loop and lxml, inside the sample's timeout).
SAMPLE_IMPORTS = (
    "controller",
    "cosim.run.isolated",
    "cosim.run.scenario_run",
    "cosim.run.assemble",
    "cosim.fmi",
    "cosim.loop.compiled",
    "cosim.plant_fmu.build",
    "cosim.run.plausibility",
    "cosim.fmi.compiled_step",
    "cosim.loop.kernel",
    "cosim.fmi.native",
    "controller.expm_cache",
    "fmpy",
    "fmpy.validation",
    "lxml.etree",
    "numpy.ctypeslib",
    "numpy.random",
    "encodings.cp437",  # zipfile's names
)
#: The sample child's environment, changed from the worker's: Dask's nanny sets
#: MALLOC_TRIM_THRESHOLD_ for its worker's memory accounting (distributed.nanny.
#: pre-spawn-environ), and in the child, which inherits it, a fixed trim threshold
#: switches off glibc's dynamic mmap threshold: every array over 128 KiB (each
#: temporary of a 60 001-row column) was mapped and faulted in afresh, and a sample's
#: metrics took 16 ms instead of 7. A sample runs with the allocator `cosim run` has.
SAMPLE_ENVIRONMENT: dict[str, str | None] = {"MALLOC_TRIM_THRESHOLD_": None}
_RUNNERS_LOCK = threading.Lock()


class SchedulerError(CosimError):
    """The scheduler given with ``--scheduler`` did not answer (bad input: exit 2, nothing run)."""


# --------------------------------------------------------------------------- in the child


class _SteppingClock:
    """A master observer that times the stepping loop (first to last step), wall seconds."""

    def __init__(self) -> None:
        self.start: float | None = None
        self.end: float | None = None

    def on_start(self, info: RunInfo) -> None:
        self.start = time.perf_counter()

    def on_step(self, k: int, row: Sequence[float]) -> None:
        pass

    def on_rows(self, k0: int, block: np.ndarray) -> None:
        pass  # the compiled loop's form of on_step: without it every sample took the Python loop

    def on_finish(self, outcome: RunOutcome) -> None:
        self.end = time.perf_counter()

    @property
    def seconds(self) -> float | None:
        return None if self.start is None or self.end is None else self.end - self.start


def sample_job(payload: Mapping[str, Any], context: JobContext) -> dict[str, Any]:
    """The child's handler: run ``payload["scenario"]`` into ``payload["out_dir"]``; time it."""
    begin = time.perf_counter()
    context.stage("setup")
    _echo_fmu_log()
    from cosim.results.writes import scratch_writes
    from cosim.run.scenario_run import RunOptions, run_scenario

    clock = _SteppingClock()
    with scratch_writes():  # the folder is read back at once; the client writes the sweep's files durably
        result = run_scenario(
            payload["scenario"],
            payload["out_dir"],
            progress=False,
            observers=[context.observer(), clock],
            options=RunOptions(
                timeseries=payload.get("timeseries", True),
                plausibility=payload.get("plausibility"),
                scenario_file=False,  # not shipped: metadata.json holds the scenario
                # a crash in FreeInstance after the folder is published is known as such (as in cosim run)
                before_free=lambda: context.stage("freeing"),
                lock_folder=False,  # the sample's own temporary folder
            ),
        )
    return {
        "status": result.status,
        "summary": result.summary,
        "fmu": result.metadata.get("fmu"),  # the campaign's provenance.json (written once)
        "timing": {"stepping_s": clock.seconds, "child_s": time.perf_counter() - begin},
    }


def warm_up_job(payload: Any, context: JobContext) -> None:
    """The child's first job: what every sample needs once per process (the imports, the
    compiled kernels, the package versions of metadata.json), so that ``--timeout`` times
    the sample, not them."""
    import importlib

    from cosim.run.files import package_versions
    from cosim.run.isolated import ensure_libraries_built

    for name in SAMPLE_IMPORTS:
        importlib.import_module(name)
    ensure_libraries_built()
    package_versions()
    _echo_fmu_log()


def _echo_fmu_log() -> None:
    """Send the FMU's log ("cosim.fmi") to stderr, which the runner keeps: a crash's row gets its last lines."""
    import logging
    import sys

    logger = logging.getLogger("cosim.fmi")
    if not any(h.get_name() == "cosim.sweep" for h in logger.handlers):
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("FMU %(levelname)s: %(message)s"))
        handler.set_name("cosim.sweep")
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)


# --------------------------------------------------------------------------- on a worker


def _metric_names() -> tuple[str, ...]:
    from cosim.metrics import METRIC_NAMES

    return METRIC_NAMES


def _runner() -> Runner:
    from cosim.run.isolated import ensure_libraries_built
    from cosim.runner import Runner

    ident = threading.get_ident()
    with _RUNNERS_LOCK:
        runner = _RUNNERS.get(ident)
        if runner is None:
            if not _RUNNERS:  # this worker's first sample: what a killed worker left here goes
                remove_stale_folders(Path(tempfile.gettempdir()), SAMPLE_DIR_PREFIX)
            runner = _RUNNERS[ident] = Runner(environment=SAMPLE_ENVIRONMENT, prepare=ensure_libraries_built)
        return runner


class FmuCacheError(CosimError):
    """The sweep's FMU cache folder is not this user's private folder (bad input: exit 2)."""


def fmu_cache_folder() -> Path:
    """This user's private folder of the FMUs a sweep's workers run: ``TMPDIR/cosim-sweep-fmus-<uid>/``.

    Created with mode 0700. One that exists must be a real folder (not a symbolic link),
    belong to this user and be writable by no one else; one that others may only read
    (mode 0755, as an older version made it) is made private.

    Raises
    ------
    FmuCacheError
        Naming the folder, its owner or mode, and what to do: another user who made the
        folder first could otherwise put an FMU of their own where the sweep looks.
    """
    folder = Path(tempfile.gettempdir()) / f"cosim-sweep-fmus-{os.getuid()}"
    try:
        folder.mkdir(mode=0o700)
    except FileExistsError:
        pass
    except OSError as exc:
        raise FmuCacheError(f"the sweep's FMU cache {folder} cannot be created: {exc.strerror or exc}") from None
    info = os.lstat(folder)
    refuse = f"the sweep's FMU cache {folder} "
    fix = (
        ": refusing to run FMUs from it; remove it, or point TMPDIR elsewhere (it must be a folder of yours, mode 0700)"
    )
    if not stat.S_ISDIR(info.st_mode):
        raise FmuCacheError(
            refuse + f"is not a folder (a {'symbolic link' if stat.S_ISLNK(info.st_mode) else 'file'})" + fix
        )
    if info.st_uid != os.getuid():
        raise FmuCacheError(refuse + f"belongs to user id {info.st_uid}, not to you ({os.getuid()})" + fix)
    if info.st_mode & 0o022:
        raise FmuCacheError(refuse + f"is writable by others (mode {stat.S_IMODE(info.st_mode):04o})" + fix)
    if info.st_mode & 0o077:
        os.chmod(folder, 0o700)
    return folder


#: Files of the FMU cache checked by this process: path -> (inode, size, mtime, ctime) when its hash matched.
_VERIFIED: dict[str, tuple[int, int, int, int]] = {}
#: SHA-256 of the FMU bytes this process received (by the bytes object's id while it lives).
_BYTES_CHECKED: dict[int, tuple[bytes, str]] = {}


def _signature(info: os.stat_result) -> tuple[int, int, int, int]:
    # ctime cannot be set back by a user: any change of the file changes it
    return (info.st_ino, info.st_size, info.st_mtime_ns, info.st_ctime_ns)


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def local_fmu(fmu_bytes: bytes, sha256: str) -> Path:
    """The FMU as a local file named by its SHA-256, in :func:`fmu_cache_folder`.

    The file is used only once its content is known to have that SHA-256: hashed before
    its first use in this process (and again whenever it changed since), rewritten
    atomically from ``fmu_bytes`` when it does not match, so a file planted in its place
    never runs.

    Raises
    ------
    FmuCacheError
        The cache folder is not private (:func:`fmu_cache_folder`).
    cosim.errors.CosimError
        ``fmu_bytes`` do not have the SHA-256 ``sha256``.
    """
    checked = _BYTES_CHECKED.get(id(fmu_bytes))
    if checked is None or checked[0] is not fmu_bytes or checked[1] != sha256:
        if hashlib.sha256(fmu_bytes).hexdigest() != sha256:
            raise CosimError(f"the FMU that reached this worker does not match its SHA-256 {sha256}")
        _BYTES_CHECKED.clear()  # one campaign's FMU at a time
        _BYTES_CHECKED[id(fmu_bytes)] = (fmu_bytes, sha256)
    folder = fmu_cache_folder()
    path = folder / f"{sha256}.fmu"
    try:
        info = os.stat(path)
    except FileNotFoundError:
        info = None
    if info is not None and stat.S_ISREG(info.st_mode):
        if _VERIFIED.get(str(path)) == _signature(info):
            return path
        if _file_sha256(path) == sha256:
            _VERIFIED[str(path)] = _signature(info)
            return path
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{sha256}.")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(fmu_bytes)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _VERIFIED[str(path)] = _signature(os.stat(path))
    return path


def _recorded_failure(out_dir: Path) -> dict[str, Any]:
    """The failure as the run recorded it in its metadata.json ({} if none): for an error the
    run raised, its stage and time are the run's own (the runner saw the job end while closing)."""
    try:
        failure = json.loads((out_dir / "metadata.json").read_text(encoding="utf-8")).get("failure")
    except (OSError, ValueError):
        return {}
    return failure if isinstance(failure, dict) else {}


def _failure_record(failure: JobFailure, recorded: Mapping[str, Any] | None = None) -> dict[str, Any]:
    from cosim.run.isolated import describe_failure

    recorded = recorded if failure.kind == "error" and recorded else {}
    return {
        "kind": failure.kind,
        "stage": recorded.get("stage", failure.stage),
        "message": describe_failure(failure),
        "signal": failure.signal,
        "signal_number": failure.signal_number,
        "returncode": failure.returncode,
        "last_time": recorded.get("time", failure.last_time),
        "last_step": failure.last_step,
        "error_type": failure.error_type,
        "log_tail": list(failure.log_tail[-20:]),
    }


def run_sample_task(task: Mapping[str, Any], fmu_bytes: bytes) -> dict[str, Any]:
    """Run one sample on this worker; never raises for what the sample does (see the module docstring)."""
    from cosim.run.isolated import finish_abandoned_run, record_crash_while_freeing, record_stray_processes

    scenario = dict(task["scenario"])
    try:
        fmu = local_fmu(fmu_bytes, task["fmu_sha256"])
    except CosimError as exc:  # the worker's FMU cache is not private: the sample is not run
        return _unrun_record(task, "error", exc)
    scenario["plant"] = {**scenario["plant"], "fmu": str(fmu)}
    work = Path(tempfile.mkdtemp(prefix=f"{SAMPLE_DIR_PREFIX}{os.getpid()}-"))
    out_dir = work / "run"
    begin = time.perf_counter()
    try:
        runner = _runner()
        warm_up_s = 0.0
        if runner.pid is None:  # a new child (the first sample, or the last one killed it)
            warm_up_s = runner.run(WARM_UP_HANDLER, None).wall_time_s
        result = runner.run(
            SAMPLE_HANDLER,
            # --timeseries none: no CSV at all (formatting it was half a lean sample's cost);
            # "failed" must stream it, since a sample's fate is known only at its end
            {
                "scenario": scenario,
                "out_dir": str(out_dir),
                "timeseries": task["timeseries"] != "none",
                "plausibility": task.get("plausibility"),  # checked once for the campaign, or None
            },
            timeout=task.get("timeout"),
            stall_timeout=task.get("stall_timeout"),
        )
        record: dict[str, Any] = {"index": task["index"], "key": task["key"]}
        failure = result.failure
        # a crash while the FMU instance was freed, after the sample's folder was published:
        # the sample stands as it ran, with the crash on its record (as cosim run has it)
        after_free = record_crash_while_freeing(out_dir, failure) if failure is not None else None
        if result.ok or after_free is not None:
            status = result.value["status"] if result.ok else (after_free or {}).get("status")
            record["status"] = "completed" if status == "completed" else "failed"
            record["failure"] = None
            record["timing"] = dict(result.value["timing"]) if result.ok else {}
            summary = result.value["summary"] if result.ok else (after_free or {}).get("summary", {})
            record["summary"] = {name: summary.get(name) for name in (*_metric_names(), "status", "requirements")}
            record["fmu"] = result.value.get("fmu") if result.ok else None
        else:
            assert failure is not None  # a job that did not return has its failure record
            if failure.kind != "error":
                finish_abandoned_run(out_dir, failure)  # the rows up to the crash, metrics of them
            record["status"] = "failed"
            record["failure"] = _failure_record(failure, _recorded_failure(out_dir))
            record["timing"] = {}
        if result.stray_processes:  # what the sample's FMU left running is on its record
            record_stray_processes(out_dir, result.stray_processes)
        record["timing"].update(warm_up_s=warm_up_s, run_s=result.wall_time_s, task_s=time.perf_counter() - begin)
        # a completed lean sample keeps no files: its record (metrics included) is all of it,
        # so a campaign's folder grows by rows, not by a folder per sample (cosim.sweep.store);
        # one whose FMU crashed while freed or left processes keeps its metadata, which says so
        keeps_rows = task["timeseries"] == "all" or (task["timeseries"] == "failed" and record["status"] != "completed")
        noteworthy = after_free is not None or bool(result.stray_processes)
        keeps_notes = keeps_rows or noteworthy or record["status"] != "completed"
        wanted = ["metadata.json", "summary.json"] if keeps_notes else []
        if keeps_rows:
            wanted.append("timeseries.csv")
        record["files"] = {name: (out_dir / name).read_bytes() for name in wanted if (out_dir / name).is_file()}
        return record
    finally:
        shutil.rmtree(work, ignore_errors=True)


# --------------------------------------------------------------------------- on the client


def open_client(*, jobs: int, scheduler: str | None) -> Client:
    """A :class:`distributed.Client`: on a new LocalCluster of ``jobs`` workers, or on ``scheduler``.

    Raises
    ------
    SchedulerError
        ``scheduler`` did not answer within :data:`CONNECT_TIMEOUT_S`.
    """
    import logging

    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerError(
                f"--scheduler {scheduler}: no Dask scheduler answered within "
                f"{CONNECT_TIMEOUT_S:g} s ({type(exc).__name__}: {exc}); start one with "
                "`dask scheduler` and workers with `dask worker ADDRESS`"
            ) from None
    dask.config.set(
        {
            "distributed.worker.daemon": True,
            "distributed.scheduler.allowed-failures": 3,
            "distributed.worker.profile.enabled": False,
            "distributed.admin.system-monitor.gil.enabled": False,
            # Every process of the cluster wakes up on timers while the samples run; on
            # 2 busy cores each wake-up is taken from a sample. Measured with 0.5 s tasks
            # on 2 workers: the client (with the scheduler and the nannies) took 28 ms of
            # CPU per task and each worker 19 ms; 14 and 10 ms with these three. The event
            # loop's tick (a stall watchdog, every 20 ms by default) still sees a stall of
            # its 3 s limit; the system monitor feeds only the dashboard; stealing moves
            # queued tasks between workers, and these tasks are all alike.
            "distributed.admin.tick.interval": "1s",
            "distributed.admin.system-monitor.interval": "2s",
            "distributed.scheduler.work-stealing": False,
            # workers forked from one server process that imported distributed once, not
            # each a new interpreter importing it again (0.8 s of a 2-worker cluster's start)
            "distributed.worker.multiprocessing-method": "forkserver",
        }
    )
    workers_tmpdir = local_workers_tmpdir()
    cluster = LocalCluster(
        # every temporary file of the workers (their scratch space, multiprocessing's pymp-*,
        # the samples' folders, the runners' children's, the FMU cache) in one private folder
        env={"TMPDIR": str(workers_tmpdir)},
        n_workers=jobs,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        # no dashboard, but the scheduler still serves its health routes over HTTP, by
        # default on port 8787 (with a warning, and another port, when that is taken, e.g.
        # by a second sweep): a free port on this machine's loopback instead
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
        silence_logs=logging.ERROR,
        memory_limit=0,
        death_timeout=30,
    )
    _WORKERS_TMPDIRS[id(cluster)] = workers_tmpdir
    return Client(cluster)


#: The private temporary folder of each LocalCluster this process started (by the cluster's id).
_WORKERS_TMPDIRS: dict[int, Path] = {}
#: Name prefix of a local cluster's temporary folder: ``cosim-sweep-tmp-<client pid>-<random>``.
WORKERS_TMPDIR_PREFIX = "cosim-sweep-tmp-"
#: Name prefix of a sample's folder on a worker: ``cosim-sweep-sample-<worker pid>-<random>``.
SAMPLE_DIR_PREFIX = "cosim-sweep-sample-"


def remove_stale_folders(folder: Path, prefix: str) -> list[Path]:
    """Remove the folders ``<prefix><pid>-*`` in ``folder`` whose process is gone (a killed
    worker's or client's), this user's only; return them."""
    removed: list[Path] = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        if not name.startswith(prefix):
            continue
        try:
            pid = int(name[len(prefix) :].split("-", 1)[0])
        except ValueError:
            continue
        path = folder / name
        try:
            if os.lstat(path).st_uid != os.getuid() or not stat.S_ISDIR(os.lstat(path).st_mode):
                continue
            os.kill(pid, 0)
            continue  # alive (or a pid reused since): left alone
        except ProcessLookupError:
            pass
        except OSError:  # another user's process, or the folder went meanwhile
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
    return removed


def local_workers_tmpdir() -> Path:
    """A new private folder (mode 0700) for a local cluster's temporary files, after removing
    those a killed sweep left (:func:`remove_stale_folders`)."""
    base = Path(tempfile.gettempdir())
    remove_stale_folders(base, WORKERS_TMPDIR_PREFIX)
    return Path(tempfile.mkdtemp(prefix=f"{WORKERS_TMPDIR_PREFIX}{os.getpid()}-", dir=base))


def close_runners() -> None:
    """End the sample runners of this process (their child processes) and forget them."""
    with _RUNNERS_LOCK:
        for runner in list(_RUNNERS.values()):
            runner.close()
        _RUNNERS.clear()


def close_client(client: Client) -> None:
    cluster = getattr(client, "cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()
        folder = _WORKERS_TMPDIRS.pop(id(cluster), None)
        if folder is not None:  # its workers are gone: what they left goes too
            shutil.rmtree(folder, ignore_errors=True)


#: The largest number of samples one Dask task runs (see :func:`plan_batches`).
LARGEST_BATCH = 4


def plan_batches(n_tasks: int, workers: int, *, largest: int = LARGEST_BATCH) -> list[int]:
    """The sizes of the Dask tasks that run ``n_tasks`` samples on ``workers`` worker threads.

    Each Dask task costs the cluster about 20 ms of CPU (measured here: the scheduler
    and the client 11-13 ms, the worker 7-8 ms), taken from the samples on a machine
    whose cores they keep busy: a fifth of a core's time at four 0.25 s samples a
    second. A task of four samples pays it once. Sizes shrink as the work left does
    (guided self-scheduling: a task holds at most a quarter of one worker's share of
    what is left, so the last tasks are single samples and no worker waits long for
    the other at the end), and a campaign of fewer than 4 samples per worker runs one
    sample per task, as before.

    Parameters
    ----------
    n_tasks : int
        Samples to run (>= 0).
    workers : int
        Worker threads of the cluster (>= 1).
    largest : int
        The largest size.

    Returns
    -------
    list of int
        Non-increasing sizes, each in [1, largest], summing to ``n_tasks``.
    """
    sizes = []
    remaining = n_tasks
    while remaining > 0:
        size = max(1, min(largest, remaining // (2 * max(1, workers))))
        sizes.append(size)
        remaining -= size
    return sizes


#: The key of a sample's event that names the :func:`run_tasks` call it belongs to.
EVENT_RUN = "cosim-sweep-run"


def run_sample_batch(
    tasks: list[Mapping[str, Any]], fmu_bytes: bytes, channel: tuple[str, str] | None
) -> list[dict[str, Any]]:
    """Run ``tasks`` one after the other on this worker (:func:`run_sample_task`); return their records.

    With a ``channel`` ``(topic, run)``, each record is also sent to the client as soon as
    its sample ends, as a Dask event ``{EVENT_RUN: run, "record": record}`` under
    ``topic`` (through the worker's stream to the scheduler, the way its task results
    go), so the client journals every sample when it finishes, not when the batch does:
    a ``kill -9`` of the client loses the samples still running, not the finished ones
    of a running batch.
    """
    records = []
    for task in tasks:
        record = run_sample_task(task, fmu_bytes)
        if channel is not None:
            from distributed import get_worker

            topic, run = channel
            try:
                get_worker().log_event(topic, {EVENT_RUN: run, "record": record})
            except TypeError:  # not msgpack-able: the client takes it from the batch's result
                pass
        records.append(record)
    return records


def _lost_record(task: Mapping[str, Any], exc: BaseException) -> dict[str, Any]:
    """The failed row of a sample whose task never returned (its workers died)."""
    return _unrun_record(task, "worker-lost", exc)


def _unrun_record(task: Mapping[str, Any], kind: str, exc: BaseException) -> dict[str, Any]:
    """The failed row of a sample that did not run: ``kind`` "worker-lost" (its workers died)
    or "error" (the worker refused to run it, e.g. an FMU cache that is not private)."""
    return {
        "index": task["index"],
        "key": task["key"],
        "status": "failed",
        "timing": {},
        "files": {},
        "failure": {
            "kind": kind,
            "stage": None,
            "message": f"{type(exc).__name__}: {exc}" if kind == "worker-lost" else str(exc),
            "signal": None,
            "signal_number": None,
            "returncode": None,
            "last_time": None,
            "last_step": None,
            "error_type": type(exc).__name__,
            "log_tail": [],
        },
    }


def run_tasks(
    client: Client, tasks: Iterable[Mapping[str, Any]], fmu_bytes: bytes, on_record: Callable[[dict[str, Any]], None]
) -> None:
    """Run every task; call ``on_record`` in this thread once per sample, as each finishes (any order).

    Lean samples (``--timeseries none``: records of about 13 kB) go to the cluster in
    batches (:func:`plan_batches`, :func:`run_sample_batch`), and a batched sample's
    record arrives as its worker's event; a batch that ends with samples whose event
    did not arrive gives them from its result. The events go under the client's own
    topic (``client.id``, where the scheduler also logs what this client does), tagged
    with this call's run id (other events there are ignored): the scheduler keeps the
    last 1000 events of a topic (``distributed.admin.low-level-log-length``; about 13 MB
    of lean records), and clears a client's topic once the client has left (after
    ``distributed.scheduler.events-cleanup-delay``, an hour by default), so a scheduler
    that serves many sweeps does not keep them all. Samples that
    ship a timeseries.csv, which can weigh megabytes and costs a sample far more than
    its Dask task, go one per task, as results only. A batch that is rerun after its worker died runs its finished
    samples again, and their second records are dropped here (one journal line per sample).
    A batch whose workers all died (``KilledWorker``) has its unfinished samples run
    again one per task, so that only a sample that kills workers itself ends as a
    ``worker-lost`` row.
    """
    import queue
    import uuid

    work = [dict(task) for task in tasks]
    if not work:
        return
    fmu_future = client.scatter(fmu_bytes, broadcast=True, hash=True)
    topic, run = str(client.id), uuid.uuid4().hex
    arrivals: queue.SimpleQueue = queue.SimpleQueue()

    def on_event(event: tuple[float, Any]) -> None:
        message = event[1]
        if isinstance(message, dict) and message.get(EVENT_RUN) == run:
            arrivals.put(("sample", message["record"]))

    client.subscribe_topic(topic, on_event)
    pending: dict[Any, list[dict[str, Any]]] = {}

    def submit(batch: list[dict[str, Any]]) -> None:
        first = batch[0]
        future = client.submit(
            run_sample_batch,
            batch,
            fmu_future,
            (topic, run) if len(batch) > 1 else None,  # a single sample's record is its task's result
            key=f"samples-{first['index']}-{first['key']}-{len(batch)}",
            pure=False,
        )
        pending[future] = batch
        future.add_done_callback(lambda done: arrivals.put(("batch", done)))

    workers = sum(client.nthreads().values()) or 1
    largest = LARGEST_BATCH if all(task.get("timeseries", "none") == "none" for task in work) else 1
    start = 0
    for size in plan_batches(len(work), workers, largest=largest):
        submit(work[start : start + size])
        start += size
    recorded: set[str] = set()

    def keep(record: dict[str, Any]) -> None:
        if record["key"] not in recorded:
            recorded.add(record["key"])
            on_record(record)

    try:
        while pending:
            try:
                kind, item = arrivals.get(timeout=1.0)
            except queue.Empty:
                continue
            if kind == "sample":
                keep(item)
                continue
            batch = pending.pop(item, None)
            if batch is None:
                continue
            unrecorded = [task for task in batch if task["key"] not in recorded]
            if unrecorded:
                try:
                    for record in item.result():
                        keep(record)
                except Exception as exc:  # KilledWorker (its workers died), a lost task
                    if len(batch) > 1:
                        for task in unrecorded:
                            submit([task])
                    else:
                        keep(_lost_record(batch[0], exc))
            item.release()
    finally:
        client.unsubscribe_topic(topic)
