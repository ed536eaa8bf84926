"""The master's compiled closed loop: plant, controller, fault, disturbance and recorder in numba.

:class:`cosim.loop.master.Master` keeps its Python loop as the reference implementation
and as the path for anything without a compiled form. It takes this path only when
every part has one (:func:`compiled_form` decides, returning None otherwise):

- the plant offers ``native_step_interface()`` and it returns an interface (our
  :class:`cosim.fmi.FmuPlant`, FMI 2 or 3, Co-Simulation or Model Exchange, any
  mapping; see :mod:`cosim.fmi.native`);
- the controller offers ``kernel_arrays()`` and it returns its arrays (the proposed
  controller, both variants, stepping in C: :func:`controller.kernels.proposed_step`
  is called in the loop on the arrays the C core works on; None with ``core="python"``);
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

The loop runs in blocks of at most :data:`BLOCK_ROWS` communication points: the compiled
kernel fills one block of rows (the very values the Python loop computes, in the
same floating-point order, so both paths agree to the last bit in practice and to
1e-12 by test), then the observers get the block (a view, valid during the call).
Between blocks the Python side draws the next random disturbance gains from the
same stream. The kernel calls the FMU's ``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal``
(or ``fmi3SetFloat64``/``fmi3DoStep``/``fmi3GetFloat64``) through their C addresses,
on the plant's own buffers. For a Model Exchange plant the doStep is replaced by the
plant integrator's Dormand-Prince step ported to numba
(:func:`cosim.fmi.me_kernel.me_advance`: the same substeps, the same arithmetic
(:mod:`cosim.fmi.dopri5`), the same FMU calls in the same order, on the integrator's
own buffers). Which step runs is fixed when the kernel is compiled (the ``me``
argument is None in Co-Simulation), so the loop has no CS/ME branch at run time and
the master none at all: the difference lives in the native interface.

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
callback (see :mod:`cosim.fmi.me_kernel`): a warning is counted there and the step
goes on, an event is handled there (event iteration, new states, next time event)
and the step goes on, an error raised there ends the kernel and is re-raised as the
Python loop raises it. Nothing is declined up front: an ME FMU with event indicators
(state events) is refused by the plant adapter for both loops alike.

The kernel (:mod:`cosim.loop.kernel`, numba source) comes compiled ahead of time
(:data:`LOOP_KERNELS`, see :mod:`controller.aot`): a run loads it in milliseconds and
imports no numba. With ``COSIM_KERNELS=jit`` numba's JIT runs the same source instead
(numba's on-disk cache of it is invalidated by changes to :mod:`cosim.loop.kernel`
only, not to the functions compiled into it from :mod:`controller.kernels`,
:mod:`cosim.fmi.me_kernel`, :mod:`cosim.fmi.dopri5` or :mod:`cosim.fmi.c_calls`: after
editing one of those, ``touch cosim/loop/kernel.py``; the ahead-of-time build key covers
them all).
"""

from __future__ import annotations

import numpy as np

from controller.aot import AotModule
from controller.kernel_layout import CONTROLLER_KERNELS
from cosim.fmi.kernel_layout import DOPRI5_KERNELS
from cosim.loop.checks import raise_non_finite
from cosim.plant import MASTER_INPUTS, MASTER_OUTPUTS

# The kernel's arguments, in order (cosim.loop.kernel.run_block_cs; run_block_me adds
# the ME step's); arrays C-contiguous. Names: see _run_block there.
_BLOCK_ARGUMENTS = (
    "i8[:]",  # ip
    "i8[:]",  # in_order
    "f8[:]",  # in_offset
    "f8[:]",  # in_inv_scale
    "f8[:]",  # out_scale
    "f8[:]",  # out_offset
    "f8[:]",  # in_fmu
    "f8[:]",  # out_fmu
    "f8[:]",  # time_cell
    "f8[:]",  # y
    "f8",  # t0
    "f8",  # h
    "i8",  # k_start
    "i8",  # n_rows
    "i8",  # n_steps
    "bool",  # step_first
    "readonly f8[:,:]",  # z_ref
    "f8[:]",  # r_values
    "f8[:]",  # fault_terms
    "f8[:]",  # fault_gains
    "f8[:]",  # dist
    "f8[:]",  # rand
    "readonly f8[:]",  # par
    "f8[:]",  # state
    "f8[:]",  # sig
    "f8[:,:]",  # block
    "f8[:]",  # stop_values
    "i8[:]",  # progress_ints
    "f8[:]",  # progress_times
    "i8",  # progress_stage
)
_ME_STEP_ARGUMENTS = ("i8[:]", "f8[:]", "f8[:]", "f8[:,:]", "f8[:]", "f8[:]")  # mp, x, xs, K, atol, cells

#: The kernel compiled ahead of time (:mod:`controller.aot`); ``.load()`` gives its functions.
LOOP_KERNELS = AotModule(
    "cartpendulum_loop_kernels",
    table="cosim.loop.kernel",
    sources=(
        "cosim.loop.kernel",
        "cosim.loop.compiled",
        "controller.kernels",
        "controller.kernel_layout",
        "cosim.fmi.me_kernel",
        "cosim.fmi.kernel_layout",
        "cosim.fmi.dopri5",
        "cosim.fmi.c_calls",
        "cosim.fmi.me_integrator",
    ),
    exports={
        "run_block_cs": ("(i8, i8, i8)", _BLOCK_ARGUMENTS),
        "run_block_me": ("(i8, i8, i8)", _BLOCK_ARGUMENTS + _ME_STEP_ARGUMENTS),
    },
)

#: Every compiled kernel module a run may load: the controller's, the Model Exchange
#: integrator's Dormand-Prince helpers and the loop's (``make kernels`` builds them).
PROJECT_KERNELS: tuple[AotModule, ...] = (CONTROLLER_KERNELS, DOPRI5_KERNELS, LOOP_KERNELS)


def ensure_kernels_built() -> None:
    """Build the project's compiled kernels (:data:`PROJECT_KERNELS`) where they are missing.

    Called by the isolated runs' parent before a child gets its first job (a child that
    built them itself, for up to a minute, would be taken for hung by the stall
    watchdog): a few milliseconds when they are built. A failed build is left to the
    child, which warns and runs numba's JIT instead.
    """
    for module in PROJECT_KERNELS:
        module.ensure_built()


#: Rows per block handed to the observers.
BLOCK_ROWS = 4096
#: Rows per call of an observer's ``on_rows``.
DELIVERY_ROWS = 256

# The progress cell's slots the kernel writes each row into (int64 views but the time,
# float64): the layout of the runner's shared cell (cosim.runner's ProgressCell.views;
# tests/test_compiled_loop.py checks that they agree).
PROGRESS_BEAT = 0  # ints: +1 per row
PROGRESS_STEP = 1  # ints: the row's k
PROGRESS_TIME = 2  # floats: the row's t
PROGRESS_STAGE = 3  # ints: the stage code

# Kernel stop codes (0: the block is done).
STOP_NONE = 0
STOP_NON_FINITE = 1  # u_tilde + F + tau not finite at the row's time; row not recorded
STOP_SET_INPUTS = 2  # set-real status > 1; row not recorded
STOP_DO_STEP = 3  # doStep status > 1; row recorded
STOP_TERMINATE = 4  # FMI 3 terminateSimulation after doStep; row recorded
STOP_GET_OUTPUTS = 5  # get-real status > 1 or non-finite outputs after doStep; row recorded


# ------------------------------------------------------------------------- the Python side


def kernel_block_rows(observers) -> int:
    """Rows per kernel block: :data:`BLOCK_ROWS`, or fewer if an observer writes rows out
    in smaller blocks (its ``block_rows``, read after ``on_start``)."""
    wanted = [getattr(obs, "block_rows", None) for obs in observers]
    return max(1, min([BLOCK_ROWS, *(int(n) for n in wanted if n is not None)]))


def kernel_progress(observers):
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


def compiled_form(master, observers) -> CompiledLoop | None:
    """A :class:`CompiledLoop` for this run if every part has a compiled form, else None.

    Call after ``plant.initialize``: the plant's native interface exists only then.
    """
    plant, controller = master.plant, master.controller
    if not all(callable(getattr(obs, "on_rows", None)) for obs in observers):
        return None
    kernel_arrays = getattr(controller, "kernel_arrays", None)
    native_interface = getattr(plant, "native_step_interface", None)
    if not callable(kernel_arrays) or not callable(native_interface):
        return None
    if tuple(plant.output_names) != MASTER_OUTPUTS or tuple(controller.signal_names) != master.controller_columns:
        return None
    arrays = kernel_arrays()
    if arrays is None:  # e.g. a controller stepping in its Python reference (core="python")
        return None
    native = native_interface()
    if native is None or native.n_outputs != 4 or native.fmi_version not in (2, 3):
        return None
    return CompiledLoop(master, native, arrays)


class CompiledLoop:
    """One run's compiled loop; :meth:`run` is called by :meth:`cosim.loop.master.Master.run`.

    After :meth:`run` returns or raises, ``rows_done``, ``t`` and ``stage`` tell the
    master what the Python loop's own variables would hold.
    """

    def __init__(self, master, native, kernel_arrays) -> None:
        self.master = master
        self.native = native
        self.par, self.state, self.sig = kernel_arrays
        self.rows_done = 0
        self.t = master.t0
        self.stage = "initialisation"
        self._in_order = np.array([MASTER_INPUTS.index(n) for n in master.plant.input_names], dtype=np.int64)
        handles = native.handles
        model_exchange = native.interface == "me"
        three = native.fmi_version == 3 and not model_exchange
        self._ip = np.array(
            [
                native.fmi_version,
                handles["instance"],
                handles["set_real"],
                handles["get_real"],
                0 if model_exchange else handles["do_step"],
                native.input_vrs,
                native.output_vrs,
                native.n_inputs,
                native.n_outputs,
                int(native.input_identity),
                int(native.output_identity),
                native.inputs_fmu.ctypes.data,
                native.outputs_fmu.ctypes.data,
                handles["event_needed"] if three else 0,
                handles["terminate"] if three else 0,
                handles["early_return"] if three else 0,
                handles["last_time"] if three else 0,
            ],
            dtype=np.int64,
        )
        kernels = LOOP_KERNELS.load()
        # the plant step is chosen here, once: doStep, or the ME step on the
        # integrator's parameters and buffers (passed after the common arguments)
        if model_exchange:
            self._run_block = kernels.run_block_me
            self._plant_step_arrays: tuple[np.ndarray, ...] = (
                native.me_params,
                native.states,
                native.stage_states,
                native.derivatives,
                native.abs_tolerances,
                native.me_cells,
            )
        else:
            self._run_block = kernels.run_block_cs
            self._plant_step_arrays = ()
        self._kernel_name = "run_block_me" if model_exchange else "run_block_cs"

    def run(self, *, y, z_ref, r_values, fault, disturbance, observers) -> None:
        """Run rows 0 .. n_steps from the outputs ``y`` at t0 (controller already reset)."""
        native = self.native
        native.begin()
        try:
            self._run(y, z_ref, r_values, fault, disturbance, observers)
        finally:
            native.end()

    def _run(self, y, z_ref, r_values, fault, disturbance, observers) -> None:
        master = self.master
        t0, h, n_steps = master.t0, master.h, master.n_steps
        native = self.native
        terms = np.ascontiguousarray(fault.time_terms, dtype=float)
        fault_gains = np.array([fault.extra_gain, *fault.error_gains])
        dist = disturbance.coefficients()
        on_rows = [obs.on_rows for obs in observers]
        block_rows = kernel_block_rows(observers)
        progress_ints, progress_times, progress_stage = kernel_progress(observers)
        n_cols = len(master.columns)
        block = np.empty((min(block_rows, n_steps + 1), n_cols))
        y = np.array(y, dtype=float)
        stop_values = np.zeros(6)
        rand = np.empty(0)  # the disturbance draws of rows rand_k0 .. rand_k0 + len(rand) - 1
        rand_k0 = 0
        k = 0  # the next row to compute
        step_first = False  # the step from row k - 1 is still to be done (its inputs are set)
        while k <= n_steps:
            if k >= rand_k0 + len(rand):  # the same stream as the Python loop, a block at a time
                rand_k0, rand = k, disturbance.draws(min(BLOCK_ROWS, n_steps + 1 - k))
            # the block ends on the next boundary of block_rows (counted from row 0)
            n_rows = min(block_rows - k % block_rows, n_steps + 1 - k, rand_k0 + len(rand) - k)
            arguments = (
                self._ip,
                self._in_order,
                native.input_offset,
                native.input_inv_scale,
                native.output_scale,
                native.output_offset,
                native.inputs_fmu,
                native.outputs_fmu,
                native.time_cell,
                y,
                t0,
                h,
                k,
                n_rows,
                n_steps,
                step_first,
                z_ref,
                r_values,
                terms,
                fault_gains,
                dist,
                rand[k - rand_k0 :],
                self.par,
                self.state,
                self.sig,
                block,
                stop_values,
                progress_ints,
                progress_times,
                progress_stage,
                *self._plant_step_arrays,
            )
            if k == 0:  # compiled code reads what it is given as the declared types: check once
                LOOP_KERNELS.check_arguments(self._kernel_name, arguments)
            code, m, status = self._run_block(*arguments)
            step_first = False
            # Handed over in slices: every observer has seen row k0 before the next one
            # sees rows far past it (a progress observer behind the streamed CSV by at
            # most one slice, as in the Python loop by one row).
            for s0 in range(0, m, DELIVERY_ROWS):
                part = block[s0 : min(m, s0 + DELIVERY_ROWS)]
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
                    deliver(k, block[m : m + 1])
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
