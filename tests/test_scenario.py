"""Scenario validation: every shipped file loads; bad values give precise messages."""

import math
from pathlib import Path

import pytest

from cosim.errors import ScenarioError
from cosim.scenario import apply_overrides, load_scenario, n_steps, parse_override, validate_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"

MINIMAL = """
[simulation]
stop = 1.0
step = 0.001
[controller]
method = "lqr"
"""


def _write(tmp_path, text, name="x.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _error(tmp_path, text, overrides=()):
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    return message


@pytest.mark.parametrize("name", ["paper-s1", "paper-s2", "paper-s1-paper-gains"])
def test_shipped_scenarios_load_with_paper_values(name):
    s = load_scenario(SCENARIOS / f"{name}.toml")
    assert s["simulation"] == {"start": 0.0, "stop": 60.0, "step": 0.001}
    assert n_steps(s) == 60000
    assert s["plant"]["initial_state"] == {"d": 0.12, "theta": 0.34, "d_dot": 0.23, "theta_dot": 0.19}
    assert s["plant"]["parameters"]["g"] == 9.8 and s["design"]["parameters"]["g"] == 9.8
    assert s["plant"]["fmu"] is None
    assert s["actuator_fault"]["bias"] == 0.4 and s["actuator_fault"]["error_gains"] == [0.2, 0.0, 0.0, 0.0]
    terms = s["reference"]["terms"]
    assert [(t["amplitude"], t["angular_frequency"], t["function"]) for t in terms] == [
        (0.5, 2.0, "sin"),
        (0.12, 1.5, "cos"),
    ]
    M0 = s["disturbance"]["mass_matrix"]  # [[Mc+Mp, Mp lg], [Mp lg, Ir + Mp lg^2]]
    assert M0[0][0] == pytest.approx(22.1) and M0[0][1] == pytest.approx(0.812)
    assert M0[1][1] == pytest.approx(0.14 + 4.06 * 0.04)
    if name == "paper-s2":
        assert s["disturbance"]["type"] == "paper-random" and s["disturbance"]["random_gain"] == 0.8
        assert s["actuator_fault"]["sinusoids"][0]["amplitude"] == 0.9
    else:
        assert s["disturbance"]["type"] == "paper" and s["actuator_fault"]["sinusoids"] == []


def test_resolved_scenario_validates_to_itself():
    s = load_scenario(SCENARIOS / "paper-s2.toml")
    assert validate_scenario(s, source=s["scenario"]["file"]) == s


def test_defaults(tmp_path):
    s = load_scenario(_write(tmp_path, MINIMAL))
    assert s["simulation"]["start"] == 0.0 and s["disturbance"]["type"] == "none"
    assert s["metrics"] == {"tolerance_e_d": 0.02, "tolerance_e_theta": 0.02, "steady_start": 20.0}
    assert s["controller"] == {"method": "lqr"}
    assert s["scenario"]["name"] == "x"


def test_step_not_positive(tmp_path):
    msg = _error(tmp_path, MINIMAL.replace("step = 0.001", "step = -0.001"))
    assert msg.endswith("[simulation].step = -0.001: expected a number > 0")
    msg = _error(tmp_path, MINIMAL.replace("step = 0.001", "step = 0"))
    assert "[simulation].step = 0: expected a number > 0" in msg


def test_stop_not_after_start(tmp_path):
    msg = _error(tmp_path, MINIMAL.replace("stop = 1.0", "stop = 1.0\nstart = 2.0"))
    assert "[simulation].stop = 1.0: expected a number > [simulation].start = 2.0" in msg
    msg = _error(tmp_path, MINIMAL.replace("stop = 1.0", "stop = 0.0"))
    assert "[simulation].stop = 0.0: expected a number > [simulation].start = 0.0" in msg


def test_nan_and_inf_rejected(tmp_path):
    msg = _error(tmp_path, MINIMAL.replace("stop = 1.0", "stop = nan"))
    assert msg.endswith("[simulation].stop = nan: expected a finite number")
    msg = _error(tmp_path, MINIMAL + "[actuator_fault]\nbias = inf\n")
    assert msg.endswith("[actuator_fault].bias = inf: expected a finite number")
    # a bounded key says the bound once, and that it must be finite, once
    msg = _error(tmp_path, MINIMAL, ["simulation.step=nan"])
    assert msg.endswith("[simulation].step = nan (from --set): expected a finite number > 0")
    msg = _error(tmp_path, MINIMAL, ["simulation.step=-inf"])
    assert msg.endswith("[simulation].step = -inf (from --set): expected a finite number > 0")


def test_unknown_keys(tmp_path):
    msg = _error(tmp_path, MINIMAL.replace("step = 0.001", "step = 0.001\nstpo = 3"))
    assert "[simulation].stpo: unknown key; expected one of: start, stop, step" in msg
    msg = _error(tmp_path, MINIMAL + "[plotting]\nx = 1\n")
    assert "[plotting]: unknown key" in msg
    msg = _error(tmp_path, MINIMAL + "[design.parameters]\nmass = 3.0\n")
    assert "[design.parameters].mass: unknown key" in msg


def test_wrong_types(tmp_path):
    msg = _error(tmp_path, MINIMAL.replace("step = 0.001", 'step = "fast"'))
    assert '[simulation].step = "fast": expected a number > 0, got a string' in msg
    msg = _error(tmp_path, MINIMAL + "[plant]\nfmi = 2.0\n")
    assert "[plant].fmi = 2.0: expected an integer in {2, 3}" in msg
    msg = _error(tmp_path, MINIMAL + "[plant]\nfmi = 4\n")
    assert "[plant].fmi = 4: expected an integer in {2, 3}" in msg
    msg = _error(tmp_path, MINIMAL + '[disturbance]\ntype = "storm"\n')
    assert '[disturbance].type = "storm": expected one of "none", "paper", "paper-random"' in msg
    msg = _error(tmp_path, MINIMAL + "[disturbance]\nseed = -1\n")
    assert "[disturbance].seed = -1: expected an integer >= 0" in msg
    msg = _error(tmp_path, MINIMAL + "[output]\nfigures = 1\n")
    assert "[output].figures = 1: expected a boolean" in msg
    msg = _error(tmp_path, MINIMAL + "[design.parameters]\nMc = -1.0\n")
    assert "[design.parameters].Mc = -1.0: expected a number > 0" in msg
    msg = _error(tmp_path, MINIMAL + "[actuator_fault]\nerror_gains = [0.2, 0.0]\n")
    assert "[actuator_fault].error_gains = [0.2, 0.0]: expected an array of 4 numbers" in msg
    msg = _error(tmp_path, MINIMAL + "[reference]\nterms = [{ amplitude = 1.0, angular_frequency = -2.0 }]\n")
    assert "[reference].terms[0].angular_frequency = -2.0: expected a number >= 0" in msg


def test_missing_required(tmp_path):
    msg = _error(tmp_path, MINIMAL.replace("step = 0.001", ""))
    assert "[simulation].step: missing" in msg
    msg = _error(tmp_path, MINIMAL.replace('[controller]\nmethod = "lqr"', ""))
    assert "[controller]: missing" in msg
    msg = _error(tmp_path, MINIMAL + '[design]\nsource = "matrices"\n')
    assert '[design].A: missing; required when [design].source = "matrices"' in msg


def test_step_must_divide_the_interval(tmp_path):
    msg = _error(tmp_path, MINIMAL.replace("step = 0.001", "step = 0.3"))
    assert "[simulation].step = 0.3: (stop - start) / step" in msg and "whole number of steps" in msg


def test_disturbance_needs_mass_matrix_without_parameters(tmp_path):
    text = MINIMAL + (
        '[design]\nsource = "matrices"\nA = [[0,0,1,0],[0,0,0,1],[0,1,-2,0],[0,-29,6,0]]\n'
        'B = [[0], [0], [0.05], [-0.13]]\n[disturbance]\ntype = "paper"\n'
    )
    msg = _error(tmp_path, text)
    assert "[disturbance].mass_matrix: missing" in msg
    s = load_scenario(_write(tmp_path, text + "mass_matrix = [[22.1, 0.8], [0.8, 0.3]]\n", "ok.toml"))
    assert s["design"]["B"] == [0.0, 0.0, 0.05, -0.13] and s["design"]["parameters"] is None
    assert validate_scenario(s, source=s["scenario"]["file"]) == s
    # physical parameters given explicitly: M0 from them, whatever the model's source
    s = load_scenario(_write(tmp_path, text + "[design.parameters]\nMc = 10.0\nMp = 2.0\nlg = 0.5\nIr = 0.1\n", "p.toml"))
    assert s["disturbance"]["mass_matrix"] == [[12.0, 1.0], [1.0, 0.1 + 2.0 * 0.25]]
    assert validate_scenario(s, source=s["scenario"]["file"]) == s
    none = load_scenario(_write(tmp_path, text.replace('type = "paper"', 'type = "none"'), "n.toml"))
    assert none["disturbance"]["mass_matrix"] is None
    assert validate_scenario(none, source=none["scenario"]["file"]) == none


def test_paths_relative_to_scenario_file(tmp_path):
    sub = tmp_path / "cases"
    sub.mkdir()
    s = load_scenario(_write(sub, MINIMAL + '[plant]\nfmu = "../plants/vendor.fmu"\nmapping = "map.toml"\n'))
    assert s["plant"]["fmu"] == str((tmp_path / "plants" / "vendor.fmu").resolve())
    assert s["plant"]["mapping"] == str((sub / "map.toml").resolve())


def test_overrides_parsed_and_validated(tmp_path):
    path = _write(tmp_path, MINIMAL)
    s = load_scenario(path, ["simulation.stop=2.5", "controller.method=smc", "controller.H=[1, 2, 3, 4]",
                             'plant.parameters.Mc=20', "disturbance.type=paper"])  # fmt: skip
    assert s["simulation"]["stop"] == 2.5
    assert s["controller"] == {"method": "smc", "H": [1, 2, 3, 4]}
    assert s["plant"]["parameters"]["Mc"] == 20
    assert s["disturbance"]["type"] == "paper"
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, ["simulation.step=-1"])
    assert str(info.value) == f"{path}: [simulation].step = -1 (from --set): expected a number > 0"
    with pytest.raises(ScenarioError, match="unknown key"):
        load_scenario(path, ["simulation.stpo=1"])
    with pytest.raises(ScenarioError, match="expected key.path=value"):
        parse_override("simulation.stop")
    with pytest.raises(ScenarioError, match="empty part"):
        parse_override("simulation..stop=1")
    with pytest.raises(ScenarioError, match="not a table"):
        apply_overrides({"simulation": {"stop": 1.0}}, ["simulation.stop.x=1"])
    assert parse_override("metrics.steady_start = nan")[1] != parse_override("metrics.steady_start = nan")[1]
    assert math.isnan(parse_override("a=nan")[1])


def test_bad_toml_and_missing_file(tmp_path):
    msg = _error(tmp_path, "[simulation\nstop = 1")
    assert "not valid TOML" in msg
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "absent.toml")
