"""A run judges its scenario's [requirements] into summary.json and report.html.

The plant is the faulty test FMU (tests/fixtures/faults) in open loop with u = 0, no
disturbance: theta'' = -theta from theta(0) = 0.05, theta'(0) = 0, so theta(t) = 0.05 cos t,
sampled at t_k = 0.01 k (the FMU steps the exact solution). By hand:

* ``always (abs(theta) <= 0.06)``: 0.06 - max |0.05 cos t_k| = 0.06 - 0.05 = 0.01 (at t = 0);
* ``always[1, 3] (theta <= 0.04)``: 0.04 - max over [1, 3] of 0.05 cos t = 0.04 - 0.05 cos 1
  = 0.0129848847...;
* ``eventually[0, 3] (theta <= -0.045)``: the best margin in [0, 3] s, at t = 3 (cos is
  decreasing there): -0.045 - 0.05 cos 3 = 0.0044996248...
* ``always (abs(theta) <= 0.03)``: 0.03 - 0.05 = -0.02, violated.
"""

from __future__ import annotations

import json
import math

import pytest

from cosim.run.scenario_run import RunOptions, run_scenario
from cosim.scenario import load_scenario

REQUIREMENTS = {
    "bounded": ("always (abs(theta) <= 0.06)", 0.06 - 0.05, "met"),
    "late": ("always[1, 3] (theta <= 0.04)", 0.04 - 0.05 * math.cos(1.0), "met"),
    "reach": ("eventually[0, 3] (theta <= -0.045)", -0.045 - 0.05 * math.cos(3.0), "met"),
    "tight": ("always (abs(theta) <= 0.03)", 0.03 - 0.05, "violated"),
}


@pytest.fixture
def open_loop(faulty_fmu_path, faulty_scenario):
    path = faulty_scenario(faulty_fmu_path, stop=3.0, step=0.01)
    overrides = ['controller={method = "open-loop", u = 0.0}', "output.figures=false"]
    overrides += [f'requirements.{name}="{formula}"' for name, (formula, _, _) in REQUIREMENTS.items()]
    return path, overrides


def test_each_requirement_gets_its_hand_computed_robustness_and_verdict(open_loop, tmp_path):
    path, overrides = open_loop
    result = run_scenario(load_scenario(path, overrides), tmp_path / "run", progress=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary == json.loads(json.dumps(result.summary))
    judged = summary["requirements"]
    assert list(judged) == list(REQUIREMENTS)
    for name, (formula, rho, verdict) in REQUIREMENTS.items():
        assert judged[name]["formula"] == formula
        assert judged[name]["robustness"] == pytest.approx(rho, abs=1e-12), name
        assert judged[name]["verdict"] == verdict and judged[name]["unit"] == "rad"
    page = (tmp_path / "run" / "report.html").read_text()
    assert "<h2>Requirements</h2>" in page and "always[1, 3] (theta &lt;= 0.04)" in page


def test_a_lean_run_keeps_the_requirements_signals_and_judges_them_alike(open_loop, tmp_path):
    path, overrides = open_loop
    scenario = load_scenario(path, [*overrides, "output.report=false"])
    result = run_scenario(scenario, tmp_path / "lean", progress=False, options=RunOptions(timeseries=False))
    for name, (_, rho, verdict) in REQUIREMENTS.items():
        assert result.summary["requirements"][name]["robustness"] == pytest.approx(rho, abs=1e-12)
        assert result.summary["requirements"][name]["verdict"] == verdict


def test_a_run_that_fails_midway_judges_no_requirement(open_loop, tmp_path):
    from cosim.errors import SimulationError

    path, overrides = open_loop
    # The mapping's probe steps the same faulty plant and meets its error too: only warned of.
    faulty = [*overrides, "plant.parameters.fault_mode=7", "plant.parameters.fault_time=0.5"]
    faulty.append('plant.plausibility="warn"')
    with pytest.raises(SimulationError):
        run_scenario(load_scenario(path, faulty), tmp_path / "failed", progress=False)
    judged = json.loads((tmp_path / "failed" / "summary.json").read_text())["requirements"]
    for entry in judged.values():
        assert entry["robustness"] is None and entry["verdict"] == "not judged"
        assert "did not complete (failed)" in entry["note"]


def test_a_run_in_memory_judges_the_requirements_alike(open_loop):
    from cosim.run import run

    path, overrides = open_loop
    record = run(load_scenario(path, overrides))
    for name, (_, rho, verdict) in REQUIREMENTS.items():
        assert record.summary["requirements"][name]["robustness"] == pytest.approx(rho, abs=1e-12), name
        assert record.summary["requirements"][name]["verdict"] == verdict
