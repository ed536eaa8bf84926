"""Open-loop input: u(t) from a signal, ignoring the tracking error (a plant's step response).

Scenario form (``[controller] method = "open-loop"``, key ``u``)::

    u = 2.0                                                   # a constant (N)
    u = { step_time = 1.0, before = 0.0, after = 2.0 }        # a step at step_time (s)
    u = { offset = 0.0, terms = [{ amplitude = 1.0, angular_frequency = 2.0,
                                   phase = 0.0, function = "sin" }] }  # as [reference]
    u = { csv = "u.csv", interpolation = "zoh" }              # a table: columns time, u

The master holds u_k = u(t_k) over ``[t_k, t_k + h)`` like any controller output, so a
step at a communication point is applied exactly there; the step's value at
``t = step_time`` is ``after``. A table is evaluated at t_k: ``"zoh"`` takes the row
with the largest time <= t_k, ``"linear"`` interpolates between rows; before the first
row and after the last the end values hold (as FMPy's input tables and Simulink's
From Workspace with "hold" do). The table's ``csv`` path is taken as given (the
scenario runner makes it relative to the scenario file); it is read once, when the
controller is built.

The controller knows nothing of FMI; its only signal is none (``signal_names = ()``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from controller.errors import ControllerConfigError

INTERPOLATIONS = ("zoh", "linear")
_SINUSOID_KEYS = ("amplitude", "angular_frequency", "phase", "function")


def _finite(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ControllerConfigError(f"{where} = {value!r}: expected a finite number")
    return float(value)


@dataclass(frozen=True)
class InputSignal:
    """u(t) (N) of the open-loop controller; build with :func:`parse_input`.

    Attributes
    ----------
    kind : str
        ``"constant"``, ``"step"``, ``"sinusoids"`` or ``"table"``.
    description : dict
        The validated specification (JSON-ready, for the report).
    evaluate : callable
        ``t -> u`` (s -> N).
    """

    kind: str
    description: Mapping[str, Any]
    evaluate: Callable[[float], float]


def _sinusoids(spec: Mapping[str, Any]) -> InputSignal:
    unknown = set(spec) - {"terms", "offset"}
    if unknown:
        raise ControllerConfigError(f"controller option u.{sorted(unknown)[0]}: unknown key; expected terms, offset")
    offset = _finite(spec.get("offset", 0.0), "controller option u.offset")
    terms = spec["terms"]
    if not isinstance(terms, (list, tuple)):
        raise ControllerConfigError(f"controller option u.terms = {terms!r}: expected an array of tables")
    parsed = []
    for i, term in enumerate(terms):
        where = f"controller option u.terms[{i}]"
        if (
            not isinstance(term, Mapping)
            or not {"amplitude", "angular_frequency"} <= set(term)
            or set(term) - set(_SINUSOID_KEYS)
        ):
            raise ControllerConfigError(
                f"{where} = {term!r}: expected a table "
                '{amplitude, angular_frequency, phase = 0, function = "sin" | "cos"}'
            )
        function = term.get("function", "sin")
        if function not in ("sin", "cos"):
            raise ControllerConfigError(f"{where}.function = {function!r}: expected 'sin' or 'cos'")
        parsed.append(
            (
                _finite(term["amplitude"], f"{where}.amplitude"),
                _finite(term["angular_frequency"], f"{where}.angular_frequency"),
                _finite(term.get("phase", 0.0), f"{where}.phase"),
                function,
            )
        )
    funcs = {"sin": math.sin, "cos": math.cos}

    def evaluate(t: float) -> float:
        return offset + sum(a * funcs[f](w * t + p) for a, w, p, f in parsed)

    description = {"offset": offset, "terms": [dict(zip(_SINUSOID_KEYS, term, strict=True)) for term in parsed]}
    return InputSignal("sinusoids", description, evaluate)


def read_input_table(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a CSV table with a header holding ``time`` (s) and ``u`` (N); times strictly increasing.

    Raises
    ------
    ControllerConfigError
        Missing file or column, a non-number, non-increasing times (naming the file and row).
    """
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except OSError as exc:
        raise ControllerConfigError(
            f"controller option u.csv = {str(path)!r}: cannot be read: {exc.strerror or exc}"
        ) from None
    if not rows:
        raise ControllerConfigError(f"{path}: empty; expected a header with columns time and u")
    header = [name.strip() for name in rows[0]]
    if "time" not in header or "u" not in header:
        raise ControllerConfigError(f"{path}: header {header}: expected columns 'time' and 'u'")
    i_t, i_u = header.index("time"), header.index("u")
    times: list[float] = []
    values: list[float] = []
    for line, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        try:
            t, u = float(row[i_t]), float(row[i_u])
        except (ValueError, IndexError):
            raise ControllerConfigError(f"{path}, line {line}: {row}: expected numbers in columns time and u") from None
        if not (math.isfinite(t) and math.isfinite(u)):
            raise ControllerConfigError(f"{path}, line {line}: time = {t!r}, u = {u!r}: expected finite numbers")
        if times and t <= times[-1]:
            raise ControllerConfigError(
                f"{path}, line {line}: time = {t!r}: expected times strictly increasing (previous {times[-1]!r})"
            )
        times.append(t)
        values.append(u)
    if not times:
        raise ControllerConfigError(f"{path}: no data row; expected at least one row time, u")
    return np.array(times), np.array(values)


def _table(spec: Mapping[str, Any]) -> InputSignal:
    unknown = set(spec) - {"csv", "interpolation"}
    if unknown:
        raise ControllerConfigError(
            f"controller option u.{sorted(unknown)[0]}: unknown key; expected csv, interpolation"
        )
    if not isinstance(spec["csv"], str) or not spec["csv"]:
        raise ControllerConfigError(f"controller option u.csv = {spec['csv']!r}: expected the path of a CSV file")
    interpolation = spec.get("interpolation", "zoh")
    if interpolation not in INTERPOLATIONS:
        raise ControllerConfigError(
            f"controller option u.interpolation = {interpolation!r}: expected 'zoh' or 'linear'"
        )
    times, values = read_input_table(spec["csv"])

    if interpolation == "linear":

        def evaluate(t: float) -> float:
            return float(np.interp(t, times, values))
    else:

        def evaluate(t: float) -> float:
            # the last row with time <= t; a small tolerance so that t_k = t0 + k h computed
            # in floating point does not miss a row written at exactly that time
            k = int(np.searchsorted(times, t + 1e-9 * max(1.0, abs(t)), side="right")) - 1
            return float(values[max(k, 0)])

    return InputSignal("table", {"csv": spec["csv"], "interpolation": interpolation, "rows": int(times.size)}, evaluate)


def parse_input(value: Any) -> InputSignal:
    """The u(t) of the ``u`` option (module docstring); ControllerConfigError naming the key otherwise."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        u = _finite(value, "controller option u")
        return InputSignal("constant", {"value": u}, lambda t: u)
    if not isinstance(value, Mapping):
        raise ControllerConfigError(
            f"controller option u = {value!r}: expected a number, {{step_time, before, after}}, "
            "{terms = [...], offset} or {csv, interpolation}"
        )
    if "csv" in value:
        return _table(value)
    if "terms" in value:
        return _sinusoids(value)
    if {"step_time", "before", "after"} <= set(value):
        unknown = set(value) - {"step_time", "before", "after"}
        if unknown:
            raise ControllerConfigError(
                f"controller option u.{sorted(unknown)[0]}: unknown key; expected step_time, before, after"
            )
        t_step = _finite(value["step_time"], "controller option u.step_time")
        before = _finite(value["before"], "controller option u.before")
        after = _finite(value["after"], "controller option u.after")
        return InputSignal(
            "step",
            {"step_time": t_step, "before": before, "after": after},
            lambda t: after if t >= t_step - 1e-9 * max(1.0, abs(t_step)) else before,
        )
    raise ControllerConfigError(
        f"controller option u = {dict(value)!r}: expected {{step_time, before, after}}, {{terms = [...]}} or "
        "{csv, interpolation}"
    )


class OpenLoopController:
    """u_k = u(t_k), whatever the error: the plant driven by a signal (step responses, identification).

    Parameters
    ----------
    signal : InputSignal
        From :func:`parse_input`.
    h : float
        Communication step (s), recorded in the report.
    """

    name = "open-loop"
    signal_names: tuple[str, ...] = ()
    signal_info: ClassVar[dict[str, tuple[str, str]]] = {}

    def __init__(self, signal: InputSignal, *, h: float) -> None:
        self.input = signal
        self.h = float(h)

    def reset(self, e0: np.ndarray, t0: float = 0.0) -> None:
        """Nothing to reset: the input depends on time only."""

    def step(self, t: float, e: np.ndarray, r: float = 0.0) -> float:
        """u(t) (N); ``e`` and ``r`` are ignored."""
        return self.input.evaluate(float(t))

    def input_values(self, times: np.ndarray) -> np.ndarray:
        """u(t) (N) at each of ``times`` (s): what :meth:`step` returns there, the very
        floats, for a compiled loop that reads the input from this array (the input does
        not depend on the error, so it is known on the whole grid before the run)."""
        values = [float(t) for t in np.asarray(times, dtype=float).tolist()]
        kind, spec = self.input.kind, self.input.description
        if kind == "constant":
            return np.full(len(values), float(spec["value"]))
        evaluate = self.input.evaluate
        return np.fromiter((evaluate(t) for t in values), dtype=float, count=len(values))

    def signals(self) -> Sequence[float]:
        """No internal signals."""
        return []

    def report(self) -> dict:
        """The input's kind and specification."""
        return {"method": "open-loop", "input": {"kind": self.input.kind, **dict(self.input.description)}}
