"""The .mo of record, compiled and simulated by rumoca, matches the FMU's trajectory.

rumoca takes no time-varying inputs, so a small wrapper model instantiates
CartPendulum, modifies its parameters and the states' start values (the initial state,
as the FMU's start values of its state outputs) and binds the three inputs to constants.
"""

from __future__ import annotations

import itertools
import shutil

import numpy as np
import pytest
import rumoca
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cosim.package_data import fmu_source_dir

FMU_SOURCE_DIR = fmu_source_dir()

STATES = ("d", "theta", "d_dot", "theta_dot")

SCENARIOS = {
    "nonlinear, large swing": dict(
        params=dict(Mc=5.0, Mp=2.0, lg=0.5, Ir=0.05, eta_c=3.0, eta_p=0.05, g=9.8),
        start=dict(d=0.2, theta=2.0, d_dot=0.4, theta_dot=-1.0),
        linearized=False,
        inputs=dict(u=4.0, F_dist=-1.0, tau_dist=0.2),
    ),
    "paper plant, linearized": dict(
        params=dict(g=9.8),
        start=dict(theta=0.3, d_dot=0.1),
        linearized=True,
        inputs=dict(u=2.0, F_dist=-0.5, tau_dist=0.05),
    ),
}


def wrapper_source(params: dict, start: dict, linearized: bool, inputs: dict) -> str:
    modifiers = ", ".join(
        [f"{name} = {value!r}" for name, value in params.items()]
        + [f"{name}(start = {value!r})" for name, value in start.items()]
    )
    modifiers += f", linearized = {'true' if linearized else 'false'}"
    bindings = "\n".join(f"  plant.{name} = {value!r};" for name, value in inputs.items())
    return f"model Wrapper\n  CartPendulum plant({modifiers});\nequation\n{bindings}\nend Wrapper;\n"


def fmu_trajectory(fmu_path, version, tmp_path, params, start, linearized, inputs, times):
    description = read_model_description(str(fmu_path))
    unzipdir = tmp_path / f"fmu{version}"
    shutil.unpack_archive(str(fmu_path), unzipdir, format="zip")
    vr = {v.name: v.valueReference for v in description.modelVariables}
    cls = FMU2Slave if version == 2 else FMU3Slave
    fmu = cls(
        guid=description.guid,
        unzipDirectory=str(unzipdir),
        modelIdentifier=description.coSimulation.modelIdentifier,
        instanceName="rumoca_check",
    )
    set_real = fmu.setReal if version == 2 else fmu.setFloat64
    get_real = fmu.getReal if version == 2 else fmu.getFloat64
    fmu.instantiate()
    try:
        if version == 2:
            fmu.setupExperiment(startTime=0.0)
        values = dict(params, **start, **inputs)  # the states' start values: set like parameters
        set_real([vr[n] for n in values], list(values.values()))
        fmu.setBoolean([vr["linearized"]], [linearized])
        if version == 2:
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        rows = [get_real([vr[n] for n in STATES])]
        for t0, t1 in itertools.pairwise(times):
            fmu.doStep(currentCommunicationPoint=t0, communicationStepSize=t1 - t0)
            rows.append(get_real([vr[n] for n in STATES]))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return np.array(rows)


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_rumoca_simulation_of_the_mo_matches_the_fmu(scenario, version, fmu2_path, fmu3_path, tmp_path):
    spec = SCENARIOS[scenario]
    session = rumoca.Session(roots=[str(FMU_SOURCE_DIR)])
    model = session.loads(
        wrapper_source(spec["params"], spec["start"], spec["linearized"], spec["inputs"]),
        model="Wrapper",
        filename=str(tmp_path / "Wrapper.mo"),
    )
    result = model.simulate((0.0, 5.0), dt=0.01, config=rumoca.SimConfig(rtol=1e-10, atol=1e-10))
    times = np.asarray(result.time)
    from_rumoca = np.column_stack([np.asarray(result[f"plant.{name}"]) for name in STATES])
    assert times[0] == 0.0 and times[-1] == pytest.approx(5.0)
    # the initial state the wrapper set reached rumoca's solution
    expected_start = [spec["start"].get(n, 0.0) for n in STATES]
    np.testing.assert_allclose(from_rumoca[0], expected_start, atol=1e-12)

    from_fmu = fmu_trajectory(
        fmu2_path if version == 2 else fmu3_path,
        version,
        tmp_path,
        spec["params"],
        spec["start"],
        spec["linearized"],
        spec["inputs"],
        times,
    )
    error = np.max(np.abs(from_fmu - from_rumoca))
    assert np.max(np.abs(from_rumoca - from_rumoca[0])) > 0.1
    print(f"{scenario}, FMI {version}: max abs difference rumoca vs FMU {error:.3g}")
    assert error <= 1e-4, f"max abs difference rumoca vs FMU {error:.3g}"
