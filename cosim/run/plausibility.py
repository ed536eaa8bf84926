"""Mapping plausibility: is the mapped FMU the plant the controller was designed for?

Checked before a run (issue 14, item 8), in two independent ways:

1. **Declared units.** Each mapped signal's scale must be the conversion from the FMU
   variable's declared ``unit`` to the signal's SI unit, for the units of
   :data:`KNOWN_UNITS` (``0.001`` on a ``deg`` variable is refused: deg -> rad is
   pi/180). The sign is free (a vendor may count an angle the other way); only
   ``abs(scale)`` is compared, to 1e-6 relative. A unit not in the table, or no unit,
   is not checked. A unit of another quantity (theta mapped onto a ``mm`` variable)
   is refused.
2. **Linearisation vs design model.** With a Model Exchange interface, the mapped
   FMU is linearised at the initial operating point (the scenario's initial state,
   u = 0; :func:`cosim.fmi.linearize_fmu`) and compared with the controller's design
   model (A, B). A wrong sign or scale of signal i in the mapping (z_i' = s_i z_i)
   turns the true model into ``A'_ij = s_i A_ij / s_j`` and ``B'_i = s_i B_i c``
   (c: the input's factor). Every entry both models have (above 1e-3 of the largest)
   gives one equation for ``log|s_i| - log|s_j|`` (or ``log|s_i| + log|c|``) and
   one for the signs; least squares and the sign assignment with the most +1 give
   each signal's factor (a common factor of all outputs against its inverse on the
   input cannot be seen: the one leaving the fewest signals off is taken). A signal whose sign
   is -1, or whose factor is outside [1/2, 2] (a design model may differ from the
   plant, on purpose, by tens of percent: a mapping error is a factor of -1, 1000 or
   57.3), is named with the entry where the disagreement shows and both values.
   For a Co-Simulation-only FMU there is no derivative function to linearise
   without stepping it, so this part is skipped, with a note in
   ``metadata.json`` (``plausibility.note``); the unit check still runs.

``[plant] plausibility`` decides what a finding does: ``"refuse"`` (default: exit 2
before anything runs, a :class:`cosim.errors.MappingError` listing every finding),
``"warn"`` (the run goes ahead; the findings are printed on stderr and kept in
``metadata.json``) or ``"off"`` (not checked).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.errors import FmuError, MappingError

if TYPE_CHECKING:
    import numpy.typing as npt

#: The master's signals and their SI units.
SIGNAL_UNITS: dict[str, str] = {
    "d": "m",
    "theta": "rad",
    "d_dot": "m/s",
    "theta_dot": "rad/s",
    "u": "N",
    "F_dist": "N",
    "tau_dist": "N.m",
}
_DEG = math.pi / 180.0
#: Declared unit -> (SI unit, factor): SI value = factor * value in that unit.
KNOWN_UNITS: dict[str, tuple[str, float]] = {
    "m": ("m", 1.0),
    "cm": ("m", 0.01),
    "mm": ("m", 0.001),
    "um": ("m", 1e-6),
    "km": ("m", 1000.0),
    "in": ("m", 0.0254),
    "ft": ("m", 0.3048),
    "rad": ("rad", 1.0),
    "deg": ("rad", _DEG),
    "mrad": ("rad", 0.001),
    "rev": ("rad", 2.0 * math.pi),
    "m/s": ("m/s", 1.0),
    "cm/s": ("m/s", 0.01),
    "mm/s": ("m/s", 0.001),
    "km/h": ("m/s", 1.0 / 3.6),
    "rad/s": ("rad/s", 1.0),
    "deg/s": ("rad/s", _DEG),
    "rpm": ("rad/s", 2.0 * math.pi / 60.0),
    "rev/min": ("rad/s", 2.0 * math.pi / 60.0),
    "N": ("N", 1.0),
    "kN": ("N", 1000.0),
    "mN": ("N", 0.001),
    "N.m": ("N.m", 1.0),
    "N*m": ("N.m", 1.0),
    "Nm": ("N.m", 1.0),
    "N.mm": ("N.m", 0.001),
    "N*mm": ("N.m", 0.001),
    "Nmm": ("N.m", 0.001),
    "kN.m": ("N.m", 1000.0),
    "mN.m": ("N.m", 0.001),
}
STATE_SIGNALS = ("d", "theta", "d_dot", "theta_dot")
MODES = ("refuse", "warn", "off")
#: A signal's factor outside [1/SCALE_TOLERANCE, SCALE_TOLERANCE] is a disagreement.
SCALE_TOLERANCE = 2.0


def _variable_unit(model_description: Any, name: str) -> str | None:
    for variable in model_description.modelVariables:
        if variable.name == name:
            declared = getattr(variable, "declaredType", None)
            return getattr(variable, "unit", None) or (getattr(declared, "unit", None) if declared else None)
    return None


def unit_findings(model_description: Any, mapping: Any) -> list[str]:
    """Each mapped signal whose scale contradicts its FMU variable's declared unit (see the module docstring)."""
    findings = []
    for kind, table in (("inputs", mapping.inputs), ("outputs", mapping.outputs)):
        for signal, sm in table.items():
            unit = _variable_unit(model_description, sm.variable)
            if not unit or unit not in KNOWN_UNITS or signal not in SIGNAL_UNITS:
                continue
            si_unit, factor = KNOWN_UNITS[unit]
            wanted = SIGNAL_UNITS[signal]
            if si_unit != wanted:
                findings.append(
                    f"{kind}.{signal} -> {sm.variable!r}: the FMU declares unit {unit!r} ({si_unit}), "
                    f"but {signal} is in {wanted}"
                )
            elif not math.isclose(abs(sm.scale), factor, rel_tol=1e-6):
                findings.append(
                    f"{kind}.{signal} -> {sm.variable!r}: scale {sm.scale!r} contradicts the FMU's unit "
                    f"{unit!r}: {unit} -> {si_unit} is a scale of {factor!r} (or {-factor!r})"
                )
    return findings


#: An entry compared: ``(i, j, same sign, label, design value, FMU value)`` of signals i and j.
_Entry = tuple[int, int, bool, str, float, float]
#: An entry zero in one model only: ``(label, design value, FMU value, i, j)``.
_Structural = tuple[str, float, float, int, int]


def _signal_factors(
    A_design: np.ndarray, B_design: np.ndarray, A_fmu: np.ndarray, B_fmu: np.ndarray
) -> tuple[list[str], np.ndarray, list[int], list[_Entry], list[_Structural]]:
    """Per-signal factors (4 outputs, then the input) explaining A_fmu, B_fmu from the design model."""
    names = [*STATE_SIGNALS, "u"]
    top = max(np.abs(A_design).max(), np.abs(B_design).max(), 1e-300)
    rows: list[np.ndarray] = []
    rhs: list[float] = []
    signs: list[_Entry] = []
    structural: list[_Structural] = []

    def entry(label: str, design: float, fmu: float, i: int, j: int, plus: bool) -> None:
        # entries below 1e-3 of the largest are coupling terms of the operating point
        # (cos theta, theta_dot^2 sin theta), not structure: compared only when both are there
        small_design, small_fmu = abs(design) <= 1e-3 * top, abs(fmu) <= 1e-3 * top
        if small_design or small_fmu:
            if (small_design and abs(fmu) > 0.05 * top) or (small_fmu and abs(design) > 0.05 * top):
                structural.append((label, design, fmu, i, j))
            return
        row = np.zeros(5)
        row[i] += 1.0
        row[j] += 1.0 if plus else -1.0
        rows.append(row)
        rhs.append(math.log(abs(fmu / design)))
        signs.append((i, j, fmu / design > 0, label, design, fmu))

    for i in range(4):
        for j in range(4):
            entry(f"A[{i},{j}] (d {names[i]}/dt per {names[j]})", A_design[i, j], A_fmu[i, j], i, j, False)
        entry(f"B[{i}] (d {names[i]}/dt per u)", B_design[i], B_fmu[i], i, 4, True)
    logs = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0] if rows else np.zeros(5)
    # The one thing the entries cannot tell: every output scaled by k and the input by
    # 1/k. Take the k that leaves the fewest signals off (then the smallest total
    # deviation): one wrong input scale is one finding, not five.
    shift = np.array([1.0, 1.0, 1.0, 1.0, -1.0])
    limit = math.log(SCALE_TOLERANCE)

    def cost(g: float) -> tuple[int, float]:
        shifted = logs + g * shift
        return int(np.sum(np.abs(shifted) > limit + 1e-12)), float(np.sum(np.abs(shifted)))

    candidates = [0.0, *(-logs[:4]), logs[4]]
    logs = logs + min(candidates, key=cost) * shift
    # signs: a graph of "same" / "opposite" constraints; each connected part takes the assignment with most +1
    sign = [0] * 5
    adjacency: dict[int, list[tuple[int, bool]]] = {k: [] for k in range(5)}
    for i, j, same, *_ in signs:
        adjacency[i].append((j, same))
        adjacency[j].append((i, same))
    for start in range(5):
        if sign[start]:
            continue
        sign[start], part, stack = 1, [start], [start]
        while stack:
            k = stack.pop()
            for other, same in adjacency[k]:
                if not sign[other]:
                    sign[other] = sign[k] if same else -sign[k]
                    part.append(other)
                    stack.append(other)
        if sum(sign[k] for k in part) < 0:
            for k in part:
                sign[k] = -sign[k]
    return names, np.exp(logs), sign, signs, structural


def model_findings(
    A_design: npt.ArrayLike, B_design: npt.ArrayLike, A_fmu: npt.ArrayLike, B_fmu: npt.ArrayLike
) -> list[str]:
    """Each signal whose sign or scale in the mapped FMU disagrees with the design model."""
    A_design, A_fmu = np.asarray(A_design, float).reshape(4, 4), np.asarray(A_fmu, float).reshape(4, 4)
    B_design, B_fmu = np.asarray(B_design, float).reshape(4), np.asarray(B_fmu, float).reshape(4)
    names, factor, sign, entries, structural = _signal_factors(A_design, B_design, A_fmu, B_fmu)
    findings = []
    for k, name in enumerate(names):
        wrong_sign = sign[k] < 0
        wrong_scale = not (1.0 / SCALE_TOLERANCE <= factor[k] <= SCALE_TOLERANCE)
        if not (wrong_sign or wrong_scale):
            continue
        # the entry of this signal that shows it best: the largest relative disagreement
        mine = [e for e in entries if k in (e[0], e[1])]
        label, design, fmu = max(mine, key=lambda e: abs(e[5] / e[4] - 1.0))[3:] if mine else ("?", math.nan, math.nan)
        what = " and ".join(
            w for w, on in (("sign", wrong_sign), (f"scale (factor {factor[k]:.4g})", wrong_scale)) if on
        )
        side = "inputs" if name == "u" else "outputs"
        findings.append(
            f"{side}.{name}: the mapped FMU's linearisation disagrees with the controller's design model "
            f"in {what}: {label} is {design:.6g} in the design model and {fmu:.6g} in the mapped FMU"
        )
    for label, design, fmu, _i, _j in structural:
        findings.append(
            f"{label} is {design:.6g} in the design model and {fmu:.6g} in the mapped FMU "
            "(one of them zero: a different structure, or a mapping onto the wrong variable)"
        )
    return findings


def check_plausibility(
    fmu_path: str | Path,
    mapping: Any,
    A_design: npt.ArrayLike,
    B_design: npt.ArrayLike,
    *,
    mode: str = "refuse",
    operating_point: Sequence[float] | None = None,
    source: str = "scenario",
    design_is_fmu: bool = False,
) -> dict[str, Any]:
    """Run both checks; return the record for ``metadata.json`` (``mode``, ``checked``, ``findings``, ``note``).

    ``design_is_fmu``: the design model is this FMU's own linearisation
    (``[design] source = "linearize"``), so only the units are compared.

    Raises
    ------
    MappingError
        In mode ``"refuse"``, when anything disagrees: every finding, and how to accept it.
    """
    from cosim.fmi import linearize_fmu
    from cosim.fmi.archive import describe_fmu

    record: dict[str, Any] = {"mode": mode, "checked": [], "findings": [], "note": None}
    if mode == "off":
        return record
    info, model_description = describe_fmu(fmu_path)
    findings = unit_findings(model_description, mapping)
    record["checked"].append("units")
    if design_is_fmu:
        record["note"] = "the design model is the FMU's own linearisation: only the units were compared"
    elif not (info.has_me and info.me_binary):
        record["note"] = (
            "the FMU has no Model Exchange interface: its linearisation was not compared with the "
            "design model (only the units were)"
        )
    else:
        try:
            A_fmu, B_fmu = linearize_fmu(fmu_path, mapping, operating_point=operating_point)
        except (MappingError, FmuError) as exc:  # not four states to match: nothing to compare, not wrong
            record["note"] = (
                f"the FMU could not be linearised through the mapping ({exc}); only the units were compared"
            )
        else:
            findings += model_findings(A_design, B_design, A_fmu, B_fmu)
            record["checked"].append("linearisation")
            record["fmu_linearisation"] = {"A": A_fmu.tolist(), "B": B_fmu.tolist()}
    record["findings"] = findings
    if findings and mode == "refuse":
        raise MappingError(
            f"{source}: the mapping of {Path(fmu_path).name} is not plausible:\n  - "
            + "\n  - ".join(findings)
            + '\nfix the mapping, or accept it on purpose with [plant] plausibility = "warn" (or "off")'
        )
    if findings:
        print(
            'warning: the mapping is not plausible ([plant] plausibility = "warn"):\n  - ' + "\n  - ".join(findings),
            file=sys.stderr,
        )
    return record


def initial_operating_point(initial_state: Mapping[str, float]) -> list[float]:
    """The scenario's initial state as ``[d, theta, d_dot, theta_dot]`` (SI), zeros where not given."""
    return [float(initial_state.get(name, 0.0)) for name in STATE_SIGNALS]
