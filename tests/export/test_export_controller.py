"""``cosim export-controller``: the controller FMU, validated, driven by fmpy alone.

The reference is an independent run: ``cosim run`` records the plant outputs and u
of the in-process controller (timeseries.csv); fmpy then feeds the recorded plant
outputs into the exported FMU step by step and must get the recorded u back.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from cosim.cli.parser import main
from cosim.export import target_requirements
from cosim.run.scenario_run import run_scenario
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
S1 = ROOT / "scenarios" / "paper-s1.toml"
SHORT = ["simulation.stop=1.0", "output.figures=false"]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "Controller.fmu"
    args = ["export-controller", str(S1), "-o", str(out), "--form", "python"]
    assert main([*args, *[arg for o in SHORT for arg in ("--set", o)]]) == 0
    return out


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    scenario = load_scenario(S1, SHORT)
    out = tmp_path_factory.mktemp("run")
    run_scenario(scenario, out, progress=False)
    return pd.read_csv(out / "timeseries.csv")


def _open(fmu: Path, log: list | None = None):
    md = read_model_description(str(fmu))
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="controller",
    )
    if log is None:
        slave.instantiate()
    else:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        def logger(env, instance, status, category, message):
            log.append((status, message.decode()))

        slave.instantiate(loggingOn=True, callbacks=None)
        slave.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return md, slave, {v.name: v.valueReference for v in md.modelVariables}


def test_validates_and_describes_interface_and_target(exported):
    assert validate_fmu(str(exported)) == []
    md = read_model_description(str(exported))
    by_name = {v.name: v for v in md.modelVariables}
    assert [n for n, v in by_name.items() if v.causality == "input"] == ["d", "theta", "d_dot", "theta_dot"]
    outputs = [n for n, v in by_name.items() if v.causality == "output"]
    assert outputs[:7] == ["u", "s", "xi_hat", "w_hat_1", "w_hat_2", "w_hat_3", "w_hat_4"]
    assert md.coSimulation.canHandleVariableCommunicationStepSize is False
    assert float(md.defaultExperiment.stepSize) == 0.001
    req = target_requirements()
    assert f"CPython {req['python']}" in md.description
    for package in ("numpy", "scipy"):
        assert package in md.description
    with zipfile.ZipFile(exported) as zf:
        form = json.loads(zf.read("resources/controller_form.json"))
        names = zf.namelist()
    # designed at export time: the LMI's H is carried as numbers, not as "lmi"
    assert isinstance(form["options"]["H"], list) and len(form["options"]["H"]) == 4
    assert form["requirements"]["packages"].keys() == {"numpy", "scipy"}
    assert "resources/controller/proposed.py" in names and "resources/cosim/loop/blocks.py" in names


def test_fmpy_drives_the_fmu_with_recorded_outputs_and_gets_recorded_u(exported, recorded):
    _, slave, vr = _open(exported)
    inputs = [vr[n] for n in ("d", "theta", "d_dot", "theta_dot")]
    signals = ["u", "s", "xi_hat", "w_hat_1", "w_hat_2", "w_hat_3", "w_hat_4"]
    outputs = [vr[n] for n in signals]
    y = recorded[["d", "theta", "d_dot", "theta_dot"]].to_numpy()
    got = []
    h = 0.001
    for k in range(len(recorded) - 1):
        slave.setReal(inputs, y[k].tolist())
        got.append(slave.getReal(outputs))  # feedthrough: u_k before the step
        slave.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
        assert slave.getReal(outputs[:1])[0] == got[-1][0]  # held over [t_k, t_k + h)
    slave.terminate()
    slave.freeInstance()
    got = np.array(got)
    expected = recorded[signals].to_numpy()[:-1]
    assert np.max(np.abs(got[:, 0] - expected[:, 0])) <= 1e-12
    assert np.max(np.abs(got - expected)) <= 1e-12
    assert np.max(np.abs(expected[:, 0])) > 1.0  # a real control signal, not zeros


def test_other_step_gets_a_non_ok_status_and_a_log_line(exported):
    log: list = []
    _, slave, vr = _open(exported, log)
    slave.setReal([vr["d"]], [0.1])
    with pytest.raises(Exception, match="fmi2DoStep failed"):
        slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.002)
    assert any("0.002" in m and "fixed step h = 0.001" in m for _, m in log), log
    slave.freeInstance()


def test_controller_without_exportable_form_exits_2(tmp_path, capsys):
    scenario = tmp_path / "custom.toml"
    text = S1.read_text().replace('method = "proposed"\nH = "lmi"', 'method = "fmu"\nfmu = "Other.fmu"')
    scenario.write_text(text)
    code = main(["export-controller", str(scenario), "-o", str(tmp_path / "C.fmu")])
    err = capsys.readouterr().err
    assert code == 2
    assert "fmu" in err and "exportable" in err
    assert not (tmp_path / "C.fmu").exists()


_FRESH_TARGET = """
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

fmu = sys.argv[1]
md = read_model_description(fmu)
slave = FMU2Slave(
    guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c"
)
slave.instantiate()
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
slave.exitInitializationMode()
slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.001)
native = sys.modules["controller.native"]
print(json.dumps({
    "native": [str(library.path) for library in native._LOADED],
    "numba": "numba" in sys.modules,
}))
slave.terminate()
slave.freeInstance()
"""


def test_the_fmu_carries_this_machines_kernels_and_a_target_like_it_loads_them_without_building(exported, tmp_path):
    """A target process whose build folders are empty (no checkout, an empty user cache)
    loads the controller's C core from the FMU's resources: no build (a C compiler inside
    the importer's first instantiation), no numba."""
    import os
    import subprocess
    import sys

    from controller import native

    core = native.load().path
    with zipfile.ZipFile(exported) as archive:
        shipped = sorted(name for name in archive.namelist() if name.startswith("resources/kernels/"))
    assert shipped == sorted(
        [f"resources/kernels/{core.parent.name}/{core.name}", f"resources/kernels/{core.parent.name}/build.json"]
    )
    build_dir, cache = tmp_path / "native-builds", tmp_path / "cache"
    env = {**os.environ, "COSIM_NATIVE_BUILD_DIR": str(build_dir), "XDG_CACHE_HOME": str(cache)}
    done = subprocess.run(
        [sys.executable, "-c", _FRESH_TARGET, str(exported)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
        check=True,
    )
    answer = json.loads(done.stdout.strip().splitlines()[-1])
    [loaded] = answer["native"]
    assert Path(loaded).parts[-3:] == ("kernels", core.parent.name, core.name), loaded
    assert Path(loaded).parent.parent.parent.name == "resources"
    assert not build_dir.exists() and not list(cache.rglob("*ccore*"))
    assert answer["numba"] is False
