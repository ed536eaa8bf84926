"""The arithmetic of one Dormand-Prince 5(4) step, compiled once for both ME integrators.

:class:`cosim.fmi.me_integrator.DormandPrinceIntegrator` (the Python reference, whose
FMU calls go through ctypes) and the compiled closed loop's Model Exchange step
(:mod:`cosim.fmi.me_kernel`, whose FMU calls are made from numba) compute the stage
states, the error norm, the step-size factor and the step-size control (trial step,
next step, collapse) with these very functions. So the two
paths round alike by construction: the same operations in the same order, with no
BLAS kernel in between (numpy's ``dot`` may sum in another order, or with FMA, on
another machine), and they agree to the last bit when the FMU answers alike.

Tableau: Dormand & Prince 1980; Hairer, Norsett, Wanner I, II.5 (local extrapolation,
FSAL: stage 6 is evaluated at the 5th-order solution).
"""

from __future__ import annotations

import math

from numba import njit

from cosim.fmi.kernel_layout import DP_A, DP_C, DP_E

__all__ = [
    "DP_A",
    "DP_C",
    "DP_E",
    "error_norm",
    "next_step",
    "stage_state",
    "step_collapsed",
    "step_factor",
    "trial_step",
]


@njit(cache=True)
def stage_state(i, K, hs, x, xs):
    """``xs = x + hs * sum_{j<i} a_ij K_j``: the state at which stage ``i`` (1..6) is evaluated.

    Summed over j in order, the sum times ``hs`` plus ``x`` (no FMA).
    """
    for m in range(x.shape[0]):
        acc = DP_A[i, 0] * K[0, m]
        for j in range(1, i):
            acc += DP_A[i, j] * K[j, m]
        xs[m] = acc * hs + x[m]


@njit(cache=True)
def error_norm(K, hs, x, xs, atol, rtol):
    """RMS norm of the embedded error estimate, component ``m`` scaled by
    ``atol_m + rtol * max(|x_m|, |xs_m|)`` (Hairer, Norsett, Wanner I, (4.11)); NaN
    when ``xs`` is not finite."""
    n = x.shape[0]
    total = 0.0
    for m in range(n):
        acc = DP_E[0] * K[0, m]
        for j in range(1, 7):
            acc += DP_E[j] * K[j, m]
        a, b = abs(x[m]), abs(xs[m])
        bigger = a if a >= b else b  # NaN in xs stays NaN
        ratio = acc * hs / (atol[m] + rtol * bigger)
        total += ratio * ratio
    return math.sqrt(total / n)


@njit(cache=True)
def step_factor(norm):
    """The step-size factor after a trial step of error ``norm``: ``0.9 norm^(-1/5)`` in [0.2, 5]."""
    if norm == 0.0:
        return 5.0
    return min(5.0, max(0.2, 0.9 * norm**-0.2))


@njit(cache=True)
def trial_step(t, stop, step):
    """The step to try from ``t`` toward ``stop``: ``(last, hs)``; the last one lands on ``stop`` exactly."""
    remaining = stop - t
    last = step >= remaining * (1.0 - 1e-12)
    return last, (remaining if last else step)


@njit(cache=True)
def next_step(step, hs, last, factor, accepted):
    """The step size after a trial step ``hs`` (the carried ``step``) and its ``factor``."""
    if accepted and last and hs < step:
        return max(step, hs * factor)  # a clipped step says little about the size the dynamics allow
    return hs * factor


@njit(cache=True)
def step_collapsed(step, t):
    """True when a rejected step's new size is below rounding at ``t``: the integrator cannot go on."""
    return step < 1e-14 * max(1.0, abs(t))
