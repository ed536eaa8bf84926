"""Real-time pacing of the master loop (``cosim run --realtime [FACTOR] [--overrun warn|fail]``).

:class:`RealtimePacer` is an observer of :class:`cosim.loop.master.Master`. Each row
waits for its deadline once its inputs for [t_k, t_k + h) are set and before the
plant steps, so holding the loop there paces every step without changing a single
number (the pacer only waits).

In the compiled loop (:mod:`cosim.loop.compiled`) the pacing runs inside the C kernel,
on the loop's own thread: each row sleeps (``clock_nanosleep`` to an absolute time) until
``kernel_spin`` before its deadline, then spins on the monotonic clock to it, and the
rows reach the observers a block at a time between the waits; the streamed CSV is
formatted and written by a thread of its own (:class:`cosim.results.streaming.CsvStreamWriter`
with ``background=True``), so no file write holds a step back. In the Python loop the
pacer's ``on_step`` waits the same way (``time.sleep`` to ``spin_margin`` before the
deadline, then spinning on ``time.perf_counter``).

Deadlines are absolute, ``t_wall0 + k h / FACTOR`` with t_wall0 the wall time at the
first row (k = 0), so lateness never accumulates into drift. A row that arrives after
its deadline is an overrun; its lateness is arrival - deadline (s). With
``overrun="fail"`` the first overrun raises :class:`cosim.errors.SimulationError`
(the run fails midway, exit code 3, what was recorded is kept); with ``"warn"`` one
warning goes to stderr at the first overrun and the run goes on, catching up.

:meth:`RealtimePacer.summary` gives the entries ``cosim run`` adds to summary.json:
``realtime_factor_target``, ``realtime_overruns``, ``realtime_lateness_max_s``,
``realtime_lateness_p50_s``, ``realtime_lateness_p99_s`` (over all rows, on-time rows
counting 0), ``realtime_factor_achieved`` (simulated time / wall time from the first to
the last row), ``realtime_loop`` (which loop paced the run) and ``realtime_priority``
(the compiled loop's thread runs at real-time priority, SCHED_FIFO, where the operating
system allows it: other processes then do not hold its steps back).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from cosim.errors import SimulationError

if TYPE_CHECKING:
    import numpy as np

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
        kernel_spin: float = 2e-4,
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
        self.kernel_spin = float(kernel_spin)
        self._clock, self._sleep = clock, sleep
        self._lateness: np.ndarray | None = None  # each row's lateness (s), from on_start
        self._n = 0  # rows paced so far
        self._overruns = 0
        self._warned = False
        self._t_wall0: float | None = None
        self._t_wall_last: float | None = None
        self._sim_span = 0.0
        self._loop = "python"
        #: the loop thread's scheduling while paced (set by the compiled loop)
        self.priority = "normal"

    def on_start(self, info: RunInfo) -> None:
        import numpy as np  # here: building the CLI's parser reads this module's policies

        self._period = info.h / self.factor
        self._h = info.h
        self._t0 = info.t0
        self._lateness = np.zeros(info.n_rows)
        self._n = 0
        self._overruns = 0
        self._warned = False
        self._t_wall0 = None
        self._loop = "python"

    def _overrun_message(self, k: int, t: float, late: float) -> str:
        return (
            f"real-time overrun at step {k} (t = {t!r} s): {late * 1e3:.3f} ms "
            f"after its deadline (factor {self.factor!r}, period "
            f"{self._period * 1e3:.3f} ms); --overrun fail stops the run"
        )

    def _warn(self, k: int, t: float, late: float) -> None:
        self._warned = True
        print(
            f"cosim run: warning: real-time overrun at step {k} (t = {t!r} s): "
            f"{late * 1e3:.3f} ms late; counting further overruns in summary.json",
            file=sys.stderr,
        )

    def on_step(self, k: int, row: Sequence[float]) -> None:
        now = self._clock()
        if self._t_wall0 is None:
            self._t_wall0 = now - k * self._period
        deadline = self._t_wall0 + k * self._period
        late = now - deadline
        self._n = k + 1
        assert self._lateness is not None, "paced between on_start and on_finish"
        if late > 0.0:
            self._lateness[k] = late
            if k > 0:
                self._overruns += 1
                if self.overrun == "fail":
                    raise SimulationError(self._overrun_message(k, row[0], late))
                if not self._warned:
                    self._warn(k, row[0], late)
        else:
            self._lateness[k] = 0.0
            remaining = deadline - now
            if remaining > self.spin_margin:
                self._sleep(remaining - self.spin_margin)
            while self._clock() < deadline:
                pass
        self._t_wall_last = self._clock()
        self._sim_span = k * self._h

    # ------------------------------------------------------------ in the compiled loop

    def on_rows(self, k0: int, block: Any) -> None:
        """The compiled loop's rows: nothing to do, the kernel paces them (:meth:`kernel_pacing`)."""

    def kernel_pacing(self, h: float) -> dict[str, float | int]:
        """The compiled loop's pacing record (:class:`cosim.loop.kernel.PacingRecord`) for the step ``h`` (s)."""
        return {"period": h / self.factor, "spin": self.kernel_spin, "fail_on_overrun": int(self.overrun == "fail")}

    def on_kernel_pacing(self, k0: int, lateness: np.ndarray, record: Any) -> None:
        """What the kernel measured for rows k0 .. k0 + len(lateness) - 1 (``record``: its
        :class:`cosim.loop.kernel.PacingRecord`); the warning at the first overrun."""
        n = len(lateness)
        assert self._lateness is not None, "paced between on_start and on_finish"
        self._loop = "compiled"
        self._lateness[k0 : k0 + n] = lateness
        self._n = k0 + n
        self._overruns = int(record.overruns)
        self._t_wall0, self._t_wall_last = float(record.t_wall0), float(record.t_wall_last)
        self._sim_span = (k0 + n - 1) * self._h
        first = int(record.first_overrun)
        if self.overrun == "warn" and not self._warned and k0 <= first < k0 + n:
            self._warn(first, self._t0 + first * self._h, float(lateness[first - k0]))

    def raise_overrun(self, k: int, t: float, late: float) -> None:
        """The compiled loop stopped at an overrun (``--overrun fail``): raise what the Python loop raises."""
        raise SimulationError(self._overrun_message(k, t, late))

    def on_finish(self, outcome: RunOutcome) -> None:
        pass

    def summary(self) -> dict:
        """The real-time entries of summary.json (module docstring)."""
        import numpy as np  # here: building the CLI's parser reads this module's policies

        lateness = self._lateness[: self._n] if self._lateness is not None else np.zeros(0)
        # both are set together by the first row
        wall = (
            (self._t_wall_last - self._t_wall0) if self._t_wall0 is not None and self._t_wall_last is not None else 0.0
        )
        return {
            "realtime_factor_target": self.factor,
            "realtime_loop": self._loop,
            "realtime_priority": self.priority,
            "realtime_overruns": int(self._overruns),
            "realtime_lateness_max_s": float(lateness.max()) if lateness.size else 0.0,
            "realtime_lateness_p50_s": float(np.percentile(lateness, 50)) if lateness.size else 0.0,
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
