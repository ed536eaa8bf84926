"""The Model Exchange step in C (``cosim/fmi/csrc``): its library, its record, its arithmetic.

``csrc/dopri5.c`` holds the Dormand-Prince 5(4) arithmetic (stage states, error norm,
step-size factor and control), which the Python integrator
(:class:`cosim.fmi.me_integrator.DormandPrinceIntegrator`) calls through :class:`Dopri5`
and ``csrc/me_step.c`` (``cosim_me_advance``, the integrator's ``advance`` in C) calls
directly: both run the same machine code. A compiled loop calls ``cosim_me_advance``
by its address (:func:`me_advance_address`) with a :class:`MeStepRecord` of the plant's
FMU functions and the integrator's buffers (:class:`cosim.fmi.native.NativeStepInterface`
fills it).

``csrc/controller_step.c`` (``cosim_fmu_controller_step``) steps a controller FMU by
address with the controller core's step signature, on a :class:`FmuControllerRecord`
(:meth:`cosim.fmi.fmu_controller.FmuController.native_step` builds it).
"""

from __future__ import annotations

import ctypes
from functools import cache
from pathlib import Path
from typing import Any

from cosim.fmi.c_library import c_library

__all__ = [
    "HAND_BACK_TYPE",
    "Dopri5",
    "FmuControllerRecord",
    "MeStepRecord",
    "dopri5_library",
    "fmu_controller_step_address",
    "me_advance_address",
]

SOURCE_DIR = Path(__file__).resolve().with_name("csrc")
SOURCES = tuple(sorted(SOURCE_DIR.glob("*.[ch]")))

#: The hand-back callback's C type: ``int64 f(int64 what, int64 status, double t, double aux)``.
HAND_BACK_TYPE = ctypes.CFUNCTYPE(ctypes.c_int64, ctypes.c_int64, ctypes.c_int64, ctypes.c_double, ctypes.c_double)


class MeStepRecord(ctypes.Structure):
    """The ctypes mirror of ``cosim_me_step`` (``csrc/me_step.h``), field for field."""

    _fields_ = [
        ("fmi_version", ctypes.c_int32),
        ("n_states", ctypes.c_int32),
        ("instance", ctypes.c_void_p),
        ("set_time", ctypes.c_void_p),
        ("set_states", ctypes.c_void_p),
        ("get_derivatives", ctypes.c_void_p),
        ("completed_step", ctypes.c_void_p),
        ("enter_event", ctypes.c_void_p),
        ("terminate", ctypes.c_void_p),
        ("hand_back", HAND_BACK_TYPE),
        ("x", ctypes.c_void_p),
        ("xs", ctypes.c_void_p),
        ("K", ctypes.c_void_p),
        ("atol", ctypes.c_void_p),
        ("cells", ctypes.c_void_p),
    ]


class FmuControllerRecord(ctypes.Structure):
    """The ctypes mirror of ``cosim_fmu_controller`` (``csrc/controller_step.h``), field for field."""

    _fields_ = [
        ("instance", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("input_vrs", ctypes.c_void_p),
        ("output_vrs", ctypes.c_void_p),
        ("input_scale", ctypes.c_void_p),
        ("input_offset", ctypes.c_void_p),
        ("output_scale", ctypes.c_void_p),
        ("output_offset", ctypes.c_void_p),
        ("inputs", ctypes.c_void_p),
        ("outputs", ctypes.c_void_p),
        ("z_ref", ctypes.c_void_p),
        ("t0", ctypes.c_double),
        ("h", ctypes.c_double),
        ("n_outputs", ctypes.c_int32),
        ("u_index", ctypes.c_int32),
    ]


@cache
def dopri5_library() -> ctypes.CDLL:
    """The library of ``csrc`` (built on first use), its functions' prototypes set."""
    library = c_library("cosim_me_step", SOURCES, "the Model Exchange step (cosim/fmi/csrc)")
    i64, f64, ptr = ctypes.c_int64, ctypes.c_double, ctypes.c_void_p
    prototypes: dict[str, tuple[Any, list[Any]]] = {
        "cosim_dp_nodes": (None, [ptr]),
        "cosim_dp_stage_state": (None, [i64, ptr, i64, f64, ptr, ptr]),
        "cosim_dp_error_norm": (f64, [ptr, i64, f64, ptr, ptr, ptr, f64]),
        "cosim_dp_step_factor": (f64, [f64]),
        "cosim_dp_trial_step": (i64, [f64, f64, f64, ctypes.POINTER(f64)]),
        "cosim_dp_next_step": (f64, [f64, f64, i64, f64, i64]),
        "cosim_dp_step_collapsed": (i64, [f64, f64]),
        "cosim_me_advance": (i64, [ctypes.POINTER(MeStepRecord), f64, f64]),
        "cosim_me_step_layout": (i64, [i64]),
        "cosim_fmu_controller_step": (f64, [ptr, ptr, ptr, f64, ptr]),
        "cosim_fmu_controller_layout": (i64, [i64]),
    }
    for name, (restype, argtypes) in prototypes.items():
        function = getattr(library, name)
        function.restype, function.argtypes = restype, argtypes
    return library


def fmu_controller_step_address() -> int:
    """The address of ``cosim_fmu_controller_step``, which a compiled loop calls as a controller's step."""
    value = ctypes.cast(dopri5_library().cosim_fmu_controller_step, ctypes.c_void_p).value
    assert value is not None
    return value


def me_advance_address() -> int:
    """The address of ``cosim_me_advance``, which a compiled loop calls."""
    value = ctypes.cast(dopri5_library().cosim_me_advance, ctypes.c_void_p).value
    assert value is not None
    return value


class Dopri5:
    """The Dormand-Prince functions of ``csrc/dopri5.c``, bound once, as the Python
    integrator calls them.

    Arrays are given by address (``array.ctypes.data``: C-contiguous float64); ``K`` is
    7 x n, row-major:

    - ``stage_state(i, K, n, hs, x, xs)``: ``xs = x + hs * sum_{j<i} a_ij K_j``, the state
      at which stage ``i`` (1..6) is evaluated;
    - ``error_norm(K, n, hs, x, xs, atol, rtol)``: the RMS norm of the embedded error
      estimate (Hairer, Norsett, Wanner I, (4.11)); NaN if ``xs`` is not finite;
    - ``step_factor(norm)``: ``0.9 norm^(-1/5)`` in [0.2, 5];
    - ``trial_step(t, stop, step)``: ``(last, hs)``, the step to try from ``t`` toward
      ``stop`` (the last one lands on ``stop`` exactly);
    - ``next_step(step, hs, last, factor, accepted)``: the step size after a trial step;
    - ``step_collapsed(step, t)``: a rejected step's new size is below rounding at ``t``.
    """

    def __init__(self) -> None:
        library = dopri5_library()
        nodes = (ctypes.c_double * 7)()
        library.cosim_dp_nodes(nodes)
        #: The nodes c_0 .. c_6 of the 7 stages.
        self.nodes: tuple[float, ...] = tuple(nodes)
        self.stage_state = library.cosim_dp_stage_state
        self.error_norm = library.cosim_dp_error_norm
        self.step_factor = library.cosim_dp_step_factor
        self.next_step = library.cosim_dp_next_step
        self.step_collapsed = library.cosim_dp_step_collapsed
        self._trial_step = library.cosim_dp_trial_step
        self._hs = ctypes.c_double()
        self._hs_ref = ctypes.byref(self._hs)

    def trial_step(self, t: float, stop: float, step: float) -> tuple[bool, float]:
        """``(last, hs)``: the step to try from ``t`` toward ``stop``."""
        last = self._trial_step(t, stop, step, self._hs_ref)
        return bool(last), self._hs.value
