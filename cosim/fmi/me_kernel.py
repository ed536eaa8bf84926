"""The Model Exchange step of the compiled closed loop: Dormand-Prince 5(4) in numba.

:func:`me_advance` is :meth:`cosim.fmi.me_integrator.DormandPrinceIntegrator.advance`
ported line by line: the same trial steps, the same acceptance test, the same
step-size control and the same FMU calls in the same order (``SetTime``,
``SetContinuousStates``, ``GetDerivatives`` per stage, ``CompletedIntegratorStep``
per accepted step), made by C address (:mod:`cosim.fmi.c_calls`) on the integrator's
own buffers, with the arithmetic of :mod:`cosim.fmi.dopri5` that the Python
integrator uses too. So a compiled ME run computes the rows of the Python run.

Whatever the Python integrator does besides the plain step, this step hands back to
it, at the very point, through a ctypes callback (``mp[MP_HAND_BACK]``, made by
:class:`cosim.fmi.native.NativeStepInterface`) that calls
:meth:`~cosim.fmi.me_integrator.DormandPrinceIntegrator.handle_compiled_stop`: a
status other than OK from any of those calls, ``enterEventMode`` or
``terminateSimulation`` from ``CompletedIntegratorStep``, a time event reached, a
non-finite error norm, a step-size collapse, a step that does not start where the
integrator stands. A warning is counted there and the step goes on; an event is
handled there by the FMI event iteration (new states, next time event) and the step
goes on from its result; an error is raised there, kept by the callback, and this
step returns 1 so that the loop stops and re-raises it as the Python loop would.
State events cannot arise: the plant adapter refuses ME FMUs with event indicators.
"""

from __future__ import annotations

import math

from numba import njit

from cosim.fmi.c_calls import (
    call_completed_step2,
    call_completed_step3,
    call_hand_back,
    call_i64x3,
    call_set_time,
    load_i32,
    load_u8,
)
from cosim.fmi.dopri5 import DP_C, error_norm, next_step, stage_state, step_collapsed, step_factor, trial_step
from cosim.fmi.kernel_layout import (
    CELL_NEXT_EVENT,
    CELL_RTOL,
    CELL_STEP,
    CELL_TIME,
    MP_COMPLETED_STEP,
    MP_DERIVATIVES,
    MP_ENTER_EVENT,
    MP_GET_DERIVATIVES,
    MP_HAND_BACK,
    MP_INSTANCE,
    MP_N_STATES,
    MP_SET_STATES,
    MP_SET_TIME,
    MP_STAGE_STATES,
    MP_TERMINATE,
    MP_VERSION,
)
from cosim.fmi.me_integrator import (
    HAND_BACK_COMPLETED_STEP,
    HAND_BACK_DERIVATIVES_STATUS,
    HAND_BACK_NON_FINITE,
    HAND_BACK_NOT_CONTIGUOUS,
    HAND_BACK_STEP_COLLAPSE,
    HAND_BACK_TIME_EVENT,
)

__all__ = ["me_advance"]


@njit(cache=True)
def _rhs(mp, stage, t):
    """Derivatives at (t, xs) into K[stage]; False when the step must stop (handed back, raised)."""
    instance, n = mp[MP_INSTANCE], mp[MP_N_STATES]
    status = call_set_time(mp[MP_SET_TIME], instance, t)
    if status != 0 and call_hand_back(mp[MP_HAND_BACK], HAND_BACK_DERIVATIVES_STATUS, status, t, 0.0) != 0:
        return False
    status = call_i64x3(mp[MP_SET_STATES], instance, mp[MP_STAGE_STATES], n)
    if status != 0 and call_hand_back(mp[MP_HAND_BACK], HAND_BACK_DERIVATIVES_STATUS, status, t, 0.0) != 0:
        return False
    status = call_i64x3(mp[MP_GET_DERIVATIVES], instance, mp[MP_DERIVATIVES] + 8 * n * stage, n)
    if status != 0 and call_hand_back(mp[MP_HAND_BACK], HAND_BACK_DERIVATIVES_STATUS, status, t, 0.0) != 0:
        return False
    return True


@njit(cache=True)
def _hand_back(mp, what, status, t, aux):
    return call_hand_back(mp[MP_HAND_BACK], what, status, t, aux) == 0


@njit(cache=True)
def me_advance(mp, t, h, x, xs, K, atol, cells):
    """Integrate from ``t`` to ``t + h`` (s) as the Python integrator does; 0 when done,
    1 when a hand-back raised (the loop then re-raises what it raised).

    ``x``, ``xs``, ``K``, ``atol``: the integrator's state, stage state (the buffer at
    ``mp[MP_STAGE_STATES]``), stage derivatives (at ``mp[MP_DERIVATIVES]``) and
    absolute tolerances; ``cells``: see ``CELL_*``.
    """
    if abs(t - cells[CELL_TIME]) > 1e-9 * max(1.0, abs(t)):
        _hand_back(mp, HAND_BACK_NOT_CONTIGUOUS, 0, t, 0.0)
        return 1
    t_end = t + h
    n = mp[MP_N_STATES]
    if n == 0:
        call_set_time(mp[MP_SET_TIME], mp[MP_INSTANCE], t_end)
        cells[CELL_TIME] = t_end
        return 0
    rtol = cells[CELL_RTOL]
    step = h if math.isnan(cells[CELL_STEP]) else cells[CELL_STEP]
    xs[:] = x
    if not _rhs(mp, 0, t):
        return 1
    while True:
        stop = t_end
        next_event = cells[CELL_NEXT_EVENT]
        if not math.isnan(next_event) and t < next_event < t_end:
            stop = next_event
        last, hs = trial_step(t, stop, step)
        for i in range(1, 7):
            stage_state(i, K, hs, x, xs)
            if not _rhs(mp, i, stop if (last and i >= 5) else t + DP_C[i] * hs):
                return 1
        norm = error_norm(K, hs, x, xs, atol, rtol)
        if not math.isfinite(norm):
            _hand_back(mp, HAND_BACK_NON_FINITE, 0, t, hs)
            return 1
        factor = step_factor(norm)
        if norm <= 1.0:
            t = stop if last else t + hs
            x[:] = xs
            K[0] = K[6]
            step = next_step(step, hs, last, factor, True)
            if mp[MP_COMPLETED_STEP] != 0:
                instance, enter_at, terminate_at = mp[MP_INSTANCE], mp[MP_ENTER_EVENT], mp[MP_TERMINATE]
                if mp[MP_VERSION] == 2:
                    status = call_completed_step2(mp[MP_COMPLETED_STEP], instance, enter_at, terminate_at)
                    enter_event, terminate = load_i32(enter_at) != 0, load_i32(terminate_at) != 0
                else:
                    status = call_completed_step3(mp[MP_COMPLETED_STEP], instance, enter_at, terminate_at)
                    enter_event, terminate = load_u8(enter_at) != 0, load_u8(terminate_at) != 0
                if status != 0 or enter_event or terminate:
                    flags = status + (8 if enter_event else 0) + (16 if terminate else 0)
                    if not _hand_back(mp, HAND_BACK_COMPLETED_STEP, flags, t, 0.0):
                        return 1
                    if enter_event:
                        xs[:] = x  # the event iteration read the new states into x
                        if not _rhs(mp, 0, t):
                            return 1
            next_event = cells[CELL_NEXT_EVENT]  # an event just handled may have moved it
            if last and not math.isnan(next_event) and stop == next_event:
                if not _hand_back(mp, HAND_BACK_TIME_EVENT, 0, t, 0.0):
                    return 1
                xs[:] = x
                if not _rhs(mp, 0, t):
                    return 1
            if last and stop == t_end:
                break
        else:
            step = next_step(step, hs, last, factor, False)
            if step_collapsed(step, t):
                _hand_back(mp, HAND_BACK_STEP_COLLAPSE, 0, t, step)
                return 1
    cells[CELL_STEP] = step
    cells[CELL_TIME] = t_end
    return 0
