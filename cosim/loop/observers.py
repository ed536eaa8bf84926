"""Observers of a run: a recorder of every row and a progress bar for long runs.

Both implement :class:`cosim.loop.events.Observer` (``on_start``, ``on_step``,
``on_finish``); ``on_step`` is on the master's hot path and costs O(1) here.
"""

from __future__ import annotations

import operator
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, TextIO

import numpy as np

from cosim.loop.events import RunInfo, RunOutcome


class Recorder:
    """Records every row into a preallocated float64 array.

    After (or during) a run, :meth:`result` gives a numpy structured array with one
    float64 field per column (``time`` first) and one record per recorded row. A run
    that fails midway keeps the rows recorded before the failure.

    Parameters
    ----------
    columns : sequence of str, optional, keyword-only
        Keep only these of the run's columns (in this order), e.g. the metrics' own
        for a run that writes no time series and no figures (a lean sweep sample):
        4 columns held instead of 30, so the metrics read 2 MB rather than gather
        from 14 MB. Default: every column. A name the run does not have is an error
        at ``on_start``.
    """

    def __init__(self, *, columns: Sequence[str] | None = None) -> None:
        self.info: RunInfo | None = None
        self.outcome: RunOutcome | None = None
        self._data = np.empty((0, 0))
        self._n = 0
        self._wanted = tuple(columns) if columns is not None else None
        self._index: list[int] | None = None
        self._pick: Callable[[Any], Any] | None = None

    @property
    def columns(self) -> tuple[str, ...]:
        """The recorded columns (empty before ``on_start``)."""
        if self.info is None:
            return ()
        return self._wanted if self._wanted is not None else tuple(self.info.columns)

    @property
    def run_columns(self) -> tuple[str, ...]:
        """All of the run's columns, recorded or not (empty before ``on_start``)."""
        return tuple(self.info.columns) if self.info is not None else ()

    def on_start(self, info: RunInfo) -> None:
        self.info = info
        self._index = self._pick = None
        if self._wanted is not None:
            missing = [name for name in self._wanted if name not in info.columns]
            if missing:
                raise ValueError(f"Recorder(columns=...): the run has no column {', '.join(missing)}")
            self._index = [list(info.columns).index(name) for name in self._wanted]
            self._pick = operator.itemgetter(*self._index)  # one column: a scalar, broadcast into its row
        # not filled: only rows already recorded are ever read (result() takes the first n)
        self._data = np.empty((info.n_rows, len(self.columns)))
        self._n = 0
        self.outcome = None

    def on_step(self, k: int, row: Sequence[float]) -> None:
        self._data[k] = row if self._pick is None else self._pick(row)
        self._n = k + 1

    def on_rows(self, k0: int, block: np.ndarray) -> None:
        """Rows k0 .. k0 + len(block) - 1 at once (the compiled loop's form of on_step)."""
        if self._index is None:
            self._data[k0 : k0 + len(block)] = block
        else:
            np.take(block, self._index, axis=1, out=self._data[k0 : k0 + len(block)])
        self._n = k0 + len(block)

    def on_finish(self, outcome: RunOutcome) -> None:
        self.outcome = outcome

    @property
    def n_rows(self) -> int:
        """Rows recorded so far."""
        return self._n

    def result(self) -> np.ndarray:
        """The rows recorded so far as a structured array, fields named as the columns.

        A read-only view of the recorder's own rows, not a copy (a copy of 60 001 rows
        of 30 columns was a tenth of a sweep sample's cost outside the stepping): rows
        once recorded never change, and the next :meth:`on_start` records into new
        memory, so the view stays what it was. ``.copy()`` it to change it.
        """
        dtype = np.dtype([(name, np.float64) for name in self.columns])
        if self._n == 0:
            return np.zeros(0, dtype=dtype)
        rows = self._data[: self._n].view(dtype).reshape(self._n)
        rows.flags.writeable = False
        return rows


class ProgressBar:
    """A one-line progress bar on a terminal; silent when the stream is not a TTY.

    Parameters
    ----------
    stream : text stream, optional
        Where to draw; ``sys.stderr`` when omitted.
    enabled : bool, optional
        Force on or off; by default on exactly when ``stream.isatty()``.
    min_interval : float
        Minimum wall time (s) between redraws.
    width : int
        Width of the bar in characters.
    eta_after_fraction, eta_after_seconds : float
        The ETA is shown (else ``--``) once this fraction of the rows is done or this
        much wall time (s) has passed since the first row, whichever comes first.
    clock : callable, optional
        Wall clock in seconds (default :func:`time.perf_counter`); for tests.

    Notes
    -----
    The ETA extrapolates the rate measured from the first row on: the master's own
    set-up after ``on_start`` (reference trajectory, plant initialisation, a JIT
    compiling the controller's first step) is not progress and would otherwise make
    the first estimates absurd (thousands of seconds for a run of a few).
    """

    def __init__(
        self,
        *,
        stream: TextIO | None = None,
        enabled: bool | None = None,
        min_interval: float = 0.2,
        width: int = 30,
        eta_after_fraction: float = 0.03,
        eta_after_seconds: float = 0.5,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if not 0.0 <= eta_after_fraction <= 1.0:
            raise ValueError(f"eta_after_fraction = {eta_after_fraction!r}: expected a number in [0, 1]")
        if not eta_after_seconds >= 0.0:
            raise ValueError(f"eta_after_seconds = {eta_after_seconds!r}: expected a number >= 0 (s)")
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.min_interval = min_interval
        self.width = width
        self.eta_after_fraction = eta_after_fraction
        self.eta_after_seconds = eta_after_seconds
        self._clock = clock
        self._first_row_time: float | None = None
        self._n_rows = 1
        self._next_check = 0
        self._stride = 1
        self._start = 0.0
        self._last_draw = 0.0
        self._info: RunInfo | None = None
        self._line_ended = False

    def on_start(self, info: RunInfo) -> None:
        self._info = info
        self._n_rows = info.n_rows
        # Look at the clock only every ~0.1 % of the run: on_step stays an int compare.
        self._stride = max(1, info.n_rows // 1000)
        self._next_check = 0
        self._first_row_time = None
        self._start = self._last_draw = self._clock()
        if self.enabled:
            self._draw(0, self._start)

    def on_step(self, k: int, row: Sequence[float] | None) -> None:
        if not self.enabled or k < self._next_check:
            return
        self._next_check = k + self._stride
        now = self._clock()
        if self._first_row_time is None:
            self._first_row_time = now  # k == 0: the clock is read at the first row
        if now - self._last_draw >= self.min_interval:
            self._last_draw = now
            self._draw(k + 1, now)

    def on_rows(self, k0: int, block: np.ndarray) -> None:
        """A block of rows (the compiled loop): the first and the last count as steps."""
        self.on_step(k0, None)
        self.on_step(k0 + len(block) - 1, None)

    def _eta(self, done: int, now: float) -> str:
        """Remaining wall time at the rate since the first row, or ``--`` while too early to tell."""
        if self._first_row_time is None or done <= 1:
            return "--"
        since_first = now - self._first_row_time
        if done / self._n_rows < self.eta_after_fraction and since_first < self.eta_after_seconds:
            return "--"
        per_row = since_first / (done - 1)
        return f"{per_row * (self._n_rows - done):.1f} s"

    def _draw(self, done: int, now: float, *, final: bool = False) -> None:
        fraction = done / self._n_rows
        filled = round(self.width * fraction)
        elapsed = now - self._start
        info = self._info
        assert info is not None, "drawn after on_start only"
        t = info.t0 + (done - 1) * info.h if done else info.t0
        eta = "--" if final else self._eta(done, now)
        self._line_ended = False
        self.stream.write(
            f"\r[{'#' * filled}{'.' * (self.width - filled)}] {100 * fraction:5.1f} % "
            # a fixed-width ETA: a shorter text would leave characters of the last one
            f"t = {t:.3f} s  elapsed {elapsed:.1f} s  eta {eta:>9} "
        )
        self.stream.flush()

    def end_line(self) -> None:
        """End the bar's line (a line of its own is to be written below it); the next
        draw starts a new one."""
        if self.enabled and self._info is not None and not self._line_ended:
            self.stream.write("\n")
            self.stream.flush()
            self._line_ended = True

    def on_finish(self, outcome: RunOutcome) -> None:
        if not self.enabled:
            return
        self._draw(outcome.n_rows, self._clock(), final=True)
        if outcome.status == "completed":
            self.stream.write("\n")
        else:
            self.stream.write(f"\nfailed at t = {outcome.failure_time} s\n")
        self.stream.flush()
