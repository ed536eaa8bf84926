"""The master's compiled closed loop: plant, controller, fault, disturbance and recorder in C.

:class:`cosim.loop.master.Master` keeps its Python loop as the reference implementation
and as the path for anything without a compiled form. It takes this path only when
every part has one (:func:`compiled_form` decides, returning None otherwise):

- the plant offers ``native_step_interface()`` and it returns an interface (our
  :class:`cosim.fmi.FmuPlant`, FMI 2 or 3, Co-Simulation or Model Exchange, any
  mapping; see :mod:`cosim.fmi.native`);
- the controller offers ``native_step()``: the address of its step in the controller's
  C core (``controller/csrc``) and its parameter, state and signal arrays (the proposed
  controller, both variants, and the baselines with a closed form);
- every observer offers ``on_rows(k0, block)`` (:class:`cosim.loop.observers.Recorder`,
  :class:`cosim.loop.observers.ProgressBar`, :class:`cosim.results.streaming.CsvStreamWriter`,
  the isolated runner's progress observer); one without it (e.g.
  :class:`cosim.loop.pacing.RealtimePacer`, which must see every step) sends the run to
  the Python loop. An observer that writes rows out in blocks of its own says how
  many rows after ``on_start`` in ``block_rows`` (the streamed CSV's one simulated
  second); the kernel's blocks then end on those boundaries, so a crash inside the
  kernel loses no more rows than the Python loop would: the block being filled. An
  observer with ``kernel_progress()`` (the isolated runner's) hands over its shared
  progress cell, which the kernel writes for every row, as the Python loop's observer
  does: a crash inside a block is located to its step, and a slow FMU's steps are
  heartbeats however long the block;
- the plant's outputs are :data:`cosim.plant.MASTER_OUTPUTS` in order.

Either coupling of :mod:`cosim.loop.coupling` runs compiled: in ``"jacobi"`` the kernel
keeps the controller's u and signals of t_(k-1) in an array of its record and goes on
with them, as :class:`cosim.loop.coupling.HeldOutput` does in the Python loop.

The loop runs in blocks of at most :data:`BLOCK_ROWS` communication points: the kernel
(``csrc/loop_kernel.c``, :mod:`cosim.loop.kernel`) fills one block of rows (the very
values the Python loop computes, in the same floating-point order, so both paths agree
to the last bit in practice and to 1e-12 by test), then the observers get the block (a
view, valid during the call). Between blocks the Python side draws the next random
disturbance gains from the same stream. The kernel calls the FMU's
``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal`` (or ``fmi3SetFloat64``/``fmi3DoStep``/
``fmi3GetFloat64``) through their C addresses, on the plant's own buffers, and the
controller's C step by its address. For a Model Exchange plant the doStep is replaced
by the plant integrator's Dormand-Prince step in C (``cosim_me_advance`` of
:mod:`cosim.fmi.compiled_step`: the same substeps, the same arithmetic, the same FMU
calls in the same order, on the integrator's own buffers). Which step runs is set in
the plant's record (no Model Exchange step in Co-Simulation), so the loop has no CS/ME
branch and the master none at all: the difference lives in the native interface.

Anything but OK is handed back to the plant: on any status other than OK from
those calls (Warning included), an FMI 3 terminate request, or an output that may
be non-finite, the kernel stops at that point and the plant's own status handling
runs on it (:class:`cosim.fmi.native.NativeStepInterface`): a warning is counted
with the time the Python loop gives it and the kernel resumes where it stopped; an
error, a discard or a terminate request raises what the Python loop raises
(``SimulationError``, ``PlantTerminated`` at the same time), with the same rows
recorded. A non-finite signal raises the master's own error. Inside a Model Exchange
step, whatever the plain step does not cover (a status other than OK from set-time,
set-states, get-derivatives or completedIntegratorStep, ``enterEventMode`` or
``terminateSimulation`` from the latter, a time event, a non-finite state, a step
size collapse) goes at that very point to the Python integrator's own code through a
callback (see ``cosim/fmi/csrc/me_step.h``): a warning is counted there and the step
goes on, an event is handled there (event iteration, new states, next time event)
and the step goes on, an error raised there ends the kernel and is re-raised as the
Python loop raises it. Nothing is declined up front: an ME FMU with event indicators
(state events) is refused by the plant adapter for both loops alike.

The C libraries are built once per machine and source version with the system C
compiler (:mod:`cosim.fmi.c_library`; ``make kernels`` builds them ahead of time), and
loaded with ctypes: a run imports no compiler and no numba.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from controller import native_build
from controller.native import load as controller_core
from cosim.fmi.compiled_step import dopri5_library
from cosim.loop.checks import raise_non_finite
from cosim.loop.events import Observer, RowsObserver
from cosim.loop.kernel import BlockRecord, ControllerRecord, PlantRecord, SignalsRecord, kernel_library
from cosim.plant import MASTER_INPUTS, MASTER_OUTPUTS
from cosim.status import phase

if TYPE_CHECKING:
    from cosim.fmi.native import NativeStepInterface
    from cosim.loop.blocks import ActuatorFaultEvaluator, DisturbanceGenerator


class LoopRun(Protocol):
    """What the compiled loop reads of the master running it (:class:`cosim.loop.master.Master`)."""

    plant: Any
    controller: Any
    t0: float
    h: float
    n_steps: int
    columns: tuple[str, ...]
    controller_columns: tuple[str, ...]
    coupling: str


def ensure_kernels_built() -> None:
    """Build the C libraries a compiled run loads (the loop's kernel, the Model Exchange
    step, the controller's core) where they are missing.

    Called by the isolated runs' parent before a child gets its first job (a child that
    built them itself would spend its first job compiling): a few milliseconds when they
    are built. A failed build raises here, naming the compiler's command and output.
    """
    global _KERNELS_READY
    if _KERNELS_READY:  # every run calls this: once they are loaded, it costs nothing
        return
    kernel_library()
    dopri5_library()
    if native_build.find_prebuilt() is None and not native_build.library_path().is_file():
        with phase("compiling the controller's C core (once per machine and source version)"):
            controller_core()
    else:
        controller_core()
    _KERNELS_READY = True


_KERNELS_READY = False


#: Rows per block handed to the observers.
BLOCK_ROWS = 4096
#: Rows per call of an observer's ``on_rows``.
DELIVERY_ROWS = 256

# The progress cell's slots the kernel writes each row into (int64 views but the time,
# float64): the layout of the runner's shared cell (cosim.runner's ProgressCell.views;
# tests/test_compiled_loop.py checks that they agree) and of csrc/loop_kernel.h.
PROGRESS_BEAT = 0  # ints: +1 per row
PROGRESS_STEP = 1  # ints: the row's k
PROGRESS_TIME = 2  # floats: the row's t
PROGRESS_STAGE = 3  # ints: the stage code

# Kernel stop codes (0: the block is done), as csrc/loop_kernel.h has them.
STOP_NONE = 0
STOP_NON_FINITE = 1  # u_tilde + F + tau not finite at the row's time; row not recorded
STOP_SET_INPUTS = 2  # set-real status > 0; row not recorded
STOP_DO_STEP = 3  # doStep status > 0 or a terminate request; row recorded
STOP_GET_OUTPUTS = 5  # get-real status > 0 or non-finite outputs after doStep; row recorded


# ------------------------------------------------------------------------- the Python side


def kernel_block_rows(observers: Sequence[Observer]) -> int:
    """Rows per kernel block: :data:`BLOCK_ROWS`, or fewer if an observer writes rows out
    in smaller blocks (its ``block_rows``, read after ``on_start``)."""
    wanted = [getattr(obs, "block_rows", None) for obs in observers]
    return max(1, min([BLOCK_ROWS, *(int(n) for n in wanted if n is not None)]))


def kernel_progress(observers: Sequence[Observer]) -> tuple[np.ndarray, np.ndarray, int]:
    """``(ints, floats, stage_code)`` the kernel writes each row's progress into: the
    cell an observer offers through ``kernel_progress()`` (the isolated runner's shared
    progress cell, so a crash inside a block is located to its step and a slow FMU's
    steps count as heartbeats), else scratch arrays."""
    for obs in observers:
        offer = getattr(obs, "kernel_progress", None)
        cell = offer() if callable(offer) else None
        if cell is not None:
            return cell
    return np.zeros(4, dtype=np.int64), np.zeros(4), 0


def compiled_form(master: LoopRun, observers: Sequence[Observer]) -> CompiledLoop | None:
    """A :class:`CompiledLoop` for this run if every part has a compiled form, else None.

    Call after ``plant.initialize``: the plant's native interface exists only then.
    """
    plant, controller = master.plant, master.controller
    if not all(callable(getattr(obs, "on_rows", None)) for obs in observers):
        return None
    native_step = getattr(controller, "native_step", None)
    native_interface = getattr(plant, "native_step_interface", None)
    if not callable(native_step) or not callable(native_interface):
        return None
    if tuple(plant.output_names) != MASTER_OUTPUTS:
        return None
    step = native_step()
    if step is None:
        return None
    native = native_interface()
    if native is None or native.n_outputs != 4 or native.fmi_version not in (2, 3):
        return None
    return CompiledLoop(master, native, step)


def _address(array: np.ndarray, name: str, dtype: type = np.float64) -> int:
    """The address of ``array``'s data, which C reads as a C-contiguous array of ``dtype``."""
    if array.dtype != np.dtype(dtype) or not array.flags.c_contiguous:
        raise ValueError(f"compiled loop: {name} must be a C-contiguous {np.dtype(dtype)} array, got {array.dtype}")
    return int(array.ctypes.data)


class CompiledLoop:
    """One run's compiled loop; :meth:`run` is called by :meth:`cosim.loop.master.Master.run`.

    The kernel's plant and controller records are built here, once; after :meth:`run`
    returns or raises, ``rows_done``, ``t`` and ``stage`` tell the master what the
    Python loop's own variables would hold.
    """

    def __init__(self, master: LoopRun, native: NativeStepInterface, step: Any) -> None:
        self.master = master
        self.native = native
        self.rows_done = 0
        self.t = master.t0
        self.stage = "initialisation"
        self._in_order = np.array([MASTER_INPUTS.index(n) for n in master.plant.input_names], dtype=np.int64)
        self.plant_record = self._plant_record(native)
        address, par, state, sig = step
        # each controller column takes the signal of that name, or NaN (as the Python loop's)
        names = tuple(master.controller.signal_names)
        columns = np.array([names.index(n) if n in names else -1 for n in master.controller_columns], dtype=np.int32)
        # jacobi coupling (cosim.loop.coupling): the kernel holds u and sig of t_(k-1) here
        held = np.zeros(2 * (1 + len(sig)))
        self._controller_arrays = (par, state, sig, columns, held)  # kept alive: the kernel reads them by address
        self.controller_record = ControllerRecord(
            step=address,
            par=_address(par, "the controller's par"),
            state=_address(state, "the controller's state"),
            sig=_address(sig, "the controller's sig"),
            column_signals=_address(columns, "the controller columns' signals", np.int32),
            n_columns=len(columns),
            hold=int(master.coupling == "jacobi"),
            n_signals=len(sig),
            held=_address(held, "the held controller values"),
        )
        self._run_block = kernel_library().cosim_run_block

    def _plant_record(self, native: NativeStepInterface) -> PlantRecord:
        handles = native.handles
        model_exchange = native.interface == "me"
        three = native.fmi_version == 3 and not model_exchange
        return PlantRecord(
            fmi_version=native.fmi_version,
            n_inputs=native.n_inputs,
            n_outputs=native.n_outputs,
            input_identity=int(native.input_identity),
            output_identity=int(native.output_identity),
            instance=handles["instance"],
            set_real=handles["set_real"],
            get_real=handles["get_real"],
            do_step=None if model_exchange else handles["do_step"],
            input_vrs=native.input_vrs,
            output_vrs=native.output_vrs,
            inputs_fmu=_address(native.inputs_fmu, "the plant's inputs"),
            outputs_fmu=_address(native.outputs_fmu, "the plant's outputs"),
            input_order=_address(self._in_order, "the input order", np.int64),
            input_offset=_address(native.input_offset, "the input offsets"),
            input_inv_scale=_address(native.input_inv_scale, "the input scales"),
            output_scale=_address(native.output_scale, "the output scales"),
            output_offset=_address(native.output_offset, "the output offsets"),
            time_cell=_address(native.time_cell, "the plant's time cell"),
            event_needed=handles["event_needed"] if three else None,
            terminate=handles["terminate"] if three else None,
            early_return=handles["early_return"] if three else None,
            last_time=handles["last_time"] if three else None,
            me_advance=native.me_advance if model_exchange else None,
            me=ctypes.addressof(native.me_step) if native.me_step is not None else None,
        )

    def run(
        self,
        *,
        y: np.ndarray,
        z_ref: np.ndarray,
        r_values: np.ndarray,
        fault: ActuatorFaultEvaluator,
        disturbance: DisturbanceGenerator,
        observers: Sequence[RowsObserver],
    ) -> None:
        """Run rows 0 .. n_steps from the outputs ``y`` at t0 (controller already reset)."""
        native = self.native
        native.begin()
        try:
            self._run(y, self._signals_record(z_ref, r_values, fault, disturbance), disturbance, observers)
        finally:
            native.end()

    def _signals_record(
        self, z_ref: np.ndarray, r_values: np.ndarray, fault: ActuatorFaultEvaluator, disturbance: DisturbanceGenerator
    ) -> SignalsRecord:
        master = self.master
        terms = np.ascontiguousarray(fault.time_terms, dtype=float)
        z_ref = np.ascontiguousarray(z_ref, dtype=float)
        r_values = np.ascontiguousarray(r_values, dtype=float)
        self._signal_arrays = (terms, z_ref, r_values)  # kept alive: the kernel reads them by address
        record = SignalsRecord(
            t0=master.t0,
            h=master.h,
            n_steps=master.n_steps,
            z_ref=_address(z_ref, "the reference trajectory"),
            r_values=_address(r_values, "the reference input"),
            fault_terms=_address(terms, "the fault's time terms"),
        )
        record.fault_gains[:] = [fault.extra_gain, *fault.error_gains]
        record.disturbance[:] = disturbance.coefficients().tolist()
        return record

    def _run(
        self,
        y: np.ndarray,
        signals: SignalsRecord,
        disturbance: DisturbanceGenerator,
        observers: Sequence[RowsObserver],
    ) -> None:
        master = self.master
        t0, h, n_steps = master.t0, master.h, master.n_steps
        native = self.native
        on_rows = [obs.on_rows for obs in observers]
        block_rows = kernel_block_rows(observers)
        progress_ints, progress_times, progress_stage = kernel_progress(observers)
        n_cols = len(master.columns)
        rows = np.empty((min(block_rows, n_steps + 1), n_cols))
        y = np.array(y, dtype=float)
        stop_values = np.zeros(6)
        block = BlockRecord(
            n_columns=n_cols,
            y=_address(y, "the plant outputs"),
            rows=_address(rows, "the block"),
            stop_values=_address(stop_values, "the stop values"),
            progress_ints=_address(progress_ints, "the progress cell's integers", np.int64),
            progress_times=_address(progress_times, "the progress cell's times"),
            progress_stage=progress_stage,
        )
        plant_ref, controller_ref, signals_ref = (
            ctypes.byref(self.plant_record),
            ctypes.byref(self.controller_record),
            ctypes.byref(signals),
        )
        block_ref = ctypes.byref(block)
        rand = np.empty(0)  # the disturbance draws of rows rand_k0 .. rand_k0 + len(rand) - 1
        rand_k0 = 0
        k = 0  # the next row to compute
        step_first = False  # the step from row k - 1 is still to be done (its inputs are set)
        while k <= n_steps:
            if k >= rand_k0 + len(rand):  # the same stream as the Python loop, a block at a time
                rand_k0, rand = k, np.ascontiguousarray(disturbance.draws(min(BLOCK_ROWS, n_steps + 1 - k)))
            # the block ends on the next boundary of block_rows (counted from row 0)
            block.k_start = k
            block.n_rows = min(block_rows - k % block_rows, n_steps + 1 - k, rand_k0 + len(rand) - k)
            block.step_first = int(step_first)
            block.rand = int(rand.ctypes.data) + 8 * (k - rand_k0)
            code = self._run_block(plant_ref, controller_ref, signals_ref, block_ref)
            m, status = block.rows_done, block.status
            # a block that ended on its last row left the step from it to the next block
            step_first = code == STOP_NONE
            # Handed over in slices: every observer has seen row k0 before the next one
            # sees rows far past it (a progress observer behind the streamed CSV by at
            # most one slice, as in the Python loop by one row).
            for s0 in range(0, m, DELIVERY_ROWS):
                part = rows[s0 : min(m, s0 + DELIVERY_ROWS)]
                for deliver in on_rows:
                    deliver(k + s0, part)
            k += m
            self.rows_done = k
            if k >= 2 or (k == 1 and code in (STOP_DO_STEP, STOP_GET_OUTPUTS)):
                self.stage = "simulation"  # the Python loop's stage once the first do_step was called
            if code == STOP_NONE:
                self.t = t0 + (k - 1) * h
                continue
            if code in (STOP_NON_FINITE, STOP_SET_INPUTS):
                self.t = t0 + k * h
                if code == STOP_NON_FINITE:
                    t, u, xi, u_tilde, f_dist, tau_dist = stop_values.tolist()
                    raise_non_finite(t, u=u, xi_a=xi, u_tilde=u_tilde, F_dist=f_dist, tau_dist=tau_dist)
                applied = stop_values[1:4].tolist()
                native.inputs_status(status, [applied[i] for i in self._in_order])
                # a warning: the row stands; recorded, then the step from it
                for deliver in on_rows:
                    deliver(k, rows[m : m + 1])
                k += 1
                self.rows_done = k
                self.stage = "simulation"
                step_first = True
                continue
            # the step from row k - 1 (recorded) returned something else than OK
            self.t = t0 + (k - 1) * h
            self.stage = "simulation"
            if code == STOP_DO_STEP:
                y[:] = native.step_status(self.t, h, status)
            else:
                y[:] = native.outputs_status(status)


def main() -> int:
    """``python -m cosim.loop.compiled`` (``make kernels``): build the C libraries a
    compiled run loads, if missing, and print where they are."""
    ensure_kernels_built()
    # a CDLL's path is its documented attribute _name
    for path in (controller_core().path, kernel_library()._name, dopri5_library()._name):  # noqa: SLF001
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
