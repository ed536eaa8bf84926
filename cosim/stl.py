"""Requirements in signal temporal logic: parsed by rtamt, judged on a run's recorded rows.

A requirement is an STL formula over the recorded signals (the columns of
timeseries.csv), e.g. ``always[2, 60] (abs(e_d) <= 0.02 and abs(e_theta) <= 0.02)``.
:func:`parse_formula` reads it with rtamt's STL parser (``rtamt``: its grammar, its
operators, its precedence) into a small tree of this module; :func:`evaluate` gives its
robustness and its verdict on the rows.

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
milliseconds a run; tests/test_stl.py checks it against rtamt's interpreter, operator by
operator, on random signals.

Not supported (refused with a message): bounded ``until`` and ``since``, ``unless``,
``precedes``, strong next / previous, assignments (``out = ...``), and ``iff`` and
``xor``, whose robustness in rtamt (``-|a - b|``, ``|a - b|``) has a sign that
contradicts their truth. rtamt reserves
``s``, ``ms``, ``us``, ``ns`` and ``ps`` as time units, so a signal of that name (the
column ``s``) cannot be named in a formula.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

__all__ = [
    "Formula",
    "FormulaError",
    "VERDICTS",
    "Judgement",
    "Window",
    "evaluate",
    "formula_unit",
    "parse_formula",
]

#: A node of a parsed formula: ``(kind, *operands)`` (see :func:`parse_formula`).
Node = tuple[Any, ...]

#: Words of rtamt's grammar that cannot name a signal.
RESERVED_WORDS = frozenset(
    "s ms us ns ps topic import input output internal const real float long complex int bool assertion "
    "specification from xor rise fall abs sqrt exp pow not and or implies iff always eventually until unless "
    "historically once since next prev precedes true false G F H O U S X".split()
)
#: The time units of rtamt's bounds, in seconds.
_UNIT_SECONDS = {
    "": Fraction(1),
    "s": Fraction(1),
    "ms": Fraction(1, 1000),
    "us": Fraction(1, 10**6),
    "ns": Fraction(1, 10**9),
}
# rtamt's StlComparisonOperator values (its parser builds == with an enum of other names, same values)
_COMPARISONS = {0: "<", 1: "<=", 2: "==", 3: "!==", 4: ">", 5: ">="}
_BINARY = {
    "Addition": "add",
    "Subtraction": "sub",
    "Multiplication": "mul",
    "Division": "div",
    "Pow": "pow",
    "Conjunction": "and",
    "Disjunction": "or",
    "Implies": "implies",
    "Until": "until",
    "Since": "since",
}
_UNARY = {
    "Abs": "abs",
    "Sqrt": "sqrt",
    "Exp": "exp",
    "Neg": "not",
    "Next": "next",
    "Previous": "prev",
    "Rise": "rise",
    "Fall": "fall",
}
_TEMPORAL = {
    "Always": "always",
    "Eventually": "eventually",
    "Historically": "historically",
    "Once": "once",
    "TimedAlways": "always",
    "TimedEventually": "eventually",
    "TimedHistorically": "historically",
    "TimedOnce": "once",
}
_UNSUPPORTED = {
    "TimedUntil": "a bounded until (p until[a, b] q) is not supported; write it with always and eventually",
    "TimedSince": "a bounded since (p since[a, b] q) is not supported; write it with historically and once",
    "TimedPrecedes": "precedes is not supported",
    "StrongNext": "strong next is not supported; next is",
    "StrongPrevious": "strong previous is not supported; prev is",
    # rtamt's robustness of a iff b is -|a - b|, never > 0 even when both hold (and xor's
    # |a - b| is never < 0): a margin whose sign would contradict the verdict
    "Iff": "iff is not supported (its robustness -|a - b| is never > 0); write (a implies b) and (b implies a)",
    "Xor": "xor is not supported (its robustness |a - b| is never < 0); write (a and not b) or (b and not a)",
}
# an identifier as rtamt's lexer reads one (letters, digits, _, and the . / of ROS topics)
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_./]*")
# a lone '=' (an assignment), not part of <=, >=, == or !==
_ASSIGNMENT = re.compile(r"(?<![<>=!])=(?!=)")


class FormulaError(ValueError):
    """A formula that does not parse, uses an operator that is not supported, or mixes units.

    The message says what is wrong in the formula's own terms; the caller names the file
    and the key.
    """


@dataclass(frozen=True)
class Window:
    """A time bound of a temporal operator: ``[lo, hi]`` in seconds (``hi`` None: unbounded)."""

    operator: str
    lo: Fraction
    hi: Fraction | None
    #: The largest time, from the first row, at which the window may end (nested
    #: future windows add up); None when an unbounded operator encloses it or it is unbounded.
    reach: Fraction | None
    #: The earliest time at which its window starts when the formula is judged at the first row.
    start: Fraction

    @property
    def text(self) -> str:
        return (
            self.operator if self.hi is None else f"{self.operator}[{_seconds_text(self.lo)}, {_seconds_text(self.hi)}]"
        )


@dataclass(frozen=True)
class Formula:
    """A parsed requirement: its text, its tree (``(kind, *operands)`` tuples), its signals and windows."""

    text: str
    tree: Node
    signals: tuple[str, ...]
    windows: tuple[Window, ...]


def _seconds_text(value: Fraction) -> str:
    return f"{float(value):g} s"


def _declared_names(text: str) -> list[str]:
    """Every identifier of ``text`` outside its ``[...]`` bounds: rtamt must have each declared."""
    outside = re.sub(r"\[[^\]]*\]", " ", text)
    return sorted({name for name in _IDENTIFIER.findall(outside) if name not in RESERVED_WORDS})


def _rtamt_message(exc: BaseException) -> str:
    text = str(exc).strip()
    text = text.removeprefix("RTAMT Exception:").strip()
    if "full context" in text:  # rtamt's parser reports an ambiguity as an error
        return "ambiguous to rtamt's parser (e.g. 'x - -3': write 'x + 3'; a minus sign goes on numbers only)"
    # ANTLR's list of the tokens it expected names half of them <INVALID>: the position says enough
    return re.sub(r"\s*expecting \{.*\}\s*$", "", text)


@functools.lru_cache(maxsize=256)
def parse_formula(text: str) -> Formula:
    """Parse ``text`` with rtamt's STL grammar (cached per process: a parse takes rtamt ~70 ms).

    Raises
    ------
    FormulaError
        The text does not parse (rtamt's message, position included), is an assignment,
        names a reserved word as a signal, or uses an operator that is not supported.
    """
    import logging
    import warnings

    with warnings.catch_warnings():  # antlr4's runtime imports typing.io (deprecated in 3.11)
        warnings.simplefilter("ignore", DeprecationWarning)
        import rtamt

    if not text.strip():
        raise FormulaError("empty formula")
    if _ASSIGNMENT.search(text):
        raise FormulaError("'=' assigns in rtamt's language; compare with <=, <, >=, >, == or !==")
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for name in _declared_names(text):
        spec.declare_var(name, "float")
    spec.spec = text
    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)  # rtamt logs a warning per undeclared name through the root logger
    try:
        spec.parse()
    except Exception as exc:  # rtamt raises RTAMTException, and KeyError/AttributeError on odd names
        reserved = sorted(set(re.findall(r"\b(s|ms|us|ns|ps)\b", re.sub(r"\[[^\]]*\]", " ", text))))
        hint = (
            f"; {', '.join(reserved)} {'is a time unit' if len(reserved) == 1 else 'are time units'} in rtamt's "
            "syntax and cannot name a signal"
            if reserved
            else ""
        )
        raise FormulaError(f"does not parse: {_rtamt_message(exc)}{hint}") from None
    finally:
        root.setLevel(level)
    if len(spec.ast.specs) != 1:
        raise FormulaError("expected one formula")
    windows: list[Window] = []
    tree = _convert(spec.ast.specs[0], windows, reach=Fraction(0), start=Fraction(0))
    signals = tuple(sorted(_signals(tree)))
    return Formula(text=text, tree=tree, signals=signals, windows=tuple(windows))


def _bound_seconds(value: Any, unit: str) -> Fraction:
    if unit not in _UNIT_SECONDS:
        raise FormulaError(f"time unit {unit!r} is not supported; use s, ms, us or ns")
    return Fraction(value) * _UNIT_SECONDS[unit]


def _convert(node: Any, windows: list[Window], *, reach: Fraction | None, start: Fraction) -> Node:
    """rtamt's node as a tuple tree; records each window with how far it reaches from the first row."""
    kind = type(node).__name__
    children = list(getattr(node, "children", ()))
    if kind in _UNSUPPORTED:
        raise FormulaError(_UNSUPPORTED[kind])
    if kind == "Variable":
        if node.field:
            raise FormulaError(f"{node.var}.{node.field}: signals have no fields")
        return ("signal", str(node.var))
    if kind == "Constant":
        return ("const", float(node.val))
    if kind == "Predicate":
        op = _COMPARISONS[node.operator.value]
        return (
            "compare",
            op,
            _convert(children[0], windows, reach=reach, start=start),
            _convert(children[1], windows, reach=reach, start=start),
        )
    if kind in _TEMPORAL:
        name = _TEMPORAL[kind]
        future = name in ("always", "eventually")
        if kind.startswith("Timed"):
            lo = _bound_seconds(node.begin, node.begin_unit or node.end_unit)
            hi: Fraction | None = _bound_seconds(node.end, node.end_unit or node.begin_unit)
        else:
            lo, hi = Fraction(0), None
        own_reach = None if (reach is None or hi is None) else reach + hi if future else reach
        windows.append(Window(name, lo, hi, own_reach, start + lo if future else start))
        child = _convert(children[0], windows, reach=own_reach, start=start + lo if future else start)
        return (name, lo, hi, child)
    if kind in _UNARY:
        return (_UNARY[kind], _convert(children[0], windows, reach=reach, start=start))
    if kind in _BINARY:
        return (
            _BINARY[kind],
            _convert(children[0], windows, reach=reach, start=start),
            _convert(children[1], windows, reach=reach, start=start),
        )
    raise FormulaError(f"the operator {kind} is not supported")


def _signals(node: Node) -> set[str]:
    if node[0] == "signal":
        return {node[1]}
    out: set[str] = set()
    for item in node[1:]:
        if isinstance(item, tuple):
            out |= _signals(item)
    return out


# --------------------------------------------------------------------------- units


def formula_unit(formula: Formula, units: Mapping[str, str]) -> str:
    """The unit of ``formula``'s robustness: its predicates' unit (``"m, rad"`` when they differ).

    ``units`` maps each signal to its unit (``""``: none declared, taken like a number).

    Raises
    ------
    FormulaError
        An addition, subtraction or comparison of two different units (``e_d <= e_theta``:
        m against rad), or ``exp`` of a quantity with a unit.
    """
    found: list[str] = []

    def arithmetic(node: Node) -> str | None:
        kind = node[0]
        if kind == "signal":
            return units.get(node[1]) or None
        if kind == "const":
            return None
        if kind == "abs":
            return arithmetic(node[1])
        if kind == "sqrt":
            inner = arithmetic(node[1])
            return None if inner is None else f"sqrt({inner})"
        if kind == "exp":
            inner = arithmetic(node[1])
            if inner not in (None, "1"):
                raise FormulaError(f"exp of a quantity in {inner}: its argument must have no unit")
            return None
        if kind == "pow":
            base, exponent = arithmetic(node[1]), node[2]
            if base is None:
                return None
            if exponent[0] != "const":
                raise FormulaError(f"pow of a quantity in {base} needs a number as its exponent")
            return f"{base}^{exponent[1]:g}"
        if kind in ("add", "sub"):
            return _same_unit(arithmetic(node[1]), arithmetic(node[2]), "+" if kind == "add" else "-")
        if kind in ("mul", "div"):
            left, right = arithmetic(node[1]), arithmetic(node[2])
            if left is None or right is None:
                return left if right is None else right if kind == "mul" else f"1/{right}"
            return f"{left}.{right}" if kind == "mul" else f"{left}/{right}"
        raise FormulaError(f"a {kind} operator where a number is expected")

    def logic(node: Node) -> None:
        kind = node[0]
        if kind == "compare":
            unit = _same_unit(arithmetic(node[2]), arithmetic(node[3]), node[1])
            if unit is not None and unit not in found:
                found.append(unit)
            return
        if kind in ("signal", "const", "abs", "sqrt", "exp", "pow", "add", "sub", "mul", "div"):
            raise FormulaError("a number where a condition is expected (compare it: x <= 1)")
        for item in node[1:]:
            if isinstance(item, tuple):
                logic(item)

    logic(formula.tree)
    return ", ".join(found)


def _same_unit(left: str | None, right: str | None, op: str) -> str | None:
    if left is not None and right is not None and left != right:
        raise FormulaError(f"'{op}' between a quantity in {left} and one in {right}: the units must agree")
    return left if left is not None else right


# --------------------------------------------------------------------------- evaluation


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


def check_windows(formula: Formula, step: float, duration: float) -> list[str]:
    """What is wrong with ``formula``'s time bounds for a run of ``duration`` s at step ``step``.

    Each bound must be >= 0, lower <= upper, a whole number of steps (to 1e-9
    relative), and a window judged from the first row must end within the run (nested
    future windows add up) and start before its end.
    """
    problems: list[str] = []

    def whole(value: Fraction) -> bool:
        steps = float(value) / step
        return abs(steps - round(steps)) <= 1e-9 * max(1.0, abs(steps))

    for window in formula.windows:
        if window.hi is None:
            continue
        where = window.text
        if window.lo < 0 or window.hi < 0:
            problems.append(f"{where}: a bound is negative; expected 0 <= a <= b")
        elif window.lo > window.hi:
            problems.append(f"{where}: the lower bound exceeds the upper; expected a <= b")
        elif not (whole(window.lo) and whole(window.hi)):
            problems.append(f"{where}: the bounds must be whole numbers of the step h = {step:g} s")
        elif window.reach is not None and float(window.reach) > duration * (1 + 1e-9):
            problems.append(
                f"{where}: judged from the first row its window ends at {float(window.reach):g} s, after the "
                f"run's end at {duration:g} s (stop - start)"
            )
        elif float(window.start) > duration * (1 + 1e-9):
            problems.append(f"{where}: its window starts at {float(window.start):g} s, after the run's end")
    return problems


def signal_names(formulas: Sequence[Formula]) -> tuple[str, ...]:
    """Every signal the formulas name, sorted."""
    return tuple(sorted({name for formula in formulas for name in formula.signals}))
