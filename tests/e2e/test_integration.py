"""The master, the plant adapter and the controller together, checked against scipy.

- Open loop: the master on our FMU replaying a recorded input reproduces scipy's
  solve_ivp of eq. (1); Co-Simulation and Model Exchange, FMI 2 and FMI 3 agree.
- Closed loop: the u_tilde, F_dist and tau_dist columns of timeseries.csv are exactly
  what the FMU integrated (re-integrating eq. (1) with them reproduces the recorded
  states).
- A vendor-style plant FMU (other names, mm and degrees, ME only) controlled through
  a mapping file tracks as well as ours.
- Bad plant input (broken FMU, unknown mapping name) fails before the run with a
  message naming it and a non-zero exit code.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from vendor_plant.reference import Physics, analytic_linearisation, simulate_piecewise

from cosim.cli.parser import main
from cosim.fmi import FmuPlant, PlantMapping
from cosim.loop.blocks import ReferenceModel, SinusoidSum
from cosim.loop.master import Master
from cosim.loop.observers import Recorder
from cosim.run.scenario_run import run_scenario
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
STATES = ["d", "theta", "d_dot", "theta_dot"]


class ReplayController:
    """Open loop: returns a recorded input sequence, one value per communication step."""

    name = "replay"
    signal_names: tuple[str, ...] = ()

    def __init__(self, u: np.ndarray, *, t0: float, h: float) -> None:
        self.u, self.t0, self.h = u, t0, h

    def reset(self, e0, t0=0.0) -> None:
        pass

    def step(self, t, e, r=0.0) -> float:
        k = round((t - self.t0) / self.h)
        return float(self.u[min(k, len(self.u) - 1)])

    def signals(self):
        return ()

    def report(self) -> dict:
        return {}


def _open_loop(fmu: Path, interface: str, u: np.ndarray, *, h: float, z0) -> np.ndarray:
    A, B = analytic_linearisation()
    parameters = dict(zip(STATES, z0, strict=True))  # the states' start values
    mapping = dataclasses.replace(PlantMapping.default(), parameters=parameters)
    recorder = Recorder()
    with FmuPlant(fmu, mapping, interface=interface) as plant:
        master = Master(
            plant,
            ReplayController(u, t0=0.0, h=h),
            ReferenceModel(A, B, SinusoidSum()),  # r = 0 and z_r = 0: e = z
            t0=0.0,
            h=h,
            n_steps=len(u),
        )
        master.run([recorder])
    result = recorder.result()
    np.testing.assert_array_equal(result["u_tilde"][:-1], u)  # healthy actuator: u reaches the FMU
    return np.column_stack([result[name] for name in STATES])


@pytest.fixture(scope="module")
def recorded_input():
    rng = np.random.default_rng(7)
    h = 0.01
    held = np.repeat(rng.uniform(-40.0, 40.0, size=25), 20)  # 25 levels, each held 0.2 s: 5 s
    return h, held


@pytest.mark.parametrize("interface", ["cs", "me"])
@pytest.mark.parametrize("fmi", [2, 3])
def test_master_open_loop_replay_matches_solve_ivp(fmi, interface, fmu2_path, fmu3_path, recorded_input):
    h, u = recorded_input
    z0 = [0.05, 0.3, -0.1, 0.2]
    fmu = fmu2_path if fmi == 2 else fmu3_path
    states = _open_loop(fmu, interface, u, h=h, z0=z0)
    inputs = np.column_stack([u, np.zeros_like(u), np.zeros_like(u)])
    reference = simulate_piecewise(z0, h, inputs, Physics())
    assert np.max(np.abs(states - reference)) <= 1e-6


def test_master_open_loop_paths_agree(fmu2_path, fmu3_path, recorded_input):
    h, u = recorded_input
    z0 = [0.0, 0.34, 0.0, 0.0]
    runs = {
        (fmi, itf): _open_loop(p, itf, u, h=h, z0=z0)
        for fmi, p in ((2, fmu2_path), (3, fmu3_path))
        for itf in ("cs", "me")
    }
    base = runs[(2, "cs")]
    for key, states in runs.items():
        assert np.max(np.abs(states - base)) <= 1e-6, key


@pytest.mark.slow
def test_recorded_plant_inputs_are_what_the_fmu_integrated(tmp_path, fmu2_path):
    scenario = load_scenario(
        ROOT / "scenarios" / "paper-s2.toml",
        ["simulation.stop=3.0", "simulation.step=0.01", "output.figures=false"],
    )
    run_scenario(scenario, tmp_path, progress=False)
    df = pd.read_csv(tmp_path / "timeseries.csv")
    applied = df[["u_tilde", "F_dist", "tau_dist"]].to_numpy()[:-1]
    assert np.ptp(applied[:, 1]) > 0 and np.ptp(applied[:, 2]) > 0  # the disturbance is active
    z0 = df[STATES].to_numpy()[0]
    np.testing.assert_allclose(z0, [0.12, 0.34, 0.23, 0.19])
    reference = simulate_piecewise(z0, 0.01, applied, Physics(g=9.8))
    assert np.max(np.abs(df[STATES].to_numpy() - reference)) <= 1e-6


def _vendor_scenario_overrides(vendor_fmu: Path, mapping: Path, tmp_path: Path) -> list[str]:
    # [plant.initial_state] (SI) reaches the vendor's state outputs through the mapping's
    # [outputs] (mm, deg). g = 9.8 as in paper-s1: the scenario sets g_acc, so the mapping
    # must not (one variable set in two places is refused)
    text = mapping.read_text()
    assert "g_acc = 9.81\n" in text
    own = tmp_path / "mapping-without-g.toml"
    own.write_text(text.replace("g_acc = 9.81\n", ""))
    return [f"plant.fmu='{vendor_fmu}'", f"plant.mapping='{own}'", "plant.parameters={g_acc = 9.8}"]


@pytest.mark.slow
def test_vendor_fmu_through_mapping_tracks_as_well_as_ours(tmp_path, fmu2_path, vendor_fmu_path, vendor_mapping_path):
    common = ["simulation.stop=12.0", "output.figures=false"]
    ours = run_scenario(load_scenario(ROOT / "scenarios" / "paper-s1.toml", common), tmp_path / "ours", progress=False)
    vendor = run_scenario(
        load_scenario(
            ROOT / "scenarios" / "paper-s1.toml",
            common + _vendor_scenario_overrides(vendor_fmu_path, vendor_mapping_path, tmp_path),
        ),
        tmp_path / "vendor",
        progress=False,
    )
    assert vendor.metadata["fmu"]["model_name"] != ours.metadata["fmu"]["model_name"]
    for run in (ours, vendor):
        assert run.summary["t_c"] is not None and run.summary["t_c"] <= 10.0
    # the same physics in other units: the closed loops coincide, not merely both converge
    a = pd.read_csv(tmp_path / "ours" / "timeseries.csv")
    b = pd.read_csv(tmp_path / "vendor" / "timeseries.csv")
    assert np.max(np.abs(a[STATES].to_numpy() - b[STATES].to_numpy())) <= 1e-5
    for name in ("rmse_e_d", "rmse_e_theta", "max_overshoot_e_theta", "u_max"):
        assert vendor.summary[name] == pytest.approx(ours.summary[name], rel=1e-4), name


def test_cli_run_rejects_a_broken_fmu(tmp_path, capsys):
    broken = tmp_path / "Broken.fmu"
    broken.write_bytes(b"this is not a zip archive")
    code = main(
        [
            "run",
            str(ROOT / "scenarios" / "paper-s1.toml"),
            "-o",
            str(tmp_path / "out"),
            "--set",
            f"plant.fmu='{broken}'",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2  # bad input (an FmuError): nothing ran
    assert "Broken.fmu" in err and "zip" in err.lower()
    assert not (tmp_path / "out").exists()


def test_cli_run_rejects_an_unknown_mapping_name(tmp_path, capsys, fmu2_path):
    code = main(
        [
            "run",
            str(ROOT / "scenarios" / "paper-s1.toml"),
            "-o",
            str(tmp_path / "out"),
            "--set",
            "plant.mapping={inputs = {u = 'force'}, outputs = {d = 'd', theta = 'theta', "
            "d_dot = 'd_dot', theta_dot = 'theta_dot'}}",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2  # bad input (a MappingError): nothing ran
    assert "'force'" in err and "u" in err  # names the missing variable and lists a close match


def test_cli_inspect_on_a_second_different_fmu(vendor_fmu_path, capsys):
    assert main(["inspect", str(vendor_fmu_path)]) == 0
    out = capsys.readouterr().out
    for name, unit in (("x_mm", "mm"), ("phi_deg", "deg"), ("F_motor", "N"), ("m_cart", "kg")):
        line = next(line for line in out.splitlines() if line.split() and line.split()[0] == name)
        assert unit in line.split(), line
