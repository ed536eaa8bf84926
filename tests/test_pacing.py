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

from cosim.cli import main
from cosim.errors import SimulationError
from cosim.pacing import RealtimePacer
from cosim.run import build_controller, run_scenario
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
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
    span = WallSpan()
    pacer = RealtimePacer(factor=factor)
    result = run_scenario(load_scenario(S1, FAST), tmp_path, progress=False, observers=(span, pacer))
    wall = span.last - span.first
    assert wall == pytest.approx(1.0 / factor, rel=0.05)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["realtime_factor_achieved"] == pytest.approx(factor, rel=0.05)
    assert summary["realtime_factor_target"] == factor
    assert {"realtime_overruns", "realtime_lateness_max_s", "realtime_lateness_p99_s"} <= summary.keys()
    for name in result.result.dtype.names:
        np.testing.assert_array_equal(result.result[name], unpaced[name], err_msg=name)


@pytest.mark.slow
def test_an_injected_slow_step_is_an_overrun(tmp_path):
    pacer = RealtimePacer(factor=1.0)

    def slow(s, A, B):
        return SlowAt(build_controller(s, A, B), k_slow=40, delay=0.05)

    run_scenario(load_scenario(S1, FAST), tmp_path, progress=False, observers=(pacer,), controller_factory=slow)
    summary = pacer.summary()
    # The master calls the controller before the observers, so row 40 itself arrives
    # ~40 ms late (50 ms delay - one 10 ms period), then ~30, 20, 10 ms: absolute deadlines catch up.
    assert 1 <= summary["realtime_overruns"] <= 10
    assert summary["realtime_lateness_max_s"] >= 0.03
    assert summary["realtime_lateness_p99_s"] <= summary["realtime_lateness_max_s"]


@pytest.mark.slow
def test_overrun_fail_stops_the_run_with_exit_3(tmp_path):
    pacer = RealtimePacer(factor=1.0, overrun="fail")

    def slow(s, A, B):
        return SlowAt(build_controller(s, A, B), k_slow=5, delay=0.03)

    with pytest.raises(SimulationError, match="real-time overrun at step 5 "):
        run_scenario(load_scenario(S1, FAST), tmp_path, progress=False, observers=(pacer,), controller_factory=slow)
    metadata = json.loads((tmp_path / "metadata.json").read_text())
    # rows 0..5 recorded: the recorder sees row 5 before the pacer raises on it
    assert metadata["status"] == "failed" and metadata["rows"] == 6


def test_cli_realtime_writes_the_summary_entries(tmp_path, capsys):
    out = tmp_path / "rt"
    code = main(["run", str(S1), "-o", str(out), "-q", "--realtime", "4",
                 *sum((["--set", o] for o in FAST), [])])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["realtime_factor_target"] == 4.0
    assert summary["realtime_factor_achieved"] == pytest.approx(4.0, rel=0.2)


def test_bad_factor_is_bad_input(tmp_path, capsys):
    code = main(["run", str(S1), "-o", str(tmp_path / "x"), "--realtime", "0", *sum((["--set", o] for o in FAST), [])])
    assert code == 2
    assert "--realtime 0.0: expected a real-time factor" in capsys.readouterr().err
