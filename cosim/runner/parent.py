"""The parent side of the runner: :class:`Runner` (one child, reused) and :func:`run_jobs` (a pool).

See the package docstring (:mod:`cosim.runner`) for the contract.
"""

from __future__ import annotations

import atexit
import collections
import os
import queue
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
import weakref
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from types import FrameType
from typing import IO, Any, NoReturn, TextIO

from cosim.runner._wire import (
    CHILD_TMPDIR_PREFIX,
    JOB_END_LINE,
    PRELOAD_VARIABLE,
    TAG_VARIABLE,
    LineReader,
    ProgressCell,
    write_message,
)
from cosim.runner.records import JobFailure, JobResult

#: Default stall timeout (s): no progress (a step, a stage change, a note) for this long
#: is a hang. It must exceed the longest silent phase of a healthy job: importing the
#: scientific stack in a fresh child, extracting and instantiating the FMU, the first
#: LMI solve of the controller design (cvxpy) on a cold cache; together up to ~20 s on
#: a loaded 2-core machine (the C libraries are built by the parent first), so 60 s
#: leaves a margin of three while still cutting a real hang within a minute.
STALL_TIMEOUT = 60.0
#: Lines of the child's stdout/stderr (FMU log, warnings, tracebacks) kept for a record.
LOG_TAIL_LINES = 40
_POLL = 0.2  # s between two looks at the progress cell and the clocks

_LIVE: weakref.WeakSet[Runner] = weakref.WeakSet()
#: The child's entry point. Not ``-m cosim.runner.child``: the package ``cosim.runner``
#: imports ``child`` itself, so runpy would run the module a second time and print a
#: RuntimeWarning into every log tail.
_CHILD_MAIN = "import sys; from cosim.runner.child import main; main(sys.argv[1:])"


#: Longest wait (s) for the log reader to reach a finished job's end-of-output line.
_LOG_SETTLE = 5.0


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def end_tagged_processes(tag: str) -> list[dict[str, Any]]:
    """End (SIGKILL) every process whose environment carries ``TAG_VARIABLE=tag``: what a
    child started and left behind, also after the child itself died (its orphans are then
    no one's descendants; the tag they inherited is how they are found). ``[{"pid", "name"}]``."""
    needle = f"{TAG_VARIABLE}={tag}".encode()
    ended = []
    own = os.getpid()
    try:
        entries = os.listdir("/proc")
    except OSError:  # pragma: no cover - not Linux
        return []
    for entry in entries:
        if not entry.isdigit() or int(entry) == own:
            continue
        try:
            with open(f"/proc/{entry}/environ", "rb") as handle:
                if needle not in handle.read().split(b"\0"):
                    continue
            with open(f"/proc/{entry}/comm", encoding="utf-8", errors="replace") as handle:
                name = handle.read().strip()
            os.kill(int(entry), signal.SIGKILL)
        except OSError:  # gone, or another user's
            continue
        ended.append({"pid": int(entry), "name": name})
    return ended


def _child_env() -> dict[str, str]:
    """The parent's environment, with this package's folder first on PYTHONPATH."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join([root, *[p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]])
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


class Runner:
    """One isolated child process that runs jobs one at a time; reused until it dies.

    Parameters
    ----------
    stall_timeout : float
        Default stall timeout (s) of :meth:`run`; :data:`STALL_TIMEOUT` by default.
    timeout : float or None
        Default total timeout (s) of a job; None for none.
    echo_log : text stream or None
        Where to copy what the child prints (e.g. ``sys.stderr``), besides the tail
        kept for the records; None keeps it only.
    python : str
        The interpreter for the child (``sys.executable``).
    preload : sequence of str
        Modules the child imports as soon as it starts, before its first job: with
        :meth:`start` called early, the child's imports overlap what the parent still
        does (``cosim run`` loads the scenario meanwhile).
    environment : mapping, optional
        Changes to the child's environment (the parent's, with this package first on
        ``PYTHONPATH``): a name mapped to None is removed.
    prepare : callable, optional
        Called in this process each time a child has been spawned, before its first
        job is sent: work the jobs need done once that would otherwise make a child
        look hung to the stall watchdog (the project's runs pass
        :func:`cosim.loop.compiled.ensure_kernels_built`). It runs while the child's
        interpreter starts and imports.

    A runner is used from one thread at a time. ``with Runner() as runner:`` ends the
    child on exit; so does :meth:`close`, garbage collection, interpreter exit and
    :func:`shutdown_all`.
    """

    def __init__(
        self,
        *,
        stall_timeout: float = STALL_TIMEOUT,
        timeout: float | None = None,
        echo_log: TextIO | None = None,
        python: str = sys.executable,
        preload: Sequence[str] = (),
        environment: Mapping[str, str | None] | None = None,
        prepare: Callable[[], None] | None = None,
    ) -> None:
        self.preload = tuple(preload)
        self.prepare = prepare
        self.environment = dict(environment or {})
        self.stall_timeout = stall_timeout
        self.timeout = timeout
        self.echo_log = echo_log
        self.python = python
        self._proc: subprocess.Popen | None = None
        self._request_fd: int | None = None
        self._reply_fd: int | None = None
        self._cell: ProgressCell | None = None
        self._lines = LineReader()
        self._log: collections.deque[str] = collections.deque(maxlen=LOG_TAIL_LINES)
        self._log_thread: threading.Thread | None = None
        self._tmpdir: str | None = None  # the child's TMPDIR while one runs
        self._log_lock = threading.Lock()
        self._job_output_ended = threading.Event()
        self._tag: str | None = None  # the current child's TAG_VARIABLE value
        #: processes the last child left behind, ended when it was (see kill)
        self._strays: list[dict[str, Any]] = []
        self.jobs_run = 0
        _LIVE.add(self)

    # ------------------------------------------------------------------ child lifetime

    @property
    def pid(self) -> int | None:
        """The current child's pid (None before the first job or after it died)."""
        return self._proc.pid if self._proc is not None and self._proc.poll() is None else None

    def start(self) -> None:
        """Start the child now if none is running (:meth:`run` starts one when needed)."""
        if self._proc is None or self._proc.poll() is not None:
            if self._proc is not None:
                self.kill()
            self._start()

    def _start(self) -> None:
        request_r, request_w = os.pipe()
        reply_r, reply_w = os.pipe()
        cell = ProgressCell.create()
        assert cell.fd is not None  # the parent's cell keeps its descriptor, for the child to map
        # The child's own temporary folder (TMPDIR): an FMU extracted by a child that
        # crashes or is killed is removed with it, by the parent, in kill.
        self._tmpdir = tempfile.mkdtemp(prefix=CHILD_TMPDIR_PREFIX)
        env = _child_env()
        for name, value in self.environment.items():
            if value is None:
                env.pop(name, None)
            else:
                env[name] = value
        env["TMPDIR"] = self._tmpdir
        env[PRELOAD_VARIABLE] = ",".join(self.preload)
        self._tag = env[TAG_VARIABLE] = f"{os.getpid()}-{uuid.uuid4().hex}"
        try:
            self._proc = subprocess.Popen(
                [self.python, "-c", _CHILD_MAIN, str(request_r), str(reply_w), str(cell.fd)],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                pass_fds=(request_r, reply_w, cell.fd),
                start_new_session=True,  # its own process group: killed as a whole, spared the terminal's SIGINT
                env=env,
                close_fds=True,
            )
        except BaseException:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
            for fd in (request_r, request_w, reply_r, reply_w):
                os.close(fd)
            cell.close()
            raise
        os.close(request_r)
        os.close(reply_w)
        self._request_fd, self._reply_fd, self._cell = request_w, reply_r, cell
        self._lines = LineReader()
        self._log_thread = threading.Thread(
            target=self._pump_log, args=(self._proc.stdout,), daemon=True, name=f"runner-log-{self._proc.pid}"
        )
        self._log_thread.start()
        # After the spawn, so that the child's interpreter starts and imports while this
        # process prepares (the kernels' build key: 0.1-0.3 s), but before any job is sent:
        # a child whose job waited for a build would look hung to the stall watchdog.
        if self.prepare is not None:
            try:
                self.prepare()
            except BaseException:
                self.kill()
                raise

    def _pump_log(self, stream: IO[bytes]) -> None:
        for raw in iter(stream.readline, b""):
            line = raw.decode("utf-8", "replace").rstrip("\n")
            if line == JOB_END_LINE:
                self._job_output_ended.set()
                continue
            with self._log_lock:
                self._log.append(line)
            if self.echo_log is not None:
                try:
                    print(line, file=self.echo_log, flush=True)
                except Exception:  # a closed echo stream must not stop the capture
                    pass
        stream.close()

    def kill(self) -> int | None:
        """Kill the child's process group and every process it left (:func:`end_tagged_processes`,
        kept in ``_strays``); wait for it; release the channels. Its return code."""
        proc, self._proc = self._proc, None
        returncode = None
        self._strays = []
        if proc is not None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            try:
                returncode = proc.wait(timeout=10)
            except subprocess.TimeoutExpired:  # pragma: no cover - SIGKILL cannot be refused
                returncode = None
        if self._tag is not None:
            # after the child is gone: its descendants, re-parented away from it, end too
            self._strays = end_tagged_processes(self._tag)
            self._tag = None
        self._release()
        if self._log_thread is not None:
            self._log_thread.join(timeout=2)
        tmpdir, self._tmpdir = getattr(self, "_tmpdir", None), None
        if tmpdir is not None:
            shutil.rmtree(tmpdir, ignore_errors=True)
        return returncode

    def _release(self) -> None:
        for name in ("_request_fd", "_reply_fd"):
            fd = getattr(self, name)
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
                setattr(self, name, None)
        if self._cell is not None:
            self._cell.close()
            self._cell = None

    def close(self) -> None:
        """End the child (closing its request pipe makes it exit; then its group is killed)."""
        if self._proc is None:
            self._release()
            return
        if self._request_fd is not None:
            try:
                os.close(self._request_fd)
            except OSError:
                pass
            self._request_fd = None
        try:
            self._proc.wait(timeout=2)
        except subprocess.TimeoutExpired:
            pass
        self.kill()

    def __enter__(self) -> Runner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            if self._proc is not None:
                self.kill()
        except Exception:
            pass

    # ------------------------------------------------------------------ one job

    def run(
        self,
        handler: str,
        payload: Any = None,
        *,
        timeout: float | None = None,
        stall_timeout: float | None = None,
        on_progress: Callable[[dict], None] | None = None,
    ) -> JobResult:
        """Run ``handler(payload, context)`` in the child; never raises for what the job does.

        Parameters
        ----------
        handler : str
            ``"package.module:function"``, imported in the child.
        payload : JSON-able
            The job's input.
        timeout, stall_timeout : float, optional
            Total wall time (s) and wall time without progress (s) after which the
            child is killed; the runner's defaults when omitted.
        on_progress : callable, optional
            Called in this thread with each progress message ``{"type": "progress",
            "stage", "k", "t"}`` and each status line ``{"type": "status", "text"}``
            (:meth:`cosim.runner.child.JobContext.status`).

        Returns
        -------
        JobResult
            ``ok`` with the handler's return value, or a :class:`JobFailure`.
        """
        timeout = self.timeout if timeout is None else timeout
        stall = self.stall_timeout if stall_timeout is None else stall_timeout
        start = time.monotonic()
        self.start()
        assert self._proc is not None and self._reply_fd is not None and self._request_fd is not None
        pid = self._proc.pid
        with self._log_lock:
            self._log.clear()
        self._job_output_ended.clear()
        notes: dict[str, Any] = {}
        try:
            write_message(self._request_fd, {"type": "job", "handler": handler, "payload": payload})
        except OSError:
            pass  # the child died already: its end of file is read below
        try:
            return self._wait(start, pid, notes, timeout, stall, on_progress)
        except BaseException as exc:  # KeyboardInterrupt, SystemExit from a signal: end the child, say where it was
            cause = type(exc).__name__
            exc.job_failure = self._kill_and_record(  # type: ignore[attr-defined]
                "interrupted", lambda where: f"interrupted ({cause}){where}", start, pid, notes
            )
            raise

    def _wait(
        self,
        start: float,
        pid: int,
        notes: dict,
        timeout: float | None,
        stall: float,
        on_progress: Callable[[dict], None] | None,
    ) -> JobResult:
        assert self._reply_fd is not None and self._request_fd is not None
        stage, last_beat_seen = "job", None
        last_activity = time.monotonic()
        while True:
            now = time.monotonic()
            waits = [_POLL]
            if timeout is not None:
                waits.append(start + timeout - now)
            waits.append(last_activity + stall - now)
            try:
                ready, _, _ = select.select([self._reply_fd], [], [], max(0.0, min(waits)))
            except InterruptedError:  # pragma: no cover - PEP 475 retries, kept for safety
                ready = []
            messages: list[dict] = []
            eof = False
            if ready:
                data = os.read(self._reply_fd, 65536)
                if data:
                    messages = self._lines.feed(data)
                else:
                    eof = True
            for message in messages:
                kind = message.get("type")
                last_activity = time.monotonic()
                if kind in ("done", "error"):
                    # the job's last log lines may still be in the log pipe: read them first
                    self._job_output_ended.wait(timeout=_LOG_SETTLE)
                if kind == "progress":
                    stage = message.get("stage", stage)
                    if on_progress is not None:
                        on_progress(message)
                elif kind == "status":
                    if on_progress is not None:
                        on_progress(message)
                elif kind == "note":
                    notes.update(message.get("facts") or {})
                elif kind == "done":
                    self.jobs_run += 1
                    return JobResult(
                        ok=True,
                        value=message.get("value"),
                        notes=notes,
                        log_tail=self._tail(),
                        wall_time_s=time.monotonic() - start,
                        pid=pid,
                        stray_processes=_strays_of(message),
                    )
                elif kind == "error":
                    self.jobs_run += 1
                    return self._error_result(message, start, pid, notes)
            if self._lines.corrupted is not None:
                # not the child's message: whatever else it sends cannot be trusted; end it
                why = f"found {self._lines.corrupted} on the runner's channel"
                return self._killed("corrupt", why, start, pid, notes)
            if self._cell is not None:
                beat = self._cell.read()[0]
                if beat != last_beat_seen:
                    if last_beat_seen is not None:
                        last_activity = time.monotonic()
                    last_beat_seen = beat
            if not eof and not ready and self._proc is not None and self._proc.poll() is not None:
                # dead, with nothing left to read: a process it forked may hold the pipe open,
                # so its end of file may never come
                eof = True
            if eof:
                return self._died(start, pid, notes)
            now = time.monotonic()
            if timeout is not None and now - start >= timeout:
                return self._killed("timeout", f"ran past the timeout of {timeout:g} s", start, pid, notes)
            if now - last_activity >= stall:
                return self._killed("hang", f"made no progress for {stall:g} s (stall timeout)", start, pid, notes)

    def _error_result(self, message: dict, start: float, pid: int, notes: dict) -> JobResult:
        """The failed result of a job whose child sent its ``error`` message."""
        failure = JobFailure(
            kind="error",
            message=f"{message.get('error_type')}: {message.get('message')}",
            stage=message.get("stage"),
            error_type=message.get("error_type"),
            error_module=message.get("error_module"),
            exit_code=message.get("exit_code"),
            traceback=message.get("traceback"),
            **self._last_progress(),
            log_tail=self._tail(),
            notes=notes,
            wall_time_s=time.monotonic() - start,
            pid=pid,
            stray_processes=_strays_of(message),
        )
        return JobResult(
            ok=False,
            failure=failure,
            notes=notes,
            log_tail=failure.log_tail,
            wall_time_s=failure.wall_time_s,
            pid=pid,
            stray_processes=failure.stray_processes,
        )

    def _last_progress(self) -> dict[str, Any]:
        if self._cell is None:
            return {}
        _beat, k, t, _stage = self._cell.read()
        if k < 0:
            return {"last_step": None, "last_time": None}
        return {"last_step": k, "last_time": t}

    def _stage_now(self) -> str | None:
        return self._cell.read()[3] if self._cell is not None else None

    def _tail(self) -> tuple[str, ...]:
        if self._log_thread is not None and self._proc is None:
            self._log_thread.join(timeout=2)
        with self._log_lock:
            return tuple(self._log)

    def _died(self, start: float, pid: int, notes: dict) -> JobResult:
        progress, stage = self._last_progress(), self._stage_now()
        assert self._proc is not None
        try:  # it closed its channel because it is dying: let it finish, so its own signal is seen
            self._proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        returncode = self.kill()
        self.jobs_run += 1
        number = -returncode if returncode is not None and returncode < 0 else None
        where = _where(stage, progress.get("last_time"))
        if number is not None:
            what = f"the child process crashed ({_signal_name(number)}){where}"
        else:
            what = f"the child process exited with code {returncode}{where}"
        failure = JobFailure(
            kind="crash",
            message=what,
            stage=stage,
            **progress,
            signal=_signal_name(number) if number is not None else None,
            signal_number=number,
            returncode=returncode,
            log_tail=self._tail(),
            notes=notes,
            wall_time_s=time.monotonic() - start,
            pid=pid,
            stray_processes=tuple(self._strays),
        )
        return JobResult(
            ok=False,
            failure=failure,
            notes=notes,
            log_tail=failure.log_tail,
            wall_time_s=failure.wall_time_s,
            pid=pid,
            stray_processes=failure.stray_processes,
        )

    def _kill_and_record(
        self, kind: str, message: Callable[[str], str], start: float, pid: int, notes: dict
    ) -> JobFailure:
        """Kill the child (SIGKILL) and say where its job was: ``message(where)`` is the line for a user."""
        progress, stage = self._last_progress(), self._stage_now()
        returncode = self.kill()
        return JobFailure(
            kind=kind,
            message=message(_where(stage, progress.get("last_time"))),
            stage=stage,
            **progress,
            signal="SIGKILL",
            signal_number=int(signal.SIGKILL),
            returncode=returncode,
            log_tail=self._tail(),
            notes=notes,
            wall_time_s=time.monotonic() - start,
            pid=pid,
            stray_processes=tuple(self._strays),
        )

    def _killed(self, kind: str, why: str, start: float, pid: int, notes: dict) -> JobResult:
        failure = self._kill_and_record(kind, lambda where: f"the job {why}{where}; killed", start, pid, notes)
        self.jobs_run += 1
        return JobResult(
            ok=False,
            failure=failure,
            notes=notes,
            log_tail=failure.log_tail,
            wall_time_s=failure.wall_time_s,
            pid=pid,
            stray_processes=failure.stray_processes,
        )


def _strays_of(message: Mapping[str, Any]) -> tuple[dict[str, Any], ...]:
    """The ``stray_processes`` a job's last message lists (see :func:`cosim.runner.child.end_descendants`)."""
    strays = message.get("stray_processes")
    return tuple(s for s in strays if isinstance(s, dict)) if isinstance(strays, list) else ()


def _where(stage: str | None, t: float | None) -> str:
    text = f" during {stage}" if stage and stage not in ("idle", "job") else ""
    if t is not None:
        text += f" at t = {t!r} s"
    return text


def shutdown_all() -> None:
    """Kill the child of every live :class:`Runner` (atexit and signal handlers call it)."""
    for runner in list(_LIVE):
        try:
            runner.kill()
        except Exception:
            pass


atexit.register(shutdown_all)


class _Terminated(SystemExit):
    pass


def install_signal_handlers() -> None:
    """Make SIGTERM (and SIGHUP) raise SystemExit(128 + signum) in the main thread.

    SIGINT already raises KeyboardInterrupt. Either unwinds the caller's ``with
    Runner()`` / ``finally`` blocks, so children are killed and staging folders
    removed; :func:`shutdown_all` runs at exit for whatever is left.
    """
    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum: int, frame: FrameType | None) -> NoReturn:
        raise _Terminated(128 + signum)

    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, handler)


def run_jobs(
    jobs: Iterable[tuple[str, Any]],
    *,
    workers: int,
    timeout: float | None = None,
    stall_timeout: float = STALL_TIMEOUT,
    echo_log: TextIO | None = None,
    prepare: Callable[[], None] | None = None,
) -> Iterator[tuple[int, JobResult]]:
    """Run ``(handler, payload)`` jobs on ``workers`` runners; yield ``(index, JobResult)`` as each ends.

    Each worker thread owns one :class:`Runner`, so a crash costs only that job (its
    child is replaced for the next one) and never a neighbour's. Leaving the
    iteration early (an exception, a signal) kills every child. ``prepare``: as
    :class:`Runner`'s.
    """
    todo: queue.Queue = queue.Queue()
    jobs = list(jobs)
    for index, job in enumerate(jobs):
        todo.put((index, job))
    done: queue.Queue = queue.Queue()
    runners = [
        Runner(stall_timeout=stall_timeout, timeout=timeout, echo_log=echo_log, prepare=prepare)
        for _ in range(max(1, min(workers, len(jobs))))
    ]
    stop = threading.Event()

    def work(runner: Runner) -> None:
        while not stop.is_set():
            try:
                index, (handler, payload) = todo.get_nowait()
            except queue.Empty:
                return
            try:
                result = runner.run(handler, payload)
            except BaseException as exc:  # a runner bug still yields a row
                result = JobResult(ok=False, failure=JobFailure(kind="error", message=f"runner: {exc!r}"))
            done.put((index, result))

    threads = [threading.Thread(target=work, args=(r,), daemon=True) for r in runners]
    for thread in threads:
        thread.start()
    try:
        for _ in range(len(jobs)):
            while True:
                try:
                    yield done.get(timeout=0.5)
                    break
                except queue.Empty:
                    if not any(t.is_alive() for t in threads) and done.empty():
                        return
    finally:
        stop.set()
        for runner in runners:
            runner.kill()
        for thread in threads:
            thread.join(timeout=5)
