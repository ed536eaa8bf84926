"""Units and descriptions of a result's columns, as metadata.json states them."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from cosim.loop.columns import BASE_COLUMN_INFO, STANDARD_CONTROLLER_COLUMNS
from cosim.loop.hardware import HARDWARE_COLUMN_INFO

__all__ = ["COLUMN_INFO", "FINAL_ROW_NOTE", "MASTER_COLUMN_NAMES", "column_metadata"]

#: Unit and description of every standard column (the loop's own, with the hardware chain's).
COLUMN_INFO: dict[str, tuple[str, str]] = {**BASE_COLUMN_INFO, **HARDWARE_COLUMN_INFO}

#: Columns the master itself records (plant, reference, errors, blocks): a controller's
#: ``signal_info`` cannot redefine them.
MASTER_COLUMN_NAMES: frozenset[str] = frozenset(COLUMN_INFO) - set(STANDARD_CONTROLLER_COLUMNS)

FINAL_ROW_NOTE = (
    "The last row (t = stop) holds the outputs at stop and the controller, fault and "
    "disturbance evaluated there; those inputs are not applied to the plant (the run ends)."
)


def column_metadata(
    columns: Sequence[str], *, signal_info: Mapping[str, Sequence[str]] | None = None
) -> dict[str, dict[str, str]]:
    """Unit and description of each column.

    Parameters
    ----------
    columns : sequence of str
        The recorded columns.
    signal_info : mapping, optional
        The controller's ``signal_info`` (signal name -> ``(unit, description)``, see
        :mod:`controller.base`). It wins for the signals it names, standard ones
        included (the controller knows what its ``s`` is); the master's own columns
        always keep :data:`COLUMN_INFO`. Without it, a standard controller column keeps
        :data:`COLUMN_INFO` and an extra one gets an empty unit and a generic description.

    Raises
    ------
    TypeError
        ``signal_info`` is not a mapping, or an entry is not a pair of strings (the
        message names the signal).
    """
    declared: dict[str, tuple[str, str]] = {}
    if signal_info is not None:
        if not isinstance(signal_info, Mapping):
            raise TypeError(
                f"signal_info must map signal names to (unit, description), got {type(signal_info).__name__}"
            )
        for name, entry in signal_info.items():
            if not isinstance(entry, (tuple, list)) or len(entry) != 2 or not all(isinstance(x, str) for x in entry):
                raise TypeError(f"signal_info[{name!r}] = {entry!r}: expected a pair of strings (unit, description)")
            declared[str(name)] = (entry[0], entry[1])
    out = {}
    for name in columns:
        if name in declared and name not in MASTER_COLUMN_NAMES:
            unit, description = declared[name]
        else:
            unit, description = COLUMN_INFO.get(
                name, ("", f"controller signal {name!r} (its controller declares no unit or description)")
            )
        out[name] = {"unit": unit, "description": description}
    return out
