"""An open-loop run of any FMU: start values, an input table, a fixed communication step.

What ``cosim simulate`` steps (the job around it, isolated in a child process, is
:mod:`cosim.run.open_loop`): any FMI 2.0 / 3.0 FMU, with any variable names, no mapping
and no scenario, through this package's own calls (:class:`cosim.fmi.calls.FmiCalls`):
the FMU's own ``doStep`` in Co-Simulation, :class:`cosim.fmi.me_integrator.DormandPrinceIntegrator`
between communication points in Model Exchange.

It does what ``fmpy.simulate_fmu`` does for a Co-Simulation FMU, in the same order and
with the same arithmetic, so the two agree to rounding:

- times: start and stop from the arguments, else the model description's
  ``DefaultExperiment``, else 0 and start + 1 s; the communication step from the
  argument, else FMI 3's ``fixedInternalStepSize``, else ``DefaultExperiment.stepSize``
  (doubled while there would be more than 1000 steps), else
  :func:`fmpy.util.auto_interval`. The communication points are ``t_k = start + k step``
  up to the stop time (to ``math.isclose``); a stop time between two points gets a last,
  shorter step when the FMU can take a variable step size, else the run ends at the
  last whole step (as FMPy does);
- set-up: the start values (each converted to its variable's type) and the inputs at
  ``t_0`` are set on the instantiated FMU, then the experiment (start and stop time,
  the ``DefaultExperiment`` tolerance) and the initialisation; a start value for a
  variable FMPy would not set (a constant, a calculated variable) is refused;
- inputs (:class:`InputTable`): before each step from ``t_k``, each input takes the
  table's value at ``t_k``: linear between rows for a continuous Real input, the last
  row at or before ``t_k`` for any other (Integer, Boolean, discrete), the first row's
  before the table and the last row's after it. Unlike FMPy, a step is not cut at an
  input's time event (a repeated time in the table): the value after the event takes
  effect at the next communication point;
- recorded: the variables asked for, else the outputs, else (none) the first five
  continuous states, else the first five variables; row 0 after the initialisation,
  row k + 1 after the step from ``t_k``. Scalars of the numeric and Boolean types are
  recorded as float64 (a Boolean as 0.0 / 1.0).

A failure raises as a run's does: bad arguments (:class:`cosim.errors.UsageError`,
naming the variable, the value and what was expected, with the closest names),
a bad file (:class:`cosim.errors.FmuError`), a refused set-up
(:class:`cosim.errors.PlantSetupError`), a failure midway
(:class:`cosim.errors.SimulationError`, after the rows before it were handed out).
The FMU asking to terminate ends the run early, not as a failure: :attr:`OpenLoopRun.terminated_at`.
"""

from __future__ import annotations

import ctypes
import difflib
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import FmuError, PlantSetupError, SimulationError, UsageError
from cosim.fmi.archive import choose_interface
from cosim.fmi.calls import FmiCalls, FmuLog, open_calls, status_label, value_reference_array
from cosim.fmi.cs_step import CoSimulationStep, StepFailed
from cosim.fmi.extraction import ExtractedFmu, extract_fmu
from cosim.fmi.mapping import type_range_problem
from cosim.fmi.me_integrator import DormandPrinceIntegrator, IntegratorError

__all__ = ["InputTable", "OpenLoopRun", "OpenLoopSettings", "communication_points", "read_input_csv"]

_LOGGER = "cosim.fmi"
_REAL_TYPES = ("Real", "Float64")
_NUMERIC_TYPES = (
    "Real",
    "Integer",
    "Boolean",
    "Enumeration",
    "Float64",
    "Float32",
    "Int8",
    "UInt8",
    "Int16",
    "UInt16",
    "Int32",
    "UInt32",
    "Int64",
    "UInt64",
)
#: How many states (or variables) are recorded by default when the FMU has no output (FMPy's choice).
DEFAULT_RECORDED = 5


@dataclass(frozen=True)
class InputTable:
    """Input signals: a time column and one column per FMU input, as FMPy's input array.

    Attributes
    ----------
    time : numpy.ndarray
        Non-decreasing times (s); a time given twice is an event (the second row holds
        the value after it).
    columns : mapping of str to numpy.ndarray
        FMU variable name -> its values at ``time`` (float64).
    source : str
        Where the table came from (a file), for messages.
    """

    time: np.ndarray
    columns: Mapping[str, np.ndarray]
    source: str = "the input table"

    def __post_init__(self) -> None:
        t = np.asarray(self.time, dtype=float)
        if t.ndim != 1 or len(t) == 0:
            raise UsageError(f"{self.source}: expected at least one row of a time column")
        if not np.all(np.isfinite(t)):
            raise UsageError(f"{self.source}: time = {t[~np.isfinite(t)][0]!r}: expected finite times (s)")
        if np.any(np.diff(t) < 0):
            row = int(np.flatnonzero(np.diff(t) < 0)[0]) + 1
            raise UsageError(
                f"{self.source}: row {row + 1}: time {t[row]!r} s is before the row above ({t[row - 1]!r} s); "
                "expected times in non-decreasing order"
            )
        for name, values in self.columns.items():
            if np.asarray(values).shape != t.shape:
                raise UsageError(f"{self.source}: column {name!r} has {np.size(values)} values for {len(t)} times")

    def value_at(self, name: str, t: float, *, continuous: bool) -> float:
        """The value of ``name`` at ``t`` (s), as FMPy's ``Input.interpolate`` gives it after an event."""
        times, values = self.time, self.columns[name]
        if len(times) < 2:
            return float(values[0])
        i0 = int(np.searchsorted(times, t))
        if i0 == 0:
            return float(values[0])
        if i0 == len(times):
            return float(values[-1])
        if not continuous:
            i = i0 - 1
            while i + 1 < len(times) and (times[i + 1] < t or math.isclose(t, times[i + 1])):
                i += 1
            return float(values[i])
        if math.isclose(t, times[i0]) and i0 < len(times) - 1 and math.isclose(times[i0], times[i0 + 1]):
            while i0 < len(times) - 1 and math.isclose(times[i0], times[i0 + 1]):
                i0 += 1  # an event at t: the value after it
            return float(values[i0])
        t0, t1 = times[i0 - 1], times[i0]
        w0 = (t1 - t) / (t1 - t0)
        w1 = 1 - w0
        return float(w0 * values[i0 - 1] + w1 * values[i0])


def read_input_csv(path: str | Path) -> InputTable:
    """An input table from a CSV file: a header of names (quoted or not; the first is the
    time), then rows of numbers (``true``/``false`` taken as 1/0), as FMPy writes and reads them.

    Raises
    ------
    cosim.errors.UsageError
        The file cannot be read, has no header or no row, a row of the wrong length, a
        cell that is not a number (naming the file, the row, the column and the cell).
    """
    import csv

    source = str(path)
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = [row for row in csv.reader(handle) if row and any(cell.strip() for cell in row)]
    except OSError as exc:
        raise UsageError(f"--input-file {source}: cannot be read: {exc.strerror or exc}") from exc
    except (UnicodeDecodeError, csv.Error) as exc:
        raise UsageError(f"--input-file {source}: not a CSV file of text: {exc}") from exc
    if len(rows) < 2:
        raise UsageError(f"--input-file {source}: expected a header (time, then input names) and at least one row")
    header = [cell.strip().strip('"') for cell in rows[0]]
    if len(header) < 2:
        raise UsageError(f"--input-file {source}: the header {rows[0]!r} names no input after the time column")
    data = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise UsageError(f"--input-file {source}: row {r} has {len(row)} cells; the header has {len(header)}")
        for c, cell in enumerate(row):
            text = cell.strip().lower()
            try:
                data[r - 2, c] = {"true": 1.0, "false": 0.0}.get(text) if text in ("true", "false") else float(text)
            except ValueError:
                raise UsageError(
                    f"--input-file {source}: row {r}, column {header[c]!r}: {cell!r} is not a number"
                ) from None
    return InputTable(
        time=data[:, 0], columns={name: data[:, i] for i, name in enumerate(header[1:], start=1)}, source=source
    )


@dataclass(frozen=True)
class OpenLoopSettings:
    """What an open-loop run is asked to do (None: the FMU's default, as FMPy takes it).

    Attributes
    ----------
    start_time, stop_time : float or None
        Seconds.
    step : float or None
        The communication step (s): one row per step.
    start_values : sequence of (name, value)
        Values set before the initialisation; a text value is converted to the
        variable's type (``"true"``/``"false"`` or a number for a Boolean).
    inputs : InputTable or None
        Input signals (see the module docstring).
    output_variables : sequence of str or None
        The variables to record.
    interface : {"auto", "cs", "me"}
        Co-Simulation when the FMU has it (with a binary here), else Model Exchange.
    me_rtol : float
        Relative tolerance of the Model Exchange integrator.
    """

    start_time: float | None = None
    stop_time: float | None = None
    step: float | None = None
    start_values: Sequence[tuple[str, Any]] = ()
    inputs: InputTable | None = None
    output_variables: Sequence[str] | None = None
    interface: str = "auto"
    me_rtol: float = 1e-10


def _fmpy_interval(model_description: Any, start: float, stop: float) -> float:
    """The communication step FMPy's ``simulate_fmu`` takes for a Co-Simulation FMU when none is given."""
    from fmpy.util import auto_interval

    interval = None
    cs = model_description.coSimulation
    experiment = model_description.defaultExperiment
    if cs is not None and getattr(cs, "fixedInternalStepSize", None) is not None:
        interval = float(cs.fixedInternalStepSize)
    elif experiment is not None and experiment.stepSize is not None:
        interval = float(experiment.stepSize)
    if interval is not None:
        while (stop - start) / interval > 1000:
            interval *= 2
        return interval
    return float(auto_interval(stop - start))


def communication_points(start: float, stop: float, step: float, *, variable_step: bool) -> list[float]:
    """``t_0 .. t_n`` as FMPy's Co-Simulation loop reaches them (see the module docstring)."""
    points = [start]
    n = 0
    time = start
    while not (time > stop or math.isclose(time, stop)):
        following = start + (n + 1) * step
        if following > stop and not math.isclose(following, stop):
            if not variable_step:
                break
            following = stop
        points.append(following)
        if math.isclose(following, start + (n + 1) * step):
            n += 1
        time = following
    return points


def _closest(name: str, names: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(names), n=3, cutoff=0.6)
    return f"; did you mean {' or '.join(close)}?" if close else ""


def _settable(variable: Any) -> bool:
    """FMPy's rule (``settable_in_instantiated`` or ``settable_in_initialization_mode``)."""
    return (
        variable.causality == "input"
        or (variable.variability != "constant" and variable.initial in ("approx", "exact"))
        or (variable.causality != "parameter" and variable.variability == "tunable")
    )


def _exact_integer(value: Any) -> int | None:
    """``value`` as an integer without rounding (``"9007199254740993"`` stays that, which
    a float would not), or None when it is not one; ``"3.0"`` and ``"1e3"`` count."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int):
        return value
    try:
        return int(str(value).strip())
    except ValueError:
        pass
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(number) and number == int(number)):
        return None
    return int(number)


def _converted(fmu_name: str, variable: Any, value: Any, *, fmi2: bool) -> Any:
    """A start value as its variable's type, or a UsageError saying what was expected."""
    kind = variable.type
    where = f"--start-values {variable.name} {value!r}"
    if kind == "String":
        return str(value)
    if kind == "Boolean":
        text = str(value).strip().lower()
        if isinstance(value, bool):
            return value
        if text in ("true", "1", "1.0"):
            return True
        if text in ("false", "0", "0.0"):
            return False
        raise UsageError(f"{fmu_name}: {where}: {variable.name} is a Boolean; expected true or false")
    if kind in _REAL_TYPES or kind == "Float32":
        try:
            return float(value)
        except (TypeError, ValueError):
            raise UsageError(f"{fmu_name}: {where}: {variable.name} is a {kind}; expected a number") from None
    if kind in _NUMERIC_TYPES:  # the integer types and Enumeration
        integer = _exact_integer(value)
        if integer is None:
            raise UsageError(f"{fmu_name}: {where}: {variable.name} is an {kind}; expected an integer")
        # ctypes would wrap a value past the C type (4294967300 reaches an Int32 as 4)
        if kind == "Enumeration":  # an FMI 2 Enumeration is an Integer, an FMI 3 one an Int64
            kind = "Integer" if fmi2 else "Int64"
        problem = type_range_problem(variable.name, kind, integer)
        if problem is not None:
            raise UsageError(f"{fmu_name}: {where}: {problem}")
        return integer
    raise UsageError(f"{fmu_name}: {where}: {variable.name} is of type {kind}, which cosim simulate does not set")


def _fmpy_function(calls: FmiCalls, prefix: str, variable: Any) -> Callable[..., Any]:
    """fmpy's ``setX``/``getX`` of the variable's type (Enumeration: Integer / Int64)."""
    kind = variable.type
    if kind == "Enumeration":
        kind = "Integer" if calls.version == 2 else "Int64"
    return getattr(calls.fmu, prefix + kind)


class OpenLoopRun:
    """An FMU set up for an open-loop run: checked, resolved, instantiated; :meth:`run` steps it.

    Parameters
    ----------
    fmu_path : str or Path
    settings : OpenLoopSettings
    logger : logging.Logger, optional
        Receives the FMU's log (default ``logging.getLogger("cosim.fmi")``).

    Attributes
    ----------
    columns : tuple of str
        ``("time", *recorded variable names)``.
    times : list of float
        The communication points ``t_0 .. t_n`` (s): one row each.
    interface_used : {"cs", "me"}
    terminated_at : float or None
        Set by :meth:`run` when the FMU asked to end the simulation (s).
    warning_count : int
        The FMU's warnings (log lines and calls of status Warning).
    """

    def __init__(self, fmu_path: str | Path, settings: OpenLoopSettings, *, logger: logging.Logger | None = None):
        self.settings = settings
        self.terminated_at: float | None = None
        self._calls: FmiCalls | None = None
        self._initialized = False
        self._time = math.nan
        self._log = FmuLog(logger or logging.getLogger(_LOGGER), clock=lambda: self._time)
        self._extracted: ExtractedFmu = extract_fmu(fmu_path)
        try:
            self._resolve()
        except BaseException:
            self.close()
            raise

    # set-up ------------------------------------------------------------------------

    def _resolve(self) -> None:
        extracted, settings = self._extracted, self.settings
        self.info = info = extracted.info
        md = extracted.model_description
        name = info.path.name
        if settings.interface not in ("auto", "cs", "me"):
            raise UsageError(f"interface = {settings.interface!r}: expected 'auto', 'cs' or 'me'")
        self.interface_used, self._model_identifier = choose_interface(info, md, settings.interface)
        variables = {v.name: v for v in md.modelVariables}
        self._variables = variables
        experiment = md.defaultExperiment
        start = settings.start_time
        if start is None:
            start = experiment.startTime if experiment is not None and experiment.startTime is not None else 0.0
        start = float(start)
        stop = settings.stop_time
        if stop is None:
            stop = experiment.stopTime if experiment is not None and experiment.stopTime is not None else start + 1.0
        stop = float(stop)
        if not (math.isfinite(start) and math.isfinite(stop) and stop > start):
            raise UsageError(
                f"{name}: --start-time {start!r} s, --stop-time {stop!r} s: expected finite times, stop > start"
            )
        step = settings.step if settings.step is not None else _fmpy_interval(md, start, stop)
        if not (math.isfinite(step) and step > 0):
            raise UsageError(f"{name}: --step {step!r}: expected a number of seconds > 0")
        self.start_time, self.stop_time, self.step = start, stop, float(step)
        tolerance = experiment.tolerance if experiment is not None else None
        self._tolerance = float(tolerance) if tolerance is not None else None
        variable_step = self.interface_used == "me" or bool(
            getattr(md.coSimulation, "canHandleVariableCommunicationStepSize", False)
        )
        self.times = communication_points(start, stop, self.step, variable_step=variable_step)
        if len(self.times) < 2:
            raise UsageError(
                f"{name}: --step {self.step!r} s is longer than stop - start = {stop - start!r} s, and the FMU "
                "cannot take a shorter last step; choose a step that fits"
            )
        self._start_values = []
        for var_name, value in settings.start_values:
            variable = variables.get(var_name)
            if variable is None:
                raise UsageError(
                    f"{name}: --start-values {var_name} {value!r}: the FMU has no variable {var_name!r}"
                    + _closest(var_name, list(variables))
                )
            if not _settable(variable):
                raise UsageError(
                    f"{name}: --start-values {var_name} {value!r}: {var_name} is a {variable.variability} "
                    f"{variable.causality} with initial = {variable.initial!r}, which takes no start value "
                    "(expected an input, a parameter, or a variable with initial exact or approx)"
                )
            fmi2 = md.fmiVersion.startswith("2")
            self._start_values.append((variable, _converted(name, variable, value, fmi2=fmi2)))
        self._inputs: list[tuple[Any, bool]] = []
        if settings.inputs is not None:
            for column in settings.inputs.columns:
                variable = variables.get(column)
                if variable is None or not (variable.causality == "input" or variable.variability == "tunable"):
                    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
                    what = "no variable" if variable is None else f"a {variable.causality}, not an input,"
                    raise UsageError(
                        f"{settings.inputs.source}: column {column!r}: the FMU {name} has {what} {column!r}"
                        + _closest(column, inputs)
                        + f" (its inputs: {', '.join(inputs) or 'none'})"
                    )
                if variable.type not in _NUMERIC_TYPES or getattr(variable, "dimensions", None):
                    raise UsageError(
                        f"{settings.inputs.source}: column {column!r}: input of type {variable.type}, "
                        "which cosim simulate does not set (expected a scalar number or Boolean)"
                    )
                continuous = variable.type in (*_REAL_TYPES, "Float32") and variable.variability not in (
                    "discrete",
                    "tunable",
                )
                self._inputs.append((variable, continuous))
        self._recorded = self._recorded_variables(md, name)
        self.columns = ("time", *(v.name for v in self._recorded))

    def _recorded_variables(self, md: Any, name: str) -> list[Any]:
        wanted = self.settings.output_variables
        variables = self._variables
        if wanted:
            missing = [n for n in wanted if n not in variables]
            if missing:
                raise UsageError(
                    f"{name}: --output-variables {missing[0]}: the FMU has no variable {missing[0]!r}"
                    + _closest(missing[0], list(variables))
                )
            chosen = [variables[n] for n in dict.fromkeys(wanted)]
        else:
            chosen = [v for v in md.modelVariables if v.causality == "output"]
            if not chosen:
                chosen = [d.variable.derivative for d in md.derivatives][:DEFAULT_RECORDED]
            if not chosen:
                chosen = list(md.modelVariables)[:DEFAULT_RECORDED]
        chosen = [v for v in chosen if v.name != "time"]  # "time" is the first column
        for variable in chosen:
            if variable.type not in _NUMERIC_TYPES or getattr(variable, "dimensions", None):
                raise UsageError(
                    f"{name}: {variable.name} is of type {variable.type}"
                    + (" (an array)" if getattr(variable, "dimensions", None) else "")
                    + ", which cosim simulate does not record; choose scalar numeric or Boolean variables "
                    "with --output-variables"
                )
        return chosen

    # running -----------------------------------------------------------------------

    def _fail(self, what: str) -> SimulationError:
        return SimulationError(
            f"FMU {self.info.model_name} ({self.info.path.name}, {self.interface_used.upper()}): {what}; "
            f"{self._log.quote()}"
        )

    def _set(self, variable: Any, value: Any, what: str) -> None:
        calls = self._calls
        assert calls is not None
        from fmpy.fmi1 import FMICallException

        try:
            _fmpy_function(calls, "set", variable)([variable.valueReference], [value])
        except FMICallException as exc:
            raise self._fail(f"{what}: {exc.function} returned {status_label(exc.status)}") from exc

    def _apply_inputs(self, t: float) -> None:
        table = self.settings.inputs
        if table is None:
            return
        for variable, continuous in self._inputs:
            value: Any = table.value_at(variable.name, t, continuous=continuous)
            if variable.type == "Boolean":
                value = bool(value)
            elif not continuous and variable.type not in (*_REAL_TYPES, "Float32"):
                value = round(value)
            self._set(variable, value, f"setting input {variable.name} = {value!r} at t = {t:.12g} s")

    def _row_reader(self) -> Callable[[float], list[float]]:
        calls = self._calls
        assert calls is not None
        reals = [v for v in self._recorded if v.type in _REAL_TYPES]
        others = [v for v in self._recorded if v.type not in _REAL_TYPES]
        vrs = value_reference_array([v.valueReference for v in reals])
        buffer = (ctypes.c_double * max(len(reals), 1))()
        get_reals = calls.real_getter(vrs, len(reals), buffer) if reals else None
        getters = [(v, _fmpy_function(calls, "get", v)) for v in others]
        order = {v.name: i for i, v in enumerate(self._recorded)}
        real_slots = [order[v.name] + 1 for v in reals]
        other_slots = [order[v.name] + 1 for v in others]
        width = len(self._recorded) + 1

        def read(t: float) -> list[float]:
            from fmpy.fmi1 import FMICallException

            row = [t] * width
            if get_reals is not None:
                status = get_reals()
                if status == 1:
                    self._log.warn("reading the outputs", f"reading the outputs at t = {t:.12g} s returned Warning")
                elif status:
                    raise self._fail(
                        f"reading the recorded variables at t = {t:.12g} s returned {status_label(status)}"
                    )
                for slot, value in zip(real_slots, buffer, strict=True):
                    row[slot] = value
            for slot, (variable, getter) in zip(other_slots, getters, strict=True):
                try:
                    row[slot] = float(getter([variable.valueReference])[0])
                except FMICallException as exc:
                    raise self._fail(
                        f"reading {variable.name} at t = {t:.12g} s: {exc.function} returned {status_label(exc.status)}"
                    ) from exc
            return row

        return read

    def run(
        self,
        on_row: Callable[[int, list[float]], None],
        *,
        on_stage: Callable[[str], None] | None = None,
    ) -> int:
        """Set up, initialise and step the FMU; ``on_row(k, row)`` for each row as it is read
        (``row`` = time, then the recorded values). Returns the number of rows.

        ``on_stage("initialisation")`` before the FMU is set up, ``on_stage("simulation")``
        once row 0 is read. A failure raises after the rows before it were handed out.
        """
        stage = on_stage or (lambda _name: None)
        stage("initialisation")
        t0 = self.times[0]
        self._time = t0
        try:
            self._calls = calls = open_calls(
                self._extracted, self._model_identifier, self.interface_used, instance_name="simulate", log=self._log
            )
        except Exception as exc:
            raise FmuError(
                f"FMU file {self.info.path.name}: loading or instantiating {self._model_identifier} failed: {exc}; "
                f"{self._log.quote()}"
            ) from exc
        stepper: Any
        try:
            for variable, value in self._start_values:
                self._set(variable, value, f"setting the start value {variable.name} = {value!r}")
            self._apply_inputs(t0)
            try:
                calls.initialize(t0, stop_time=self.stop_time, tolerance=self._tolerance)
            except Exception as exc:
                raise self._fail(f"the initialisation at t = {t0:.12g} s failed: {exc}") from exc
            self._initialized = True
            md = self._extracted.model_description
            if self.interface_used == "cs":
                stepper = CoSimulationStep(calls, self._log)
            else:
                log = self._log
                stepper = DormandPrinceIntegrator(
                    calls,
                    len(md.derivatives),
                    self.settings.me_rtol,
                    completed_step_needed=not getattr(md.modelExchange, "completedIntegratorStepNotNeeded", False),
                    on_warning=lambda what, t: log.warn("integrator", what, time=t),
                )
            try:
                stepper.start(t0)
            except (IntegratorError, StepFailed) as exc:
                raise self._fail(f"starting the Model Exchange interface at t = {t0:.12g} s failed: {exc}") from exc
            read = self._row_reader()
            first = read(t0)
        except SimulationError as exc:
            raise PlantSetupError(str(exc)) from exc
        on_row(0, first)
        stage("simulation")
        times = self.times
        for k in range(len(times) - 1):
            t = times[k]
            self._time = t
            self._apply_inputs(t)
            try:
                stepper.advance(t, times[k + 1] - t)
            except (IntegratorError, StepFailed) as exc:
                if exc.terminated_at is not None:
                    self.terminated_at = exc.terminated_at
                    return k + 1
                raise self._fail(str(exc)) from exc
            self._time = times[k + 1]
            on_row(k + 1, read(times[k + 1]))
        return len(times)

    @property
    def warning_count(self) -> int:
        return self._log.warning_count

    def close(self) -> None:
        """Terminate and free the FMU (once initialised), remove the extraction folder; idempotent."""
        calls, self._calls = self._calls, None
        try:
            if calls is not None:
                try:
                    if self._initialized:
                        calls.terminate()
                except Exception as exc:  # closing must not raise
                    self._log.logger.warning("terminating %s failed: %s", self.info.path.name, exc)
                try:
                    calls.free()
                except Exception as exc:
                    self._log.logger.warning("freeing %s failed: %s", self.info.path.name, exc)
        finally:
            self._extracted.cleanup()

    def __enter__(self) -> OpenLoopRun:
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()
