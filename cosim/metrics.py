"""The metrics of shared/spec/scenarios.md, defined once and used everywhere.

All metrics take the recorded result (a structured array or any mapping of column
name to 1-D array, one entry per communication point ``t_k = t0 + k h``, the last row
at ``t_end``; see :mod:`cosim.loop.master`).

Definitions
-----------
``rmse_e_d``, ``rmse_e_theta``
    ``sqrt(mean(e_k^2))`` over every recorded row (m, rad). On the uniform grid this
    is the time-RMS by the rectangle rule.
``rmse_ss_e_d``, ``rmse_ss_e_theta``
    The same over the rows with ``t_k >= steady_start`` (default 20 s, on the run's
    clock). ``None`` when no row is in the window.
``max_overshoot_e_theta``
    ``max_k |e_theta,k|`` (rad); the paper's 0.34 rad is the initial error.
``t_c``
    Convergence time (s, measured from the first row's time t0): ``t_j - t0`` for the
    earliest recorded ``t_j`` such that ``|e_d,k| <= tol_e_d`` and
    ``|e_theta,k| <= tol_e_theta`` at every row k >= j, up to and including the last
    row. Sample-based: no interpolation between points. ``None`` ("not converged")
    when the last row itself violates a tolerance. Tolerances default to 0.02 m and
    0.02 rad.
``t_floor``
    The physical limit (s): the minimum time in which *any* input within the
    actuator's bound brings the run's initial error (its first row's ``e_*``) inside the
    tolerances of ``t_c`` and keeps it there, on the design model (A, B): a linear
    programme, :func:`controller.minimum_time.minimum_time` (zero-order hold at
    ``floor_step``, a multiple of the step h; the box held at least ``floor_hold``).
    The bound is ``[metrics] floor_u_max`` if given, else ``[hardware.actuator] u_max``
    (with its ``rate_max``); ``None`` when the scenario names none. It ignores the
    reference, the disturbances, the actuator fault and the plant's nonlinearity, so
    it is a lower bound of what any controller achieves on the plant.
``ratio_t_c_t_floor``
    ``t_c / t_floor``: how far from the physical limit the run settles (>= 1 on the
    design model itself); ``None`` when either is ``None`` or ``t_floor == 0``.
``T_max``
    The controller's theoretical fixed-time bound (s) from its ``report()``; ``None``
    when the controller has none or it is infinite/undefined.
``ratio_T_max_t_c``
    ``T_max / t_c``; ``None`` when either is ``None`` or ``t_c == 0``.
``u_max``
    ``max |u_k|`` (N) over the applied steps k = 0 .. N-1 (the final row's u is never
    applied to the plant).
``u_effort``
    ``integral u^2 dt`` (N^2 s) of the applied zero-order-hold signal, exactly:
    ``sum_{k=0}^{N-1} u_k^2 h_k`` with ``h_k = t_(k+1) - t_k`` (left rectangle rule,
    which is exact for a piecewise-constant input).
``chattering``
    ``mean_{k=1}^{N-1} |u_k - u_(k-1)| / (t_k - t_(k-1))`` (N/s) over the applied steps.

A metric that is ``None`` gets a sentence saying why in summary.json's
``metric_notes`` (:func:`metric_notes`), shown in the report.

Here N is the number of applied steps = rows - 1 of a completed run. For a failed run
the metrics are computed over the rows recorded, and the last row is treated like any
other (inputs of every row of a failed run up to the failure were applied).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from controller.errors import DesignError
from controller.minimum_time import cached_minimum_time
from cosim.status import status

if TYPE_CHECKING:
    from typing import TypeAlias

    #: A recorded result: a structured array, or any mapping of column name to 1-D array.
    RecordedResult: TypeAlias = np.ndarray | Mapping[str, np.ndarray]

#: Every metric name in summary.json, in order.
METRIC_NAMES: tuple[str, ...] = (
    "rmse_e_d",
    "rmse_e_theta",
    "rmse_ss_e_d",
    "rmse_ss_e_theta",
    "max_overshoot_e_theta",
    "t_c",
    "t_floor",
    "ratio_t_c_t_floor",
    "T_max",
    "ratio_T_max_t_c",
    "u_max",
    "u_effort",
    "chattering",
)

METRIC_UNITS: dict[str, str] = {
    "rmse_e_d": "m",
    "rmse_e_theta": "rad",
    "rmse_ss_e_d": "m",
    "rmse_ss_e_theta": "rad",
    "max_overshoot_e_theta": "rad",
    "t_c": "s",
    "t_floor": "s",
    "ratio_t_c_t_floor": "1",
    "T_max": "s",
    "ratio_T_max_t_c": "1",
    "u_max": "N",
    "u_effort": "N2.s",  # typeset "N²·s" by cosim.report.labels.typeset_unit
    "chattering": "N/s",
}


@dataclass(frozen=True)
class MetricOptions:
    """Options of the metrics.

    Parameters
    ----------
    tolerance_e_d : float
        Convergence tolerance on |e_d| (m), > 0.
    tolerance_e_theta : float
        Convergence tolerance on |e_theta| (rad), > 0.
    steady_start : float
        Start of the steady window (s, run clock).
    floor_u_max : float or None
        Actuator bound (N, > 0) of ``t_floor``; None: the hardware's ``u_max`` (none: no ``t_floor``).
    floor_step : float
        Sample time (s, > 0) of ``t_floor``'s linear programme, rounded to a whole
        number (at least 1) of communication steps.
    floor_hold : float
        How long (s, > 0) the box must at least hold after ``t_floor``.
    """

    tolerance_e_d: float = 0.02
    tolerance_e_theta: float = 0.02
    steady_start: float = 20.0
    floor_u_max: float | None = None
    floor_step: float = 0.01
    floor_hold: float = 2.0

    def __post_init__(self) -> None:
        for name in ("tolerance_e_d", "tolerance_e_theta", "floor_step", "floor_hold"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"MetricOptions.{name} = {value!r}: expected a number > 0")
        if not (isinstance(self.steady_start, (int, float)) and math.isfinite(self.steady_start)):
            raise ValueError(f"MetricOptions.steady_start = {self.steady_start!r}: expected a finite number")
        value = self.floor_u_max
        if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"MetricOptions.floor_u_max = {value!r}: expected a number > 0 (N), or None")


#: The columns the metrics read: :func:`compute_metrics` and :func:`metric_notes` the
#: time, the two tracked errors and u; :func:`physical_limit` the first row's four errors
#: (:data:`INITIAL_ERROR_COLUMNS`). A lean sweep sample records these only.
METRIC_COLUMNS = ("time", "e_d", "e_theta", "e_d_dot", "e_theta_dot", "u")

#: How a metric that does not exist is shown: t_c of a run that never settles, others.
NOT_CONVERGED = "not converged"
NOT_AVAILABLE = "n/a"


def missing_metric_word(name: str, value: Any) -> str | None:
    """The word standing for ``value`` of metric ``name`` when it does not exist
    (None or non-finite), else None: :data:`NOT_CONVERGED` for ``t_c``, :data:`NOT_AVAILABLE`
    for the others."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return NOT_CONVERGED if name == "t_c" else NOT_AVAILABLE
    return None


def _column(result: RecordedResult, name: str) -> np.ndarray:
    # a contiguous copy: a recorder's field is a view with a stride of a whole row, and
    # each of a dozen passes over it then read all of the rows' memory
    return np.ascontiguousarray(result[name], dtype=float)


def rmse(values: np.ndarray) -> float | None:
    """Root mean square of ``values``; ``None`` for an empty array."""
    values = np.ascontiguousarray(values, dtype=float)
    if values.size == 0:
        return None
    # a dot product: no temporary array of squares (mean(v * v) took 8 times as long)
    return float(np.sqrt(np.dot(values, values) / values.size))


def _largest_magnitude(values: np.ndarray) -> float:
    """``max(|values|)`` without an array of magnitudes (NaN if any value is NaN, as np.max)."""
    return float(max(values.max(), -values.min())) if not np.isnan(values.min()) else math.nan


def convergence_time(
    time: np.ndarray, e_d: np.ndarray, e_theta: np.ndarray, *, tolerance_e_d: float, tolerance_e_theta: float
) -> float | None:
    """``t_c`` as defined in the module docstring; ``None`` when not converged."""
    time = np.asarray(time, dtype=float)
    if time.size == 0:
        return None
    inside = (np.abs(e_d) <= tolerance_e_d) & (np.abs(e_theta) <= tolerance_e_theta)
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    first = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(time[first] - time[0])


def _applied_slice(n_rows: int, completed: bool) -> slice:
    return slice(0, n_rows - 1) if completed and n_rows > 1 else slice(0, n_rows)


def extract_T_max(report: Mapping[str, Any] | None) -> float | None:
    """The controller's ``T_max`` (s) from its report, or ``None`` when it has no finite one.

    Looks at ``report["T_max"]`` (a number, or a mapping with ``"value"``), else at
    ``report["fixed_time_bound"]["T_max"]`` unless that bound says ``applicable: false``.
    """
    if not report:
        return None
    value = report.get("T_max")
    bound = report.get("fixed_time_bound")
    if value is None and isinstance(bound, Mapping) and bound.get("applicable", True):
        value = bound.get("T_max")
    if isinstance(value, Mapping):
        value = value.get("value", value.get("T_max"))
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0:
        return float(value)
    return None


def compute_metrics(
    result: RecordedResult,
    *,
    options: MetricOptions | None = None,
    T_max: float | None = None,
    completed: bool = True,
    t_floor: float | None = None,
) -> dict[str, float | None]:
    """Compute every metric of :data:`METRIC_NAMES` from a recorded result.

    Parameters
    ----------
    result : structured array or mapping of column name to 1-D array
        Needs ``time``, ``e_d``, ``e_theta`` and ``u``.
    options : MetricOptions, optional
        Tolerances and steady window; defaults 0.02 m, 0.02 rad, 20 s.
    T_max : float, optional
        Theoretical bound (s), e.g. from :func:`extract_T_max`.
    completed : bool
        Whether the run completed (its final row's input was then never applied).
    t_floor : float, optional
        The physical limit (s), e.g. from :func:`physical_limit`.

    Returns
    -------
    dict
        Metric name to float, or ``None`` where undefined.
    """
    options = options or MetricOptions()
    time = _column(result, "time")
    e_d = _column(result, "e_d")
    e_theta = _column(result, "e_theta")
    u = _column(result, "u")
    n = time.size
    steady = time >= options.steady_start
    t_c = convergence_time(
        time, e_d, e_theta, tolerance_e_d=options.tolerance_e_d, tolerance_e_theta=options.tolerance_e_theta
    )
    applied = _applied_slice(n, completed)
    u_applied = u[applied]
    n_applied = u_applied.size
    if n >= 2:
        dt = np.diff(time)
        # Each applied u_k lasts h_k = t_(k+1) - t_k; a failed run's last applied step
        # reuses the previous step width (the grid is uniform).
        widths = dt[:n_applied] if n_applied <= dt.size else np.append(dt, dt[-1])
        u_effort = float(np.dot(u_applied * u_applied, widths))
        chattering = None
        if n_applied >= 2:
            jumps = np.diff(u_applied)  # |u_(k+1) - u_k| / h_k, in place: one temporary, not three
            np.abs(jumps, out=jumps)
            jumps /= widths[:-1]
            chattering = float(jumps.mean())
    else:
        u_effort = None
        chattering = None
    ratio = T_max / t_c if (T_max is not None and t_c is not None and t_c > 0) else None
    floor_ratio = t_c / t_floor if (t_floor is not None and t_c is not None and t_floor > 0) else None
    return {
        "rmse_e_d": rmse(e_d),
        "rmse_e_theta": rmse(e_theta),
        "rmse_ss_e_d": rmse(e_d[steady]),
        "rmse_ss_e_theta": rmse(e_theta[steady]),
        "max_overshoot_e_theta": _largest_magnitude(e_theta) if n else None,
        "t_c": t_c,
        "t_floor": t_floor,
        "ratio_t_c_t_floor": floor_ratio,
        "T_max": T_max,
        "ratio_T_max_t_c": ratio,
        "u_max": _largest_magnitude(u_applied) if n_applied else None,
        "u_effort": u_effort,
        "chattering": chattering,
    }


#: The first row's columns ``t_floor`` starts from: the run's initial error e(t0).
INITIAL_ERROR_COLUMNS = ("e_d", "e_theta", "e_d_dot", "e_theta_dot")


@dataclass(frozen=True)
class PhysicalLimit:
    """``t_floor`` of a run (s, or None), how it was obtained, and why it is missing.

    ``facts`` is summary.json's ``physical_limit``: the bound and where it came from,
    the rate bound, the programme's step and hold, the initial error and tolerances,
    and (when computed) whether the box can be held for ever from ``t_floor``.
    """

    t_floor: float | None
    facts: dict[str, Any]
    note: str | None = None


class _SignsOfLife:
    """``on_solve`` of :func:`controller.minimum_time.minimum_time`: a status line at most
    every :attr:`every` seconds while the programmes are solved. A small ``floor_step``
    takes minutes after the last step; an isolated run's parent counts each status line
    as activity, so its stall watchdog does not kill the run as hung meanwhile."""

    every = 10.0

    def __init__(self, what: str) -> None:
        self.what, self.start, self.said = what, time.monotonic(), -math.inf
        self.solves = 0

    def __call__(self, N: int) -> None:
        self.solves += 1
        now = time.monotonic()
        if now - self.said >= self.every:
            self.said = now
            status(f"{self.what} ({self.solves} solved, {now - self.start:.0f} s)")


def physical_limit(
    A: Any,
    B: Any,
    e0: Any,
    *,
    h: float,
    options: MetricOptions | None = None,
    u_max: float | None = None,
    rate_max: float | None = None,
) -> PhysicalLimit:
    """``t_floor``: the minimum time any input within the bound needs to settle ``e0`` (see the module docstring).

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The design model's state matrix (1/s).
    B : array_like, shape (4,) or (4, 1)
        Its input column.
    e0 : array_like, shape (4,)
        The initial error ``[e_d, e_theta, e_d_dot, e_theta_dot]`` (SI).
    h : float
        The communication step (s); the programme's step is a whole number of them.
    options : MetricOptions, optional
        Tolerances, ``floor_u_max``, ``floor_step``, ``floor_hold``.
    u_max, rate_max : float, optional
        The hardware actuator's bounds (N, N/s), used unless ``options.floor_u_max`` is set
        (the rate bound is the hardware's in either case).

    Returns
    -------
    PhysicalLimit
        ``t_floor`` None, with the reason in ``note``, when no bound is named or the
        programme has no answer.
    """
    options = options or MetricOptions()
    if options.floor_u_max is not None:
        bound, source = float(options.floor_u_max), "[metrics].floor_u_max"
    elif u_max is not None:
        bound, source = float(u_max), "[hardware.actuator].u_max"
    else:
        return PhysicalLimit(
            None,
            {},
            note="no actuator bound to compute it with: set [hardware.actuator].u_max or [metrics].floor_u_max (N)",
        )
    multiple = max(1, round(options.floor_step / h))
    step = multiple * h
    initial = np.asarray(e0, dtype=float).reshape(-1)
    tolerances = [options.tolerance_e_d, options.tolerance_e_theta, math.inf, math.inf]
    facts: dict[str, Any] = {
        "u_max": bound,
        "u_max_source": source,
        "rate_max": rate_max,
        "step": step,
        "hold": options.floor_hold,
        "initial_error": initial.tolist(),
        "tolerances": tolerances[:2],
        "ignores": "the reference, the disturbances, the actuator fault, the delays and the plant's nonlinearity",
    }
    try:
        answer = cached_minimum_time(
            A,
            B,
            initial,
            u_max=bound,
            tolerances=tolerances,
            step=step,
            rate_max=rate_max,
            hold_time=options.floor_hold,
            on_solve=_SignsOfLife(f"t_floor: solving its linear programmes at a {step * 1e3:g} ms step"),
        )
    except DesignError as exc:
        return PhysicalLimit(None, facts, note=f"the linear programme gave no answer: {exc}")
    facts.update(held=answer.held, horizon=answer.horizon)
    return PhysicalLimit(answer.t_floor, facts)


def metric_notes(
    result: RecordedResult,
    metrics: Mapping[str, Any],
    *,
    options: MetricOptions | None = None,
    report: Mapping[str, Any] | None = None,
    completed: bool = True,
    floor_note: str | None = None,
) -> dict[str, str]:
    """Why each metric of ``metrics`` that is ``None`` could not be computed.

    Parameters
    ----------
    result : structured array or mapping of column name to 1-D array
        The recorded rows (may be empty).
    metrics : mapping
        :func:`compute_metrics`' output for ``result``.
    options : MetricOptions, optional
    report : mapping, optional
        The controller's report (for ``T_max``).
    completed : bool
        Whether the run completed.
    floor_note : str, optional
        Why ``t_floor`` is missing (:attr:`PhysicalLimit.note`).

    Returns
    -------
    dict
        Metric name -> one sentence, only for the metrics that are ``None``, e.g.
        ``"steady window starts at 20 s, after the end of the run (last row at 10 s)"``.
    """
    options = options or MetricOptions()
    n = len(result)  # a failed set-up leaves a result without columns
    time = _column(result, "time") if n else np.empty(0)
    n = time.size
    notes: dict[str, str] = {}
    if n == 0:
        return {
            name: "the run recorded no row (it failed before its first step)"
            for name in METRIC_NAMES
            if metrics.get(name) is None
        }
    t_end = float(time[-1])
    for name in METRIC_NAMES:
        if metrics.get(name) is not None:
            continue
        if name in ("rmse_ss_e_d", "rmse_ss_e_theta"):
            notes[name] = (
                f"steady window starts at {options.steady_start:g} s, after the end of the run "
                f"(last row at {t_end:g} s)"
            )
        elif name == "t_c":
            notes[name] = _not_converged_note(result, options, t_end)
        elif name == "T_max":
            notes[name] = _bound_note(report)
        elif name == "ratio_T_max_t_c":
            t_c = metrics.get("t_c")
            why = (
                "T_max is missing"
                if metrics.get("T_max") is None
                else "t_c is missing (not converged)"
                if t_c is None
                else "t_c = 0 (converged from the start)"
            )
            notes[name] = f"needs T_max and t_c > 0: {why}"
        elif name == "t_floor":
            notes[name] = floor_note or "not computed for this run"
        elif name == "ratio_t_c_t_floor":
            why = (
                "t_floor is missing"
                if metrics.get("t_floor") is None
                else "t_c is missing (not converged)"
                if metrics.get("t_c") is None
                else "t_floor = 0 (the initial error is inside the tolerances already)"
            )
            notes[name] = f"needs t_c and t_floor > 0: {why}"
        elif name in ("u_effort", "chattering", "u_max"):
            applied = max(n - 1, 0) if completed else n
            notes[name] = f"needs at least {1 if name == 'u_max' else 2} applied steps; the run has {applied}"
        else:
            notes[name] = "no row to compute it from"
    return notes


def _not_converged_note(result: RecordedResult, options: MetricOptions, t_end: float) -> str:
    """Why ``t_c`` is missing: the errors of the last row (at ``t_end``) outside their tolerances."""
    e_d, e_theta = abs(float(_column(result, "e_d")[-1])), abs(float(_column(result, "e_theta")[-1]))
    worst = []
    if not e_d <= options.tolerance_e_d:
        worst.append(f"|e_d| = {e_d:.3g} m > {options.tolerance_e_d:g} m")
    if not e_theta <= options.tolerance_e_theta:
        worst.append(f"|e_θ| = {e_theta:.3g} rad > {options.tolerance_e_theta:g} rad")
    return f"not converged: at the last row (t = {t_end:g} s) " + " and ".join(worst or ["an error is NaN"])


def _bound_note(report: Mapping[str, Any] | None) -> str:
    """Why ``T_max`` is missing, from the controller's report."""
    bound = (report or {}).get("fixed_time_bound")
    if not report:
        return "the controller gave no report"
    if isinstance(bound, Mapping) and not bound.get("applicable", True):
        reason = bound.get("reason") or bound.get("note")
        return "the fixed-time bound does not apply to this controller" + (f": {reason}" if reason else "")
    if bound is None and "T_max" not in report:
        return "this controller has no fixed-time bound (Lemma 2 applies to the proposed controller only)"
    return "the controller's fixed-time bound is infinite or undefined (lambda_min(P) <= 0)"
