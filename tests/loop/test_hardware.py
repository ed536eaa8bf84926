"""The hardware blocks (issue 13) on our FMU, each against an independent reference.

Every closed-loop run here is replayed: the recorded force ``u_tilde`` and the
disturbance are fed to scipy's solve_ivp of plant.md's eq. (1)
(:mod:`vendor_plant.reference`, written from the spec) and must give the recorded
true states. The block checks use only the recorded columns and numpy.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from vendor_plant.reference import simulate_piecewise

from cosim.errors import ScenarioError
from cosim.loop.master import Master
from cosim.run.scenario_run import run_scenario
from cosim.scenario import load_scenario, validate_scenario

H_STEP = 1e-3
N_STEPS = 400
Z0 = [0.12, 0.34, 0.23, 0.19]
STATES = ["d", "theta", "d_dot", "theta_dot"]
MEASURED = [f"{n}_meas" for n in STATES]


def _raw(hardware: dict, *, controller: dict | None = None, fault: dict | None = None) -> dict:
    return {
        "scenario": {"name": "hardware-test"},
        "simulation": {"start": 0.0, "stop": N_STEPS * H_STEP, "step": H_STEP},
        "plant": {"fmi": 2, "initial_state": dict(zip(STATES, Z0, strict=True))},
        "disturbance": {"type": "paper-random", "seed": 7},
        "actuator_fault": fault if fault is not None else {"bias": 0.4, "error_gains": [0.2, 0.0, 0.0, 0.0]},
        "controller": controller or {"method": "lqr"},
        "hardware": hardware,
        "output": {"figures": False},
    }


def _run(tmp_path, hardware: dict, name: str = "run", **kw) -> tuple[pd.DataFrame, dict]:
    out = tmp_path / name
    run_scenario(validate_scenario(_raw(hardware, **kw)), out, progress=False)
    return pd.read_csv(out / "timeseries.csv"), json.loads((out / "metadata.json").read_text())


def _assert_replay(df: pd.DataFrame) -> None:
    """The recorded applied inputs through solve_ivp of eq. (1) give the recorded states."""
    inputs = df[["u_tilde", "F_dist", "tau_dist"]].to_numpy()[:-1]  # the last row is never applied
    reference = simulate_piecewise(Z0, H_STEP, inputs)
    recorded = df[STATES].to_numpy()
    scale = np.maximum(1.0, np.abs(reference).max(axis=0))
    assert np.max(np.abs(recorded - reference) / scale) < 1e-7


@pytest.fixture(scope="module")
def _fmu(fmu2_path):
    return fmu2_path


def test_ideal_hardware_adds_nothing(tmp_path, _fmu):
    scenario = validate_scenario(_raw({}))
    assert scenario.hardware.is_identity
    df, meta = _run(tmp_path, {})
    assert not set([*MEASURED, "u_delayed", "u_demand"]) & set(df.columns)
    assert np.array_equal(df["u_tilde"], df["u"] + df["xi_a"])
    assert meta["scenario"]["hardware"]["actuator"]["u_max"] is None


def test_saturation_bounds_the_force_and_passes_it_inside(tmp_path, _fmu):
    u_max = 12.0
    df, meta = _run(tmp_path, {"actuator": {"u_max": u_max}})
    demand, force = df["u_demand"].to_numpy(), df["u_tilde"].to_numpy()
    assert np.array_equal(demand, df["u"] + df["xi_a"])  # no delay: the command itself, plus the fault
    assert np.all(np.abs(force) <= u_max)
    inside, outside = np.abs(demand) <= u_max, np.abs(demand) > u_max
    assert inside.sum() > 50 and outside.sum() > 50  # both regimes are exercised
    assert np.array_equal(force[inside], demand[inside])
    assert np.array_equal(force[outside], u_max * np.sign(demand[outside]))
    assert meta["columns"]["u_demand"]["unit"] == "N" and meta["columns"]["u_delayed"]["description"]
    # u_tilde is not u + xi_a here: its description says what it is
    assert "saturation" in meta["columns"]["u_tilde"]["description"]
    assert meta["scenario"]["hardware"]["actuator"]["u_max"] == u_max
    _assert_replay(df)


def test_rate_limit_from_rest(tmp_path, _fmu):
    rate = 2000.0  # N/s: 2 N per step
    df, _ = _run(tmp_path, {"actuator": {"u_max": 25.0, "rate_max": rate}})
    force, demand = df["u_tilde"].to_numpy(), df["u_demand"].to_numpy()
    steps = np.diff(np.concatenate([[0.0], force]))  # the actuator is at rest before t0
    assert np.all(np.abs(steps) <= rate * H_STEP * (1 + 1e-12))
    assert np.sum(np.isclose(np.abs(steps), rate * H_STEP, rtol=1e-9)) > 5  # the limit is reached
    target = np.clip(demand, -25.0, 25.0)
    free = np.abs(target - np.concatenate([[0.0], force[:-1]])) <= rate * H_STEP
    assert free.sum() > 50 and np.array_equal(force[free], target[free])
    _assert_replay(df)


@pytest.mark.parametrize("delay", [1, 3])
def test_computation_delay_shifts_the_command(tmp_path, _fmu, delay):
    df, _ = _run(tmp_path, {"actuator": {"computation_delay": delay}})
    u, delayed = df["u"].to_numpy(), df["u_delayed"].to_numpy()
    assert np.array_equal(delayed[:delay], np.zeros(delay))  # no command before t0
    assert np.array_equal(delayed[delay:], u[:-delay])
    assert np.array_equal(df["u_tilde"], delayed + df["xi_a"])  # no limits: the delayed command plus the fault
    _assert_replay(df)


NOISE_SD = {"d": 1e-3, "theta": 2e-3, "d_dot": 5e-3, "theta_dot": 3e-2}


def test_noise_statistics_and_seed(tmp_path, _fmu):
    sensors = {"noise_sd": NOISE_SD, "seed": 11}
    df, meta = _run(tmp_path, {"sensors": sensors}, name="a")
    again, _ = _run(tmp_path, {"sensors": sensors}, name="b")
    other, _ = _run(tmp_path, {"sensors": {**sensors, "seed": 12}}, name="c")
    n = len(df)
    for name, sd in NOISE_SD.items():
        noise = (df[f"{name}_meas"] - df[name]).to_numpy()
        # mean ~ N(0, sd^2/n): |mean| < 4.5 sd/sqrt(n); sample sd: relative error ~ 1/sqrt(2n)
        assert abs(noise.mean()) < 4.5 * sd / math.sqrt(n)
        assert abs(noise.std(ddof=1) / sd - 1.0) < 4.5 / math.sqrt(2 * (n - 1))
        assert np.array_equal(df[f"{name}_meas"], again[f"{name}_meas"])  # same seed: same run
        assert not np.array_equal(df[f"{name}_meas"], other[f"{name}_meas"])
    # the outputs' streams are independent: sample correlations at the 1/sqrt(n) level
    noise = np.column_stack([(df[f"{m}_meas"] - df[m]).to_numpy() for m in NOISE_SD])
    corr = np.corrcoef(noise.T)
    assert np.max(np.abs(corr - np.eye(4))) < 4.5 / math.sqrt(n)
    assert meta["seeds"]["sensor_noise"] == 11
    assert meta["columns"]["theta_meas"]["unit"] == "rad"
    _assert_replay(df)


def test_quantisation_to_multiples_of_the_resolution(tmp_path, _fmu):
    resolution = {"d": 1e-4, "theta": 2 * math.pi / 4096}
    df, _ = _run(tmp_path, {"sensors": {"resolution": resolution}})
    for name, q in resolution.items():
        measured = df[f"{name}_meas"].to_numpy()
        counts = measured / q
        assert np.max(np.abs(counts - np.round(counts))) < 1e-9  # whole counts
        assert np.max(np.abs(measured - df[name])) <= q / 2 * (1 + 1e-9)  # the nearest count
        assert len(np.unique(np.round(counts))) > 5
    for name in ("d_dot", "theta_dot"):  # no resolution: exact
        assert np.array_equal(df[f"{name}_meas"], df[name])
    _assert_replay(df)


@pytest.mark.parametrize("delay", [2, 5])
def test_measurement_delay_shifts_the_columns(tmp_path, _fmu, delay):
    df, meta = _run(tmp_path, {"sensors": {"delay_steps": delay}})
    for name in STATES:
        true, measured = df[name].to_numpy(), df[f"{name}_meas"].to_numpy()
        assert np.array_equal(measured[delay:], true[:-delay])
        assert np.array_equal(measured[:delay], np.full(delay, true[0]))
    # the controller (u = H e) acted on the delayed measurement, not the true state
    H = np.asarray(meta["controller"]["report"]["H"])
    e_meas = df[MEASURED].to_numpy() - df[["d_ref", "theta_ref", "d_dot_ref", "theta_dot_ref"]].to_numpy()
    assert np.max(np.abs(df["u"].to_numpy() - e_meas @ H)) < 1e-9
    _assert_replay(df)


def test_proposed_with_all_blocks_keeps_the_bound(tmp_path, _fmu):
    hardware = {
        "actuator": {"u_max": 30.0, "rate_max": 3000.0, "computation_delay": 1},
        "sensors": {"resolution": {"d": 1e-5, "theta": 0.0015}, "noise_sd": {"theta_dot": 0.03}, "seed": 3},
    }
    df, meta = _run(tmp_path, hardware, controller={"method": "proposed", "H": "lqr", "u_max": 30.0})
    assert np.all(np.abs(df["u_tilde"]) <= 30.0) and np.all(np.abs(df["u"]) <= 30.0)
    assert meta["controller"]["report"]["u_max"] == 30.0
    assert list(df.columns[-6:]) == [*MEASURED, "u_delayed", "u_demand"]
    _assert_replay(df)


def test_master_flags_the_hardware():
    from mock_loop import FeedbackController, LinearMockPlant
    from vendor_plant.reference import A_PAPER, B_PAPER

    from cosim.loop.blocks import ReferenceModel, SinusoidSum
    from cosim.loop.hardware import ActuatorHardware, Hardware

    ref = ReferenceModel(A_PAPER, B_PAPER, SinusoidSum())
    plant = LinearMockPlant(Z0, h=H_STEP)
    ideal = Master(plant, FeedbackController(), ref, t0=0.0, h=H_STEP, n_steps=3)
    real = Master(
        plant,
        FeedbackController(),
        ref,
        t0=0.0,
        h=H_STEP,
        n_steps=3,
        hardware=Hardware(actuator=ActuatorHardware(u_max=5.0)),
    )
    assert ideal.hardware_is_identity and not real.hardware_is_identity
    assert real.columns[-2:] == ("u_delayed", "u_demand")


# --------------------------------------------------------------------------- the scenario tables


@pytest.mark.parametrize(
    "hardware, fragments",
    [
        ({"actuator": {"umax": 30}}, ["[hardware.actuator].umax", "unknown key", "closest match: u_max"]),
        ({"actuator": {"u_max": -1.0}}, ["[hardware.actuator].u_max = -1.0", "expected a number > 0"]),
        ({"actuator": {"computation_delay": 1.5}}, ["computation_delay = 1.5", "integer >= 0"]),
        ({"sensors": {"noise_sd": {"thta": 1e-3}}}, ["[hardware.sensors.noise_sd].thta", "closest matches: theta"]),
        ({"sensors": {"resolution": {"d": 0.0}}}, ["[hardware.sensors.resolution].d = 0.0", "> 0"]),
        ({"sensors": {"seed": -2}}, ["[hardware.sensors].seed = -2", ">= 0"]),
        ({"sensor": {}}, ["[hardware].sensor", "closest match: sensors"]),
    ],
)
def test_bad_hardware_tables_name_file_key_value(tmp_path, hardware, fragments):
    path = tmp_path / "bad.toml"
    from cosim.scenario.writer import scenario_toml

    path.write_text(scenario_toml(_raw(hardware)))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert message.startswith(str(path))
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def test_hardware_tables_round_trip_through_scenario_toml(tmp_path):
    raw = _raw(
        {
            "actuator": {"u_max": 30.0, "rate_max": 3000.0, "computation_delay": 1},
            "sensors": {"noise_sd": {"theta_dot": 0.03}, "resolution": {"d": 1e-5}, "delay_steps": 2, "seed": 5},
        }
    )
    scenario = validate_scenario(raw)
    path = tmp_path / "scenario.toml"
    path.write_text(scenario.to_toml())
    again = load_scenario(path)
    assert again.hardware == scenario.hardware
    assert validate_scenario(scenario.to_dict()).hardware == scenario.hardware


@pytest.mark.parametrize("name", ["hardware-s1", "hardware-s2"])
def test_shipped_hardware_scenarios_load(name):
    from pathlib import Path

    scenario = load_scenario(Path(__file__).parents[2] / "scenarios" / f"{name}.toml")
    hw = scenario.hardware
    assert hw.actuator.u_max == 30.0 and hw.actuator.computation_delay == 1
    assert hw.sensors.resolution["theta"] == pytest.approx(2 * math.pi / 4096)
    assert scenario.controller.options["u_max"] == 30.0


@pytest.mark.parametrize("name", ["hardware-s1", "hardware-s2"])
def test_shipped_hardware_controllers_do_not_chatter_on_the_sensor_noise(tmp_path, fmu2_path, name):
    """Mean |du/dt| <= 300 N/s over the first 3 s (the issue's target; unfiltered velocity
    errors give 1464 N/s on S1 and 1349 N/s on S2 over the same 3 s, 1745 and 1784 N/s over
    60 s: u jumps about 1.5 N per 1 ms step on the encoder-difference noise), with the
    noise as shipped and |u_tilde| <= 30 N."""
    summary, df = _summary(tmp_path, name, ("simulation.stop=3", "metrics.steady_start=2"))
    du = np.abs(np.diff(df["u"].to_numpy())) / np.diff(df["time"].to_numpy())
    assert du.mean() <= 300.0
    assert summary["chattering"] <= 300.0
    assert np.max(np.abs(df["u_tilde"])) <= 30.0


def test_the_hardware_campaign_is_hardware_s1_under_the_spread_of_robustness_s1():
    """scenarios/robustness-hardware-s1.toml: hardware-s1's controller and hardware, robustness-s1's
    plant spread, disturbance and sweep, and a sensor-noise seed of its own per sample."""
    import tomllib
    from dataclasses import replace
    from pathlib import Path

    folder = Path(__file__).parents[2] / "scenarios"
    campaign, s1 = load_scenario(folder / "robustness-hardware-s1.toml"), load_scenario(folder / "hardware-s1.toml")
    spread = load_scenario(folder / "robustness-s1.toml")
    assert campaign.controller == s1.controller
    assert campaign.hardware == replace(s1.hardware, sensors=replace(s1.hardware.sensors, seed=0))
    assert campaign.disturbance == spread.disturbance and campaign.design == spread.design
    tables = {
        name: tomllib.loads((folder / f"{name}.toml").read_text())
        for name in ("robustness-hardware-s1", "robustness-s1")
    }
    swept = tables["robustness-hardware-s1"]["sweep"]
    assert swept["parameters"] == {**tables["robustness-s1"]["sweep"]["parameters"], "hardware.sensors.seed": "seed()"}
    assert {k: swept[k] for k in ("samples", "design", "seed")} == {"samples": 256, "design": "random", "seed": 2025}


# --------------------------------------------------------------------------- the shipped hardware scenarios


def _summary(tmp_path, name: str, overrides: tuple[str, ...] = ()) -> tuple[dict, pd.DataFrame]:
    from pathlib import Path

    path = Path(__file__).parents[2] / "scenarios" / f"{name}.toml"
    tag = "-".join(o.split("=")[0] for o in overrides) or "as-shipped"
    result = run_scenario(load_scenario(path, ("output.figures=false", *overrides)), tmp_path / tag, progress=False)
    return result.summary, result.dataframe()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hardware-s1", "hardware-s2"])
def test_hardware_scenarios_meet_issue_13(tmp_path, fmu2_path, name):
    """t_c <= 2.5 s with |u_tilde| <= 30 N; the steady RMSE lost is the sensors' alone.

    Over 25 s instead of the shipped 60 s, with a steady window of 15 s from 10 s on (the
    shipped one starts at 20 s; t_c is 1.1 and 1.4 s): two of the three runs take the Python
    loop (the hardware chain). The margins are those of 40 s runs with the shipped window:
    actuator-only / ideal 1.0000 (s1) and 1.0004 (s2) against 1.05, hardware minus ideal at
    most 1.1e-4 against 2e-3."""
    window = ("simulation.stop=25", "metrics.steady_start=10")
    summary, df = _summary(tmp_path, name, window)
    assert summary["t_c"] is not None and summary["t_c"] <= 2.5
    assert np.max(np.abs(df["u_tilde"])) <= 30.0
    # The same run with ideal sensors (actuator limits and delay kept) and with no hardware at all.
    actuator_only, _ = _summary(tmp_path, name, (*window, "hardware.sensors={}"))
    ideal, _ = _summary(tmp_path, name, (*window, "hardware={}", "controller.u_max=1e9"))
    for key in ("rmse_ss_e_d", "rmse_ss_e_theta"):
        assert actuator_only[key] <= 1.05 * ideal[key]  # the actuator costs no steady accuracy
        # what is left is the noise's share, small against the tolerances of t_c
        assert summary[key] <= ideal[key] + 2e-3


def _rows_in_loop(scenario, loop: str):
    from cosim.loop.observers import Recorder
    from cosim.run.assemble import RunParts, assemble

    parts = assemble(scenario, RunParts(), plausibility={"checked": "not here"})
    parts.master.loop = loop
    recorder = Recorder()
    try:
        parts.master.run([recorder])
    finally:
        parts.plant.close()
    return parts.master.loop_used, recorder.result()


@pytest.mark.parametrize("controller", [{"method": "lqr"}, {"method": "proposed", "H": "lqr", "u_max": 30.0}])
def test_every_block_on_in_the_compiled_loop_gives_the_python_rows_across_kernel_blocks(_fmu, controller):
    """Noise on every output, quantisation, a 3-step sensor delay, a 2-step computation delay,
    saturation and rate limit, the random disturbance: 5000 steps (two kernel blocks of
    4096 rows), the noise and the delay lines carried from one block into the next."""
    raw = _raw(
        {
            "actuator": {"u_max": 20.0, "rate_max": 2000.0, "computation_delay": 2},
            "sensors": {
                "noise_sd": {"d": 1e-4, "theta": 1e-3, "d_dot": 2e-4, "theta_dot": 3e-2},
                "resolution": {"d": 1e-5, "theta": 0.0015339807878856412},
                "delay_steps": 3,
                "seed": 5,
            },
        },
        controller=controller,
    )
    raw["simulation"]["stop"] = 5.0
    scenario = validate_scenario(raw)
    used_py, python = _rows_in_loop(scenario, "python")
    used_c, compiled = _rows_in_loop(scenario, "auto")
    assert (used_py, used_c) == ("python", "compiled")
    assert compiled.dtype.names == python.dtype.names and len(compiled) == len(python) == 5001
    for name in python.dtype.names:
        np.testing.assert_allclose(compiled[name], python[name], rtol=0, atol=1e-12, err_msg=name)
    # every block at work: saturated, rate limited, delayed, noisy and quantised
    assert np.max(np.abs(compiled["u_tilde"])) == 20.0 and np.any(compiled["u_demand"] != compiled["u_tilde"])
    np.testing.assert_array_equal(compiled["u_delayed"][2:], compiled["u"][:-2])
    theta_counts = compiled["theta_meas"] / 0.0015339807878856412
    np.testing.assert_allclose(theta_counts, np.round(theta_counts), atol=1e-9)
