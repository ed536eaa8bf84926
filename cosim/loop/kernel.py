"""The compiled closed loop's kernel (numba source): one block of rows per call.

:mod:`cosim.loop.compiled` drives it and documents what it computes; this module holds
only the numba code, compiled ahead of time into :data:`cosim.loop.compiled.LOOP_KERNELS`
(whose ``exports`` declare the signatures), or run by numba's JIT with ``COSIM_KERNELS=jit``. The two entry
points differ in the plant step only: :func:`run_block_cs` calls the FMU's doStep,
:func:`run_block_me` the Model Exchange step :func:`cosim.fmi.me_kernel.me_advance` on the
integrator's buffers (its six arrays last).

``ip`` (int64 parameters): see :class:`cosim.loop.compiled.CompiledLoop`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controller.kernels import proposed_step
from cosim.fmi.c_calls import call_do_step2, call_do_step3, call_i64x4, call_i64x5, load_u8
from cosim.fmi.me_kernel import me_advance
from cosim.loop.compiled import (
    PROGRESS_BEAT,
    PROGRESS_STAGE,
    PROGRESS_STEP,
    PROGRESS_TIME,
    STOP_DO_STEP,
    STOP_GET_OUTPUTS,
    STOP_NON_FINITE,
    STOP_NONE,
    STOP_SET_INPUTS,
)

__all__ = ["run_block_cs", "run_block_me"]


@njit(cache=True)
def _fmu_step(ip, t, h, y, out_fmu, out_scale, out_offset, time_cell, me):
    """The plant step from t over h (doStep, or the ME integrator's step), then read y at
    t + h; (code, status): STOP_NONE when all is well."""
    version, instance, get_real, do_step = ip[0], ip[1], ip[3], ip[4]
    out_vrs, n_out, out_identity, out_ptr = ip[6], ip[8], ip[10], ip[12]
    # ``me is None`` is decided at compile time (numba prunes the other branch for an
    # argument typed None): a CS run compiles no ME step and an ME run no doStep.
    if me is None:
        if version == 2:
            status = call_do_step2(do_step, instance, t, h)
        else:
            status = call_do_step3(do_step, instance, t, h, ip[13], ip[14], ip[15], ip[16])
        if status != 0 or (version == 3 and load_u8(ip[14]) != 0):
            return STOP_DO_STEP, status
    else:  # Model Exchange; a stop was handed back to the integrator already (status 0)
        mp, x, xs, K, atol, cells = me
        if me_advance(mp, t, h, x, xs, K, atol, cells) != 0:
            return STOP_DO_STEP, 0
    time_cell[0] = t + h  # FmuPlant.do_step: the plant time is t + h while it reads the outputs
    if version == 2:
        status = call_i64x4(get_real, instance, out_vrs, n_out, out_ptr)
    else:
        status = call_i64x5(get_real, instance, out_vrs, n_out, out_ptr, n_out)
    if status != 0:
        return STOP_GET_OUTPUTS, status
    for j in range(4):
        if out_identity != 0:
            y[j] = out_fmu[j]
        else:
            y[j] = out_fmu[j] * out_scale[j] + out_offset[j]
    if not (
        math.isfinite(y[0])
        and math.isfinite(y[1])
        and math.isfinite(y[2])
        and math.isfinite(y[3])
        and math.isfinite(y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3])
    ):
        return STOP_GET_OUTPUTS, 0  # the plant's own check decides (it also lists the culprits)
    return STOP_NONE, 0


@njit(cache=True)
def _run_block(
    ip,
    in_order,
    in_offset,
    in_inv_scale,
    out_scale,
    out_offset,
    in_fmu,
    out_fmu,
    time_cell,
    y,
    t0,
    h,
    k_start,
    n_rows,
    n_steps,
    step_first,
    z_ref,
    r_values,
    fault_terms,
    fault_gains,
    dist,
    rand,
    par,
    state,
    sig,
    block,
    stop_values,
    me,
    progress_ints,
    progress_times,
    progress_stage,
):
    """Fill ``block[:m]`` with the rows k_start .. k_start + m - 1; return (code, m, status).

    ``step_first``: first do the plant step from row k_start - 1 (its inputs are set).
    A stop at set-inputs leaves its row complete in ``block[m]`` but not counted.
    Each recorded row k at t is written to the progress cell before the step from it
    (``progress_ints``: beat += 1, k, stage code ``progress_stage``; ``progress_times``: t).
    """
    version, instance, set_real = ip[0], ip[1], ip[2]
    in_vrs, n_in, in_identity, in_ptr = ip[5], ip[7], ip[9], ip[11]
    n_sig = sig.shape[0]
    extra, g0, g1, g2, g3 = fault_gains[0], fault_gains[1], fault_gains[2], fault_gains[3], fault_gains[4]
    active, random = dist[0], dist[1]
    m11, m12, m21, m22 = dist[2], dist[3], dist[4], dist[5]
    a1, a2, c1, c2, gain = dist[6], dist[7], dist[8], dist[9], dist[10]
    e = np.empty(4)
    applied = np.empty(3)
    if step_first:
        code, status = _fmu_step(ip, t0 + (k_start - 1) * h, h, y, out_fmu, out_scale, out_offset, time_cell, me)
        if code != STOP_NONE:
            return code, 0, status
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
        progress_ints[PROGRESS_BEAT] += 1
        progress_ints[PROGRESS_STEP] = k
        progress_times[PROGRESS_TIME] = t
        progress_ints[PROGRESS_STAGE] = progress_stage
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
            status = call_i64x4(set_real, instance, in_vrs, n_in, in_ptr)
        else:
            status = call_i64x5(set_real, instance, in_vrs, n_in, in_ptr, n_in)
        if status != 0:
            stop_values[0] = t
            stop_values[1] = u_tilde
            stop_values[2] = f_dist
            stop_values[3] = tau_dist
            return STOP_SET_INPUTS, i, status
        code, status = _fmu_step(ip, t, h, y, out_fmu, out_scale, out_offset, time_cell, me)
        if code != STOP_NONE:
            return code, i + 1, status
    return STOP_NONE, n_rows, 0


@njit(cache=True)
def run_block_cs(
    ip,
    in_order,
    in_offset,
    in_inv_scale,
    out_scale,
    out_offset,
    in_fmu,
    out_fmu,
    time_cell,
    y,
    t0,
    h,
    k_start,
    n_rows,
    n_steps,
    step_first,
    z_ref,
    r_values,
    fault_terms,
    fault_gains,
    dist,
    rand,
    par,
    state,
    sig,
    block,
    stop_values,
    progress_ints,
    progress_times,
    progress_stage,
):
    """:func:`_run_block` with the FMU's doStep (Co-Simulation)."""
    return _run_block(
        ip,
        in_order,
        in_offset,
        in_inv_scale,
        out_scale,
        out_offset,
        in_fmu,
        out_fmu,
        time_cell,
        y,
        t0,
        h,
        k_start,
        n_rows,
        n_steps,
        step_first,
        z_ref,
        r_values,
        fault_terms,
        fault_gains,
        dist,
        rand,
        par,
        state,
        sig,
        block,
        stop_values,
        None,
        progress_ints,
        progress_times,
        progress_stage,
    )


@njit(cache=True)
def run_block_me(
    ip,
    in_order,
    in_offset,
    in_inv_scale,
    out_scale,
    out_offset,
    in_fmu,
    out_fmu,
    time_cell,
    y,
    t0,
    h,
    k_start,
    n_rows,
    n_steps,
    step_first,
    z_ref,
    r_values,
    fault_terms,
    fault_gains,
    dist,
    rand,
    par,
    state,
    sig,
    block,
    stop_values,
    progress_ints,
    progress_times,
    progress_stage,
    mp,
    x,
    xs,
    K,
    atol,
    cells,
):
    """:func:`_run_block` with the integrator's Dormand-Prince step (Model Exchange)."""
    return _run_block(
        ip,
        in_order,
        in_offset,
        in_inv_scale,
        out_scale,
        out_offset,
        in_fmu,
        out_fmu,
        time_cell,
        y,
        t0,
        h,
        k_start,
        n_rows,
        n_steps,
        step_first,
        z_ref,
        r_values,
        fault_terms,
        fault_gains,
        dist,
        rand,
        par,
        state,
        sig,
        block,
        stop_values,
        (mp, x, xs, K, atol, cells),
        progress_ints,
        progress_times,
        progress_stage,
    )
