"""The exported pythonfmu controller FMU (``--form python``) never returns a non-finite output with fmi2OK.

Before: an input set to NaN, or to 1e308 (finite, but the law overflows on it), mid-run
made fmi2GetReal return u = NaN with fmi2OK; only the next fmi2DoStep refused. Now the
NaN input is refused by fmi2SetReal and a non-finite output by fmi2GetReal (and doStep),
each with a log line of status fmi2Error saying why.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackLoggerTYPE

from cosim.cli.parser import main

ROOT = Path(__file__).resolve().parents[2]
S1 = ROOT / "scenarios" / "paper-s1.toml"
H = 0.001


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export-nonfinite") / "Controller.fmu"
    overrides = ["simulation.stop=1.0", "output.figures=false"]
    args = ["export-controller", str(S1), "-o", str(out), "--form", "python"]
    assert main([*args, *[a for o in overrides for a in ("--set", o)]]) == 0
    return out


def _open(fmu: Path, log: list):
    md = read_model_description(str(fmu))
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="c",
    )

    def logger(env, instance, status, category, message):
        log.append((status, message.decode()))

    slave.instantiate(loggingOn=True)
    slave.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave, {v.name: v.valueReference for v in md.modelVariables}


def _steps(slave, vr, n):
    inputs = [vr[name] for name in ("d", "theta", "d_dot", "theta_dot")]
    for k in range(n):
        slave.setReal(inputs, [0.01, 0.0, 0.0, 0.0])
        assert math.isfinite(slave.getReal([vr["u"]])[0])
        slave.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
    return inputs


def _read_u(slave, vr):
    """u as fmpy reads it: the value, or the failed call (a status above Warning)."""
    try:
        return slave.getReal([vr["u"]])[0]
    except FMICallException as exc:
        return exc


def test_a_nan_input_mid_run_is_refused_by_set_real(exported):
    """pythonfmu 0.7 reports an exception in a get or set call as fmi2Fatal: no call follows."""
    log: list = []
    slave, vr = _open(exported, log)
    _steps(slave, vr, 5)
    with pytest.raises(FMICallException, match=r"fmi2SetReal failed with status 4"):
        slave.setReal([vr["theta"]], [math.nan])
    assert any(status == 3 and "input theta = nan refused at t_5" in message for status, message in log), log


def test_an_input_of_1e308_mid_run_gives_no_u_with_ok_from_get_real(exported):
    log: list = []
    slave, vr = _open(exported, log)
    inputs = _steps(slave, vr, 5)
    slave.setReal(inputs, [1e308, 1e308, 1e308, 1e308])  # finite: accepted; the law overflows on it
    u = _read_u(slave, vr)
    assert isinstance(u, FMICallException), f"u = {u!r} returned with fmi2OK"
    assert any(status == 3 and "non-finite output at t = 0.005 s" in message for status, message in log), log


def test_an_input_of_1e308_mid_run_is_refused_by_do_step_and_then_by_get_real(exported):
    log: list = []
    slave, vr = _open(exported, log)
    inputs = _steps(slave, vr, 5)
    slave.setReal(inputs, [1e308, 1e308, 1e308, 1e308])
    with pytest.raises(FMICallException, match="fmi2DoStep failed"):  # Discard: the instance stays usable
        slave.doStep(currentCommunicationPoint=5 * H, communicationStepSize=H)
    u = _read_u(slave, vr)
    assert isinstance(u, FMICallException), f"u = {u!r} returned with fmi2OK after the refused doStep"
