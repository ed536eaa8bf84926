"""A sweep's requirements: summary columns, the share met, the smallest robustness and its sample.

The end-to-end campaign runs the faulty test FMU (tests/fixtures/faults) in open loop with
u = 0: theta(t) = theta0 cos t from rest, so ``always (abs(theta) <= 0.06)`` has robustness
0.06 - theta0 (the largest |theta| is the first row's). Over theta0 in [0.02, 0.05, 0.08]
it is met by 2 of 3 samples, and the least robustness is 0.06 - 0.08 = -0.02, at theta0 = 0.08.
The same three with fault_mode 1 crash the FMU at 0.5 s: not judged, so not met (2 of 6).
"""

from __future__ import annotations

import contextlib
import io
import json
import signal

import numpy as np
import pandas as pd
import pytest

from cosim.sweep import build_spec
from cosim.sweep.report import format_robustness, requirements_table, robustness_table


def _spec():
    return build_spec(
        None, params=["plant.parameters.Mc=uniform(1, 2)"], samples=4, design="random", seed=0, source="t"
    )


def test_the_table_counts_met_over_all_samples_and_finds_the_least_robust_one():
    frame = pd.DataFrame(
        {
            "index": [0, 1, 2, 3],
            "key": ["a", "b", "c", "d"],
            "status": ["completed", "completed", "completed", "failed"],
            "plant.parameters.Mc": [1.1, 1.5, 1.9, 1.3],
            "requirement.force.robustness": [2.0, -0.5, 0.0, np.nan],
            "requirement.force.verdict": ["met", "violated", "met", "not judged"],
        }
    )
    (entry,) = requirements_table(frame, _spec(), {"force": {"formula": "always (abs(u) <= 30)", "unit": "N"}})
    assert (entry["met"], entry["judged"], entry["samples"], entry["share_met"]) == (2, 3, 4, 0.5)
    assert entry["least"] == {
        "index": 1,
        "key": "b",
        "robustness": -0.5,
        "verdict": "violated",
        "parameters": {"plant.parameters.Mc": 1.5},
    }
    assert entry["unit"] == "N" and entry["formula"] == "always (abs(u) <= 30)"
    text = format_robustness(robustness_table(frame, _spec(), {"force": {"formula": "f", "unit": "N"}}))
    assert "| force | 2 of 4 | 50.0 % | -0.5 N | sample 1 (b): Mc = 1.5 |" in text


def test_a_sweep_without_requirements_has_no_such_entry():
    frame = pd.DataFrame(
        {"index": [0], "key": ["a"], "status": ["completed"], "plant.parameters.Mc": [1.0], "t_c": [1.0]}
    )
    assert "requirements" not in robustness_table(frame, _spec())


def _cosim(*args: str):
    from cosim.cli.parser import main

    out, err = io.StringIO(), io.StringIO()
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGTERM, signal.SIGHUP)}
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(args))
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.slow
def test_a_sweep_gives_the_share_met_and_the_least_robust_sample(faulty_fmu_path, faulty_scenario, tmp_path):
    scenario = faulty_scenario(faulty_fmu_path, stop=1.0, step=0.01)
    out = tmp_path / "sweep"
    code, stdout, stderr = _cosim(
        "sweep",
        str(scenario),
        "-o",
        str(out),
        "--design",
        "grid",
        "--param",
        "plant.initial_state.theta=[0.02, 0.05, 0.08]",
        "--param",
        "plant.parameters.fault_mode=[0, 1]",
        "--set",
        'controller={method = "open-loop", u = 0.0}',
        "--set",
        "plant.parameters.fault_time=0.5",
        "--set",
        'requirements.bounded="always (abs(theta) <= 0.06)"',
        "--jobs",
        "1",
        "-q",
    )
    assert code == 3, stderr  # the crashing samples failed
    summary = pd.read_csv(out / "summary.csv")
    healthy = summary[summary["plant.parameters.fault_mode"] == 0].sort_values("plant.initial_state.theta")
    np.testing.assert_allclose(
        healthy["requirement.bounded.robustness"], [0.06 - 0.02, 0.06 - 0.05, 0.06 - 0.08], atol=1e-15
    )
    assert list(healthy["requirement.bounded.verdict"]) == ["met", "met", "violated"]
    crashed = summary[summary["plant.parameters.fault_mode"] == 1]
    assert crashed["requirement.bounded.robustness"].isna().all()
    assert (crashed["requirement.bounded.verdict"] == "not judged").all()
    (entry,) = json.loads((out / "robustness.json").read_text())["requirements"]
    assert (entry["met"], entry["samples"], entry["share_met"]) == (2, 6, 2 / 6)
    assert entry["least"]["robustness"] == pytest.approx(-0.02, abs=1e-15)
    assert entry["least"]["parameters"] == {"plant.initial_state.theta": 0.08, "plant.parameters.fault_mode": 0}
    assert entry["unit"] == "rad" and entry["formula"] == "always (abs(theta) <= 0.06)"
    page = (out / "report.html").read_text()
    assert "<h3>Requirements</h3>" in page and "2 of 6" in page
    # the table printed at the end, with the requirement's unit
    assert "| bounded | 2 of 6 | 33.3 % | -0.02 rad | sample " in stdout
