"""t_floor in a run's summary.json and report.html: the physical limit of its design model.

The design model here is a double integrator on the cart (``[design] source =
"matrices"``: d'' = u, theta constant), so t_floor has a closed form (the bang-bang
entry into a box, tests/controller/test_minimum_time.py): from e_d(0) = X = 0.5 m with
|u| <= a and the box |e_d| <= tol = 0.02 m,

    t_floor = 2 sqrt((X + tol) / a) - 2 sqrt(tol / a),

0.81980 s for a = 2 N and 0.61211 s for a = 4 N (the sampled programme may be up to one
of its steps later or earlier).
"""

import json
import math

import pytest
from mock_loop import FeedbackController, LinearMockPlant

from cosim.errors import ScenarioError
from cosim.run.scenario_run import RunOptions, run_scenario
from cosim.scenario import validate_scenario

DOUBLE_INTEGRATOR = {
    "source": "matrices",
    "A": [[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]],
    "B": [0.0, 0.0, 1.0, 0.0],
}
RAW = {
    "scenario": {"name": "floor"},
    "simulation": {"start": 0.0, "stop": 0.2, "step": 0.001},
    "design": DOUBLE_INTEGRATOR,
    "reference": {"terms": []},
    "controller": {"method": "lqr"},  # the tests pass a mock controller factory
    "output": {"figures": False},
}


def _closed_form(a, X=0.5, tol=0.02):
    return 2.0 * math.sqrt((X + tol) / a) - 2.0 * math.sqrt(tol / a)


def _run(tmp_path, **tables):
    scenario = validate_scenario({**RAW, **tables})
    options = RunOptions(
        plant_factory=lambda s: LinearMockPlant([0.5, 0.0, 0.0, 0.0], h=s.simulation.step),
        controller_factory=lambda s, A, B: FeedbackController(),
    )
    result = run_scenario(scenario, tmp_path, progress=False, options=options)
    return result.summary, json.loads((tmp_path / "summary.json").read_text())


def test_a_named_bound_gives_the_closed_form_t_floor(tmp_path):
    summary, written = _run(tmp_path, metrics={"floor_u_max": 2.0, "floor_step": 0.0047})
    facts = written["physical_limit"]
    assert facts["step"] == pytest.approx(0.005)  # 0.0047 s rounded to whole steps of 1 ms
    assert abs(written["t_floor"] - _closed_form(2.0)) <= facts["step"]
    assert facts["u_max"] == 2.0 and facts["u_max_source"] == "[metrics].floor_u_max"
    assert facts["initial_error"] == [0.5, 0.0, 0.0, 0.0] and facts["held"] is True
    assert written["units"]["t_floor"] == "s" and summary["t_floor"] == written["t_floor"]
    # the mock controller does not settle in 0.2 s: no t_c, so no ratio, and why
    assert written["t_c"] is None and written["ratio_t_c_t_floor"] is None
    assert "t_c is missing" in written["metric_notes"]["ratio_t_c_t_floor"]
    report = (tmp_path / "report.html").read_text()
    assert "physical limit t_floor" in report and "t_floor: the least time in which any input with |u| ≤ 2 N" in report


def test_the_hardware_bound_and_its_rate_are_used_unless_one_is_named(tmp_path):
    hardware = {"actuator": {"u_max": 4.0, "rate_max": 1e6}}
    _, written = _run(tmp_path / "hw", hardware=hardware, metrics={"floor_step": 0.005})
    facts = written["physical_limit"]
    assert facts["u_max_source"] == "[hardware.actuator].u_max" and facts["rate_max"] == 1e6
    assert abs(written["t_floor"] - _closed_form(4.0)) <= 0.005
    _, named = _run(tmp_path / "named", hardware=hardware, metrics={"floor_step": 0.005, "floor_u_max": 2.0})
    assert abs(named["t_floor"] - _closed_form(2.0)) <= 0.005


def test_without_a_bound_there_is_no_t_floor_and_the_note_says_why(tmp_path):
    _, written = _run(tmp_path)
    assert written["t_floor"] is None and written["ratio_t_c_t_floor"] is None
    assert "no actuator bound" in written["metric_notes"]["t_floor"]
    assert "[metrics].floor_u_max" in written["metric_notes"]["t_floor"]


def test_the_ratio_is_t_c_over_t_floor(tmp_path):
    # an initial error inside the tolerances at rest: t_c = 0 and t_floor = 0, so no ratio
    scenario = validate_scenario({**RAW, "metrics": {"floor_u_max": 2.0}})
    options = RunOptions(
        plant_factory=lambda s: LinearMockPlant([0.01, 0.0, 0.0, 0.0], h=s.simulation.step),
        controller_factory=lambda s, A, B: FeedbackController(H=[0.0, 0.0, 0.0, 0.0]),
    )
    summary = run_scenario(scenario, tmp_path, progress=False, options=options).summary
    assert summary["t_floor"] == 0.0 and summary["t_c"] == 0.0 and summary["ratio_t_c_t_floor"] is None
    assert "t_floor = 0" in summary["metric_notes"]["ratio_t_c_t_floor"]


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [("floor_u_max", 0.0, "expected a number > 0"), ("floor_step", -1.0, "> 0"), ("floor_hold", "2", "number")],
)
def test_bad_floor_keys_name_the_key(key, value, expected):
    with pytest.raises(ScenarioError, match=rf"\[metrics\]\.{key}.*{expected}"):
        validate_scenario({**RAW, "metrics": {key: value}}, source="x.toml")


def test_a_misspelt_floor_key_gets_the_closest_match():
    with pytest.raises(ScenarioError, match="floor_u_max"):
        validate_scenario({**RAW, "metrics": {"floor_umax": 30.0}}, source="x.toml")


def test_the_programmes_are_signs_of_life_for_a_stall_watchdog(tmp_path, monkeypatch, caplog):
    """A status line (activity for an isolated run's parent) while the programmes are solved:
    at most one per ``_SignsOfLife.every`` seconds, here every solve (every = 0), each
    counting the programmes solved so far; none when the answer comes from the cache."""
    import logging

    from controller import minimum_time as module
    from cosim import metrics

    monkeypatch.setenv("COSIM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(module, "_MEMORY", {})
    monkeypatch.setattr(metrics._SignsOfLife, "every", 0.0)
    with caplog.at_level(logging.INFO, logger="cosim.status"):
        _, written = _run(tmp_path / "first", metrics={"floor_u_max": 2.0, "floor_step": 0.005})
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("t_floor: solving")]
    assert abs(written["t_floor"] - _closed_form(2.0)) <= 0.005
    assert len(lines) >= 3 and lines[0].startswith("t_floor: solving its linear programmes at a 5 ms step (1 solved")
    assert lines[-1].startswith(f"t_floor: solving its linear programmes at a 5 ms step ({len(lines)} solved")
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="cosim.status"):
        _run(tmp_path / "again", metrics={"floor_u_max": 2.0, "floor_step": 0.005})
    assert not [r for r in caplog.records if r.getMessage().startswith("t_floor: solving")]
