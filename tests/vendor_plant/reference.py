"""Independent references for the plant tests: eq. (1) in SI with scipy, and its linearisation.

Written from shared/spec/plant.md, not from any FMU source, so that the FMUs and the
adapter are checked against a second implementation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

#: plant.md's A and B at g = 9.8 (the paper's), written out: the design model of the
#: master and signal-block tests, never computed by the code under test.
A_PAPER = np.array(
    [
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 1.0726921, -2.2510459, 0.00020220144],
        [0.0, -29.195192, 6.0444750, -0.0055032658],
    ]
)
B_PAPER = np.array([0.0, 0.0, 0.050201744, -0.13480096])


@dataclass(frozen=True)
class Physics:
    """plant.md's parameters (SI)."""

    Mc: float = 18.04
    Mp: float = 4.06
    lg: float = 0.2
    Ir: float = 0.14
    eta_c: float = 44.84
    eta_p: float = 0.0015
    g: float = 9.81


def eq1_rhs(z, u, F_dist, tau_dist, p: Physics = Physics()):
    """dz/dt of eq. (1), z = [d, theta, d_dot, theta_dot]; works with complex z (complex step)."""
    _, theta, d_dot, theta_dot = z
    c, s = np.cos(theta), np.sin(theta)
    m11 = p.Mc + p.Mp
    m12 = p.Mp * p.lg * c
    m22 = p.Ir + p.Mp * p.lg**2
    r1 = u + F_dist - p.eta_c * d_dot + p.Mp * p.lg * theta_dot**2 * s
    r2 = tau_dist - p.eta_p * theta_dot - p.Mp * p.g * p.lg * s
    det = m11 * m22 - m12 * m12
    return np.array([d_dot, theta_dot, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det])


def simulate_piecewise(
    z0: Sequence[float],
    h: float,
    inputs: np.ndarray,
    p: Physics = Physics(),
    *,
    rtol: float = 1e-12,
    atol: float = 1e-13,
) -> np.ndarray:
    """Trajectory at t_k = k h, k = 0..n, of eq. (1) with input row k held over [t_k, t_k+1).

    ``inputs`` has shape (n, 3): u, F_dist, tau_dist (SI). Consecutive equal rows are
    integrated as one segment (DOP853 at tight tolerance, dense output sampled on the
    grid), so the input switches exactly at the grid points.
    """
    inputs = np.asarray(inputs, dtype=float)
    n = inputs.shape[0]
    out = np.empty((n + 1, 4))
    out[0] = z0
    z = np.asarray(z0, dtype=float)
    k = 0
    while k < n:
        j = k + 1
        while j < n and np.array_equal(inputs[j], inputs[k]):
            j += 1
        u, F, tau = inputs[k]
        t_grid = np.arange(k, j + 1) * h
        sol = solve_ivp(
            lambda _t, y, u=u, F=F, tau=tau: eq1_rhs(y, u, F, tau, p),
            (t_grid[0], t_grid[-1]),
            z,
            method="DOP853",
            rtol=rtol,
            atol=atol,
            dense_output=True,
        )
        assert sol.success, sol.message
        out[k + 1 : j + 1] = sol.sol(t_grid[1:]).T
        out[j] = sol.y[:, -1]
        z = sol.y[:, -1]
        k = j
    return out


def analytic_linearisation(p: Physics = Physics()) -> tuple[np.ndarray, np.ndarray]:
    """A, B of plant.md's linearisation about theta = 0 (eq. 2, 14-16), from its formulas."""
    D = (p.Mc + p.Mp) * p.Ir + p.Mp * p.Mc * p.lg**2
    G = np.array([p.Mp * p.lg**2 + p.Ir, -p.Mp * p.lg])
    V = np.array(
        [[p.eta_c * (p.Mp * p.lg**2 + p.Ir), -p.eta_p * p.Mp * p.lg], [-p.eta_c * p.Mp * p.lg, p.eta_p * (p.Mc + p.Mp)]]
    )
    J = np.array([[0.0, -(p.Mp**2) * p.lg**2 * p.g], [0.0, (p.Mp + p.Mc) * p.Mp * p.g * p.lg]])
    A = np.zeros((4, 4))
    A[0:2, 2:4] = np.eye(2)
    A[2:4, 0:2] = -J / D
    A[2:4, 2:4] = -V / D
    B = np.concatenate([[0.0, 0.0], G / D])
    return A, B


def complex_step_jacobian(z0: Sequence[float], u0: float, p: Physics = Physics()) -> tuple[np.ndarray, np.ndarray]:
    """Exact-to-rounding Jacobian of eq. (1) at (z0, u0) by the complex-step method."""
    step = 1e-30
    z0 = np.asarray(z0, dtype=complex)
    A = np.empty((4, 4))
    for j in range(4):
        z = z0.copy()
        z[j] += 1j * step
        A[:, j] = eq1_rhs(z, u0, 0.0, 0.0, p).imag / step
    B = eq1_rhs(z0, u0 + 1j * step, 0.0, 0.0, p).imag / step
    return A, B
