"""The unit of a requirement's robustness, from the units of the signals it names.

A predicate ``x <= c`` has robustness ``c - x``, in the unit of ``x``; arithmetic of
signals carries their units (``e_d * e_d`` is in ``m.m``), and an addition, subtraction or
comparison of two different units is refused.
"""

from __future__ import annotations

from collections.abc import Mapping

from cosim.requirements.formula import Formula, FormulaError, Node

__all__ = ["formula_unit"]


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
