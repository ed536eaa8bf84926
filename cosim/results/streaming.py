"""Rows streamed to disk while a run goes: :class:`CsvStreamWriter`, a master observer.

The file has exactly the bytes :func:`cosim.results.writes.write_timeseries_csv` would write
for the same rows (the header ``time,...``, then each row as the shortest ``repr``
of every float, ``nan`` for NaN, ``\\n`` line ends), so a streamed file and one
written at the end are interchangeable. Rows are kept in memory one block at a time
(about ``block_seconds`` of simulated time, at most ``max_block_rows`` rows) and
each block is appended and flushed to the operating system when it is full: a crash
or ``kill -9`` of the process loses at most the last block (the kernel keeps what
was written; ``fsync`` only matters for a power cut and is done once, at the end).
What is left is a valid CSV, readable by pandas: whole blocks when the isolated
child ends because its parent was killed (:mod:`cosim.results.whole_writes`), at most its last
line torn by a crash in the middle of a write (:func:`repair_torn_csv` removes it).

With ``background=True`` (a real-time run, :mod:`cosim.loop.pacing`) the blocks are
formatted and written by a thread of the writer's own, so the loop's thread only hands
each full block over (a copy) and never waits on formatting or on the disk; a crash of
the process may then also lose the blocks handed over and not yet written.
"""

from __future__ import annotations

import io
import os
import queue
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosim.loop.events import RunInfo, RunOutcome
from cosim.results.formats import written_columns
from cosim.results.whole_writes import writing


class CsvStreamWriter:
    """Appends a run's rows to ``path`` in blocks; see the module docstring.

    Parameters
    ----------
    path : path-like
        The CSV file; created (truncated) at ``on_start``.
    block_seconds : float
        Simulated time (s) per block.
    max_block_rows : int
        Cap on the rows of one block (bounds memory when the step is tiny).
    background : bool
        Format and write the blocks in a thread of its own (see the module docstring).
    variables : sequence of str, optional
        The columns written (``[output] variables``; ``time`` always first), all for None.
    interval : int
        Write every n-th row: k = 0, n, 2n, ... (``[output] interval``).

    Attributes
    ----------
    rows_written : int
        Rows on disk (flushed) so far.
    block_rows : int
        Rows per block, set by ``on_start`` (``block_seconds / h``, capped): the compiled
        loop ends its kernel blocks on these boundaries (see :mod:`cosim.loop.compiled`).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        block_seconds: float = 1.0,
        max_block_rows: int = 10_000,
        background: bool = False,
        variables: Sequence[str] | None = None,
        interval: int = 1,
    ) -> None:
        if not (isinstance(interval, int) and interval >= 1):
            raise ValueError(f"interval = {interval!r}: expected an integer >= 1")
        if not block_seconds > 0:
            raise ValueError(f"block_seconds = {block_seconds!r}: expected a number > 0 (s)")
        self.path = Path(path)
        self.block_seconds = block_seconds
        self.max_block_rows = max_block_rows
        self.rows_written = 0
        self._handle: io.FileIO | None = None
        self._block: list = []
        self.block_rows = 1
        self._arrays: list[np.ndarray] = []  # blocks given to on_rows, not yet written
        self.background = background
        self.variables = None if variables is None else tuple(variables)
        self.interval = interval
        self._index: list[int] | None = None  # the written columns' places in a row (None: all)
        self._pending_run_rows = 0  # rows of the run (written or not) since the last block
        self._queue: queue.SimpleQueue[Any] | None = None
        self._thread: threading.Thread | None = None
        self._thread_error: BaseException | None = None

    def on_start(self, info: RunInfo) -> None:
        if list(info.columns[:1]) != ["time"]:
            raise ValueError(f"result columns must start with 'time', got {info.columns}")
        self.block_rows = max(1, min(self.max_block_rows, round(self.block_seconds / info.h)))
        names = written_columns(info.columns, self.variables)
        missing = [n for n in names if n not in info.columns]
        if missing:
            raise ValueError(f"CsvStreamWriter(variables=...): the run has no column {', '.join(missing)}")
        self._index = None if names == tuple(info.columns) else [list(info.columns).index(n) for n in names]
        self._handle = open(self.path, "wb", buffering=0)
        self._write((",".join(names) + "\n").encode("ascii"))
        self._block = []
        self._arrays = []
        self._pending_run_rows = 0
        self.rows_written = 0
        self._thread_error = None
        if self.background:
            self._queue = queue.SimpleQueue()
            self._thread = threading.Thread(target=self._write_blocks, name="csv-stream-writer", daemon=True)
            self._thread.start()

    def on_step(self, k: int, row: Sequence[float]) -> None:
        if k % self.interval == 0:
            self._block.append(row if self._index is None else [row[i] for i in self._index])
        self._pending_run_rows += 1
        if self._pending_run_rows >= self.block_rows:
            self._flush_block()

    def on_rows(self, k0: int, block: np.ndarray) -> None:
        """Rows k0 .. k0 + len(block) - 1 at once (the compiled loop's form of on_step):
        copied, written in the same blocks (and bytes) as row by row."""
        start = 0
        n = len(block)
        interval = self.interval
        while start < n:
            take = min(n - start, self.block_rows - self._pending_run_rows)
            part = block[start : start + take]
            if interval > 1:  # the rows k = 0, interval, 2 interval, ... of this part
                part = part[(-(k0 + start)) % interval :: interval]
            if len(part):
                picked = part if self._index is None else np.take(part, self._index, axis=1)
                self._arrays.append(np.array(picked, dtype=float))
            self._pending_run_rows += take
            start += take
            if self._pending_run_rows >= self.block_rows:
                self._flush_block()

    def _flush_block(self) -> None:
        self._pending_run_rows = 0
        if self._arrays:
            rows = np.concatenate(self._arrays) if len(self._arrays) > 1 else self._arrays[0]
            self._arrays = []
            self._hand_over(rows)
        if self._block:
            block, self._block = self._block, []
            self._hand_over(block)

    def _hand_over(self, rows: np.ndarray | list) -> None:
        """Write ``rows`` (an array, or a list of rows from on_step) now, or queue them for the writer thread."""
        if self._queue is not None:
            self._queue.put(rows)
        else:
            self._write_rows(rows)

    def _write_rows(self, rows: np.ndarray | list) -> None:
        if isinstance(rows, np.ndarray):
            from cosim.results.csv_format import csv_rows

            self._write(csv_rows(rows).encode("ascii"))
        else:
            # float(): a numpy scalar's repr is "np.float64(...)"; a Python float's is the shortest text
            self._write("".join(",".join([repr(float(v)) for v in row]) + "\n" for row in rows).encode("ascii"))
        self.rows_written += len(rows)

    def _write_blocks(self) -> None:
        """The writer thread: each queued block in order, until None; the first error is kept for close()."""
        assert self._queue is not None
        _above_ordinary_processes()
        while True:
            rows = self._queue.get()
            if rows is None:
                return
            if self._thread_error is None:
                try:
                    self._write_rows(rows)
                except BaseException as exc:  # raised again by close(), in the run's thread
                    self._thread_error = exc

    def _write(self, data: bytes) -> None:
        # Unbuffered: a block is one write() call (rarely more), so a process killed
        # between two blocks leaves whole lines only.
        handle = self._handle
        assert handle is not None, "written between on_start and close only"
        view = memoryview(data)
        with writing():  # an exit on purpose waits for the block to be whole (cosim.results.whole_writes)
            while view:
                view = view[handle.write(view) :]

    def on_finish(self, outcome: RunOutcome) -> None:
        self.close()

    def close(self) -> None:
        """Write the last block, fsync (unless inside :func:`cosim.results.writes.scratch_writes`) and close
        (idempotent)."""
        if self._handle is None:
            return
        from cosim.results.writes import durable_writes

        try:
            self._flush_block()
            if self._thread is not None and self._queue is not None:
                self._queue.put(None)
                self._thread.join()
                self._thread = self._queue = None
                if self._thread_error is not None:
                    raise self._thread_error
            if durable_writes():
                os.fsync(self._handle.fileno())
        finally:
            if self._thread is not None and self._queue is not None:  # an error above: the thread still ends
                self._queue.put(None)
                self._thread.join()
                self._thread = self._queue = None
            self._handle.close()
            self._handle = None


#: The writer thread's real-time priority in a paced run: below the paced loop's
#: (cosim.loop.compiled.PACED_PRIORITY, 10), above every ordinary process.
WRITER_PRIORITY = 5


def _above_ordinary_processes() -> None:
    """The calling (writer) thread at SCHED_FIFO :data:`WRITER_PRIORITY` where the system
    allows it: while it holds the GIL, no ordinary process may preempt it, so the paced loop
    never waits long to take the GIL back between its kernel calls. Nothing where refused."""
    if hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(WRITER_PRIORITY))
        except OSError:
            pass  # no permission: the writer runs at normal priority, the loop is paced all the same


def repair_torn_csv(path: str | os.PathLike) -> int:
    """Cut a last line left incomplete by a kill mid-write; return the number of data rows left.

    A file with no complete header line is left as it is and counts 0 rows.
    """
    path = Path(path)
    with open(path, "rb+") as handle:
        data = handle.read()
        end = data.rfind(b"\n") + 1
        if end == 0:
            return 0
        if end < len(data):
            handle.truncate(end)
        return data.count(b"\n", 0, end) - 1
