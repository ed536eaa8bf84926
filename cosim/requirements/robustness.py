"""A requirement's robustness and verdict on a run's recorded rows.

Semantics: rtamt's discrete-time offline semantics
--------------------------------------------------
The signals are sampled at the communication points ``t_k = t0 + k h``; a time bound
``[a, b]`` (seconds unless a unit is written: ``[2, 60]``, ``[500ms, 2s]``) is the
sample range ``[k + a/h, k + b/h]``, and must be a whole number of steps.

* a predicate ``x <= c`` has robustness ``c - x`` (``x >= c``: ``x - c``; ``x == c``:
  ``-|x - c|``; ``x !== c``: ``|x - c|``), in the unit of ``x``;
* ``not`` negates, ``and`` / ``or`` are the least / largest, ``a implies b`` is
  ``max(-a, b)``;
* ``always[a, b] p`` at sample k is the least value of ``p`` over the samples
  ``k + a/h ... k + b/h`` that exist (a window reaching past the last row sees the rows
  up to it; a window after it holds no sample and gives +inf), ``eventually`` the
  largest (-inf for an empty window); without a bound, over every sample from k on;
* ``historically[a, b]`` and ``once[a, b]`` look back over ``k - b/h ... k - a/h``
  (from the first row on); ``p until q`` is ``max_{j >= k} min(q_j, min_{k <= i < j} p_i)``,
  ``p since q`` its mirror; ``next p`` is ``p`` at k + 1 (+inf at the last row),
  ``prev p`` at k - 1 (+inf at the first); ``rise(p)`` is ``min(-p_(k-1), p_k)``,
  ``fall(p)`` ``min(p_(k-1), -p_k)``.

A requirement's robustness is that value at the first row: > 0 means met with that
margin, < 0 violated by it. Its verdict is the formula's Boolean value on the same rows
(``x <= c`` true when ``x <= c``, ``x < c`` when ``x < c``, ...), which the robustness
decides except at 0 (``abs(u) <= 30`` on an input saturated at exactly 30 N has robustness
0 and is met; ``abs(u) < 30`` is not).

rtamt's own offline interpreter computes a bounded window as a Python ``min`` over each
sample's window: a 60 s run at 1 ms under ``always[2, 60]`` took it 97 s. This module
evaluates the same operators with numpy (van Herk / Gil-Werman running extrema), a few
milliseconds a run; tests/requirements/test_stl.py checks it against rtamt's interpreter,
operator by operator, on random signals.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from cosim.requirements.formula import Formula, Node

__all__ = ["VERDICTS", "Judgement", "evaluate", "robustness_signal"]


#: A requirement's verdict as summary.json and the tables write it: its Boolean value on
#: the run, or None when it was not judged (a run that did not complete).
VERDICTS: dict[bool | None, str] = {True: "met", False: "violated", None: "not judged"}


@dataclass(frozen=True)
class Judgement:
    """A requirement judged on a run: robustness at the first row (None: not computed) and verdict."""

    robustness: float | None
    satisfied: bool | None
    note: str = ""


def _running(x: np.ndarray, width: int, fill: float, op: np.ufunc) -> np.ndarray:
    """``out[j] = op over x[j : j + width]`` (``fill`` past the end), in O(n): van Herk / Gil-Werman."""
    n = x.size
    blocks = -(-(n + width) // width)
    padded = np.full(blocks * width, fill)
    padded[:n] = x
    grid = padded.reshape(blocks, width)
    prefix = op.accumulate(grid, axis=1).ravel()  # from each block's start
    suffix = op.accumulate(grid[:, ::-1], axis=1)[:, ::-1].ravel()  # to each block's end
    j = np.arange(n)
    return op(suffix[j], prefix[j + width - 1])


def _future(x: np.ndarray, lo: int, hi: int | None, fill: float, op: np.ufunc) -> np.ndarray:
    """``out[k] = op over x[k + lo ... k + hi]`` (to the end when ``hi`` is None); ``fill`` if empty."""
    n = x.size
    if hi is None or hi >= n - 1:  # every window reaches the last row: the running extremum to the end
        whole = op.accumulate(x[::-1])[::-1]
        out = np.full(n, fill)
        out[: max(n - lo, 0)] = whole[lo:]
        return out
    window = _running(x, hi - lo + 1, fill, op)
    out = np.full(n, fill)
    out[: max(n - lo, 0)] = window[lo:]
    return out


def _past(x: np.ndarray, lo: int, hi: int | None, fill: float, op: np.ufunc) -> np.ndarray:
    """``out[k] = op over x[k - hi ... k - lo]`` (from the first row when ``hi`` is None)."""
    return _future(x[::-1], lo, hi, fill, op)[::-1]


def _steps(seconds: Fraction, step: float) -> int:
    return round(float(seconds) / step)


class _Evaluator:
    """One formula on one run's rows, quantitative (robustness) or Boolean (+1 true, -1 false)."""

    def __init__(self, columns: Mapping[str, np.ndarray], step: float, n: int, *, boolean: bool) -> None:
        self.columns = columns
        self.step = step
        self.n = n
        self.boolean = boolean

    def __call__(self, node: Node) -> np.ndarray:
        kind = node[0]
        if kind == "signal":
            return np.asarray(self.columns[node[1]], dtype=float)
        if kind == "const":
            return np.asarray(node[1])  # 0-d: numpy broadcasts it (a whole signal only where one is needed)
        if kind == "compare":
            return self.compare(node[1], self(node[2]), self(node[3]))
        if kind in ("always", "eventually", "historically", "once"):
            _, lo, hi, child = node
            values = self.whole(self(child))
            low, high = _steps(lo, self.step), None if hi is None else _steps(hi, self.step)
            least = kind in ("always", "historically")
            op, fill = (np.minimum, math.inf) if least else (np.maximum, -math.inf)
            shift = _future if kind in ("always", "eventually") else _past
            return shift(values, low, high, fill, op)
        if kind in ("until", "since"):
            return self.until(self.whole(self(node[1])), self.whole(self(node[2])), backwards=kind == "since")
        if kind in ("next", "prev", "rise", "fall"):
            return _POINTWISE[kind](self, self.whole(self(node[1])))
        operands = [self(item) for item in node[1:]]
        return _POINTWISE[kind](self, *operands)

    def first_row(self, node: Node) -> float:
        """The value of ``node`` at the first row."""
        values = self(node)
        return float(values if values.ndim == 0 else values[0])

    def whole(self, values: np.ndarray) -> np.ndarray:
        """``values`` as one value per row (a constant's 0-d array spread out)."""
        return values if values.ndim else np.full(self.n, float(values))

    def compare(self, op: str, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        if self.boolean:
            return np.where(_TRUTH[op](left, right), 1.0, -1.0)
        if op in ("<=", "<"):
            return right - left
        if op in (">=", ">"):
            return left - right
        return -np.abs(left - right) if op == "==" else np.abs(left - right)

    def until(self, left: np.ndarray, right: np.ndarray, *, backwards: bool) -> np.ndarray:
        """``out_k = max(q_k, min(p_k, out_(k+1)))`` from the last row back (since: from the first on).

        Each step is the clamp ``x -> max(q_k, min(p_k, x))`` to ``[q_k, max(p_k, q_k)]``, and
        clamps compose into clamps: the compositions from each row to the end are built by
        doubling (log2 n passes of numpy), and ``out_k`` is the composition at ``-inf``.
        """
        p, q = (left[::-1], right[::-1]) if backwards else (left, right)
        lo = np.array(q, dtype=float)
        hi = np.maximum(p, q)
        d = 1
        while d < self.n:
            # row k's composition so far, applied after row k + d's: [c, e] clamped into [a, b]
            new_lo = np.clip(lo[d:], lo[:-d], hi[:-d])
            new_hi = np.clip(hi[d:], lo[:-d], hi[:-d])
            lo[:-d] = new_lo
            hi[:-d] = new_hi
            d *= 2
        return lo[::-1] if backwards else lo


def _shifted(x: np.ndarray, by: int, fill: float) -> np.ndarray:
    out = np.full(x.size, fill)
    if by > 0:
        out[:-by] = x[by:]
    else:
        out[-by:] = x[:by]
    return out


_TRUTH: dict[str, Callable[..., np.ndarray]] = {
    "<=": np.less_equal,
    "<": np.less,
    ">=": np.greater_equal,
    ">": np.greater,
    "==": np.equal,
    "!==": np.not_equal,
}

_POINTWISE: dict[str, Callable[..., np.ndarray]] = {
    "abs": lambda ev, x: np.abs(x),
    "sqrt": lambda ev, x: np.sqrt(x),
    "exp": lambda ev, x: np.exp(x),
    "pow": lambda ev, a, b: np.power(a, b),
    "add": lambda ev, a, b: a + b,
    "sub": lambda ev, a, b: a - b,
    "mul": lambda ev, a, b: a * b,
    "div": lambda ev, a, b: a / b,
    "not": lambda ev, x: -x,
    "and": lambda ev, a, b: np.minimum(a, b),
    "or": lambda ev, a, b: np.maximum(a, b),
    "implies": lambda ev, a, b: np.maximum(-a, b),
    "next": lambda ev, x: _shifted(x, 1, math.inf),
    "prev": lambda ev, x: _shifted(x, -1, math.inf),
    "rise": lambda ev, x: np.minimum(-_shifted(x, -1, -math.inf), x),
    "fall": lambda ev, x: np.minimum(_shifted(x, -1, math.inf), -x),
}


def robustness_signal(formula: Formula, columns: Mapping[str, np.ndarray], step: float) -> np.ndarray:
    """The robustness of ``formula`` at every row (rtamt's offline output, as an array)."""
    n = len(next(iter(columns.values()))) if columns else 0
    evaluator = _Evaluator(columns, step, n, boolean=False)
    return evaluator.whole(evaluator(formula.tree))


def evaluate(formula: Formula, columns: Mapping[str, np.ndarray], step: float) -> Judgement:
    """Judge ``formula`` on a run's rows: robustness and verdict at the first row.

    Parameters
    ----------
    formula : Formula
        :func:`parse_formula`'s result.
    columns : mapping of str to 1-D array
        The recorded signals, one value per communication point (every signal of the
        formula must be there).
    step : float
        The communication step h (s): the time bounds are counted in steps of it.

    Returns
    -------
    Judgement
        ``robustness`` in the unit of the formula's predicates (None, with a ``note``,
        when a signal is NaN or the formula is vacuous on these rows: +-inf), and
        ``satisfied`` (the formula's Boolean value).
    """
    missing = [name for name in formula.signals if name not in columns]
    if missing:
        return Judgement(None, None, f"not recorded: {', '.join(missing)}")
    data = {name: np.ascontiguousarray(columns[name], dtype=float) for name in formula.signals}
    n = len(next(iter(data.values()))) if data else len(next(iter(columns.values()), ()))
    if n == 0:
        return Judgement(None, None, "no row recorded")
    nan = [name for name, values in data.items() if np.isnan(values).any()]
    if nan:
        return Judgement(None, None, f"{', '.join(nan)} is NaN in the run (a controller without such a signal)")
    with np.errstate(all="ignore"):  # sqrt or division of the user's expressions: NaN is reported below
        rho = _Evaluator(data, step, n, boolean=False).first_row(formula.tree)
        truth = _Evaluator(data, step, n, boolean=True).first_row(formula.tree)
    if math.isnan(rho):
        return Judgement(None, None, "the formula's value is NaN on this run (sqrt of a negative number, 0/0?)")
    if math.isinf(rho):
        return Judgement(None, truth > 0, f"vacuous on this run: robustness {rho} (a window holds no sample)")
    return Judgement(rho, truth > 0)
