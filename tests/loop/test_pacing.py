"""``cosim run --realtime``: absolute deadlines, overruns counted, results untouched.

Wall time is measured by a separate observer with its own clock reads, not taken
from the pacer's summary.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.cli.parser import main
from cosim.errors import SimulationError
from cosim.loop.pacing import RealtimePacer
from cosim.run.assemble import build_controller
from cosim.run.scenario_run import RunOptions, run_scenario
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
S1 = ROOT / "scenarios" / "paper-s1.toml"
FAST = ["simulation.step=0.01", "simulation.stop=1.0", "output.figures=false"]


class WallSpan:
    """Wall time from the first row to the last, read independently of the pacer."""

    def on_start(self, info):
        self.first = self.last = None

    def on_step(self, k, row):
        now = time.perf_counter()
        if self.first is None:
            self.first = now
        self.last = now

    def on_finish(self, outcome):
        pass


class SlowAt:
    """A controller that takes ``delay`` s longer at step ``k_slow`` (nothing else changes)."""

    def __init__(self, inner, *, k_slow: int, delay: float):
        self.inner, self.k_slow, self.delay, self.k = inner, k_slow, delay, 0
        self.name, self.signal_names = inner.name, inner.signal_names

    def reset(self, e0, t0=0.0):
        self.k = 0
        self.inner.reset(e0, t0)

    def step(self, t, e, r=0.0):
        if self.k == self.k_slow:
            time.sleep(self.delay)
        self.k += 1
        return self.inner.step(t, e, r)

    def signals(self):
        return self.inner.signals()

    def report(self):
        return self.inner.report()


@pytest.fixture(scope="module")
def unpaced(tmp_path_factory):
    return run_scenario(load_scenario(S1, FAST), tmp_path_factory.mktemp("unpaced"), progress=False).result


@pytest.mark.slow
@pytest.mark.parametrize("factor", [1.0, 2.0])
def test_wall_time_follows_the_factor_and_results_are_unchanged(factor, unpaced, tmp_path):
    span, released = WallSpan(), WallSpan()  # rows as they arrive at the pacer, and as it lets them go
    pacer = RealtimePacer(factor=factor)
    result = run_scenario(load_scenario(S1, FAST), tmp_path, progress=False, observers=(span, pacer, released))
    wall = span.last - span.first
    summary = json.loads((tmp_path / "summary.json").read_text())
    # Absolute deadlines: no drift. The run lasts 1/factor within 5 %, plus at most the
    # lateness the pacer itself reports (a shared machine can make a step late; that is
    # an overrun, counted, not drift).
    late = summary["realtime_lateness_max_s"]
    assert 0.95 / factor <= wall <= 1.05 / factor + late
    # Overruns or not: the achieved factor is the simulated span (100 steps of 0.01 s = 1 s)
    # over the pacer's wall span, from the first row's arrival to the last row's release.
    # That span is at least 1/factor (the last row is never let go before its deadline) and
    # at most what the clock reads here before and after the pacer enclose; on time, the two
    # bounds are microseconds apart.
    pacer_wall = 1.0 / summary["realtime_factor_achieved"]
    assert 1.0 / factor * (1 - 1e-9) <= pacer_wall <= released.last - span.first
    if summary["realtime_overruns"] == 0:
        assert summary["realtime_factor_achieved"] == pytest.approx(factor, rel=0.05)
    assert summary["realtime_factor_target"] == factor
    assert {"realtime_overruns", "realtime_lateness_max_s", "realtime_lateness_p99_s"} <= summary.keys()
    for name in result.result.dtype.names:
        np.testing.assert_array_equal(result.result[name], unpaced[name], err_msg=name)


class VirtualClock:
    """A clock for the pacer: sleeping advances it, every read advances it by 1 us (so the
    spin ends), and a controller step costs ``work`` s, or ``work + delay`` at ``k_slow``."""

    def __init__(self):
        self.now = 100.0

    def clock(self):
        self.now += 1e-6
        return self.now

    def sleep(self, seconds):
        self.now += seconds


class SlowOnClock(SlowAt):
    def __init__(self, inner, clock, *, k_slow, delay, work=0.001):
        super().__init__(inner, k_slow=k_slow, delay=delay)
        self.clock, self.work = clock, work

    def step(self, t, e, r=0.0):
        self.clock.now += self.work + (self.delay if self.k == self.k_slow else 0.0)
        self.k += 1
        return self.inner.step(t, e, r)


def test_an_injected_slow_step_is_counted_as_overruns_until_caught_up(tmp_path):
    clock = VirtualClock()
    pacer = RealtimePacer(factor=1.0, clock=clock.clock, sleep=clock.sleep)

    def slow(s, A, B):
        return SlowOnClock(build_controller(s, A, B), clock, k_slow=40, delay=0.035)

    run_scenario(
        load_scenario(S1, FAST),
        tmp_path,
        progress=False,
        observers=(pacer,),
        options=RunOptions(controller_factory=slow),
    )
    summary = pacer.summary()
    # The master calls the controller before the observers, so row 40 arrives 1 + 35 ms after
    # row 39's deadline: 26 ms late; rows 41, 42 arrive 17 and 8 ms late; row 43 is on time
    # again (absolute deadlines: the loop catches up instead of drifting).
    assert summary["realtime_overruns"] == 3
    assert summary["realtime_lateness_max_s"] == pytest.approx(0.026, abs=1e-4)
    assert summary["realtime_factor_achieved"] == pytest.approx(1.0, rel=1e-4)
    # 101 rows, 3 late: the 99th percentile lies between the 2nd- and 3rd-largest lateness
    assert 0.008 < summary["realtime_lateness_p99_s"] < 0.026


def test_overrun_fail_stops_the_run(tmp_path):
    clock = VirtualClock()
    pacer = RealtimePacer(factor=1.0, overrun="fail", clock=clock.clock, sleep=clock.sleep)

    def slow(s, A, B):
        return SlowOnClock(build_controller(s, A, B), clock, k_slow=5, delay=0.03)

    with pytest.raises(SimulationError, match="real-time overrun at step 5 "):
        run_scenario(
            load_scenario(S1, FAST),
            tmp_path,
            progress=False,
            observers=(pacer,),
            options=RunOptions(controller_factory=slow),
        )
    metadata = json.loads((tmp_path / "metadata.json").read_text())
    # rows 0..5 recorded: the recorder sees row 5 before the pacer raises on it
    assert metadata["status"] == "failed" and metadata["rows"] == 6


@pytest.mark.slow
def test_a_real_slow_step_is_an_overrun(tmp_path):
    pacer = RealtimePacer(factor=1.0)

    def slow(s, A, B):
        return SlowAt(build_controller(s, A, B), k_slow=40, delay=0.05)

    run_scenario(
        load_scenario(S1, FAST),
        tmp_path,
        progress=False,
        observers=(pacer,),
        options=RunOptions(controller_factory=slow),
    )
    summary = pacer.summary()
    # ~40 ms late at row 40 (50 ms delay - one 10 ms period); the machine may add a few of its own
    assert summary["realtime_overruns"] >= 1
    assert summary["realtime_lateness_max_s"] >= 0.03


def test_cli_realtime_writes_the_summary_entries(tmp_path, capsys):
    out = tmp_path / "rt"
    code = main(["run", str(S1), "-o", str(out), "-q", "--realtime", "4", *[arg for o in FAST for arg in ("--set", o)]])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["realtime_factor_target"] == 4.0
    assert summary["realtime_factor_achieved"] == pytest.approx(4.0, rel=0.2)


def test_bad_factor_is_bad_input(tmp_path, capsys):
    code = main(
        ["run", str(S1), "-o", str(tmp_path / "x"), "--realtime", "0", *[arg for o in FAST for arg in ("--set", o)]]
    )
    assert code == 2
    assert "--realtime 0.0: expected a real-time factor" in capsys.readouterr().err


class PauseAt:
    """An observer that asks for blocks of 10 rows and holds the loop ``delay`` s after the
    block ending at row ``k_last``: between two kernel calls, so the next row arrives late."""

    block_rows = 10

    def __init__(self, *, k_last: int, delay: float):
        self.k_last, self.delay = k_last, delay

    def on_start(self, info):
        pass

    def on_step(self, k, row):
        pass

    def on_rows(self, k0, block):
        if k0 + len(block) - 1 == self.k_last:
            time.sleep(self.delay)

    def on_finish(self, outcome):
        pass


@pytest.mark.slow
def test_the_compiled_loop_paces_itself_to_the_deadlines_and_changes_no_number(unpaced, tmp_path):
    pacer = RealtimePacer(factor=1.0)
    start = time.perf_counter()
    result = run_scenario(load_scenario(S1, FAST), tmp_path / "paced", progress=False, observers=(pacer,))
    wall = time.perf_counter() - start
    # the paced run's CSV, written by a thread of its own, is the unpaced run's to the byte
    run_scenario(load_scenario(S1, FAST), tmp_path / "unpaced", progress=False)
    paced_csv = (tmp_path / "paced" / "timeseries.csv").read_bytes()
    assert paced_csv == (tmp_path / "unpaced" / "timeseries.csv").read_bytes() and paced_csv.count(b"\n") == 102
    assert result.metadata["master_loop"] == "compiled"
    summary = pacer.summary()
    assert summary["realtime_loop"] == "compiled"
    # 101 rows of 10 ms: the last row's deadline is 1 s after the first row, read here on the outside
    assert wall >= 1.0
    assert summary["realtime_factor_achieved"] == pytest.approx(1.0, rel=0.02)
    assert summary["realtime_lateness_p50_s"] == 0.0
    for name in unpaced.dtype.names:
        np.testing.assert_array_equal(result.result[name], unpaced[name], err_msg=name)


@pytest.mark.slow
def test_a_pause_between_kernel_blocks_is_an_overrun_of_the_next_row(tmp_path, capsys):
    pacer = RealtimePacer(factor=1.0)
    run_scenario(load_scenario(S1, FAST), tmp_path, progress=False, observers=(pacer, PauseAt(k_last=39, delay=0.05)))
    summary = pacer.summary()
    assert summary["realtime_loop"] == "compiled"
    # row 39 waited for its deadline (0.39 s); 50 ms later row 40 arrives, 40 ms after its own
    assert summary["realtime_overruns"] >= 1
    assert 0.035 <= summary["realtime_lateness_max_s"] < 0.2
    assert "real-time overrun at step 40 " in capsys.readouterr().err


@pytest.mark.slow
def test_overrun_fail_stops_the_compiled_loop_where_the_python_loop_stops(tmp_path):
    pacer = RealtimePacer(factor=1.0, overrun="fail")
    with pytest.raises(SimulationError, match=r"real-time overrun at step 40 \(t = 0.4 s\)"):
        run_scenario(
            load_scenario(S1, FAST), tmp_path, progress=False, observers=(pacer, PauseAt(k_last=39, delay=0.05))
        )
    metadata = json.loads((tmp_path / "metadata.json").read_text())
    assert metadata["master_loop"] == "compiled"
    # rows 0..40 recorded: the recorder sees row 40 before the pacer raises on it
    assert metadata["status"] == "failed" and metadata["rows"] == 41
