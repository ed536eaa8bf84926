"""A nominal gain H that respects the actuator: the input-constrained LMI.

For ``e' = A e + B u`` with ``u = H e`` and an actuator limit ``|u| <= u_max``, find
an ellipsoid ``Omega = {e : e^T P e <= 1}`` that is invariant under ``A + B H``
(with decay rate alpha), holds every given initial error, and on which the gain
never asks for more than the actuator gives. With ``Q = P^-1`` and ``Y = H Q`` these
are linear matrix inequalities (Boyd, El Ghaoui, Feron and Balakrishnan, *Linear
Matrix Inequalities in System and Control Theory*, SIAM 1994, §7.2.3 "input
constraints", with §5.2.1 for the ellipsoid holding given points)::

    A Q + Q A^T + B Y + Y^T B^T + 2 alpha Q  <=  -margin I     invariance, decay rate alpha
    [[1, e0^T], [e0, Q]]                      >=  0             e0 in Omega, for each e0
    [[u_max^2, Y], [Y^T, Q]]                  >=  0             |H e| <= u_max on Omega

The last one is ``Y Q^-1 Y^T = H Q H^T <= u_max^2``, and ``max over Omega of |H e|``
is exactly ``sqrt(H Q H^T)``. The set of feasible (Q, Y) is convex; among them
:func:`lmi_saturation_design` takes the one that asks least of the actuator:
``minimise mu^2`` with ``[[mu^2, Y], [Y^T, Q]] >= 0`` (the peak ``|H e|`` on Omega),
``mu^2 <= u_max^2``, plus ``weight_q trace(Q)`` (default 1e-3) so that directions
the input need not act on (a mode that decays faster than alpha by itself) do not
stretch the ellipsoid without bound and ruin the conditioning. This leaves the most headroom below u_max for the
sliding-mode terms and the fault, and it is bounded (the other classic objective, the largest
ellipsoid ``max log det Q``, is unbounded here whenever a mode of A decays faster
than alpha on its own, as the cart-pendulum's -2.06 1/s mode does).
:func:`max_decay_rate_under_saturation` finds by bisection the largest alpha for
which the LMIs are feasible: the fastest guaranteed decay the actuator allows from
those initial errors.

A trajectory of the *linear* model from any ``e0`` in Omega stays in Omega, so
``|u(t)| = |H e(t)| <= u_max`` for all t: no saturation. For the nonlinear plant with
disturbances this is the nominal design only; the sliding-mode terms and the fault
still add to u, which is why the controller also has an anti-windup (see
:class:`controller.proposed.ProposedController`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.design import as_system, closed_loop_poles
from controller.errors import DesignError


@dataclass(frozen=True)
class SaturationLmiDesign:
    """Result of :func:`lmi_saturation_design`.

    Attributes
    ----------
    H : numpy.ndarray, shape (n,)
        The gain ``Y Q^-1`` (N per state unit).
    Q, P : numpy.ndarray, shape (n, n)
        ``Q`` and ``P = Q^-1`` of the invariant ellipsoid ``e^T P e <= 1``.
    poles : numpy.ndarray
        Eigenvalues of ``A + B H`` (1/s).
    alpha_d : float
        Decay rate imposed (1/s).
    u_max : float
        Actuator limit (N).
    peak_input : float
        ``sqrt(H Q H^T)``: the largest ``|H e|`` on the ellipsoid (N), <= u_max.
    initial_errors : numpy.ndarray, shape (m, n)
        The errors the ellipsoid holds.
    solver, status : str
        cvxpy solver and its final status.
    """

    H: np.ndarray
    Q: np.ndarray
    P: np.ndarray
    poles: np.ndarray
    alpha_d: float
    u_max: float
    peak_input: float
    initial_errors: np.ndarray
    solver: str
    status: str

    def to_dict(self) -> dict:
        """JSON-serialisable summary (complex poles as [re, im] pairs)."""
        return {
            "H": self.H.tolist(),
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "alpha_d": self.alpha_d,
            "u_max": self.u_max,
            "peak_input": self.peak_input,
            "initial_errors": self.initial_errors.tolist(),
            "P": self.P.tolist(),
            "solver": self.solver,
            "status": self.status,
        }


def _check(name: str, value: Any, *, lower: float, strict: bool) -> float:
    if (
        isinstance(value, bool)
        or not (isinstance(value, (int, float)) and math.isfinite(value))
        or (value <= lower if strict else value < lower)
    ):
        raise DesignError(
            f"lmi_saturation_design: {name} must be a finite number {'>' if strict else '>='} {lower}, got {value!r}"
        )
    return float(value)


def _initial_errors(value: Any, n: int) -> np.ndarray:
    errors = np.asarray(value, dtype=float)
    if errors.ndim == 1:
        errors = errors.reshape(1, -1)
    if errors.ndim != 2 or errors.shape[1] != n or errors.shape[0] < 1 or not np.all(np.isfinite(errors)):
        raise DesignError(
            f"lmi_saturation_design: initial_errors must be one or more finite {n}-vectors, got "
            f"{np.asarray(value).tolist()}"
        )
    return errors


def lmi_saturation_design(
    A: Any,
    B: Any,
    *,
    u_max: float,
    initial_errors: Any,
    alpha_d: float = 0.5,
    margin: float = 1e-6,
    weight_q: float = 1e-3,
    solver: str = "CLARABEL",
) -> SaturationLmiDesign:
    """Design ``H`` with ``|H e| <= u_max`` on an invariant ellipsoid holding ``initial_errors``.

    Solves ``minimise mu^2`` (the peak input on the ellipsoid) subject to the three LMIs of the module docstring
    (Boyd et al. 1994, §7.2.3) and returns ``H = Y Q^-1``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix of the design model (1/s).
    B : array_like, shape (n,) or (n, 1)
        Input column (state unit per N per s).
    u_max : float
        Actuator limit (N), > 0.
    initial_errors : array_like, shape (m, n) or (n,)
        Initial errors ``e0`` the ellipsoid must hold (SI state units).
    alpha_d : float, default 0.5
        Decay rate (1/s), >= 0: ``V = e^T P e`` decays at least like ``exp(-2 alpha_d t)``
        and every pole of ``A + B H`` has real part <= -alpha_d.
    margin : float, default 1e-6
        Strictness of the invariance LMI (>= 0).
    weight_q : float, default 1e-3
        Weight (N^2 per unit of Q's trace, > 0) of ``trace(Q)`` in the objective.
    solver : str, default "CLARABEL"
        cvxpy SDP solver.

    Returns
    -------
    SaturationLmiDesign

    Raises
    ------
    DesignError
        Bad arguments; infeasible (no gain gives the decay rate from those initial
        errors within u_max: lower alpha_d or raise u_max); solver failure.

    References
    ----------
    S. Boyd, L. El Ghaoui, E. Feron, V. Balakrishnan, *Linear Matrix Inequalities in
    System and Control Theory*, SIAM 1994, §7.2.3 (input constraints) and §5.2.1.
    """
    import cvxpy as cp

    A_arr, B_arr = as_system(A, B)
    n = A_arr.shape[0]
    u_max = _check("u_max", u_max, lower=0.0, strict=True)
    alpha_d = _check("alpha_d", alpha_d, lower=0.0, strict=False)
    margin = _check("margin", margin, lower=0.0, strict=False)
    weight_q = _check("weight_q", weight_q, lower=0.0, strict=True)
    errors = _initial_errors(initial_errors, n)
    problem, Q, Y = _problem(A_arr, B_arr, u_max, errors, alpha_d, margin, least_peak=weight_q)
    infeasible = (
        f"lmi_saturation_design: infeasible: no gain gives decay rate alpha_d = {alpha_d} 1/s from the "
        f"initial errors {errors.tolist()} with |u| <= u_max = {u_max} N; lower alpha_d or raise u_max"
    )
    try:
        problem.solve(solver=solver)
    except cp.error.SolverError as exc:
        # Near or past the edge of feasibility CLARABEL often fails instead of reporting
        # "infeasible" (the cart-pendulum from e(0) at 30 N, alpha_d = 1): the bisection,
        # which counts a failure as infeasible, tells which of the two it is.
        try:
            largest = max_decay_rate_under_saturation(A_arr, B_arr, u_max=u_max, initial_errors=errors, solver=solver)
        except DesignError as no_alpha:
            raise DesignError(f"{infeasible} (not even alpha_d = 0 is feasible)") from no_alpha
        if largest < alpha_d:
            raise DesignError(f"{infeasible} (the largest feasible alpha_d is {largest:.3g} 1/s)") from exc
        raise DesignError(f"lmi_saturation_design: solver {solver!r} failed: {exc}") from exc
    status = str(problem.status)
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE) or Q.value is None or Y.value is None:
        raise DesignError(f"{infeasible} (max_decay_rate_under_saturation gives the largest feasible alpha_d)")
    if status != cp.OPTIMAL:
        raise DesignError(f"lmi_saturation_design: solver {solver!r} ended with status {status!r}, not 'optimal'")
    Q_val = 0.5 * (Q.value + Q.value.T)
    Y_val = np.asarray(Y.value).reshape(n)
    H = np.linalg.solve(Q_val, Y_val)  # H = Y Q^-1, Q symmetric
    return SaturationLmiDesign(
        H=H,
        Q=Q_val,
        P=np.linalg.inv(Q_val),
        poles=closed_loop_poles(A_arr, B_arr, H),
        alpha_d=alpha_d,
        u_max=u_max,
        peak_input=float(math.sqrt(max(0.0, H @ Q_val @ H))),
        initial_errors=errors,
        solver=solver,
        status=status,
    )


def _problem(
    A_arr: np.ndarray,
    B_arr: np.ndarray,
    u_max: float,
    errors: np.ndarray,
    alpha_d: float,
    margin: float,
    *,
    least_peak: float | None,
) -> tuple[Any, Any, Any]:
    """The LMIs of the module docstring; ``least_peak`` (the trace weight): minimise
    mu^2 + least_peak trace(Q); None: feasibility only."""
    import cvxpy as cp

    n = A_arr.shape[0]
    Q = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((1, n))
    Bc = B_arr.reshape(n, 1)
    lyap = A_arr @ Q + Q @ A_arr.T + Bc @ Y + Y.T @ Bc.T + 2.0 * alpha_d * Q
    constraints = [0.5 * (lyap + lyap.T) << -margin * np.eye(n)]
    for e0 in errors:
        col = e0.reshape(n, 1)
        constraints.append(cp.bmat([[np.ones((1, 1)), col.T], [col, Q]]) >> 0)
    if least_peak is not None:
        peak2 = cp.Variable((1, 1))
        constraints += [cp.bmat([[peak2, Y], [Y.T, Q]]) >> 0, peak2 <= u_max**2]
        objective = cp.Minimize(peak2[0, 0] + least_peak * cp.trace(Q))
    else:
        constraints.append(cp.bmat([[np.array([[u_max**2]]), Y], [Y.T, Q]]) >> 0)
        objective = cp.Minimize(0)
    return cp.Problem(objective, constraints), Q, Y


def max_decay_rate_under_saturation(
    A: Any,
    B: Any,
    *,
    u_max: float,
    initial_errors: Any,
    upper: float = 50.0,
    tolerance: float = 1e-3,
    solver: str = "CLARABEL",
) -> float:
    """The largest decay rate alpha_d (1/s) for which :func:`lmi_saturation_design` is feasible.

    Bisection on alpha_d in ``[0, upper]`` (feasibility is monotone: a feasible
    (Q, Y) for alpha is feasible for every smaller alpha) to ``tolerance`` (1/s).

    Raises
    ------
    DesignError
        Not even alpha_d = 0 is feasible (the initial errors are too large for u_max).
    """
    import cvxpy as cp

    A_arr, B_arr = as_system(A, B)
    u_max = _check("u_max", u_max, lower=0.0, strict=True)
    errors = _initial_errors(initial_errors, A_arr.shape[0])

    def feasible(alpha: float) -> bool:
        problem, _, _ = _problem(A_arr, B_arr, u_max, errors, alpha, 1e-6, least_peak=None)
        try:
            with warnings.catch_warnings():  # "may be inaccurate" at the edge: counted as infeasible below
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=solver)
        except cp.error.SolverError:
            return False
        return str(problem.status) == cp.OPTIMAL

    if not feasible(0.0):
        raise DesignError(
            f"max_decay_rate_under_saturation: infeasible even for alpha_d = 0: the initial errors "
            f"{np.asarray(initial_errors).tolist()} cannot be brought back within u_max = {u_max} N"
        )
    low, high = 0.0, float(upper)
    if feasible(high):
        return high
    while high - low > tolerance:
        mid = 0.5 * (low + high)
        if feasible(mid):
            low = mid
        else:
            high = mid
    return low
