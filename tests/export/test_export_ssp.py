"""``cosim export-ssp``: the SSP package run by a second, independent master (libcosim).

libcosim's fixed-step algorithm (Jacobi: every FMU steps, then outputs are
transferred) applies u_(k-1) over [t_k, t_k + h) where the cosim master applies u_k;
see cosim/export/coupling.py. The reference run is therefore ``cosim run`` of the same
scenario with :func:`cosim.export.coupling.libcosim_ordering` around its controller:
two masters, two FMU importers (libcosim's FMI Library, fmpy), the same schedule.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest

from cosim.cli.parser import main
from cosim.export import ExportError, export_ssp
from cosim.export.coupling import libcosim_ordering
from cosim.run.assemble import build_controller
from cosim.run.scenario_run import RunOptions, run_scenario
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
S1 = ROOT / "scenarios" / "paper-s1.toml"
# Scenario 1 without the master-side blocks (not in the SSP), one second of simulated time.
NEUTRAL = [
    "simulation.stop=1.0",
    "output.figures=false",
    'disturbance.type="none"',
    "actuator_fault.bias=0.0",
    "actuator_fault.error_gains=[0.0, 0.0, 0.0, 0.0]",
]
Y = ("d", "theta", "d_dot", "theta_dot")

libcosimpy = pytest.importorskip("libcosimpy")


@pytest.fixture(scope="module")
def ssp(tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp") / "System.ssp"
    assert main(["export-ssp", str(S1), "-o", str(out), *[arg for o in NEUTRAL for arg in ("--set", o)]]) == 0
    return out


def _ssv_values(package: Path, member: str) -> dict[str, float]:
    """The Real values of one SSV parameter set in an SSP package, by variable name."""
    with zipfile.ZipFile(package) as zf:
        root = ElementTree.fromstring(zf.read(member))
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    return {
        p.get("name"): float(p.find("ssv:Real", ns).get("value"))
        for p in root.iterfind("ssv:Parameters/ssv:Parameter", ns)
        if p.find("ssv:Real", ns) is not None
    }


def _run_libcosim(path: Path, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    from libcosimpy.CosimEnums import CosimVariableCausality
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(path))  # step size from the SSD's OSP annotation
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    plant_vars = {v.name.decode(): v for v in execution.slave_variables(index["plant"])}
    plant_vr = {name: v.reference for name, v in plant_vars.items()}
    # libcosim's SSP loader applies an SSV value only to a parameter or an input; it skips (with a
    # warning) the start values of the plant's states, outputs with initial = "exact", which SSP
    # and FMI 2.0 allow. They are applied here, before initialisation, through libcosim's own
    # initial-value API, from the package's plant.ssv.
    skipped = {
        name: value
        for name, value in _ssv_values(path, "resources/plant.ssv").items()
        if plant_vars[name].causality == CosimVariableCausality.OUTPUT.value
    }
    assert set(skipped) == set(Y)
    for name, value in skipped.items():
        assert execution.real_initial_value(index["plant"], plant_vr[name], value)
    y, u = [], []
    for _ in range(n_steps):
        assert execution.step(1)
        y.append(observer.last_real_values(index["plant"], [plant_vr[n] for n in Y]))
        u.append(observer.last_real_values(index["plant"], [plant_vr["u"]])[0])
    return np.array(y), np.array(u)


def test_package_layout(ssp):
    with zipfile.ZipFile(ssp) as zf:
        names = set(zf.namelist())
        ssd = zf.read("SystemStructure.ssd").decode()
    assert {
        "SystemStructure.ssd",
        "resources/Controller.fmu",
        "resources/plant.ssv",
        "resources/controller.ssv",
    } <= names
    assert 'osp:FixedStepAlgorithm baseStepSize="0.001"' in ssd
    assert 'stopTime="1.0"' in ssd
    assert ssd.count("<ssd:Connection ") == 5


@pytest.mark.slow
def test_libcosim_runs_the_ssp_and_agrees_with_cosim_run(ssp, tmp_path):
    scenario = load_scenario(S1, NEUTRAL)
    n = 1000
    y_lc, u_lc = _run_libcosim(ssp, n)
    ours = run_scenario(
        scenario,
        tmp_path / "run",
        progress=False,
        options=RunOptions(controller_factory=lambda s, A, B: libcosim_ordering(build_controller(s, A, B))),
    ).result
    # libcosim row j is after j + 1 steps: y(t_(j+1)), and (its observer reads the input the plant
    # last stepped with) the u held over [t_j, t_(j+1)).
    y_ours = np.column_stack([ours[n_][1 : n + 1] for n_ in Y])
    u_ours = ours["u"][:n]
    assert np.max(np.abs(y_lc - y_ours)) <= 1e-9
    assert np.max(np.abs(u_lc - u_ours)) <= 1e-9
    assert np.max(np.abs(u_ours)) > 1.0 and np.max(np.abs(y_ours[:, 1])) > 0.1  # a real closed loop
    # ... and the schedule matters: without the lag the cosim master's u differs by far more.
    plain = run_scenario(scenario, tmp_path / "plain", progress=False).result
    assert np.max(np.abs(plain["u"][:n] - u_lc)) > 1e-3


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
