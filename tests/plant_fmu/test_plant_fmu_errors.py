"""Each bad value of plant.md gives an FMI error status and a log line naming it.

Bad values: a non-positive mass, inertia or length, a negative damping, a non-finite
parameter or input, a state that becomes non-finite. The log lines are captured
through the logger callback handed to the FMU (FMI 2: fmi2CallbackFunctions.logger,
FMI 3: the logMessage callback), and the status through fmpy's FMICallException.
"""

from __future__ import annotations

import ctypes
import math
import re
import shutil
from pathlib import Path

import pytest
from fmpy import read_model_description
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

FMI_ERROR = 3

_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


class Captured:
    """An FMU instance whose log messages are kept as (status, category, message)."""

    def __init__(self, fmu_path: Path, version: int, tmp_path: Path, *, model_exchange: bool = False):
        description = read_model_description(str(fmu_path))
        unzipdir = tmp_path / f"fmu{version}"
        if not unzipdir.exists():
            shutil.unpack_archive(str(fmu_path), unzipdir, format="zip")
        self.version = version
        self.vrs = {v.name: v.valueReference for v in description.modelVariables}
        cls = {(2, False): FMU2Slave, (2, True): FMU2Model, (3, False): FMU3Slave, (3, True): FMU3Model}[
            (version, model_exchange)
        ]
        interface = description.modelExchange if model_exchange else description.coSimulation
        self.fmu = cls(
            guid=description.guid,
            unzipDirectory=str(unzipdir),
            modelIdentifier=interface.modelIdentifier,
            instanceName="bad",
        )
        self.messages: list[tuple[int, str, str]] = []
        if version == 2:

            def logger(env, instance_name, status, category, message):
                self.messages.append((status, category.decode(), message.decode()))

            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = fmi2CallbackLoggerTYPE(logger)
            self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
            self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
            self.fmu.instantiate(callbacks=self._callbacks)
            self.fmu.setupExperiment(startTime=0.0)
        else:

            def log_message(env, status, category, message):
                self.messages.append((status, category.decode(), message.decode()))

            self.fmu.instantiate(logMessage=log_message)

    def set_real(self, name: str, value: float) -> None:
        setter = self.fmu.setReal if self.version == 2 else self.fmu.setFloat64
        setter([self.vrs[name]], [value])

    def initialise(self) -> None:
        if self.version == 2:
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()

    def errors(self) -> list[str]:
        return [message for status, _, message in self.messages if status == FMI_ERROR]

    def close(self) -> None:
        self.fmu.freeInstance()

    def __enter__(self) -> Captured:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


BAD_PARAMETERS = [
    ("Mc", 0.0, "must be positive"),
    ("Mp", -4.06, "must be positive"),
    ("lg", 0.0, "must be positive"),
    ("Ir", -0.14, "must be positive"),
    ("eta_c", -1.0, "must not be negative"),
    ("eta_p", -0.0015, "must not be negative"),
    ("g", math.nan, "is not finite"),
    ("Mc", math.inf, "is not finite"),
    ("d", math.inf, "is not finite"),  # a state's start value
    ("theta", math.nan, "is not finite"),
    ("rk_tolerance", 0.0, "is out of range"),
]


def _value_text(value: float) -> str:
    """How C's %g prints the value."""
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:g}"


@pytest.mark.parametrize("name, value, reason", BAD_PARAMETERS, ids=[f"{n}={v}" for n, v, _ in BAD_PARAMETERS])
def test_bad_parameter_is_an_error_naming_it(name, value, reason, fmu_path, version, tmp_path):
    with Captured(fmu_path, version, tmp_path) as fmu:
        with pytest.raises(FMICallException) as raised:
            fmu.set_real(name, value)
        assert raised.value.status == FMI_ERROR
        errors = fmu.errors()
        assert len(errors) == 1, fmu.messages
        assert f"{name} = {_value_text(value)} {reason}" in errors[0]


BAD_INPUTS = [("u", math.nan), ("F_dist", math.inf), ("tau_dist", -math.inf)]


@pytest.mark.parametrize("name, value", BAD_INPUTS, ids=[n for n, _ in BAD_INPUTS])
def test_non_finite_input_during_stepping_is_an_error_naming_it(name, value, fmu_path, version, tmp_path):
    with Captured(fmu_path, version, tmp_path) as fmu:
        fmu.initialise()
        fmu.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
        with pytest.raises(FMICallException) as raised:
            fmu.set_real(name, value)
        assert raised.value.status == FMI_ERROR
        assert len(fmu.errors()) == 1, fmu.messages
        assert f"{name} = {_value_text(value)} is not finite" in fmu.errors()[0]


def test_state_overflowing_during_a_step_is_an_error_naming_it(fmu_path, version, tmp_path):
    """An undamped cart under a finite but enormous force: d passes the largest double.

    With Mc = 1 kg, eta_c = 0 and a negligible pendulum, d = u t^2 / 2 overflows at
    t = sqrt(2 * 1.797e308 / 1e300) = 1.9e4 s, inside the one long doStep.
    """
    with Captured(fmu_path, version, tmp_path) as fmu:
        for name, value in (("Mc", 1.0), ("Mp", 1e-300), ("eta_c", 0.0)):
            fmu.set_real(name, value)
        fmu.initialise()
        fmu.set_real("u", 1e300)
        with pytest.raises(FMICallException) as raised:
            fmu.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e5)
        assert raised.value.status == FMI_ERROR
        assert len(fmu.errors()) == 1, fmu.messages
        message = fmu.errors()[0]
        assert "the state becomes non-finite" in message and ": d = inf" in message, message
        overflow_time = float(re.search(r"after t = ([0-9.e+]+)", message).group(1))
        assert overflow_time == pytest.approx(math.sqrt(2 * (1.7976931348623157e308 / 1e300)), rel=1e-3)


def test_runaway_fast_dynamics_stop_with_an_error_not_a_hang(fmu_path, version, tmp_path):
    """u = 1.7e308 N spins the pendulum at ~1e154 rad/s: the step budget ends the doStep."""
    with Captured(fmu_path, version, tmp_path) as fmu:
        fmu.initialise()
        fmu.set_real("u", 1.7e308)
        with pytest.raises(FMICallException) as raised:
            fmu.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=100.0)
        assert raised.value.status == FMI_ERROR
        message = fmu.errors()[0]
        assert "steps without reaching t = 100" in message and "u = 1.7e+308" in message, message


def test_state_with_non_finite_derivative_is_an_error_naming_it(fmu_path, version, tmp_path):
    """A start value theta_dot = 1e160 is finite, but theta_dot^2 overflows: der(d_dot) is not finite."""
    with Captured(fmu_path, version, tmp_path) as fmu:
        fmu.set_real("theta_dot", 1e160)
        with pytest.raises(FMICallException) as raised:
            fmu.initialise()
        assert raised.value.status == FMI_ERROR
        assert len(fmu.errors()) == 1, fmu.messages
        message = fmu.errors()[0]
        # printf writes a NaN as "nan" or "-nan" depending on its sign bit
        assert re.search(r"der\(d_dot\) = -?nan is not finite", message), message
        assert "theta_dot = 1e+160" in message
        assert "the state d_dot becomes non-finite" in message


def test_model_exchange_rejects_a_non_finite_state(fmu_path, version, tmp_path):
    with Captured(fmu_path, version, tmp_path, model_exchange=True) as fmu:
        fmu.initialise()
        fmu.fmu.enterContinuousTimeMode()
        states = (ctypes.c_double * 4)(0.0, 0.1, math.nan, 0.0)
        with pytest.raises(FMICallException) as raised:
            fmu.fmu.setContinuousStates(states, 4)
        assert raised.value.status == FMI_ERROR
        assert "state d_dot = nan is not finite" in fmu.errors()[0], fmu.messages


def test_fixed_parameter_after_initialisation_is_an_error_naming_it(fmu_path, version, tmp_path):
    with Captured(fmu_path, version, tmp_path) as fmu:
        fmu.initialise()
        with pytest.raises(FMICallException):
            fmu.set_real("Mc", 10.0)
        assert "parameter Mc" in fmu.errors()[0] and "fixed" in fmu.errors()[0], fmu.messages


def test_state_start_value_after_initialisation_is_an_error_naming_it(fmu_path, version, tmp_path):
    """A state takes its start value before initialisation ends, and is then the model's."""
    with Captured(fmu_path, version, tmp_path) as fmu:
        fmu.set_real("theta", 0.25)
        fmu.initialise()
        getter = fmu.fmu.getReal if version == 2 else fmu.fmu.getFloat64
        assert getter([fmu.vrs["theta"]]) == [0.25]
        with pytest.raises(FMICallException):
            fmu.set_real("theta", 0.5)
        message = fmu.errors()[0]
        assert "state theta" in message and "start value only before initialisation ends" in message, fmu.messages


def test_step_from_the_wrong_time_is_an_error(fmu_path, version, tmp_path):
    with Captured(fmu_path, version, tmp_path) as fmu:
        fmu.initialise()
        with pytest.raises(FMICallException):
            fmu.fmu.doStep(currentCommunicationPoint=1.0, communicationStepSize=0.1)
        assert "currentCommunicationPoint = 1" in fmu.errors()[0], fmu.messages


@pytest.mark.parametrize("step", [0.0, -0.1, math.nan])
def test_non_positive_step_is_an_error(step, fmu_path, version, tmp_path):
    with Captured(fmu_path, version, tmp_path) as fmu:
        fmu.initialise()
        with pytest.raises(FMICallException):
            fmu.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=step)
        assert "communicationStepSize" in fmu.errors()[0], fmu.messages


def test_wide_range_of_step_sizes_is_accepted(fmu_path, version, tmp_path):
    with Captured(fmu_path, version, tmp_path) as fmu:
        fmu.set_real("theta", 0.5)
        fmu.initialise()
        t = 0.0
        for step in (1e-9, 1e-6, 1e-3, 0.7, 30.0):
            fmu.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
            t += step
        assert fmu.errors() == []


def test_call_out_of_sequence_is_an_error_naming_the_state(fmu_path, version, tmp_path):
    with Captured(fmu_path, version, tmp_path) as fmu:
        with pytest.raises(FMICallException):
            fmu.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
        assert fmu.errors() == [f"fmi{version}DoStep: not allowed in state Instantiated"], fmu.messages
