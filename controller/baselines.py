"""Baseline controllers on the same interface: state feedback, LQR, conventional SMC.

None of them has an estimator. They exist so the comparison study can run every method
on the same plant and scenarios (scenarios.md, "The paper's Table 2").

Each steps through the C core by default (``core="c"``: ``cc_linear_step``,
``cc_smc_step`` of ``controller/csrc``, via :mod:`controller.native`) or through the
readable numpy reference (``core="python"``: :mod:`controller.core_python`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from controller import core_layout as CL
from controller.core_python import LinearPython, SlidingModePython
from controller.design import as_system
from controller.design_classical import sliding_poles
from controller.errors import ControllerConfigError, DesignError
from controller.native import NativeController, NativeStep
from controller.params import SignFunction, _frozen_array, _positive, validate_hurwitz
from controller.proposed import _FLOAT64, Core, _as_error_vector, _independent_copy, _poles_to_json, check_core

FloatArray = npt.NDArray[np.float64]


def _error_vector(e: Any) -> FloatArray:
    if type(e) is np.ndarray and e.dtype is _FLOAT64 and e.shape == (4,) and e.flags.c_contiguous:
        return e
    return _as_error_vector("e", e)


class StateFeedbackController:
    """``u = H e`` (paper eq. 32 without ``u_c``); also the LQR baseline with ``H = -K``.

    Parameters
    ----------
    A, B : array_like
        Design model (used to validate ``H`` and report the poles).
    H : array_like, shape (4,)
        Gain; ``A + B H`` must be Hurwitz.
    h : float
        Communication step (s); the law is static, ``h`` is only reported.
    name : str
        ``"state-feedback"`` or ``"lqr"``.
    design : dict, optional
        JSON-serialisable facts about how ``H`` was obtained, copied into ``report()``.
    core : {"c", "python"}
        Step in the C core (default) or in the numpy reference.
    """

    signal_names: tuple[str, ...] = ("u_n",)
    #: Unit and description of each signal (see :mod:`controller.base`).
    signal_info: ClassVar[dict[str, tuple[str, str]]] = {"u_n": ("N", "the whole control force u_k = H e_k")}

    def __init__(
        self,
        *,
        A: Any,
        B: Any,
        H: Any,
        h: float,
        name: str = "state-feedback",
        design: dict[str, Any] | None = None,
        core: Core = "c",
    ) -> None:
        try:
            A_arr, B_arr = as_system(A, B)
        except DesignError as exc:
            raise ControllerConfigError(f"{name}: {exc}") from exc
        self.H = _frozen_array(name, "H", H, (A_arr.shape[0],))
        self._poles = validate_hurwitz(name, A_arr, B_arr, self.H)
        self.h = _positive(name, "h", h)
        self.name = name
        self.core: Core = check_core(name, core)
        self._design = dict(design or {})
        if self.H.shape != (4,):
            raise ControllerConfigError(f"{name}: the controller is written for 4 error states, H has {self.H.shape}")
        self._core: NativeController | LinearPython
        if self.core == "c":  # loads (or builds) the library on first use
            par = np.zeros(CL.LINEAR_PAR_SIZE)
            par[CL.LINEAR_P_H : CL.LINEAR_P_H + 4] = self.H
            self._core = NativeController("linear", par, n_signals=1)
        else:
            self._core = LinearPython(self.H)

    def __copy__(self) -> StateFeedbackController:
        """A controller that steps independently of this one (its own record)."""
        return _independent_copy(self)

    def reset(self, e0: np.ndarray, t0: float = 0.0) -> None:
        """Nothing to reset but the last output; ``e0`` (4,) is checked for shape, ``t0`` in s."""
        self._core.reset(_as_error_vector("e0", e0), t0)

    def step(self, t: float, e: np.ndarray, r: float = 0.0) -> float:
        """Return ``u = H e`` (N) for the error ``e`` (4,) at ``t`` (s)."""
        return self._core.step(_error_vector(e), r)

    def native_step(self) -> NativeStep | None:
        """The C step a compiled loop calls (:class:`controller.native.NativeStep`), or
        None with ``core="python"``."""
        return self._core.native_step() if isinstance(self._core, NativeController) else None

    def signals(self) -> np.ndarray:
        """``[u_n]`` (N) of the last step."""
        return self._core.sig.copy()

    def report(self) -> dict[str, Any]:
        """Gains and closed-loop poles."""
        return {
            "method": self.name,
            "h": self.h,
            "H": self.H.tolist(),
            "poles_A_plus_BH": _poles_to_json(self._poles),
            **self._design,
        }


@dataclass(frozen=True)
class SlidingModeParams:
    """Parameters of the conventional sliding-mode controller (reaching phase included).

    Attributes
    ----------
    A : numpy.ndarray, shape (4, 4)
    B : numpy.ndarray, shape (4,)
    E : numpy.ndarray, shape (4,)
        Linear surface ``sigma = E e``; ``E B`` must be non-zero and the sliding
        dynamics (:func:`controller.design_classical.sliding_poles`) Hurwitz.
    h : float
        Communication step (s, > 0).
    reaching_rate : float
        ``k_r`` (1/s, >= 0) of the reaching law ``sigma' = -k_r sigma - k_s sg(sigma)``.
    switching_gain : float
        ``k_s`` (> 0), in the units of ``E B u``; must exceed the matched disturbance
        ``|E B| |d|`` for sliding to be reached and kept.
    sign : SignFunction
    """

    A: Any
    B: Any
    E: Any
    h: float
    reaching_rate: float = 2.0
    switching_gain: float = 2.0
    sign: SignFunction = field(default_factory=SignFunction)

    def __post_init__(self) -> None:
        owner = "SlidingModeParams"
        try:
            A, B = as_system(self.A, self.B)
        except DesignError as exc:
            raise ControllerConfigError(f"{owner}: {exc}") from exc
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        E = _frozen_array(owner, "E", self.E, (A.shape[0],))
        if abs(float(E @ B)) < 1e-12:
            raise ControllerConfigError(f"{owner}.E = {E.tolist()} gives E B = {float(E @ B):.3g}; it must be non-zero")
        poles = sliding_poles(A, B, E)
        if not np.max(poles.real) < 0.0:
            raise ControllerConfigError(
                f"{owner}.E = {E.tolist()} gives unstable sliding dynamics: poles {np.round(poles, 6).tolist()} "
                "(every real part must be < 0; choose E = 'ackermann' with stable sliding_poles)"
            )
        object.__setattr__(self, "E", E)
        object.__setattr__(self, "h", _positive(owner, "h", self.h))
        object.__setattr__(
            self, "reaching_rate", _positive(owner, "reaching_rate", self.reaching_rate, allow_zero=True)
        )
        object.__setattr__(self, "switching_gain", _positive(owner, "switching_gain", self.switching_gain))
        if not isinstance(self.sign, SignFunction):
            raise ControllerConfigError(f"{owner}.sign must be a SignFunction, got {self.sign!r}")


class SlidingModeController:
    """Conventional SMC: linear surface ``sigma = E e``, equivalent control plus switching.

    ::

        u = u_eq + u_sw,   u_eq = -(E B)^-1 E A e,
        u_sw = -(E B)^-1 (k_r sigma + k_s sg(sigma))

    so on the design model ``sigma' = -k_r sigma - k_s sg(sigma) + E B d`` for a matched
    disturbance ``d``. ``sigma(0) = E e(0)`` is generally non-zero: the error first
    travels to the surface (the reaching phase the integral surface of eq. 33 avoids),
    then slides with the poles of :func:`controller.design_classical.sliding_poles`. No estimator.

    Parameters
    ----------
    params : SlidingModeParams
    core : {"c", "python"}
        Step in the C core (default) or in the numpy reference.
    """

    signal_names: tuple[str, ...] = ("sigma", "u_eq", "u_sw")
    #: Unit and description of each signal (see :mod:`controller.base`). sigma' = E A e + E B u
    #: with E B taken dimensionless makes sigma a force times time, like s of the proposed law.
    signal_info: ClassVar[dict[str, tuple[str, str]]] = {
        "sigma": (
            "N.s",
            "linear sliding variable sigma_k = E e_k (no integral term: sigma_0 = E e_0, the reaching phase)",
        ),
        "u_eq": ("N", "equivalent control -(E B)^-1 E A e_k"),
        "u_sw": ("N", "reaching/switching term -(E B)^-1 (k_r sigma_k + k_s sg(sigma_k))"),
    }

    def __init__(self, params: SlidingModeParams, *, core: Core = "c") -> None:
        if not isinstance(params, SlidingModeParams):
            raise ControllerConfigError(f"SlidingModeController needs a SlidingModeParams, got {type(params).__name__}")
        self.params = params
        self.name = "smc"
        self.core: Core = check_core("SlidingModeController", core)
        if params.A.shape != (4, 4):
            raise ControllerConfigError(f"smc: the controller is written for 4 error states, A has {params.A.shape}")
        self._core: NativeController | SlidingModePython
        if self.core == "c":  # loads (or builds) the library on first use
            Phi = float(params.E @ params.B)
            par = np.zeros(CL.SMC_PAR_SIZE)
            par[CL.SMC_P_E : CL.SMC_P_E + 4] = params.E
            par[CL.SMC_P_EA : CL.SMC_P_EA + 4] = (params.E @ params.A) / Phi
            par[CL.SMC_P_INV_PHI] = 1.0 / Phi
            par[CL.SMC_P_KR] = params.reaching_rate
            par[CL.SMC_P_KS] = params.switching_gain
            par[CL.SMC_P_SIGN_KIND] = params.sign.code
            par[CL.SMC_P_SIGN_B] = params.sign.b
            par[CL.SMC_P_SIGN_EPS] = params.sign.eps
            self._core = NativeController("smc", par, n_signals=3)
        else:
            self._core = SlidingModePython(
                A=params.A,
                B=params.B,
                E=params.E,
                reaching_rate=params.reaching_rate,
                switching_gain=params.switching_gain,
                sign=params.sign,
            )

    def __copy__(self) -> SlidingModeController:
        """A controller that steps independently of this one (its own record)."""
        return _independent_copy(self)

    def reset(self, e0: np.ndarray, t0: float = 0.0) -> None:
        """Nothing to reset but the record; ``e0`` (4,) is checked for shape, ``t0`` in s."""
        self._core.reset(_as_error_vector("e0", e0), t0)

    def step(self, t: float, e: np.ndarray, r: float = 0.0) -> float:
        """Return ``u = u_eq + u_sw`` (N) for the error ``e`` (4,) at ``t`` (s)."""
        return self._core.step(_error_vector(e), r)

    def native_step(self) -> NativeStep | None:
        """The C step a compiled loop calls (:class:`controller.native.NativeStep`), or
        None with ``core="python"``."""
        return self._core.native_step() if isinstance(self._core, NativeController) else None

    def signals(self) -> np.ndarray:
        """``[sigma, u_eq, u_sw]`` (N.s, N, N) of the last step."""
        return self._core.sig.copy()

    def report(self) -> dict[str, Any]:
        """Surface, reaching-law gains and sliding poles."""
        p = self.params
        return {
            "method": self.name,
            "h": p.h,
            "E": p.E.tolist(),
            "Phi": float(p.E @ p.B),
            "sliding_poles": _poles_to_json(sliding_poles(p.A, p.B, p.E)),
            "reaching_rate": p.reaching_rate,
            "switching_gain": p.switching_gain,
            "sign": {"kind": p.sign.kind, "b": p.sign.b, "eps": p.sign.eps},
        }


__all__ = ["SlidingModeController", "SlidingModeParams", "StateFeedbackController"]
