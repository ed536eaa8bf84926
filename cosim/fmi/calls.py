"""The FMI 2 / FMI 3 calls behind one written protocol.

:class:`FmiCalls` is what :class:`cosim.fmi.FmuPlant` needs from one loaded,
instantiated FMU; :class:`Fmi2Calls` and :class:`Fmi3Calls` implement it over fmpy, so
nothing above this module branches on the FMI version. :class:`ModelExchangeCalls`
is the part the Model Exchange integrator (:mod:`cosim.fmi.me_integrator`) uses.

Status convention: every call that returns a status returns the FMI status as an
``int`` (0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal, 5 Pending); calls made through
fmpy's wrappers raise ``fmpy.fmi1.FMICallException`` on a status above Warning,
which the adapter turns into the project's errors.

Hot-path calls (set the inputs, get the outputs, ``doStep``, the ME derivative
evaluation) are handed out as zero-argument callables over preallocated ctypes
buffers (partials of the raw ctypes functions): no Python-side conversion per call.

fmpy's classes come through :func:`cosim.fmi.fmpy_loading.fmpy_class`.
"""

from __future__ import annotations

import ctypes
import itertools
import logging
import math
import os
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any, Protocol

from cosim.fmi.extraction import ExtractedFmu
from cosim.fmi.fmpy_loading import fmpy_class
from cosim.fmi.mapping import type_range_problem

__all__ = [
    "Fmi2Calls",
    "Fmi3Calls",
    "FmiCalls",
    "FmuLog",
    "FmuWarning",
    "ModelExchangeCalls",
    "open_calls",
    "status_label",
    "value_reference_array",
]

_STATUS_LABELS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_LOG_LINES_KEPT = 64
_LOG_LINES_QUOTED = 8
_WARNINGS_KEPT = 1000


def status_label(status: int) -> str:
    """The FMI name of a status code: ``"OK"``, ``"Warning"``, ... ``"Pending"``."""
    return _STATUS_LABELS[status] if 0 <= status < len(_STATUS_LABELS) else f"status {status}"


def value_reference_array(vrs: Sequence[int]) -> Any:
    """A ctypes ``uint32`` array of value references (length at least 1)."""
    return (ctypes.c_uint32 * max(len(vrs), 1))(*vrs)


@dataclass(frozen=True)
class FmuWarning:
    """One warning of the FMU.

    Attributes
    ----------
    time : float
        The plant time (s) when it came: the start of the step it came in, or the
        start time during set-up (NaN before initialisation).
    source : str
        ``"log"`` for a log message of status Warning, else the call that returned
        the status Warning (e.g. ``"doStep"``, ``"setting inputs"``).
    message : str
        The log line, or what the call was.
    """

    time: float
    source: str
    message: str

    def to_dict(self) -> dict[str, object]:
        return {"time": self.time, "source": self.source, "message": self.message}


class FmuLog:
    """Receives the FMU's log messages and warnings: keeps the last lines, forwards them.

    Parameters
    ----------
    logger : logging.Logger
        Receives every line (DEBUG for OK, WARNING for Warning, ERROR above).
    clock : callable, optional, keyword-only
        Returns the plant time (s) stamped on a warning; asked only when one comes,
        so that the hot path pays nothing for it. Default: NaN.

    Attributes
    ----------
    lines : collections.deque of str
        The last 64 lines, formatted ``"[Status] category: message"``.
    count : int
        Number of lines received in all.
    warnings : list of FmuWarning
        The first 1000 warnings (log lines of status Warning and calls that returned
        Warning), in order.
    warning_count : int
        All warnings, also those past the first 1000.
    """

    def __init__(self, logger: logging.Logger, *, clock: Callable[[], float] | None = None):
        self.lines: deque[str] = deque(maxlen=_LOG_LINES_KEPT)
        self.logger = logger
        self.count = 0
        self._clock = clock or (lambda: float("nan"))
        self.warnings: list[FmuWarning] = []
        self.warning_count = 0

    def add(self, status: int, category: bytes | None, message: bytes | None) -> None:
        """Record one message as the FMU's logger callback received it."""
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        label = status_label(status)
        line = f"[{label}] {cat}: {text}" if cat else f"[{label}] {text}"
        self.lines.append(line)
        self.count += 1
        level = logging.DEBUG if status == 0 else logging.WARNING if status == 1 else logging.ERROR
        self.logger.log(level, "%s", line)
        if status == 1:
            self.warn("log", line)

    def warn(self, source: str, message: str, *, time: float | None = None) -> None:
        """Count one warning and keep it (the first 1000).

        A call that returns Warning right after the FMU logged a Warning-status line
        at the same time is one warning, not two: the call's entry takes the log line
        as its explanation (``"doStep ... returned Warning: [Warning] ..."``). "The same
        time" allows for rounding: the log clock may read t_(k-1) + h where the call
        names t_k = t0 + k h.
        """
        when = self._clock() if time is None else time
        pending, self._pending_log_warning = getattr(self, "_pending_log_warning", None), None
        if source != "log" and pending is not None and math.isclose(pending[0], when, rel_tol=1e-9, abs_tol=1e-12):
            index, line = pending[1], pending[2]
            if index is not None:
                self.warnings[index] = FmuWarning(when, source, f"{message}: {line}")
            return
        self.warning_count += 1
        index = None
        if len(self.warnings) < _WARNINGS_KEPT:
            index = len(self.warnings)
            self.warnings.append(FmuWarning(when, source, message))
        if source == "log":
            self._pending_log_warning = (when, index, message)

    def quote(self) -> str:
        """The last 8 lines as one string for an error message."""
        if not self.lines:
            return "the FMU logged nothing"
        return "FMU log: " + " | ".join(list(self.lines)[-_LOG_LINES_QUOTED:])


class ModelExchangeCalls(Protocol):
    """The FMI calls a Model Exchange integrator needs, with FMI-version-free signatures."""

    def time_setter(self) -> Callable[[float], int]:
        """A callable ``set_time(t) -> status``."""

    def states_setter(self, buffer: Any, n: int) -> Callable[[], int]:
        """A callable that sets the ``n`` continuous states from ``buffer`` (ctypes doubles)."""

    def derivatives_getter(self, pointer: Any, n: int) -> Callable[[], int]:
        """A callable that writes the ``n`` state derivatives to ``pointer`` (``POINTER(c_double)``)."""

    def event_iteration(self) -> tuple[bool, float | None]:
        """Iterate the discrete states to convergence: ``(terminate requested, next event time or None)``."""

    def enter_event_mode(self) -> None: ...

    def enter_continuous_time_mode(self) -> None: ...

    def get_states(self, buffer: Any, n: int) -> None:
        """Write the ``n`` continuous states to ``buffer``."""

    def get_nominals(self, buffer: Any, n: int) -> None:
        """Write the ``n`` nominal values of the continuous states to ``buffer``."""

    def completed_integrator_step(self) -> tuple[int, bool, bool]:
        """``(status, enter event mode, terminate requested)``."""


class FmiCalls(ModelExchangeCalls, Protocol):
    """Everything :class:`cosim.fmi.FmuPlant` calls on one instantiated FMU.

    Set-up: :meth:`set_parameter` for each parameter / start value, then
    :meth:`initialize`. Stepping: the setter/getter callables and, for
    Co-Simulation, :meth:`do_step` with :meth:`terminate_requested`, and
    :meth:`discard_is_terminate` and :meth:`last_successful_time` after a Discard;
    for Model Exchange the :class:`ModelExchangeCalls`. End: :meth:`terminate`, :meth:`free`.
    """

    version: int
    #: fmpy's FMU object (``FMU2Slave``, ``FMU3Model``, ...): its typed ``setX`` / ``getX``
    #: for the variable types the hot path does not use (an open-loop run's other inputs).
    fmu: Any

    def real_setter(self, vrs: Any, n: int, values: Any) -> Callable[[], int]:
        """A callable setting ``n`` Real/Float64 variables ``vrs`` from the ctypes buffer ``values``."""

    def real_getter(self, vrs: Any, n: int, values: Any) -> Callable[[], int]:
        """A callable reading ``n`` Real/Float64 variables ``vrs`` into the ctypes buffer ``values``."""

    def get_reals(self, vrs: Sequence[int]) -> list[float]:
        """Read Real/Float64 variables by value reference (not for the hot path)."""

    def set_parameter(self, variable: Any, value: Any) -> None:
        """Set one parameter or start value (fmpy ``ModelVariable``) before initialisation."""

    def initialize(self, t0: float, *, stop_time: float | None = None, tolerance: float | None = None) -> None:
        """Set up the experiment at ``t0`` (and its stop time and tolerance when given), enter
        and exit initialisation mode."""

    def do_step(self, t: float, h: float) -> int:
        """Co-Simulation: one ``doStep`` from ``t`` over ``h``; returns the status."""

    def terminate_requested(self) -> bool:
        """After a ``doStep`` that returned OK or Warning: did the FMU ask to end the
        simulation? (FMI 3 ``terminateSimulation``; always False in FMI 2.) Cheap."""

    def discard_is_terminate(self) -> bool:
        """After a ``doStep`` that returned Discard: does the FMU ask to end the simulation?
        (FMI 2 ``fmi2GetBooleanStatus(fmi2Terminated)``, FMI 3 ``terminateSimulation``.)"""

    def last_successful_time(self) -> float | None:
        """After a discarded ``doStep``: the time the FMU reached, if it tells."""

    def native_handles(self) -> dict[str, int]:
        """The C addresses a compiled loop calls (see :mod:`cosim.fmi.native`)."""

    def terminate(self) -> None: ...

    def free(self) -> None: ...


def _checked_parameter(variable: Any, value: Any) -> Any:
    """``value`` as it may go to ``variable`` through ctypes, which wraps an integer past its
    C type silently: out of the FMI type's range raises ValueError instead (the mapping
    refuses it earlier, :func:`cosim.fmi.mapping.resolve_mapping`; this is for any other caller)."""
    problem = type_range_problem(variable.name, variable.type, value)
    if problem is not None:
        raise ValueError(problem)
    return value


class _FmpyCalls:
    """What FMI 2 and FMI 3 share through fmpy's wrappers of the same name."""

    fmu: Any
    component: Any
    _raw_set_time: Any
    _raw_set_states: Any
    _raw_get_derivatives: Any

    def time_setter(self) -> Callable[[float], int]:
        return partial(self._raw_set_time, self.component)

    def states_setter(self, buffer: Any, n: int) -> Callable[[], int]:
        return partial(self._raw_set_states, self.component, buffer, n)

    def derivatives_getter(self, pointer: Any, n: int) -> Callable[[], int]:
        return partial(self._raw_get_derivatives, self.component, pointer, n)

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


def _address(obj: Any) -> int:
    return ctypes.cast(obj, ctypes.c_void_p).value or 0


_FMI2_LOGS: dict[int, FmuLog] = {}
_FMI2_ENV_IDS = itertools.count(1)
_FMI2_LOGGER: Any = None


def _fmi2_dispatch_log(env: Any, _instance: Any, status: int, category: bytes, message: bytes) -> None:
    log = _FMI2_LOGS.get(int(env or 0))
    if log is not None:
        log.add(status, category, message)


def _fmi2_process_logger() -> Any:
    """The one FMI 2 logger callback of the process (see :class:`Fmi2Calls`), made once, never freed."""
    global _FMI2_LOGGER
    if _FMI2_LOGGER is None:
        from fmpy import fmi2

        _FMI2_LOGGER = fmi2.fmi2CallbackLoggerTYPE(_fmi2_dispatch_log)
    return _FMI2_LOGGER


class Fmi2Calls(_FmpyCalls):
    """:class:`FmiCalls` for an FMI 2.0 FMU (``kind`` ``"cs"`` or ``"me"``), instantiated."""

    def free(self) -> None:
        try:
            super().free()
        finally:
            _FMI2_LOGS.pop(self._env_id, None)  # after the free: its last messages still count

    def __init__(self, extracted: ExtractedFmu, model_identifier: str, kind: str, instance_name: str, log: FmuLog):
        from fmpy import fmi2
        from fmpy.logging import addLoggerProxy

        self.version = 2
        self._kind = kind
        self._fmi2 = fmi2
        cls = fmpy_class(fmi2.FMU2Slave if kind == "cs" else fmi2.FMU2Model)
        self.fmu = cls(
            guid=extracted.model_description.guid,
            unzipDirectory=str(extracted.directory),
            modelIdentifier=model_identifier,
            instanceName=instance_name,
        )

        # fmpy's native proxy (which formats the variadic FMI 2 message) keeps ONE Python
        # logger for the whole process: the last one registered. So every instance goes
        # through one logger that lives as long as the process, and finds its own log by
        # its componentEnvironment; an instance freed earlier (e.g. the FMU the mapping
        # plausibility check linearised) can no longer leave the proxy a dead callback.
        self._env_id = next(_FMI2_ENV_IDS)
        _FMI2_LOGS[self._env_id] = log
        callbacks = fmi2.fmi2CallbackFunctions()
        callbacks.logger = _fmi2_process_logger()
        callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
        callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
        callbacks.componentEnvironment = ctypes.c_void_p(self._env_id)
        addLoggerProxy(ctypes.byref(callbacks))
        self._callbacks = callbacks  # kept alive for the FMU's lifetime
        self.fmu.instantiate(callbacks=callbacks, loggingOn=False)
        self.component = self.fmu.component
        f = self.fmu._functions  # noqa: SLF001 - fmpy keeps its table of FMI functions private; raw calls need it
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

    def get_reals(self, vrs: Sequence[int]) -> list[float]:
        return list(self.fmu.getReal(list(vrs)))

    def native_handles(self) -> dict[str, int]:
        """C addresses for a compiled loop (see :mod:`cosim.fmi.native`), valid while the
        FMU is instantiated: ``instance``, ``set_real``, ``get_real`` (fmi2SetReal,
        fmi2GetReal) and, in Co-Simulation, ``do_step`` (fmi2DoStep); in Model Exchange
        ``set_time``, ``set_states``, ``get_derivatives``, ``completed_step``
        (fmi2SetTime, fmi2SetContinuousStates, fmi2GetDerivatives,
        fmi2CompletedIntegratorStep) and ``enter_event``, ``terminate``: the addresses
        of the two fmi2Boolean outputs of the latter that :meth:`completed_integrator_step`
        reads."""
        handles = {
            "instance": _address(self.component),
            "set_real": _address(self._raw_set_real),
            "get_real": _address(self._raw_get_real),
        }
        if self._kind == "cs":
            return {**handles, "do_step": _address(self._raw_do_step)}
        return {
            **handles,
            "set_time": _address(self._raw_set_time),
            "set_states": _address(self._raw_set_states),
            "get_derivatives": _address(self._raw_get_derivatives),
            "completed_step": _address(self._raw_completed_step),
            "enter_event": ctypes.addressof(self._enter_event),
            "terminate": ctypes.addressof(self._terminate),
        }

    def set_parameter(self, variable: Any, value: Any) -> None:
        vr = [variable.valueReference]
        value = _checked_parameter(variable, value)
        if variable.type == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        elif variable.type == "Integer":
            self.fmu.setInteger(vr, [int(value)])
        else:
            self.fmu.setReal(vr, [float(value)])

    def initialize(self, t0: float, *, stop_time: float | None = None, tolerance: float | None = None) -> None:
        self.fmu.setupExperiment(tolerance=tolerance, startTime=t0, stopTime=stop_time)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def do_step(self, t: float, h: float) -> int:
        return self._raw_do_step(self.component, t, h, 1)

    def terminate_requested(self) -> bool:
        # An FMI 2 CS FMU asks for the end only through a Discard (then fmi2Terminated).
        return False

    def discard_is_terminate(self) -> bool:
        # fmi2Terminated is asked for after a Discard only (FMI 2.0.4, 4.2.3).
        try:
            return bool(self.fmu.getBooleanStatus(self._fmi2.fmi2Terminated))
        except Exception:  # an FMU may not implement the status query
            return False

    def last_successful_time(self) -> float | None:
        try:
            return float(self.fmu.getRealStatus(self._fmi2.fmi2LastSuccessfulTime))
        except Exception:  # an FMU may not implement the status query
            return None

    def event_iteration(self) -> tuple[bool, float | None]:
        while True:
            info = self.fmu.newDiscreteStates()
            if info[1]:  # terminateSimulation
                return True, None
            if not info[0]:  # newDiscreteStatesNeeded
                return False, (info[5] if info[4] else None)

    def completed_integrator_step(self) -> tuple[int, bool, bool]:
        status = self._raw_completed_step(
            self.component, 1, ctypes.byref(self._enter_event), ctypes.byref(self._terminate)
        )
        return status, bool(self._enter_event.value), bool(self._terminate.value)


class Fmi3Calls(_FmpyCalls):
    """:class:`FmiCalls` for an FMI 3.0 FMU (``kind`` ``"cs"`` or ``"me"``), instantiated."""

    def __init__(self, extracted: ExtractedFmu, model_identifier: str, kind: str, instance_name: str, log: FmuLog):
        from fmpy import fmi3

        self.version = 3
        self._kind = kind
        cls = fmpy_class(fmi3.FMU3Slave if kind == "cs" else fmi3.FMU3Model)
        self.fmu = cls(
            guid=extracted.model_description.guid,
            unzipDirectory=str(extracted.directory),
            modelIdentifier=model_identifier,
            instanceName=instance_name,
        )

        def on_log(_env: Any, status: int, category: bytes, message: bytes) -> None:
            log.add(status, category, message)

        self.fmu.instantiate(loggingOn=False, logMessage=on_log)
        self.component = self.fmu.component
        f = self.fmu._functions  # noqa: SLF001 - fmpy keeps its table of FMI functions private; raw calls need it
        self._raw_set_real = f["fmi3SetFloat64"]
        self._raw_get_real = f["fmi3GetFloat64"]
        self._flag_a = ctypes.c_bool(False)
        self._flag_b = ctypes.c_bool(False)
        self._flag_c = ctypes.c_bool(False)
        self._last_time = ctypes.c_double(0.0)
        if kind == "cs":
            self._raw_do_step = f["fmi3DoStep"]
            self._step_out = (
                ctypes.byref(self._flag_a),
                ctypes.byref(self._flag_b),
                ctypes.byref(self._flag_c),
                ctypes.byref(self._last_time),
            )
        else:
            self._raw_set_time = f["fmi3SetTime"]
            self._raw_set_states = f["fmi3SetContinuousStates"]
            self._raw_get_derivatives = f["fmi3GetContinuousStateDerivatives"]
            self._raw_completed_step = f["fmi3CompletedIntegratorStep"]

    def real_setter(self, vrs: Any, n: int, values: Any) -> Callable[[], int]:
        return partial(self._raw_set_real, self.component, vrs, n, values, n)

    def real_getter(self, vrs: Any, n: int, values: Any) -> Callable[[], int]:
        return partial(self._raw_get_real, self.component, vrs, n, values, n)

    def get_reals(self, vrs: Sequence[int]) -> list[float]:
        return list(self.fmu.getFloat64(list(vrs)))

    def native_handles(self) -> dict[str, int]:
        """As :meth:`Fmi2Calls.native_handles` (fmi3SetFloat64, fmi3GetFloat64,
        fmi3DoStep), plus the addresses of the four doStep output arguments this object
        reads afterwards (``event_needed``, ``terminate``, ``early_return``: C bool;
        ``last_time``: double), so that :meth:`terminate_requested`,
        :meth:`discard_is_terminate` and :meth:`last_successful_time` see a compiled
        loop's doStep as their own. In Model Exchange: as :meth:`Fmi2Calls.native_handles`
        (fmi3SetTime, fmi3SetContinuousStates, fmi3GetContinuousStateDerivatives,
        fmi3CompletedIntegratorStep, its two bool outputs)."""
        handles = {
            "instance": _address(self.component),
            "set_real": _address(self._raw_set_real),
            "get_real": _address(self._raw_get_real),
        }
        if self._kind != "cs":  # fmi3SetTime, ..., fmi3CompletedIntegratorStep and its bool outputs
            return {
                **handles,
                "set_time": _address(self._raw_set_time),
                "set_states": _address(self._raw_set_states),
                "get_derivatives": _address(self._raw_get_derivatives),
                "completed_step": _address(self._raw_completed_step),
                "enter_event": ctypes.addressof(self._flag_a),
                "terminate": ctypes.addressof(self._flag_b),
            }
        return {
            **handles,
            "do_step": _address(self._raw_do_step),
            "event_needed": ctypes.addressof(self._flag_a),
            "terminate": ctypes.addressof(self._flag_b),
            "early_return": ctypes.addressof(self._flag_c),
            "last_time": ctypes.addressof(self._last_time),
        }

    def set_parameter(self, variable: Any, value: Any) -> None:
        vr = [variable.valueReference]
        value = _checked_parameter(variable, value)
        kind = variable.type
        if kind == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        elif kind == "Int32":
            self.fmu.setInt32(vr, [int(value)])
        elif kind == "Int64":
            self.fmu.setInt64(vr, [int(value)])
        else:
            self.fmu.setFloat64(vr, [float(value)])

    def initialize(self, t0: float, *, stop_time: float | None = None, tolerance: float | None = None) -> None:
        self.fmu.enterInitializationMode(tolerance=tolerance, startTime=t0, stopTime=stop_time)
        self.fmu.exitInitializationMode()

    def do_step(self, t: float, h: float) -> int:
        return self._raw_do_step(self.component, t, h, True, *self._step_out)

    def terminate_requested(self) -> bool:
        return bool(self._flag_b.value)

    def discard_is_terminate(self) -> bool:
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
        status = self._raw_completed_step(self.component, True, ctypes.byref(self._flag_a), ctypes.byref(self._flag_b))
        return status, bool(self._flag_a.value), bool(self._flag_b.value)


def open_calls(
    extracted: ExtractedFmu, model_identifier: str, kind: str, *, instance_name: str, log: FmuLog
) -> FmiCalls:
    """Load the FMU's binary and instantiate it: the :class:`FmiCalls` of its FMI version.

    The process's working directory is restored afterwards, whether loading worked
    or not: fmpy changes into the binary's folder to load it and does not change back
    when the load fails, and that folder is deleted with the extraction folder.

    Raises
    ------
    Exception
        Whatever fmpy raises (a library that does not load, a missing function, an
        instantiation that returns NULL); the adapter wraps it in
        :class:`cosim.errors.FmuError` with the loader's message.
    """
    api = Fmi2Calls if extracted.info.fmi_version == "2.0" else Fmi3Calls
    saved = os.getcwd()
    try:
        return api(extracted, model_identifier, kind, instance_name, log)
    finally:
        if os.getcwd() != saved:
            os.chdir(saved)
