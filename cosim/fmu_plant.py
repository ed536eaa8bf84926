"""The plant adapter: any FMI 2.0 / 3.0 FMU, Co-Simulation or Model Exchange, as a Plant.

This is the only module that speaks FMI to a running FMU. :class:`FmuPlant`
implements :class:`cosim.plant.Plant`; the master never branches on the FMI version
or the interface: both are hidden in a small internal strategy object (one per FMI
version for the calls, one per interface for stepping).

Call sequence (the FMI side of :mod:`cosim.plant`'s protocol)
-------------------------------------------------------------
``FmuPlant(path, mapping)``
    check the file (:mod:`cosim.fmu_file`), extract it into a temporary folder,
    resolve every mapped name against the model description (value references are
    looked up once here), load the binary and instantiate it.
``initialize(t0)``
    set the mapping's parameters / start values, set up the experiment at ``t0``,
    enter and exit initialisation mode; Model Exchange then runs the event iteration
    and enters continuous-time mode. The outputs at ``t0`` are read. Any failure
    here raises :class:`cosim.errors.PlantSetupError` (bad input: nothing stepped).
``set_inputs(u)`` / ``do_step(t, h)`` / ``outputs()``
    inputs (SI) are converted to FMU units and set before the step, held constant
    over [t, t + h); ``do_step`` advances to ``t + h`` and reads the outputs there,
    raising :class:`cosim.errors.SimulationError` on an FMU error status or a
    non-finite output; ``outputs()`` returns them in SI.
``close()``
    terminate (unless the FMU reported an error) and free the instance, unload the
    library, remove the extraction folder. Idempotent, safe after any error.

Units
-----
For outputs ``SI = scale * fmu_value + offset``; for inputs
``fmu_value = (SI - offset) / scale`` (see :class:`SignalMap`). Parameters are set in
the FMU's own units, unconverted.

Model Exchange integration
--------------------------
Chosen for accuracy first: an embedded explicit Runge-Kutta method, Dormand-Prince
5(4) with local extrapolation and FSAL, error-controlled per component with
``rtol = me_rtol`` (default 1e-10) and ``atol_i = me_rtol * nominal_i`` (the state's
``nominal`` attribute, default 1), root-mean-square error norm, step-size control
factor ``0.9 * err**(-1/5)`` bounded to [0.2, 5]. Internal steps never cross a
communication point (the input is discontinuous there) nor a time event; the step
size is carried over between communication points. Written in Python over
preallocated ctypes/numpy buffers, about 6 derivative evaluations per internal step.
Why not CVODE (fmpy.sundials) re-initialised at each communication point: every
restart begins again at order 1 with a small first step, so a short interval costs
several evaluations for what one Dormand-Prince step does at this tolerance; why not
scipy's solve_ivp: its fixed per-call overhead (a few hundred microseconds) would
dominate at 1 kHz. State events (event indicators) are not located by this
integrator, so an ME-only FMU that declares event indicators is refused with a clear
error; time events (``nextEventTime``) end an internal step exactly and are handled
by the FMI event iteration.

Speed (2-core machine, our FMU, h = 1 ms)
-----------------------------------------
Measured as one ``set_inputs`` + ``do_step`` + ``outputs`` round trip: Co-Simulation
about 4.5 us with the FMU's own ``doStep`` at about 1-2 us (so about 3 us added by
the adapter: three ctypes calls over preallocated buffers, the unit conversion, and
the finiteness check of the outputs); Model Exchange about 50-65 us (7 derivative
evaluations per step in Python).
"""

from __future__ import annotations

import ctypes
import difflib
import logging
import math
from collections import deque
from dataclasses import InitVar, dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, Callable, Literal, Mapping, Sequence

import numpy as np
from fmpy.fmi1 import FMICallException

from cosim.errors import FmuError, MappingError, PlantSetupError, SimulationError
from cosim.fmu_file import ExtractedFmu, FmuInfo, extract_fmu
from cosim.plant import MASTER_INPUTS, MASTER_OUTPUTS

__all__ = ["SignalMap", "PlantMapping", "FmuPlant", "ResolvedMapping", "resolve_mapping"]

_STATUS_LABELS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_REAL_TYPES = ("Real", "Float64")
_PARAMETER_TYPES = ("Real", "Float64", "Boolean", "Integer", "Int32", "Int64")
_LOG_LINES_KEPT = 64
_LOG_LINES_QUOTED = 8
_DEFAULT_LOGGER = "cosim.fmu_plant"
# A library does not print: FMU messages reach the user through the errors' text,
# or through logging once the application configures a handler.
logging.getLogger(_DEFAULT_LOGGER).addHandler(logging.NullHandler())


def _status_label(status: int) -> str:
    return _STATUS_LABELS[status] if 0 <= status < len(_STATUS_LABELS) else f"status {status}"


# --------------------------------------------------------------------------- mapping


def _finite_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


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
                f"SignalMap for {self.variable!r}: scale must be a finite non-zero number, "
                f"got {self.scale!r}")
        if not _finite_number(self.offset):
            raise MappingError(
                f"SignalMap for {self.variable!r}: offset must be a finite number, got {self.offset!r}")
        object.__setattr__(self, "scale", float(self.scale))
        object.__setattr__(self, "offset", float(self.offset))

    def to_si(self, fmu_value: float) -> float:
        """FMU units -> SI: ``scale * fmu_value + offset``."""
        return self.scale * fmu_value + self.offset

    def from_si(self, si_value: float) -> float:
        """SI -> FMU units: ``(si_value - offset) / scale``."""
        return (si_value - self.offset) / self.scale


def _check_parameter_value(name: str, value: Any, where: str) -> float | int | bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float) and math.isfinite(value):
        return value
    raise MappingError(
        f"{where}: parameter {name!r} must be a finite number or a boolean, got {value!r}")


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
        units and names.

    Raises
    ------
    cosim.errors.MappingError
        On an unknown or missing signal key or a bad parameter value.
    """

    inputs: Mapping[str, SignalMap]
    outputs: Mapping[str, SignalMap]
    parameters: Mapping[str, float | int | bool] = field(default_factory=dict)
    #: Where the mapping came from (a file name), quoted in its error messages; not stored.
    source: InitVar[str] = "PlantMapping"

    def __post_init__(self, source: str) -> None:
        for group, allowed, required in (("inputs", MASTER_INPUTS, ("u",)),
                                         ("outputs", MASTER_OUTPUTS, MASTER_OUTPUTS)):
            table = getattr(self, group)
            if not isinstance(table, Mapping):
                raise MappingError(f"{source}: {group} must be a mapping, got {type(table).__name__}")
            for key, value in table.items():
                if key not in allowed:
                    raise MappingError(
                        f"{source}: unknown key {f'{group}.{key}'!r}; expected one of {', '.join(allowed)}")
                if not isinstance(value, SignalMap):
                    raise MappingError(f"{source}: {group}.{key} must be a SignalMap, got {value!r}")
            missing = [k for k in required if k not in table]
            if missing:
                raise MappingError(f"{source}: {group} is missing required key(s) {', '.join(missing)}")
        if not isinstance(self.parameters, Mapping):
            raise MappingError(f"{source}: parameters must be a table, got {self.parameters!r}")
        parameters = {str(k): _check_parameter_value(k, v, f"{source}: parameters.{k}")
                      for k, v in self.parameters.items()}
        # Own copies, ordered as the master orders the signals. Plain dicts (not
        # read-only proxies) so that a mapping pickles for runs in other processes.
        object.__setattr__(self, "inputs", {k: self.inputs[k] for k in MASTER_INPUTS if k in self.inputs})
        object.__setattr__(self, "outputs", {k: self.outputs[k] for k in MASTER_OUTPUTS})
        object.__setattr__(self, "parameters", parameters)

    def to_dict(self) -> dict[str, Any]:
        """The mapping in :meth:`from_dict`'s format (for metadata; round-trips)."""
        def signal(s: SignalMap) -> dict[str, Any]:
            return {"variable": s.variable, "scale": s.scale, "offset": s.offset}

        return {
            "inputs": {k: signal(v) for k, v in self.inputs.items()},
            "outputs": {k: signal(v) for k, v in self.outputs.items()},
            "parameters": dict(self.parameters),
        }

    @classmethod
    def default(cls) -> "PlantMapping":
        """The identity mapping for our CartPendulum FMU (names of plant.md)."""
        return cls(
            inputs={name: SignalMap(name) for name in MASTER_INPUTS},
            outputs={name: SignalMap(name) for name in MASTER_OUTPUTS},
            parameters={},
        )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str) -> "PlantMapping":
        """Build a mapping from a TOML-like dict.

        Parameters
        ----------
        data : Mapping
            ``{"inputs": {"u": {"variable": "F_act", "scale": 1.0, "offset": 0.0}, ...},
            "outputs": {...}, "parameters": {"m_cart": 18.04, ...}}``; a plain string
            value stands for ``SignalMap(variable=string)``. ``parameters`` is optional.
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
        unknown = [k for k in data if k not in ("inputs", "outputs", "parameters")]
        if unknown:
            raise MappingError(
                f"{source}: unknown key(s) {', '.join(map(repr, unknown))}; "
                "expected inputs, outputs, parameters")
        groups: dict[str, dict[str, SignalMap]] = {}
        for group, allowed in (("inputs", MASTER_INPUTS), ("outputs", MASTER_OUTPUTS)):
            if group not in data:
                raise MappingError(f"{source}: missing required table {group!r}")
            table = data[group]
            if not isinstance(table, Mapping):
                raise MappingError(f"{source}: {group} must be a table, got {table!r}")
            groups[group] = {}
            for key, value in table.items():
                if key not in allowed:  # before reading the value: the key is the problem
                    raise MappingError(
                        f"{source}: unknown key {f'{group}.{key}'!r}; expected one of {', '.join(allowed)}")
                groups[group][key] = _signal_from_value(value, where=f"{group}.{key}", source=source)
        return cls(inputs=groups["inputs"], outputs=groups["outputs"],
                   parameters=data.get("parameters", {}), source=source)

    @classmethod
    def from_toml(cls, path: str | Path) -> "PlantMapping":
        """Read a mapping file (TOML, :meth:`from_dict` format)."""
        import tomllib

        path = Path(path)
        try:
            with open(path, "rb") as stream:
                data = tomllib.load(stream)
        except OSError as exc:
            raise MappingError(f"mapping file {path} cannot be read: {exc}") from exc
        except tomllib.TOMLDecodeError as exc:
            raise MappingError(f"mapping file {path} is not valid TOML: {exc}") from exc
        return cls.from_dict(data, source=str(path))


def _signal_from_value(value: Any, *, where: str, source: str) -> SignalMap:
    if isinstance(value, str):
        return SignalMap(value)
    if not isinstance(value, Mapping):
        raise MappingError(
            f"{source}: {where} must be a variable name or a table with variable, scale, "
            f"offset; got {value!r}")
    unknown = [k for k in value if k not in ("variable", "scale", "offset")]
    if unknown:
        raise MappingError(
            f"{source}: unknown key(s) {', '.join(f'{where}.{k}' for k in unknown)}; "
            "expected variable, scale, offset")
    if "variable" not in value or not isinstance(value["variable"], str):
        raise MappingError(f"{source}: {where}.variable must be given as a string")
    for key in ("scale", "offset"):
        if key in value and not _finite_number(value[key]):
            raise MappingError(
                f"{source}: {where}.{key} must be a finite number, got {value[key]!r}")
    if value.get("scale", 1.0) == 0:
        raise MappingError(f"{source}: {where}.scale must be non-zero")
    return SignalMap(value["variable"], float(value.get("scale", 1.0)), float(value.get("offset", 0.0)))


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


def resolve_mapping(model_description: Any, mapping: PlantMapping, *, fmu_name: str) -> ResolvedMapping:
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
        wrong type (signals Real/Float64; parameters Real/Float64/Integer/Boolean), or
        one FMU variable mapped to two signals.
    """
    variables = {v.name: v for v in model_description.modelVariables}
    all_names = list(variables)
    problems: list[str] = []

    def candidates(role: str) -> list[str]:
        if role == "input":
            return [n for n, v in variables.items() if v.causality == "input" and v.type in _REAL_TYPES]
        if role == "output":
            return [n for n, v in variables.items()
                    if v.causality in ("output", "local") and v.type in _REAL_TYPES]
        return [n for n, v in variables.items()
                if _settable_before_init(v) and v.causality != "input" and v.type in _PARAMETER_TYPES]

    def missing(where: str, name: str, role: str) -> None:
        close = difflib.get_close_matches(name, all_names, n=5, cutoff=0.5)
        listed = candidates(role)
        problems.append(
            f"{where}: FMU variable {name!r} does not exist in {fmu_name}"
            f"; closest matches: {', '.join(close) if close else 'none'}"
            f"; the FMU's {role} variables: {', '.join(listed) if listed else 'none'}")

    def lookup(where: str, signal: SignalMap, role: str) -> Any | None:
        variable = variables.get(signal.variable)
        if variable is None:
            missing(where, signal.variable, role)
            return None
        if variable.type not in _REAL_TYPES:
            problems.append(
                f"{where}: FMU variable {signal.variable!r} has type {variable.type}; "
                f"expected a Real (FMI 2) / Float64 (FMI 3) signal; "
                f"candidates: {', '.join(candidates(role)) or 'none'}")
            return None
        return variable

    input_vrs: list[int] = []
    for key, signal in mapping.inputs.items():
        where = f"inputs.{key}"
        variable = lookup(where, signal, "input")
        if variable is None:
            continue
        if variable.causality != "input":
            problems.append(
                f"{where}: FMU variable {signal.variable!r} has causality {variable.causality!r}; "
                f"expected 'input'; the FMU's input variables: {', '.join(candidates('input')) or 'none'}")
            continue
        input_vrs.append(variable.valueReference)

    output_vrs: list[int] = []
    for key, signal in mapping.outputs.items():
        where = f"outputs.{key}"
        variable = lookup(where, signal, "output")
        if variable is None:
            continue
        if variable.causality not in ("output", "local"):
            problems.append(
                f"{where}: FMU variable {signal.variable!r} has causality {variable.causality!r}; "
                "expected 'output' (or a readable 'local' such as a state); "
                f"candidates: {', '.join(candidates('output')) or 'none'}")
            continue
        output_vrs.append(variable.valueReference)

    parameters: list[tuple[Any, Any]] = []
    for name, value in mapping.parameters.items():
        where = f"parameters.{name}"
        variable = variables.get(name)
        if variable is None:
            missing(where, name, "parameter")
            continue
        if not _settable_before_init(variable) or variable.causality == "input":
            problems.append(
                f"{where}: FMU variable {name!r} (causality {variable.causality!r}, variability "
                f"{variable.variability!r}, initial {variable.initial!r}) cannot be set before "
                f"initialisation; candidates: {', '.join(candidates('parameter')) or 'none'}")
            continue
        kind = variable.type
        if kind not in _PARAMETER_TYPES:
            problems.append(f"{where}: FMU variable {name!r} has unsupported type {kind}")
            continue
        if kind == "Boolean" and not isinstance(value, bool):
            problems.append(f"{where}: FMU variable {name!r} is Boolean; got {value!r}")
            continue
        if kind in ("Integer", "Int32", "Int64") and (isinstance(value, bool) or not isinstance(value, int)):
            problems.append(f"{where}: FMU variable {name!r} is {kind}; expected an integer, got {value!r}")
            continue
        if kind in _REAL_TYPES and isinstance(value, bool):
            problems.append(f"{where}: FMU variable {name!r} is {kind}; expected a number, got {value!r}")
            continue
        parameters.append((variable, value))

    for group, table in (("inputs", mapping.inputs), ("outputs", mapping.outputs)):
        seen: dict[str, str] = {}
        for key, signal in table.items():
            if signal.variable in seen:
                problems.append(
                    f"{group}.{key} and {group}.{seen[signal.variable]} both map FMU variable "
                    f"{signal.variable!r}")
            seen[signal.variable] = key

    if problems:
        raise MappingError(f"variable mapping does not fit {fmu_name}:\n- " + "\n- ".join(problems))

    return ResolvedMapping(
        input_names=tuple(mapping.inputs),
        input_vrs=tuple(input_vrs),
        input_scale=np.array([s.scale for s in mapping.inputs.values()], dtype=float),
        input_offset=np.array([s.offset for s in mapping.inputs.values()], dtype=float),
        output_variables=tuple(s.variable for s in mapping.outputs.values()),
        output_vrs=tuple(output_vrs),
        output_scale=np.array([s.scale for s in mapping.outputs.values()], dtype=float),
        output_offset=np.array([s.offset for s in mapping.outputs.values()], dtype=float),
        parameters=tuple(parameters),
    )


# -------------------------------------------------------------- FMI version strategy


class _LogBuffer:
    """Receives the FMU's log messages: keeps the last lines, forwards to a logger."""

    def __init__(self, logger: logging.Logger):
        self.lines: deque[str] = deque(maxlen=_LOG_LINES_KEPT)
        self.logger = logger

    def add(self, status: int, category: bytes | None, message: bytes | None) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        line = f"[{_status_label(status)}] {cat}: {text}" if cat else f"[{_status_label(status)}] {text}"
        self.lines.append(line)
        level = logging.DEBUG if status == 0 else logging.WARNING if status == 1 else logging.ERROR
        self.logger.log(level, "%s", line)

    def quote(self) -> str:
        if not self.lines:
            return "the FMU logged nothing"
        return "FMU log: " + " | ".join(list(self.lines)[-_LOG_LINES_QUOTED:])


class _Fmi:
    """The FMI calls one FMI version needs, with uniform signatures.

    Hot-path calls are exposed as zero-argument partials of the raw ctypes functions
    over preallocated buffers (no Python-side conversion); the rest go through
    fmpy's wrappers, whose FMICallException the adapter turns into SimulationError.
    """

    fmu: Any
    component: Any

    def real_setter(self, vrs: Any, n: int, values: Any) -> Callable[[], int]:
        raise NotImplementedError

    def real_getter(self, vrs: Any, n: int, values: Any) -> Callable[[], int]:
        raise NotImplementedError

    # The same fmpy wrapper names in FMI 2 and 3:
    def enter_event_mode(self) -> None:
        self.fmu.enterEventMode()

    def enter_continuous_time_mode(self) -> None:
        self.fmu.enterContinuousTimeMode()

    def get_states(self, buffer: Any, n: int) -> None:
        self.fmu.getContinuousStates(buffer, n)

    def get_nominals(self, buffer: Any, n: int) -> None:
        self.fmu.getNominalsOfContinuousStates(buffer, n)

    def terminate(self) -> None:
        self.fmu.terminate()

    def free(self) -> None:
        self.fmu.freeInstance()


def _vr_array(vrs: Sequence[int]) -> Any:
    return (ctypes.c_uint32 * max(len(vrs), 1))(*vrs)


class _Fmi2(_Fmi):
    def __init__(self, extracted: ExtractedFmu, model_identifier: str, kind: str,
                 instance_name: str, log: _LogBuffer):
        from fmpy import fmi2

        self.version = 2
        self._fmi2 = fmi2
        cls = fmi2.FMU2Slave if kind == "cs" else fmi2.FMU2Model
        self.fmu = cls(guid=extracted.model_description.guid, unzipDirectory=str(extracted.directory),
                       modelIdentifier=model_identifier, instanceName=instance_name)

        def on_log(_env: Any, _instance: Any, status: int, category: bytes, message: bytes) -> None:
            log.add(status, category, message)

        callbacks = fmi2.fmi2CallbackFunctions()
        callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(on_log)
        callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
        callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
        from fmpy.logging import addLoggerProxy

        # The FMI 2 logger is variadic; fmpy's native proxy formats the message first.
        addLoggerProxy(ctypes.byref(callbacks))
        self._callbacks = callbacks  # kept alive for the FMU's lifetime
        self.fmu.instantiate(callbacks=callbacks, loggingOn=False)
        self.component = self.fmu.component
        f = self.fmu._functions
        self._raw_set_real = f["fmi2SetReal"]
        self._raw_get_real = f["fmi2GetReal"]
        if kind == "cs":
            self._raw_do_step = f["fmi2DoStep"]
        else:
            self._raw_set_time = f["fmi2SetTime"]
            self._raw_set_states = f["fmi2SetContinuousStates"]
            self._raw_get_derivatives = f["fmi2GetDerivatives"]
            self._raw_completed_step = f["fmi2CompletedIntegratorStep"]
            self._enter_event = ctypes.c_int(0)
            self._terminate = ctypes.c_int(0)

    def real_setter(self, vrs: Any, n: int, values: Any) -> Callable[[], int]:
        return partial(self._raw_set_real, self.component, vrs, n, values)

    def real_getter(self, vrs: Any, n: int, values: Any) -> Callable[[], int]:
        return partial(self._raw_get_real, self.component, vrs, n, values)

    def set_parameter(self, variable: Any, value: Any) -> None:
        vr = [variable.valueReference]
        if variable.type == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        elif variable.type == "Integer":
            self.fmu.setInteger(vr, [int(value)])
        else:
            self.fmu.setReal(vr, [float(value)])

    def initialize(self, t0: float) -> None:
        self.fmu.setupExperiment(startTime=t0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    # Co-Simulation
    def do_step(self, t: float, h: float) -> int:
        return self._raw_do_step(self.component, t, h, 1)

    def terminate_requested(self) -> bool:
        return False

    def last_successful_time(self) -> float | None:
        try:
            return float(self.fmu.getRealStatus(self._fmi2.fmi2LastSuccessfulTime))
        except Exception:
            return None

    # Model Exchange
    def event_iteration(self) -> tuple[bool, float | None]:
        """Run fmi2NewDiscreteStates to convergence; return (terminate, next event time)."""
        while True:
            info = self.fmu.newDiscreteStates()
            if info[1]:  # terminateSimulation
                return True, None
            if not info[0]:  # newDiscreteStatesNeeded
                return False, (info[5] if info[4] else None)

    def completed_integrator_step(self) -> tuple[int, bool, bool]:
        status = self._raw_completed_step(self.component, 1, ctypes.byref(self._enter_event),
                                          ctypes.byref(self._terminate))
        return status, bool(self._enter_event.value), bool(self._terminate.value)


class _Fmi3(_Fmi):
    def __init__(self, extracted: ExtractedFmu, model_identifier: str, kind: str,
                 instance_name: str, log: _LogBuffer):
        from fmpy import fmi3

        self.version = 3
        cls = fmi3.FMU3Slave if kind == "cs" else fmi3.FMU3Model
        self.fmu = cls(guid=extracted.model_description.guid, unzipDirectory=str(extracted.directory),
                       modelIdentifier=model_identifier, instanceName=instance_name)

        def on_log(_env: Any, status: int, category: bytes, message: bytes) -> None:
            log.add(status, category, message)

        self.fmu.instantiate(loggingOn=False, logMessage=on_log)
        self.component = self.fmu.component
        f = self.fmu._functions
        self._raw_set_real = f["fmi3SetFloat64"]
        self._raw_get_real = f["fmi3GetFloat64"]
        self._flag_a = ctypes.c_bool(False)
        self._flag_b = ctypes.c_bool(False)
        self._flag_c = ctypes.c_bool(False)
        self._last_time = ctypes.c_double(0.0)
        if kind == "cs":
            self._raw_do_step = f["fmi3DoStep"]
            self._step_out = (ctypes.byref(self._flag_a), ctypes.byref(self._flag_b),
                              ctypes.byref(self._flag_c), ctypes.byref(self._last_time))
        else:
            self._raw_set_time = f["fmi3SetTime"]
            self._raw_set_states = f["fmi3SetContinuousStates"]
            self._raw_get_derivatives = f["fmi3GetContinuousStateDerivatives"]
            self._raw_completed_step = f["fmi3CompletedIntegratorStep"]

    def real_setter(self, vrs: Any, n: int, values: Any) -> Callable[[], int]:
        return partial(self._raw_set_real, self.component, vrs, n, values, n)

    def real_getter(self, vrs: Any, n: int, values: Any) -> Callable[[], int]:
        return partial(self._raw_get_real, self.component, vrs, n, values, n)

    def set_parameter(self, variable: Any, value: Any) -> None:
        vr = [variable.valueReference]
        kind = variable.type
        if kind == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        elif kind == "Int32":
            self.fmu.setInt32(vr, [int(value)])
        elif kind == "Int64":
            self.fmu.setInt64(vr, [int(value)])
        else:
            self.fmu.setFloat64(vr, [float(value)])

    def initialize(self, t0: float) -> None:
        self.fmu.enterInitializationMode(startTime=t0)
        self.fmu.exitInitializationMode()

    def do_step(self, t: float, h: float) -> int:
        return self._raw_do_step(self.component, t, h, True, *self._step_out)

    def terminate_requested(self) -> bool:
        return bool(self._flag_b.value)

    def last_successful_time(self) -> float | None:
        return float(self._last_time.value)

    def event_iteration(self) -> tuple[bool, float | None]:
        while True:
            need_update, terminate, _, _, next_defined, next_time = self.fmu.updateDiscreteStates()
            if terminate:
                return True, None
            if not need_update:
                return False, (next_time if next_defined else None)

    def completed_integrator_step(self) -> tuple[int, bool, bool]:
        status = self._raw_completed_step(self.component, True, ctypes.byref(self._flag_a),
                                          ctypes.byref(self._flag_b))
        return status, bool(self._flag_a.value), bool(self._flag_b.value)


# ---------------------------------------------------------------- interface strategy

# Dormand-Prince 5(4) tableau (Dormand & Prince 1980; Hairer, Norsett, Wanner I, II.5).
_DP_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_DP_A = [
    np.array([]),
    np.array([1 / 5]),
    np.array([3 / 40, 9 / 40]),
    np.array([44 / 45, -56 / 15, 32 / 9]),
    np.array([19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]),
    np.array([9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]),
    np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]),
]
# b (5th order, = last row of A, FSAL) minus b_hat (4th order embedded).
_DP_E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


class _CoSimulationStepper:
    """Steps with the FMU's own doStep."""

    interface = "cs"

    def __init__(self, fmi: _Fmi, plant: "FmuPlant"):
        self._fmi = fmi
        self._plant = plant
        self._do_step = fmi.do_step

    def start(self, t0: float) -> None:
        pass

    def advance(self, t: float, h: float) -> None:
        status = self._do_step(t, h)
        if status > 1:
            plant = self._plant
            reached = self._fmi.last_successful_time() if status == 2 else None
            extra = f"; last successful time {reached:.12g} s" if reached is not None else ""
            plant._fail(f"doStep from t = {t:.12g} s (h = {h:.6g} s) returned "
                        f"{_status_label(status)}{extra}", status=status)
        if self._fmi.terminate_requested():
            self._plant._fail(f"the FMU requested to terminate the simulation in doStep from "
                              f"t = {t:.12g} s (h = {h:.6g} s)", status=None)


class _ModelExchangeStepper:
    """Integrates the FMU's derivatives between communication points (see module doc)."""

    interface = "me"

    def __init__(self, fmi: _Fmi, plant: "FmuPlant", n_states: int, rtol: float, *,
                 completed_step_needed: bool = True):
        self._fmi = fmi
        self._plant = plant
        self.n = n = n_states
        self._rtol = rtol
        self._K = np.zeros((7, n))
        self._k_ptr = [self._K[i].ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for i in range(7)]
        self._x_c = (ctypes.c_double * max(n, 1))()
        self._x_stage = np.ctypeslib.as_array(self._x_c)[:n]
        self.x = np.zeros(n)
        self._atol = np.full(n, rtol)
        self._h = None
        self._next_event: float | None = None
        f = fmi
        self._set_time = partial(f._raw_set_time, f.component)
        self._set_states = partial(f._raw_set_states, f.component, self._x_c, n)
        self._get_derivatives = [partial(f._raw_get_derivatives, f.component, self._k_ptr[i], n)
                                 for i in range(7)]
        self._completed_needed = completed_step_needed
        self._time = 0.0

    def _event_iteration(self, t: float) -> None:
        terminate, next_time = self._fmi.event_iteration()
        if terminate:
            self._plant._fail(f"the FMU requested to terminate the simulation at t = {t:.12g} s",
                              status=None)
        self._next_event = next_time
        self._fmi.enter_continuous_time_mode()
        self._fmi.get_states(self._x_c, self.n)
        self.x[:] = self._x_stage

    def start(self, t0: float) -> None:
        fmi = self._fmi
        self._event_iteration(t0)
        if self.n:
            nominal = (ctypes.c_double * self.n)()
            fmi.get_nominals(nominal, self.n)
            nominals = np.abs(np.ctypeslib.as_array(nominal)[: self.n])
            nominals[~np.isfinite(nominals) | (nominals == 0)] = 1.0
            self._atol = self._rtol * nominals
        self._time = t0

    def _rhs(self, stage: int, t: float) -> None:
        status = self._set_time(t)
        if status <= 1:
            status = self._set_states()
            if status <= 1:
                status = self._get_derivatives[stage]()
        if status > 1:
            self._plant._fail(f"evaluating the derivatives at t = {t:.12g} s returned "
                              f"{_status_label(status)}", status=status)

    def _handle_event(self, t: float) -> None:
        self._fmi.enter_event_mode()
        self._event_iteration(t)

    def advance(self, t: float, h: float) -> None:
        plant = self._plant
        if abs(t - self._time) > 1e-9 * max(1.0, abs(t)):
            plant._fail(f"do_step(t = {t:.12g} s) called while the plant is at t = {self._time:.12g} s; "
                        "communication steps must be contiguous", status=None)
        t_end = t + h
        if self.n == 0:
            self._set_time(t_end)
            self._time = t_end
            return
        K, A, x, xs, n_states = self._K, _DP_A, self.x, self._x_stage, self.n
        rtol, atol = self._rtol, self._atol
        step = self._h if self._h is not None else h
        # The inputs changed at t: the derivative there must be evaluated afresh.
        xs[:] = x
        self._rhs(0, t)
        while True:
            stop = t_end
            if self._next_event is not None and t < self._next_event < t_end:
                stop = self._next_event
            remaining = stop - t
            last = step >= remaining * (1.0 - 1e-12)
            hs = remaining if last else step
            for i in range(1, 7):
                np.dot(A[i], K[:i], out=xs)
                xs *= hs
                xs += x
                self._rhs(i, stop if (last and i >= 5) else t + _DP_C[i] * hs)
            ratio = np.dot(_DP_E, K)
            ratio *= hs
            ratio /= atol + rtol * np.maximum(np.abs(x), np.abs(xs))
            norm = math.sqrt(ratio.dot(ratio) / n_states)
            if not math.isfinite(norm):
                plant._fail(f"the state became non-finite integrating from t = {t:.12g} s "
                            f"with step {hs:.3g} s", status=None)
            factor = 5.0 if norm == 0.0 else min(5.0, max(0.2, 0.9 * norm ** -0.2))
            if norm <= 1.0:
                t = stop if last else t + hs
                x[:] = xs
                K[0] = K[6]
                if last and hs < step:
                    # A clipped step says little about the step size the dynamics allow.
                    step = max(step, hs * factor)
                else:
                    step = hs * factor
                if self._completed_needed:
                    status, enter_event, terminate = self._fmi.completed_integrator_step()
                    if status > 1:
                        plant._fail(f"completedIntegratorStep at t = {t:.12g} s returned "
                                    f"{_status_label(status)}", status=status)
                    if terminate:
                        plant._fail(f"the FMU requested to terminate the simulation at t = {t:.12g} s",
                                    status=None)
                    if enter_event:
                        self._handle_event(t)
                        xs[:] = x
                        self._rhs(0, t)
                if last and self._next_event is not None and stop == self._next_event:
                    self._handle_event(t)
                    xs[:] = x
                    self._rhs(0, t)
                if last and stop == t_end:
                    break
            else:
                step = hs * factor
                if step < 1e-14 * max(1.0, abs(t)):
                    plant._fail(f"the integrator step size fell below {step:.3g} s at t = {t:.12g} s",
                                status=None)
        self._h = step
        self._time = t_end
        # The FMU already holds (t_end, x) from the last accepted stage evaluation.

    def derivatives_at(self, t: float, x_fmu: np.ndarray) -> np.ndarray:
        """Derivatives (FMU units) at state ``x_fmu`` with the current inputs; for linearisation."""
        self._x_stage[:] = x_fmu
        self._rhs(0, t)
        return self._K[0].copy()


# ---------------------------------------------------------------------- the adapter


class FmuPlant:
    """An FMU (FMI 2.0 or 3.0, CS or ME) as a :class:`cosim.plant.Plant`.

    Parameters
    ----------
    fmu_path : str or Path
        The ``.fmu`` file; checked with :func:`cosim.fmu_file.extract_fmu`.
    mapping : PlantMapping, optional
        Master signals -> FMU variables; default :meth:`PlantMapping.default` (our
        CartPendulum FMU).
    interface : {"auto", "cs", "me"}, keyword-only
        ``"auto"`` uses Co-Simulation when the FMU has it (with a binary), else Model
        Exchange integrated by this adapter.
    instance_name : str, keyword-only
        FMU instance name (appears in the FMU's log).
    logger : logging.Logger, optional, keyword-only
        Receives the FMU's log messages (default ``logging.getLogger("cosim.fmu_plant")``);
        the last lines are also quoted in errors.
    me_rtol : float, keyword-only
        Relative tolerance of the Model Exchange integrator (default 1e-10); the
        absolute tolerance of each state is ``me_rtol * nominal``.

    Attributes
    ----------
    input_names : tuple of str
        The mapped master inputs, in :data:`cosim.plant.MASTER_INPUTS` order.
    output_names : tuple of str
        :data:`cosim.plant.MASTER_OUTPUTS`.
    info : cosim.fmu_file.FmuInfo
    interface_used : {"cs", "me"}

    Raises
    ------
    cosim.errors.FmuError
        Bad file, no binary, no such interface, an ME-only FMU with state events.
    cosim.errors.MappingError
        A mapped name that does not fit the FMU (before anything runs).
    """

    output_names: tuple[str, ...] = MASTER_OUTPUTS

    def __init__(self, fmu_path: str | Path, mapping: PlantMapping | None = None, *,
                 interface: Literal["auto", "cs", "me"] = "auto", instance_name: str = "plant",
                 logger: logging.Logger | None = None, me_rtol: float = 1e-10):
        self._closed = False
        self._fmi: _Fmi | None = None
        self._extracted: ExtractedFmu | None = None
        self._healthy = True
        self._fatal = False
        self._initialized = False
        self._time = math.nan
        if interface not in ("auto", "cs", "me"):
            raise ValueError(f"interface must be 'auto', 'cs' or 'me', got {interface!r}")
        if not (isinstance(me_rtol, float) and 0.0 < me_rtol < 1e-2):
            raise ValueError(f"me_rtol must be a float in (0, 0.01), got {me_rtol!r}")
        self._log = _LogBuffer(logger or logging.getLogger(_DEFAULT_LOGGER))
        mapping = PlantMapping.default() if mapping is None else mapping
        self._extracted = extract_fmu(fmu_path)
        try:
            self._setup(mapping, interface, instance_name, me_rtol)
        except BaseException:
            self.close()
            raise

    # set-up ------------------------------------------------------------------------

    def _choose_interface(self, interface: str) -> tuple[str, str]:
        info = self.info
        md = self._extracted.model_description
        name = info.path.name
        if interface == "auto":
            interface = "cs" if info.cs_binary else "me"
        if interface == "cs":
            if not info.has_cs:
                raise FmuError(f"FMU file {name} has no Co-Simulation interface "
                               f"(it has {'Model Exchange' if info.has_me else 'none'}); use interface='me'")
            if not info.cs_binary:
                raise FmuError(f"FMU file {name} has no Co-Simulation binary for this platform")
            return "cs", md.coSimulation.modelIdentifier
        if not info.has_me:
            raise FmuError(f"FMU file {name} has no Model Exchange interface "
                           f"(it has {'Co-Simulation' if info.has_cs else 'none'}); use interface='cs'")
        if not info.me_binary:
            raise FmuError(f"FMU file {name} has no Model Exchange binary for this platform")
        if info.number_of_event_indicators > 0:
            raise FmuError(
                f"FMU file {name} declares {info.number_of_event_indicators} event indicators (state "
                "events); the adapter's Model Exchange integrator does not locate state events, so it "
                "refuses rather than give wrong answers; use its Co-Simulation interface")
        return "me", md.modelExchange.modelIdentifier

    def _setup(self, mapping: PlantMapping, interface: str, instance_name: str, me_rtol: float) -> None:
        self.info: FmuInfo = self._extracted.info
        md = self._extracted.model_description
        kind, model_identifier = self._choose_interface(interface)
        self.interface_used: str = kind
        self._resolved = resolve_mapping(md, mapping, fmu_name=self.info.path.name)
        self.mapping = mapping
        self.input_names = self._resolved.input_names
        api = _Fmi2 if self.info.fmi_version == "2.0" else _Fmi3
        try:
            self._fmi = api(self._extracted, model_identifier, kind, instance_name, self._log)
        except Exception as exc:
            raise FmuError(f"FMU file {self.info.path.name}: loading or instantiating "
                           f"{model_identifier} failed: {exc}; {self._log.quote()}") from exc
        r = self._resolved
        n_in, n_out = len(r.input_vrs), len(r.output_vrs)
        self._n_inputs = n_in
        self._in_vr = _vr_array(r.input_vrs)
        self._in_c = (ctypes.c_double * max(n_in, 1))()
        self._in_fmu = np.ctypeslib.as_array(self._in_c)[:n_in]
        self._in_si = np.zeros(n_in)
        self._in_inv_scale = 1.0 / r.input_scale
        self._in_offset = r.input_offset
        self._in_identity = bool(np.all(r.input_scale == 1.0) and np.all(r.input_offset == 0.0))
        self._out_vr = _vr_array(r.output_vrs)
        self._out_c = (ctypes.c_double * max(n_out, 1))()
        self._out_fmu = np.ctypeslib.as_array(self._out_c)[:n_out]
        self._out_scale = r.output_scale
        self._out_offset = r.output_offset
        self._out_identity = bool(np.all(r.output_scale == 1.0) and np.all(r.output_offset == 0.0))
        # Without a unit conversion the SI outputs are the FMU's buffer itself (outputs() copies).
        self._out_si = self._out_fmu if self._out_identity else np.zeros(n_out)
        self._set_inputs_call = self._fmi.real_setter(self._in_vr, n_in, self._in_c)
        self._get_outputs_call = self._fmi.real_getter(self._out_vr, n_out, self._out_c)
        if kind == "cs":
            self._stepper: Any = _CoSimulationStepper(self._fmi, self)
        else:
            self._stepper = _ModelExchangeStepper(
                self._fmi, self, len(md.derivatives), me_rtol,
                completed_step_needed=not getattr(md.modelExchange, "completedIntegratorStepNotNeeded", False))
        self._advance = self._stepper.advance

    # errors --------------------------------------------------------------------------

    def _fail(self, what: str, *, status: int | None) -> None:
        """Raise SimulationError naming the FMU, what failed and its last log lines."""
        if status is not None and status >= 3:
            self._healthy = False
            self._fatal = self._fatal or status == 4
        raise SimulationError(f"plant FMU {self.info.model_name} ({self.info.path.name}, "
                              f"{self.interface_used.upper()}): {what}; {self._log.quote()}")

    def _call(self, what: str, function: Callable[..., Any], *args: Any) -> Any:
        try:
            return function(*args)
        except FMICallException as exc:
            self._fail(f"{what} failed: {exc.function} returned {_status_label(exc.status)}",
                       status=exc.status)
        except SimulationError:
            raise
        except Exception as exc:
            self._fail(f"{what} failed: {exc}", status=3)

    def _require_open(self) -> None:
        if self._closed:
            raise SimulationError(f"plant FMU {self.info.path.name} is closed")

    # Plant protocol --------------------------------------------------------------

    def initialize(self, t0: float) -> None:
        """Set parameters and start values, initialise at ``t0`` (s), read the outputs.

        Raises
        ------
        cosim.errors.PlantSetupError
            If the FMU rejects a parameter or start value, fails to initialise, or an
            output at ``t0`` is non-finite (naming the FMU file, the parameter and
            value or the function, the status and the FMU's log). A
            :class:`~cosim.errors.SimulationError` subclass: nothing was stepped.
        cosim.errors.SimulationError
            If the plant is closed, already initialised, or ``t0`` is not finite.
        """
        self._require_open()
        if self._initialized:
            raise SimulationError(f"plant FMU {self.info.path.name} is already initialised")
        if not math.isfinite(t0):
            raise SimulationError(f"plant FMU {self.info.path.name}: initialize(t0 = {t0!r}): "
                                  "the start time must be a finite number (s)")
        fmi = self._fmi
        try:
            for variable, value in self._resolved.parameters:
                self._call(f"setting parameter {variable.name} = {value!r}", fmi.set_parameter, variable, value)
            self._call(f"initialisation at t = {t0:.12g} s", fmi.initialize, float(t0))
            self._call(f"starting the {self.interface_used.upper()} interface at t = {t0:.12g} s",
                       self._stepper.start, float(t0))
            self._initialized = True
            self._time = float(t0)
            self._read_outputs(float(t0))
        except SimulationError as exc:
            # Nothing has been stepped: the FMU refused the values it was given (bad
            # input), which the caller must be able to tell from a failure midway.
            raise PlantSetupError(str(exc)) from exc

    def set_inputs(self, values: Sequence[float]) -> None:
        """Set the inputs (SI, ordered as ``input_names``), held over the next step."""
        try:
            if self._in_identity:
                # ctypes slice assignment refuses a sequence of another length
                self._in_c[:self._n_inputs] = values
            else:
                if len(values) != self._n_inputs:  # numpy would broadcast a single value
                    raise ValueError("wrong length")
                si = self._in_si
                si[:] = values
                np.subtract(si, self._in_offset, out=self._in_fmu)
                self._in_fmu *= self._in_inv_scale
        except (ValueError, TypeError) as exc:
            raise ValueError(f"set_inputs expects {len(self.input_names)} numbers ordered as "
                             f"{', '.join(self.input_names)}; got {values!r}") from exc
        status = self._set_inputs_call()
        if status > 1:
            self._fail(f"setting inputs {dict(zip(self.input_names, np.asarray(values).tolist()))} "
                       f"at t = {self._time:.12g} s returned {_status_label(status)}", status=status)

    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` (s), inputs held; then read the outputs at ``t + h``.

        Raises
        ------
        cosim.errors.SimulationError
            On an FMU error / discard status (naming time, status and the FMU's log),
            a non-finite output (naming the variable and time), a step size that is
            not positive, or a call on a closed or uninitialised plant.
        """
        if not self._initialized or self._closed:
            self._require_open()
            raise SimulationError(f"plant FMU {self.info.path.name}: do_step before initialize")
        if not h > 0.0 or not math.isfinite(h):
            raise SimulationError(f"plant FMU {self.info.path.name}: do_step(t = {t!r}, h = {h!r}): "
                                  "the step size h must be a finite number > 0 (s)")
        self._advance(t, h)
        t_next = t + h
        self._time = t_next
        self._read_outputs(t_next)

    def _read_outputs(self, t: float) -> None:
        status = self._get_outputs_call()
        if status > 1:
            self._fail(f"reading the outputs at t = {t:.12g} s returned {_status_label(status)}",
                       status=status)
        y = self._out_si
        if not self._out_identity:
            np.multiply(self._out_fmu, self._out_scale, out=y)
            y += self._out_offset
        # y.y is non-finite exactly when some y_i is (or it overflows): a 0.5 us test
        if not math.isfinite(y.dot(y)):
            bad = [(name, var, float(raw)) for name, var, raw, value in
                   zip(MASTER_OUTPUTS, self._resolved.output_variables, self._out_fmu, y)
                   if not math.isfinite(value)]
            if not bad:  # y.y overflowed; every output is finite
                return
            listed = ", ".join(f"{name} (FMU variable {var!r}) = {raw!r}" for name, var, raw in bad)
            self._fail(f"non-finite output at t = {t:.12g} s: {listed}", status=None)

    def outputs(self) -> np.ndarray:
        """The outputs at the current time (SI, ordered as ``output_names``), a new array."""
        return self._out_si.copy()

    @property
    def time(self) -> float:
        """The plant's current time (s); NaN before :meth:`initialize`."""
        return self._time

    @property
    def model_description(self) -> Any:
        """fmpy's parsed ``modelDescription.xml`` of the FMU."""
        return self._extracted.model_description

    def state_derivatives(self, x_fmu: np.ndarray) -> np.ndarray:
        """The FMU's state derivatives at continuous state ``x_fmu`` (FMU units, FMU state
        order), at the current time and inputs (for linearisation). The integrator's own
        state is not changed: the next :meth:`do_step` starts from it again.

        Raises
        ------
        cosim.errors.SimulationError
            If the plant does not use Model Exchange, is not initialised, or the FMU fails.
        """
        if self.interface_used != "me" or not self._initialized or self._closed:
            raise SimulationError(f"plant FMU {self.info.path.name}: state derivatives need an initialised, "
                                  f"open Model Exchange plant (interface {self.interface_used!r})")
        return self._stepper.derivatives_at(self._time, np.asarray(x_fmu, dtype=float))

    @property
    def log_lines(self) -> tuple[str, ...]:
        """The FMU's last log lines (at most 64)."""
        return tuple(self._log.lines)

    def close(self) -> None:
        """Terminate and free the FMU, remove the extraction folder; idempotent."""
        if self._closed:
            return
        self._closed = True
        fmi, self._fmi = self._fmi, None
        try:
            if fmi is not None and not self._fatal:
                if self._initialized and self._healthy:
                    try:
                        fmi.terminate()
                    except Exception as exc:  # noqa: BLE001 - closing must not raise
                        self._log.logger.warning("terminating %s failed: %s", self.info.path.name, exc)
                try:
                    fmi.free()
                except Exception as exc:  # noqa: BLE001
                    self._log.logger.warning("freeing %s failed: %s", self.info.path.name, exc)
        finally:
            if self._extracted is not None:
                self._extracted.cleanup()

    def __enter__(self) -> "FmuPlant":
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else f"t={self._time:.6g}"
        return (f"FmuPlant({self.info.path.name!r}, FMI {self.info.fmi_version}, "
                f"{getattr(self, 'interface_used', '?')}, {state})")

    # ---- native step interface (issue 10: the compiled closed loop) -------------------
    # One appended block: the master's compiled path (cosim.compiled_loop) calls the
    # FMU's C functions itself; everything it needs is handed over here.

    def native_step_interface(self) -> "NativeStepInterface | None":
        """What a compiled loop needs to step this plant without Python, or None.

        Available for an initialised, open Co-Simulation plant (FMI 2 or 3); None for
        Model Exchange (its integrator is Python code here) or a closed plant. The
        returned object holds the C function addresses of set/get-real and doStep,
        the instance pointer, value-reference buffers and the SI<->FMU affine maps;
        its methods report a failure exactly as :meth:`set_inputs` and
        :meth:`do_step` would, and :meth:`NativeStepInterface.finish` brings the
        adapter's own time and output buffer up to date after the loop.
        """
        if self._closed or not self._initialized or self.interface_used != "cs":
            return None
        return NativeStepInterface(self)


class NativeStepInterface:
    """C-level handles of an initialised Co-Simulation :class:`FmuPlant` (see its
    :meth:`~FmuPlant.native_step_interface`). Addresses are plain ints, valid while
    the plant is open."""

    def __init__(self, plant: FmuPlant) -> None:
        fmi = plant._fmi
        self._plant = plant
        self.fmi_version: int = fmi.version
        self.n_inputs: int = plant._n_inputs
        self.n_outputs: int = len(plant._out_fmu)
        address = lambda obj: ctypes.cast(obj, ctypes.c_void_p).value or 0  # noqa: E731
        self.instance: int = address(plant._fmi.component)
        self.set_real: int = address(fmi._raw_set_real)
        self.get_real: int = address(fmi._raw_get_real)
        self.do_step: int = address(fmi._raw_do_step)
        self.input_vrs: int = ctypes.addressof(plant._in_vr)
        self.output_vrs: int = ctypes.addressof(plant._out_vr)
        # SI -> FMU: (si - offset) * inv_scale; FMU -> SI: fmu * scale + offset (as the adapter)
        self.input_offset = np.array(plant._in_offset, dtype=float).reshape(self.n_inputs)
        self.input_inv_scale = np.array(plant._in_inv_scale, dtype=float).reshape(self.n_inputs)
        self.input_identity: bool = plant._in_identity
        self.output_scale = np.array(plant._out_scale, dtype=float).reshape(self.n_outputs)
        self.output_offset = np.array(plant._out_offset, dtype=float).reshape(self.n_outputs)
        self.output_identity: bool = plant._out_identity

    def fail_set_inputs(self, t: float, values: Sequence[float], status: int) -> None:
        """Raise the SimulationError :meth:`FmuPlant.set_inputs` raises for ``status``."""
        plant = self._plant
        plant._time = t
        plant._fail(f"setting inputs {dict(zip(plant.input_names, np.asarray(values).tolist()))} "
                    f"at t = {t:.12g} s returned {_status_label(status)}", status=status)

    def fail_do_step(self, t: float, h: float, status: int, *, terminate: bool = False) -> None:
        """Raise the SimulationError :meth:`FmuPlant.do_step` raises for ``status``
        (or for the FMU's request to terminate)."""
        plant = self._plant
        plant._time = t
        if terminate:
            plant._fail(f"the FMU requested to terminate the simulation in doStep from "
                        f"t = {t:.12g} s (h = {h:.6g} s)", status=None)
        reached = plant._fmi.last_successful_time() if status == 2 else None
        extra = f"; last successful time {reached:.12g} s" if reached is not None else ""
        plant._fail(f"doStep from t = {t:.12g} s (h = {h:.6g} s) returned "
                    f"{_status_label(status)}{extra}", status=status)

    def finish(self, t: float) -> None:
        """After the compiled loop stopped at ``t`` (s): the adapter's time and outputs
        (raises as :meth:`FmuPlant.do_step` for a failed read or non-finite outputs)."""
        self._plant._time = t
        self._plant._read_outputs(t)
