"""The mapping data model: master signals onto FMU variables, and its resolution.

:class:`SignalMap` binds one master signal to one FMU variable with an affine unit
conversion, ``SI = scale * fmu_value + offset``; :meth:`SignalMap.parse` is the one
parser of a signal value written by a user (``"name"`` or
``{variable, scale, offset}``), used by mapping files and scenarios alike.
:class:`PlantMapping` holds the inputs, outputs, parameters and, for an FMU that
takes its initial state from parameters, the initial-state parameters;
:func:`resolve_mapping` checks it against one model description and looks the value
references up once.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import InitVar, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from cosim.errors import MappingError
from cosim.plant import MASTER_INPUTS, MASTER_OUTPUTS

__all__ = ["PlantMapping", "ResolvedMapping", "SignalMap", "resolve_mapping"]

_REAL_TYPES = ("Real", "Float64")
#: The tables of a mapping file.
_TABLES = ("inputs", "outputs", "parameters", "initial_state")
_PARAMETER_TYPES = ("Real", "Float64", "Boolean", "Integer", "Int32", "Int64")
#: The values each FMI integer type holds (FMI 2 ``Integer`` is a C int, 32 bits): a
#: value outside would wrap on its way through ctypes (4294967300 arrives as 4).
INTEGER_TYPE_RANGES: dict[str, tuple[int, int]] = {
    "Integer": (-(2**31), 2**31 - 1),
    **{f"Int{bits}": (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) for bits in (8, 16, 32, 64)},
    **{f"UInt{bits}": (0, 2**bits - 1) for bits in (8, 16, 32, 64)},
}


def _finite_number(value: Any) -> bool:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer beyond any float (TOML integers are unbounded in tomllib)
        return False


@dataclass(frozen=True)
class SignalMap:
    """One master signal bound to one FMU variable with an affine unit conversion.

    Parameters
    ----------
    variable : str
        Name of the FMU variable.
    scale : float
        ``SI = scale * fmu_value + offset``: e.g. 0.001 for an FMU position in mm,
        ``pi/180`` for degrees; negative for a sign flip. Zero or non-finite is rejected.
    offset : float
        Offset (SI units) of the same relation; finite.

    Raises
    ------
    cosim.errors.MappingError
        On an empty name, a zero or non-finite scale, a non-finite offset.
    """

    variable: str
    scale: float = 1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.variable, str) or not self.variable.strip():
            raise MappingError(f"SignalMap: variable must be a non-empty string, got {self.variable!r}")
        if not _finite_number(self.scale) or self.scale == 0:
            raise MappingError(
                f"SignalMap for {self.variable!r}: scale must be a finite non-zero number, got {self.scale!r}"
            )
        if not _finite_number(self.offset):
            raise MappingError(f"SignalMap for {self.variable!r}: offset must be a finite number, got {self.offset!r}")
        object.__setattr__(self, "scale", float(self.scale))
        object.__setattr__(self, "offset", float(self.offset))

    def to_si(self, fmu_value: float) -> float:
        """FMU units -> SI: ``scale * fmu_value + offset``."""
        return self.scale * fmu_value + self.offset

    def from_si(self, si_value: float) -> float:
        """SI -> FMU units: ``(si_value - offset) / scale``."""
        return (si_value - self.offset) / self.scale

    @classmethod
    def parse(cls, value: Any, *, where: str, source: str) -> SignalMap:
        """Build a signal from what a user wrote: ``"name"`` or ``{variable, scale, offset}``.

        Parameters
        ----------
        value : str or Mapping
            A plain FMU variable name (scale 1, offset 0), or a table with the
            required ``variable`` (str) and the optional ``scale`` (finite, non-zero;
            default 1) and ``offset`` (finite, SI; default 0).
        where : str, keyword-only
            The key path of the value (e.g. ``"outputs.theta"``), quoted in messages.
        source : str, keyword-only
            Where the value came from (a file name), quoted in messages.

        Raises
        ------
        cosim.errors.MappingError
            Naming the source, the key path and the value: a value that is neither a
            string nor a table, an unknown key, a missing or non-string ``variable``,
            a non-finite ``scale``/``offset`` or a zero ``scale``.
        """
        if isinstance(value, str):
            if not value.strip():
                raise MappingError(f"{source}: {where} must name an FMU variable, got {value!r}")
            return cls(value)
        if not isinstance(value, Mapping):
            raise MappingError(
                f"{source}: {where} must be a variable name or a table with variable, scale, offset; got {value!r}"
            )
        unknown = [k for k in value if k not in ("variable", "scale", "offset")]
        if unknown:
            raise MappingError(
                f"{source}: unknown key(s) {', '.join(f'{where}.{k}' for k in unknown)}; "
                "expected variable, scale, offset"
            )
        if "variable" not in value or not isinstance(value["variable"], str) or not value["variable"].strip():
            raise MappingError(
                f"{source}: {where}.variable must be given as a non-empty string, got {value.get('variable')!r}"
            )
        for key in ("scale", "offset"):
            if key in value and not _finite_number(value[key]):
                raise MappingError(f"{source}: {where}.{key} must be a finite number, got {value[key]!r}")
        if value.get("scale", 1.0) == 0:
            raise MappingError(f"{source}: {where}.scale must be non-zero")
        return cls(value["variable"], float(value.get("scale", 1.0)), float(value.get("offset", 0.0)))


def _check_parameter_value(name: str, value: Any, where: str) -> float | int | bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float) and math.isfinite(value):
        return value
    raise MappingError(f"{where}: parameter {name!r} must be a finite number or a boolean, got {value!r}")


@dataclass(frozen=True)
class PlantMapping:
    """How the master's signals map onto an FMU's variables.

    Parameters
    ----------
    inputs : Mapping[str, SignalMap]
        Keys from :data:`cosim.plant.MASTER_INPUTS`; ``"u"`` (actuator force, N) is
        required, the disturbances ``"F_dist"`` (N) and ``"tau_dist"`` (N.m) optional.
    outputs : Mapping[str, SignalMap]
        All four of :data:`cosim.plant.MASTER_OUTPUTS` (m, rad, m/s, rad/s).
    parameters : Mapping[str, float | int | bool]
        FMU parameters and start values set before initialisation, in the FMU's own
        units and names. A scenario's ``[plant.initial_state]`` lands here, converted
        (:meth:`cosim.scenario.PlantSettings.start_values`).
    parameter_sources : Mapping[str, str]
        Optional: parameter name -> where the user set it (e.g.
        ``"[plant.initial_state].theta = 0.3 (...)"``), quoted in resolution errors
        instead of ``parameters.<name>``; provenance only, not in :meth:`to_dict`.
    initial_state : Mapping[str, SignalMap], keyword-only
        Optional, keys from :data:`cosim.plant.MASTER_OUTPUTS`: for an FMU that takes
        its initial state from parameters (``s_start``, ``phi_start``, ...), the
        parameter (or input) that sets each state, with the conversion
        ``SI = scale * fmu_value + offset`` as for the outputs. A state not named here
        is set as the start value of its state output (``initial="exact"``).

    Raises
    ------
    cosim.errors.MappingError
        On an unknown or missing signal key or a bad parameter value.
    """

    inputs: Mapping[str, SignalMap]
    outputs: Mapping[str, SignalMap]
    parameters: Mapping[str, float | int | bool] = field(default_factory=dict)
    parameter_sources: Mapping[str, str] = field(default_factory=dict, compare=False)
    initial_state: Mapping[str, SignalMap] = field(default_factory=dict, kw_only=True)
    #: Where the mapping came from (a file name), quoted in its error messages; not stored.
    source: InitVar[str] = "PlantMapping"

    def __post_init__(self, source: str) -> None:
        for group, allowed, required in (
            ("inputs", MASTER_INPUTS, ("u",)),
            ("outputs", MASTER_OUTPUTS, MASTER_OUTPUTS),
            ("initial_state", MASTER_OUTPUTS, ()),
        ):
            table = getattr(self, group)
            if not isinstance(table, Mapping):
                raise MappingError(f"{source}: {group} must be a mapping, got {type(table).__name__}")
            for key, value in table.items():
                if key not in allowed:
                    raise MappingError(
                        f"{source}: unknown key {f'{group}.{key}'!r}; expected one of {', '.join(allowed)}"
                    )
                if not isinstance(value, SignalMap):
                    raise MappingError(f"{source}: {group}.{key} must be a SignalMap, got {value!r}")
            missing = [k for k in required if k not in table]
            if missing:
                raise MappingError(f"{source}: {group} is missing required key(s) {', '.join(missing)}")
        if not isinstance(self.parameters, Mapping):
            raise MappingError(f"{source}: parameters must be a table, got {self.parameters!r}")
        parameters = {
            str(k): _check_parameter_value(k, v, f"{source}: parameters.{k}") for k, v in self.parameters.items()
        }
        # Own copies, ordered as the master orders the signals. Plain dicts (not
        # read-only proxies) so that a mapping pickles for runs in other processes.
        object.__setattr__(self, "inputs", {k: self.inputs[k] for k in MASTER_INPUTS if k in self.inputs})
        object.__setattr__(self, "outputs", {k: self.outputs[k] for k in MASTER_OUTPUTS})
        object.__setattr__(
            self, "initial_state", {k: self.initial_state[k] for k in MASTER_OUTPUTS if k in self.initial_state}
        )
        object.__setattr__(self, "parameters", parameters)
        object.__setattr__(self, "parameter_sources", {str(k): str(v) for k, v in self.parameter_sources.items()})

    def to_dict(self) -> dict[str, Any]:
        """The mapping in :meth:`from_dict`'s format (for metadata; round-trips).

        ``initial_state`` is there only when the mapping has one, so that a mapping
        without it records (and keys a sweep's samples) as before the table existed.
        """

        def signal(s: SignalMap) -> dict[str, Any]:
            return {"variable": s.variable, "scale": s.scale, "offset": s.offset}

        tables: dict[str, Any] = {
            "inputs": {k: signal(v) for k, v in self.inputs.items()},
            "outputs": {k: signal(v) for k, v in self.outputs.items()},
            "parameters": dict(self.parameters),
        }
        if self.initial_state:
            tables["initial_state"] = {k: signal(v) for k, v in self.initial_state.items()}
        return tables

    @classmethod
    def default(cls) -> PlantMapping:
        """The identity mapping for our CartPendulum FMU (names of plant.md)."""
        return cls(
            inputs={name: SignalMap(name) for name in MASTER_INPUTS},
            outputs={name: SignalMap(name) for name in MASTER_OUTPUTS},
            parameters={},
        )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str) -> PlantMapping:
        """Build a mapping from a TOML-like dict.

        Parameters
        ----------
        data : Mapping
            ``{"inputs": {"u": {"variable": "F_act", "scale": 1.0, "offset": 0.0}, ...},
            "outputs": {...}, "parameters": {"m_cart": 18.04, ...},
            "initial_state": {"theta": {"variable": "phi_start", "scale": -0.0174...}}}``;
            a plain string value stands for ``SignalMap(variable=string)``.
            ``parameters`` and ``initial_state`` are optional.
        source : str, keyword-only
            Where the data came from (a file name), quoted in error messages.

        Raises
        ------
        cosim.errors.MappingError
            Naming the key and the source on an unknown key, a missing required key, a
            value of the wrong type, a zero or non-finite scale.
        """
        if not isinstance(data, Mapping):
            raise MappingError(f"{source}: a mapping must be a table, got {type(data).__name__}")
        unknown = [k for k in data if k not in _TABLES]
        if unknown:
            close = {k: difflib.get_close_matches(str(k), _TABLES, n=1, cutoff=0.6) for k in unknown}
            raise MappingError(
                f"{source}: unknown key(s) "
                + ", ".join(f"{k!r}" + (f" (did you mean {close[k][0]!r}?)" if close[k] else "") for k in unknown)
                + f"; expected {', '.join(_TABLES)}"
            )
        groups: dict[str, dict[str, SignalMap]] = {}
        for group, allowed in (
            ("inputs", MASTER_INPUTS),
            ("outputs", MASTER_OUTPUTS),
            ("initial_state", MASTER_OUTPUTS),
        ):
            if group not in data:
                if group == "initial_state":
                    groups[group] = {}
                    continue
                raise MappingError(f"{source}: missing required table {group!r}")
            table = data[group]
            if not isinstance(table, Mapping):
                raise MappingError(f"{source}: {group} must be a table, got {table!r}")
            groups[group] = {}
            for key, value in table.items():
                if key not in allowed:  # before reading the value: the key is the problem
                    raise MappingError(
                        f"{source}: unknown key {f'{group}.{key}'!r}; expected one of {', '.join(allowed)}"
                    )
                groups[group][key] = SignalMap.parse(value, where=f"{group}.{key}", source=source)
        return cls(
            inputs=groups["inputs"],
            outputs=groups["outputs"],
            parameters=data.get("parameters", {}),
            initial_state=groups["initial_state"],
            source=source,
        )

    @classmethod
    def from_toml(cls, path: str | Path) -> PlantMapping:
        """Read a mapping file (TOML, :meth:`from_dict` format)."""
        import tomllib

        path = Path(path)
        try:
            with open(path, "rb") as stream:
                data = tomllib.load(stream)
        except OSError as exc:
            raise MappingError(f"mapping file {path} cannot be read: {exc}") from exc
        except (tomllib.TOMLDecodeError, ValueError) as exc:
            # ValueError too: text that is not UTF-8, an integer of more digits than Python converts
            raise MappingError(f"mapping file {path} is not valid TOML: {exc}") from exc
        return cls.from_dict(data, source=str(path))


# ------------------------------------------------------------------ name resolution


@dataclass(frozen=True)
class ResolvedMapping:
    """A mapping checked against one model description; value references resolved."""

    input_names: tuple[str, ...]
    input_vrs: tuple[int, ...]
    input_scale: np.ndarray
    input_offset: np.ndarray
    output_variables: tuple[str, ...]
    output_vrs: tuple[int, ...]
    output_scale: np.ndarray
    output_offset: np.ndarray
    parameters: tuple[tuple[Any, Any], ...]  # (ModelVariable, value)


def _settable_before_init(variable: Any) -> bool:
    if variable.variability == "constant":
        return False
    if variable.causality in ("parameter", "input"):
        return True
    return variable.initial in ("exact", "approx")


def _initial_state_settable(variable: Any) -> bool:
    """A parameter or input that can be set before initialisation (an initial-state parameter)."""
    return variable.causality in ("parameter", "input") and variable.variability != "constant"


def _bound(text: Any) -> float | None:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _declared_bounds(variable: Any) -> tuple[float | None, float | None]:
    """The ``min``/``max`` a numeric variable declares, itself or through its declared type."""
    if variable.type == "Boolean":
        return None, None
    declared = getattr(variable, "declaredType", None)
    low = _bound(getattr(variable, "min", None))
    high = _bound(getattr(variable, "max", None))
    if low is None and declared is not None:
        low = _bound(getattr(declared, "min", None))
    if high is None and declared is not None:
        high = _bound(getattr(declared, "max", None))
    return low, high


def _unit(variable: Any) -> str:
    declared = getattr(variable, "declaredType", None)
    return getattr(variable, "unit", None) or (getattr(declared, "unit", None) if declared else None) or ""


class _MappingCheck:
    """The checks of :func:`resolve_mapping` against one model description; each adds
    what does not fit to :attr:`problems` (every one is reported at once)."""

    def __init__(self, model_description: Any, fmu_name: str) -> None:
        self.variables = {v.name: v for v in model_description.modelVariables}
        self.fmu_name = fmu_name
        self.problems: list[str] = []

    def candidates(self, role: str) -> list[str]:
        """The FMU's variables that could play ``role`` ("input", "output", "initial_state" or "parameter")."""
        items = self.variables.items()
        if role == "input":
            return [n for n, v in items if v.causality == "input" and v.type in _REAL_TYPES]
        if role == "output":
            return [n for n, v in items if v.causality in ("output", "local") and v.type in _REAL_TYPES]
        if role == "initial_state":
            return [n for n, v in items if _initial_state_settable(v) and v.type in _REAL_TYPES]
        return [
            n for n, v in items if _settable_before_init(v) and v.causality != "input" and v.type in _PARAMETER_TYPES
        ]

    def missing(self, where: str, name: str, role: str) -> None:
        close = difflib.get_close_matches(name, list(self.variables), n=5, cutoff=0.5)
        listed = self.candidates(role)
        self.problems.append(
            f"{where}: FMU variable {name!r} does not exist in {self.fmu_name}"
            f"; closest matches: {', '.join(close) if close else 'none'}"
            f"; the FMU's {role} variables: {', '.join(listed) if listed else 'none'}"
        )

    def real_signal(self, where: str, signal: SignalMap, role: str) -> Any | None:
        """The Real/Float64 variable ``signal`` names, or None (a problem recorded)."""
        variable = self.variables.get(signal.variable)
        if variable is None:
            self.missing(where, signal.variable, role)
            return None
        if variable.type not in _REAL_TYPES:
            self.problems.append(
                f"{where}: FMU variable {signal.variable!r} has type {variable.type}; "
                f"expected a Real (FMI 2) / Float64 (FMI 3) signal; "
                f"candidates: {', '.join(self.candidates(role)) or 'none'}"
            )
            return None
        return variable

    def input_vr(self, where: str, signal: SignalMap) -> int | None:
        """The value reference of an input signal's variable, or None."""
        variable = self.real_signal(where, signal, "input")
        if variable is None:
            return None
        if variable.causality != "input":
            self.problems.append(
                f"{where}: FMU variable {signal.variable!r} has causality {variable.causality!r}; "
                f"expected 'input'; the FMU's input variables: {', '.join(self.candidates('input')) or 'none'}"
            )
            return None
        return int(variable.valueReference)

    def output_vr(self, where: str, signal: SignalMap) -> int | None:
        """The value reference of an output signal's variable (an output or a readable local), or None."""
        variable = self.real_signal(where, signal, "output")
        if variable is None:
            return None
        if variable.causality not in ("output", "local"):
            self.problems.append(
                f"{where}: FMU variable {signal.variable!r} has causality {variable.causality!r}; "
                "expected 'output' (or a readable 'local' such as a state); "
                f"candidates: {', '.join(self.candidates('output')) or 'none'}"
            )
            return None
        return int(variable.valueReference)

    def parameter(self, where: str, name: str, value: Any) -> tuple[Any, Any] | None:
        """``(variable, value)`` for a parameter or start value set before initialisation, or None."""
        variable = self.variables.get(name)
        if variable is None:
            self.missing(where, name, "parameter")
            return None
        if not _settable_before_init(variable) or variable.causality == "input":
            self.problems.append(
                f"{where}: FMU variable {name!r} (causality {variable.causality!r}, variability "
                f"{variable.variability!r}, initial {variable.initial!r}) cannot be set before "
                "initialisation"
                + (
                    '; an output takes a start value only with initial="exact" (a state '
                    "whose start value is the initial state)"
                    if variable.causality == "output"
                    else ""
                )
                + f"; candidates: {', '.join(self.candidates('parameter')) or 'none'}"
            )
            return None
        problem = _parameter_value_problem(variable, value)
        if problem is not None:
            self.problems.append(f"{where}: {problem}")
            return None
        return variable, value

    def initial_state(self, where: str, signal: SignalMap) -> None:
        """A parameter (or input) that sets one state of the initial state: a Real/Float64
        variable with causality parameter or input, settable before initialisation."""
        variable = self.real_signal(where, signal, "initial_state")
        if variable is None:
            return
        if not _initial_state_settable(variable):
            self.problems.append(
                f"{where}: FMU variable {signal.variable!r} (causality {variable.causality!r}, variability "
                f"{variable.variability!r}) cannot set the initial state: expected a parameter or an input "
                "settable before initialisation"
                + (
                    '; a state output that takes a start value (initial="exact") needs no [initial_state] '
                    "entry: [plant.initial_state] sets it through [outputs]"
                    if variable.causality == "output"
                    else ""
                )
                + f"; candidates: {', '.join(self.candidates('initial_state')) or 'none'}"
            )

    def no_variable_twice(self, group: str, table: Mapping[str, SignalMap]) -> None:
        """One FMU variable mapped to two signals of ``group`` is a problem."""
        seen: dict[str, str] = {}
        for key, signal in table.items():
            if signal.variable in seen:
                self.problems.append(
                    f"{group}.{key} and {group}.{seen[signal.variable]} both map FMU variable {signal.variable!r}"
                )
            seen[signal.variable] = key


def _parameter_value_problem(variable: Any, value: Any) -> str | None:
    """What is wrong with ``value`` for the parameter ``variable`` (its type, its declared
    range), or None."""
    name, kind = variable.name, variable.type
    if kind not in _PARAMETER_TYPES:
        return f"FMU variable {name!r} has unsupported type {kind}"
    if kind == "Boolean" and not isinstance(value, bool):
        return f"FMU variable {name!r} is Boolean; got {value!r}"
    if kind in ("Integer", "Int32", "Int64") and (isinstance(value, bool) or not isinstance(value, int)):
        return f"FMU variable {name!r} is {kind}; expected an integer, got {value!r}"
    if kind in _REAL_TYPES and isinstance(value, bool):
        return f"FMU variable {name!r} is {kind}; expected a number, got {value!r}"
    problem = type_range_problem(name, kind, value)
    if problem is not None:
        return problem
    low, high = _declared_bounds(variable)
    if (low is not None and value < low) or (high is not None and value > high):
        unit = _unit(variable)
        return (
            f"{value!r}{f' {unit}' if unit else ''} is outside the range FMU variable "
            f"{name!r} declares: min = {'-inf' if low is None else f'{low:g}'}, "
            f"max = {'+inf' if high is None else f'{high:g}'}"
        )
    return None


def type_range_problem(name: str, kind: str, value: Any) -> str | None:
    """What is wrong with ``value`` for an FMU variable of the FMI type ``kind`` that its
    type cannot hold (an integer past the type's bits, an integer too large for a
    float64), or None. Checked before the FMU gets the value: ctypes would wrap it."""
    if kind in INTEGER_TYPE_RANGES and isinstance(value, int) and not isinstance(value, bool):
        low, high = INTEGER_TYPE_RANGES[kind]
        if not low <= value <= high:
            bits = (high - low).bit_length()
            signed = "" if low < 0 else "n unsigned"
            return (
                f"{value!r} is outside the range of {kind}, the type of FMU variable {name!r} "
                f"(a{signed} {bits}-bit integer: {low} to {high})"
            )
    if kind in _REAL_TYPES and isinstance(value, int) and not isinstance(value, bool):
        try:
            float(value)
        except OverflowError:
            return f"{value!r} is outside the range of {kind}, the type of FMU variable {name!r} (a 64-bit float)"
    return None


class MappingTables(Protocol):
    """What :func:`resolve_mapping` reads of a mapping: a :class:`PlantMapping`, or the
    controller FMU's mapping (:mod:`cosim.fmi.fmu_controller`). A mapping's
    ``initial_state`` table is checked too when it has one (a plant's)."""

    @property
    def inputs(self) -> Mapping[str, SignalMap]: ...

    @property
    def outputs(self) -> Mapping[str, SignalMap]: ...

    @property
    def parameters(self) -> Mapping[str, Any]: ...

    @property
    def parameter_sources(self) -> Mapping[str, str]: ...


def resolve_mapping(model_description: Any, mapping: MappingTables, *, fmu_name: str) -> ResolvedMapping:
    """Check every mapped name against a model description and resolve value references.

    Parameters
    ----------
    model_description : fmpy.model_description.ModelDescription
    mapping : PlantMapping
    fmu_name : str, keyword-only
        The FMU's file name, quoted in messages.

    Returns
    -------
    ResolvedMapping

    Raises
    ------
    cosim.errors.MappingError
        Listing every problem: a name that does not exist (with the FMU's candidate
        variables and the closest matches), the wrong causality (inputs must be
        ``input``; outputs ``output`` or a readable ``local`` such as a state;
        parameters must be parameters or variables with a settable start value), the
        wrong type (signals Real/Float64; parameters Real/Float64/Integer/Boolean),
        an ``initial_state`` entry that is not a Real/Float64 parameter or input
        settable before initialisation, one FMU variable mapped to two signals (or
        two states), or a parameter / start value outside
        the ``min``/``max`` its variable declares (itself or through its declared
        type; FMI bounds are inclusive), with the bounds and the unit. This runs
        before the FMU is loaded, so a value out of range never reaches it.
    """
    check = _MappingCheck(model_description, fmu_name)
    input_vrs = [check.input_vr(f"inputs.{key}", signal) for key, signal in mapping.inputs.items()]
    output_vrs = [check.output_vr(f"outputs.{key}", signal) for key, signal in mapping.outputs.items()]
    parameters = [
        check.parameter(mapping.parameter_sources.get(name, f"parameters.{name}"), name, value)
        for name, value in mapping.parameters.items()
    ]
    initial_state: Mapping[str, SignalMap] = getattr(mapping, "initial_state", {})
    for key, signal in initial_state.items():
        check.initial_state(f"initial_state.{key}", signal)
    check.no_variable_twice("inputs", mapping.inputs)
    check.no_variable_twice("outputs", mapping.outputs)
    check.no_variable_twice("initial_state", initial_state)
    if check.problems:
        raise MappingError(f"variable mapping does not fit {fmu_name}:\n- " + "\n- ".join(check.problems))

    return ResolvedMapping(
        input_names=tuple(mapping.inputs),
        input_vrs=tuple(vr for vr in input_vrs if vr is not None),
        input_scale=np.array([s.scale for s in mapping.inputs.values()], dtype=float),
        input_offset=np.array([s.offset for s in mapping.inputs.values()], dtype=float),
        output_variables=tuple(s.variable for s in mapping.outputs.values()),
        output_vrs=tuple(vr for vr in output_vrs if vr is not None),
        output_scale=np.array([s.scale for s in mapping.outputs.values()], dtype=float),
        output_offset=np.array([s.offset for s in mapping.outputs.values()], dtype=float),
        parameters=tuple(pair for pair in parameters if pair is not None),
    )
