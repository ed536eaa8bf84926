"""``cosim inspect PATH.fmu``: list the variables of any FMI 2.0 / 3.0 FMU.

For each variable: name, type, causality, variability, initial, value reference,
start value, unit, for a continuous state the variable that is its derivative, and
the description, read with :func:`fmpy.read_model_description`. A unit given through
a declared type (``declaredType``, the usual way in FMI 3.0 and allowed in FMI 2.0) is
resolved to the type's unit. Array variables (FMI 3.0) show their dimensions after
the name. :func:`format_variable_table` gives the aligned table a person reads,
:func:`summary_to_dict` the same facts as plain values for ``--json``.

Listing is lenient (:func:`cosim.fmi.describe_fmu` with ``listing=True``): what would
matter only for running the FMU (no binary for this platform, a description that strays
from the schema, unsafe or repeated archive entries, FMI 1.0) is a warning in
:attr:`FmuSummary.warnings`, not an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.fmi.archive import describe_fmu

__all__ = ["FmuSummary", "FmuVariable", "format_variable_table", "read_fmu_variables", "summary_to_dict"]

#: The table's columns: (header, FmuVariable attribute).
_COLUMNS = (
    ("NAME", "name"),
    ("TYPE", "type"),
    ("CAUSALITY", "causality"),
    ("VARIABILITY", "variability"),
    ("INITIAL", "initial"),
    ("VR", "value_reference"),
    ("START", "start"),
    ("UNIT", "unit"),
    ("DERIVATIVE", "derivative"),
    ("DESCRIPTION", "description"),
)
_INTEGER_TYPES = ("Integer", "Enumeration", "Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32", "UInt64")
_FLOAT_TYPES = ("Real", "Float32", "Float64")


@dataclass(frozen=True)
class FmuVariable:
    """One model variable as listed by ``cosim inspect``.

    Attributes
    ----------
    name : str
        The variable's name; an FMI 3.0 array's dimensions follow it (``x[3,2]``).
    type : str
        ``Real``, ``Integer``, ``Boolean``, ``String``, ``Enumeration`` (FMI 2.0) or
        ``Float64``, ``Int32``, ... (FMI 3.0).
    causality, variability, initial : str
        As fmpy reads them ("" where the description leaves one out).
    value_reference : int
    start : str
        The start value as written in the description ("" if none).
    unit : str
        The unit, or the unit of its declared type ("" if none).
    derivative : str
        For a continuous state: the name of the variable that is its derivative.
    derivative_of : str
        For a derivative: the name of its state.
    description : str
    """

    name: str
    type: str
    causality: str
    variability: str
    initial: str
    value_reference: int
    start: str
    unit: str
    derivative: str
    derivative_of: str
    description: str
    #: The start value typed as the variable is (float, int, bool, str, or a list for an array); None if none.
    start_value: Any = None


@dataclass(frozen=True)
class FmuSummary:
    """The FMU's identity and its variables in model-description order.

    ``warnings`` are what would matter for running the FMU but not for listing it
    (each naming the file), for the user to read.
    """

    path: Path
    model_name: str
    fmi_version: str
    interfaces: tuple[str, ...]
    variables: tuple[FmuVariable, ...]
    number_of_states: int = 0
    warnings: tuple[str, ...] = ()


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


def _typed(kind: str, text: str) -> Any:
    """One start value as the type it has; the text itself if it does not read as that type."""
    try:
        if kind in _FLOAT_TYPES:
            value = float(text)
            return value if math.isfinite(value) else text  # JSON has no inf or nan
        if kind in _INTEGER_TYPES:
            return int(text)
    except ValueError:
        return text
    if kind == "Boolean":
        return {"true": True, "false": False, "1": True, "0": False}.get(text.strip().lower(), text)
    return text


def _start_value(variable: Any) -> Any:
    start = getattr(variable, "start", None)
    if start is None:
        return None
    kind = variable.type or ""
    if isinstance(start, (list, tuple)):
        return [_typed(kind, str(item)) for item in start]
    if getattr(variable, "dimensions", None) and kind != "String":
        return [_typed(kind, item) for item in str(start).split()]
    return _typed(kind, str(start))


def _display_name(variable: Any) -> str:
    dimensions = getattr(variable, "dimensions", None) or []
    if not dimensions:
        return variable.name
    sizes = []
    for dimension in dimensions:
        start = getattr(dimension, "start", None)
        sizes.append(str(start) if start is not None else "?")
    return f"{variable.name}[{','.join(sizes)}]"


def _derivatives(description: Any) -> dict[int, str]:
    """``id(state variable)`` -> the name of its derivative, from ModelStructure/Derivatives."""
    found: dict[int, str] = {}
    for unknown in getattr(description, "derivatives", None) or []:
        derivative: Any = getattr(unknown, "variable", None)
        state = getattr(derivative, "derivative", None)
        if derivative is not None and state is not None:
            found[id(state)] = derivative.name
    return found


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
        Only for what stops the listing itself: a missing file, one that is not a
        readable ZIP, no (or an ambiguous) ``modelDescription.xml``, one that is not
        well-formed XML, that fmpy cannot read, or of an unknown FMI version. What
        would refuse a run (no binary for this platform, schema problems, unsafe
        entries, FMI 1.0) is in :attr:`FmuSummary.warnings` instead. The message
        names the file.
    """
    info, description = describe_fmu(path, listing=True)
    interfaces = tuple(
        label
        for label, attribute in (
            ("Co-Simulation", "coSimulation"),
            ("Model Exchange", "modelExchange"),
            ("Scheduled Execution", "scheduledExecution"),
        )
        if getattr(description, attribute, None) is not None
    )
    derivative_of_state = _derivatives(description)
    variables = tuple(
        FmuVariable(
            name=_display_name(v),
            type=v.type or "",
            causality=v.causality or "",
            variability=v.variability or "",
            initial=getattr(v, "initial", None) or "",
            value_reference=int(v.valueReference),
            start=_display_start(v),
            unit=_display_unit(v),
            derivative=derivative_of_state.get(id(v), ""),
            derivative_of=getattr(getattr(v, "derivative", None), "name", None) or "",
            description=v.description or "",
            start_value=_start_value(v),
        )
        for v in description.modelVariables
    )
    return FmuSummary(
        path=info.path,
        model_name=description.modelName or "",
        fmi_version=description.fmiVersion or "",
        interfaces=interfaces,
        variables=variables,
        number_of_states=len(derivative_of_state),
        warnings=info.warnings,
    )


def format_variable_table(summary: FmuSummary) -> str:
    """A readable, column-aligned listing: a header line, then one row per variable."""
    header = (
        f"{summary.path}: model {summary.model_name!r}, FMI {summary.fmi_version}, "
        f"{' + '.join(summary.interfaces) or 'no interface'}, {len(summary.variables)} variables, "
        f"{summary.number_of_states} continuous states"
    )
    rows = [tuple(title for title, _ in _COLUMNS)]
    rows += [tuple(str(getattr(v, attribute)) for _, attribute in _COLUMNS) for v in summary.variables]
    widths = [max(len(row[i]) for row in rows) for i in range(len(_COLUMNS) - 1)]
    lines = [header, ""]
    for row in rows:
        cells = [cell.ljust(width) for cell, width in zip(row[:-1], widths, strict=True)]
        lines.append("  ".join([*cells, row[-1]]).rstrip())
    return "\n".join(lines)


def summary_to_dict(summary: FmuSummary) -> dict[str, Any]:
    """The listing as plain values (``cosim inspect --json``): the FMU's identity, its
    warnings, and one object per variable with typed fields (``value_reference`` an
    integer, ``start`` typed as the variable, ``null`` for what is not declared)."""

    def variable(v: FmuVariable) -> dict[str, Any]:
        return {
            "name": v.name,
            "type": v.type,
            "causality": v.causality or None,
            "variability": v.variability or None,
            "initial": v.initial or None,
            "value_reference": v.value_reference,
            "start": v.start_value,
            "unit": v.unit or None,
            "derivative": v.derivative or None,
            "derivative_of": v.derivative_of or None,
            "description": v.description or None,
        }

    return {
        "path": str(summary.path),
        "model_name": summary.model_name,
        "fmi_version": summary.fmi_version,
        "interfaces": list(summary.interfaces),
        "number_of_states": summary.number_of_states,
        "warnings": list(summary.warnings),
        "variables": [variable(v) for v in summary.variables],
    }
