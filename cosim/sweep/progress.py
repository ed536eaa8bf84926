"""``cosim sweep``'s one progress bar: k of N samples, elapsed, ETA, failed so far.

Drawn with :mod:`rich` on stderr, and only when stderr is a terminal (a pipe, a file or
CI's log gets none of it: the summary and the robustness table on stdout say how the
campaign went). A failed sample is also said on a line of its own above the bar, with
its index, key and reason, as it finishes (samples finish in any order).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from types import TracebackType
from typing import Any, TextIO


class SweepProgress:
    """The bar of one campaign's run (a context manager; :meth:`sample_done` per sample).

    Parameters
    ----------
    total : int
        The samples to run now (a resumed campaign's missing ones).
    stream : text stream, optional
        Where to draw (default ``sys.stderr``).
    enabled : bool, optional
        Force on or off; by default on exactly when ``stream`` is a terminal.
    """

    def __init__(self, total: int, *, stream: TextIO | None = None, enabled: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled and total > 0
        self.total = total
        self.done = 0
        self.failed = 0
        self._progress: Any = None
        self._task: Any = None

    def __enter__(self) -> SweepProgress:
        if self.enabled:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            console = Console(file=self.stream, force_terminal=True, highlight=False)
            self._progress = Progress(
                TextColumn("samples"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("elapsed"),
                TimeElapsedColumn(),
                TextColumn("eta"),
                TimeRemainingColumn(),
                TextColumn("{task.fields[failed]} failed"),
                console=console,
                transient=False,
            )
            self._progress.start()
            self._task = self._progress.add_task("sweep", total=self.total, failed=0)
        return self

    def sample_done(self, line: Mapping[str, Any]) -> None:
        """One sample's journal line (``index``, ``key``, ``status``, ``failure``) has been written."""
        self.done += 1
        if line.get("status") != "completed":
            self.failed += 1
            if self._progress is not None:
                failure = line.get("failure") or {}
                self._progress.console.print(
                    f"sample {line.get('index')} ({line.get('key')}) {line.get('status')}: "
                    f"{failure.get('message', 'no reason recorded')}",
                    markup=False,
                )
        if self._progress is not None:
            self._progress.update(self._task, completed=self.done, failed=self.failed)

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None
