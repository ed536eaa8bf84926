"""Figures rendered to their files' bytes, on both cores: a forked helper draws part of them.

A run's five figures cost seconds of matplotlib's tick and text layout, one figure
at a time. :func:`render_figures` draws them in two processes: it forks a helper
that draws a share of the figures (chosen by their weights so that both processes
end at about the same time) and hands their bytes back through a pipe, while this
process draws the others. Every figure is drawn by one process from the same data
and the same code (:func:`render_figure`), so the bytes are those of a drawing in
this process, whichever process drew it.

The helper only draws: it never touches the FMU, the runner's pipes or its progress
cell, nor writes any file; it ends with ``os._exit`` (no ``atexit`` handler, no
finaliser of the parent's objects: they are frozen out of its garbage collector),
and on Linux it dies with this process (``PR_SET_PDEATHSIG``). Whatever goes wrong
with it (no ``fork``, a fork that fails, a helper that exits non-zero, is killed,
hangs past its timeout or sends something unreadable), its figures are drawn here
instead: the same bytes, later. An exception in this process (Ctrl-C included) kills
and reaps the helper before it propagates.

The helper is used where forking is safe and useful: ``os.fork`` exists and the
platform is not macOS (whose system libraries are not fork-safe; CPython's
``multiprocessing`` spawns there), the caller is the main thread (in a thread pool,
such as a dask worker's, another thread may hold a lock the fork would copy held),
this process may use two cores or more, and :envvar:`COSIM_FIGURE_PROCESSES` is not
``1`` (set it to ``1`` to draw every figure in this process).
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import os
import pickle
import select
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NoReturn

from cosim.errors import CosimError
from cosim.report.plot import FIGURE_FORMATS, figure_bytes

#: Environment variable: ``1`` draws every figure in this process (no helper).
PROCESSES_ENV = "COSIM_FIGURE_PROCESSES"

#: The least time (s) a helper gets, after this process drew its own share, before it
#: is killed and its figures drawn here (it gets twice that share's time if more). Short
#: next to the isolated runner's stall timeout (60 s without a heartbeat is a hang, and
#: the figures send none): a hung helper costs a run seconds, never the run.
MIN_HELPER_TIMEOUT_S = 10.0
#: The helper's timeout in multiples of the time this process took for its own share.
HELPER_TIMEOUT_FACTOR = 2.0

#: One rendering of a figure: (format, dpi).
Render = tuple[str, float]


@dataclasses.dataclass(frozen=True)
class FigureJob:
    """A figure to draw: ``draw()`` returns a new matplotlib ``Figure``; ``weight`` is its
    cost relative to the other jobs (e.g. its number of panels), to share them out."""

    draw: Callable[[], Any]
    weight: float = 1.0


@dataclasses.dataclass(frozen=True)
class RenderedFigure:
    """A figure rendered to bytes: ``files[(format, dpi)]``.

    ``helper`` is True when the forked helper drew it; ``helper_failure`` says why a
    figure meant for the helper was drawn in this process (None otherwise).
    """

    files: Mapping[Render, bytes]
    helper: bool = False
    helper_failure: str | None = None

    def data(self, fmt: str, dpi: float) -> bytes:
        """The bytes of the rendering in ``fmt`` at ``dpi``; CosimError if it was not rendered."""
        try:
            return self.files[(fmt, float(dpi))]
        except KeyError:
            done = ", ".join(f"{f} at {d:g} dpi" for f, d in self.files) or "none"
            raise CosimError(f"figure not rendered as {fmt} at {dpi:g} dpi (rendered: {done})") from None


def render_figure(job: FigureJob, renders: Sequence[Render]) -> dict[Render, bytes]:
    """Draw ``job``'s figure once and render it to each (format, dpi) of ``renders``
    (:func:`cosim.report.plot.figure_bytes`: laid out once, the same bytes in any order)."""
    fig = job.draw()
    return {(fmt, dpi): figure_bytes(fig, fmt, dpi=dpi) for fmt, dpi in renders}


#: The matplotlib backend module that writes each format.
_BACKEND_OF_FORMAT = {"png": "agg", "pdf": "pdf", "svg": "svg"}


def _import_backends(renders: Sequence[Render]) -> None:
    """Import what drawing and rendering need (the Agg backend lays out every format)."""
    import importlib

    importlib.import_module("matplotlib.figure")
    for backend in sorted({"agg"} | {_BACKEND_OF_FORMAT[fmt] for fmt, _ in renders}):
        importlib.import_module(f"matplotlib.backends.backend_{backend}")


def _checked_renders(renders: Sequence[tuple[str, float]]) -> tuple[Render, ...]:
    out = []
    for fmt, dpi in renders:
        if fmt not in FIGURE_FORMATS:
            raise CosimError(f"unknown figure format {fmt!r}; expected one of {', '.join(FIGURE_FORMATS)}")
        out.append((fmt, float(dpi)))
    return tuple(dict.fromkeys(out))


def helper_processes() -> int:
    """How many processes :func:`render_figures` draws in by default: 2 where a helper is
    safe and useful (module docstring), else 1."""
    setting = os.environ.get(PROCESSES_ENV, "").strip()
    if setting == "1":
        return 1
    if setting not in ("", "2"):
        raise CosimError(f"environment variable {PROCESSES_ENV}={setting!r}: expected 1 or 2")
    if not hasattr(os, "fork") or sys.platform == "darwin":
        return 1
    if threading.current_thread() is not threading.main_thread():
        return 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return 2 if cores >= 2 else 1


def split_by_weight(weights: Sequence[float]) -> tuple[list[int], list[int]]:
    """Two shares of job indices with about equal total weight (heaviest first, each to the
    lighter share); returns (helper's share, this process' share), the helper's the lighter
    (a forked process starts by copying the pages it writes: measured, about 0.3 s more
    for the same figures)."""
    shares: tuple[list[int], list[int]] = ([], [])
    totals = [0.0, 0.0]
    for index in sorted(range(len(weights)), key=lambda i: -weights[i]):
        lighter = 0 if totals[0] <= totals[1] else 1
        shares[lighter].append(index)
        totals[lighter] += weights[index]
    lighter = 0 if totals[0] <= totals[1] else 1
    return sorted(shares[lighter]), sorted(shares[1 - lighter])


class _Helper:
    """This process' side of a forked helper drawing ``share``."""

    def __init__(self, pid: int, fd: int, share: Sequence[int]) -> None:
        self.pid, self.fd, self.share = pid, fd, list(share)
        self.failure: str | None = None

    def collect(self, timeout: float, renders: Sequence[Render]) -> dict[int, dict[Render, bytes]] | None:
        """The helper's renderings by job index, or None (``failure`` says why)."""
        deadline = time.monotonic() + timeout
        chunks = []
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.failure = f"no answer within {timeout:.0f} s"
                return None
            ready, _, _ = select.select([self.fd], [], [], remaining)
            if not ready:
                continue
            chunk = os.read(self.fd, 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
        status = self._wait(deadline)
        if status is None:
            self.failure = f"did not exit within {timeout:.0f} s"
            return None
        if status != 0:
            self.failure = f"exited with code {status}" if status > 0 else f"killed by signal {-status}"
            return None
        try:
            answer = pickle.loads(b"".join(chunks))
            files = {int(i): {r: bytes(answer[i][r]) for r in renders} for i in self.share}
        except Exception as exc:  # a torn or malformed answer: draw its figures here
            self.failure = f"unreadable answer ({type(exc).__name__}: {exc})"
            return None
        return files

    def _wait(self, deadline: float) -> int | None:
        while True:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.pid = 0
                return os.waitstatus_to_exitcode(status)
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.005)

    def close(self) -> None:
        """Kill the helper if it is still there and reap it; close the pipe."""
        if self.pid:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)
            with contextlib.suppress(ChildProcessError):
                os.waitpid(self.pid, 0)
            self.pid = 0
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


def _die_with_parent(parent: int) -> None:
    """Linux: SIGKILL this helper when the process that forked it dies (a watchdog's kill)."""
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # the parent died before the line above took effect
        os._exit(1)


def _helper_main(
    jobs: Sequence[FigureJob], share: Sequence[int], renders: Sequence[Render], fd: int, parent: int
) -> NoReturn:
    code = 1
    try:
        _die_with_parent(parent)
        answer = {i: render_figure(jobs[i], renders) for i in share}
        with os.fdopen(fd, "wb") as pipe:
            pipe.write(pickle.dumps(answer, protocol=pickle.HIGHEST_PROTOCOL))
        code = 0
    except BaseException:  # anything, Ctrl-C included: the parent draws these figures itself
        code = 1
    finally:
        os._exit(code)


def _start_helper(jobs: Sequence[FigureJob], share: Sequence[int], renders: Sequence[Render]) -> _Helper | None:
    """Fork a helper drawing ``share``; None if the fork fails."""
    for stream in (sys.stdout, sys.stderr):  # else the helper could write the parent's buffered text again
        with contextlib.suppress(Exception):
            stream.flush()
    read_fd, write_fd = os.pipe()
    parent = os.getpid()
    gc.freeze()  # the parent's objects stay out of the helper's collections (no finaliser of theirs runs there)
    try:
        with warnings.catch_warnings():
            # Python >= 3.12 warns about fork() in a process with threads (the runner's lifeline reader):
            # the helper only runs the drawing code below, which needs none of their locks
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
    except OSError:
        gc.unfreeze()
        os.close(read_fd)
        os.close(write_fd)
        return None
    if pid == 0:  # the helper: never returns
        os.close(read_fd)
        _helper_main(jobs, share, renders, write_fd, parent)
    gc.unfreeze()
    os.close(write_fd)
    return _Helper(pid, read_fd, share)


def render_figures(
    jobs: Sequence[FigureJob],
    renders: Sequence[tuple[str, float]],
    *,
    processes: int | None = None,
    helper_timeout: float | None = None,
) -> list[RenderedFigure]:
    """Draw each job's figure and render it to each (format, dpi) of ``renders``.

    Parameters
    ----------
    jobs : sequence of FigureJob
        The figures, each drawn once, in one process.
    renders : sequence of (format, dpi)
        The renderings of every figure (formats of :data:`cosim.report.plot.FIGURE_FORMATS`).
    processes : int, optional
        2: a forked helper draws about half of the jobs (by weight) while this process
        draws the others; 1: every job here. By default :func:`helper_processes`.
    helper_timeout : float, optional
        Seconds the helper may still take once this process has drawn its own share;
        then it is killed and its figures drawn here. By default the larger of
        :data:`MIN_HELPER_TIMEOUT_S` and :data:`HELPER_TIMEOUT_FACTOR` times this
        process' own share's time.

    Returns
    -------
    list of RenderedFigure
        In the order of ``jobs``; the bytes do not depend on which process drew what.
    """
    wanted = _checked_renders(renders)
    processes = helper_processes() if processes is None else processes
    if processes not in (1, 2):
        raise CosimError(f"render_figures: processes={processes!r}, expected 1 or 2")
    helper = None
    if processes == 2 and len(jobs) >= 2:
        _import_backends(wanted)  # once, here, rather than in both processes
        helper_share, own_share = split_by_weight([job.weight for job in jobs])
        helper = _start_helper(jobs, helper_share, wanted) if helper_share else None
    if helper is None:
        own_share = list(range(len(jobs)))
    done: dict[int, RenderedFigure] = {}
    try:
        started = time.perf_counter()
        for i in own_share:
            done[i] = RenderedFigure(render_figure(jobs[i], wanted))
        if helper is not None:
            own_time = time.perf_counter() - started
            timeout = max(MIN_HELPER_TIMEOUT_S, HELPER_TIMEOUT_FACTOR * own_time)
            timeout = timeout if helper_timeout is None else helper_timeout
            answer = helper.collect(timeout, wanted)
            if answer is not None:
                done.update({i: RenderedFigure(files, helper=True) for i, files in answer.items()})
    finally:
        if helper is not None:
            helper.close()
    failure = helper.failure if helper is not None else None
    for i in range(len(jobs)):
        if i not in done:  # the helper's share, after it failed: the same bytes, drawn here
            done[i] = RenderedFigure(render_figure(jobs[i], wanted), helper_failure=f"figure helper {failure}")
    return [done[i] for i in range(len(jobs))]
