"""Observers: the recorder's structured result and the progress bar's TTY behaviour."""

import io

import numpy as np
from test_master import FeedbackController, LinearMockPlant, _master

from cosim.master import RunInfo, RunOutcome
from cosim.observers import ProgressBar, Recorder


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_quiet_when_not_a_tty():
    stream = io.StringIO()
    bar = ProgressBar(stream=stream)
    assert not bar.enabled
    _master(LinearMockPlant([0.1, 0, 0, 0], h=1e-3), FeedbackController(), n_steps=200).run([bar])
    assert stream.getvalue() == ""


def test_progress_draws_on_a_tty_and_ends_the_line():
    stream = _Tty()
    bar = ProgressBar(stream=stream, min_interval=0.0)
    assert bar.enabled
    _master(LinearMockPlant([0.1, 0, 0, 0], h=1e-3), FeedbackController(), n_steps=2000).run([bar])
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
    res["a"][0] = 99.0  # a copy: the recorder is untouched
    assert rec.result()["a"][0] == 0.0
