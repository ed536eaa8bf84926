"""The open-loop controller (issue 12): u(t) forms against closed forms, bad options named,
and the plant's step and table responses through the FMU against solve_ivp of plant.md's eq. (1)."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controller import (
    PAPER_PARAMETERS,
    ControllerConfigError,
    linear_model,
    make_controller,
)
from cosim.report import load_run_folder
from cosim.run.scenario_run import run_scenario
from cosim.scenario import load_scenario

A, B = linear_model(**PAPER_PARAMETERS)
STEP_SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "step-response.toml"


def _controller(u):
    return make_controller("open-loop", A=A, B=B, h=1e-3, options={"u": u})


def test_constant_step_and_sinusoids():
    assert _controller(2.5).step(3.0, np.zeros(4)) == 2.5
    step = _controller({"step_time": 1.0, "before": -1.0, "after": 2.0})
    assert [step.step(t, np.zeros(4)) for t in (0.0, 0.999, 1.0, 5.0)] == [-1.0, -1.0, 2.0, 2.0]
    waves = _controller(
        {
            "offset": 0.1,
            "terms": [
                {"amplitude": 0.5, "angular_frequency": 2.0},
                {"amplitude": 0.12, "angular_frequency": 1.5, "function": "cos", "phase": 0.3},
            ],
        }
    )
    for t in (0.0, 0.7, 3.1):
        assert waves.step(t, np.ones(4)) == pytest.approx(
            0.1 + 0.5 * math.sin(2 * t) + 0.12 * math.cos(1.5 * t + 0.3), abs=1e-15
        )
    assert step.signal_names == () and step.report()["input"]["kind"] == "step"


def test_table_zoh_and_linear(tmp_path):
    table = tmp_path / "u.csv"
    table.write_text("time,u\n0.0,1.0\n0.5,-2.0\n1.5,3.0\n")
    zoh = _controller({"csv": str(table), "interpolation": "zoh"})
    linear = _controller({"csv": str(table), "interpolation": "linear"})
    assert [zoh.step(t, None) for t in (0.0, 0.49, 0.5, 1.0, 1.5, 9.0)] == [1.0, 1.0, -2.0, -2.0, 3.0, 3.0]
    assert linear.step(0.25, None) == pytest.approx(-0.5) and linear.step(1.0, None) == pytest.approx(0.5)
    assert linear.step(-1.0, None) == 1.0 and linear.step(9.0, None) == 3.0


@pytest.mark.parametrize(
    "u, message",
    [
        ("big", "controller option u = 'big'"),
        ({"step_time": 1.0}, "expected {step_time, before, after}"),
        ({"step_time": 1.0, "before": 0.0, "after": math.inf}, "u.after = inf: expected a finite number"),
        ({"terms": [{"amplitude": 1.0}]}, "u.terms[0]"),
        ({"csv": "missing.csv"}, "u.csv = 'missing.csv': cannot be read"),
        ({"csv": "x.csv", "interpolation": "cubic"}, "u.interpolation = 'cubic': expected 'zoh' or 'linear'"),
    ],
)
def test_bad_input_options_are_named(u, message):
    with pytest.raises(ControllerConfigError) as exc:
        _controller(u)
    assert message in str(exc.value)


def test_bad_table_rows_are_named(tmp_path):
    table = tmp_path / "u.csv"
    table.write_text("time,u\n0.0,1.0\n0.0,2.0\n")
    with pytest.raises(ControllerConfigError, match=r"line 3: time = 0.0: expected times strictly increasing"):
        _controller({"csv": str(table)})
    table.write_text("t,force\n0,1\n")
    with pytest.raises(ControllerConfigError, match="expected columns 'time' and 'u'"):
        _controller({"csv": str(table)})


@pytest.mark.parametrize(
    "u, message",
    [
        ("{ step_time = 1.0, before = 0.0, afterr = 2.0 }", "expected {step_time, before, after}"),
        ('{ csv = "missing.csv" }', "missing.csv': cannot be read"),
    ],
)
def test_bad_input_in_a_scenario_file_is_exit_2_naming_the_file_and_key(tmp_path, capsys, u, message):
    """Not a traceback: the scenario loader turns the input parser's error into a ScenarioError."""
    from cosim.cli.parser import main

    scenario_file = tmp_path / "s.toml"
    scenario_file.write_text(
        f'simulation = {{ stop = 1.0, step = 0.01 }}\n[controller]\nmethod = "open-loop"\nu = {u}\n'
    )
    assert main(["run", str(scenario_file), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{scenario_file}: [controller].u" in err and message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def _eq1(x, u, p):
    """plant.md eq. (1) with F_dist = tau_dist = 0, written here from the spec."""
    _d, theta, d_dot, theta_dot = x
    mass = np.array(
        [
            [p["Mc"] + p["Mp"], p["Mp"] * p["lg"] * math.cos(theta)],
            [p["Mp"] * p["lg"] * math.cos(theta), p["Ir"] + p["Mp"] * p["lg"] ** 2],
        ]
    )
    forces = np.array(
        [
            u - p["eta_c"] * d_dot + p["Mp"] * p["lg"] * theta_dot**2 * math.sin(theta),
            -p["eta_p"] * theta_dot - p["Mp"] * p["g"] * p["lg"] * math.sin(theta),
        ]
    )
    return np.concatenate([[d_dot, theta_dot], np.linalg.solve(mass, forces)])


def _reference(times, pieces, p):
    """solve_ivp (DOP853, rtol 1e-11) of eq. (1) from rest under a piecewise-constant u."""
    x = np.zeros(4)
    out = np.empty((times.size, 4))
    out[0] = x
    bounds = [start for start, _ in pieces] + [times[-1]]
    for (start, u), stop in zip(pieces, bounds[1:], strict=True):
        inside = (times > start + 1e-12) & (times <= stop + 1e-12)
        sol = solve_ivp(
            lambda t, y, u=u: _eq1(y, u, p),
            (start, stop),
            x,
            method="DOP853",
            rtol=1e-11,
            atol=1e-13,
            t_eval=np.clip(times[inside], start, stop),
            dense_output=True,
        )
        out[inside] = sol.y.T
        x = sol.sol(stop)
    return out


PLANT = dict(Mc=18.04, Mp=4.06, lg=0.2, Ir=0.14, eta_c=44.84, eta_p=0.0015, g=9.81)  # plant.md defaults


@pytest.mark.slow
def test_step_response_scenario_against_solve_ivp(tmp_path):
    """The four-line scenario, shortened: d, theta, and their rates match eq. (1) integrated by scipy."""
    scenario = load_scenario(
        STEP_SCENARIO, ["simulation.stop=3.0", "simulation.step=0.01", "output.figures=false", "output.report=false"]
    )
    run_scenario(scenario, tmp_path, progress=False)
    run = load_run_folder(tmp_path)
    t = run.data["time"]
    assert np.all(run.data["u"][t < 1.0 - 1e-9] == 0.0) and np.all(run.data["u"][t >= 1.0 - 1e-9] == 2.0)
    expected = _reference(t, [(0.0, 0.0), (1.0, 2.0)], PLANT)
    for i, name in enumerate(("d", "theta", "d_dot", "theta_dot")):
        np.testing.assert_allclose(run.data[name], expected[:, i], atol=1e-7, rtol=0, err_msg=name)
    assert abs(run.data["d_dot"][-1]) > 0.02  # the cart moves: not a trivially-zero comparison


@pytest.mark.slow
def test_table_input_through_the_fmu_against_solve_ivp(tmp_path):
    (tmp_path / "u.csv").write_text("time,u\n0.0,1.5\n0.5,-2.0\n1.2,3.0\n")
    scenario_file = tmp_path / "s.toml"
    scenario_file.write_text(
        'simulation = { stop = 2.0, step = 0.01 }\n[controller]\nmethod = "open-loop"\n'
        'u = { csv = "u.csv", interpolation = "zoh" }\n[output]\nfigures = false\nreport = false\n'
    )
    run_scenario(load_scenario(scenario_file), tmp_path / "out", progress=False)  # csv relative to the scenario file
    run = load_run_folder(tmp_path / "out")
    expected = _reference(run.data["time"], [(0.0, 1.5), (0.5, -2.0), (1.2, 3.0)], PLANT)
    np.testing.assert_allclose(run.data["theta"], expected[:, 1], atol=1e-7, rtol=0)
    np.testing.assert_allclose(run.data["d"], expected[:, 0], atol=1e-7, rtol=0)
