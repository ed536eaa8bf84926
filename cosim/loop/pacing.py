"""Real-time pacing of the master loop (``cosim run --realtime [FACTOR] [--overrun warn|fail]``).

:class:`RealtimePacer` is an observer of :class:`cosim.loop.master.Master`: the master
calls ``on_step(k, row)`` once per communication point, after the inputs for
[t_k, t_k + h) are set and before the plant steps, so holding the loop there
paces every step without touching the loop itself and without changing a single
number (the pacer only waits).

Deadlines are absolute, ``t_wall0 + k h / FACTOR`` with t_wall0 the wall time at the
first row (k = 0), so lateness never accumulates into drift: the pacer sleeps until
``spin_margin`` before the deadline (``time.sleep`` wakes late by up to a scheduler
tick), then spins on ``time.perf_counter`` to the deadline. A row that arrives after
its deadline is an overrun; its lateness is arrival - deadline (s). With
``overrun="fail"`` the first overrun raises :class:`cosim.errors.SimulationError`
(the run fails midway, exit code 3, what was recorded is kept); with ``"warn"`` one
warning goes to stderr at the first overrun and the run goes on, catching up.

:meth:`RealtimePacer.summary` gives the entries ``cosim run`` adds to summary.json:
``realtime_factor_target``, ``realtime_overruns``, ``realtime_lateness_max_s``,
``realtime_lateness_p99_s`` (over all rows, on-time rows counting 0) and
``realtime_factor_achieved`` (simulated time / wall time from the first to the last row).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from cosim.errors import SimulationError

if TYPE_CHECKING:
    from cosim.loop.events import RunInfo, RunOutcome

OVERRUN_POLICIES = ("warn", "fail")


class RealtimePacer:
    """Hold each communication point until its wall-clock deadline.

    Parameters
    ----------
    factor : float, keyword-only
        Real-time factor > 0: simulated seconds per wall-clock second (2 runs twice
        as fast as real time).
    overrun : {"warn", "fail"}, keyword-only
        What an overrun does (module docstring).
    spin_margin : float, keyword-only
        Seconds before a deadline at which sleeping gives way to spinning.
    clock, sleep : callables, keyword-only
        ``time.perf_counter`` and ``time.sleep`` (replaceable in tests).
    """

    def __init__(
        self,
        *,
        factor: float = 1.0,
        overrun: str = "warn",
        spin_margin: float = 0.002,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], object] = time.sleep,
    ) -> None:
        if (
            isinstance(factor, bool)
            or not isinstance(factor, (int, float))
            or not (math.isfinite(factor) and factor > 0)
        ):
            raise ValueError(f"--realtime {factor!r}: expected a real-time factor, a finite number > 0")
        if overrun not in OVERRUN_POLICIES:
            raise ValueError(f"--overrun {overrun!r}: expected one of {', '.join(OVERRUN_POLICIES)}")
        self.factor = float(factor)
        self.overrun = overrun
        self.spin_margin = float(spin_margin)
        self._clock, self._sleep = clock, sleep
        self._lateness: list[float] = []
        self._overruns = 0
        self._t_wall0: float | None = None
        self._t_wall_last: float | None = None
        self._sim_span = 0.0

    def on_start(self, info: RunInfo) -> None:
        self._period = info.h / self.factor
        self._h = info.h
        self._lateness = []
        self._overruns = 0
        self._t_wall0 = None

    def on_step(self, k: int, row: Sequence[float]) -> None:
        now = self._clock()
        if self._t_wall0 is None:
            self._t_wall0 = now - k * self._period
        deadline = self._t_wall0 + k * self._period
        late = now - deadline
        if late > 0.0:
            self._lateness.append(late)
            if k > 0:
                self._overruns += 1
                if self.overrun == "fail":
                    raise SimulationError(
                        f"real-time overrun at step {k} (t = {row[0]!r} s): {late * 1e3:.3f} ms "
                        f"after its deadline (factor {self.factor!r}, period "
                        f"{self._period * 1e3:.3f} ms); --overrun fail stops the run"
                    )
                if self._overruns == 1:
                    print(
                        f"cosim run: warning: real-time overrun at step {k} (t = {row[0]!r} s): "
                        f"{late * 1e3:.3f} ms late; counting further overruns in summary.json",
                        file=sys.stderr,
                    )
        else:
            self._lateness.append(0.0)
            remaining = deadline - now
            if remaining > self.spin_margin:
                self._sleep(remaining - self.spin_margin)
            while self._clock() < deadline:
                pass
        self._t_wall_last = self._clock()
        self._sim_span = k * self._h

    def on_finish(self, outcome: RunOutcome) -> None:
        pass

    def summary(self) -> dict:
        """The real-time entries of summary.json (module docstring)."""
        import numpy as np  # here: building the CLI's parser reads this module's policies

        lateness = np.asarray(self._lateness, dtype=float)
        # both are set together by the first on_step
        wall = (
            (self._t_wall_last - self._t_wall0) if self._t_wall0 is not None and self._t_wall_last is not None else 0.0
        )
        return {
            "realtime_factor_target": self.factor,
            "realtime_overruns": int(self._overruns),
            "realtime_lateness_max_s": float(lateness.max()) if lateness.size else 0.0,
            "realtime_lateness_p99_s": float(np.percentile(lateness, 99)) if lateness.size else 0.0,
            "realtime_factor_achieved": (self._sim_span / wall) if wall > 0 else None,
        }


def realtime_pacers(factor: float | None, overrun: str = "warn") -> tuple[RealtimePacer, ...]:
    """The observers ``cosim run --realtime FACTOR --overrun POLICY`` adds (none for ``factor=None``).

    Raises :class:`~cosim.errors.ScenarioError` for a factor or policy the pacer refuses.
    """
    if factor is None:
        return ()
    from cosim.errors import ScenarioError

    try:
        return (RealtimePacer(factor=factor, overrun=overrun),)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from exc
