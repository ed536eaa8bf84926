"""``cosim export-controller`` (the default, C form): FMI 2.0 and 3.0, validated, driven by fmpy.

The reference is an independent run: ``cosim run`` records the plant outputs, u and every
controller signal of the in-process controller (timeseries.csv, 17 significant digits);
fmpy then feeds the recorded plant outputs into the exported FMU step by step and must
get the recorded u and signals back to 1e-12. What the FMU refuses (a non-finite input,
a step other than h, an h other than the designed one) is checked by its status and its
log line; what its binary needs by reading its dynamic section.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pandas as pd
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from cosim.cli.parser import main
from cosim.run.scenario_run import run_scenario
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
SHORT = ["simulation.stop=1.0", "output.figures=false"]
Y = ["d", "theta", "d_dot", "theta_dot"]
PROPOSED_SIGNALS = ["s", "xi_hat", "w_hat_1", "w_hat_2", "w_hat_3", "w_hat_4", "u_n", "u_d", "u_s"]
PROPOSED_SIGNALS += ["gamma_norm", "lambda_min_P"]


def _export(scenario: Path, out: Path, *extra: str) -> Path:
    args = ["export-controller", str(scenario), "-o", str(out), *extra]
    assert main([*args, *[arg for o in SHORT for arg in ("--set", o)]]) == 0
    return out


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cfmu")
    return {v: _export(SCENARIOS / "paper-s1.toml", folder / f"Controller{v}.fmu", "--fmi", str(v)) for v in (2, 3)}


def _recorded(scenario: Path, folder: Path, overrides: list[str] = SHORT) -> pd.DataFrame:
    run_scenario(load_scenario(scenario, overrides), folder, progress=False)
    return pd.read_csv(folder / "timeseries.csv")


@pytest.fixture(scope="module")
def recorded_s1(tmp_path_factory):
    return _recorded(SCENARIOS / "paper-s1.toml", tmp_path_factory.mktemp("run"))


def _logging_callbacks(log: list):
    """FMI 2.0 callbacks of their own (fmpy's default ones are shared by every instance) whose
    logger appends each message to ``log``."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: log.append(msg.decode()))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return callbacks


def _slave(fmu: Path, version: int, log: list | None = None):
    md = read_model_description(str(fmu))
    kwargs = dict(unzipDirectory=extract(str(fmu)), modelIdentifier=md.coSimulation.modelIdentifier)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    if version == 2:
        slave = FMU2Slave(guid=md.guid, instanceName="controller", **kwargs)
        if log is None:
            slave.instantiate()
        else:
            slave.instantiate(loggingOn=True, callbacks=_logging_callbacks(log))
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
    else:
        slave = FMU3Slave(guid=md.guid, instanceName="controller", **kwargs)
        if log is None:
            slave.instantiate()
        else:
            slave.instantiate(loggingOn=True, logMessage=lambda env, status, cat, msg: log.append(msg.decode()))
        slave.enterInitializationMode(startTime=0.0)
        slave.exitInitializationMode()
    return md, slave, vr


def _drive(fmu: Path, version: int, recorded: pd.DataFrame, signals: list[str]) -> np.ndarray:
    """fmpy as the master: y_k in, u_k and the signals out, then doStep(t_k, h)."""
    _, slave, vr = _slave(fmu, version)
    get = slave.getReal if version == 2 else slave.getFloat64
    put = slave.setReal if version == 2 else slave.setFloat64
    inputs, outputs = [vr[n] for n in Y], [vr[n] for n in ["u", *signals]]
    y, t = recorded[Y].to_numpy(), recorded["time"].to_numpy()
    h = t[1] - t[0]
    got = []
    for k in range(len(recorded) - 1):
        put(inputs, y[k].tolist())
        got.append(get(outputs))  # direct feedthrough: u_k before the step
        assert get(outputs) == got[-1]  # reading again advances nothing
        slave.doStep(currentCommunicationPoint=t[k], communicationStepSize=h)
        assert get(outputs[:1])[0] == got[-1][0]  # held over [t_k, t_k + h)
    slave.terminate()
    slave.freeInstance()
    return np.array(got)


def test_validates_and_describes_interface_and_target(exported):
    for version, fmu in exported.items():
        assert validate_fmu(str(fmu)) == [], version
        md = read_model_description(str(fmu))
        assert md.fmiVersion == f"{version}.0" and md.coSimulation is not None and md.modelExchange is None
        by_name = {v.name: v for v in md.modelVariables}
        assert [n for n, v in by_name.items() if v.causality == "input"] == Y
        assert [n for n, v in by_name.items() if v.causality == "output"] == ["u", *PROPOSED_SIGNALS]
        assert md.coSimulation.canHandleVariableCommunicationStepSize is False
        assert float(md.defaultExperiment.stepSize) == 0.001 and float(md.defaultExperiment.stopTime) == 1.0
        assert by_name["h"].causality == "parameter" and float(by_name["h"].start) == 0.001
        assert "nothing but this FMU" in md.description
        with zipfile.ZipFile(fmu) as zf:
            names = set(zf.namelist())
        assert not any(n.startswith("resources/") for n in names)  # no Python, no data: all compiled in
        expected = {"ccore_proposed.c", "ccore.h", "ccore_layout.h", "cfmu.c", "cfmu.h", "cfmu_config.h"}
        expected |= {"cfmu_design.c", f"fmi{version}Functions.c", "buildDescription.xml"}
        assert {f"sources/{n}" for n in expected} <= names
        platform = fmpy.platform if version == 2 else fmpy.platform_tuple
        assert f"binaries/{platform}/Controller{fmpy.sharedLibraryExtension}" in names


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_drives_the_fmu_with_recorded_outputs_and_gets_recorded_u_and_signals(exported, recorded_s1, version):
    got = _drive(exported[version], version, recorded_s1, PROPOSED_SIGNALS)
    expected = recorded_s1[["u", *PROPOSED_SIGNALS]].to_numpy()[:-1]
    assert np.max(np.abs(got[:, 0] - expected[:, 0])) <= 1e-12
    assert np.max(np.abs(got - expected)) <= 1e-12
    assert np.max(np.abs(expected[:, 0])) > 1.0  # a real control signal, not zeros


@pytest.mark.parametrize(
    ("scenario", "overrides", "signals"),
    [
        ("paper-s2.toml", [], PROPOSED_SIGNALS),
        ("paper-s1.toml", ['controller.method="proposed-adaptive-bound"'], [*PROPOSED_SIGNALS, "eps_r_hat"]),
        ("paper-s1.toml", ['controller.method="smc"'], ["sigma", "u_eq", "u_sw"]),
        ("paper-s1.toml", ['controller.method="lqr"'], ["u_n"]),
        ("paper-s1.toml", ['controller.method="state-feedback"', 'controller.H="lmi"'], ["u_n"]),
    ],
    ids=["s2", "adaptive-bound", "smc", "lqr", "state-feedback"],
)
def test_other_controllers_give_their_recorded_runs_back(tmp_path, scenario, overrides, signals):
    """s2, the variant and the baselines: u and every signal of a recorded run to 1e-12."""
    path = SCENARIOS / scenario
    unset = ["controller.H"] if scenario == "paper-s1.toml" else []
    run_scenario(load_scenario(path, [*SHORT, *overrides], unset=unset), tmp_path / "run", progress=False)
    recorded = pd.read_csv(tmp_path / "run" / "timeseries.csv")
    args = ["export-controller", str(path), "-o", str(tmp_path / "C.fmu"), *[a for o in unset for a in ("--unset", o)]]
    assert main([*args, *[a for o in [*SHORT, *overrides] for a in ("--set", o)]]) == 0
    got = _drive(tmp_path / "C.fmu", 2, recorded, signals)
    expected = recorded[["u", *signals]].to_numpy()[:-1]
    assert np.max(np.abs(got - expected)) <= 1e-12
    assert np.max(np.abs(expected[:, 0])) > 0.1


def test_the_binary_needs_only_the_c_library_and_libm(exported, tmp_path):
    readelf = shutil.which("readelf")
    if readelf is None or fmpy.system != "linux":
        pytest.skip("reading the dynamic section needs readelf on Linux")
    for version, fmu in exported.items():
        platform = fmpy.platform if version == 2 else fmpy.platform_tuple
        with zipfile.ZipFile(fmu) as zf:
            library = zf.extract(f"binaries/{platform}/Controller.so", tmp_path / str(version))
        dynamic = subprocess.run([readelf, "-d", library], capture_output=True, text=True, check=True).stdout
        needed = sorted(line.split("[")[1].rstrip("]") for line in dynamic.splitlines() if "(NEEDED)" in line)
        assert needed == ["libc.so.6", "libm.so.6"], needed
        symbols = subprocess.run(
            ["nm", "-D", "--defined-only", library], capture_output=True, text=True, check=True
        ).stdout.split()
        exported_names = [s for s in symbols if s.startswith(("fmi", "cc_", "cfmu_"))]
        assert exported_names and all(s.startswith(f"fmi{version}") for s in exported_names), exported_names


def test_non_finite_input_is_refused_with_error_and_a_log_line(exported):
    for version, fmu in exported.items():
        log: list[str] = []
        _, slave, vr = _slave(fmu, version, log)
        put = slave.setReal if version == 2 else slave.setFloat64
        with pytest.raises(Exception, match=r"failed with status 3|Error"):
            put([vr["theta"]], [float("nan")])
        assert any("input theta = nan" in m and "not finite" in m for m in log), log
        slave.freeInstance()


def test_other_step_is_refused_with_error_and_a_log_line(exported):
    for version, fmu in exported.items():
        log: list[str] = []
        _, slave, vr = _slave(fmu, version, log)
        (slave.setReal if version == 2 else slave.setFloat64)([vr["d"]], [0.1])
        with pytest.raises(Exception, match=f"fmi{version}DoStep failed"):
            slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.002)
        assert any("communication step 0.002" in m and "fixed step h = 0.001" in m for m in log), log
        slave.freeInstance()


def test_off_grid_time_and_other_h_are_refused(exported):
    fmu = exported[2]
    log: list[str] = []
    _, slave, vr = _slave(fmu, 2, log)
    slave.setReal([vr["d"]], [0.1])
    with pytest.raises(Exception, match="fmi2DoStep failed"):
        slave.doStep(currentCommunicationPoint=0.5, communicationStepSize=0.001)
    assert any("current time 0.5" in m and "expected t_0 = 0" in m for m in log), log
    slave.freeInstance()
    log.clear()
    md = read_model_description(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="Controller", instanceName="c")
    slave.instantiate(loggingOn=True, callbacks=_logging_callbacks(log))
    with pytest.raises(Exception, match="fmi2SetReal failed"):
        slave.setReal([vr["h"]], [0.002])
    assert any("parameter h = 0.002" in m and "designed and discretised for h = 0.001" in m for m in log), log
    slave.freeInstance()


def test_non_finite_output_is_refused_never_nan_with_ok(exported):
    """A finite input so large that u = H e overflows (d = 1e308 m: H_1 d is about -2e309 N):
    the FMU answers Error and names the output, instead of returning inf with OK."""
    for version, fmu in exported.items():
        log: list[str] = []
        _, slave, vr = _slave(fmu, version, log)
        put = slave.setReal if version == 2 else slave.setFloat64
        get = slave.getReal if version == 2 else slave.getFloat64
        put([vr[n] for n in Y], [1e308, 0.0, 0.0, 0.0])
        with pytest.raises(Exception, match="failed"):
            get([vr["u"]])
        assert any("the output u = -inf is not finite at t = 0 s" in m for m in log), log
        slave.freeInstance()


def test_rebuilt_from_its_own_sources_it_gives_the_same_u_bit_for_bit(exported, recorded_s1, tmp_path):
    """fmpy's own source build (its CMake project, its FMI headers) from sources/ only."""
    from fmpy.build import build_platform_binary

    for version, fmu in exported.items():
        unzipped = tmp_path / f"unzipped{version}"
        shutil.unpack_archive(str(fmu), unzipped, format="zip")
        shutil.rmtree(unzipped / "binaries")
        (tmp_path / f"build{version}").mkdir()
        build_platform_binary(unzipped, build_dir=tmp_path / f"build{version}")
        rebuilt = tmp_path / f"Rebuilt{version}.fmu"
        shutil.make_archive(str(rebuilt.with_suffix("")), "zip", unzipped)
        rebuilt.with_suffix(".zip").rename(rebuilt)
        short = recorded_s1.iloc[:301]
        original = _drive(fmu, version, short, PROPOSED_SIGNALS)
        again = _drive(rebuilt, version, short, PROPOSED_SIGNALS)
        assert np.array_equal(original, again), np.max(np.abs(original - again))


def test_the_same_scenario_exported_twice_gives_the_same_bytes(exported, tmp_path):
    again = _export(SCENARIOS / "paper-s1.toml", tmp_path / "Again.fmu")
    assert again.read_bytes() == exported[2].read_bytes()


def test_without_cmake_the_export_says_so_and_writes_nothing(tmp_path, monkeypatch, capsys):
    from cosim.export import controller_c

    monkeypatch.setattr(controller_c.shutil, "which", lambda name: None)
    out = tmp_path / "C.fmu"
    args = ["export-controller", str(SCENARIOS / "paper-s1.toml"), "-o", str(out)]
    assert main([*args, *[a for o in SHORT for a in ("--set", o)]]) == 2
    assert "CMake (cmake >= 3.16) is not on PATH" in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_a_controller_that_exists_only_in_python_is_pointed_to_the_python_form():
    from cosim.export.controller_c import CFmuError, c_form

    class OnlyPython:
        signal_names = ("u_n",)

    with pytest.raises(CFmuError, match=r"has no C form here.*use --form python"):
        c_form(OnlyPython(), reference=None, t0=0.0, h=0.001, t_stop=1.0, method="custom", scenario="x")


def test_fmi_3_is_c_only(tmp_path, capsys):
    args = ["export-controller", str(SCENARIOS / "paper-s1.toml"), "-o", str(tmp_path / "C.fmu")]
    assert main([*args, "--form", "python", "--fmi", "3"]) == 2
    assert "--fmi 3" in capsys.readouterr().err
