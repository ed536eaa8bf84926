"""The C-level handles of an initialised Co-Simulation :class:`cosim.fmi.FmuPlant`.

A compiled loop (:mod:`cosim.compiled_loop`) calls the FMU's set-real, doStep and
get-real C functions itself, on the plant's own value-reference and value buffers.
Whenever one of those calls returns anything but OK (or an FMI 3 FMU asks to end
the simulation, or an output may be non-finite), the loop stops and hands the
status to this interface, which runs the plant's own status handling on it: the
same warnings counted (with the same times), the same
:class:`~cosim.errors.SimulationError` or :class:`~cosim.errors.PlantTerminated`,
the same state of the plant afterwards (Error and Fatal remembered, no call after
Fatal). So the compiled loop reports exactly what the Python loop reports.

The plant time: while the loop runs, :attr:`NativeStepInterface.time_cell` holds
what ``FmuPlant.time`` would hold (the loop writes ``t + h`` into it before reading
the outputs of the step from ``t``, as ``FmuPlant.do_step`` does), and the FMU's log
messages are stamped from it. :meth:`NativeStepInterface.begin` and
:meth:`~NativeStepInterface.end` bracket the loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from cosim.fmi.plant import FmuPlant

__all__ = ["NativeStepInterface"]


class NativeStepInterface:
    """See the module docstring; made by :meth:`cosim.fmi.FmuPlant.native_step_interface`.

    Attributes
    ----------
    fmi_version : int
        2 or 3 (the argument lists of the C functions differ).
    handles : dict of str to int
        C addresses: ``instance``, ``set_real``, ``get_real``, ``do_step`` and for
        FMI 3 ``event_needed``, ``terminate``, ``early_return``, ``last_time`` (the
        doStep output arguments the plant reads afterwards).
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
        The plant time while a compiled loop runs.
    """

    def __init__(self, plant: FmuPlant) -> None:
        calls = plant._fmi
        handles = getattr(calls, "native_handles", None)
        if calls is None or handles is None:
            raise TypeError(f"the FMI calls {type(calls).__name__} offer no native handles")
        self._plant = plant
        self.fmi_version: int = calls.version
        self.handles: dict[str, int] = handles()
        self.n_inputs: int = plant._n_inputs
        self.n_outputs: int = len(plant._out_fmu)
        self.input_vrs: int = _address_of(plant._in_vr)
        self.output_vrs: int = _address_of(plant._out_vr)
        self.inputs_fmu: np.ndarray = plant._in_fmu
        self.outputs_fmu: np.ndarray = plant._out_fmu
        self.input_offset = np.array(plant._in_offset, dtype=float).reshape(self.n_inputs)
        self.input_inv_scale = np.array(plant._in_inv_scale, dtype=float).reshape(self.n_inputs)
        self.input_identity: bool = plant._in_identity
        self.output_scale = np.array(plant._out_scale, dtype=float).reshape(self.n_outputs)
        self.output_offset = np.array(plant._out_offset, dtype=float).reshape(self.n_outputs)
        self.output_identity: bool = plant._out_identity
        self.time_cell = np.array([plant._time], dtype=float)

    def begin(self) -> None:
        """The compiled loop starts: the plant time is :attr:`time_cell` from now."""
        self.time_cell[0] = self._plant._time
        self._plant._native_time = self.time_cell

    def end(self) -> None:
        """The compiled loop stopped (returned or raised): the plant keeps its time itself
        again, and its SI outputs are those of the FMU buffer (without a new FMU call)."""
        plant = self._plant
        plant._native_time = None
        plant._time = float(self.time_cell[0])
        if not plant._out_identity:
            np.multiply(plant._out_fmu, plant._out_scale, out=plant._out_si)
            plant._out_si += plant._out_offset

    def inputs_status(self, status: int, values: Sequence[float]) -> None:
        """Setting the inputs ``values`` (SI, plant order) returned ``status`` (not OK):
        a warning counted, or the plant's SimulationError."""
        plant = self._plant
        plant._time = float(self.time_cell[0])
        plant._status_of_set_inputs(status, values)

    def step_status(self, t: float, h: float, status: int) -> np.ndarray:
        """The doStep from ``t`` over ``h`` returned ``status`` (or OK with a terminate
        request): as ``FmuPlant.do_step`` from there (a warning counted, or
        SimulationError / PlantTerminated); if the step stands, the outputs at
        ``t + h`` are read as the plant reads them and returned (SI, a new array)."""
        from cosim.fmi.cs_step import StepFailed as _StepFailed

        plant = self._plant
        plant._time = float(self.time_cell[0])
        try:
            plant._stepper.after_step(t, h, status)
        except _StepFailed as exc:
            plant._step_failed(exc, t)
        t_next = t + h
        plant._time = t_next
        self.time_cell[0] = t_next
        plant._read_outputs(t_next)
        return plant.outputs()

    def outputs_status(self, status: int) -> np.ndarray:
        """Reading the outputs returned ``status`` or gave a value that may be
        non-finite: as the plant checks them (a warning counted, or SimulationError);
        returns the SI outputs (a new array) if they stand."""
        plant = self._plant
        t = float(self.time_cell[0])
        plant._time = t
        plant._check_outputs(t, status)
        return plant.outputs()


def _address_of(c_array) -> int:
    import ctypes

    return ctypes.addressof(c_array)
