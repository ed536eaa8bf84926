"""cosim.fmi.DormandPrinceIntegrator (DOPRI5) on a scripted FMU with a time event.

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

from cosim.fmi import DormandPrinceIntegrator, IntegratorError

M = np.array([[0.0, 1.0], [-40.0, -0.8]])
T_EVENT = 0.0105
JUMP = np.array([1.0, -1.0])  # does not commute with M, so the event time matters


class ScriptedModelExchange:
    """The ModelExchangeCalls protocol implemented in Python for x' = M x."""

    def __init__(self, x0, *, event_time=T_EVENT, fail_after=None):
        self.t = 0.0
        self.x = np.array(x0, dtype=float)
        self.event_time = event_time
        self.events_at: list[float] = []
        self.fail_after = fail_after
        self.evaluations = 0
        self.pointers: list = []
        self.terminate_at: float | None = None

    # hot-path callables: () -> status
    def time_setter(self):
        def set_time(t):
            self.t = t
            return 0

        return set_time

    def states_setter(self, buffer, n):
        def set_states():
            self.x[:] = np.ctypeslib.as_array(buffer)[:n]
            return 0

        return set_states

    def derivatives_getter(self, pointer, n):
        self.pointers.append(pointer)

        def get_derivatives():
            self.evaluations += 1
            if self.fail_after is not None and self.evaluations > self.fail_after:
                return 3
            dx = M @ self.x
            for i in range(n):
                pointer[i] = dx[i]
            return 0

        return get_derivatives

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
        return 0, False, self.terminate_at is not None and self.t >= self.terminate_at


def _exact(x0, t):
    x0 = np.asarray(x0, dtype=float)
    if t <= T_EVENT:
        return expm(M * t) @ x0
    return expm(M * (t - T_EVENT)) @ (JUMP * (expm(M * T_EVENT) @ x0))


@pytest.mark.parametrize("h", [1e-3, 4e-3, 0.05])
def test_dopri5_with_time_event_matches_matrix_exponential(h):
    x0 = [1.0, -0.5]
    fmu = ScriptedModelExchange(x0)
    stepper = DormandPrinceIntegrator(fmu, n_states=2, rtol=1e-10)
    stepper.start(0.0)
    n = round(0.2 / h)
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
    stepper = DormandPrinceIntegrator(fmu, n_states=2, rtol=1e-10)
    stepper.start(0.0)
    with pytest.raises(IntegratorError, match=r"evaluating the derivatives at t = .* returned Error") as caught:
        for k in range(100):
            stepper.advance(k * 1e-3, 1e-3)
    assert caught.value.status == 3 and caught.value.terminated_at is None


def test_terminate_request_carries_the_time_reached():
    fmu = ScriptedModelExchange([1.0, 0.0], event_time=None)
    fmu.terminate_at = 0.0035
    stepper = DormandPrinceIntegrator(fmu, n_states=2, rtol=1e-10)
    stepper.start(0.0)
    with pytest.raises(IntegratorError, match="requested to terminate") as caught:
        for k in range(10):
            stepper.advance(k * 1e-3, 1e-3)
    assert caught.value.status is None
    reached = caught.value.terminated_at
    assert 0.0035 <= reached <= 0.004  # the first accepted internal step at or after the request
    np.testing.assert_allclose(stepper.x, expm(M * reached) @ [1.0, 0.0], atol=1e-9)


def test_non_contiguous_step_is_refused():
    stepper = DormandPrinceIntegrator(ScriptedModelExchange([1.0, 0.0]), n_states=2, rtol=1e-10)
    stepper.start(0.0)
    stepper.advance(0.0, 1e-3)
    with pytest.raises(IntegratorError, match="communication steps must be contiguous"):
        stepper.advance(0.5, 1e-3)


def test_scripted_fmu_implements_the_protocol_and_gets_double_pointers():
    """What the integrator hands the FMU is what FMI's C signature expects: double*."""
    fmu = ScriptedModelExchange([1.0, 0.0])
    DormandPrinceIntegrator(fmu, n_states=2, rtol=1e-10)
    assert len(fmu.pointers) == 7  # one buffer per Dormand-Prince stage
    assert all(isinstance(p, ctypes.POINTER(ctypes.c_double)) for p in fmu.pointers)
    assert len({ctypes.addressof(p.contents) for p in fmu.pointers}) == 7


def test_warning_status_is_reported_and_integration_goes_on():
    """A Warning from set_time is passed to on_warning with the time; the result is unchanged."""
    x0 = [1.0, -0.5]
    fmu = ScriptedModelExchange(x0)
    set_time = fmu.time_setter()
    warned_at = 0.0045

    def warning_time_setter():
        def set_time_warning(t):
            set_time(t)
            return 1 if t == pytest.approx(warned_at, abs=1e-15) else 0

        return set_time_warning

    fmu.time_setter = warning_time_setter
    warnings = []
    stepper = DormandPrinceIntegrator(
        fmu, n_states=2, rtol=1e-10, on_warning=lambda what, t: warnings.append((what, t))
    )
    stepper.start(0.0)
    h = 5e-4
    for k in range(20):
        stepper.advance(k * h, h)
    assert warnings and all(t == pytest.approx(warned_at) for _, t in warnings)
    assert "evaluating the derivatives at t = 0.0045 s" in warnings[0][0]
    np.testing.assert_allclose(stepper.x, _exact(x0, 20 * h), atol=1e-9)
