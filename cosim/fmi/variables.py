"""``cosim inspect PATH.fmu``: list the variables of any FMI 2.0 / 3.0 FMU.

For each variable: name, causality, variability, unit, start value and description,
read with :func:`fmpy.read_model_description`. A unit given through a declared type
(``declaredType``, the usual way in FMI 3.0 and allowed in FMI 2.0) is resolved to the
type's unit. Array variables (FMI 3.0) show their dimensions after the name.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.fmi.archive import describe_fmu

__all__ = ["FmuVariable", "FmuSummary", "read_fmu_variables", "format_variable_table"]

_COLUMNS = ("name", "causality", "variability", "unit", "start", "description")


@dataclass(frozen=True)
class FmuVariable:
    """One model variable as listed by ``cosim inspect`` (all fields as display strings)."""

    name: str
    causality: str
    variability: str
    unit: str
    start: str
    description: str


@dataclass(frozen=True)
class FmuSummary:
    """The FMU's identity and its variables in model-description order."""

    path: Path
    model_name: str
    fmi_version: str
    interfaces: tuple[str, ...]
    variables: tuple[FmuVariable, ...]


def _display_unit(variable: Any) -> str:
    unit = getattr(variable, "unit", None)
    declared = getattr(variable, "declaredType", None)
    if not unit and declared is not None:
        unit = getattr(declared, "unit", None)
    return unit or ""


def _display_start(variable: Any) -> str:
    start = getattr(variable, "start", None)
    if start is None:
        return ""
    if isinstance(start, (list, tuple)):
        return " ".join(str(item) for item in start)
    return str(start)


def _display_name(variable: Any) -> str:
    dimensions = getattr(variable, "dimensions", None) or []
    if not dimensions:
        return variable.name
    sizes = []
    for dimension in dimensions:
        start = getattr(dimension, "start", None)
        sizes.append(str(start) if start is not None else "?")
    return f"{variable.name}[{','.join(sizes)}]"


def read_fmu_variables(path: Path | str) -> FmuSummary:
    """Read the variables of the FMU at ``path``.

    Parameters
    ----------
    path : path
        An ``.fmu`` file (FMI 2.0 or 3.0), checked by :mod:`cosim.fmi.archive` first.

    Returns
    -------
    FmuSummary

    Raises
    ------
    cosim.errors.FmuError
        Whatever :func:`cosim.fmi.inspect_fmu` refuses (missing file, not a ZIP or a
        corrupted one, unsafe entries, missing or malformed ``modelDescription.xml``, FMI
        1.0); neither a binary for this platform nor schema validity is required. The
        message names the file.
    """
    # Listing is lenient where running is not: no binary needed, no schema validation
    # (vendor FMUs often carry extra attributes); the file checks still apply.
    info, description = describe_fmu(path, require_binary=False, validate=False)
    interfaces = tuple(
        label
        for label, attribute in (
            ("Co-Simulation", "coSimulation"),
            ("Model Exchange", "modelExchange"),
            ("Scheduled Execution", "scheduledExecution"),
        )
        if getattr(description, attribute, None) is not None
    )
    variables = tuple(
        FmuVariable(
            name=_display_name(v),
            causality=v.causality or "",
            variability=v.variability or "",
            unit=_display_unit(v),
            start=_display_start(v),
            description=v.description or "",
        )
        for v in description.modelVariables
    )
    return FmuSummary(
        path=info.path,
        model_name=description.modelName or "",
        fmi_version=description.fmiVersion or "",
        interfaces=interfaces,
        variables=variables,
    )


def format_variable_table(summary: FmuSummary) -> str:
    """A readable, column-aligned listing: a header line, then one row per variable."""
    header = (
        f"{summary.path}: model {summary.model_name!r}, FMI {summary.fmi_version}, "
        f"{' + '.join(summary.interfaces) or 'no interface'}, {len(summary.variables)} variables"
    )
    rows = [tuple(column.upper() for column in _COLUMNS)]
    rows += [tuple(getattr(v, column) for column in _COLUMNS) for v in summary.variables]
    widths = [max(len(row[i]) for row in rows) for i in range(len(_COLUMNS) - 1)]
    lines = [header, ""]
    for row in rows:
        cells = [cell.ljust(width) for cell, width in zip(row[:-1], widths)]
        lines.append("  ".join(cells + [row[-1]]).rstrip())
    return "\n".join(lines)
