"""The master's compiled closed loop: plant, controller, hardware, fault, disturbance,
pacing and recorder in C.

:class:`cosim.loop.master.Master` keeps its Python loop as the reference implementation
and as the path for anything without a compiled form. It takes this path only when
every part has one (:func:`compiled_form` decides, returning a :class:`Fallback`
naming the first part without one and why otherwise; metadata.json records it):

- the plant offers ``native_step_interface()`` and it returns an interface (our
  :class:`cosim.fmi.FmuPlant`, FMI 2 or 3, Co-Simulation or Model Exchange, any
  mapping; see :mod:`cosim.fmi.native`);
- the controller offers ``native_step()``: the address of its step in the controller's
  C core (``controller/csrc``) and its parameter, state and signal arrays (the proposed
  controller, both variants, and the baselines with a closed form; a controller FMU,
  :class:`cosim.fmi.fmu_controller.FmuController`, whose step in ``cosim/fmi/csrc``
  calls the FMU's functions by address), or ``input_values(times)``: an open-loop
  input, u(t_k) on the whole grid before the run
  (:class:`controller.open_loop.OpenLoopController`), which the kernel reads in place of
  a step. A controller without either may say why in ``compiled_form_missing``;
- every observer offers ``on_rows(k0, block)`` (:class:`cosim.loop.observers.Recorder`,
  :class:`cosim.loop.observers.ProgressBar`, :class:`cosim.results.streaming.CsvStreamWriter`,
  the isolated runner's progress observer, :class:`cosim.loop.pacing.RealtimePacer`);
  one without it sends the run to the Python loop. An observer that writes rows out in
  blocks of its own says how many rows after ``on_start`` in ``block_rows`` (the
  streamed CSV's one simulated second); the kernel's blocks then end on those
  boundaries, so a crash inside the kernel loses no more rows than the Python loop
  would: the block being filled. An observer with ``kernel_progress()`` (the isolated
  runner's) hands over its shared progress cell, which the kernel writes for every row,
  as the Python loop's observer does: a crash inside a block is located to its step,
  and a slow FMU's steps are heartbeats however long the block. An observer with
  ``kernel_pacing(h)`` (the real-time pacer) has the kernel wait for each row's absolute
  deadline once its inputs are set (``clock_nanosleep`` to just before it, then a spin on
  the monotonic clock), the loop's thread at real-time priority where the system allows
  it, and gets each block's lateness (``on_kernel_pacing``);
- the plant's outputs are :data:`cosim.plant.MASTER_OUTPUTS` in order.

The hardware chain (:mod:`cosim.loop.hardware`: computation delay, fault on the delayed
command, saturation, rate limit; sensor noise, quantisation, sensor delay) runs in the
kernel on its own record, carried from block to block; its sensor noise is drawn by
numpy from the chain's own streams a block at a time (the same values the Python loop
draws one row at a time), and the measurement at t0, which the controller was reset
with, is the chain's.

Either coupling of :mod:`cosim.loop.coupling` runs compiled: in ``"jacobi"`` the kernel
keeps the controller's u and signals of t_(k-1) in an array of its record and goes on
with them, as :class:`cosim.loop.coupling.HeldOutput` does in the Python loop.

The loop runs in blocks of at most :data:`BLOCK_ROWS` communication points: the kernel
(``csrc/loop_kernel.c``, :mod:`cosim.loop.kernel`) fills one block of rows (the very
values the Python loop computes, in the same floating-point order, so both paths agree
to the last bit in practice and to 1e-12 by test), then the observers get the block (a
view, valid during the call). Between blocks the Python side draws the next random
disturbance gains and sensor noise from the same streams. The kernel calls the FMU's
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

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np

from controller import native_build
from controller.native import load as controller_core
from cosim.errors import ControllerError
from cosim.fmi.compiled_step import dopri5_library
from cosim.loop.checks import raise_non_finite
from cosim.loop.events import Observer, RowsObserver
from cosim.loop.kernel import (
    BlockRecord,
    ControllerRecord,
    HardwareRecord,
    PacingRecord,
    PlantRecord,
    SignalsRecord,
    kernel_library,
)
from cosim.plant import MASTER_INPUTS, MASTER_OUTPUTS
from cosim.status import phase

if TYPE_CHECKING:
    from cosim.fmi.native import NativeStepInterface
    from cosim.loop.blocks import ActuatorFaultEvaluator, Disturbance, DisturbanceGenerator
    from cosim.loop.hardware import HardwareChain


class LoopRun(Protocol):
    """What the compiled loop reads of the master running it (:class:`cosim.loop.master.Master`)."""

    plant: Any
    controller: Any
    disturbance: Disturbance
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
STOP_OVERRUN = 6  # a real-time overrun with --overrun fail; row recorded, its step not done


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


class Fallback(NamedTuple):
    """Why a run takes the Python loop: the part without a compiled form, and the reason."""

    part: str
    reason: str

    def to_dict(self) -> dict[str, str]:
        return {"part": self.part, "reason": self.reason}


def _controller_form(controller: Any, times: np.ndarray) -> tuple[Any, np.ndarray | None] | Fallback:
    """``(native step or None, open-loop values or None)`` of a controller, or why it has none."""
    name = getattr(controller, "name", None) or type(controller).__name__
    values_of = getattr(controller, "input_values", None)
    if callable(values_of):  # an open-loop input: u(t_k) on the grid, whatever the error
        return None, np.ascontiguousarray(values_of(times), dtype=float)
    native_step = getattr(controller, "native_step", None)
    if not callable(native_step):
        reason = getattr(controller, "compiled_form_missing", None) or (
            "it has no native_step(): no C step the kernel can call by address"
        )
        return Fallback(f"controller {name!r} ({type(controller).__name__})", str(reason))
    step = native_step()
    if step is None:
        return Fallback(
            f"controller {name!r} ({type(controller).__name__})",
            "it steps in its Python reference (core='python'), not in the C core",
        )
    return step, None


def compiled_form(master: LoopRun, observers: Sequence[Observer], times: np.ndarray) -> CompiledLoop | Fallback:
    """A :class:`CompiledLoop` for this run if every part has a compiled form, else the
    :class:`Fallback` naming the first part that has none and why.

    Call after ``plant.initialize``: the plant's native interface exists only then.
    ``times`` are the run's communication points (an open-loop input is evaluated there).
    """
    plant, controller = master.plant, master.controller
    for obs in observers:
        if not callable(getattr(obs, "on_rows", None)):
            return Fallback(
                f"observer {type(obs).__name__}",
                "it takes rows one at a time (on_step) and has no on_rows for blocks of rows",
            )
    if master.disturbance.friction:
        return Fallback(
            "disturbance (friction)",
            "the kernel computes the paper's delta_D only; the Coulomb friction term runs in the Python loop",
        )
    native_interface = getattr(plant, "native_step_interface", None)
    plant_name = f"plant {type(plant).__name__}"
    if not callable(native_interface):
        return Fallback(plant_name, "it has no native_step_interface(): no FMU functions to call by address")
    if tuple(plant.output_names) != MASTER_OUTPUTS:
        return Fallback(plant_name, f"its outputs {list(plant.output_names)} are not {list(MASTER_OUTPUTS)} in order")
    form = _controller_form(controller, times)
    if isinstance(form, Fallback):
        return form
    native = native_interface()
    if native is None or native.n_outputs != 4 or native.fmi_version not in (2, 3):
        return Fallback(plant_name, "its FMU offers no native step interface here (see cosim.fmi.native)")
    step, u_values = form
    return CompiledLoop(master, native, step, u_values)


#: The real-time priority (SCHED_FIFO) a paced loop's thread asks for: above every
#: ordinary process, below the kernel's own real-time threads (which use 50 and up).
PACED_PRIORITY = 10


@contextlib.contextmanager
def _loop_priority(pacer: Any) -> Iterator[None]:
    """While a paced run's loop runs: its thread at real-time priority (SCHED_FIFO), where
    the operating system allows it, so that other processes do not hold its steps back;
    the pacer's ``priority`` says what it got. The thread sleeps to each deadline, so it
    leaves the CPU to the others between steps. Unpaced runs keep their priority."""
    if pacer is None or not hasattr(os, "sched_setscheduler"):
        if pacer is not None:
            pacer.priority = "normal (this platform has no SCHED_FIFO)"
        yield
        return
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PACED_PRIORITY))
    except OSError as exc:  # no permission (CAP_SYS_NICE, RLIMIT_RTPRIO): paced all the same
        pacer.priority = f"normal (SCHED_FIFO refused: {exc.strerror or exc})"
        yield
        return
    pacer.priority = f"SCHED_FIFO {PACED_PRIORITY}"
    # between two kernel calls the loop's thread takes the GIL back from whichever thread
    # holds it (the CSV's writer): asked for after 0.2 ms instead of Python's 5 ms
    interval = sys.getswitchinterval()
    sys.setswitchinterval(2e-4)
    try:
        yield
    finally:
        sys.setswitchinterval(interval)
        os.sched_setscheduler(0, policy, param)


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

    def __init__(self, master: LoopRun, native: NativeStepInterface, step: Any, u_values: np.ndarray | None) -> None:
        self.master = master
        self.native = native
        self.rows_done = 0
        self.t = master.t0
        self.stage = "initialisation"
        self._in_order = np.array([MASTER_INPUTS.index(n) for n in master.plant.input_names], dtype=np.int64)
        self.plant_record = self._plant_record(native)
        # each controller column takes the signal of that name, or NaN (as the Python loop's)
        names = tuple(master.controller.signal_names)
        columns = np.array([names.index(n) if n in names else -1 for n in master.controller_columns], dtype=np.int32)
        if step is None:  # an open-loop input: no step, no arrays (valid pointers all the same)
            assert u_values is not None
            address, par, state, sig = None, np.zeros(1), np.zeros(1), np.zeros(max(1, len(names)))
        else:
            address, par, state, sig = step
        # jacobi coupling (cosim.loop.coupling): the kernel holds u and sig of t_(k-1) here
        held = np.zeros(2 * (1 + len(sig)))
        # kept alive: the kernel reads them by address
        self._controller_arrays = (par, state, sig, columns, u_values, held)
        self.controller_record = ControllerRecord(
            step=address,
            par=_address(par, "the controller's par"),
            state=_address(state, "the controller's state"),
            sig=_address(sig, "the controller's sig"),
            column_signals=_address(columns, "the controller columns' signals", np.int32),
            n_columns=len(columns),
            u_values=None if u_values is None else _address(u_values, "the open-loop input"),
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
        chain: HardwareChain | None,
        y_meas: np.ndarray,
        observers: Sequence[RowsObserver],
    ) -> None:
        """Run rows 0 .. n_steps from the outputs ``y`` at t0 (controller already reset;
        the hardware ``chain``, if any, has made the measurement ``y_meas`` at t0 the
        controller was reset with)."""
        native = self.native
        signals = self._signals_record(z_ref, r_values, fault, disturbance)
        hardware = self._hardware_record(chain, y_meas) if chain is not None else None
        if hardware is not None:
            signals.hardware = ctypes.addressof(hardware)
        # an observer that paces the run hands its pacing over to the kernel (cosim.loop.pacing)
        pacer: Any = next((obs for obs in observers if callable(getattr(obs, "kernel_pacing", None))), None)
        pacing = PacingRecord(first_overrun=-1, **pacer.kernel_pacing(self.master.h)) if pacer is not None else None
        if pacing is not None:
            signals.pacing = ctypes.addressof(pacing)
        native.begin()
        try:
            with _loop_priority(pacer):
                self._run(y, signals, disturbance, chain, observers, (pacer, pacing))
        finally:
            native.end()

    def _raise_controller_failure(self, k: int, t: float) -> None:
        """A controller whose C step failed inside the kernel (a controller FMU's call that
        returned an error: its u is NaN) raises what its Python step would have raised."""
        native_failure = getattr(self.master.controller, "native_failure", None)
        failure = native_failure() if callable(native_failure) else None
        if failure is not None:
            raise ControllerError.raised(self.master.controller, "step", k, t, failure) from failure

    def _hardware_record(self, chain: HardwareChain, y_meas: np.ndarray) -> HardwareRecord:
        state = chain.kernel_state()
        delay_line = np.ascontiguousarray(state.delay_line, dtype=float)
        command_line = np.ascontiguousarray(state.command_line, dtype=float)
        self._hardware_arrays = (delay_line, command_line)  # kept alive: the kernel reads them by address
        record = HardwareRecord(
            sensors_on=int(state.sensors_on),
            actuator_on=int(state.actuator_on),
            noisy=int(state.noisy),
            quantised=int(state.quantised),
            delay_steps=len(delay_line),
            computation_delay=len(command_line),
            u_max=state.u_max,
            rate_step=state.rate_step,
            last_force=state.last_force,
            delay_line=_address(delay_line, "the sensor delay line") if len(delay_line) else None,
            command_line=_address(command_line, "the command delay line") if len(command_line) else None,
        )
        record.resolution[:] = state.resolution.tolist()
        record.measured[:] = np.asarray(y_meas, dtype=float).tolist()
        return record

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
        chain: HardwareChain | None,
        observers: Sequence[RowsObserver],
        paced: tuple[Any, PacingRecord | None],
    ) -> None:
        master = self.master
        t0, h, n_steps = master.t0, master.h, master.n_steps
        pacer, pacing = paced
        on_rows = [obs.on_rows for obs in observers]
        block_rows = kernel_block_rows(observers)
        y = np.array(y, dtype=float)
        # the block's arrays, kept alive here: the kernel writes them by address
        block, rows, lateness, stop_values, _progress = self._block_record(y, block_rows, observers)
        plant_ref, controller_ref, signals_ref = (
            ctypes.byref(self.plant_record),
            ctypes.byref(self.controller_record),
            ctypes.byref(signals),
        )
        block_ref = ctypes.byref(block)
        rand = np.empty(0)  # the disturbance draws of rows rand_k0 .. rand_k0 + len(rand) - 1
        noise = np.zeros((0, 4))  # the sensor noise of the same rows (row 0's: none, measured already)
        rand_k0 = 0
        k = 0  # the next row to compute
        step_first = False  # the step from row k - 1 is still to be done (its inputs are set)
        while k <= n_steps:
            if k >= rand_k0 + len(rand):  # the same streams as the Python loop, a block at a time
                n_draw = min(BLOCK_ROWS, n_steps + 1 - k)
                rand_k0, rand = k, np.ascontiguousarray(disturbance.draws(n_draw))
                if chain is not None and chain.sensors_on:
                    drawn = chain.noise_rows(n_draw - 1 if k == 0 else n_draw)
                    noise = np.ascontiguousarray(np.vstack([np.zeros((1, 4)), drawn]) if k == 0 else drawn)
            # the block ends on the next boundary of block_rows (counted from row 0)
            block.k_start = k
            block.n_rows = min(block_rows - k % block_rows, n_steps + 1 - k, rand_k0 + len(rand) - k)
            block.step_first = int(step_first)
            block.rand = int(rand.ctypes.data) + 8 * (k - rand_k0)
            if chain is not None and chain.sensors_on:
                block.noise = int(noise.ctypes.data) + 32 * (k - rand_k0)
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
            if pacing is not None:
                pacer.on_kernel_pacing(k, lateness[:m], pacing)
            k += m
            self.rows_done = k
            if k >= 2 or (k == 1 and code in (STOP_DO_STEP, STOP_GET_OUTPUTS)):
                self.stage = "simulation"  # the Python loop's stage once the first do_step was called
            if code == STOP_NONE:
                self.t = t0 + (k - 1) * h
                continue
            k, step_first = self._stopped(code, k, (m, status), (rows, lateness, stop_values, y), on_rows, pacer)

    def _block_record(
        self, y: np.ndarray, block_rows: int, observers: Sequence[RowsObserver]
    ) -> tuple[BlockRecord, np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """The kernel's block record over the outputs ``y``, with the arrays it addresses (the
        rows of a block, their lateness, the stop values, the progress cell's): the caller
        keeps them alive while the kernel runs."""
        n_steps = self.master.n_steps
        progress_ints, progress_times, progress_stage = kernel_progress(observers)
        n_cols = len(self.master.columns)
        rows = np.empty((min(block_rows, n_steps + 1), n_cols))
        lateness = np.zeros(len(rows))
        stop_values = np.zeros(6)
        block = BlockRecord(
            n_columns=n_cols,
            y=_address(y, "the plant outputs"),
            rows=_address(rows, "the block"),
            stop_values=_address(stop_values, "the stop values"),
            progress_ints=_address(progress_ints, "the progress cell's integers", np.int64),
            progress_times=_address(progress_times, "the progress cell's times"),
            progress_stage=progress_stage,
            lateness=_address(lateness, "the lateness of the rows"),
        )
        return block, rows, lateness, stop_values, (progress_ints, progress_times)

    def _stopped(
        self,
        code: int,
        k: int,
        done: tuple[int, int],
        arrays: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        on_rows: list[Any],
        pacer: Any,
    ) -> tuple[int, bool]:
        """After a block the kernel stopped early with ``code`` (``done``: its rows done and the
        call's status; ``arrays``: the block's rows, lateness, stop values and the outputs y),
        raise what the Python loop would raise or take the status the plant's call returned;
        the next row to compute and whether the step from the row before it is still to do."""
        m, status = done
        rows, lateness, stop_values, y = arrays
        native = self.native
        t0, h = self.master.t0, self.master.h
        if code == STOP_OVERRUN:  # the pacer raises as it does in the Python loop, at the row's time
            self.t = t0 + (k - 1) * h
            self.rows_done = k - 1  # the Python loop counts the row once the pacer has let it pass
            pacer.raise_overrun(k - 1, self.t, float(lateness[m - 1]))
        if code in (STOP_NON_FINITE, STOP_SET_INPUTS):
            self.t = t0 + k * h
            if code == STOP_NON_FINITE:
                t, u, xi, u_tilde, f_dist, tau_dist = stop_values.tolist()
                self._raise_controller_failure(k, t)
                raise_non_finite(t, u=u, xi_a=xi, u_tilde=u_tilde, F_dist=f_dist, tau_dist=tau_dist)
            applied = stop_values[1:4].tolist()
            native.inputs_status(status, [applied[i] for i in self._in_order])
            # a warning: the row stands; recorded, then the step from it
            for deliver in on_rows:
                deliver(k, rows[m : m + 1])
            k += 1
            self.rows_done = k
            self.stage = "simulation"
            return k, True
        # the step from row k - 1 (recorded) returned something else than OK
        self.t = t0 + (k - 1) * h
        self.stage = "simulation"
        if code == STOP_DO_STEP:
            y[:] = native.step_status(self.t, h, status)
        else:
            y[:] = native.outputs_status(status)
        return k, False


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
