"""Scenario validation: every shipped file loads; bad values give precise messages."""

import math
from pathlib import Path

import pytest

from cosim.errors import ScenarioError
from cosim.loop.blocks import Sinusoid
from cosim.scenario import apply_overrides, load_scenario, n_steps, parse_override, validate_scenario

ROOT = Path(__file__).resolve().parents[2]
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
    sim = s.simulation
    assert (sim.start, sim.stop, sim.step) == (0.0, 60.0, 0.001)
    assert n_steps(s) == 60000 == sim.n_steps
    assert s.plant.initial_state == {"d": 0.12, "theta": 0.34, "d_dot": 0.23, "theta_dot": 0.19}
    assert s.plant.parameters["g"] == 9.8 and s.design.parameters["g"] == 9.8
    assert s.plant.fmu is None
    assert s.actuator_fault.bias == 0.4 and s.actuator_fault.error_gains == (0.2, 0.0, 0.0, 0.0)
    terms = s.reference.terms
    assert [(t.amplitude, t.angular_frequency, t.function) for t in terms] == [
        (0.5, 2.0, "sin"),
        (0.12, 1.5, "cos"),
    ]
    M0 = s.disturbance.mass_matrix  # [[Mc+Mp, Mp lg], [Mp lg, Ir + Mp lg^2]]
    assert M0[0][0] == pytest.approx(22.1) and M0[0][1] == pytest.approx(0.812)
    assert M0[1][1] == pytest.approx(0.14 + 4.06 * 0.04)
    if name == "paper-s2":
        assert s.disturbance.type == "paper-random" and s.disturbance.random_gain == 0.8
        assert s.actuator_fault.sinusoids[0] == Sinusoid(0.9, 0.3, 0.0, "sin")
    else:
        assert s.disturbance.type == "paper" and s.actuator_fault.sinusoids == ()


def test_resolved_scenario_validates_to_itself():
    s = load_scenario(SCENARIOS / "paper-s2.toml")
    assert validate_scenario(s.to_dict(), source=s.info.file) == s


def test_defaults(tmp_path):
    s = load_scenario(_write(tmp_path, MINIMAL))
    assert s.simulation.start == 0.0 and s.disturbance.type == "none"
    assert (s.metrics.tolerance_e_d, s.metrics.tolerance_e_theta, s.metrics.steady_start) == (0.02, 0.02, 20.0)
    assert s.controller.to_dict() == {"method": "lqr"}
    assert s.name == "x"
    # the paper's reference and disturbance constants are the defaults
    assert [(t.amplitude, t.angular_frequency, t.function) for t in s.reference.terms] == [
        (0.5, 2.0, "sin"),
        (0.12, 1.5, "cos"),
    ]
    assert (s.disturbance.amplitudes, s.disturbance.coefficients, s.disturbance.random_gain) == (
        (0.45, 0.15),
        (0.6, 0.8),
        0.8,
    )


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


@pytest.mark.parametrize(
    "start, stop, step, steps",
    # (stop - start) / step in float64: 6.999999999999999, 2.9999999999999996, 1.9999999999999998,
    # 22.999999999999996, 2.9999999999999996: the nearest integer is the number of steps, not the truncation
    [(0.0, 0.7, 0.1, 7), (0.0, 0.3, 0.1, 3), (0.1, 0.3, 0.1, 2), (0.0, 2.3, 0.1, 23), (0.0, 0.6, 0.2, 3)],
)
def test_a_span_that_divides_only_to_rounding_has_its_whole_number_of_steps(tmp_path, start, stop, step, steps):
    text = MINIMAL.replace("stop = 1.0\nstep = 0.001", f"start = {start}\nstop = {stop}\nstep = {step}")
    sim = load_scenario(_write(tmp_path, text)).simulation
    assert (sim.start, sim.stop, sim.step) == (start, stop, step)
    assert sim.n_steps == steps and isinstance(sim.n_steps, int)


def test_disturbance_needs_mass_matrix_without_parameters(tmp_path):
    text = MINIMAL + (
        '[design]\nsource = "matrices"\nA = [[0,0,1,0],[0,0,0,1],[0,1,-2,0],[0,-29,6,0]]\n'
        'B = [[0], [0], [0.05], [-0.13]]\n[disturbance]\ntype = "paper"\n'
    )
    msg = _error(tmp_path, text)
    assert "[disturbance].mass_matrix: missing" in msg
    s = load_scenario(_write(tmp_path, text + "mass_matrix = [[22.1, 0.8], [0.8, 0.3]]\n", "ok.toml"))
    assert s.design.B == (0.0, 0.0, 0.05, -0.13) and s.design.parameters is None
    assert validate_scenario(s.to_dict(), source=s.info.file) == s
    # physical parameters given explicitly: M0 from them, whatever the model's source
    s = load_scenario(
        _write(tmp_path, text + "[design.parameters]\nMc = 10.0\nMp = 2.0\nlg = 0.5\nIr = 0.1\n", "p.toml")
    )
    assert s.disturbance.mass_matrix == ((12.0, 1.0), (1.0, 0.1 + 2.0 * 0.25))
    assert validate_scenario(s.to_dict(), source=s.info.file) == s
    none = load_scenario(_write(tmp_path, text.replace('type = "paper"', 'type = "none"'), "n.toml"))
    assert none.disturbance.mass_matrix is None
    assert validate_scenario(none.to_dict(), source=none.info.file) == none


def test_paths_relative_to_scenario_file(tmp_path):
    sub = tmp_path / "cases"
    sub.mkdir()
    (sub / "map.toml").write_text(
        '[inputs]\nu = "F"\n[outputs]\nd = {variable = "x_mm", scale = 0.001}\n'
        'theta = "th"\nd_dot = "v"\ntheta_dot = "w"\n'
    )
    s = load_scenario(_write(sub, MINIMAL + '[plant]\nfmu = "../plants/vendor.fmu"\nmapping = "map.toml"\n'))
    assert s.plant.fmu == str((tmp_path / "plants" / "vendor.fmu").resolve())
    assert s.plant.mapping_file == str((sub / "map.toml").resolve())
    # read on load by the FMI layer's PlantMapping
    assert s.plant.mapping.outputs["d"].variable == "x_mm" and s.plant.mapping.outputs["d"].scale == 0.001


def test_overrides_parsed_and_validated(tmp_path):
    path = _write(tmp_path, MINIMAL)
    s = load_scenario(
        path,
        [
            "simulation.stop=2.5",
            "controller.method=smc",
            "controller.E=[1, 2, 3, 4]",
            "plant.parameters.Mc=20",
            "disturbance.type=paper",
        ],
    )
    assert s.simulation.stop == 2.5
    assert s.controller.to_dict() == {"method": "smc", "E": [1, 2, 3, 4]}
    assert s.plant.parameters["Mc"] == 20
    assert s.disturbance.type == "paper"
    assert s.info.overrides[0] == "simulation.stop=2.5"
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, ["simulation.step=-1"])
    assert str(info.value) == f"{path}: [simulation].step = -1 (from --set): expected a number > 0"
    with pytest.raises(ScenarioError, match="unknown key"):
        load_scenario(path, ["simulation.stpo=1"])
    with pytest.raises(ScenarioError, match=r"expected key\.path=value"):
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


PAPER_S1 = SCENARIOS / "paper-s1.toml"


def test_misspelt_keys_name_the_closest_ones(tmp_path):
    msg = _error(tmp_path, MINIMAL.replace("step = 0.001", "step = 0.001\nstpo = 3"))
    assert msg.endswith(
        "[simulation].stpo: unknown key; expected one of: start, stop, step, coupling; closest matches: stop, step"
    )
    msg = _error(tmp_path, MINIMAL + "[metrics]\ntolerance_ed = 0.1\n")
    assert msg.endswith("; closest matches: tolerance_e_d, tolerance_e_theta")
    msg = _error(tmp_path, MINIMAL.replace('method = "lqr"', 'method = "lqr"\nRR = 0.1'))
    assert msg.endswith(
        '[controller].RR = 0.1: unknown option of method "lqr"; expected one of: Q, R; closest match: R'
    )
    msg = _error(tmp_path, MINIMAL.replace('method = "lqr"', 'method = "proposd"'))
    assert '[controller].method = "proposd": expected one of "proposed", ' in msg
    assert msg.split("; closest match")[1].lstrip("es: ").startswith("proposed")


def test_controller_options_checked_on_load_by_the_option_specs(tmp_path):
    msg = _error(tmp_path, MINIMAL.replace('method = "lqr"', 'method = "lqr"\nR = -1.0'))
    assert msg.endswith('[controller].R = -1.0: expected a finite number > 0.0 (option of method "lqr")')
    msg = _error(tmp_path, MINIMAL, ["controller.R=0"])
    assert "[controller].R = 0 (from --set): expected a finite number > 0.0" in msg


def test_set_cannot_switch_a_method_whose_options_differ_but_unset_and_tables_can():
    with pytest.raises(ScenarioError) as info:
        load_scenario(PAPER_S1, ["controller.method=lqr"])
    message = str(info.value)
    assert message.startswith(
        f'{PAPER_S1}: [controller].H = "lmi": unknown option of method "lqr"; expected one of: Q, R'
    )
    assert message.endswith(
        "(to switch the method, drop the old one's options: --unset controller.H, "
        "or replace the table: --set 'controller={method = \"lqr\"}')"
    )
    by_table = load_scenario(PAPER_S1, ['controller={method = "lqr", R = 0.01}'])
    assert by_table.controller.method == "lqr" and dict(by_table.controller.options) == {"R": 0.01}
    by_unset = load_scenario(PAPER_S1, ["controller.method=lqr"], unset=["controller.H"])
    assert by_unset.controller.to_dict() == {"method": "lqr"}
    assert by_unset.info.unset == ("controller.H",) and by_unset.info.overrides == ("controller.method=lqr",)
    # a removed table takes its defaults; unset runs before every --set
    s = load_scenario(PAPER_S1, ["controller.method=lqr"], unset=["controller", "disturbance"])
    assert s.controller.to_dict() == {"method": "lqr"} and s.disturbance.type == "none"


def test_unset_of_a_missing_key_names_the_closest_ones():
    with pytest.raises(ScenarioError) as info:
        load_scenario(PAPER_S1, unset=["controller.HH"])
    assert str(info.value) == f"{PAPER_S1}: --unset 'controller.HH': controller has no key 'HH'; closest matches: H"
    with pytest.raises(ScenarioError, match="the top level has no key 'nothing'"):
        load_scenario(PAPER_S1, unset=["nothing"])
    with pytest.raises(ScenarioError, match="empty part"):
        load_scenario(PAPER_S1, unset=["controller..H"])


def test_disturbance_values_checked_by_the_loader_not_by_the_block(tmp_path):
    base = MINIMAL + "[disturbance]\n"
    assert '[disturbance].type = "storm": expected one of' in _error(tmp_path, base + 'type = "storm"\n')
    msg = _error(tmp_path, base + 'type = "paper"\nmass_matrix = [[1.0, 2.0]]\n')
    assert "[disturbance].mass_matrix = [[1.0, 2.0]]: expected a 2x2 array of arrays of numbers" in msg
    msg = _error(tmp_path, base + "amplitudes = [0.45]\n")
    assert msg.endswith("[disturbance].amplitudes = [0.45]: expected an array of 2 numbers")
    msg = _error(tmp_path, base + "coefficients = [0.6, nan]\n")
    assert msg.endswith("[disturbance].coefficients[1] = nan: expected a finite number")
    msg = _error(tmp_path, base + "random_gain = inf\n")
    assert msg.endswith("[disturbance].random_gain = inf: expected a finite number")
    assert "[disturbance].seed = -1: expected an integer >= 0" in _error(tmp_path, base + "seed = -1\n")
    assert "[disturbance].friction = -2.0: expected a number >= 0" in _error(tmp_path, base + "friction = -2.0\n")
    msg = _error(tmp_path, base + "friction_velocity = 0.0\n")
    assert "[disturbance].friction_velocity = 0.0: expected a number > 0" in msg
    assert "closest match: friction" in _error(tmp_path, base + "fricton = 2.0\n")


def test_initial_state_parameters_table_is_refused_pointing_to_the_mapping(tmp_path):
    msg = _error(tmp_path, MINIMAL + "[plant.initial_state_parameters]\nd = {variable = 'x0', scale = 0.001}\n")
    assert "[plant.initial_state_parameters]: is no longer used: the initial state now goes through the mapping" in msg
    assert "name them in the mapping file's [initial_state] table" in msg
    assert "otherwise the start value of the FMU variable that the mapping's [outputs] names" in msg


VENDOR_OUTPUTS = """mapping = { inputs = { u = "F" }, outputs = { d = { variable = "x_mm", scale = 0.001 }, \
theta = { variable = "phi_deg", scale = 0.017453292519943295, offset = 0.5 }, d_dot = "v", theta_dot = "w" }, \
parameters = { m_cart = 18.04 } }
"""


def test_initial_state_sets_the_start_values_of_the_mapped_outputs(tmp_path):
    """SI = scale * fmu + offset, so fmu = (SI - offset) / scale for each state."""
    s = load_scenario(
        _write(
            tmp_path,
            MINIMAL + "[plant]\n" + VENDOR_OUTPUTS + "[plant.initial_state]\nd = 0.1\ntheta = 0.3\n",
            "ok.toml",
        )
    )
    values = s.plant.start_values()
    assert values == {
        "x_mm": pytest.approx(100.0, rel=1e-15),
        "phi_deg": pytest.approx((0.3 - 0.5) * 180 / math.pi, rel=1e-15),
    }
    # our FMU (no mapping): the state outputs themselves, in SI
    s = load_scenario(_write(tmp_path, MINIMAL + "[plant.initial_state]\ntheta = 0.3\nd_dot = -0.1\n", "own.toml"))
    assert s.plant.start_values() == {"theta": 0.3, "d_dot": -0.1}


VENDOR_START_MAPPING = ROOT / "tests" / "fixtures" / "vendor_start" / "mapping.toml"


def test_initial_state_sets_the_parameters_the_mapping_names(tmp_path):
    """The mapping's [initial_state]: phi_start = theta / (-pi/180) deg, s_start = d / 0.001 mm."""
    text = MINIMAL + f"[plant]\nmapping = '{VENDOR_START_MAPPING}'\n[plant.initial_state]\nd = 0.1\ntheta = 0.3\n"
    s = load_scenario(_write(tmp_path, text, "start.toml"))
    assert s.plant.start_values() == {
        "s_start": pytest.approx(100.0, rel=1e-15),
        "phi_start": pytest.approx(-0.3 * 180 / math.pi, rel=1e-15),
    }
    assert s.plant.start_value_sources()["phi_start"] == (
        "[plant.initial_state].theta = 0.3 (SI; FMU variable 'phi_start', which the mapping's initial_state.theta "
        "names, in its units)"
    )
    # a state the table leaves out keeps the rule of the outputs: the start value of its output
    partial = VENDOR_OUTPUTS.replace(
        "parameters = { m_cart = 18.04 } }", 'parameters = { m_cart = 18.04 }, initial_state = { d_dot = "v0" } }'
    )
    s = load_scenario(
        _write(tmp_path, MINIMAL + "[plant]\n" + partial + "[plant.initial_state]\nd = 0.1\nd_dot = 2.0\n")
    )
    assert s.plant.start_values() == {"x_mm": pytest.approx(100.0, rel=1e-15), "v0": 2.0}
    # the mapping's own [parameters] and [plant.initial_state] on one parameter: refused, naming both
    both = partial.replace("m_cart = 18.04", "v0 = 1.0")
    msg = _error(tmp_path, MINIMAL + "[plant]\n" + both + "[plant.initial_state]\nd_dot = 2.0\n")
    assert (
        "FMU variable 'v0' is set in two places: the mapping's [parameters].v0 (the inline [plant].mapping) (= 1.0) "
        "and [plant.initial_state].d_dot = 2.0 (SI; FMU variable 'v0', which the mapping's initial_state.d_dot names"
    ) in msg


def test_one_fmu_variable_set_in_two_places_is_refused_naming_both(tmp_path):
    msg = _error(tmp_path, MINIMAL + "[plant.initial_state]\nd = 0.1\n[plant.parameters]\nd = 0.2\n")
    assert (
        "FMU variable 'd' is set in two places: [plant.parameters].d (= 0.2) and [plant.initial_state].d = 0.1"
    ) in msg
    msg = _error(tmp_path, MINIMAL + "[plant]\n" + VENDOR_OUTPUTS + "[plant.parameters]\nm_cart = 20.0\n")
    assert (
        "FMU variable 'm_cart' is set in two places: the mapping's [parameters].m_cart "
        "(the inline [plant].mapping) (= 18.04) and [plant.parameters].m_cart (= 20.0)"
    ) in msg
    msg = _error(
        tmp_path, MINIMAL + "[plant]\n" + VENDOR_OUTPUTS.replace("m_cart", "x_mm") + "[plant.initial_state]\nd = 0.1\n"
    )
    assert "FMU variable 'x_mm' is set in two places: the mapping's [parameters].x_mm" in msg
    assert "[plant.initial_state].d = 0.1 (SI; the start value of 'x_mm', which outputs.d maps" in msg
    msg = _error(
        tmp_path, MINIMAL + "[plant.parameters]\nMc = 5.0\n", ["plant.initial_state.d=0.1", "plant.parameters.d=0.3"]
    )
    assert msg.endswith("set it in one place only (from --set)")


@pytest.mark.parametrize("name", ["paper-s1", "paper-s2", "paper-s1-paper-gains", "bias-only"])
def test_to_toml_loads_back_to_the_same_scenario(tmp_path, name):
    s = load_scenario(SCENARIOS / f"{name}.toml", ["simulation.stop=2"])
    path = tmp_path / "scenario.toml"
    path.write_text(s.to_toml(header="a comment"))
    again = load_scenario(path)
    assert again.info.file == str(path.resolve())
    strip = dict(file=None, overrides=(), unset=())
    import dataclasses

    assert dataclasses.replace(again, info=dataclasses.replace(again.info, **strip)) == dataclasses.replace(
        s, info=dataclasses.replace(s.info, **strip)
    )
    assert path.read_text().startswith("# a comment\n")


def test_scenario_is_frozen_and_replace_makes_variants():
    import dataclasses
    import pickle

    from cosim.scenario import ControllerSettings

    s = load_scenario(PAPER_S1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.simulation.stop = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        s.plant.parameters["Mc"] = 1.0  # type: ignore[index]
    lqr = dataclasses.replace(s, controller=ControllerSettings("lqr"))
    assert lqr.controller.method == "lqr" and s.controller.method == "proposed" and lqr.plant is s.plant
    assert pickle.loads(pickle.dumps(lqr)) == lqr
