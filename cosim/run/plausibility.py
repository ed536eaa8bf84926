"""Mapping plausibility: is the mapped FMU the plant the controller was designed for?

Checked before a run, in two independent ways:

1. **Declared units.** Each mapped signal's scale must be the conversion from the FMU
   variable's declared ``unit`` to the signal's SI unit, for the units of
   :data:`KNOWN_UNITS` (``0.001`` on a ``deg`` variable is refused: deg -> rad is
   pi/180). The sign is free (a vendor may count an angle the other way); only
   ``abs(scale)`` is compared, to 1e-6 relative. A unit not in the table, or no unit,
   is not checked. A unit of another quantity (theta mapped onto a ``mm`` variable)
   is refused.
2. **Signs and scales against the design model**, one of two ways:

   * **Linearisation** (an FMU with Model Exchange): the mapped FMU is linearised at
     the initial operating point (the scenario's initial state, u = 0;
     :func:`cosim.fmi.linearize_fmu`, which linearises the output map too when the
     outputs are computed from the states) and compared with the controller's
     design model (A, B). A wrong sign or scale of signal i in the mapping
     (z_i' = s_i z_i) turns the true model into ``A'_ij = s_i A_ij / s_j`` and
     ``B'_i = s_i B_i c`` (c: the input's factor). Every entry both models have
     (above 1e-3 of the largest) gives one equation for ``log|s_i| - log|s_j|`` (or
     ``log|s_i| + log|c|``) and one for the signs; least squares and the sign
     assignment with the most +1 give each signal's factor.
   * **Probe** (a Co-Simulation-only FMU, or one that cannot be linearised through
     its mapping): :func:`cosim.fmi.probe_fmu` runs the FMU from its initial state
     for a few communication steps with a small force pulse in each direction; half
     the difference of the two runs (the free motion and the even-order terms
     cancel) is each output's response, compared with the design model's response
     to the same pulse over the same steps (zero-order hold): the least-squares gain
     of each output, ``k_i = s_i c``, gives its sign and size. The probe lasts
     :func:`probe_plan`'s horizon (half a radian of the design model's fastest mode);
     its force moves the design model by about 0.05 (m, rad, m/s or rad/s) at most.

   Either way, a common factor of all outputs against its inverse on the input
   cannot be seen: the one leaving the fewest signals off is taken (a fully
   mirrored mapping, every signal and the input reversed, is the same physics and
   passes). A signal whose sign is -1, or whose factor is outside [1/2, 2] (a design
   model may differ from the plant, on purpose, by tens of percent: a mapping error
   is a factor of -1, 1000 or 57.3), is named with where the disagreement shows and
   both values.

``[plant] plausibility`` decides what a finding does: ``"refuse"`` (default: exit 2
before anything runs, a :class:`cosim.errors.MappingError` listing every finding; a
check that cannot be made, neither by linearisation nor by the probe, is itself a
refusal, saying why), ``"warn"`` (the run goes ahead; every finding, and a check
that could not be made, is printed on stderr, kept in ``metadata.json`` and shown in
the report) or ``"off"`` (not checked). With ``[design] source = "linearize"`` the
design model is the FMU's own linearisation through the mapping, so signs and scales
agree by construction: only the units are compared.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from cosim.errors import FmuError, MappingError, SimulationError
from cosim.fmi import FmuInfo, describe_fmu, linearize_fmu, probe_fmu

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


#: The probe's horizon, in radians of the design model's fastest mode: short enough that
#: each output's response keeps its first sign, long enough that positions respond too.
PROBE_PHASE = 0.5
#: The largest response (m, rad, m/s or rad/s) the probe's force gives the design model.
PROBE_RESPONSE = 0.05
#: At most this many steps: a tiny communication step shortens the probe instead.
PROBE_MAX_STEPS = 2000


def probe_plan(A_design: npt.ArrayLike, B_design: npt.ArrayLike, step: float) -> tuple[int, float, np.ndarray]:
    """The probe for this design model and step: ``(n_steps, force, response)``.

    ``n_steps`` communication steps of ``step`` s (at least 1, at most
    :data:`PROBE_MAX_STEPS`) cover :data:`PROBE_PHASE` radians of the design model's
    fastest mode (0.1 s when it has none); ``response`` (shape ``(n_steps, 4)``) is the
    design model's response at ``t_1 .. t_n`` to a unit force (1 N) held from t = 0
    (the exact zero-order-hold discretisation, through the matrix exponential), and
    ``force`` (N) the pulse that makes its largest entry :data:`PROBE_RESPONSE`.

    Raises
    ------
    ValueError
        When the design model does not respond to the force at all (B = 0).
    """
    from scipy.linalg import expm

    A = np.asarray(A_design, float).reshape(4, 4)
    B = np.asarray(B_design, float).reshape(4)
    fastest = float(np.max(np.abs(np.linalg.eigvals(A))))
    horizon = PROBE_PHASE / fastest if fastest > 0 else 0.1
    n_steps = int(min(max(math.ceil(horizon / step - 1e-9), 1), PROBE_MAX_STEPS))
    augmented = np.zeros((5, 5))
    augmented[:4, :4], augmented[:4, 4] = A * step, B * step
    discrete = expm(augmented)  # [[Phi, Gamma], [0, 1]]
    phi, gamma = discrete[:4, :4], discrete[:4, 4]
    response = np.empty((n_steps, 4))
    z = np.zeros(4)
    for k in range(n_steps):
        z = phi @ z + gamma
        response[k] = z
    peak = float(np.max(np.abs(response)))
    if not (peak > 0 and math.isfinite(peak)):
        raise ValueError("the design model does not respond to the actuator force u (B = 0): nothing to probe with")
    return n_steps, PROBE_RESPONSE / peak, response


def _common_input_factor(gains: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, int]:
    """Split each output's gain ``k_i = s_i c`` into output factors ``s_i`` and the input's ``c``.

    Returns ``(|s|, |c|, sign(s), sign(c))``: the sign of ``c`` that leaves the most +1
    among the five (ties: +1), the size of ``c`` that leaves the fewest of the five
    outside [1/2, 2] (then the smallest total deviation), as the linearisation does.
    """
    signs = np.sign(gains)
    input_sign = 1 if int(np.sum(signs > 0)) + 1 >= int(np.sum(signs < 0)) else -1
    logs = np.log(np.abs(gains))
    limit = math.log(SCALE_TOLERANCE)

    def cost(g: float) -> tuple[int, float]:
        shifted = np.append(logs - g, g)
        return int(np.sum(np.abs(shifted) > limit + 1e-12)), float(np.sum(np.abs(shifted)))

    g = min([0.0, *logs], key=cost)
    return np.exp(logs - g), math.exp(g), signs * input_sign, input_sign


def probe_findings(
    A_design: npt.ArrayLike, B_design: npt.ArrayLike, runs: npt.ArrayLike, *, force: float, step: float
) -> tuple[list[str], dict[str, Any]]:
    """Each signal whose sign or scale in the probe disagrees with the design model, and the probe's record.

    ``runs`` is :func:`cosim.fmi.probe_fmu`'s answer for ``force`` (N) and ``step`` (s)
    (shape ``(2, n + 1, 4)``; ``n`` as :func:`probe_plan` gives it for the design model).
    """
    runs = np.asarray(runs, dtype=float)
    n_steps = runs.shape[1] - 1
    planned, _, unit_response = probe_plan(A_design, B_design, step)
    if planned != n_steps:
        raise ValueError(f"the probe has {n_steps} steps; the design model's plan has {planned}")
    design = unit_response * force
    fmu = (runs[0, 1:] - runs[1, 1:]) / 2.0  # the response to +force: the free motion cancels
    norm_design = np.linalg.norm(design, axis=0)
    norm_fmu = np.linalg.norm(fmu, axis=0)
    top = float(norm_design.max())  # > 0: probe_plan refuses a design model that does not respond
    horizon = n_steps * step
    where = f"after {horizon:.6g} s of u = {force:.4g} N ({n_steps} steps of {step:g} s)"
    findings: list[str] = []
    gains = np.full(4, np.nan)
    compared = []
    for i in range(4):
        name = STATE_SIGNALS[i]
        # each output against its own design response: a factor of 1000 is a gain of 1000, not noise
        if norm_design[i] > 1e-3 * top:
            gain = float(fmu[:, i] @ design[:, i] / (design[:, i] @ design[:, i]))
            if abs(gain) > 1e-9:
                gains[i] = gain
                compared.append(i)
                continue
            moved = "the design model moves it, the mapped FMU does not"
        elif norm_fmu[i] > 0.05 * top:
            moved = "the mapped FMU moves it, the design model does not"
        else:
            continue  # neither responds within the probe: nothing to compare
        findings.append(
            f"outputs.{name}: {where}, {name} moved by {design[-1, i]:.6g} {SIGNAL_UNITS[name]} in the design model "
            f"and by {fmu[-1, i]:.6g} {SIGNAL_UNITS[name]} in the mapped FMU ({moved}: a different structure, or a "
            "mapping onto the wrong variable)"
        )
    record = {
        "force": force,
        "step": step,
        "steps": n_steps,
        "design_response": design[-1].tolist(),
        "fmu_response": fmu[-1].tolist(),
        "gains": [None if math.isnan(g) else g for g in gains],
    }
    if not compared:
        return findings, record
    sizes, input_size, signs, input_sign = _common_input_factor(gains[compared])
    for position, i in enumerate(compared):
        wrong_sign = signs[position] < 0
        wrong_scale = not (1.0 / SCALE_TOLERANCE <= sizes[position] <= SCALE_TOLERANCE)
        if wrong_sign or wrong_scale:
            what = " and ".join(
                w for w, on in (("sign", wrong_sign), (f"scale (factor {sizes[position]:.4g})", wrong_scale)) if on
            )
            name = STATE_SIGNALS[i]
            findings.append(
                f"outputs.{name}: the mapped FMU's response to a force pulse disagrees with the controller's "
                f"design model in {what}: {where}, {name} moved by {design[-1, i]:.6g} {SIGNAL_UNITS[name]} in "
                f"the design model and by {fmu[-1, i]:.6g} {SIGNAL_UNITS[name]} in the mapped FMU"
            )
    wrong_sign, wrong_scale = input_sign < 0, not (1.0 / SCALE_TOLERANCE <= input_size <= SCALE_TOLERANCE)
    if wrong_sign or wrong_scale:
        i = max(compared, key=lambda k: norm_design[k] / top)
        name = STATE_SIGNALS[i]
        what = " and ".join(
            w for w, on in (("sign", wrong_sign), (f"scale (factor {input_size:.4g})", wrong_scale)) if on
        )
        findings.append(
            f"inputs.u: the mapped FMU's response to a force pulse disagrees with the controller's design model "
            f"in {what}, for every output alike: {where}, {name} moved by {design[-1, i]:.6g} {SIGNAL_UNITS[name]} "
            f"in the design model and by {fmu[-1, i]:.6g} {SIGNAL_UNITS[name]} in the mapped FMU"
        )
    return findings, record


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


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
    step: float = 0.01,
    start_time: float = 0.0,
    interface: Literal["auto", "cs", "me"] = "auto",
) -> dict[str, Any]:
    """Run both checks; return the record for ``metadata.json``.

    The record: ``mode``; ``checked``, what was compared (``"units"``, then
    ``"linearisation"`` or ``"probe"``); ``findings``; ``note``, why signs and scales
    were compared the way they were, or not at all (None when the FMU was
    linearised); ``signs_checked`` (False when neither way could be made); and
    ``fmu_linearisation`` (A, B of the mapped FMU) or ``probe``
    (:func:`probe_findings`' record).

    Parameters
    ----------
    design_is_fmu : bool, keyword-only
        The design model is this FMU's own linearisation (``[design] source =
        "linearize"``), so only the units are compared.
    step, start_time : float, keyword-only
        The run's communication step and start time (s), for the probe.
    interface : {"auto", "cs", "me"}, keyword-only
        The interface the run uses, for the probe.

    Raises
    ------
    MappingError
        In mode ``"refuse"``, when anything disagrees (every finding), or when the signs
        and scales could not be checked at all (why); each time naming how to accept it.
    """
    record: dict[str, Any] = {"mode": mode, "checked": [], "findings": [], "note": None, "signs_checked": False}
    if mode == "off":
        return record
    info, model_description = describe_fmu(fmu_path)
    findings = unit_findings(model_description, mapping)
    record["checked"].append("units")
    if design_is_fmu:
        record["note"] = (
            "The design model is the FMU's own linearisation through the mapping: signs and scales agree by "
            "construction; only the units were compared."
        )
        record["signs_checked"] = True
    else:
        why: list[str] = []  # why the signs and scales were not compared the first way
        findings += _linearisation_findings(record, why, info, fmu_path, mapping, A_design, B_design, operating_point)
        if not record["signs_checked"]:
            findings += _probed_findings(
                record,
                why,
                fmu_path,
                mapping,
                A_design,
                B_design,
                step=step,
                start_time=start_time,
                interface=interface,
            )
    record["findings"] = findings
    _refuse_or_warn(record, mode=mode, source=source, name=Path(fmu_path).name)
    return record


def _linearisation_findings(
    record: dict[str, Any],
    why: list[str],
    info: FmuInfo,
    fmu_path: str | Path,
    mapping: Any,
    A_design: npt.ArrayLike,
    B_design: npt.ArrayLike,
    operating_point: Sequence[float] | None,
) -> list[str]:
    """Compare the design model with the FMU linearised through the mapping (its Model
    Exchange interface); into ``record`` what was compared, into ``why`` why not."""
    if not (info.has_me and info.me_binary):
        why.append("the FMU has no Model Exchange interface" + (" binary for this platform" if info.has_me else ""))
        return []
    try:
        A_fmu, B_fmu = linearize_fmu(fmu_path, mapping, operating_point=operating_point)
    except (MappingError, FmuError, SimulationError) as exc:
        why.append(f"the FMU could not be linearised through the mapping ({_one_line(exc)})")
        return []
    record["checked"].append("linearisation")
    record["fmu_linearisation"] = {"A": A_fmu.tolist(), "B": B_fmu.tolist()}
    record["signs_checked"] = True
    return model_findings(A_design, B_design, A_fmu, B_fmu)


def _probed_findings(
    record: dict[str, Any],
    why: list[str],
    fmu_path: str | Path,
    mapping: Any,
    A_design: npt.ArrayLike,
    B_design: npt.ArrayLike,
    *,
    step: float,
    start_time: float,
    interface: Literal["auto", "cs", "me"],
) -> list[str]:
    """Compare the mapped FMU's response to a force pulse with the design model's; into
    ``record`` what was compared and the note (with ``why`` it was not linearised)."""
    try:
        n_steps, force, _ = probe_plan(A_design, B_design, step)
        runs = probe_fmu(
            fmu_path,
            mapping,
            force=force,
            step=step,
            n_steps=n_steps,
            start_time=start_time,
            interface=interface,
        )
        probed, record["probe"] = probe_findings(A_design, B_design, runs, force=force, step=step)
    except (MappingError, FmuError, SimulationError, ValueError) as exc:
        why.append(f"the probe (a force pulse from the initial state) failed: {_one_line(exc)}")
        record["note"] = (
            "the signs and scales of the mapping were not checked against the design model: "
            + "; ".join(why)
            + "; only the units were compared"
        )
        return []
    record["checked"].append("probe")
    record["signs_checked"] = True
    record["note"] = (
        f"Not linearised ({'; '.join(why)}): the mapped FMU's response to a force pulse was compared "
        "with the design model's instead."
    )
    return probed


def _refuse_or_warn(record: dict[str, Any], *, mode: str, source: str, name: str) -> None:
    """In mode ``"refuse"``, raise :class:`MappingError` on any finding or when the signs
    were not checked; in mode ``"warn"``, say so on stderr."""
    findings = record["findings"]
    accept = '[plant] plausibility = "warn" (or "off")'
    if mode == "refuse" and findings:
        raise MappingError(
            f"{source}: the mapping of {name} is not plausible:\n  - "
            + "\n  - ".join(findings)
            + f"\nfix the mapping, or accept it on purpose with {accept}"
        )
    if mode == "refuse" and not record["signs_checked"]:
        raise MappingError(
            f"{source}: the mapping of {name} could not be checked: {record['note']}; "
            f"a wrong sign would go unnoticed: run it anyway on purpose with {accept}"
        )
    if findings:
        print(
            'warning: the mapping is not plausible ([plant] plausibility = "warn"):\n  - ' + "\n  - ".join(findings),
            file=sys.stderr,
        )
    if not record["signs_checked"]:
        print(
            f'warning: the mapping of {name} was not checked ([plant] plausibility = "warn"): {record["note"]}',
            file=sys.stderr,
        )


def initial_operating_point(initial_state: Mapping[str, float]) -> list[float]:
    """The scenario's initial state as ``[d, theta, d_dot, theta_dot]`` (SI), zeros where not given."""
    return [float(initial_state.get(name, 0.0)) for name in STATE_SIGNALS]
