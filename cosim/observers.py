"""Observers of a run: a recorder of every row and a progress bar for long runs.

Both implement :class:`cosim.master.Observer` (``on_start``, ``on_step``,
``on_finish``); ``on_step`` is on the master's hot path and costs O(1) here.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

import numpy as np

from cosim.master import RunInfo, RunOutcome


class Recorder:
    """Records every row into a preallocated float64 array.

    After (or during) a run, :meth:`result` gives a numpy structured array with one
    float64 field per column (``time`` first) and one record per recorded row. A run
    that fails midway keeps the rows recorded before the failure.
    """

    def __init__(self) -> None:
        self.info: RunInfo | None = None
        self.outcome: RunOutcome | None = None
        self._data = np.empty((0, 0))
        self._n = 0

    @property
    def columns(self) -> tuple[str, ...]:
        """The run's columns (empty before ``on_start``)."""
        return tuple(self.info.columns) if self.info is not None else ()

    def on_start(self, info: RunInfo) -> None:
        self.info = info
        self._data = np.full((info.n_rows, len(info.columns)), np.nan)
        self._n = 0
        self.outcome = None

    def on_step(self, k: int, row) -> None:
        self._data[k] = row
        self._n = k + 1

    def on_finish(self, outcome: RunOutcome) -> None:
        self.outcome = outcome

    @property
    def n_rows(self) -> int:
        """Rows recorded so far."""
        return self._n

    def result(self) -> np.ndarray:
        """The recorded rows as a structured array (a copy), fields named as the columns."""
        dtype = np.dtype([(name, np.float64) for name in self.columns])
        if self._n == 0:
            return np.zeros(0, dtype=dtype)
        block = np.ascontiguousarray(self._data[: self._n])
        return block.view(dtype).reshape(self._n).copy()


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
    """

    def __init__(
        self,
        *,
        stream: TextIO | None = None,
        enabled: bool | None = None,
        min_interval: float = 0.2,
        width: int = 30,
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.min_interval = min_interval
        self.width = width
        self._n_rows = 1
        self._next_check = 0
        self._stride = 1
        self._start = 0.0
        self._last_draw = 0.0
        self._info: RunInfo | None = None

    def on_start(self, info: RunInfo) -> None:
        self._info = info
        self._n_rows = info.n_rows
        # Look at the clock only every ~0.1 % of the run: on_step stays an int compare.
        self._stride = max(1, info.n_rows // 1000)
        self._next_check = 0
        self._start = self._last_draw = time.perf_counter()
        if self.enabled:
            self._draw(0)

    def on_step(self, k: int, row) -> None:
        if not self.enabled or k < self._next_check:
            return
        self._next_check = k + self._stride
        now = time.perf_counter()
        if now - self._last_draw >= self.min_interval:
            self._last_draw = now
            self._draw(k + 1)

    def _draw(self, done: int) -> None:
        fraction = done / self._n_rows
        filled = int(round(self.width * fraction))
        elapsed = time.perf_counter() - self._start
        t = self._info.t0 + (done - 1) * self._info.h if done else self._info.t0
        eta = f"{elapsed / fraction - elapsed:.1f} s" if fraction > 0 else "--"
        self.stream.write(
            f"\r[{'#' * filled}{'.' * (self.width - filled)}] {100 * fraction:5.1f} % "
            f"t = {t:.3f} s  elapsed {elapsed:.1f} s  eta {eta} "
        )
        self.stream.flush()

    def on_finish(self, outcome: RunOutcome) -> None:
        if not self.enabled:
            return
        self._draw(outcome.n_rows)
        if outcome.status == "completed":
            self.stream.write("\n")
        else:
            self.stream.write(f"\nfailed at t = {outcome.failure_time} s\n")
        self.stream.flush()
