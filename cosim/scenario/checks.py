"""Checking the values of a scenario's tables: messages that name the file, the key path and the expectation.

:class:`Checker` holds the primitives (a table with its allowed keys, a number with
its bounds, a string with its choices, a boolean, a vector, a matrix) that
:mod:`cosim.scenario.loader` builds every table from; each failure raises
:class:`~cosim.errors.ScenarioError` with the file, the ``[table].key`` path, the
value, what was expected, ``(from --set)`` for an overridden key, and the closest
valid names of a misspelt key (:func:`closest`).
"""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from cosim.errors import ScenarioError
from cosim.scenario.overrides import format_value as _fmt


def closest(word: str, candidates: Iterable[str]) -> str:
    """``"; closest match: x"`` for a misspelt ``word``, or ``""`` when nothing is close."""
    close = difflib.get_close_matches(word, list(candidates), n=3, cutoff=0.6)
    if not close:
        return ""
    return ("; closest match: " if len(close) == 1 else "; closest matches: ") + ", ".join(close)


def type_name(value: Any) -> str:
    """What ``value`` is, for a message: "a number", "a table", ..."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return type(value).__name__


class Checker:
    """Builds error messages that name the file, the key path and the expectation."""

    def __init__(self, source: str | None, overridden: Iterable[tuple[str, ...]]) -> None:
        self.source = source
        self.overridden = {tuple(p) for p in overridden}

    def path_text(self, path: tuple) -> str:
        if not path:
            return "(top level)"
        section = [str(p) for p in path[:1]]
        rest = path[1:]
        # Consecutive table names form the [section.sub] header; the rest is .key / [i].
        while rest and isinstance(rest[0], str) and len(rest) > 1 and not isinstance(rest[1], int):
            section.append(rest[0])
            rest = rest[1:]
        text = "[" + ".".join(section) + "]"
        for part in rest:
            text += f"[{part}]" if isinstance(part, int) else f".{part}"
        return text

    def is_overridden(self, path: tuple) -> bool:
        """Whether ``path`` (or a table holding it) was set by ``--set``."""
        str_path = tuple(p for p in path if isinstance(p, str))
        return any(str_path[: len(o)] == o for o in self.overridden if o)

    def fail(self, path: tuple, message: str, *, value: Any = ...) -> None:
        prefix = f"{self.source}: " if self.source else ""
        where = self.path_text(path)
        if value is not ...:
            where += f" = {_fmt(value)}"
        if self.is_overridden(path):
            where += " (from --set)"
        raise ScenarioError(f"{prefix}{where}: {message}")

    # -- primitives
    def table(self, path: tuple, value: Any, allowed: Iterable[str] | None = None) -> dict:
        if not isinstance(value, Mapping):
            self.fail(path, f"expected a table, got {type_name(value)}", value=value)
        if allowed is not None:
            allowed = tuple(allowed)
            for key in value:
                if key not in allowed:
                    self.fail(
                        (*path, key), "unknown key; expected one of: " + ", ".join(allowed) + closest(key, allowed)
                    )
        return dict(value)

    def number(
        self,
        path: tuple,
        value: Any,
        *,
        gt: float | None = None,
        ge: float | None = None,
        integer: bool = False,
        choices: tuple | None = None,
    ) -> float | int:
        noun = "integer" if integer else "number"
        if choices is not None:
            bound = f" in {{{', '.join(str(c) for c in choices)}}}"
        elif gt is not None:
            bound = f" > {gt:g}"
        elif ge is not None:
            bound = f" >= {ge:g}"
        else:
            bound = ""
        # "a number > 0" for a wrong value, "a finite number > 0" for nan or inf;
        # without a bound, finiteness is the whole requirement: "a finite number".
        finite = f"a finite {noun}{bound}"
        expected = f"{'an' if integer else 'a'} {noun}{bound}" if bound else finite
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, f"expected {expected}, got {type_name(value)}", value=value)
        if integer and not isinstance(value, int):
            self.fail(path, f"expected {expected}", value=value)
        if isinstance(value, int) and value.bit_length() > 1000:  # no float holds it (math.isfinite raises)
            self.fail(path, f"expected {finite}: an integer this large has no floating-point value", value=value)
        if not math.isfinite(value):
            self.fail(path, f"expected {finite}", value=value)
        if (gt is not None and not value > gt) or (ge is not None and not value >= ge):
            self.fail(path, f"expected {expected}", value=value)
        if choices is not None and value not in choices:
            self.fail(path, f"expected {expected}", value=value)
        return int(value) if integer else float(value)

    def string(self, path: tuple, value: Any, *, choices: tuple[str, ...] | None = None) -> str:
        if not isinstance(value, str):
            expected = "one of " + ", ".join(_fmt(c) for c in choices) if choices else "a string"
            self.fail(path, f"expected {expected}, got {type_name(value)}", value=value)
        if choices is not None and value not in choices:
            self.fail(path, "expected one of " + ", ".join(_fmt(c) for c in choices), value=value)
        if choices is None and not value:
            self.fail(path, "expected a non-empty string", value=value)
        return value

    def boolean(self, path: tuple, value: Any) -> bool:
        if not isinstance(value, bool):
            self.fail(path, f"expected a boolean (true or false), got {type_name(value)}", value=value)
        return value

    def vector(self, path: tuple, value: Any, length: int) -> list[float]:
        if not isinstance(value, (list, tuple)) or len(value) != length:
            self.fail(path, f"expected an array of {length} numbers", value=value)
        return [self.number((*path, i), v) for i, v in enumerate(value)]

    def matrix(self, path: tuple, value: Any, rows: int, cols: int) -> list[list[float]]:
        if not isinstance(value, (list, tuple)) or len(value) != rows:
            self.fail(path, f"expected a {rows}x{cols} array of arrays of numbers", value=value)
        out = []
        for i, row in enumerate(value):
            if not isinstance(row, (list, tuple)) or len(row) != cols:
                self.fail(
                    (*path, i), f"expected an array of {cols} numbers (row {i} of a {rows}x{cols} matrix)", value=row
                )
            out.append([self.number((*path, i, j), v) for j, v in enumerate(row)])
        return out


def resolve_path(text: str, base_dir: Path) -> str:
    """A path the scenario names, absolute: ``~`` expanded, relative to ``base_dir`` (the file's folder)."""
    path = Path(os.path.expanduser(text))
    if not path.is_absolute():
        path = base_dir / path
    return str(path.resolve())
