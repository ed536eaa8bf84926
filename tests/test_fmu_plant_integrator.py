"""The adapter's Model Exchange integrator (DOPRI5) on a scripted FMU with a time event.

A Python stand-in for the FMI calls (no binary) models ``x' = M x`` (a damped
oscillator) whose velocity is reversed at a time event at t_e = 10.5 ms, a point inside
a communication interval. The reference is the matrix exponential: the adapter must
stop exactly at t_e, run the event iteration, and carry on, with 1e-9 accuracy.
"""

from __future__ import annotations

import ctypes
import numpy as np
import pytest
from scipy.linalg import expm

from cosim.errors import SimulationError
from cosim.fmu_plant import _ModelExchangeStepper

M = np.array([[0.0, 1.0], [-40.0, -0.8]])
T_EVENT = 0.0105
JUMP = np.array([1.0, -1.0])  # does not commute with M, so the event time matters


class ScriptedModelExchange:
    """The calls _ModelExchangeStepper makes, implemented in Python for x' = M x."""

    component = None

    def __init__(self, x0, *, event_time=T_EVENT, fail_after=None):
        self.t = 0.0
        self.x = np.array(x0, dtype=float)
        self.event_time = event_time
        self.events_at: list[float] = []
        self.fail_after = fail_after
        self.evaluations = 0

    # raw hot-path functions: (component, ...) -> status
    def _raw_set_time(self, _c, t):
        self.t = t
        return 0

    def _raw_set_states(self, _c, buffer, n):
        self.x[:] = np.ctypeslib.as_array(buffer)[:n]
        return 0

    def _raw_get_derivatives(self, _c, pointer, n):
        self.evaluations += 1
        if self.fail_after is not None and self.evaluations > self.fail_after:
            return 3
        dx = M @ self.x
        for i in range(n):
            pointer[i] = dx[i]
        return 0

    # mode changes
    def event_iteration(self):
        if self.t == 0.0:  # at initialisation: announce the time event
            return False, self.event_time
        self.events_at.append(self.t)
        self.x *= JUMP  # the event's jump of the continuous state (velocity reversal)
        return False, None

    def enter_event_mode(self):
        pass

    def enter_continuous_time_mode(self):
        pass

    def get_states(self, buffer, n):
        for i in range(n):
            buffer[i] = self.x[i]

    def get_nominals(self, buffer, n):
        for i in range(n):
            buffer[i] = 1.0

    def completed_integrator_step(self):
        return 0, False, False


class FakePlant:
    def _fail(self, what, *, status):
        raise SimulationError(what)


def _exact(x0, t):
    x0 = np.asarray(x0, dtype=float)
    if t <= T_EVENT:
        return expm(M * t) @ x0
    return expm(M * (t - T_EVENT)) @ (JUMP * (expm(M * T_EVENT) @ x0))


@pytest.mark.parametrize("h", [1e-3, 4e-3, 0.05])
def test_dopri5_with_time_event_matches_matrix_exponential(h):
    x0 = [1.0, -0.5]
    fmu = ScriptedModelExchange(x0)
    stepper = _ModelExchangeStepper(fmu, FakePlant(), n_states=2, rtol=1e-10)
    stepper.start(0.0)
    n = int(round(0.2 / h))
    worst = 0.0
    for k in range(n):
        stepper.advance(k * h, h)
        worst = max(worst, np.abs(stepper.x - _exact(x0, (k + 1) * h)).max())
        # the FMU holds the state at the communication point, for its outputs
        assert fmu.t == (k * h) + h
        np.testing.assert_array_equal(fmu.x, stepper.x)
    assert fmu.events_at == [T_EVENT]  # hit exactly, once
    assert worst < 1e-9


def test_derivative_failure_is_reported():
    fmu = ScriptedModelExchange([1.0, 0.0], fail_after=20)
    stepper = _ModelExchangeStepper(fmu, FakePlant(), n_states=2, rtol=1e-10)
    stepper.start(0.0)
    with pytest.raises(SimulationError, match=r"evaluating the derivatives at t = .* returned Error"):
        for k in range(100):
            stepper.advance(k * 1e-3, 1e-3)


def test_pointer_type_is_what_the_fmu_receives():
    """The stage buffers passed to the FMU are views of the integrator's stage matrix."""
    fmu = ScriptedModelExchange([1.0, 0.0])
    stepper = _ModelExchangeStepper(fmu, FakePlant(), n_states=2, rtol=1e-10)
    pointer = stepper._k_ptr[3]
    assert isinstance(pointer, ctypes.POINTER(ctypes.c_double))
    pointer[1] = 42.0
    assert stepper._K[3, 1] == 42.0
