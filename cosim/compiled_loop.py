"""The master's compiled closed loop: plant, controller, fault, disturbance and recorder in numba.

:class:`cosim.master.Master` keeps its Python loop as the reference implementation
and as the path for anything without a compiled form. It takes this path only when
every part has one (:func:`compiled_form` decides, returning None otherwise):

- the plant offers ``native_step_interface()`` and it returns an interface (our
  :class:`cosim.fmu_plant.FmuPlant` in Co-Simulation, FMI 2 or 3, any mapping);
- the controller offers ``kernel_arrays()`` (the proposed controller, both
  variants: :func:`controller.kernels.proposed_step` is called in the loop);
- every observer offers ``on_rows(k0, block)`` (:class:`cosim.observers.Recorder`,
  :class:`cosim.observers.ProgressBar`);
- the plant's outputs are :data:`cosim.plant.MASTER_OUTPUTS` in order.

The loop runs in blocks of :data:`BLOCK_ROWS` communication points: the compiled
kernel fills one block of rows (the very values the Python loop computes, in the
same floating-point order, so both paths agree to the last bit in practice and to
1e-12 by test), then the observers get the block. Between blocks the Python side
draws the next random disturbance gains from the same stream. The kernel calls the
FMU's ``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal`` (or ``fmi3SetFloat64``/
``fmi3DoStep``/``fmi3GetFloat64``) through their C addresses. On an FMU error status,
a terminate request, a non-finite output or a non-finite signal the kernel stops at
that point and the Python side raises what the Python loop raises there, with the
same rows recorded.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from controller.kernels import proposed_step
from cosim.plant import MASTER_INPUTS, MASTER_OUTPUTS

#: Rows per block handed to the observers.
BLOCK_ROWS = 4096

# Kernel stop codes (0: the block is done).
STOP_NONE = 0
STOP_NON_FINITE = 1  # u_tilde + F + tau not finite at the row's time; row not recorded
STOP_SET_INPUTS = 2  # set-real status > 1; row not recorded
STOP_DO_STEP = 3  # doStep status > 1; row recorded
STOP_TERMINATE = 4  # FMI 3 terminateSimulation after doStep; row recorded
STOP_GET_OUTPUTS = 5  # get-real status > 1 or non-finite outputs after doStep; row recorded


# ----------------------------------------------------------------------- C calls by address
# Pointers travel as int64: on x86-64 and AArch64 a pointer argument is passed exactly
# as a 64-bit integer, so the C functions are declared with i64 for every pointer.

def _i64(n):
    return [ir.IntType(64)] * n


@intrinsic
def _call_i64x4(typingctx, address, a, b, c, d):
    """int32 f(ptr, ptr, size_t, ptr): fmi2SetReal / fmi2GetReal."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), _i64(4))
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, args[1:])

    return sig, codegen


@intrinsic
def _call_i64x5(typingctx, address, a, b, c, d, e):
    """int32 f(ptr, ptr, size_t, ptr, size_t): fmi3SetFloat64 / fmi3GetFloat64."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), _i64(5))
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, args[1:])

    return sig, codegen


@intrinsic
def _call_do_step2(typingctx, address, instance, t, h):
    """fmi2Status fmi2DoStep(c, t, h, fmi2Boolean noSetFMUStatePriorToCurrentPoint = 1)."""
    sig = types.int32(types.int64, types.int64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), [ir.IntType(64), ir.DoubleType(), ir.DoubleType(), ir.IntType(32)])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, [args[1], args[2], args[3], ir.Constant(ir.IntType(32), 1)])

    return sig, codegen


@intrinsic
def _call_do_step3(typingctx, address, instance, t, h, flags, last_time):
    """fmi3Status fmi3DoStep(inst, t, h, true, bool*, bool*, bool*, double*); flags: 3 bytes."""
    sig = types.int32(types.int64, types.int64, types.float64, types.float64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.IntType(32), [i64, ir.DoubleType(), ir.DoubleType(), ir.IntType(8), i64, i64, i64, i64])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        flags = args[4]
        return builder.call(fn, [args[1], args[2], args[3], ir.Constant(ir.IntType(8), 1),
                                 flags, builder.add(flags, ir.Constant(i64, 1)),
                                 builder.add(flags, ir.Constant(i64, 2)), args[5]])

    return sig, codegen


# ------------------------------------------------------------------------------ the kernel
# ip (int64 parameters): see _INT_LAYOUT in CompiledLoop.__init__


@njit(cache=True)
def _run_block(ip, in_order, in_offset, in_inv_scale, out_scale, out_offset, in_fmu, out_fmu, flags,
               last_time, y, t0, h, k_start, n_rows, n_steps, z_ref, r_values, fault_terms, fault_gains,
               dist, rand, par, state, sig, block, stop_values):
    """Fill ``block[:m]`` with the rows k_start .. k_start + m - 1; return (code, m, status)."""
    version, instance, set_real, get_real, do_step = ip[0], ip[1], ip[2], ip[3], ip[4]
    in_vrs, out_vrs, n_in, n_out = ip[5], ip[6], ip[7], ip[8]
    in_identity, out_identity = ip[9], ip[10]
    in_ptr, out_ptr, flags_ptr, last_ptr = ip[11], ip[12], ip[13], ip[14]
    n_sig = sig.shape[0]
    extra, g0, g1, g2, g3 = fault_gains[0], fault_gains[1], fault_gains[2], fault_gains[3], fault_gains[4]
    active, random = dist[0], dist[1]
    m11, m12, m21, m22 = dist[2], dist[3], dist[4], dist[5]
    a1, a2, c1, c2, gain = dist[6], dist[7], dist[8], dist[9], dist[10]
    e = np.empty(4)
    applied = np.empty(3)
    for i in range(n_rows):
        k = k_start + i
        t = t0 + k * h
        e[0] = y[0] - z_ref[k, 0]
        e[1] = y[1] - z_ref[k, 1]
        e[2] = y[2] - z_ref[k, 2]
        e[3] = y[3] - z_ref[k, 3]
        r = r_values[k]
        u = proposed_step(par, state, e, sig)
        xi = extra * u + fault_terms[k] + g0 * e[0] + g1 * e[1] + g2 * e[2] + g3 * e[3]
        if active != 0.0:
            scale = gain * rand[i] if random != 0.0 else 1.0
            dd1 = scale * a1 * math.sin(c1 * y[0] * t)
            dd2 = scale * a2 * math.cos(c2 * y[1] * t)
            f_dist = -(m11 * dd1 + m12 * dd2)
            tau_dist = -(m21 * dd1 + m22 * dd2)
        else:
            f_dist = 0.0
            tau_dist = 0.0
        u_tilde = u + xi
        if not math.isfinite(u_tilde + f_dist + tau_dist):
            stop_values[0] = t
            stop_values[1] = u
            stop_values[2] = xi
            stop_values[3] = u_tilde
            stop_values[4] = f_dist
            stop_values[5] = tau_dist
            return STOP_NON_FINITE, i, 0
        row = block[i]
        row[0] = t
        for j in range(4):
            row[1 + j] = y[j]
            row[5 + j] = z_ref[k, j]
            row[9 + j] = e[j]
        row[13] = r
        row[14] = u
        row[15] = xi
        row[16] = u_tilde
        row[17] = f_dist
        row[18] = tau_dist
        for j in range(n_sig):
            row[19 + j] = sig[j]
        if k == n_steps:
            return STOP_NONE, i + 1, 0
        applied[0] = u_tilde
        applied[1] = f_dist
        applied[2] = tau_dist
        for j in range(n_in):
            if in_identity != 0:
                in_fmu[j] = applied[in_order[j]]
            else:
                in_fmu[j] = (applied[in_order[j]] - in_offset[j]) * in_inv_scale[j]
        if version == 2:
            status = _call_i64x4(set_real, instance, in_vrs, n_in, in_ptr)
        else:
            status = _call_i64x5(set_real, instance, in_vrs, n_in, in_ptr, n_in)
        if status > 1:
            stop_values[0] = t
            stop_values[1] = u_tilde
            stop_values[2] = f_dist
            stop_values[3] = tau_dist
            return STOP_SET_INPUTS, i, status
        if version == 2:
            status = _call_do_step2(do_step, instance, t, h)
        else:
            status = _call_do_step3(do_step, instance, t, h, flags_ptr, last_ptr)
        if status > 1:
            return STOP_DO_STEP, i + 1, status
        if version == 3 and flags[1] != 0:
            return STOP_TERMINATE, i + 1, status
        if version == 2:
            status = _call_i64x4(get_real, instance, out_vrs, n_out, out_ptr)
        else:
            status = _call_i64x5(get_real, instance, out_vrs, n_out, out_ptr, n_out)
        if status > 1:
            return STOP_GET_OUTPUTS, i + 1, status
        for j in range(4):
            if out_identity != 0:
                y[j] = out_fmu[j]
            else:
                y[j] = out_fmu[j] * out_scale[j] + out_offset[j]
        if not math.isfinite(y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3]):
            return STOP_GET_OUTPUTS, i + 1, status
    return STOP_NONE, n_rows, 0


# ------------------------------------------------------------------------- the Python side


def compiled_form(master, observers) -> "CompiledLoop | None":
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
    if tuple(plant.output_names) != MASTER_OUTPUTS or tuple(controller.signal_names) != master.columns[19:]:
        return None
    native = native_interface()
    if native is None or native.n_outputs != 4:
        return None
    return CompiledLoop(master, native, kernel_arrays())


class CompiledLoop:
    """One run's compiled loop; :meth:`run` is called by :meth:`cosim.master.Master.run`.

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
        n_in = native.n_inputs
        self._in_fmu = np.zeros(max(n_in, 1))
        self._out_fmu = np.zeros(4)
        self._flags = np.zeros(8, dtype=np.uint8)
        self._last_time = np.zeros(1)
        self._in_order = np.array([MASTER_INPUTS.index(n) for n in master.plant.input_names], dtype=np.int64)
        self._ip = np.array([
            native.fmi_version, native.instance, native.set_real, native.get_real, native.do_step,
            native.input_vrs, native.output_vrs, n_in, native.n_outputs,
            int(native.input_identity), int(native.output_identity),
            self._in_fmu.ctypes.data, self._out_fmu.ctypes.data, self._flags.ctypes.data,
            self._last_time.ctypes.data,
        ], dtype=np.int64)

    def run(self, *, y, z_ref, r_values, fault, disturbance, observers) -> None:
        """Run rows 0 .. n_steps from the outputs ``y`` at t0 (controller already reset)."""
        master = self.master
        t0, h, n_steps = master.t0, master.h, master.n_steps
        native = self.native
        terms = fault.time_terms
        fault_gains = np.array([fault.extra_gain, *fault.error_gains])
        dist = disturbance.coefficients()
        on_rows = [obs.on_rows for obs in observers]
        n_cols = len(master.columns)
        block = np.empty((min(BLOCK_ROWS, n_steps + 1), n_cols))
        y = np.array(y, dtype=float)
        stop_values = np.zeros(6)
        k = 0
        while k <= n_steps:
            n_rows = min(BLOCK_ROWS, n_steps + 1 - k)
            rand = disturbance.draws(n_rows)
            code, m, status = _run_block(
                self._ip, self._in_order, native.input_offset, native.input_inv_scale, native.output_scale,
                native.output_offset, self._in_fmu, self._out_fmu, self._flags, self._last_time, y, t0, h,
                k, n_rows, n_steps, z_ref, r_values, terms, fault_gains, dist, rand, self.par, self.state,
                self.sig, block, stop_values)
            if m:
                for deliver in on_rows:
                    deliver(k, block[:m])
            self.rows_done = k + m
            if code == STOP_NONE:
                last = k + m - 1
                self.t = t0 + last * h
                if last >= 1 or n_steps == 0:
                    self.stage = "simulation"
                k += m
                continue
            self._stop(code, k, m, status, stop_values, block)
        # the adapter's time and output buffer, where the Python loop leaves them
        native.finish(t0 + n_steps * h)

    def _stop(self, code, k, m, status, stop_values, block) -> None:
        from cosim.master import _raise_non_finite

        master = self.master
        t0, h = master.t0, master.h
        if code in (STOP_NON_FINITE, STOP_SET_INPUTS):
            k_fail = k + m
            self.t = t0 + k_fail * h
            self.stage = "simulation" if k_fail >= 1 else "initialisation"
            if code == STOP_NON_FINITE:
                t, u, xi, u_tilde, f_dist, tau_dist = stop_values.tolist()
                _raise_non_finite(t, u=u, xi_a=xi, u_tilde=u_tilde, F_dist=f_dist, tau_dist=tau_dist)
            applied = stop_values[1:4].tolist()
            self.native.fail_set_inputs(self.t, [applied[i] for i in self._in_order], status)
        k_fail = k + m - 1  # the row was recorded, then the step from it failed
        self.t = t0 + k_fail * h
        self.stage = "simulation"
        if code == STOP_DO_STEP:
            self.native.fail_do_step(self.t, h, status)
        if code == STOP_TERMINATE:
            self.native.fail_do_step(self.t, h, status, terminate=True)
        self.native.finish(t0 + (k_fail + 1) * h)  # raises the read or non-finite error
        raise AssertionError("unreachable: the plant's output check raised nothing")  # pragma: no cover
