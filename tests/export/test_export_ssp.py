"""``cosim export-ssp``: the SSP package run by a second, independent master (libcosim).

libcosim's fixed-step algorithm (Jacobi: every FMU steps, then outputs are transferred)
applies u_(k-1) over [t_k, t_k + h) where cosim's default coupling applies u_k. The
reference run is therefore ``cosim run`` of the same scenario from the command line with
``--set simulation.coupling=jacobi``: two masters, two FMU importers (libcosim's FMI
Library, fmpy), the same schedule. The package's controller is the C FMU; the slow test
runs the package in a virtual environment made for it, with libcosimpy and fmpy from the
registry and nothing of this project (no numba either).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pandas as pd
import pytest
from libcosim_runner import run_ssp

from cosim.cli.parser import main
from cosim.export import ExportError, export_ssp
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
S1 = ROOT / "scenarios" / "paper-s1.toml"
RUNNER = ROOT / "tests" / "fixtures" / "libcosim_runner.py"
# Scenario 1 without the master-side blocks (not in the SSP), one second of simulated time.
NEUTRAL = [
    "simulation.stop=1.0",
    "output.figures=false",
    'disturbance.type="none"',
    "actuator_fault.bias=0.0",
    "actuator_fault.error_gains=[0.0, 0.0, 0.0, 0.0]",
]
Y = ("d", "theta", "d_dot", "theta_dot")
N = 1000

libcosimpy = pytest.importorskip("libcosimpy")


def _sets(overrides: list[str]) -> list[str]:
    return [arg for o in overrides for arg in ("--set", o)]


@pytest.fixture(scope="module")
def ssp(tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp") / "System.ssp"
    assert main(["export-ssp", str(S1), "-o", str(out), *_sets(NEUTRAL)]) == 0
    return out


@pytest.fixture(scope="module")
def cosim_jacobi(tmp_path_factory):
    """``cosim run --set simulation.coupling=jacobi`` of the package's scenario, from the command line."""
    out = tmp_path_factory.mktemp("run") / "jacobi"
    assert main(["run", str(S1), "-o", str(out), "-q", *_sets([*NEUTRAL, 'simulation.coupling="jacobi"'])]) == 0
    return pd.read_csv(out / "timeseries.csv")


def _agreement(libcosim: dict, ours: pd.DataFrame) -> tuple[float, float]:
    """Largest differences in y and u: libcosim row j is after j + 1 steps, y(t_(j+1)), and the
    u the plant stepped with over [t_j, t_(j+1)) (a row of ours holds the u applied from t_j)."""
    y_ours = ours[list(Y)].to_numpy()[1 : N + 1]
    u_ours = ours["u"].to_numpy()[:N]
    return float(np.max(np.abs(np.array(libcosim["y"]) - y_ours))), float(
        np.max(np.abs(np.array(libcosim["u"]) - u_ours))
    )


def test_package_layout(ssp):
    with zipfile.ZipFile(ssp) as zf:
        names = set(zf.namelist())
        ssd = zf.read("SystemStructure.ssd").decode()
        readme = zf.read("README.md").decode()
    assert {
        "SystemStructure.ssd",
        "README.md",
        "resources/Controller.fmu",
        "resources/plant.ssv",
        "resources/controller.ssv",
    } <= names
    assert 'osp:FixedStepAlgorithm baseStepSize="0.001"' in ssd
    assert 'stopTime="1.0"' in ssd
    assert ssd.count("<ssd:Connection ") == 5
    root = ElementTree.fromstring(ssd)
    [coupling] = [e for e in root.iter() if e.tag.endswith("}Coupling")]
    assert coupling.get("scheme") == "jacobi"
    assert f"cosim run {S1} --set simulation.coupling=jacobi" in readme
    assert "The scenario's own coupling is `gauss-seidel`" in readme


def test_the_package_carries_the_c_controller(ssp, tmp_path):
    from fmpy import read_model_description

    with zipfile.ZipFile(ssp) as zf:
        controller = zf.extract("resources/Controller.fmu", tmp_path)
    md = read_model_description(controller)
    assert "nothing but this FMU" in md.description
    with zipfile.ZipFile(controller) as zf:
        assert "sources/ccore_proposed.c" in zf.namelist()


@pytest.mark.slow
def test_libcosim_runs_the_ssp_and_agrees_with_cosim_run_jacobi(ssp, cosim_jacobi, tmp_path):
    libcosim = run_ssp(str(ssp), N)
    assert libcosim["skipped"] == sorted(Y)
    dy, du = _agreement(libcosim, cosim_jacobi)
    assert dy <= 1e-9 and du <= 1e-9, (dy, du)
    u = cosim_jacobi["u"].to_numpy()
    assert np.max(np.abs(u)) > 1.0 and np.max(np.abs(cosim_jacobi["theta"])) > 0.1  # a real closed loop


@pytest.mark.slow
def test_the_coupling_matters(ssp, tmp_path):
    """Without the key (gauss-seidel, u_k over [t_k, t_k + h)) cosim's u differs from libcosim's by far more."""
    out = tmp_path / "plain"
    assert main(["run", str(S1), "-o", str(out), "-q", *_sets(NEUTRAL)]) == 0
    _, du = _agreement(run_ssp(str(ssp), N), pd.read_csv(out / "timeseries.csv"))
    assert du > 1e-3


@pytest.fixture(scope="module")
def fresh_venv(tmp_path_factory):
    """A virtual environment with libcosimpy and fmpy from the registry, nothing else."""
    venv = tmp_path_factory.mktemp("fresh") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    done = subprocess.run(
        [str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "libcosimpy", "fmpy"],
        capture_output=True,
        text=True,
        env=env,
        timeout=1200,
        check=False,
    )
    if done.returncode != 0:
        pytest.skip(f"pip could not install libcosimpy and fmpy into a fresh venv: {done.stderr[-2000:]}")
    return python, env


@pytest.mark.slow
def test_libcosim_in_a_fresh_venv_without_the_project_reproduces_cosim_run(ssp, cosim_jacobi, fresh_venv, tmp_path):
    """The handoff as a target sees it: a process with libcosimpy and fmpy only (no numba, not
    the project), the package as it was exported, and cosim run --set simulation.coupling=jacobi
    of the same scenario on this side: to 1e-9."""
    python, env = fresh_venv
    out = tmp_path / "libcosim.json"
    done = subprocess.run(
        [str(python), str(RUNNER), str(ssp), str(N), str(out)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,  # not the checkout: nothing of it on the path
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    libcosim = json.loads(out.read_text())
    assert Path(libcosim["python"]).parent.parent == python.parent.parent
    assert libcosim["cosim_importable"] is False and libcosim["controller_importable"] is False
    assert libcosim["numba_importable"] is False
    dy, du = _agreement(libcosim, cosim_jacobi)
    assert dy <= 1e-9 and du <= 1e-9, (dy, du)


def test_names_are_checked_against_the_model_descriptions_before_writing(tmp_path):
    overrides = [
        *NEUTRAL,
        (
            'plant.mapping = {inputs = {u = "u"}, outputs = {d = "dd", theta = "theta", '
            'd_dot = "d_dot", theta_dot = "theta_dot"}}'
        ),
    ]
    scenario = load_scenario(S1, overrides)
    out = tmp_path / "System.ssp"
    with pytest.raises(ExportError, match=r"'dd' is not a variable of this FMU; closest: d\b"):
        export_ssp(scenario, out)
    assert not out.exists()


def test_wrong_causality_is_refused(tmp_path):
    overrides = [
        *NEUTRAL,
        (
            'plant.mapping = {inputs = {u = "d"}, outputs = {d = "d", theta = "theta", '
            'd_dot = "d_dot", theta_dot = "theta_dot"}}'
        ),
    ]
    with pytest.raises(ExportError, match=r"'d' has causality 'output'; expected 'input'"):
        export_ssp(load_scenario(S1, overrides), tmp_path / "System.ssp")
