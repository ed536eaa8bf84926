"""The controller's C core (``controller/csrc``, libccore) loaded with ctypes.

:func:`load` returns the process's :class:`NativeLibrary`: a ready build from a folder of
:func:`controller.build_cache.add_prebuilt_dir` when one of these sources exists there,
else this machine's build from the build cache (built first if missing, see
:mod:`controller.native_build`). Loading checks the library's ABI version and that its
layout table (``cc_layout``) equals :mod:`controller.core_layout`, so Python never packs
arrays for a library built from another layout.

:class:`NativeController` is one controller's arrays (``par``, ``state``, ``sig``, laid
out as ``controller/csrc/ccore_layout.h`` says) with the kind's C reset and step; its
:meth:`~NativeController.step` calls the C function with argument objects built once,
so a step costs the ctypes call and one 4-element copy; a copy (``copy.copy``,
``copy.deepcopy``, pickling) is an independent controller in the same state, with its
own arrays and argument objects. :class:`NativeReferenceModel`
is the reference model's exact step (``cc_reference_step``).

The C functions check nothing: the arrays handed to them must be C-contiguous float64
of the layout's sizes, which the classes here guarantee.
"""

from __future__ import annotations

import ctypes
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from controller import core_layout as CL
from controller import native_build
from controller.native_build import NativeBuildError

__all__ = [
    "ABI_VERSION",
    "KINDS",
    "NativeBuildError",
    "NativeController",
    "NativeLayoutError",
    "NativeLibrary",
    "NativeReferenceModel",
    "NativeStep",
    "load",
    "open_library",
]

#: The ``CC_ABI_VERSION`` of ``ccore.h`` this binding is written for.
ABI_VERSION = 1

Kind = Literal["proposed", "linear", "smc"]
#: Controller kinds and their (par, state, sig) sizes from the layout.
KINDS: dict[str, tuple[int, int, int]] = {
    "proposed": (CL.PROPOSED_PAR_SIZE, CL.PROPOSED_STATE_SIZE, CL.PROPOSED_SIG_SIZE),
    "linear": (CL.LINEAR_PAR_SIZE, CL.LINEAR_STATE_SIZE, CL.LINEAR_SIG_SIZE),
    "smc": (CL.SMC_PAR_SIZE, CL.SMC_STATE_SIZE, CL.SMC_SIG_SIZE),
}

_VOIDP = ctypes.c_void_p
_DOUBLE = ctypes.c_double
FloatArray = npt.NDArray[np.float64]


class NativeLayoutError(RuntimeError):
    """The loaded library's layout or ABI differs from the one this Python code packs."""


def python_layout() -> dict[str, int]:
    """Every entry of :mod:`controller.core_layout`, name to value."""
    return {name: value for name, value in vars(CL).items() if name.isupper() and isinstance(value, int)}


@dataclass(frozen=True)
class NativeLibrary:
    """A loaded libccore with its functions prototyped.

    Attributes
    ----------
    path : pathlib.Path
        The shared library's file.
    cdll : ctypes.CDLL
        The loaded library.
    """

    path: Path
    cdll: ctypes.CDLL

    def layout(self) -> dict[str, int]:
        """The library's layout table (``cc_layout``), names without the ``CC_`` prefix."""
        function = self.cdll.cc_layout
        count = int(function(None, None, 0))
        names = (ctypes.c_char_p * count)()
        values = (ctypes.c_int * count)()
        function(names, values, count)
        return {(names[i] or b"").decode().removeprefix("CC_"): int(values[i]) for i in range(count)}

    def abi_version(self) -> int:
        """The library's ``CC_ABI_VERSION``."""
        return int(self.cdll.cc_abi_version())

    def sign(self, y: float, kind: int, b: float, eps: float) -> float:
        """``cc_sign``: sg(y) of Remark 5 (``kind`` a ``SIGN_*`` code of :mod:`controller.core_layout`)."""
        return float(self.cdll.cc_sign(y, kind, b, eps))

    def sym4_min_eigenvalue(self, m: Any) -> float:
        """``cc_sym4_min_eigenvalue``: the smallest eigenvalue of the symmetric 4x4 ``m``."""
        matrix = np.ascontiguousarray(np.asarray(m, dtype=np.float64).reshape(16))
        return float(self.cdll.cc_sym4_min_eigenvalue(matrix.ctypes.data))

    def raw_function(self, name: str) -> Any:
        """A fresh, unprototyped ctypes function object for the symbol ``name`` (``restype`` unset)."""
        return self.cdll[name]


def open_library(path: Path) -> NativeLibrary:
    """Load the libccore at ``path``, prototype its functions and check its ABI and layout.

    Raises
    ------
    OSError
        The file does not load here.
    NativeLayoutError
        Its ABI version or layout table differs from this binding's
        (:data:`ABI_VERSION`, :mod:`controller.core_layout`).
    """
    cdll = ctypes.CDLL(str(path))
    cdll.cc_abi_version.restype = ctypes.c_int
    cdll.cc_abi_version.argtypes = []
    cdll.cc_layout.restype = ctypes.c_int
    cdll.cc_layout.argtypes = [_VOIDP, _VOIDP, ctypes.c_int]
    cdll.cc_sign.restype = _DOUBLE
    cdll.cc_sign.argtypes = [_DOUBLE, ctypes.c_int, _DOUBLE, _DOUBLE]
    cdll.cc_sym4_min_eigenvalue.restype = _DOUBLE
    cdll.cc_sym4_min_eigenvalue.argtypes = [_VOIDP]
    for kind in KINDS:
        step = getattr(cdll, f"cc_{kind}_step")
        step.restype = _DOUBLE
        step.argtypes = [_VOIDP, _VOIDP, _VOIDP, _DOUBLE, _VOIDP]
        reset = getattr(cdll, f"cc_{kind}_reset")
        reset.restype = None
        reset.argtypes = [_VOIDP, _VOIDP, _VOIDP, _DOUBLE, _VOIDP]
    cdll.cc_reference_step.restype = None
    cdll.cc_reference_step.argtypes = [_VOIDP, _VOIDP, _DOUBLE, _VOIDP]
    cdll.cc_reference_trajectory.restype = None
    cdll.cc_reference_trajectory.argtypes = [_VOIDP, _VOIDP, _DOUBLE, _DOUBLE, ctypes.c_longlong, _VOIDP]
    library = NativeLibrary(Path(path), cdll)
    if library.abi_version() != ABI_VERSION:
        raise NativeLayoutError(
            f"the controller's C core at {path} has ABI version {library.abi_version()}, this binding "
            f"(controller/native.py) is written for {ABI_VERSION}"
        )
    check_layout(library.layout(), python_layout(), where=str(path))
    return library


def layout_differences(header: dict[str, int], python: dict[str, int]) -> list[str]:
    """What differs between two layouts (name to value), one line each; empty if they agree."""
    lines = []
    for name in sorted(set(header) | set(python)):
        if name not in python:
            lines.append(f"{name}: {header[name]} in the header, missing in Python")
        elif name not in header:
            lines.append(f"{name}: {python[name]} in Python, missing in the header")
        elif header[name] != python[name]:
            lines.append(f"{name}: {header[name]} in the header, {python[name]} in Python")
    return lines


def check_layout(header: dict[str, int], python: dict[str, int], *, where: str) -> None:
    """Raise :class:`NativeLayoutError` naming every difference unless the layouts agree."""
    differences = layout_differences(header, python)
    if differences:
        raise NativeLayoutError(
            f"the layout of the controller's C core ({where}) differs from controller/core_layout.py "
            "(regenerate it: python -m controller.native_build --write-layout):\n  " + "\n  ".join(differences)
        )


_LOADED: list[NativeLibrary] = []


def load() -> NativeLibrary:
    """The process's libccore: a ready build of these sources, else this machine's (built if missing).

    Raises
    ------
    NativeBuildError
        There is no ready build and building one failed (no compiler, or the
        compiler's error, with its command line).
    NativeLayoutError
        The library does not match this binding (see :func:`open_library`).
    """
    if _LOADED:
        return _LOADED[0]
    library = None
    prebuilt = native_build.find_prebuilt()
    if prebuilt is not None:
        try:
            library = open_library(prebuilt)
        except OSError as exc:  # built elsewhere, e.g. against a newer C library than this one
            warnings.warn(
                f"the ready build of the controller's C core at {prebuilt} does not load here ({exc}); "
                "using this machine's own build instead",
                RuntimeWarning,
                stacklevel=2,
            )
    if library is None:
        library = open_library(native_build.build())
    _LOADED.append(library)
    return library


class NativeStep(NamedTuple):
    """A controller's step as a compiled loop calls it: ``u = step(par, state, e, r, sig)``
    (:data:`cc_step_fn` of ``ccore.h``) at ``address``, on these arrays."""

    address: int
    par: FloatArray
    state: FloatArray
    sig: FloatArray


def _as_c_array(name: str, value: Any, size: int) -> FloatArray:
    array = np.ascontiguousarray(np.asarray(value, dtype=np.float64))
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {array.shape}")
    return array


class NativeController:
    """One controller's arrays and the C reset and step of its kind.

    Parameters
    ----------
    kind : {"proposed", "linear", "smc"}
        Which ``cc_<kind>_reset`` / ``cc_<kind>_step`` to call.
    par : array_like
        The packed parameters (``<KIND>_PAR_SIZE`` floats, :mod:`controller.core_layout`);
        copied and made read-only.
    n_signals : int
        How many signals the controller records (``sig``'s length): ``<KIND>_SIG_SIZE``,
        one less for the paper's proposed law (no ``eps_r_hat``); checked against ``par``.
    library : NativeLibrary, optional
        Default :func:`load`.

    Attributes
    ----------
    par, state, sig : numpy.ndarray
        The arrays the C functions work on (``state`` has at least one element, so a
        static kind's pointer is valid too).
    """

    def __init__(self, kind: Kind, par: Any, *, n_signals: int, library: NativeLibrary | None = None) -> None:
        if kind not in KINDS:
            raise ValueError(f"unknown controller kind {kind!r}; expected one of {sorted(KINDS)}")
        par_size, state_size, sig_size = KINDS[kind]
        packed = _as_c_array(f"{kind} par", par, par_size).copy()
        if kind == "proposed":  # the paper's law records no eps_r_hat: the C code writes one signal less
            sig_size = CL.PROPOSED_G_EPS_R + 1 if packed[CL.PROPOSED_P_VARIANT] != 0.0 else CL.PROPOSED_G_EPS_R
        if n_signals != sig_size:
            raise ValueError(f"{kind}: this par makes the C step write {sig_size} signals, not {n_signals}")
        library = load() if library is None else library
        self.kind = kind
        self.library = library
        self.par: FloatArray = packed
        self.par.flags.writeable = False
        self.state: FloatArray = np.zeros(max(state_size, 1))
        self.sig: FloatArray = np.zeros(n_signals)
        self._e: FloatArray = np.zeros(4)
        # argument objects built once: the step passes them as they are
        self._p_par = _VOIDP(self.par.ctypes.data)
        self._p_state = _VOIDP(self.state.ctypes.data)
        self._p_sig = _VOIDP(self.sig.ctypes.data)
        self._p_e = _VOIDP(self._e.ctypes.data)
        self._r = _DOUBLE(0.0)
        self._reset = getattr(library.cdll, f"cc_{kind}_reset")
        step = library.raw_function(f"cc_{kind}_step")  # unprototyped: no argument conversion per call
        step.restype = _DOUBLE
        self._step = step

    def native_step(self) -> NativeStep:
        """What a compiled loop calls: the address of ``cc_<kind>_step`` and these very
        arrays (not copies), so the controller stays consistent after such a loop."""
        address = ctypes.cast(self._step, ctypes.c_void_p).value
        assert address is not None
        return NativeStep(address, self.par, self.state, self.sig)

    def copy(self) -> NativeController:
        """An independent controller in the same state: ``state`` and ``sig`` copied,
        ``par`` and the library shared, its own argument objects."""
        twin = NativeController(self.kind, self.par, n_signals=len(self.sig), library=self.library)
        twin.state[...] = self.state
        twin.sig[...] = self.sig
        return twin

    def __copy__(self) -> NativeController:
        return self.copy()

    def __deepcopy__(self, memo: dict[int, Any]) -> NativeController:
        return self.copy()

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickle as its arrays; the other process loads its own library."""
        return (_rebuild, (self.kind, np.array(self.par), len(self.sig), self.state.copy(), self.sig.copy()))

    def reset(self, e0: FloatArray, t0: float = 0.0) -> None:
        """``cc_<kind>_reset`` with the error ``e0`` (4,) at ``t0`` (s)."""
        self._e[...] = e0
        self._reset(self._p_par, self._p_state, self._p_e, float(t0), self._p_sig)

    def step(self, e: FloatArray, r: float = 0.0) -> float:
        """``cc_<kind>_step``: u_k (N) for the error ``e`` (4,), reference ``r``; advances ``state``."""
        self._e[...] = e
        self._r.value = r
        return self._step(self._p_par, self._p_state, self._p_e, self._r, self._p_sig)


def _rebuild(kind: Kind, par: FloatArray, n_signals: int, state: FloatArray, sig: FloatArray) -> NativeController:
    controller = NativeController(kind, par, n_signals=n_signals)
    controller.state[...] = state
    controller.sig[...] = sig
    return controller


class NativeReferenceModel:
    """The reference model's exact step in C (``cc_reference_step``, eq. 12).

    ``z_r(t_(k+1)) = Phi z_r(t_k) + Gamma w(t_k)`` with ``w(t) = [sin(w_1 t), cos(w_1 t),
    ..., 1]``: the discretisation of :class:`cosim.loop.blocks.ReferenceModel` (the ODE
    driven by the continuous sum of sinusoids r(t), not a zero-order hold of r), so one
    step needs t_k, not only r(t_k).

    Parameters
    ----------
    Phi : array_like, shape (4, 4)
        ``expm(A h)`` (the top-left block of the augmented exponential).
    Gamma : array_like, shape (4, 2 m + 1)
        The exosystem's input columns, ordered as ``w``.
    omegas : sequence of float
        The m angular frequencies (rad/s), m <= ``REFERENCE_MAX_TERMS``.
    library : NativeLibrary, optional
        Default :func:`load`.
    """

    def __init__(self, Phi: Any, Gamma: Any, omegas: Sequence[float], *, library: NativeLibrary | None = None) -> None:
        m = len(omegas)
        Phi_arr = np.asarray(Phi, dtype=np.float64)
        Gamma_arr = np.asarray(Gamma, dtype=np.float64)
        if m > CL.REFERENCE_MAX_TERMS:
            raise ValueError(f"at most {CL.REFERENCE_MAX_TERMS} sinusoids, got {m}")
        if Phi_arr.shape != (4, 4) or Gamma_arr.shape != (4, 2 * m + 1):
            raise ValueError(f"Phi must be 4 x 4 and Gamma 4 x {2 * m + 1}, got {Phi_arr.shape} and {Gamma_arr.shape}")
        if not all(math.isfinite(float(w)) for w in omegas):
            raise ValueError(f"the angular frequencies must be finite, got {list(omegas)}")
        par = np.zeros(CL.REFERENCE_PAR_SIZE)
        par[CL.REFERENCE_P_N_TERMS] = m
        par[CL.REFERENCE_P_PHI : CL.REFERENCE_P_PHI + 16] = Phi_arr.reshape(16)
        gamma = par[CL.REFERENCE_P_GAMMA : CL.REFERENCE_P_GAMMA + 4 * CL.REFERENCE_MAX_EXO].reshape(
            4, CL.REFERENCE_MAX_EXO
        )
        gamma[:, : 2 * m + 1] = Gamma_arr
        par[CL.REFERENCE_P_OMEGA : CL.REFERENCE_P_OMEGA + m] = [float(w) for w in omegas]
        par.flags.writeable = False
        self.par: FloatArray = par
        cdll = (load() if library is None else library).cdll
        self._function = cdll.cc_reference_step
        self._trajectory = cdll.cc_reference_trajectory

    def step(self, zr: Any, t: float) -> FloatArray:
        """Return ``z_r(t_(k+1))`` (4,) from ``z_r(t_k)`` (4,) and ``t = t_k`` (s)."""
        current = _as_c_array("zr", zr, 4)
        out = np.empty(4)
        self._function(self.par.ctypes.data, current.ctypes.data, float(t), out.ctypes.data)
        return out

    def trajectory(self, z0: Any, *, t0: float, h: float, n_steps: int) -> FloatArray:
        """``z_r`` at ``t_k = t0 + k h`` (k = 0..n_steps, k an integer), stepped in C from ``z0``
        (``cc_reference_trajectory``: the bits of one :meth:`step` per point)."""
        start = _as_c_array("z0", z0, 4)
        out = np.empty((n_steps + 1, 4))
        self._trajectory(self.par.ctypes.data, start.ctypes.data, float(t0), float(h), int(n_steps), out.ctypes.data)
        return out
