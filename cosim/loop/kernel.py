"""The compiled loop's kernel (``csrc/loop_kernel.c``): its library and its records.

:mod:`cosim.loop.compiled` drives it and documents what it computes. The kernel takes
four records, each built once per run in :mod:`cosim.loop.compiled` and in one place:
the plant (:class:`PlantRecord`: the FMU's functions and buffers, from
:class:`cosim.fmi.native.NativeStepInterface`), the controller
(:class:`ControllerRecord`: the address of its C step and its arrays, or an open-loop
input on the grid), the blocks' values on the grid (:class:`SignalsRecord`, which points
to the hardware chain's :class:`HardwareRecord` and the real-time :class:`PacingRecord`
when they are on) and the block being filled (:class:`BlockRecord`). Each mirrors its C
``struct`` field for field; :func:`layout_differences` compares them with the offsets
the library reports.
"""

from __future__ import annotations

import ctypes
from functools import cache
from pathlib import Path

from cosim.fmi.c_library import c_library
from cosim.fmi.compiled_step import SOURCES as FMI_SOURCES

__all__ = [
    "BlockRecord",
    "ControllerRecord",
    "HardwareRecord",
    "PacingRecord",
    "PlantRecord",
    "SignalsRecord",
    "kernel_library",
    "layout_differences",
]

SOURCES = tuple(sorted(Path(__file__).resolve().with_name("csrc").glob("*.[ch]")))

_i32, _i64, _f64, _ptr = ctypes.c_int32, ctypes.c_int64, ctypes.c_double, ctypes.c_void_p


class PlantRecord(ctypes.Structure):
    """``cosim_plant``: the plant's FMU functions (by address) and buffers."""

    _fields_ = [
        ("fmi_version", _i32),
        ("n_inputs", _i32),
        ("n_outputs", _i32),
        ("input_identity", _i32),
        ("output_identity", _i32),
        ("instance", _ptr),
        ("set_real", _ptr),
        ("get_real", _ptr),
        ("do_step", _ptr),
        ("input_vrs", _ptr),
        ("output_vrs", _ptr),
        ("inputs_fmu", _ptr),
        ("outputs_fmu", _ptr),
        ("input_order", _ptr),
        ("input_offset", _ptr),
        ("input_inv_scale", _ptr),
        ("output_scale", _ptr),
        ("output_offset", _ptr),
        ("time_cell", _ptr),
        ("event_needed", _ptr),
        ("terminate", _ptr),
        ("early_return", _ptr),
        ("last_time", _ptr),
        ("me_advance", _ptr),
        ("me", _ptr),
    ]


class ControllerRecord(ctypes.Structure):
    """``cosim_controller``: the controller's C step (by address) and its arrays."""

    _fields_ = [
        ("step", _ptr),
        ("par", _ptr),
        ("state", _ptr),
        ("sig", _ptr),
        ("column_signals", _ptr),
        ("n_columns", _i32),
        ("u_values", _ptr),
        ("hold", _i32),
        ("n_signals", _i32),
        ("held", _ptr),
    ]


class HardwareRecord(ctypes.Structure):
    """``cosim_hardware``: the hardware chain's settings and per-run state (delay lines, last force)."""

    _fields_ = [
        ("sensors_on", _i32),
        ("actuator_on", _i32),
        ("noisy", _i32),
        ("quantised", _i32),
        ("delay_steps", _i32),
        ("computation_delay", _i32),
        ("delay_head", _i32),
        ("command_head", _i32),
        ("resolution", _f64 * 4),
        ("measured", _f64 * 4),
        ("u_max", _f64),
        ("rate_step", _f64),
        ("last_force", _f64),
        ("delay_line", _ptr),
        ("command_line", _ptr),
    ]


class PacingRecord(ctypes.Structure):
    """``cosim_pacing``: real-time pacing to absolute deadlines, and what it measured."""

    _fields_ = [
        ("period", _f64),
        ("spin", _f64),
        ("fail_on_overrun", _i32),
        ("started", _i32),
        ("t_wall0", _f64),
        ("t_wall_last", _f64),
        ("overruns", _i64),
        ("first_overrun", _i64),
    ]


class SignalsRecord(ctypes.Structure):
    """``cosim_signals``: the grid and the blocks' values on it."""

    _fields_ = [
        ("t0", _f64),
        ("h", _f64),
        ("n_steps", _i64),
        ("z_ref", _ptr),
        ("r_values", _ptr),
        ("fault_terms", _ptr),
        ("fault_gains", _f64 * 5),
        ("disturbance", _f64 * 11),
        ("hardware", _ptr),
        ("pacing", _ptr),
    ]


class BlockRecord(ctypes.Structure):
    """``cosim_block``: one call's rows, its progress cell, and what it reports back."""

    _fields_ = [
        ("k_start", _i64),
        ("n_rows", _i64),
        ("step_first", _i32),
        ("n_columns", _i32),
        ("rand", _ptr),
        ("y", _ptr),
        ("rows", _ptr),
        ("stop_values", _ptr),
        ("progress_ints", _ptr),
        ("progress_times", _ptr),
        ("progress_stage", _i64),
        ("rows_done", _i64),
        ("status", _i32),
        ("noise", _ptr),
        ("lateness", _ptr),
    ]


#: The records ``cosim_run_block`` reads (:func:`layout_differences` checks each): its four
#: arguments in their order, then the two the signals record points to.
RECORDS = (PlantRecord, ControllerRecord, SignalsRecord, BlockRecord, HardwareRecord, PacingRecord)


@cache
def kernel_library() -> ctypes.CDLL:
    """The kernel's library (built on first use), ``cosim_run_block``'s prototype set."""
    # the Model Exchange step is called by address in its own library: only its headers here
    library = c_library(
        "cosim_loop_kernel",
        (*SOURCES, *(s for s in FMI_SOURCES if s.suffix == ".h")),
        "the compiled loop's kernel (cosim/loop/csrc)",
    )
    run_block = library.cosim_run_block
    run_block.restype = _i32
    run_block.argtypes = [ctypes.POINTER(record) for record in RECORDS[:4]]
    library.cosim_loop_layout.restype = _i64
    library.cosim_loop_layout.argtypes = [_i64, _i64]
    return library


def layout_differences() -> list[str]:
    """Where a ctypes record and its C struct disagree (size or a field's offset); empty when they agree."""
    layout = kernel_library().cosim_loop_layout
    problems = []
    for index, record in enumerate(RECORDS):
        if layout(index, -1) != ctypes.sizeof(record):
            problems.append(f"{record.__name__}: size {ctypes.sizeof(record)}, the C struct's {layout(index, -1)}")
        for i, (name, *_) in enumerate(record._fields_):
            offset = getattr(record, name).offset
            if layout(index, i) != offset:
                problems.append(f"{record.__name__}.{name}: offset {offset}, the C struct's {layout(index, i)}")
        if layout(index, len(record._fields_)) != -1:
            problems.append(f"{record.__name__}: the C struct has more fields than {len(record._fields_)}")
    return problems
