"""The runner's child process: ``python -m cosim.runner.child REQUEST_FD REPLY_FD CELL_FD``.

It reads job requests (JSON lines) on ``REQUEST_FD`` and answers on ``REPLY_FD``;
stdin is ``/dev/null`` and stdout/stderr go to the parent's log capture, never to
the message channel. A reader thread owns ``REQUEST_FD``: when it reads end of file
(the parent closed the pipe or died, even by ``kill -9``) the child exits at once,
whatever the job is doing, so a child never outlives its parent.

A handler is ``handler(payload, context) -> JSON-able value``, named as
``"package.module:function"``; see :class:`JobContext` for what it may report.
"""

from __future__ import annotations

import ctypes
import functools
import importlib
import os
import queue
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from cosim.results.whole_writes import wait_for_writes
from cosim.runner._wire import (
    CHILD_TMPDIR_PREFIX,
    JOB_END_LINE,
    PRELOAD_VARIABLE,
    STAGES,
    LineReader,
    ProgressCell,
    write_message,
)

if TYPE_CHECKING:
    import numpy as np

    from cosim.loop.events import RunInfo, RunOutcome

#: Default wall time (s) between two progress messages of one job.
HEARTBEAT_INTERVAL = 0.2


def resolve_handler(name: str) -> Callable[[Any, JobContext], Any]:
    """The function ``"module:function"`` names (ValueError if the name has no ``:``)."""
    module_name, sep, attribute = name.partition(":")
    if not sep or not module_name or not attribute:
        raise ValueError(f"job handler {name!r}: expected 'package.module:function'")
    target: Any = importlib.import_module(module_name)
    for part in attribute.split("."):
        target = getattr(target, part)
    return target


class JobContext:
    """What a handler running in the child can tell the parent.

    - :meth:`stage` names the phase the job is in (``"setup"``, ``"simulation"``, ...);
      each call is also a heartbeat, so long set-up phases that call it stay alive.
    - :meth:`progress` reports step ``k`` at simulated time ``t``: written to the
      shared progress cell every call, sent as a message at most every
      ``heartbeat_interval`` seconds of wall time.
    - :meth:`note` sends facts the parent keeps for the job's record (any JSON values).
    - :meth:`status` sends a status line for the parent to show (:mod:`cosim.status`).
    - :meth:`observer` is a :class:`cosim.loop.events.Observer` doing :meth:`progress`
      for a master run.
    """

    def __init__(self, reply_fd: int, cell: ProgressCell | None, *, heartbeat_interval: float) -> None:
        self._fd = reply_fd
        self._cell = cell
        self._interval = heartbeat_interval
        self._next_message = 0.0
        self._beat = 0
        self._k = -1
        self._t = float("nan")
        self.current_stage = "job"
        self._stage_code = STAGES.index("job")
        #: The stage a run failed in (its observer's on_finish); an error the job raises
        #: after closing and writing is recorded at that stage, not at "closing".
        self.failure_stage: str | None = None

    def _send(self, message: dict[str, Any]) -> None:
        write_message(self._fd, message)

    def stage(self, name: str) -> None:
        self.current_stage = name
        self._stage_code = STAGES.index(name) if name in STAGES else len(STAGES)
        self._beat += 1
        if self._cell is not None:
            self._cell.write(self._beat, self._k, self._t, self._stage_code)
        self._send({"type": "progress", "stage": name, "k": self._k, "t": self._t})

    def progress(self, k: int, t: float) -> None:
        self._beat += 1
        self._k, self._t = k, t
        if self._cell is not None:
            self._cell.write(self._beat, k, t, self._stage_code)
        now = time.monotonic()
        if now >= self._next_message:
            self._next_message = now + self._interval
            self._send({"type": "progress", "stage": self.current_stage, "k": k, "t": t})

    def kernel_progress(self) -> tuple[np.ndarray, np.ndarray, int] | None:
        """``(ints, floats, stage_code)`` for a compiled loop that writes the progress cell
        itself, row by row (see :meth:`ProgressCell.views`), or None without a cell; the
        loop's beats continue this context's count."""
        if self._cell is None:
            return None
        ints, floats = self._cell.views()
        return ints, floats, STAGES.index("simulation")

    @property
    def cell(self) -> ProgressCell | None:
        """The shared progress cell (None without one), for a compiled loop to write."""
        return self._cell

    def adopt_cell_beat(self) -> None:
        """Continue the beat count from the cell (after a compiled loop wrote it)."""
        if self._cell is not None:
            self._beat = max(self._beat, self._cell.read()[0])

    def note(self, **facts: Any) -> None:
        self._send({"type": "note", "facts": facts})

    def status(self, text: str) -> None:
        """A status line (``"drawing the figures ..."``) for the parent's ``on_progress``."""
        self._send({"type": "status", "text": text})

    def observer(self) -> ProgressObserver:
        return ProgressObserver(self)


class ProgressObserver:
    """A master observer reporting each row to a :class:`JobContext`.

    Stage ``"initialisation"`` from ``on_start`` until row 1 exists (the plant's first
    ``do_step`` returned), then ``"simulation"``: a crash at stage "simulation" with
    last row k at t happened in ``do_step(t, h)`` or in the controller at t + h.
    """

    def __init__(self, context: JobContext) -> None:
        self._context = context

    def on_start(self, info: RunInfo) -> None:
        self._context.stage("initialisation")

    def on_step(self, k: int, row: Sequence[float]) -> None:
        if k == 0:
            self._context.progress(k, row[0])
            self._context.stage("simulation")
            return
        self._context.progress(k, row[0])

    def kernel_progress(self) -> tuple[np.ndarray, np.ndarray, int] | None:
        """The progress cell for the compiled loop to write each row into (or None); see
        :meth:`JobContext.kernel_progress`."""
        return self._context.kernel_progress()

    def on_rows(self, k0: int, block: np.ndarray) -> None:
        """A block of rows (the compiled loop): its first and last rows count as steps."""
        self._context.adopt_cell_beat()
        self.on_step(k0, (float(block[0][0]),))
        if len(block) > 1:
            self.on_step(k0 + len(block) - 1, (float(block[-1][0]),))

    def on_finish(self, outcome: RunOutcome) -> None:
        if getattr(outcome, "stage", None):  # a failed run: where it failed, for the error record
            self._context.failure_stage = outcome.stage
        self._context.stage("closing")  # the master is done: the plant is closed, then files written


# --------------------------------------------------------------------------- what the job leaves behind

#: prctl(2) option: orphaned descendants are re-parented to this process, not to init.
_PR_SET_CHILD_SUBREAPER = 36


def become_subreaper() -> bool:
    """Make this process the reaper of its orphaned descendants (Linux ``PR_SET_CHILD_SUBREAPER``):
    a process an FMU starts and detaches (fork, ``setsid``, fork again) stays this process's
    descendant, where :func:`end_descendants` finds it. False where the kernel refuses."""
    try:
        on, unused = ctypes.c_ulong(1), ctypes.c_ulong(0)
        return _c_library().prctl(_PR_SET_CHILD_SUBREAPER, on, unused, unused, unused) == 0
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        return False


def _children(pid: int) -> list[int]:
    """The children of ``pid`` (every thread's), from ``/proc/PID/task/*/children``."""
    found: list[int] = []
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return found
    for task in tasks:
        try:
            with open(f"/proc/{pid}/task/{task}/children", encoding="ascii") as handle:
                found.extend(int(word) for word in handle.read().split())
        except (OSError, ValueError):
            continue
    return found


def _descendants() -> list[int]:
    pids, todo = [], _children(os.getpid())
    while todo:
        pid = todo.pop()
        if pid not in pids:
            pids.append(pid)
            todo.extend(_children(pid))
    return pids


def _process_name(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/comm", encoding="utf-8", errors="replace") as handle:
            return handle.read().strip()
    except OSError:
        return "?"


def end_descendants() -> list[dict[str, Any]]:
    """End (SIGKILL) every descendant of this process and reap them; say which they were.

    Called after each job: a job leaves no process, so what is there was started by its
    code (an FMU that forked), whatever session or process group it put itself in (this
    process is their subreaper, :func:`become_subreaper`). Returns ``[{"pid", "name"}]``.
    """
    import signal

    ended: list[dict[str, Any]] = []
    seen: set[int] = set()
    for _ in range(20):  # a descendant may fork while it is being ended: look again
        pids = [pid for pid in _descendants() if pid not in seen or _alive(pid)]
        if not pids:
            break
        for pid in pids:
            if pid not in seen:
                seen.add(pid)
                ended.append({"pid": pid, "name": _process_name(pid)})
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        _reap(timeout=1.0)
    return ended


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _reap(*, timeout: float) -> None:
    """Collect the exit status of every child that has ended (zombies), waiting up to ``timeout``
    for those just killed; an orphan re-parented here is this process's child to reap."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:  # no child left
            return
        if pid == 0:  # some remain, none has ended yet
            if time.monotonic() >= deadline:
                return
            time.sleep(0.005)


def high_descriptor(fd: int) -> int:
    """``fd`` moved to a high number (close-on-exec), the low one closed: a library that writes
    to "its" descriptor 3 or 4 by mistake does not hit the runner's channel."""
    import fcntl
    import resource

    soft = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
    floor = max(10, min(soft if soft > 0 else 1024, 1024) - 64)
    try:
        moved = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, floor)
    except OSError:
        return fd
    os.close(fd)
    return moved


def _remove_own_tmpdir() -> None:
    import shutil

    tmpdir = os.environ.get("TMPDIR", "")
    if os.path.basename(tmpdir).startswith(CHILD_TMPDIR_PREFIX):
        shutil.rmtree(tmpdir, ignore_errors=True)


def _reader(fd: int, requests: queue.Queue[dict]) -> None:
    lines = LineReader()
    while True:
        try:
            data = os.read(fd, 65536)
        except OSError:
            data = b""
        if not data:
            # The parent is gone or closed the channel: stop now, even mid-job (once a
            # block being written is whole: cosim.results.whole_writes), and take the temporary
            # folder the parent made for this child along (a parent killed by SIGKILL
            # cannot remove it; else it does so itself, and this finds nothing).
            wait_for_writes(timeout=10.0)
            end_descendants()  # what the job started goes with it
            _remove_own_tmpdir()
            os._exit(0)
        for message in lines.feed(data):
            requests.put(message)


def _end_of_job_output() -> None:
    """Flush what the job printed (Python's streams and C's stdio, an FMU's printf) and mark its end."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or broken stream: nothing left to flush
            pass
    try:
        _c_library().fflush(None)
    except (OSError, AttributeError):  # pragma: no cover - no C library to flush
        pass
    os.write(1, (JOB_END_LINE + "\n").encode())


@functools.cache
def _c_library() -> ctypes.CDLL:
    """The process's C library, loaded once (a ctypes.CDLL costs half a millisecond to make)."""
    return ctypes.CDLL(None)


def _preload(modules: str, reply_fd: int) -> None:
    """Import the modules a runner was started with (:class:`cosim.runner.Runner`'s
    ``preload``), while the parent still prepares the first job. A module that fails to
    import is left to the job, which reports it as its own error. Each import is
    announced first: a message is activity for the parent's stall watchdog."""
    for name in filter(None, (part.strip() for part in modules.split(","))):
        write_message(reply_fd, {"type": "preload", "module": name})
        try:
            importlib.import_module(name)
        except Exception:
            pass


def serve(request_fd: int, reply_fd: int, cell_fd: int | None) -> None:
    """The child's loop: one job at a time, forever (until the request pipe closes).

    The channels are kept out of an FMU's reach: the pipes at high descriptor numbers
    (:func:`high_descriptor`), the progress cell mapped with its descriptor closed. The
    child is the subreaper of what its jobs start, and ends it after each job
    (:func:`end_descendants`), naming it in the job's last message (``stray_processes``).
    """
    request_fd, reply_fd = high_descriptor(request_fd), high_descriptor(reply_fd)
    cell = ProgressCell(cell_fd, detach=True) if cell_fd is not None else None
    become_subreaper()
    requests: queue.Queue[dict] = queue.Queue()
    threading.Thread(target=_reader, args=(request_fd, requests), daemon=True, name="runner-lifeline").start()
    write_message(reply_fd, {"type": "ready", "pid": os.getpid()})
    _preload(os.environ.pop(PRELOAD_VARIABLE, ""), reply_fd)
    while True:
        request = requests.get()
        if request.get("type") != "job":
            continue
        context = JobContext(
            reply_fd, cell, heartbeat_interval=float(request.get("heartbeat_interval", HEARTBEAT_INTERVAL))
        )
        context.stage("job")
        try:
            handler = resolve_handler(request["handler"])
            value = handler(request.get("payload"), context)
        except BaseException as exc:
            if isinstance(exc, SystemExit) and request.get("exit_on_system_exit", False):
                raise
            strays = end_descendants()
            _end_of_job_output()
            write_message(
                reply_fd,
                {
                    "type": "error",
                    "error_type": type(exc).__name__,
                    "error_module": type(exc).__module__,
                    "message": str(exc),
                    "exit_code": getattr(exc, "exit_code", None),
                    "stage": context.failure_stage or context.current_stage,
                    "traceback": traceback.format_exc(limit=20),
                    "stray_processes": strays,
                },
            )
        else:
            strays = end_descendants()
            _end_of_job_output()
            write_message(reply_fd, {"type": "done", "value": value, "stray_processes": strays})
        if cell is not None:
            cell.write(0, -1, float("nan"), 0)


def main(argv: list[str]) -> None:
    if len(argv) != 3:
        raise SystemExit("usage: python -m cosim.runner.child REQUEST_FD REPLY_FD CELL_FD (-1 for none)")
    cell_fd = int(argv[2])
    serve(int(argv[0]), int(argv[1]), None if cell_fd < 0 else cell_fd)


if __name__ == "__main__":
    main(sys.argv[1:])
