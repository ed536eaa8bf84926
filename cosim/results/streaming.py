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
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cosim.loop.events import RunInfo, RunOutcome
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

    Attributes
    ----------
    rows_written : int
        Rows on disk (flushed) so far.
    block_rows : int
        Rows per block, set by ``on_start`` (``block_seconds / h``, capped): the compiled
        loop ends its kernel blocks on these boundaries (see :mod:`cosim.loop.compiled`).
    """

    def __init__(self, path: str | os.PathLike, *, block_seconds: float = 1.0, max_block_rows: int = 10_000) -> None:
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
        self._pending_rows = 0

    def on_start(self, info: RunInfo) -> None:
        if list(info.columns[:1]) != ["time"]:
            raise ValueError(f"result columns must start with 'time', got {info.columns}")
        self.block_rows = max(1, min(self.max_block_rows, round(self.block_seconds / info.h)))
        self._handle = open(self.path, "wb", buffering=0)
        self._write((",".join(info.columns) + "\n").encode("ascii"))
        self._block = []
        self._arrays = []
        self._pending_rows = 0
        self.rows_written = 0

    def on_step(self, k: int, row: Sequence[float]) -> None:
        block = self._block
        block.append(row)
        if len(block) >= self.block_rows:
            self._flush_block()

    def on_rows(self, k0: int, block: np.ndarray) -> None:
        """Rows k0 .. k0 + len(block) - 1 at once (the compiled loop's form of on_step):
        copied, written in the same blocks (and bytes) as row by row."""
        start = 0
        n = len(block)
        while start < n:
            take = min(n - start, self.block_rows - self._pending_rows)
            self._arrays.append(np.array(block[start : start + take], dtype=float))
            self._pending_rows += take
            start += take
            if self._pending_rows >= self.block_rows:
                self._flush_block()

    def _flush_block(self) -> None:
        if self._arrays:
            from cosim.results.csv_format import csv_rows

            rows = np.concatenate(self._arrays) if len(self._arrays) > 1 else self._arrays[0]
            self._write(csv_rows(rows).encode("ascii"))
            self.rows_written += len(rows)
            self._arrays = []
            self._pending_rows = 0
        if not self._block:
            return
        # float(): a numpy scalar's repr is "np.float64(...)"; a Python float's is the shortest text
        self._write("".join(",".join([repr(float(v)) for v in row]) + "\n" for row in self._block).encode("ascii"))
        self.rows_written += len(self._block)
        self._block = []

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
            if durable_writes():
                os.fsync(self._handle.fileno())
        finally:
            self._handle.close()
            self._handle = None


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
