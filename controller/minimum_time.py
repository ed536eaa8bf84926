"""The physical limit: the minimum time in which any bounded input settles a linear model.

For the design model ``x' = A x + B u`` with an actuator bound ``|u| <= u_max`` (and,
optionally, a slew-rate bound ``|du/dt| <= rate_max`` from a given force at t = 0),
:func:`minimum_time` finds the smallest ``t_floor = N T`` such that *some* admissible
input brings the initial error ``x0`` inside the tolerance box ``|x_i| <= tol_i`` at the
sample ``N`` and keeps it there at every later sample of the horizon. No controller can
do better on this model; a real plant, with disturbances, a reference to follow and
nonlinearity, does worse. This is the classical time-optimal control problem (Pontryagin's
bang-bang solutions; for the double integrator ``T = 2 sqrt(X / a)`` rest to rest), posed
on the sampled model as a sequence of linear programmes.

The linear programme
--------------------
The input is held over each step of length ``T`` (zero-order hold; ``T`` is the
communication step h or a multiple of it), so the model is exactly

    x_(k+1) = Ad x_k + Bd u_k,    Ad = exp(A T),  Bd = integral_0^T exp(A s) ds B,

from one matrix exponential of ``[[A, B], [0, 0]] T`` (Van Loan 1978). For a horizon of
``K`` steps and a candidate entry step ``N``, with the input scaled ``v_k = u_k / u_max``
and one slack ``sigma >= 0``::

    minimise   sigma
    subject to x_(k+1) = Ad x_k + Bd u_max v_k                  k = 0 .. K-1  (x_0 given)
               -1 <= v_k <= 1                                   (|u| <= u_max)
               |v_k - v_(k-1)| <= rate_max T / u_max,  v_(-1) = u_initial / u_max   (if rate_max)
               |x_(k,i)| / tol_i <= 1 + sigma                   k = N .. K, every boxed i

HiGHS (through :func:`scipy.optimize.linprog`) solves it; the box is reachable at
``N`` and held to ``K`` exactly when ``sigma* = 0`` (to ``feasibility_tolerance``).
Posed with the slack the programme is always feasible and bounded, so the solver
answers "optimal" with a number rather than an uncertain "infeasible" near the edge.
For a fixed ``K`` the answer is monotone in ``N`` (a later entry drops constraints),
which makes a bisection on ``N`` exact: ``N*`` is the smallest feasible entry step.
The horizon is ``K = N_hi + ceil(hold_time / T)``, where ``N_hi`` (a feasible entry,
found by doubling from 1 s) bounds ``N*``: the box is then held at least
``hold_time`` after ``t_floor``.

What "keeps it there" means here (the choice made)
--------------------------------------------------
The box must hold at every sample up to the horizon's end. This is necessary for
staying inside forever, so ``t_floor`` is a lower bound of the true minimum time on
the sampled model: no admissible input enters the box earlier and stays in it for
the horizon. Whether it is also sufficient is checked by one more programme at
``N*``: the same constraints plus "the last state is an equilibrium inside the box"
(``x_K = Ad x_K + Bd u_e`` with ``|u_e| <= u_max``), from which the constant input
``u_e`` holds the state in the box forever. ``MinimumTime.held`` says whether it is:
then ``t_floor`` is exactly the minimum time to enter the box and stay in it for
ever, and ``MinimumTime.u`` is an input that does it.

References
----------
L. S. Pontryagin et al., *The Mathematical Theory of Optimal Processes*, 1962 (bang-bang
minimum-time control); D. E. Kirk, *Optimal Control Theory*, 1970, §5.4 (the double
integrator); C. F. Van Loan, "Computing integrals involving the matrix exponential",
IEEE TAC 23(3), 1978 (the zero-order-hold discretisation); Q. Huangfu and J. A. J. Hall,
"Parallelizing the dual revised simplex method", Math. Prog. Comp. 10, 2018 (HiGHS).
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import os
import secrets
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controller.design import as_system
from controller.minimum_time_programme import _checked_arguments, _Search

__all__ = ["MinimumTime", "cached_minimum_time", "minimum_time", "zoh_model"]


@dataclass(frozen=True)
class MinimumTime:
    """The answer of :func:`minimum_time`.

    Attributes
    ----------
    t_floor : float
        ``steps * step`` (s): the earliest sample at which some admissible input puts
        the state inside the box and keeps it there to the horizon's end.
    steps : int
        ``N*``, the entry step on the programme's grid.
    step : float
        The programme's sample time ``T`` (s).
    horizon : float
        The horizon ``K T`` (s) up to which the box is held.
    held : bool
        True if the box can also be held for ever from ``t_floor`` (the horizon ends
        at an equilibrium inside the box); then ``t_floor`` is the exact minimum time.
    u : numpy.ndarray, shape (K,)
        A minimum-time input (N), one value per step, held over it.
    x : numpy.ndarray, shape (K + 1, n)
        The state it gives at the samples, ``x[0] = x0``.
    slack_before : float or None
        ``sigma*`` one step earlier (``N* - 1``): by how much, relative to each
        tolerance, the box is missed when entering a step sooner (None when N* = 0).
    u_max, rate_max : float
        The bounds used (N, N/s; ``rate_max`` inf when none).
    tolerances : numpy.ndarray, shape (n,)
        The box (state units; inf where free).
    solves : int
        Linear programmes solved.
    """

    t_floor: float
    steps: int
    step: float
    horizon: float
    held: bool
    u: np.ndarray
    x: np.ndarray
    slack_before: float | None
    u_max: float
    rate_max: float
    tolerances: np.ndarray
    solves: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable facts (not the input sequence)."""
        return {
            "t_floor": self.t_floor,
            "steps": self.steps,
            "step": self.step,
            "horizon": self.horizon,
            "held": self.held,
            "slack_before": self.slack_before,
            "u_max": self.u_max,
            "rate_max": None if math.isinf(self.rate_max) else self.rate_max,
            "tolerances": [None if math.isinf(t) else float(t) for t in self.tolerances],
            "solves": self.solves,
        }


def zoh_model(A: Any, B: Any, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact zero-order-hold discretisation ``(Ad, Bd)`` of ``x' = A x + B u`` at ``step`` (s).

    One matrix exponential of the block matrix ``[[A, B], [0, 0]] step`` (Van Loan 1978):
    its top blocks are ``exp(A step)`` and ``integral_0^step exp(A s) ds B``.
    """
    from scipy.linalg import expm  # deferred: scipy costs a scenario's loading 0.6 s

    A_arr, B_arr = as_system(A, B)
    n = A_arr.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n] = A_arr
    block[:n, n] = B_arr
    exponential = expm(block * float(step))
    return exponential[:n, :n], exponential[:n, n]


def minimum_time(
    A: Any,
    B: Any,
    x0: Any,
    *,
    u_max: float,
    tolerances: Any,
    step: float,
    rate_max: float | None = None,
    u_initial: float = 0.0,
    hold_time: float = 2.0,
    horizon_max: float = 120.0,
    feasibility_tolerance: float = 1e-7,
    on_solve: Callable[[int], None] | None = None,
) -> MinimumTime:
    """The minimum time ``t_floor`` (s) to bring ``x0`` inside a box with ``|u| <= u_max`` and keep it there.

    Bisection on the entry step of the linear programme of the module docstring.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix of the design model (1/s).
    B : array_like, shape (n,) or (n, 1)
        Input column (state unit per N per s).
    x0 : array_like, shape (n,)
        Initial state (for a tracking controller: the initial error e(0)), SI units.
    u_max : float
        Actuator bound (N), > 0.
    tolerances : array_like, shape (n,)
        The box: ``|x_i| <= tolerances[i]`` (state units, > 0; ``inf`` leaves ``x_i`` free).
    step : float
        The programme's sample time T (s), > 0: the input is held over each step and
        the box is checked at the samples.
    rate_max : float, optional
        Slew-rate bound of the input (N/s), > 0; None for none.
    u_initial : float, default 0
        The input before t = 0 (N), from which the rate bound starts.
    hold_time : float, default 2.0
        How long (s) the box must at least hold after ``t_floor``, > 0.
    horizon_max : float, default 120.0
        Give up beyond this entry time (s).
    feasibility_tolerance : float, default 1e-7
        Largest relative box violation ``sigma*`` counted as inside.
    on_solve : callable, optional
        Called with the entry step N before each linear programme is solved: a caller
        that must show signs of life during a long computation (to a watchdog that kills
        a silent process) says so there. Not part of the answer (nor of the cache's key).

    Returns
    -------
    MinimumTime

    Raises
    ------
    DesignError
        Bad arguments, a box no input reaches before ``horizon_max``, or a solver failure.

    Examples
    --------
    The double integrator ``x'' = u``, ``|u| <= 1``, from rest at ``x = 1``: the box
    ``|x| <= 0.01`` is entered, at the earliest, after ``2 sqrt(1.01) - 2 sqrt(0.01)``
    = 1.810 s (accelerate, brake, arrive at the speed that just stops inside):

    >>> r = minimum_time([[0, 1], [0, 0]], [0, 1], [1, 0], u_max=1, tolerances=[0.01, float("inf")], step=0.01)
    >>> round(r.t_floor, 2)
    1.81
    """
    A_arr, B_arr = as_system(A, B)
    n = A_arr.shape[0]
    x0_arr, u_max, step, hold_time, horizon_max, rate, tol = _checked_arguments(
        n, x0, u_max, tolerances, step, rate_max, u_initial, hold_time, horizon_max
    )
    Ad, Bd = zoh_model(A_arr, B_arr, step)
    hold = max(1, math.ceil(hold_time / step - 1e-9))
    limit = math.ceil(horizon_max / step)
    search = _Search(Ad, Bd, x0_arr, tol, u_max=u_max, rate=rate * step, u_initial=u_initial, on_solve=on_solve)
    # a feasible entry N_hi, by doubling from 1 s (the horizon then holds the box hold_time after it)
    lp, high = search.feasible_entry(max(1, math.ceil(1.0 / step)), hold, limit, feasibility_tolerance, horizon_max)
    high, slack_low = search.bisection(lp, high, feasibility_tolerance)
    held, chosen = search.solution(lp, high, feasibility_tolerance)
    v = chosen[: lp.nu]
    x = np.vstack([x0_arr, chosen[lp.nu : lp.nu + lp.nx].reshape(lp.K, n)])
    return MinimumTime(
        t_floor=high * step,
        steps=high,
        step=step,
        horizon=lp.K * step,
        held=held,
        u=v * u_max,
        x=x,
        slack_before=slack_low if high > 0 else None,
        u_max=u_max,
        rate_max=rate,
        tolerances=tol,
        solves=search.solves,
    )


# --------------------------------------------------------------------------- the cache

#: bumped whenever the stored fields, the key or the programme change
CACHE_FORMAT = 1
_SCALARS = ("t_floor", "steps", "step", "horizon", "held", "slack_before", "u_max", "rate_max", "solves")


def _cache_key(arrays: tuple[np.ndarray, ...], options: dict[str, Any]) -> str:
    from controller.lmi_cache import package_version

    header = json.dumps(
        {
            "format": CACHE_FORMAT,
            "shapes": [list(a.shape) for a in arrays],
            "options": {k: repr(v) for k, v in sorted(options.items())},
            "scipy": package_version("scipy"),
            "numpy": np.__version__,
        },
        sort_keys=True,
    ).encode()
    digest = hashlib.sha256(header)
    for array in arrays:
        digest.update(np.ascontiguousarray(array, dtype="<f8").tobytes())
    return digest.hexdigest()


def _load(path: Path, tolerances: np.ndarray) -> MinimumTime | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            u, x = np.array(data["u"]), np.array(data["x"])
            scalars = json.loads(str(data["scalars"]))
        result = MinimumTime(u=u, x=x, tolerances=tolerances, **scalars)
    except (OSError, KeyError, ValueError, TypeError):
        return None
    # still an answer: |u| within the bound, and the stored trajectory inside the box from the entry on
    boxed = np.isfinite(tolerances)
    inside = np.abs(x[result.steps :, boxed]) <= tolerances[boxed] * (1.0 + 1e-6)
    if (
        x.ndim != 2
        or x.shape[0] != u.shape[0] + 1
        or x.shape[1] != tolerances.shape[0]
        or not (np.all(np.isfinite(u)) and np.all(np.isfinite(x)))
        or np.max(np.abs(u), initial=0.0) > result.u_max * (1.0 + 1e-9)
        or not np.all(inside)
    ):
        return None
    return result


def _store(path: Path, result: MinimumTime) -> None:
    scalars = {name: getattr(result, name) for name in _SCALARS}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
    try:
        with open(tmp, "xb") as handle:
            np.savez(handle, scalars=np.array(json.dumps(scalars)), u=result.u, x=result.x)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


#: answers this process has computed or read, by key: a sweep's child settles the same
#: nominal design model from the same initial error in every sample
_MEMORY: dict[str, MinimumTime] = {}


def cached_minimum_time(A: Any, B: Any, x0: Any, **options: Any) -> MinimumTime:
    """:func:`minimum_time` through a cache (same arguments, same answer).

    Keyed by a SHA-256 of A, B, x0 (float64 bytes), every option and the versions of
    scipy and numpy; kept in this process and on disk in the ``floor`` folder beside
    the LMI cache (:func:`controller.lmi_cache.cache_dir`; ``COSIM_CACHE_DIR=off``
    disables the disk). A stored answer is checked before use (shapes, the input
    within its bound, the trajectory inside the box from the entry on); one that fails
    is solved afresh. Errors are raised as by :func:`minimum_time` and never cached.
    """
    from controller.lmi_cache import cache_dir

    A_arr, B_arr = as_system(A, B)
    x0_arr = np.asarray(x0, dtype=float).reshape(-1)
    resolved = {name: options.get(name, default) for name, default in _OPTION_DEFAULTS.items()}
    unknown = set(options) - set(_OPTION_DEFAULTS)
    if unknown:
        raise TypeError(f"minimum_time() got unexpected keyword arguments {sorted(unknown)}")
    tolerances = np.asarray(resolved["tolerances"], dtype=float).reshape(-1)
    key = _cache_key(
        (A_arr, B_arr, x0_arr, tolerances), {k: v for k, v in resolved.items() if k not in ("tolerances", "on_solve")}
    )
    known = _MEMORY.get(key)
    if known is not None:
        return known
    folder = cache_dir("floor")
    path = folder / f"{key}.npz" if folder is not None else None
    result = _load(path, tolerances) if path is not None and path.is_file() else None
    if result is None:
        result = minimum_time(A_arr, B_arr, x0_arr, **options)
        if path is not None:
            try:
                _store(path, result)
            except OSError:
                pass  # a read-only or full cache folder costs only the next solve
    for array in (result.u, result.x, result.tolerances):
        array.flags.writeable = False
    _MEMORY[key] = result
    return result


_OPTION_DEFAULTS: dict[str, Any] = {
    name: parameter.default
    for name, parameter in inspect.signature(minimum_time).parameters.items()
    if parameter.kind is parameter.KEYWORD_ONLY
}
