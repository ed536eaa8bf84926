"""What the master tells its observers: the observer protocol and its two records.

:class:`RunInfo` at ``on_start``, every row at ``on_step`` (or blocks of rows at
``on_rows`` in the compiled loop, see :mod:`cosim.loop.compiled`), :class:`RunOutcome`
at ``on_finish``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["Observer", "RowsObserver", "RunInfo", "RunOutcome"]


@dataclass(frozen=True)
class RunInfo:
    """What observers learn at the start of a run."""

    columns: tuple[str, ...]
    t0: float
    h: float
    n_steps: int

    @property
    def n_rows(self) -> int:
        return self.n_steps + 1


@dataclass(frozen=True)
class RunOutcome:
    """How a run ended: ``status`` "completed", "failed", or "terminated" (the plant raised
    :class:`cosim.errors.PlantTerminated`: the FMU asked to end the simulation), with the
    time and reason when it did not complete."""

    status: str
    n_rows: int
    failure_time: float | None = None
    reason: str | None = None
    error_type: str | None = None
    #: Where a failed run stopped: ``"initialisation"`` (before the first plant step:
    #: plant initialisation, initial outputs, controller reset, the first row) or
    #: ``"simulation"`` (at or after the first ``do_step``); None when completed.
    stage: str | None = None


class Observer(Protocol):
    """Notified by the master; ``on_step`` is on the hot path and must be cheap."""

    def on_start(self, info: RunInfo) -> None: ...

    def on_step(self, k: int, row: list[float]) -> None: ...

    def on_finish(self, outcome: RunOutcome) -> None: ...


class RowsObserver(Observer, Protocol):
    """An observer the compiled loop can run: it also takes blocks of rows.

    ``on_rows(k0, block)`` gets rows k0 .. k0 + len(block) - 1 at once, a view valid
    during the call (see :mod:`cosim.loop.compiled`).
    """

    def on_rows(self, k0: int, block: np.ndarray) -> None: ...
