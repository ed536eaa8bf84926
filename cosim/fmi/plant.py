"""The plant adapter: any FMI 2.0 / 3.0 FMU, Co-Simulation or Model Exchange, as a Plant.

:class:`FmuPlant` implements :class:`cosim.plant.Plant`; the master never branches on
the FMI version or the interface: the version is hidden behind
:class:`cosim.fmi.calls.FmiCalls`, the interface behind one ``advance(t, h)``
(the FMU's own ``doStep``, or :class:`cosim.fmi.me_integrator.DormandPrinceIntegrator`).
The call sequence and what ``do_step`` guarantees are in :mod:`cosim.fmi`.

Units
-----
For outputs ``SI = scale * fmu_value + offset``; for inputs
``fmu_value = (SI - offset) / scale`` (see :class:`cosim.fmi.SignalMap`). Parameters
are set in the FMU's own units, unconverted.

Speed (2-core machine, our FMU, h = 1 ms)
-----------------------------------------
Measured as one ``set_inputs`` + ``do_step`` + ``outputs`` round trip: Co-Simulation
about 4.5 us with the FMU's own ``doStep`` at about 1-2 us (so about 3 us added by
the adapter: three ctypes calls over preallocated buffers, the unit conversion, and
the finiteness check of the outputs); Model Exchange about 100 us on a loaded
machine (about 7 derivative evaluations per step, each three ctypes calls, with the
Dormand-Prince arithmetic in C). The compiled closed loop
(:mod:`cosim.loop.compiled`) makes none of these Python calls: it steps CS and ME
plants alike through :meth:`FmuPlant.native_step_interface`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal, NoReturn

import numpy as np
from fmpy.fmi1 import FMICallException

from cosim.errors import FmuError, PlantSetupError, PlantTerminated, SimulationError
from cosim.fmi.archive import FmuInfo, choose_interface
from cosim.fmi.buffers import SignalBuffers
from cosim.fmi.calls import FmiCalls, FmuLog, FmuWarning, open_calls, status_label
from cosim.fmi.cs_step import CoSimulationStep, StepFailed
from cosim.fmi.extraction import ExtractedFmu, extract_fmu, forget_shared_extraction
from cosim.fmi.mapping import PlantMapping, resolve_mapping
from cosim.fmi.me_integrator import DormandPrinceIntegrator, IntegratorError
from cosim.fmi.native import NativeStepInterface
from cosim.fmi.zip_checks import ArchiveLimits
from cosim.plant import MASTER_OUTPUTS

__all__ = ["FmuPlant"]

_DEFAULT_LOGGER = "cosim.fmi"
# A library does not print: FMU messages reach the user through the errors' text,
# or through logging once the application configures a handler.
logging.getLogger(_DEFAULT_LOGGER).addHandler(logging.NullHandler())


class FmuPlant:
    """An FMU (FMI 2.0 or 3.0, CS or ME) as a :class:`cosim.plant.Plant`.

    Parameters
    ----------
    fmu_path : str or Path
        The ``.fmu`` file; checked with :func:`cosim.fmi.extract_fmu`.
    mapping : PlantMapping, optional
        Master signals -> FMU variables; default :meth:`PlantMapping.default` (our
        CartPendulum FMU).
    interface : {"auto", "cs", "me"}, keyword-only
        ``"auto"`` uses Co-Simulation when the FMU has it (with a binary), else Model
        Exchange integrated by this adapter.
    instance_name : str, keyword-only
        FMU instance name (appears in the FMU's log).
    logger : logging.Logger, optional, keyword-only
        Receives the FMU's log messages (default ``logging.getLogger("cosim.fmi")``);
        the last lines are also quoted in errors.
    me_rtol : float, keyword-only
        Relative tolerance of the Model Exchange integrator (default 1e-10); the
        absolute tolerance of each state is ``me_rtol * nominal``.
    archive_limits : ArchiveLimits, optional, keyword-only
        Caps on the archive's uncompressed size, entry count and compression ratio
        (default ``ArchiveLimits()``: 2 GiB, 10 000 entries, 200:1).
    shared_extraction : bool, keyword-only
        Load the FMU from the process's one extraction folder of this file
        (``extract_fmu(..., shared=True)``), as a run's linearisation and its plant do,
        and a sweep's samples one after another: the archive is checked and unpacked
        once. Default False: a private folder, removed by :meth:`close`. A plant whose
        FMU reported a fatal error, or could not be freed, retires the shared folder.

    Attributes
    ----------
    input_names : tuple of str
        The mapped master inputs, in :data:`cosim.plant.MASTER_INPUTS` order.
    output_names : tuple of str
        :data:`cosim.plant.MASTER_OUTPUTS`.
    info : cosim.fmi.FmuInfo
    interface_used : {"cs", "me"}
    mapping : PlantMapping

    Raises
    ------
    cosim.errors.FmuError
        Bad file, no binary, no such interface, an ME-only FMU with state events, a
        binary that does not load (with the loader's message).
    cosim.errors.MappingError
        A mapped name that does not fit the FMU, or a parameter / start value outside
        the variable's declared min/max (before anything is loaded).
    """

    output_names: tuple[str, ...] = MASTER_OUTPUTS

    def __init__(
        self,
        fmu_path: str | Path,
        mapping: PlantMapping | None = None,
        *,
        interface: Literal["auto", "cs", "me"] = "auto",
        instance_name: str = "plant",
        logger: logging.Logger | None = None,
        me_rtol: float = 1e-10,
        archive_limits: ArchiveLimits | None = None,
        shared_extraction: bool = False,
    ):
        self._closed = False
        self._retire_extraction = False
        self._fmi: FmiCalls | None = None
        self._extracted: ExtractedFmu | None = None
        self._healthy = True
        self._fatal = False
        self._terminated = False
        self._steppable = False  # initialised, open, no Error/Fatal, not terminated
        self._initialized = False
        #: The plant time (s), in a cell that a compiled loop writes too while it steps
        #: the FMU (cosim.fmi.native): the FMU's log messages are stamped from it.
        self.time_cell = np.array([math.nan])
        if interface not in ("auto", "cs", "me"):
            raise ValueError(f"interface must be 'auto', 'cs' or 'me', got {interface!r}")
        if not (isinstance(me_rtol, float) and 0.0 < me_rtol < 1e-2):
            raise ValueError(f"me_rtol must be a float in (0, 0.01), got {me_rtol!r}")
        # During a step the plant time is still the step's start: the time a warning gets.
        self._log = FmuLog(logger or logging.getLogger(_DEFAULT_LOGGER), clock=self._clock)
        mapping = PlantMapping.default() if mapping is None else mapping
        self._extracted = extract_fmu(fmu_path, limits=archive_limits, shared=shared_extraction)
        try:
            self._setup(mapping, interface, instance_name, me_rtol)
        except BaseException:
            self._retire_extraction = True  # e.g. a binary that does not load: no use keeping it
            self.close()
            raise

    def _clock(self) -> float:
        return float(self.time_cell[0])

    # set-up ------------------------------------------------------------------------

    def _setup(self, mapping: PlantMapping, interface: str, instance_name: str, me_rtol: float) -> None:
        assert self._extracted is not None
        self.info: FmuInfo = self._extracted.info
        md = self._extracted.model_description
        kind, model_identifier = choose_interface(self.info, md, interface)
        self.interface_used: str = kind
        self._resolved = resolve_mapping(md, mapping, fmu_name=self.info.path.name)
        self.mapping = mapping
        self.input_names = self._resolved.input_names
        try:
            self._fmi = open_calls(self._extracted, model_identifier, kind, instance_name=instance_name, log=self._log)
        except Exception as exc:
            raise FmuError(
                f"FMU file {self.info.path.name}: loading or instantiating "
                f"{model_identifier} failed: {exc}; {self._log.quote()}"
            ) from exc
        #: The value buffers the FMU calls read and write (shared with a compiled loop).
        self.buffers = b = SignalBuffers.for_mapping(self._resolved)
        self._set_inputs_call = self._fmi.real_setter(b.input_vrs, b.n_inputs, b.inputs_c)
        self._get_outputs_call = self._fmi.real_getter(b.output_vrs, b.n_outputs, b.outputs_c)
        self._integrator: DormandPrinceIntegrator | None = None
        if kind == "cs":
            self._stepper: Any = CoSimulationStep(self._fmi, self._log)
        else:
            log = self._log
            self._integrator = DormandPrinceIntegrator(
                self._fmi,
                len(md.derivatives),
                me_rtol,
                completed_step_needed=not getattr(md.modelExchange, "completedIntegratorStepNotNeeded", False),
                on_warning=lambda what, t: log.warn("integrator", what, time=t),
            )
            self._stepper = self._integrator
        self._advance = self._stepper.advance

    # errors --------------------------------------------------------------------------

    def _fail(self, what: str, *, status: int | None) -> NoReturn:
        """Raise SimulationError naming the FMU, what failed and its last log lines.

        After Error the FMU is not stepped again; after Fatal no FMI function is
        called again, not even terminate or free (FMI 2.0.4 2.1.3, FMI 3.0 2.2.4).
        """
        if status is not None and status >= 3:
            self._healthy = self._steppable = False
            self._fatal = self._fatal or status == 4
        raise SimulationError(
            f"plant FMU {self.info.model_name} ({self.info.path.name}, "
            f"{self.interface_used.upper()}): {what}; {self._log.quote()}"
        )

    def raise_step_failure(self, exc: IntegratorError | StepFailed, t: float) -> NoReturn:
        """The step from ``t`` (s) failed with ``exc``: raise what :meth:`do_step` raises for
        it (:class:`~cosim.errors.PlantTerminated` for a terminate request, else
        :class:`~cosim.errors.SimulationError`), the plant marked as not steppable."""
        if exc.terminated_at is not None:
            self._terminated = True
            self._steppable = False
            raise PlantTerminated(
                f"plant FMU {self.info.model_name} ({self.info.path.name}, {self.interface_used.upper()}) "
                f"terminated the simulation at t = {exc.terminated_at:.12g} s: {exc}; {self._log.quote()}",
                time=exc.terminated_at,
                last_output_time=t,
            )
        self._fail(str(exc), status=exc.status)

    def _call(self, what: str, function: Callable[..., Any], *args: Any) -> Any:
        try:
            return function(*args)
        except FMICallException as exc:
            self._fail(f"{what} failed: {exc.function} returned {status_label(exc.status)}", status=exc.status)
        except (IntegratorError, StepFailed) as exc:
            if exc.terminated_at is not None:
                self._terminated = True
            self._fail(f"{what} failed: {exc}", status=exc.status)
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
            raise SimulationError(
                f"plant FMU {self.info.path.name}: initialize(t0 = {t0!r}): the start time must be a finite number (s)"
            )
        fmi = self._fmi
        assert fmi is not None
        try:
            for variable, value in self._resolved.parameters:
                self._call(f"setting parameter {variable.name} = {value!r}", fmi.set_parameter, variable, value)
            self._call(f"initialisation at t = {t0:.12g} s", fmi.initialize, float(t0))
            self._call(
                f"starting the {self.interface_used.upper()} interface at t = {t0:.12g} s",
                self._stepper.start,
                float(t0),
            )
            self._initialized = True
            self.time_cell[0] = float(t0)
            self._steppable = True
            self._read_outputs(float(t0))
        except SimulationError as exc:
            # Nothing has been stepped: the FMU refused the values it was given (bad
            # input), which the caller must be able to tell from a failure midway.
            raise PlantSetupError(str(exc)) from exc

    def set_inputs(self, values: Sequence[float] | np.ndarray) -> None:
        """Set the inputs (SI, ordered as ``input_names``), held over the next step."""
        b = self.buffers
        try:
            if b.input_identity:
                # ctypes slice assignment refuses a sequence of another length; it takes
                # any sequence of floats, though typeshed declares list only
                b.inputs_c[: b.n_inputs] = values
            else:
                if len(values) != b.n_inputs:  # numpy would broadcast a single value
                    raise ValueError("wrong length")
                si, fmu = b.inputs_si, b.inputs_fmu
                si[:] = values
                np.subtract(si, b.input_offset, out=fmu)
                fmu *= b.input_inv_scale
        except (ValueError, TypeError) as exc:
            raise ValueError(
                f"set_inputs expects {len(self.input_names)} numbers ordered as "
                f"{', '.join(self.input_names)}; got {values!r}"
            ) from exc
        status = self._set_inputs_call()
        if status:  # one test on the OK path
            self.inputs_status(status, values)

    def inputs_status(self, status: int, values: Sequence[float] | np.ndarray) -> None:
        """Setting the inputs ``values`` (SI) returned ``status`` (not OK): a Warning is
        counted, anything worse raises :class:`~cosim.errors.SimulationError`."""
        t = self.time
        if status == 1:
            self._log.warn("setting inputs", f"setting inputs at t = {t:.12g} s returned Warning")
        else:
            self._fail(
                f"setting inputs {dict(zip(self.input_names, np.asarray(values).tolist(), strict=True))} "
                f"at t = {t:.12g} s returned {status_label(status)}",
                status=status,
            )

    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` (s), inputs held; then read the outputs at ``t + h``.

        Raises
        ------
        cosim.errors.SimulationError
            On an FMU error / discard status (naming time, status and the FMU's log),
            a non-finite output (naming the variable and time), a step size that is
            not positive, or a call on a closed or uninitialised plant, or after the
            FMU reported Error or Fatal.
        cosim.errors.PlantTerminated
            When the FMU asks to end the simulation (FMI 2 Discard with
            ``fmi2Terminated``, FMI 3 ``terminateSimulation``, or a terminate request
            in the Model Exchange event handling), with the time it reached; the
            outputs are not read. A Warning status does not raise: it is counted in
            :attr:`warning_count` and kept in :attr:`warnings`.
        """
        if not self._steppable:
            self._require_open()
            if not self._initialized:
                raise SimulationError(f"plant FMU {self.info.path.name}: do_step before initialize")
            raise SimulationError(
                f"plant FMU {self.info.path.name}: do_step after the FMU "
                f"{'terminated the simulation' if self._terminated else 'reported an error'}"
                "; it is not stepped again"
            )
        if not h > 0.0 or not math.isfinite(h):
            raise SimulationError(
                f"plant FMU {self.info.path.name}: do_step(t = {t!r}, h = {h!r}): "
                "the step size h must be a finite number > 0 (s)"
            )
        try:
            self._advance(t, h)
        except (IntegratorError, StepFailed) as exc:
            self.raise_step_failure(exc, t)
        t_next = t + h
        self.time_cell[0] = t_next
        self._read_outputs(t_next)

    def complete_step(self, t: float, h: float, status: int) -> np.ndarray:
        """A compiled loop's doStep from ``t`` over ``h`` (s) returned ``status`` (not OK, or OK
        with a terminate request), Co-Simulation: handled as :meth:`do_step` handles it (a
        warning counted, or SimulationError / PlantTerminated); if the step stands, the
        outputs at ``t + h`` are read and returned (SI, a new array)."""
        try:
            self._stepper.after_step(t, h, status)
        except StepFailed as exc:
            self.raise_step_failure(exc, t)
        t_next = t + h
        self.time_cell[0] = t_next
        self._read_outputs(t_next)
        return self.outputs()

    def _read_outputs(self, t: float) -> None:
        self.check_outputs(t, self._get_outputs_call())

    def check_outputs(self, t: float, status: int) -> None:
        """The outputs' status and values just read into the FMU buffer at ``t`` (s): a
        Warning counted; an error status or a non-finite output raises
        :class:`~cosim.errors.SimulationError` naming the variables."""
        if status:  # one test on the OK path
            if status == 1:
                self._log.warn("reading the outputs", f"reading the outputs at t = {t:.12g} s returned Warning", time=t)
            else:
                self._fail(f"reading the outputs at t = {t:.12g} s returned {status_label(status)}", status=status)
        b = self.buffers
        b.outputs_to_si()
        y = b.outputs_si
        # y.y is non-finite exactly when some y_i is (or it overflows): a 0.5 us test
        if not math.isfinite(y.dot(y)):
            bad = [
                (name, var, float(raw))
                for name, var, raw, value in zip(
                    MASTER_OUTPUTS, self._resolved.output_variables, b.outputs_fmu, y, strict=True
                )
                if not math.isfinite(value)
            ]
            if not bad:  # y.y overflowed; every output is finite
                return
            listed = ", ".join(f"{name} (FMU variable {var!r}) = {raw!r}" for name, var, raw in bad)
            self._fail(f"non-finite output at t = {t:.12g} s: {listed}", status=None)

    def outputs(self) -> np.ndarray:
        """The outputs at the current time (SI, ordered as ``output_names``), a new array."""
        return self.buffers.outputs_si.copy()

    # inspection ------------------------------------------------------------------

    @property
    def time(self) -> float:
        """The plant's current time (s); NaN before :meth:`initialize`."""
        return float(self.time_cell[0])

    @property
    def model_description(self) -> Any:
        """fmpy's parsed ``modelDescription.xml`` of the FMU."""
        assert self._extracted is not None
        return self._extracted.model_description

    @property
    def extraction_dir(self) -> Path:
        """The temporary folder the FMU is unpacked into (a private one is removed by :meth:`close`)."""
        assert self._extracted is not None
        return self._extracted.directory

    @property
    def provenance(self) -> dict[str, Any]:
        """Where the plant comes from, for run metadata: a new dict of plain values.

        Keys: every field of :class:`cosim.fmi.FmuInfo` (``path`` as a string,
        ``sha256``, ``model_name``, ``fmi_version``, ``guid``, the interfaces and
        platforms, ...), plus ``file_name`` (the ``.fmu`` file's name) and
        ``interface_used`` (``"cs"`` or ``"me"``).
        """
        fields = {
            k: (str(v) if isinstance(v, Path) else list(v) if isinstance(v, tuple) else v)
            for k, v in dataclasses.asdict(self.info).items()
        }
        return {"file_name": self.info.path.name, **fields, "interface_used": self.interface_used}

    def read_variables(self, names: Sequence[str]) -> dict[str, float]:
        """Read Real/Float64 FMU variables by name, in FMU units (not for the hot path).

        Raises
        ------
        KeyError
            Naming a variable that does not exist or is not Real/Float64.
        cosim.errors.SimulationError
            If the plant is closed or the FMU fails the call.
        """
        self._require_open()
        variables = {v.name: v for v in self.model_description.modelVariables}
        bad = [n for n in names if n not in variables or variables[n].type not in ("Real", "Float64")]
        if bad:
            raise KeyError(f"{self.info.path.name} has no Real/Float64 variable(s) {', '.join(map(repr, bad))}")
        fmi = self._fmi
        assert fmi is not None
        values = self._call(
            "reading variables " + ", ".join(names), fmi.get_reals, [variables[n].valueReference for n in names]
        )
        return dict(zip(names, (float(v) for v in values), strict=True))

    def state_derivatives(self, x_fmu: np.ndarray) -> np.ndarray:
        """The FMU's state derivatives at continuous state ``x_fmu`` (FMU units, FMU state
        order), at the current time and inputs (for linearisation). The integrator's own
        state is not changed: the next :meth:`do_step` starts from it again.

        Raises
        ------
        cosim.errors.SimulationError
            If the plant does not use Model Exchange, is not initialised, or the FMU fails.
        """
        if self._integrator is None or not self._initialized or self._closed:
            raise SimulationError(
                f"plant FMU {self.info.path.name}: state derivatives need an initialised, "
                f"open Model Exchange plant (interface {self.interface_used!r})"
            )
        integrator = self._integrator
        return self._call(
            f"evaluating the derivatives at t = {self.time:.12g} s",
            integrator.derivatives_at,
            self.time,
            np.asarray(x_fmu, dtype=float),
        )

    def outputs_at(self, x_fmu: np.ndarray) -> np.ndarray:
        """The outputs (SI, ordered as ``output_names``) at continuous state ``x_fmu`` (FMU
        units, FMU state order), at the current time and inputs: the output map, for
        linearising an FMU whose outputs are computed from its states. The FMU's states
        are set to ``x_fmu`` (and its derivatives evaluated there, as an FMU may compute
        its outputs with them); the integrator's own state is not changed, so the next
        :meth:`do_step` starts from it again, and :meth:`outputs` holds these values
        until then.

        Raises
        ------
        cosim.errors.SimulationError
            As :meth:`state_derivatives`, or for a non-finite output.
        """
        self.state_derivatives(x_fmu)
        self._read_outputs(self.time)
        return self.outputs()

    def native_step_interface(self) -> Any:
        """What a compiled loop needs to step this plant without Python, or None.

        A :class:`cosim.fmi.native.NativeStepInterface` for an initialised, open,
        steppable plant (FMI 2 or 3; Co-Simulation, or Model Exchange, whose
        Dormand-Prince steps the loop then runs compiled); None for a plant that
        cannot be stepped.
        """
        if not self._steppable or self._fmi is None:
            return None
        return NativeStepInterface(self)

    @property
    def fmi_calls(self) -> FmiCalls:
        """The FMU's calls (:class:`cosim.fmi.calls.FmiCalls`) while the plant is open."""
        if self._fmi is None:
            raise SimulationError(f"plant FMU {self.info.path.name} is closed")
        return self._fmi

    @property
    def integrator(self) -> DormandPrinceIntegrator | None:
        """The Model Exchange integrator, or None in Co-Simulation."""
        return self._integrator

    @property
    def warnings(self) -> tuple[FmuWarning, ...]:
        """The FMU's warnings so far (the first 1000): log lines of status Warning and
        calls that returned Warning, each with the plant time (see :class:`cosim.fmi.FmuWarning`)."""
        return tuple(self._log.warnings)

    @property
    def warning_count(self) -> int:
        """How many warnings the FMU gave in all (also past the 1000 kept)."""
        return self._log.warning_count

    @property
    def log_lines(self) -> tuple[str, ...]:
        """The FMU's last log lines (at most 64)."""
        return tuple(self._log.lines)

    def terminate(self) -> None:
        """End the simulation (``fmi2Terminate`` / ``fmi3Terminate``) but keep the instance.

        :meth:`close` frees it later. A run terminates the FMU as soon as its loop
        ends and frees it only after its result folder is written, so an FMU that
        crashes in ``fmi2FreeInstance`` cannot take a complete result with it.
        Idempotent; nothing is called after a Fatal status or on an unhealthy instance.
        """
        if self._closed or getattr(self, "_terminated", False):
            return
        self._terminated = True
        self._steppable = False
        fmi = self._fmi
        if fmi is not None and not self._fatal and self._initialized and self._healthy:
            try:
                fmi.terminate()
            except Exception as exc:  # ending must not raise
                self._log.logger.warning("terminating %s failed: %s", self.info.path.name, exc)

    def close(self) -> None:
        """Terminate (unless :meth:`terminate` did) and free the FMU, remove the extraction folder; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._steppable = False
        fmi, self._fmi = self._fmi, None
        freed = fmi is None
        try:
            if fmi is not None and not self._fatal:
                if self._initialized and self._healthy and not getattr(self, "_terminated", False):
                    try:
                        fmi.terminate()
                    except Exception as exc:  # closing must not raise
                        self._log.logger.warning("terminating %s failed: %s", self.info.path.name, exc)
                try:
                    fmi.free()
                    freed = True
                except Exception as exc:
                    self._log.logger.warning("freeing %s failed: %s", self.info.path.name, exc)
        finally:
            if self._extracted is not None:
                if self._extracted.shared and (not freed or self._retire_extraction):
                    # its library may stay loaded in an unknown state: no later plant loads it
                    forget_shared_extraction(self._extracted.info.path)
                self._extracted.cleanup()

    def __enter__(self) -> FmuPlant:
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else f"t={self.time:.6g}"
        info = getattr(self, "info", None)
        name = info.path.name if info is not None else "?"
        version = info.fmi_version if info is not None else "?"
        return f"FmuPlant({name!r}, FMI {version}, {getattr(self, 'interface_used', '?')}, {state})"
