"""The linear programme of :func:`controller.minimum_time.minimum_time` and its search over the entry step.

:class:`_Programme` is the programme of that module's docstring for one grid and horizon;
:class:`_Search` finds the smallest entry step whose programme is feasible (doubling,
bisection, the final solution) and counts the programmes solved; :func:`_checked_arguments`
checks :func:`~controller.minimum_time.minimum_time`'s arguments.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from controller.errors import DesignError


def _positive(name: str, value: Any, *, allow_inf: bool = False) -> float:
    expected = "a number > 0 (inf for none)" if allow_inf else "a finite number > 0"
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not value > 0
        or (math.isinf(value) and not allow_inf)
    ):
        raise DesignError(f"minimum_time: {name} must be {expected}, got {value!r}")
    return float(value)


class _Programme:
    """The linear programme of the module docstring for one grid and horizon ``K``.

    The dynamics (equalities) and the input bounds do not depend on the entry step N;
    the box rows are those of the samples ``k >= N``, so each solve picks its rows.
    """

    def __init__(
        self,
        Ad: np.ndarray,
        Bd: np.ndarray,
        x0: np.ndarray,
        K: int,
        *,
        u_max: float,
        rate: float,
        v_initial: float,
        tolerances: np.ndarray,
    ) -> None:
        import scipy.sparse as sp

        n = Ad.shape[0]
        self.n, self.K, self.u_max = n, K, u_max
        self.nu = K  # v_0 .. v_(K-1)
        self.nx = n * K  # x_1 .. x_K
        self.slack = self.nu + self.nx
        self.equilibrium = self.slack + 1  # v_e of the held version
        self.width = self.equilibrium + 1
        # x_(k+1) - Ad x_k - Bd u_max v_k = 0, x_0 moved to the right-hand side
        eye = sp.identity(self.nx, format="csr")
        shift = sp.kron(sp.eye(K, k=-1), sp.csr_matrix(Ad), format="csr")  # Ad x_k in row block k+1
        inputs = sp.kron(sp.identity(K), sp.csr_matrix(Bd.reshape(n, 1) * u_max), format="csr")
        zero = sp.csr_matrix((self.nx, 2))
        self.A_eq = sp.hstack([-inputs, eye - shift, zero], format="csr")
        self.b_eq = np.zeros(self.nx)
        self.b_eq[:n] = Ad @ x0
        self.rate_rows = None
        if math.isfinite(rate):
            step = rate / u_max  # per step, in units of u_max
            diff = sp.eye(K, format="csr") - sp.eye(K, k=-1, format="csr")
            pad = sp.csr_matrix((K, self.nx + 2))
            rows = sp.vstack([sp.hstack([diff, pad]), sp.hstack([-diff, pad])], format="csr")
            bound = np.full(2 * K, step)
            bound[0] += v_initial  # v_0 - v_(-1) <= step
            bound[K] -= v_initial  # v_(-1) - v_0 <= step
            self.rate_rows = (rows, bound)
        self.boxed = [i for i in range(n) if math.isfinite(tolerances[i])]
        self.tolerances = tolerances
        self.Ad, self.Bd = Ad, Bd

    def solve(self, N: int, *, held: bool = False) -> tuple[float, np.ndarray | None]:
        """``sigma*`` for entry step ``N`` (and the solution vector), or (inf, None) if the
        held version (an equilibrium at the horizon's end) is infeasible."""
        import scipy.sparse as sp
        from scipy.optimize import linprog

        n, K = self.n, self.K
        samples = np.arange(max(N, 1), K + 1)  # x_0 is given: checked by the caller
        rows, cols, vals = [], [], []
        r = 0
        for i in self.boxed:
            columns = self.nu + n * (samples - 1) + i
            for sign in (1.0, -1.0):
                count = len(samples)
                rows.append(np.arange(r, r + count).repeat(2))
                cols.append(np.column_stack([columns, np.full(count, self.slack)]).ravel())
                vals.append(np.tile([sign / self.tolerances[i], -1.0], count))
                r += count
        A_ub = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r, self.width)
        )
        b_ub = np.ones(r)
        if self.rate_rows is not None:
            A_ub = sp.vstack([A_ub, self.rate_rows[0]], format="csr")
            b_ub = np.concatenate([b_ub, self.rate_rows[1]])
        A_eq, b_eq = self.A_eq, self.b_eq
        lower = np.full(self.width, -np.inf)
        upper = np.full(self.width, np.inf)
        lower[: self.nu], upper[: self.nu] = -1.0, 1.0
        lower[self.slack] = 0.0
        lower[self.equilibrium], upper[self.equilibrium] = -1.0, 1.0
        if held:  # x_K = Ad x_K + Bd u_max v_e: an equilibrium the constant input v_e holds
            last = self.nu + n * (K - 1)
            block = sp.hstack(
                [
                    sp.csr_matrix((n, last)),
                    sp.csr_matrix(self.Ad - np.eye(n)),
                    sp.csr_matrix((n, 1)),
                    sp.csr_matrix(self.Bd.reshape(n, 1) * self.u_max),
                ],
                format="csr",
            )
            A_eq = sp.vstack([A_eq, block], format="csr")
            b_eq = np.concatenate([b_eq, np.zeros(n)])
        else:
            lower[self.equilibrium] = upper[self.equilibrium] = 0.0
        cost = np.zeros(self.width)
        cost[self.slack] = 1.0
        bounds = np.column_stack([lower, upper])
        # HiGHS' choice first; on a numerical failure (a long horizon at a small step can
        # leave the simplex "unknown") its interior-point and dual simplex solvers
        messages = []
        for method in ("highs", "highs-ipm", "highs-ds"):
            result = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method=method)
            if result.status == 0:
                return float(result.x[self.slack]), result.x
            if result.status == 2 and held:  # infeasible: no equilibrium is reachable in the box
                return math.inf, None
            messages.append(f"{method}: {result.message}")
        raise DesignError(f"minimum_time: HiGHS did not solve the linear programme (N = {N}): " + "; ".join(messages))


def _checked_arguments(
    n: int,
    x0: Any,
    u_max: float,
    tolerances: Any,
    step: float,
    rate_max: float | None,
    u_initial: float,
    hold_time: float,
    horizon_max: float,
) -> tuple[np.ndarray, float, float, float, float, float, np.ndarray]:
    """:func:`minimum_time`'s arguments checked, for a system of ``n`` states: ``(x0, u_max,
    step, hold_time, horizon_max, rate bound (inf for none), tolerances)`` as floats and arrays."""
    x0_arr = np.asarray(x0, dtype=float).reshape(-1)
    if x0_arr.shape != (n,) or not np.all(np.isfinite(x0_arr)):
        raise DesignError(f"minimum_time: x0 must be {n} finite numbers, got {np.asarray(x0).tolist()}")
    u_max = _positive("u_max", u_max)
    step = _positive("step", step)
    hold_time = _positive("hold_time", hold_time)
    horizon_max = _positive("horizon_max", horizon_max)
    rate = math.inf if rate_max is None else _positive("rate_max", rate_max, allow_inf=True)
    tol = np.asarray(tolerances, dtype=float).reshape(-1)
    if tol.shape != (n,) or np.any(np.isnan(tol)) or np.any(tol <= 0):
        raise DesignError(
            f"minimum_time: tolerances must be {n} numbers > 0 (inf for a free state), "
            f"got {np.asarray(tolerances).tolist()}"
        )
    if not np.any(np.isfinite(tol)):
        raise DesignError("minimum_time: tolerances bound no state (all inf): the box is the whole space")
    if isinstance(u_initial, bool) or not isinstance(u_initial, (int, float)) or not abs(u_initial) <= u_max:
        raise DesignError(f"minimum_time: u_initial must be a number within +-u_max = {u_max} N, got {u_initial!r}")
    return x0_arr, u_max, step, hold_time, horizon_max, rate, tol


class _Search:
    """:func:`minimum_time`'s search over the entry step: the programmes of the sampled model
    ``(Ad, Bd)`` from ``x0`` into the box ``tol``, and the count of the programmes solved."""

    def __init__(
        self,
        Ad: np.ndarray,
        Bd: np.ndarray,
        x0: np.ndarray,
        tol: np.ndarray,
        *,
        u_max: float,
        rate: float,
        u_initial: float,
        on_solve: Callable[[int], None] | None,
    ) -> None:
        self.Ad, self.Bd, self.x0, self.tol = Ad, Bd, x0, tol
        self.u_max, self.rate, self.u_initial = u_max, rate, u_initial
        self.on_solve = on_solve
        self.solves = 0

    def programme(self, K: int) -> _Programme:
        """The programme over the horizon of ``K`` steps (``rate``: the bound per step)."""
        return _Programme(
            self.Ad,
            self.Bd,
            self.x0,
            K,
            u_max=self.u_max,
            rate=self.rate,
            v_initial=self.u_initial / self.u_max,
            tolerances=self.tol,
        )

    def slack(self, lp: _Programme, N: int) -> float:
        """The least box violation ``sigma*`` with the box entered at step ``N``."""
        self.solves += 1
        if self.on_solve is not None:
            self.on_solve(N)
        value, _ = lp.solve(N)
        if N == 0:  # x_0 is not a variable: its own box violation
            boxed = np.isfinite(self.tol)
            value = max(value, float(np.max(np.abs(self.x0[boxed]) / self.tol[boxed])) - 1.0)
        return value

    def feasible_entry(
        self, high: int, hold: int, limit: int, feasibility_tolerance: float, horizon_max: float
    ) -> tuple[_Programme, int]:
        """A feasible entry step, doubling from ``high`` up to ``limit``, and its programme
        (over ``hold`` steps more); none by ``horizon_max``: :class:`DesignError`."""
        while True:
            lp = self.programme(high + hold)
            if self.slack(lp, high) <= feasibility_tolerance:
                return lp, high
            if high >= limit:
                raise DesignError(
                    f"minimum_time: no input within |u| <= {self.u_max} N brings x0 = {self.x0.tolist()} inside "
                    f"the box {self.tol.tolist()} and keeps it there, by horizon_max = {horizon_max} s"
                )
            high = min(2 * high, limit)

    def bisection(self, lp: _Programme, high: int, feasibility_tolerance: float) -> tuple[int, float | None]:
        """The first feasible entry step at most ``high``, and the slack of the step before it
        (None when no step before it was solved)."""
        low = -1  # every entry step <= low is infeasible (-1: before the start, by definition)
        slack_low: float | None = None
        while high - low > 1:
            mid = (low + high) // 2
            value = self.slack(lp, mid)
            if value <= feasibility_tolerance:
                high = mid
            else:
                low, slack_low = mid, value
        return high, slack_low

    def solution(self, lp: _Programme, high: int, feasibility_tolerance: float) -> tuple[bool, np.ndarray]:
        """Whether an equilibrium holds the box from step ``high`` on, and the solution
        (the held one if so, else the entry's)."""
        if self.on_solve is not None:
            self.on_solve(high)
        _, solution = lp.solve(high)
        self.solves += 1
        if self.on_solve is not None:
            self.on_solve(high)
        held_value, held_solution = lp.solve(high, held=True)
        self.solves += 1
        held = held_value <= feasibility_tolerance
        chosen = held_solution if held and held_solution is not None else solution
        assert chosen is not None
        return held, chosen
