"""The Model Exchange integrator: Dormand-Prince 5(4) between communication points.

:class:`DormandPrinceIntegrator` advances a Model Exchange FMU (any object that
implements :class:`cosim.fmi.calls.ModelExchangeCalls`) over one communication
interval at a time, the inputs held.

Method
------
Chosen for accuracy first: an embedded explicit Runge-Kutta method, Dormand-Prince
5(4) with local extrapolation and FSAL (Dormand & Prince 1980; Hairer, Norsett,
Wanner I, II.5), error-controlled per component with ``rtol`` (default 1e-10) and
``atol_i = rtol * nominal_i`` (the state's ``nominal`` attribute, default 1),
root-mean-square error norm, step-size control factor ``0.9 * err**(-1/5)`` bounded
to [0.2, 5]. Internal steps never cross a communication point (the input is
discontinuous there) nor a time event; the step size is carried over between
communication points. Written in Python over preallocated ctypes/numpy buffers,
about 6 derivative evaluations per internal step; the arithmetic of a step (stage
states, error norm, step-size factor) is C (``csrc/dopri5.c``, through
:class:`cosim.fmi.compiled_step.Dopri5`), shared with the compiled closed loop's ME step
(``csrc/me_step.c``), so that both round alike.

This class is the reference implementation. The compiled closed loop runs
:meth:`DormandPrinceIntegrator.advance` in C on this object's own buffers
and hands back to :meth:`DormandPrinceIntegrator.handle_compiled_stop` whatever the
plain step does not cover (statuses other than OK, events, terminate requests), so
that this code decides them in both loops.

Why not CVODE (fmpy.sundials) re-initialised at each communication point: every
restart begins again at order 1 with a small first step, so a short interval costs
several evaluations for what one Dormand-Prince step does at this tolerance; why not
scipy's solve_ivp: its fixed per-call overhead (a few hundred microseconds) would
dominate at 1 kHz. State events (event indicators) are not located by this
integrator (the adapter refuses an ME-only FMU that declares them); time events
(``nextEventTime``) end an internal step exactly and are handled by the FMI event
iteration.

Errors
------
Every failure raises :class:`IntegratorError` carrying the FMU status (or None when
the integrator itself gave up) and, when the FMU asked to terminate, the time it
reached; the caller (the plant adapter) turns it into its own error.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable

import numpy as np

from cosim.fmi.calls import ModelExchangeCalls, status_label
from cosim.fmi.compiled_step import Dopri5

__all__ = ["DormandPrinceIntegrator", "IntegratorError"]

# What a compiled Model Exchange step hands back to this integrator
# (:meth:`DormandPrinceIntegrator.handle_compiled_stop`): the cases it does not handle itself.
HAND_BACK_DERIVATIVES_STATUS = 1  # a set-time / set-states / get-derivatives status other than OK
HAND_BACK_COMPLETED_STEP = 2  # completedIntegratorStep: not OK, enterEventMode or terminateSimulation
HAND_BACK_TIME_EVENT = 3  # an accepted step ended at the next time event
HAND_BACK_NON_FINITE = 4  # the error norm is not finite (aux: the step size)
HAND_BACK_STEP_COLLAPSE = 5  # the step size fell below its floor (aux: the step size)
HAND_BACK_NOT_CONTIGUOUS = 6  # the step does not start where the integrator stands


class IntegratorError(Exception):
    """The integration over a communication interval failed.

    Attributes
    ----------
    status : int or None
        The FMU status of the failing call (2 Discard, 3 Error, 4 Fatal), or None
        when the integrator gave up by itself (non-finite state, step size collapse,
        non-contiguous steps) or the FMU asked to terminate.
    terminated_at : float or None
        Set when the FMU asked to terminate the simulation: the time (s) it reached,
        up to which the results are valid.
    """

    def __init__(self, message: str, *, status: int | None = None, terminated_at: float | None = None):
        super().__init__(message)
        self.status = status
        self.terminated_at = terminated_at


class DormandPrinceIntegrator:
    """Integrates a Model Exchange FMU's derivatives between communication points.

    Parameters
    ----------
    calls : ModelExchangeCalls
        The FMU's Model Exchange calls (time, states, derivatives, event handling),
        instantiated and initialised (in event mode after initialisation).
    n_states : int
        Number of continuous states.
    rtol : float
        Relative tolerance; the absolute tolerance of state i is ``rtol * nominal_i``.
    completed_step_needed : bool, keyword-only
        Call ``completedIntegratorStep`` after each accepted step (default), unless
        the FMU declares ``completedIntegratorStepNotNeeded``.
    on_warning : callable, optional, keyword-only
        ``on_warning(what, t)`` for each call that returned the status Warning
        (integration goes on); default: ignored.

    Attributes
    ----------
    x : numpy.ndarray
        The continuous state at :attr:`time` (FMU units).
    time : float
        The time (s) the integrator has reached.
    n : int
        Number of continuous states.
    rtol : float
        Relative tolerance.
    abs_tolerances : numpy.ndarray
        Absolute tolerance of each state (``rtol`` times its nominal value).
    stage_states : numpy.ndarray
        The stage state, the buffer the FMU's set-states call reads (FMU units).
    stage_derivatives : numpy.ndarray, shape (7, n)
        The stage derivatives K, row i written by stage i's get-derivatives call.
    step_size : float or None
        The step size carried over to the next communication interval (None: none yet).
    next_event : float or None
        The next time event the FMU announced (None: none).
    completed_step_needed : bool
        ``completedIntegratorStep`` is called after each accepted step.

    A compiled Model Exchange step (:class:`cosim.fmi.native.NativeStepInterface`)
    works on these same buffers and hands ``time``, ``step_size`` and ``next_event``
    back when it stops.
    """

    def __init__(
        self,
        calls: ModelExchangeCalls,
        n_states: int,
        rtol: float,
        *,
        completed_step_needed: bool = True,
        on_warning: Callable[[str, float], None] | None = None,
    ):
        self._calls = calls
        self._on_warning = on_warning or (lambda what, t: None)
        self.n = n = n_states
        self.rtol = rtol
        self.stage_derivatives = np.zeros((7, n))
        k_pointers = [self.stage_derivatives[i].ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for i in range(7)]
        self._x_c = (ctypes.c_double * max(n, 1))()
        self.stage_states = np.ctypeslib.as_array(self._x_c)[:n]
        self.x = np.zeros(n)
        self.abs_tolerances = np.full(n, rtol)
        self.step_size: float | None = None
        self.next_event: float | None = None
        self._set_time = calls.time_setter()
        self._set_states = calls.states_setter(self._x_c, n)
        self._get_derivatives = [calls.derivatives_getter(k_pointers[i], n) for i in range(7)]
        self.completed_step_needed = completed_step_needed
        self.time = 0.0
        self._dopri5 = Dopri5()
        self._nodes = self._dopri5.nodes

    def _event_iteration(self, t: float) -> None:
        terminate, next_time = self._calls.event_iteration()
        if terminate:
            raise IntegratorError(f"the FMU requested to terminate the simulation at t = {t:.12g} s", terminated_at=t)
        self.next_event = next_time
        self._calls.enter_continuous_time_mode()
        self._calls.get_states(self._x_c, self.n)
        self.x[:] = self.stage_states

    def start(self, t0: float) -> None:
        """After initialisation at ``t0`` (s): event iteration, continuous-time mode, read states."""
        calls = self._calls
        self._event_iteration(t0)
        if self.n:
            nominal = (ctypes.c_double * self.n)()
            calls.get_nominals(nominal, self.n)
            nominals = np.abs(np.ctypeslib.as_array(nominal)[: self.n])
            nominals[~np.isfinite(nominals) | (nominals == 0)] = 1.0
            self.abs_tolerances = self.rtol * nominals
        self.time = t0

    def _rhs(self, stage: int, t: float) -> None:
        # One truth test per call on the OK path; the rare statuses in _status.
        status = self._set_time(t)
        if status:
            self._status(status, t)
        status = self._set_states()
        if status:
            self._status(status, t)
        status = self._get_derivatives[stage]()
        if status:
            self._status(status, t)

    def _status(self, status: int, t: float) -> None:
        if status > 1:
            raise IntegratorError(
                f"evaluating the derivatives at t = {t:.12g} s returned {status_label(status)}", status=status
            )
        self._on_warning(f"evaluating the derivatives at t = {t:.12g} s", t)

    def _handle_event(self, t: float) -> None:
        self._calls.enter_event_mode()
        self._event_iteration(t)

    def _completed_step_outcome(self, status: int, enter_event: bool, terminate: bool, t: float) -> None:
        """completedIntegratorStep at ``t`` returned something else than OK, or asks for an
        event or the end: a warning counted, IntegratorError, or the event handled."""
        if status > 1:
            raise IntegratorError(
                f"completedIntegratorStep at t = {t:.12g} s returned {status_label(status)}", status=status
            )
        if status == 1:
            self._on_warning(f"completedIntegratorStep at t = {t:.12g} s", t)
        if terminate:
            raise IntegratorError(f"the FMU requested to terminate the simulation at t = {t:.12g} s", terminated_at=t)
        if enter_event:
            self._handle_event(t)

    def _not_contiguous(self, t: float) -> IntegratorError:
        return IntegratorError(
            f"do_step(t = {t:.12g} s) called while the plant is at t = {self.time:.12g} s; "
            "communication steps must be contiguous"
        )

    @staticmethod
    def _non_finite(t: float, hs: float) -> IntegratorError:
        return IntegratorError(f"the state became non-finite integrating from t = {t:.12g} s with step {hs:.3g} s")

    @staticmethod
    def _step_collapse(step: float, t: float) -> IntegratorError:
        return IntegratorError(f"the integrator step size fell below {step:.3g} s at t = {t:.12g} s")

    def advance(self, t: float, h: float) -> None:
        """Integrate from ``t`` to ``t + h`` (s); the FMU then holds the state at ``t + h``.

        Raises
        ------
        IntegratorError
            On an FMU error status, a terminate request, a non-finite state, a step
            size collapse, or a ``t`` that is not where the integrator stands.
        """
        if abs(t - self.time) > 1e-9 * max(1.0, abs(t)):
            raise self._not_contiguous(t)
        t_end = t + h
        if self.n == 0:
            self._set_time(t_end)
            self.time = t_end
            return
        K, x, xs = self.stage_derivatives, self.x, self.stage_states
        n, rtol = self.n, self.rtol
        # the Dormand-Prince arithmetic of csrc/dopri5.c, which the compiled step runs too,
        # on the buffers by address (fixed while the step runs)
        K_at, x_at, xs_at, atol_at = K.ctypes.data, x.ctypes.data, xs.ctypes.data, self.abs_tolerances.ctypes.data
        dp = self._dopri5
        stage_state, error_norm, step_factor, trial_step, next_step = (
            dp.stage_state,
            dp.error_norm,
            dp.step_factor,
            dp.trial_step,
            dp.next_step,
        )
        step = self.step_size if self.step_size is not None else h
        # The inputs changed at t: the derivative there must be evaluated afresh.
        xs[:] = x
        self._rhs(0, t)
        while True:
            stop = t_end
            if self.next_event is not None and t < self.next_event < t_end:
                stop = self.next_event
            last, hs = trial_step(t, stop, step)
            for i in range(1, 7):
                stage_state(i, K_at, n, hs, x_at, xs_at)
                self._rhs(i, stop if (last and i >= 5) else t + self._nodes[i] * hs)
            norm = error_norm(K_at, n, hs, x_at, xs_at, atol_at, rtol)
            if not math.isfinite(norm):
                raise self._non_finite(t, hs)
            factor = step_factor(norm)
            if norm <= 1.0:
                t = stop if last else t + hs
                x[:] = xs
                K[0] = K[6]
                step = next_step(step, hs, last, factor, True)
                if self.completed_step_needed:
                    status, enter_event, terminate = self._calls.completed_integrator_step()
                    if status or enter_event or terminate:
                        self._completed_step_outcome(status, enter_event, terminate, t)
                        if enter_event:
                            xs[:] = x
                            self._rhs(0, t)
                if last and self.next_event is not None and stop == self.next_event:
                    self._handle_event(t)
                    xs[:] = x
                    self._rhs(0, t)
                if last and stop == t_end:
                    break
            else:
                step = next_step(step, hs, last, factor, False)
                if dp.step_collapsed(step, t):
                    raise self._step_collapse(step, t)
        self.step_size = step
        self.time = t_end
        # The FMU already holds (t_end, x) from the last accepted stage evaluation.

    def handle_compiled_stop(self, what: int, status: int, t: float, aux: float) -> None:
        """What a compiled Model Exchange step (:mod:`cosim.fmi.me_kernel`) hands back:
        the case ``what`` (``HAND_BACK_*``) met at ``t``, handled by the code that
        handles it in :meth:`advance` (so the same warnings and the same errors). Returns
        when the step goes on (a warning, an event handled); raises IntegratorError (or
        what the event handling raises) when it does not.

        ``status``: the FMU status; for ``HAND_BACK_COMPLETED_STEP``, plus 8 when it asks
        to enter event mode and 16 when it asks to terminate. ``aux``: the step size.
        """
        if what == HAND_BACK_DERIVATIVES_STATUS:
            self._status(status, t)
        elif what == HAND_BACK_COMPLETED_STEP:
            self._completed_step_outcome(status & 7, bool(status & 8), bool(status & 16), t)
        elif what == HAND_BACK_TIME_EVENT:
            self._handle_event(t)
        elif what == HAND_BACK_NON_FINITE:
            raise self._non_finite(t, aux)
        elif what == HAND_BACK_STEP_COLLAPSE:
            raise self._step_collapse(aux, t)
        elif what == HAND_BACK_NOT_CONTIGUOUS:
            raise self._not_contiguous(t)
        else:
            raise IntegratorError(f"unknown hand-back {what} from the compiled Model Exchange step at t = {t:.12g} s")

    def derivatives_at(self, t: float, x_fmu: np.ndarray) -> np.ndarray:
        """Derivatives (FMU units) at state ``x_fmu`` and time ``t`` with the current inputs.

        For linearisation; the integrator's own state :attr:`x` is not changed, so the
        next :meth:`advance` starts from it again.
        """
        self.stage_states[:] = x_fmu
        self._rhs(0, t)
        return self.stage_derivatives[0].copy()
