"""Write a scenario's tables as TOML (the resolved ``scenario.toml`` of a result folder).

The output loads back (:func:`cosim.scenario.load_scenario`) to the same
:class:`~cosim.scenario.Scenario`: floats are written with ``repr`` (exact),
absent values (``None``) are left out (they are the defaults), nested tables become
``[section.sub]`` headers and arrays of tables inline tables.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from cosim.scenario.overrides import _key, format_value


def _drop_none(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _drop_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_drop_none(v) for v in value]
    return value


def _table(lines: list[str], header: str, table: Mapping[str, Any]) -> None:
    plain = {k: v for k, v in table.items() if not (isinstance(v, Mapping) and v and _is_section(k))}
    lines.append(f"[{header}]")
    lines.extend(f"{_key(k)} = {format_value(v)}" for k, v in plain.items())
    lines.append("")
    for key, value in table.items():
        if key not in plain:
            _table(lines, f"{header}.{_key(key)}", value)


def _is_section(key: str) -> bool:
    # Sub-tables written as [section.sub] headers, as in the shipped scenario files;
    # the others (mapping, controller options) stay inline tables.
    return key in ("parameters", "initial_state", "actuator", "sensors")


def scenario_toml(tables: Mapping[str, Any], *, header: str = "") -> str:
    """``tables`` (a :meth:`~cosim.scenario.Scenario.to_dict`) as TOML text.

    ``header`` is written first, each line as a ``#`` comment.
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    if lines:
        lines.append("")
    for section, table in _drop_none(tables).items():
        _table(lines, _key(section), table)
    return "\n".join(lines).rstrip("\n") + "\n"
