"""An STL requirement parsed by rtamt's grammar into a tree of tuples, with its signals and windows.

:func:`parse_formula` hands the text to rtamt's STL parser and converts its syntax tree
into ``(kind, *operands)`` tuples (``("compare", "<=", ("abs", ("signal", "e_d")), ("const",
0.02))``), recording each temporal operator's window in seconds and how far it reaches
from the first row; :func:`check_windows` checks those windows against a run's step and
length.

Not supported (refused with a message): bounded ``until`` and ``since``, ``unless``,
``precedes``, strong next / previous, assignments (``out = ...``), and ``iff`` and
``xor``, whose robustness in rtamt (``-|a - b|``, ``|a - b|``) has a sign that
contradicts their truth. rtamt reserves
``s``, ``ms``, ``us``, ``ns`` and ``ps`` as time units, so a signal of that name (the
column ``s``) cannot be named in a formula.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

__all__ = [
    "RESERVED_WORDS",
    "Formula",
    "FormulaError",
    "Node",
    "Window",
    "check_windows",
    "parse_formula",
    "signal_names",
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
