"""Compiled (numba) kernels: one call per controller step, state in preallocated arrays.

The stateful controllers in :mod:`controller.proposed` pack their parameters into one
float64 vector ``par`` and their states into one float64 vector ``state``; the
integer offsets below say where each quantity lives. Every kernel is compiled with
``cache=True`` so a test session or a co-simulation pays the compile time once per
machine, not once per process.

The building blocks (:func:`lowpass_update`, :func:`memory_decay_gain`,
:func:`smooth_sign`, :func:`rbf_eval`, :func:`sym4_min_eigenvalue`) are compiled
functions too, called by the step kernel and directly by the tests, so the tests check
the very code the controller runs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controller.kernel_layout import (
    G_EPS_R,
    G_GAMMA_NORM,
    G_LMIN,
    G_S,
    G_UD,
    G_UN,
    G_US,
    G_W,
    G_XI,
    P_A,
    P_A1,
    P_A2,
    P_A3,
    P_A4,
    P_B,
    P_CENTRES,
    P_DEADZONE,
    P_E,
    P_EAH,
    P_EPS,
    P_ESTIMATOR,
    P_ETA,
    P_GR,
    P_H,
    P_H_STEP,
    P_INV2S2,
    P_KF,
    P_KR,
    P_LAMBDA,
    P_MU,
    P_MU0,
    P_MU_CUBIC,
    P_NB2,
    P_PHI,
    P_SIGN_B,
    P_SIGN_EPS,
    P_SIGN_KIND,
    P_TAU,
    P_UMAX,
    P_VARIANT,
    P_ZETA,
    S_EE0,
    S_EF,
    S_EPS_R,
    S_INTEGRAL,
    S_LMIN_MAX,
    S_P,
    S_PHIF,
    S_Q,
    S_UF,
    S_W,
    SIGN_SAT,
    SIGN_SIGN,
    SIGN_SMOOTH,
)


@njit(cache=True)
def smooth_sign(y, kind, b, eps):
    """Return the chosen sign approximation of ``y`` (Remark 5); see the SIGN_* constants."""
    if kind == SIGN_SMOOTH:
        return math.tanh(0.5 * b * y)
    if kind == SIGN_SIGN:
        if y > 0.0:
            return 1.0
        if y < 0.0:
            return -1.0
        return 0.0
    if kind == SIGN_SAT:
        v = y / eps
        if v > 1.0:
            return 1.0
        if v < -1.0:
            return -1.0
        return v
    return math.tanh(y / eps)


@njit(cache=True)
def lowpass_update(x, u, k):
    """Exact step of ``tau x' + x = u`` over one step with ``u`` held: ``k = exp(-h/tau)``."""
    return k * x + (1.0 - k) * u


@njit(cache=True)
def memory_decay_gain(rho, h):
    """Return ``(exp(-rho h), (1 - exp(-rho h)) / rho)``: exact step of ``M' = -rho M + F``, F held."""
    k = math.exp(-rho * h)
    return k, -math.expm1(-rho * h) / rho


@njit(cache=True)
def rbf_eval(par, e, out):
    """Write ``phi_i(e) = exp(-||e - c_i||^2 / (2 sigma_i^2))`` (eq. 17, 52) into ``out``."""
    for i in range(4):
        d2 = 0.0
        for j in range(4):
            d = e[j] - par[P_CENTRES + 4 * i + j]
            d2 += d * d
        out[i] = math.exp(-d2 * par[P_INV2S2 + i])


@njit(cache=True)
def sym4_min_eigenvalue(M, offset):
    """Smallest eigenvalue of the symmetric 4x4 matrix stored row-major at ``M[offset:]``.

    Cyclic Jacobi rotations until the off-diagonal part is below 1e-15 of the matrix's
    Frobenius norm (quadratic convergence: a handful of sweeps); cheaper than a LAPACK
    call for a 4x4 inside a per-step kernel.
    """
    a = np.empty((4, 4))
    frob = 0.0
    for i in range(4):
        for j in range(4):
            v = 0.5 * (M[offset + 4 * i + j] + M[offset + 4 * j + i])
            a[i, j] = v
            frob += v * v
    tiny = 1e-30 * frob + 1e-300
    for _sweep in range(30):
        off = 0.0
        for p in range(3):
            for q in range(p + 1, 4):
                off += a[p, q] * a[p, q]
        if off <= tiny:
            break
        for p in range(3):
            for q in range(p + 1, 4):
                apq = a[p, q]
                if apq == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(4):
                    akp = a[k, p]
                    akq = a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(4):
                    apk = a[p, k]
                    aqk = a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
    smallest = a[0, 0]
    for i in range(1, 4):
        if a[i, i] < smallest:
            smallest = a[i, i]
    return smallest


@njit(cache=True)
def proposed_step(par, state, e, sig):
    """One communication step of the proposed controller; returns u_k (N).

    Uses only values at t_k (e_k and the states at t_k) to form u_k and the signals,
    then advances every state to t_(k+1); see :class:`controller.proposed.ProposedController`
    for the equations and the discretisation rules.
    """
    phi = np.empty(4)
    rbf_eval(par, e, phi)

    # sliding variable, eq. (33)
    Ee = 0.0
    for j in range(4):
        Ee += par[P_E + j] * e[j]
    s = Ee - state[S_EE0] - state[S_INTEGRAL]
    Phi = par[P_PHI]
    ps = Phi * s

    estimator_on = par[P_ESTIMATOR] != 0.0
    variant = par[P_VARIANT] != 0.0
    kind = int(par[P_SIGN_KIND])
    sgb = par[P_SIGN_B]
    sgeps = par[P_SIGN_EPS]

    xi = 0.0
    for i in range(4):
        xi += phi[i] * state[S_W + i]
    un = 0.0
    for j in range(4):
        un += par[P_H + j] * e[j]
    ud = -xi if estimator_on else 0.0

    # robust part, eq. (37) or (46)
    unit = ps * abs(ps) / (ps * ps + par[P_EPS])
    if variant:
        us = (
            -par[P_A1] * ps
            - state[S_EPS_R] * par[P_ZETA] * unit
            - par[P_A3] * ps * abs(s)
            - par[P_A4] * Phi * smooth_sign(s, kind, sgb, sgeps)
        )
    else:
        us = (
            -par[P_A1] * ps
            - par[P_A2] * unit
            - par[P_A3] * ps * abs(s)
            - par[P_A4] * Phi * smooth_sign(ps, kind, sgb, sgeps)
        )
    u_command = un + ud + us
    umax = par[P_UMAX]
    u = min(max(u_command, -umax), umax)

    # the record of step k: values as used for u_k, before any state advances
    sig[G_S] = s
    sig[G_XI] = xi
    for i in range(4):
        sig[G_W + i] = state[S_W + i]
    sig[G_UN] = un
    sig[G_UD] = ud
    sig[G_US] = us
    if variant:
        sig[G_EPS_R] = state[S_EPS_R]

    h = par[P_H_STEP]
    gamma_norm = 0.0
    lmin = 0.0
    if estimator_on:
        # Gamma = P w_hat - Q (eq. 30), with the memory at t_k
        gamma = np.empty(4)
        g2 = 0.0
        for i in range(4):
            acc = -state[S_Q + i]
            for j in range(4):
                acc += state[S_P + 4 * i + j] * state[S_W + j]
            gamma[i] = acc
            g2 += acc * acc
        gamma_norm = math.sqrt(g2)
        lmin = sym4_min_eigenvalue(state, S_P)
        if lmin > state[S_LMIN_MAX]:
            state[S_LMIN_MAX] = lmin

        # regression target y_f = (e - e_f)/tau - A e_f - B u_f (eq. 22-24), projected: B^T y_f
        tau = par[P_TAU]
        uf = state[S_UF]
        bty = 0.0
        for i in range(4):
            yi = (e[i] - state[S_EF + i]) / tau - par[P_B + i] * uf
            for j in range(4):
                yi -= par[P_A + 4 * i + j] * state[S_EF + j]
            bty += par[P_B + i] * yi

        # adaptive law (eq. 31 or 48), evaluated at t_k, forward-Euler step
        dead = variant and abs(ps) <= par[P_DEADZONE]
        for i in range(4):
            if variant:
                wdot = 0.0 if dead else par[P_LAMBDA + i] * Phi * phi[i] * s
            else:
                gi = gamma[i]
                wdot = par[P_LAMBDA + i] * (
                    Phi * phi[i] * s
                    - par[P_MU] * gi
                    - par[P_MU_CUBIC] * gamma_norm * gi
                    - par[P_MU0] * smooth_sign(gi, kind, sgb, sgeps)
                )
            state[S_W + i] += h * wdot

        # memory P, Q (eq. 25-26): exact decay, integrand held at its t_k value
        kr = par[P_KR]
        gr = par[P_GR] * par[P_NB2]
        for i in range(4):
            pfi = state[S_PHIF + i]
            for j in range(4):
                state[S_P + 4 * i + j] = kr * state[S_P + 4 * i + j] + gr * pfi * state[S_PHIF + j]
            state[S_Q + i] = kr * state[S_Q + i] + par[P_GR] * pfi * bty

        # filters (eq. 19-21): exact, inputs held over the step
        kf = par[P_KF]
        for i in range(4):
            state[S_EF + i] = lowpass_update(state[S_EF + i], e[i], kf)
            state[S_PHIF + i] = lowpass_update(state[S_PHIF + i], phi[i], kf)
        state[S_UF] = lowpass_update(uf, u, kf)

    if variant and abs(ps) > par[P_DEADZONE]:
        state[S_EPS_R] += h * par[P_ETA] * abs(ps)

    # the integral of eq. (33): left-rectangle rule with e_k; under saturation plus
    # Phi (u - u_command), so that s' = Phi (u_d + u_s) + E d as without it (anti-windup)
    acc = Phi * (u - u_command)
    for j in range(4):
        acc += par[P_EAH + j] * e[j]

    sig[G_GAMMA_NORM] = gamma_norm
    sig[G_LMIN] = lmin
    state[S_INTEGRAL] += h * acc
    return u
