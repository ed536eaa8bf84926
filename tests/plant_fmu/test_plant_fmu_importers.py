"""Our FMU as other importers read it: ModelStructure dependencies, min/max, display units,
no FMI 2 ``time`` variable, states that take start values as fmpy's ``start_values`` sets
them, and a run in libcosim (FMI Library) with nothing logged amiss.

The dependencies are checked against the FMU's behaviour (Model Exchange: perturb each
known, see which outputs and derivatives move), the bounds against the C setters, and
the libcosim run against scipy's solve_ivp of plant.md's eq. (1).
"""

from __future__ import annotations

import ctypes
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

STATES = ("d", "theta", "d_dot", "theta_dot")
INPUTS = ("u", "F_dist", "tau_dist")
PLANT_MD = {"Mc": 18.04, "Mp": 4.06, "lg": 0.2, "Ir": 0.14, "eta_c": 44.84, "eta_p": 0.0015, "g": 9.81}
ACCELERATION_KNOWNS = {"theta", "d_dot", "theta_dot", "u", "F_dist", "tau_dist"}

_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


def _instantiate(fmu) -> list[str]:
    """Instantiate with C's calloc/free (not fmpy's Python memory callbacks, which crashed
    this process once in a full-suite run) and a logger; returns the list of log messages."""
    messages: list[str] = []
    if isinstance(fmu, (FMU2Slave, FMU2Model)):
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, name, status, category, message: messages.append(message.decode())
        )
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        fmu.test_callbacks = callbacks  # alive as long as the instance
        fmu.instantiate(callbacks=callbacks)
    else:
        fmu.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    return messages


@pytest.fixture
def description(fmu_path):
    return read_model_description(str(fmu_path))


def test_validate_fmu_finds_no_problem(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_outputs_depend_on_their_state_only_and_derivatives_on_eq_1(description):
    outputs = {u.variable.name: {d.name for d in u.dependencies} for u in description.outputs}
    assert outputs == {name: {name} for name in STATES}  # no input: no direct feed-through
    derivatives = {u.variable.name: {d.name for d in u.dependencies} for u in description.derivatives}
    assert derivatives == {
        "der(d)": {"d_dot"},
        "der(theta)": {"theta_dot"},
        "der(d_dot)": ACCELERATION_KNOWNS,
        "der(theta_dot)": ACCELERATION_KNOWNS,
    }


def test_physical_parameters_carry_their_minimum(description):
    variables = {v.name: v for v in description.modelVariables}
    for name in ("Mc", "Mp", "lg", "Ir"):
        assert float(variables[name].min) > 0.0, name  # inclusive in FMI: the smallest accepted value
    for name in ("eta_c", "eta_p", "g"):
        assert float(variables[name].min) == 0.0, name
    assert 0.0 < float(variables["rk_tolerance"].min) < float(variables["rk_tolerance"].max) < 1.0
    for name, start in PLANT_MD.items():
        assert float(variables[name].min) <= start, name


def test_theta_and_its_rates_display_in_degrees(description):
    units = {unit.name: {d.name: d for d in unit.displayUnits} for unit in description.unitDefinitions}
    for unit, display in (("rad", "deg"), ("rad/s", "deg/s"), ("rad/s2", "deg/s2")):
        assert units[unit][display].factor == pytest.approx(math.degrees(1.0), rel=1e-15)
        assert units[unit][display].offset == 0.0
    variables = {v.name: v for v in description.modelVariables}
    assert variables["theta"].displayUnit == "deg"
    assert variables["theta_dot"].displayUnit == "deg/s" and variables["der(theta)"].displayUnit == "deg/s"
    assert variables["der(theta_dot)"].displayUnit == "deg/s2"


def test_only_fmi3_declares_the_independent_time(description, version):
    independent = [v.name for v in description.modelVariables if v.causality == "independent"]
    assert independent == (["time"] if version == 3 else [])


def test_fmi2_value_reference_of_time_is_unknown_to_the_fmu(fmu2_path, tmp_path):
    """FMI 3.0's time has value reference 0; in FMI 2.0 no variable has it and getReal refuses it."""
    description = read_model_description(str(fmu2_path))
    unzipdir = extract(str(fmu2_path), str(tmp_path / "x"))
    fmu = FMU2Slave(
        guid=description.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=description.coSimulation.modelIdentifier,
        instanceName="t",
    )
    messages = _instantiate(fmu)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        assert 0 not in {v.valueReference for v in description.modelVariables}
        with pytest.raises(FMICallException):
            fmu.getReal([0])
        assert any("no Real variable has value reference 0" in message for message in messages), messages
    finally:
        fmu.freeInstance()


class _ModelExchange:
    """Our FMU in Model Exchange, initialised, in continuous-time mode (FMI 2 or 3)."""

    def __init__(self, fmu_path, version, tmp_path):
        self.description = read_model_description(str(fmu_path))
        self.version = version
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        unzipdir = extract(str(fmu_path), str(tmp_path / "me"))
        common = dict(
            unzipDirectory=unzipdir, modelIdentifier=self.description.modelExchange.modelIdentifier, instanceName="me"
        )
        if version == 2:
            self.fmu = FMU2Model(guid=self.description.guid, **common)
            _instantiate(self.fmu)
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
            self.fmu.exitInitializationMode()
            self.fmu.newDiscreteStates()
        else:
            self.fmu = FMU3Model(guid=self.description.guid, **common)
            _instantiate(self.fmu)
            self.fmu.enterInitializationMode(startTime=0.0)
            self.fmu.exitInitializationMode()
            self.fmu.updateDiscreteStates()
        self.fmu.enterContinuousTimeMode()

    def set(self, values: dict[str, float]) -> None:
        states = (ctypes.c_double * len(STATES))(*(values[name] for name in STATES))
        self.fmu.setContinuousStates(states, len(STATES))
        inputs = [self.vr[name] for name in INPUTS]
        setter = self.fmu.setReal if self.version == 2 else self.fmu.setFloat64
        setter(inputs, [values[name] for name in INPUTS])

    def get(self, names) -> np.ndarray:
        getter = self.fmu.getReal if self.version == 2 else self.fmu.getFloat64
        return np.array(getter([self.vr[name] for name in names]))

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def test_declared_dependencies_are_those_the_fmu_shows(fmu_path, version, tmp_path, description):
    """Perturb each known at a generic point: exactly the declared unknowns move."""
    unknowns = [u.variable.name for u in description.outputs] + [u.variable.name for u in description.derivatives]
    declared = {
        u.variable.name: {d.name for d in u.dependencies}
        for u in list(description.outputs) + list(description.derivatives)
    }
    point = {"d": 0.4, "theta": 0.7, "d_dot": -0.3, "theta_dot": 1.1, "u": 2.0, "F_dist": -0.5, "tau_dist": 0.2}
    model = _ModelExchange(fmu_path, version, tmp_path)
    try:
        model.set(point)
        base = model.get(unknowns)
        for known in (*STATES, *INPUTS):
            model.set({**point, known: point[known] + 0.01})
            moved = {name for name, a, b in zip(unknowns, base, model.get(unknowns), strict=True) if a != b}
            expected = {name for name in unknowns if known in declared[name]}
            assert moved == expected, known
    finally:
        model.close()


@pytest.mark.parametrize("name", ["Mc", "Mp", "lg", "Ir", "eta_c", "eta_p", "g", "rk_tolerance"])
def test_the_setters_enforce_exactly_the_declared_bounds(name, fmu_path, version, tmp_path, description):
    """The bound itself is accepted (FMI's min/max are inclusive), the next double outward is not."""
    variable = next(v for v in description.modelVariables if v.name == name)
    unzipdir = extract(str(fmu_path), str(tmp_path / "b"))
    slave_class = FMU2Slave if version == 2 else FMU3Slave
    cases = []
    for bound, outward in ((variable.min, -math.inf), (variable.max, math.inf)):
        if bound is not None:
            cases += [(float(bound), True), (math.nextafter(float(bound), outward), False)]
    assert cases
    for value, accepted in cases:
        fmu = slave_class(
            guid=description.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=description.coSimulation.modelIdentifier,
            instanceName="b",
        )
        _instantiate(fmu)  # a fresh instance each time: a refused value leaves it in its error state
        setter = fmu.setReal if version == 2 else fmu.setFloat64
        try:
            if accepted:
                setter([variable.valueReference], [value])
            else:
                with pytest.raises(FMICallException):
                    setter([variable.valueReference], [value])
        finally:
            fmu.freeInstance()


# --------------------------------------------------------------------------- libcosim

_LIBCOSIM_RUN = r"""
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

fmu, stop, step = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
initial, read = json.loads(sys.argv[4]), json.loads(sys.argv[5])
log_output_level(CosimLogLevel.INFO)  # libcosim logs to stdout: info, warning, error, fatal
execution = CosimExecution.from_step_size(step_size=round(step * 1e9))  # nanoseconds
index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=fmu, instance_name="plant"))
observer = CosimObserver.create_last_value()
execution.add_observer(observer=observer)
for vr, value in initial:
    assert execution.real_initial_value(index, vr, value)
assert execution.simulate_until(target_time=round(stop * 1e9))
sys.stdout.flush()
print("RESULT " + json.dumps(observer.last_real_values(index, read)), flush=True)
"""


def _eq_1(t, x, p, u):
    """plant.md eq. (1) with F_dist = tau_dist = 0: [d, theta, d', theta']'."""
    _, theta, d_dot, theta_dot = x
    mass = np.array(
        [
            [p["Mc"] + p["Mp"], p["Mp"] * p["lg"] * math.cos(theta)],
            [p["Mp"] * p["lg"] * math.cos(theta), p["Ir"] + p["Mp"] * p["lg"] ** 2],
        ]
    )
    rhs = np.array(
        [
            u - p["eta_c"] * d_dot + p["Mp"] * p["lg"] * theta_dot**2 * math.sin(theta),
            -p["eta_p"] * theta_dot - p["Mp"] * p["g"] * p["lg"] * math.sin(theta),
        ]
    )
    return [d_dot, theta_dot, *np.linalg.solve(mass, rhs)]


def test_libcosim_runs_the_fmi2_fmu_with_no_error_logged_on_eq_1s_trajectory(fmu2_path):
    """libcosim (FMI Library) imports FMI 2.0 only; its libcosimpy build crashes on any FMI 3.0 FMU."""
    description = read_model_description(str(fmu2_path))
    vr = {v.name: v.valueReference for v in description.modelVariables}
    x0 = {"d": 0.1, "theta": 0.3, "d_dot": 0.0, "theta_dot": -0.2}  # the states' start values
    force, stop = 1.5, 3.0
    initial = [[vr[name], value] for name, value in x0.items()] + [[vr["u"], force]]
    completed = subprocess.run(
        [
            sys.executable,
            "-c",
            _LIBCOSIM_RUN,
            str(fmu2_path),
            str(stop),
            "0.01",
            json.dumps(initial),
            json.dumps([vr[name] for name in STATES]),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    log = (completed.stdout + completed.stderr).splitlines()
    assert completed.returncode == 0, log[-20:]
    assert any("[info]" in line for line in log), "libcosim's log was not captured"
    bad = [line for line in log if any(level in line for level in ("[warning]", "[error]", "[fatal]"))]
    assert bad == []
    (result,) = [json.loads(line.removeprefix("RESULT ")) for line in log if line.startswith("RESULT ")]

    reference = solve_ivp(
        _eq_1, (0.0, stop), list(x0.values()), args=(PLANT_MD, force), method="DOP853", rtol=1e-12, atol=1e-12
    ).y[:, -1]
    assert np.max(np.abs(np.array(result) - reference)) <= 1e-7


# --------------------------------------------------------------------------- start values

START = {"d": 0.1, "theta": 0.3, "d_dot": -0.2, "theta_dot": 0.5}


def test_states_are_outputs_with_an_exact_start_value(description):
    """As the Reference FMUs' VanDerPol x0: output, continuous, initial exact, a start value;
    no separate initial-state parameters."""
    variables = {v.name: v for v in description.modelVariables}
    for name in STATES:
        v = variables[name]
        assert (v.causality, v.variability, v.initial, float(v.start)) == ("output", "continuous", "exact", 0.0), name
    assert not {"d0", "theta0", "d_dot0", "theta_dot0"} & set(variables)
    assert not {u.variable.name for u in description.initialUnknowns} & set(STATES)


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
@pytest.mark.parametrize("moved", [*STATES, "all"])
def test_fmpy_start_values_set_the_initial_state(moved, interface, fmu_path, version):
    """``simulate_fmu(fmu, start_values={'theta': 0.3})`` starts eq. (1) from that state."""
    start = dict(START) if moved == "all" else {moved: START[moved]}
    x0 = [start.get(name, 0.0) for name in STATES]
    force, stop = 1.5, 2.0
    result = simulate_fmu(
        str(fmu_path),
        fmi_type=interface,
        stop_time=stop,
        output_interval=0.05,
        relative_tolerance=1e-10,
        start_values={**start, "u": force},
        output=list(STATES),
    )
    simulated = np.column_stack([result[name] for name in STATES])
    np.testing.assert_array_equal(simulated[0], x0)
    reference = solve_ivp(
        _eq_1, (0.0, stop), x0, args=(PLANT_MD, force), method="DOP853", t_eval=result["time"], rtol=1e-12, atol=1e-12
    ).y.T
    assert np.max(np.abs(simulated - reference)) <= (1e-8 if interface == "CoSimulation" else 1e-6)


def test_a_state_set_in_initialization_mode_is_the_initial_state(fmu_path, version, tmp_path, description):
    """FMI 2.0 (the fmi2SetReal table) and FMI 3.0 let an importer set a variable with
    initial = "exact" in Initialization Mode too, as libcosim's initial values are set."""
    vr = {v.name: v.valueReference for v in description.modelVariables}
    unzipdir = extract(str(fmu_path), str(tmp_path / "cs"))
    common = dict(
        guid=description.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=description.coSimulation.modelIdentifier,
        instanceName="init",
    )
    fmu = FMU2Slave(**common) if version == 2 else FMU3Slave(**common)
    _instantiate(fmu)
    force, h = 1.5, 0.1
    try:
        if version == 2:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=0.0)
        setter = fmu.setReal if version == 2 else fmu.setFloat64
        getter = fmu.getReal if version == 2 else fmu.getFloat64
        setter([vr[name] for name in (*STATES, "u")], [*(START[name] for name in STATES), force])
        fmu.exitInitializationMode()
        assert getter([vr[name] for name in STATES]) == [START[name] for name in STATES]
        fmu.doStep(0.0, h) if version == 2 else fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
        stepped = np.array(getter([vr[name] for name in STATES]))
    finally:
        fmu.terminate()
        fmu.freeInstance()
    reference = solve_ivp(
        _eq_1,
        (0.0, h),
        [START[name] for name in STATES],
        args=(PLANT_MD, force),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
    ).y[:, -1]
    assert np.max(np.abs(stepped - reference)) <= 1e-7
