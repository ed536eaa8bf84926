"""The LMI design of the nominal gain H (paper eq. 44-45): :func:`lmi_design`, :func:`lmi_gain`.

Conventions as in :mod:`controller.design` (``u = H e``, ``B`` of shape ``(4,)``, ``E`` a row,
``Phi = E B``); references are to Chen, Zhao, Jin, Wang, *Actuators* 2025, 14, 245.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.design import as_system, closed_loop_poles
from controller.errors import DesignError


@dataclass(frozen=True)
class LmiDesign:
    """The answer of :func:`lmi_design` and the facts needed to check it.

    Attributes
    ----------
    H : numpy.ndarray, shape (n,)
        Gain of ``u = H e``, ``H = K Q^-1``.
    Q : numpy.ndarray, shape (n, n)
        The LMI's ``Q = P^-1``.
    K : numpy.ndarray, shape (n,)
        The LMI's ``K = H Q``.
    P : numpy.ndarray, shape (n, n)
        Lyapunov matrix ``Q^-1`` of ``(A + B H)^T P + P (A + B H) + 2 alpha_d P < 0``.
    poles : numpy.ndarray
        Eigenvalues of ``A + B H`` (1/s).
    alpha_d, q_min, margin, weight_q : float
        The problem's data (see :func:`lmi_design`).
    h_max : float or None
        The gain bound used, if any.
    condition_Q : float
        2-norm condition number of ``Q``.
    solver, status : str
        cvxpy solver and its final status.
    """

    H: np.ndarray
    Q: np.ndarray
    K: np.ndarray
    P: np.ndarray
    poles: np.ndarray
    alpha_d: float
    q_min: float
    margin: float
    weight_q: float
    h_max: float | None
    condition_Q: float
    solver: str
    status: str

    def to_dict(self) -> dict:
        """Return a JSON-serialisable summary (complex poles as [re, im] pairs)."""
        return {
            "H": self.H.tolist(),
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "alpha_d": self.alpha_d,
            "q_min": self.q_min,
            "margin": self.margin,
            "weight_q": self.weight_q,
            "h_max": self.h_max,
            "condition_Q": self.condition_Q,
            "solver": self.solver,
            "status": self.status,
        }


def lmi_design(
    A: Any,
    B: Any,
    *,
    alpha_d: float = 0.5,
    q_min: float = 1.0,
    margin: float = 1e-6,
    h_max: float | None = None,
    weight_q: float = 1e-3,
    cond_max: float = 1e8,
    solver: str = "CLARABEL",
) -> LmiDesign:
    """Design ``H`` by the LMI of eq. (44)-(45), posed so that it has exactly one answer.

    The paper asks only for feasibility of ``A Q + Q A^T + B K + K^T B^T < 0``, which
    has infinitely many answers (any positive multiple of a solution is one). This
    function solves the well-posed problem::

        minimise    ||K||_2^2 + weight_q ||Q||_F^2
        subject to  A Q + Q A^T + B K + K^T B^T + 2 alpha_d Q  <=  -margin I   (decay rate)
                    Q  >=  q_min I                                            (normalisation)
                    ||K||_2 <= h_max                          (gain bound, if h_max given)

    and returns ``H = K Q^-1``. The objective is strictly convex in ``(Q, K)`` and the
    feasible set is convex, so the minimiser is unique. With ``P = Q^-1`` the first
    constraint is ``(A + B H)^T P + P (A + B H) + 2 alpha_d P < 0``, so every pole of
    ``A + B H`` has real part below ``-alpha_d``. Because ``Q >= q_min I``,
    ``||H||_2 <= ||K||_2 / q_min``: the objective asks for the smallest gain that
    achieves the decay rate, and ``h_max`` caps it.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (1/s).
    B : array_like, shape (n,) or (n, 1)
        Input column.
    alpha_d : float, default 0.5
        Required decay rate (1/s), >= 0: closed-loop poles have real part < -alpha_d.
    q_min : float, default 1.0
        Normalisation ``Q >= q_min I`` (> 0); fixes the LMI's scale.
    margin : float, default 1e-6
        Strictness of the decay-rate LMI (>= 0), in the units of ``Q``'s entries per s.
    h_max : float or None, default None
        Upper bound on ``||K||_2`` (hence ``||H||_2 <= h_max / q_min``), N per state unit.
    weight_q : float, default 1e-3
        Weight (> 0) of ``||Q||_F^2``; makes the objective strictly convex.
    cond_max : float, default 1e8
        Largest acceptable condition number of ``Q`` (a larger one makes ``H = K Q^-1``
        numerically meaningless).
    solver : str, default "CLARABEL"
        cvxpy solver name (an SDP solver: CLARABEL or SCS).

    Returns
    -------
    LmiDesign

    Raises
    ------
    DesignError
        Bad argument values (naming the argument); the problem infeasible (decay rate
        too large for the gain bound, or ``(A, B)`` not stabilisable); the solver not
        reaching an optimum; ``Q`` worse conditioned than ``cond_max``; or the
        returned ``H`` failing the decay-rate check.

    References
    ----------
    Paper eq. (43)-(45) and the text after them; shared/spec/controller.md,
    "Gain H by LMI".
    """
    A_arr, B_arr = as_system(A, B)
    _check_options(alpha_d=alpha_d, q_min=q_min, margin=margin, weight_q=weight_q, cond_max=cond_max, h_max=h_max)
    Q_val, K_val, status = _solve(
        A_arr, B_arr, alpha_d=alpha_d, q_min=q_min, margin=margin, h_max=h_max, weight_q=weight_q, solver=solver
    )
    condition = _checked_condition(Q_val, cond_max)
    H = np.linalg.solve(Q_val, K_val)  # Q symmetric: H = K Q^-1  <=>  Q H^T = K^T
    poles = _checked_poles(A_arr, B_arr, H, alpha_d)
    return LmiDesign(
        H=H,
        Q=Q_val,
        K=K_val,
        P=np.linalg.inv(Q_val),
        poles=poles,
        alpha_d=float(alpha_d),
        q_min=float(q_min),
        margin=float(margin),
        weight_q=float(weight_q),
        h_max=None if h_max is None else float(h_max),
        condition_Q=condition,
        solver=solver,
        status=status,
    )


def _check_options(
    *, alpha_d: float, q_min: float, margin: float, weight_q: float, cond_max: float, h_max: float | None
) -> None:
    """Refuse a bad option of :func:`lmi_design` by name, before anything is solved."""
    for name, value, lower, strict in (
        ("alpha_d", alpha_d, 0.0, False),
        ("q_min", q_min, 0.0, True),
        ("margin", margin, 0.0, False),
        ("weight_q", weight_q, 0.0, True),
        ("cond_max", cond_max, 1.0, True),
    ):
        if not (isinstance(value, (int, float)) and math.isfinite(value)) or (
            value <= lower if strict else value < lower
        ):
            relation = ">" if strict else ">="
            raise DesignError(f"lmi_design: {name} must be a finite number {relation} {lower}, got {value!r}")
    if h_max is not None and not (isinstance(h_max, (int, float)) and math.isfinite(h_max) and h_max > 0):
        raise DesignError(f"lmi_design: h_max must be None or a finite number > 0, got {h_max!r}")


def _solve(
    A_arr: np.ndarray,
    B_arr: np.ndarray,
    *,
    alpha_d: float,
    q_min: float,
    margin: float,
    h_max: float | None,
    weight_q: float,
    solver: str,
) -> tuple[np.ndarray, np.ndarray, str]:
    """Solve the well-posed problem of :func:`lmi_design`: ``(Q, K, status)``, Q symmetrised."""
    import cvxpy as cp

    n = A_arr.shape[0]
    Q = cp.Variable((n, n), symmetric=True)
    K = cp.Variable((1, n))
    Bc = B_arr.reshape(n, 1)
    lyap = A_arr @ Q + Q @ A_arr.T + Bc @ K + K.T @ Bc.T + 2.0 * alpha_d * Q
    # The expression is symmetric by construction; symmetrising tells cvxpy so.
    constraints = [
        0.5 * (lyap + lyap.T) << -margin * np.eye(n),
        Q >> q_min * np.eye(n),
    ]
    if h_max is not None:
        constraints.append(cp.norm(K, 2) <= h_max)
    objective = cp.Minimize(cp.sum_squares(K) + weight_q * cp.sum_squares(Q))
    problem = cp.Problem(objective, constraints)
    try:
        problem.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise DesignError(f"lmi_design: solver {solver!r} failed: {exc}") from exc
    status = str(problem.status)
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        bound = f" with ||K|| <= h_max = {h_max}" if h_max is not None else ""
        raise DesignError(
            f"lmi_design: infeasible: no gain gives decay rate alpha_d = {alpha_d} 1/s{bound}; "
            "lower alpha_d, raise h_max, or check that (A, B) is stabilisable"
        )
    if status != cp.OPTIMAL or Q.value is None or K.value is None:
        raise DesignError(f"lmi_design: solver {solver!r} ended with status {status!r}, not 'optimal'")
    return 0.5 * (Q.value + Q.value.T), np.asarray(K.value).reshape(n), status


def _checked_condition(Q_val: np.ndarray, cond_max: float) -> float:
    """The 2-norm condition number of ``Q``; refused above ``cond_max``."""
    condition = float(np.linalg.cond(Q_val))
    if not condition <= cond_max:
        raise DesignError(
            f"lmi_design: badly conditioned: cond(Q) = {condition:.3g} > cond_max = {cond_max:.3g}; "
            "H = K Q^-1 would be dominated by round-off (lower alpha_d or rescale the states)"
        )
    return condition


def _checked_poles(A_arr: np.ndarray, B_arr: np.ndarray, H: np.ndarray, alpha_d: float) -> np.ndarray:
    """The poles of ``A + B H`` (1/s); refused when one misses the decay rate ``alpha_d``."""
    poles = closed_loop_poles(A_arr, B_arr, H)
    # The solver's tolerance is ~1e-8; allow for it relative to the pole scale.
    tolerance = 1e-6 * max(1.0, float(np.max(np.abs(poles))))
    if float(np.max(poles.real)) >= -alpha_d + tolerance:
        raise DesignError(
            f"lmi_design: the returned H = {H.tolist()} misses the decay rate: "
            f"max Re(pole) = {float(np.max(poles.real)):.6g} >= -alpha_d = {-alpha_d}"
        )
    return poles


def lmi_gain(A: Any, B: Any, **options: Any) -> np.ndarray:
    """Return only ``H`` of :func:`lmi_design` (same keyword-only options).

    References
    ----------
    Paper eq. (44)-(45).
    """
    return lmi_design(A, B, **options).H
