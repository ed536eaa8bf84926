"""The C-level handles of an initialised :class:`cosim.fmi.FmuPlant` (CS or ME) for a compiled loop.

A compiled loop (:mod:`cosim.loop.compiled`) calls the FMU's set-real and get-real C
functions itself, on the plant's own value-reference and value buffers, and advances
the plant either with the FMU's own doStep (Co-Simulation) or, in Model Exchange,
with ``cosim_me_advance`` (``csrc/me_step.c``): the plant's Dormand-Prince integrator
in C, working on the integrator's own state, stage and derivative buffers
and calling the FMU's set-time / set-continuous-states / get-derivatives /
completed-integrator-step functions by address. The loop itself does not know which
(:attr:`NativeStepInterface.interface` selects the step inside the kernel).

Whenever a set-real, doStep or get-real call returns anything but OK (or an FMI 3
FMU asks to end the simulation, or an output may be non-finite), the loop stops and
hands the status to this interface, which runs the plant's own status handling on
it: the same warnings counted (with the same times), the same
:class:`~cosim.errors.SimulationError` or :class:`~cosim.errors.PlantTerminated`,
the same state of the plant afterwards (Error and Fatal remembered, no call after
Fatal). Inside a Model Exchange step, whatever the plain step does not cover (a
status other than OK, an event, a terminate request, see ``csrc/me_step.h``)
is handed back at once through a ctypes callback to the integrator's own code
(:meth:`~cosim.fmi.me_integrator.DormandPrinceIntegrator.handle_compiled_stop`); an
exception raised there is kept and re-raised by :meth:`NativeStepInterface.step_status`
as ``FmuPlant.do_step`` raises it. So the compiled loop reports exactly what the
Python loop reports.

The plant time: :attr:`NativeStepInterface.time_cell` is the plant's own time cell
(``FmuPlant.time_cell``); the loop writes ``t + h`` into it before reading the outputs
of the step from ``t``, as ``FmuPlant.do_step`` does, and the FMU's log messages are
stamped from it. :meth:`NativeStepInterface.begin` and :meth:`~NativeStepInterface.end`
bracket the loop (and hand the integrator's time, step size and next time event to the
kernel and back). The interface reads the plant only through its public
:class:`NativePlant` protocol.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence
from typing import NoReturn, Protocol

import numpy as np

from cosim.fmi.buffers import SignalBuffers
from cosim.fmi.calls import FmiCalls
from cosim.fmi.compiled_step import HAND_BACK_TYPE, MeStepRecord, me_advance_address
from cosim.fmi.cs_step import StepFailed
from cosim.fmi.me_integrator import DormandPrinceIntegrator, IntegratorError

__all__ = ["NativePlant", "NativeStepInterface"]


class NativePlant(Protocol):
    """What the interface needs of the plant (:class:`cosim.fmi.FmuPlant` has it)."""

    buffers: SignalBuffers
    time_cell: np.ndarray
    interface_used: str

    @property
    def fmi_calls(self) -> FmiCalls: ...

    @property
    def integrator(self) -> DormandPrinceIntegrator | None: ...

    def inputs_status(self, status: int, values: Sequence[float]) -> None: ...

    def raise_step_failure(self, exc: IntegratorError | StepFailed, t: float) -> NoReturn: ...

    def complete_step(self, t: float, h: float, status: int) -> np.ndarray: ...

    def check_outputs(self, t: float, status: int) -> None: ...

    def outputs(self) -> np.ndarray: ...


class NativeStepInterface:
    """See the module docstring; made by :meth:`cosim.fmi.FmuPlant.native_step_interface`.

    Attributes
    ----------
    fmi_version : int
        2 or 3 (the argument lists of the C functions differ).
    interface : {"cs", "me"}
        How the plant advances: the FMU's doStep, or the ME integrator.
    handles : dict of str to int
        C addresses: ``instance``, ``set_real``, ``get_real``; in Co-Simulation
        ``do_step`` and for FMI 3 ``event_needed``, ``terminate``, ``early_return``,
        ``last_time`` (the doStep output arguments the plant reads afterwards); in
        Model Exchange ``set_time``, ``set_states``, ``get_derivatives``,
        ``completed_step`` (0 when the FMU declares it not needed), ``enter_event``,
        ``terminate`` (see :meth:`cosim.fmi.Fmi2Calls.native_handles`).
    n_inputs, n_outputs : int
    input_vrs, output_vrs : int
        Addresses of the value-reference arrays (uint32).
    inputs_fmu, outputs_fmu : ndarray
        The plant's own value buffers in FMU units (what the C calls read and write).
    input_offset, input_inv_scale, output_scale, output_offset : ndarray
        ``fmu = (si - offset) * inv_scale`` for inputs, ``si = fmu * scale + offset``
        for outputs, as the plant computes them.
    input_identity, output_identity : bool
        No conversion at all (the plant then copies values unchanged).
    time_cell : ndarray, shape (1,)
        The plant's own time cell, which the compiled loop writes as it steps.
    me_step : MeStepRecord or None
        Model Exchange: the record of the C step (``cosim_me_advance``, whose address is
        ``me_advance``) over the FMU's functions and the integrator's buffers; None in
        Co-Simulation.
    states, stage_states, derivatives, abs_tolerances, me_cells : ndarray
        Model Exchange: the integrator's state x, stage state xs (the buffer its
        set-states call reads), stage derivatives K (7 x n), absolute tolerances,
        and the cells time / carried step size / next time event / rtol (NaN: none);
        empty arrays of the same kinds in Co-Simulation.
    """

    def __init__(self, plant: NativePlant) -> None:
        calls = plant.fmi_calls
        buffers = plant.buffers
        self._plant = plant
        self.fmi_version: int = calls.version
        self.handles: dict[str, int] = calls.native_handles()
        self.n_inputs: int = buffers.n_inputs
        self.n_outputs: int = buffers.n_outputs
        self.input_vrs: int = ctypes.addressof(buffers.input_vrs)
        self.output_vrs: int = ctypes.addressof(buffers.output_vrs)
        self.inputs_fmu: np.ndarray = buffers.inputs_fmu
        self.outputs_fmu: np.ndarray = buffers.outputs_fmu
        self.input_offset = buffers.input_offset
        self.input_inv_scale = buffers.input_inv_scale
        self.input_identity: bool = buffers.input_identity
        self.output_scale = buffers.output_scale
        self.output_offset = buffers.output_offset
        self.output_identity: bool = buffers.output_identity
        self.time_cell = plant.time_cell
        self.interface: str = plant.interface_used
        self._integrator = plant.integrator
        self._pending: BaseException | None = None
        self.states = self.stage_states = self.abs_tolerances = self.me_cells = np.zeros(0)
        self.derivatives = np.zeros((7, 0))
        #: Model Exchange: the C step's record and ``cosim_me_advance``'s address (None, 0 in Co-Simulation)
        self.me_step: MeStepRecord | None = None
        self.me_advance = 0
        if self._integrator is not None:
            self._set_up_model_exchange(self._integrator)

    def _set_up_model_exchange(self, integrator: DormandPrinceIntegrator) -> None:
        handles = self.handles
        self.states = integrator.x
        self.stage_states = integrator.stage_states
        self.derivatives = integrator.stage_derivatives
        self.abs_tolerances = integrator.abs_tolerances
        self.me_cells = np.array([integrator.time, math.nan, math.nan, integrator.rtol])
        # kept alive as long as this interface: the step calls it by address
        self._hand_back_callback = HAND_BACK_TYPE(self._hand_back)
        self.me_step = MeStepRecord(
            fmi_version=self.fmi_version,
            n_states=integrator.n,
            instance=handles["instance"],
            set_time=handles["set_time"],
            set_states=handles["set_states"],
            get_derivatives=handles["get_derivatives"],
            completed_step=handles["completed_step"] if integrator.completed_step_needed else None,
            enter_event=handles["enter_event"],
            terminate=handles["terminate"],
            hand_back=self._hand_back_callback,
            x=self.states.ctypes.data,
            xs=self.stage_states.ctypes.data,
            K=self.derivatives.ctypes.data,
            atol=self.abs_tolerances.ctypes.data,
            cells=self.me_cells.ctypes.data,
        )
        self.me_advance = me_advance_address()

    def _hand_back(self, what: int, status: int, t: float, aux: float) -> int:
        """The ME kernel's callback: the integrator's own handling; 1 (and the exception
        kept for :meth:`step_status`) when it raised. Never lets an exception into C."""
        integrator = self._integrator
        assert integrator is not None
        try:
            integrator.handle_compiled_stop(what, status, t, aux)
            return 0
        except BaseException as exc:  # re-raised by step_status, as do_step would raise it
            self._pending = exc
            return 1
        finally:
            following = integrator.next_event
            self.me_cells[2] = math.nan if following is None else following

    def begin(self) -> None:
        """The compiled loop starts: the ME integrator's time, step size and next event
        are the kernel's cells from now (the plant time is the shared time cell already)."""
        integrator = self._integrator
        if integrator is not None:
            cells = self.me_cells
            cells[0] = integrator.time
            cells[1] = math.nan if integrator.step_size is None else integrator.step_size
            cells[2] = math.nan if integrator.next_event is None else integrator.next_event

    def end(self) -> None:
        """The compiled loop stopped (returned or raised): the integrator takes its cells
        back, and the plant's SI outputs are those of the FMU buffer (without a new FMU call)."""
        integrator = self._integrator
        if integrator is not None:
            time, step, following = self.me_cells[:3].tolist()
            integrator.time = time
            integrator.step_size = None if math.isnan(step) else step
            integrator.next_event = None if math.isnan(following) else following
        self._plant.buffers.outputs_to_si()

    def inputs_status(self, status: int, values: Sequence[float]) -> None:
        """Setting the inputs ``values`` (SI, plant order) returned ``status`` (not OK):
        a warning counted, or the plant's SimulationError."""
        self._plant.inputs_status(status, values)

    def step_status(self, t: float, h: float, status: int) -> np.ndarray:
        """The step from ``t`` over ``h`` did not end as a plain OK: as ``FmuPlant.do_step``
        from there. Co-Simulation: the doStep returned ``status`` (or OK with a
        terminate request): a warning counted, or SimulationError / PlantTerminated.
        Model Exchange: the kernel's step stopped on what the integrator raised in a
        hand-back, which is raised as ``do_step`` raises it. If the step stands, the
        outputs at ``t + h`` are read as the plant reads them and returned (SI, a new array)."""
        plant = self._plant
        if self._integrator is not None:
            exc, self._pending = self._pending, None
            if exc is None:
                exc = IntegratorError(f"the compiled Model Exchange step from t = {t:.12g} s stopped with no cause")
            if isinstance(exc, IntegratorError):
                plant.raise_step_failure(exc, t)
            raise exc
        return plant.complete_step(t, h, status)

    def outputs_status(self, status: int) -> np.ndarray:
        """Reading the outputs returned ``status`` or gave a value that may be
        non-finite: as the plant checks them (a warning counted, or SimulationError);
        returns the SI outputs (a new array) if they stand."""
        plant = self._plant
        plant.check_outputs(float(self.time_cell[0]), status)
        return plant.outputs()
