"""Observers: the recorder's structured result and the progress bar's TTY behaviour."""

import io

import numpy as np
import pytest
from mock_loop import FeedbackController, LinearMockPlant, make_master

from cosim.loop.events import RunInfo, RunOutcome
from cosim.loop.observers import ProgressBar, Recorder


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_quiet_when_not_a_tty():
    stream = io.StringIO()
    bar = ProgressBar(stream=stream)
    assert not bar.enabled
    make_master(LinearMockPlant([0.1, 0, 0, 0], h=1e-3), FeedbackController(), n_steps=200).run([bar])
    assert stream.getvalue() == ""


def test_progress_draws_on_a_tty_and_ends_the_line():
    stream = _Tty()
    bar = ProgressBar(stream=stream, min_interval=0.0)
    assert bar.enabled
    make_master(LinearMockPlant([0.1, 0, 0, 0], h=1e-3), FeedbackController(), n_steps=2000).run([bar])
    text = stream.getvalue()
    assert text.startswith("\r[") and text.endswith("\n")
    assert "100.0 %" in text.splitlines()[-1] and "t = 2.000 s" in text.splitlines()[-1]
    assert 5 < text.count("\r") <= 1003  # redrawn at most every 0.1 % of the run


def test_progress_reports_failure_time():
    stream = _Tty()
    bar = ProgressBar(stream=stream)
    bar.on_start(RunInfo(columns=("time",), t0=0.0, h=0.5, n_steps=4))
    bar.on_finish(RunOutcome(status="failed", n_rows=2, failure_time=0.5, reason="x"))
    assert stream.getvalue().endswith("failed at t = 0.5 s\n")


def test_recorder_structured_result_partial_rows():
    rec = Recorder()
    rec.on_start(RunInfo(columns=("time", "a", "b"), t0=0.0, h=0.1, n_steps=9))
    for k in range(4):
        rec.on_step(k, [k * 0.1, float(k), -float(k)])
    res = rec.result()
    assert res.dtype.names == ("time", "a", "b") and len(res) == 4
    assert np.array_equal(res["b"], [0.0, -1.0, -2.0, -3.0])
    with pytest.raises(ValueError, match="read-only"):  # a view of the recorder's rows, not a copy
        res["a"][0] = 99.0
    mine = res.copy()
    mine["a"][0] = 99.0
    assert rec.result()["a"][0] == 0.0


def _drive(bar, *, n_rows, setup_s, row_s, clock):
    """Feed ``bar`` a run whose first row comes ``setup_s`` after on_start, then one row per ``row_s``."""
    clock.now = 0.0
    bar.on_start(RunInfo(columns=("time",), t0=0.0, h=1e-3, n_steps=n_rows - 1))
    for k in range(n_rows):
        clock.now = setup_s + k * row_s
        bar.on_step(k, [k * 1e-3])
    frames = []
    for frame in bar.stream.getvalue().split("\r")[1:]:
        t = float(frame.split("t = ")[1].split(" s")[0])  # the last row's time, (done - 1) h
        eta = frame.split("eta")[1].strip()
        frames.append((round(t / 1e-3) + 1, eta))
    return frames


class _Clock:
    now = 0.0

    def __call__(self):
        return self.now


def test_progress_eta_hidden_at_first_then_the_true_remaining_time():
    """A 10 s set-up before the first row (reference, FMU, JIT) is not progress: no absurd first ETA."""
    clock, n_rows, row_s = _Clock(), 10_000, 1e-3
    bar = ProgressBar(stream=_Tty(), min_interval=0.0, clock=clock)
    frames = _drive(bar, n_rows=n_rows, setup_s=10.0, row_s=row_s, clock=clock)
    shown = [(done, eta) for done, eta in frames if eta != "--"]
    # hidden below 3 % of the rows (0.3 s of rows here, less than the 0.5 s limit)
    assert all(eta == "--" for done, eta in frames if done < 0.03 * n_rows)
    assert shown and 0.03 * n_rows <= shown[0][0] <= 0.03 * n_rows + n_rows // 1000 + 1
    for done, eta in shown:  # rows take 1 ms each: the remaining time, to the printed 0.1 s
        assert eta.endswith(" s")
        assert abs(float(eta[:-2]) - (n_rows - done) * row_s) <= 0.05 + 1e-9, (done, eta)


def test_progress_eta_shown_after_half_a_second_on_a_slow_run():
    clock, n_rows, row_s = _Clock(), 10_000, 0.01  # 3 % would take 3 s
    bar = ProgressBar(stream=_Tty(), min_interval=0.0, clock=clock)
    frames = _drive(bar, n_rows=n_rows, setup_s=2.0, row_s=row_s, clock=clock)
    first = next(done for done, eta in frames if eta != "--")
    assert 51 <= first <= 61  # 0.5 s after the first row, at the bar's next clock check
    eta = dict(frames)[first]
    assert abs(float(eta[:-2]) - (n_rows - first) * row_s) <= 0.05 + 1e-9
