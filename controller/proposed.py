"""The paper's controller: RBF estimator + fixed-time integral sliding-mode control.

Continuous-time law (controller.md, paper eq. 17-37 and 46-48)::

    phi_i(e) = exp(-||e - c_i||^2 / (2 sigma_i^2))                     (17, 52)
    tau e_f' + e_f = e,  tau u_f' + u_f = u,  tau phi_f' + phi_f = phi(e) (19-21)
    y_f = (e - e_f)/tau - A e_f - B u_f                                (22-24, factor tau kept)
    P' = -rho P + ||B||^2 phi_f phi_f^T,   Q' = -rho Q + phi_f (B^T y_f)  (25-26)
    Gamma = P w_hat - Q                                                (30)
    w_hat' = Lambda (Phi phi s - mu Gamma - mu ||Gamma|| Gamma - mu0 sg(Gamma))   (31)
    s = E e - E e(0) - integral_0^t E (A + B H) e dt                   (33)
    u = H e + u_d + u_s,  u_d = -phi^T w_hat                           (32, 36)
    u_s = -a1 Phi s - a2 Phi s |Phi s| / ((Phi s)^2 + eps) - a3 Phi s |s| - a4 Phi sg(Phi s)   (37)

with ``Phi = E B``. The adaptive-bound variant (Corollary 1) replaces ``a2`` by
``eps_r_hat zeta``, its last term by ``-a4 Phi sg(s)``, and the adaptive law by
``w_hat' = Lambda Phi phi s`` and ``eps_r_hat' = eta |Phi s|``, both only while
``|Phi s| > eps / (zeta - 1)`` (46-48).

Discretisation at the communication step h (``step`` at t_k = t0 + k h)
------------------------------------------------------------------------
u_k and the recorded signals use only e_k and the states at t_k. Then:

* filters, exactly for inputs held over the step: ``x_(k+1) = k_f x_k + (1 - k_f) v_k``
  with ``k_f = exp(-h / tau)`` and ``v_k`` = e_k, u_k, phi(e_k);
* memory, the ``-rho`` decay exact and the integrand held at its t_k value:
  ``P_(k+1) = exp(-rho h) P_k + (1 - exp(-rho h))/rho ||B||^2 phi_f,k phi_f,k^T`` (Q alike,
  with ``y_f,k`` formed from e_k, e_f,k, u_f,k);
* adaptive laws (31), (47), (48): one forward-Euler step, ``w_(k+1) = w_k + h w_dot(t_k)``;
* the integral of (33): left-rectangle rule, ``I_(k+1) = I_k + h E (A + B H) e_k``, so
  ``s_0 = 0`` exactly.

With ``e_f(0) = 0`` (as specified) and ``e(0) != 0`` the regression target starts at
``y_f ~ e(0)/tau`` and decays with ``tau``: a transient of the paper's filter, kept as
specified; it gives Q a small kick that the forgetting rate rho removes.

Actuator limit and anti-windup (option ``u_max``)
-------------------------------------------------
With ``u_max`` set, the controller outputs ``u_k = sat(u_c,k)``, ``u_c = H e + u_d + u_s``
the command of (32). Eq. (33) integrates ``E (A + B H) e``, i.e. it assumes the
whole of ``u_c`` reaches the plant; when it does not, ``s' = Phi (sat(u_c) - H e) + ...``
drifts by ``Phi (sat(u_c) - u_c)``, ``u_s`` grows with it and the surface winds up.
The integral therefore integrates the applied, saturated force (back-calculation):
``I_(k+1) = I_k + h [E (A + B H) e_k + Phi (sat(u_c,k) - u_c,k)]``, which gives
``s' = Phi (u_d + u_s) + E B d`` whether the actuator saturates or not: the
nominal part alone absorbs the deficit, s sees none of it. Without saturation the
extra term is exactly 0 (eq. 33 unchanged). The filter ``u_f`` (21) takes the
applied ``u_k`` too (the regression of eq. 22-24 must see what reached the plant).
``u_n``, ``u_d``, ``u_s`` are recorded as commanded.

Error filters (option ``error_filter``)
---------------------------------------
With time constants ``tau_e`` set, the law sees the filtered error
``y_k = y_(k-1) + (1 - k_e)(e_k - y_(k-1))``, ``k_e = exp(-h / tau_e)``, ``y_(-1) = e(0)``,
per component in place of e_k (everything above then reads y for e); a component with
``tau_e = 0`` is passed as measured (the default for all four).

Options for the comparison study: ``estimator.enabled = False`` (no ``u_d``),
``fixed_time_terms = False`` (no a3, a4 terms), ``estimator_fixed_time_terms = False``
(no ``mu ||Gamma|| Gamma``, ``mu0 sg(Gamma)``), and the sign function of Remark 5.

The reference ``r`` and time ``t`` are not used: the controller is time-invariant and
has no feed-forward (controller.md, "Signals").

Two implementations of the same arithmetic (keyword ``core``)
--------------------------------------------------------------
``core="c"`` (default): the C core, ``cc_proposed_step`` of ``controller/csrc``, called
through ctypes (:mod:`controller.native`) on the packed arrays ``par``/``state``/``sig``
(layout: ``controller/csrc/ccore_layout.h``); the compiled loop calls the same function
by its address on the same arrays (:meth:`ProposedController.native_step`).
``core="python"``: :class:`controller.core_python.ProposedPython`, the readable numpy
transcription of controller.md that the C core is tested against (to 1e-12); it has
no compiled form (:meth:`ProposedController.native_step` returns None).
"""

from __future__ import annotations

import copy
import math
from typing import Any, Literal, TypeVar

import numpy as np
import numpy.typing as npt

from controller import core_layout as CL
from controller.core_python import ProposedPython
from controller.design import closed_loop_poles, finite_array
from controller.design_fixed_time import FixedTimeBound, fixed_time_bound
from controller.errors import ControllerConfigError
from controller.native import NativeController, NativeStep  # (the library itself is loaded on first use)
from controller.params import ProposedParams

_FLOAT64 = np.dtype(np.float64)
FloatArray = npt.NDArray[np.float64]
#: The implementations a controller can step with (keyword ``core``).
Core = Literal["c", "python"]
CORES: tuple[str, ...] = ("c", "python")


def check_core(owner: str, core: Any) -> Core:
    """Return ``core`` if it names an implementation (:data:`CORES`), else raise ControllerConfigError."""
    if core == "c":
        return "c"
    if core == "python":
        return "python"
    raise ControllerConfigError(f"{owner}: core must be one of {list(CORES)}, got {core!r}")


_Owner = TypeVar("_Owner")


def _independent_copy(controller: _Owner) -> _Owner:
    """A shallow copy of ``controller`` whose ``_core`` (arrays, states) is its own."""
    twin = object.__new__(type(controller))
    twin.__dict__.update(vars(controller))
    twin._core = copy.deepcopy(vars(controller)["_core"])  # type: ignore[attr-defined]
    return twin


def _as_error_vector(name: str, value: Any) -> np.ndarray:
    return np.ascontiguousarray(
        finite_array(
            name, value, (4,), error=ControllerConfigError, expected="4 numbers [e_d, e_theta, e_d_dot, e_theta_dot]"
        )
    )


def _poles_to_json(poles: np.ndarray) -> list[list[float]]:
    return [[float(p.real), float(p.imag)] for p in poles]


#: Unit and description of every signal the proposed controllers record (``signal_info``).
#: Units follow from the laws: u = H e + u_d + u_s is a force (N); phi is dimensionless,
#: so w_hat and xi_hat = phi^T w_hat are in N; s' = Phi (u_c + lumped uncertainty) with
#: Phi = E B taken dimensionless makes s a force times time (N.s). P and Gamma carry the
#: squared norm of the design model's B, whose entries are accelerations per newton in
#: mixed units (1/kg for the cart row, rad/(kg.m) for the angle row): "|B|^2" stands for
#: that factor, not for one SI unit.
PROPOSED_SIGNAL_INFO: dict[str, tuple[str, str]] = {
    "s": ("N.s", "integral sliding variable s_k = E e_k - E e_0 - h sum_(j<k) E (A + B H) e_j (eq. 33); s_0 = 0"),
    "xi_hat": (
        "N",
        "RBF estimate phi(e_k)^T w_hat_k of the lumped matched uncertainty (eq. 36); u_d = -xi_hat when the "
        "estimator is on",
    ),
    "w_hat_1": ("N", "RBF weight estimate w_hat_1 of the centre c_1 (eq. 31 or 47), in N since phi is dimensionless"),
    "w_hat_2": ("N", "RBF weight estimate w_hat_2 of the centre c_2 (eq. 31 or 47)"),
    "w_hat_3": ("N", "RBF weight estimate w_hat_3 of the centre c_3 (eq. 31 or 47)"),
    "w_hat_4": ("N", "RBF weight estimate w_hat_4 of the centre c_4 (eq. 31 or 47)"),
    "u_n": ("N", "nominal term H e_k of u_k (eq. 32)"),
    "u_d": ("N", "estimator term -phi(e_k)^T w_hat_k of u_k (eq. 36); 0 with the estimator off"),
    "u_s": ("N", "robust fixed-time sliding-mode term of u_k (eq. 37, or eq. 46 for the adaptive-bound variant)"),
    "gamma_norm": ("|B|^2.N.s", "Euclidean norm of Gamma = P w_hat - Q (eq. 30) at t_k; 0 with the estimator off"),
    "lambda_min_P": (
        "|B|^2.s",
        "smallest eigenvalue of the memory matrix P (eq. 25) at t_k, the excitation that T_max uses; 0 with the "
        "estimator off",
    ),
    "eps_r_hat": (
        "N",
        "on-line estimate of the lumped-uncertainty bound eps_r (eq. 48, Corollary 1), used in place of a2 in eq. 46",
    ),
}


#: Where each signal lives in the C core's signal vector (``CC_PROPOSED_G_*``): the
#: order of ``signal_names`` follows it.
PROPOSED_SIGNAL_OFFSETS: dict[str, int] = {
    "s": CL.PROPOSED_G_S,
    "xi_hat": CL.PROPOSED_G_XI,
    **{f"w_hat_{i + 1}": CL.PROPOSED_G_W + i for i in range(4)},
    "u_n": CL.PROPOSED_G_UN,
    "u_d": CL.PROPOSED_G_UD,
    "u_s": CL.PROPOSED_G_US,
    "gamma_norm": CL.PROPOSED_G_GAMMA_NORM,
    "lambda_min_P": CL.PROPOSED_G_LMIN,
    "eps_r_hat": CL.PROPOSED_G_EPS_R,
}


def pack_proposed(p: ProposedParams) -> FloatArray:
    """The C core's parameter vector ``par`` (``CC_PROPOSED_P_*``) for ``p``, read-only.

    Derived constants are formed here once: ``1/(2 sigma_i^2)``, ``E (A + B H)``,
    ``Phi = E B``, ``k_f = exp(-h/tau)``, ``k_r = exp(-rho h)``, ``g_r = (1 - k_r)/rho``,
    ``||B||^2``, the dead zone ``eps / (zeta - 1)`` and the error filters'
    ``exp(-h/tau_e)``; switched-off terms get a zero gain.
    """
    par = np.zeros(CL.PROPOSED_PAR_SIZE)
    par[CL.PROPOSED_P_A : CL.PROPOSED_P_A + 16] = p.A.reshape(16)
    par[CL.PROPOSED_P_B : CL.PROPOSED_P_B + 4] = p.B
    par[CL.PROPOSED_P_H : CL.PROPOSED_P_H + 4] = p.H
    par[CL.PROPOSED_P_E : CL.PROPOSED_P_E + 4] = p.E
    par[CL.PROPOSED_P_CENTRES : CL.PROPOSED_P_CENTRES + 16] = p.rbf.centres.reshape(16)
    par[CL.PROPOSED_P_INV2S2 : CL.PROPOSED_P_INV2S2 + 4] = 1.0 / (2.0 * p.rbf.widths**2)
    par[CL.PROPOSED_P_LAMBDA : CL.PROPOSED_P_LAMBDA + 4] = p.estimator.Lambda
    par[CL.PROPOSED_P_EAH : CL.PROPOSED_P_EAH + 4] = p.E @ (p.A + np.outer(p.B, p.H))
    par[CL.PROPOSED_P_PHI] = p.Phi
    fixed = 1.0 if p.fixed_time_terms else 0.0
    par[CL.PROPOSED_P_A1] = p.a1
    par[CL.PROPOSED_P_A2] = p.a2
    par[CL.PROPOSED_P_A3] = p.a3 * fixed
    par[CL.PROPOSED_P_A4] = p.a4 * fixed
    par[CL.PROPOSED_P_EPS] = p.eps
    par[CL.PROPOSED_P_TAU] = p.estimator.tau
    par[CL.PROPOSED_P_KF] = math.exp(-p.h / p.estimator.tau)
    # exact step of M' = -rho M + F with F held: M_(k+1) = k_r M_k + g_r F_k
    par[CL.PROPOSED_P_KR] = math.exp(-p.estimator.rho * p.h)
    par[CL.PROPOSED_P_GR] = -math.expm1(-p.estimator.rho * p.h) / p.estimator.rho
    par[CL.PROPOSED_P_NB2] = float(p.B @ p.B)
    par[CL.PROPOSED_P_MU] = p.estimator.mu
    estimator_fixed = 1.0 if p.estimator_fixed_time_terms else 0.0
    par[CL.PROPOSED_P_MU_CUBIC] = p.estimator.mu * estimator_fixed
    par[CL.PROPOSED_P_MU0] = p.estimator.mu0 * estimator_fixed
    par[CL.PROPOSED_P_SIGN_KIND] = p.sign.code
    par[CL.PROPOSED_P_SIGN_B] = p.sign.b
    par[CL.PROPOSED_P_SIGN_EPS] = p.sign.eps
    par[CL.PROPOSED_P_ESTIMATOR] = 1.0 if p.estimator.enabled else 0.0
    par[CL.PROPOSED_P_VARIANT] = 1.0 if p.adaptive_bound else 0.0
    par[CL.PROPOSED_P_ZETA] = p.zeta
    par[CL.PROPOSED_P_ETA] = p.eta
    par[CL.PROPOSED_P_H_STEP] = p.h
    par[CL.PROPOSED_P_DEADZONE] = p.eps / (p.zeta - 1.0)
    par[CL.PROPOSED_P_UMAX] = math.inf if p.u_max is None else p.u_max
    par[CL.PROPOSED_P_EPS_R0] = p.eps_r_hat0
    # the error filters' exp(-h / tau_e); 0 (no filter) where tau_e = 0
    par[CL.PROPOSED_P_KE : CL.PROPOSED_P_KE + 4] = [math.exp(-p.h / tau) if tau > 0 else 0.0 for tau in p.error_filter]
    par.flags.writeable = False
    return par


class ProposedController:
    """The paper's adaptive fixed-time integral SMC (or its adaptive-bound variant).

    Parameters
    ----------
    params : ProposedParams
        Validated parameters; ``params.adaptive_bound`` selects eq. (46)-(48).
    design_facts : dict, optional
        JSON-serialisable facts about how H was obtained, copied into ``report()``.
    core : {"c", "python"}
        ``"c"`` (default): step in the C core (ctypes, a few microseconds a step);
        ``"python"``: step in the readable numpy reference
        (:class:`controller.core_python.ProposedPython`), tens of microseconds a step.

    Notes
    -----
    ``step`` accepts any 4-vector but is fastest for a contiguous float64 numpy array.
    """

    def __init__(self, params: ProposedParams, *, design_facts: dict | None = None, core: Core = "c") -> None:
        if not isinstance(params, ProposedParams):
            raise ControllerConfigError(f"ProposedController needs a ProposedParams, got {type(params).__name__}")
        self.core: Core = check_core("ProposedController", core)
        self.params = params
        self.name = "proposed-adaptive-bound" if params.adaptive_bound else "proposed"
        names = sorted(PROPOSED_SIGNAL_OFFSETS, key=PROPOSED_SIGNAL_OFFSETS.__getitem__)
        if not params.adaptive_bound:
            names.remove("eps_r_hat")
        self.signal_names: tuple[str, ...] = tuple(names)
        self.signal_info: dict[str, tuple[str, str]] = {n: PROPOSED_SIGNAL_INFO[n] for n in names}
        self._poles = closed_loop_poles(params.A, params.B, params.H)
        self._design_facts = dict(design_facts or {})
        self._core: NativeController | ProposedPython
        if self.core == "c":  # loads (or builds) the library on first use
            self._core = NativeController("proposed", pack_proposed(params), n_signals=len(names))
        else:
            self._core = ProposedPython(params, self.signal_names)

    def __copy__(self) -> ProposedController:
        """A controller that steps independently of this one, from its current state (its own
        state arrays; parameters shared). The exported FMU's read-before-step relies on it."""
        return _independent_copy(self)

    def reset(self, e0: np.ndarray, t0: float = 0.0) -> None:
        """Zero every filter, memory and estimate; start the integral surface at ``e0`` (4,) at ``t0`` (s)."""
        self._core.reset(_as_error_vector("e0", e0), t0)

    def step(self, t: float, e: np.ndarray, r: float = 0.0) -> float:
        """Return u_k (N) for the error ``e`` (4,) at t_k (s) and advance the states to t_(k+1)."""
        # `is` on the (singleton) float64 dtype: half the cost of dtype == np.float64 per step
        if not (type(e) is np.ndarray and e.dtype is _FLOAT64 and e.shape == (4,) and e.flags.c_contiguous):
            e = _as_error_vector("e", e)
        return self._core.step(e, r)

    def signals(self) -> np.ndarray:
        """Return the signals behind the last ``step`` (a new array ordered as ``signal_names``)."""
        return self._core.sig.copy()

    def native_step(self) -> NativeStep | None:
        """The C step a compiled loop calls (:class:`controller.native.NativeStep`: the
        address of ``cc_proposed_step`` and the arrays it works on, not copies, so the
        controller stays consistent after such a loop); None with ``core="python"``: the
        reference has no compiled form, so a master runs it in its Python loop."""
        return self._core.native_step() if isinstance(self._core, NativeController) else None

    # -- read-only views of the internal state (inspection; the report holds the design) --
    def estimator_state(self) -> dict[str, Any]:
        """Return copies of the estimator's states at the current time (after the last step)."""
        if not isinstance(self._core, NativeController):
            return self._core.estimator_state()
        st = self._core.state
        return {
            "e_f": st[CL.PROPOSED_S_EF : CL.PROPOSED_S_EF + 4].copy(),
            "u_f": float(st[CL.PROPOSED_S_UF]),
            "phi_f": st[CL.PROPOSED_S_PHIF : CL.PROPOSED_S_PHIF + 4].copy(),
            "P": st[CL.PROPOSED_S_P : CL.PROPOSED_S_P + 16].reshape(4, 4).copy(),
            "Q": st[CL.PROPOSED_S_Q : CL.PROPOSED_S_Q + 4].copy(),
            "w_hat": st[CL.PROPOSED_S_W : CL.PROPOSED_S_W + 4].copy(),
            "eps_r_hat": float(st[CL.PROPOSED_S_EPS_R]),
            "integral": float(st[CL.PROPOSED_S_INTEGRAL]),
        }

    @property
    def lambda_min_P_max(self) -> float:
        """Largest lambda_min(P) seen since the last reset (|B|^2.s)."""
        if not isinstance(self._core, NativeController):
            return self._core.lambda_min_P_max
        return float(self._core.state[CL.PROPOSED_S_LMIN_MAX])

    def report(self) -> dict[str, Any]:
        """Return JSON-serialisable gains, design facts and the fixed-time bound of this run."""
        p = self.params
        est = p.estimator
        report: dict[str, Any] = {
            "method": self.name,
            "h": p.h,
            "H": p.H.tolist(),
            "E": p.E.tolist(),
            "Phi": p.Phi,
            "poles_A_plus_BH": _poles_to_json(self._poles),
            "a1": p.a1,
            "a2": None if p.adaptive_bound else p.a2,
            "a3": p.a3,
            "a4": p.a4,
            "eps": p.eps,
            "sign": {"kind": p.sign.kind, "b": p.sign.b, "eps": p.sign.eps},
            "rbf": {"centres": p.rbf.centres.tolist(), "widths": p.rbf.widths.tolist()},
            "estimator": {
                "enabled": est.enabled,
                "tau": est.tau,
                "rho": est.rho,
                "Lambda": est.Lambda.tolist(),
                "mu": None if p.adaptive_bound else est.mu,
                "mu0": None if p.adaptive_bound else est.mu0,
            },
            "fixed_time_terms": p.fixed_time_terms,
            "estimator_fixed_time_terms": None if p.adaptive_bound else p.estimator_fixed_time_terms,
            "adaptive_bound": p.adaptive_bound,
            "lambda_min_P_max": self.lambda_min_P_max,
            "u_max": p.u_max,
            "error_filter": p.error_filter.tolist(),
            **self._design_facts,
        }
        if p.adaptive_bound:
            report.update(
                zeta=p.zeta,
                eta=p.eta,
                eps_r_hat0=p.eps_r_hat0,
                eps_r_hat_final=self.estimator_state()["eps_r_hat"],
                fixed_time_bound={
                    "applicable": False,
                    "reason": "Corollary 1 proves bounded convergence only; Theorem 1's T_max does not apply",
                },
            )
        else:
            bound = self.fixed_time_bound()
            report["fixed_time_bound"] = {"applicable": True, **bound.to_dict()}
        return report

    def fixed_time_bound(self, *, theta_L: float | None = None, lambda_min_P: float | None = None) -> FixedTimeBound:
        """Return Theorem 1's :class:`~controller.design_fixed_time.FixedTimeBound` for this controller.

        Parameters
        ----------
        theta_L : float, optional
            Default ``params.theta_L``.
        lambda_min_P : float, optional
            Default: the largest lambda_min(P) seen since the last reset.
        """
        p = self.params
        fixed = 1.0 if p.fixed_time_terms else 0.0
        # the V^(3/2) and V^(1/2) terms of the estimator come from mu ||Gamma|| Gamma and mu0 sg(Gamma)
        estimator_fixed = 1.0 if (p.estimator_fixed_time_terms and p.estimator.enabled) else 0.0
        return fixed_time_bound(
            a3=p.a3 * fixed,
            a4=p.a4 * fixed,
            Phi=p.Phi,
            mu=p.estimator.mu * estimator_fixed,
            mu0=p.estimator.mu0 * estimator_fixed,
            Lambda=p.estimator.Lambda,
            lambda_min_P=self.lambda_min_P_max if lambda_min_P is None else lambda_min_P,
            theta_L=p.theta_L if theta_L is None else theta_L,
        )
