"""The controllers' arithmetic in plain numpy: the readable reference the C core is tested against.

Each class here follows ``shared/spec/controller.md`` term by term, with the paper's
equation numbers beside the terms, and knows nothing of the C layout: parameters come
from the validated dataclasses, states are named fields, signals are written by name.
It is written for reading, not for speed (tens of microseconds a step); the
controllers use it with ``core="python"`` (:class:`controller.proposed.ProposedController`,
:class:`controller.baselines.StateFeedbackController`,
:class:`controller.baselines.SlidingModeController`), and tests/test_controller_core.py
holds the C core (``controller/csrc``) to it to 1e-12.

Discretisation at the communication step h (``step`` once per t_k = t0 + k h), as
controller.md asks and as the C core does:

* u_k and the recorded signals use only e_k and the states at t_k;
* the first-order filters (eq. 19-21) advance exactly for inputs held over the step:
  ``x_(k+1) = k_f x_k + (1 - k_f) v_k``, ``k_f = exp(-h / tau)``;
* the memory (eq. 25-26) ``M' = -rho M + F`` advances with the decay exact and F held at
  its t_k value: ``M_(k+1) = exp(-rho h) M_k + (1 - exp(-rho h)) / rho F_k``;
* the adaptive laws (eq. 31, 47, 48) take one forward-Euler step, ``w_(k+1) = w_k + h w'(t_k)``;
* the integral of the sliding surface (eq. 33) takes the left-rectangle rule with e_k,
  plus ``Phi (sat(u_c) - u_c)`` under an output limit (back-calculation anti-windup),
  so ``s_0 = 0`` exactly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from controller.params import ProposedParams, SignFunction

__all__ = ["LinearPython", "ProposedPython", "ProposedState", "SlidingModePython"]

FloatArray = npt.NDArray[np.float64]


def _scalar(value: Any) -> float:
    return float(value)


class _Signals:
    """A signal vector written by name, ordered as the controller's ``signal_names``."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self.sig: FloatArray = np.zeros(len(self.names))
        self._index = {name: i for i, name in enumerate(self.names)}

    def record(self, values: dict[str, float]) -> None:
        """Write every recorded signal (``values`` must name each of ``names``)."""
        for name, i in self._index.items():
            self.sig[i] = values[name]

    def clear(self) -> None:
        self.sig[:] = 0.0


@dataclass
class ProposedState:
    """The proposed controller's states at t_k (controller.md, "Filters and regression").

    Attributes
    ----------
    e_f : numpy.ndarray, shape (4,)
        Filtered error, ``tau e_f' + e_f = e`` (eq. 19); error units.
    u_f : float
        Filtered control, ``tau u_f' + u_f = u`` (eq. 21); N.
    phi_f : numpy.ndarray, shape (4,)
        Filtered regressor, ``tau phi_f' + phi_f = phi(e)`` (eq. 20); dimensionless.
    P : numpy.ndarray, shape (4, 4)
        Memory matrix, ``P' = -rho P + ||B||^2 phi_f phi_f^T`` (eq. 25); |B|^2.s.
    Q : numpy.ndarray, shape (4,)
        Memory vector, ``Q' = -rho Q + phi_f (B^T y_f)`` (eq. 26).
    w_hat : numpy.ndarray, shape (4,)
        RBF weight estimate (eq. 31 or 48); N.
    integral : float
        ``integral_0^t E (A + B H) e dt`` of eq. (33), with the anti-windup term; N.s.
    E_e0 : float
        ``E e(0)`` of eq. (33); N.s.
    eps_r_hat : float
        Estimate of the lumped-uncertainty bound (eq. 47, variant); N.
    lambda_min_P_max : float
        Largest ``lambda_min(P)`` seen since the reset (for Theorem 1's T_max); |B|^2.s.
    e_in : numpy.ndarray, shape (4,)
        The error the law saw at the last step, after the error filters (``e(0)`` at the reset).
    """

    e_f: FloatArray
    u_f: float
    phi_f: FloatArray
    P: FloatArray
    Q: FloatArray
    w_hat: FloatArray
    integral: float
    E_e0: float
    eps_r_hat: float
    lambda_min_P_max: float
    e_in: FloatArray


class ProposedPython:
    """The paper's controller (eq. 17-37) or its adaptive-bound variant (eq. 46-48), in numpy.

    Parameters
    ----------
    params : ProposedParams
        Validated parameters; ``params.adaptive_bound`` selects eq. (46)-(48).
    signal_names : sequence of str
        The signals to record, in order (``sig``): any of ``s, xi_hat, w_hat_1..4,
        u_n, u_d, u_s, gamma_norm, lambda_min_P, eps_r_hat``.
    """

    def __init__(self, params: ProposedParams, signal_names: Sequence[str]) -> None:
        self.params = params
        p, est = params, params.estimator
        # constants of the law, formed once
        self.Phi = p.Phi  # E B, a scalar for one input (eq. 31-37)
        self.integrand_row = p.E @ (p.A + np.outer(p.B, p.H))  # E (A + B H) of eq. (33)
        self.norm_B2 = float(p.B @ p.B)  # ||B||^2: Omega_f^T Omega_f = ||B||^2 phi_f phi_f^T (eq. 25)
        self.k_f = math.exp(-p.h / est.tau)  # exact step of tau x' + x = v, v held (eq. 19-21)
        self.k_r = math.exp(-est.rho * p.h)  # exact step of M' = -rho M + F, F held (eq. 25-26) ...
        self.g_r = -math.expm1(-est.rho * p.h) / est.rho  # ... M_(k+1) = k_r M_k + g_r F_k, g_r = (1 - k_r)/rho
        self.dead_zone = p.eps / (p.zeta - 1.0)  # the variant adapts only where |Phi s| > eps / (zeta - 1)
        # the error filters: exact step of tau_e y' + y = e with e held; 0 passes e as measured
        self.k_e = np.array([math.exp(-p.h / tau) if tau > 0 else 0.0 for tau in p.error_filter])
        self._signals = _Signals(signal_names)
        self.sig = self._signals.sig
        self.state = self._initial_state(np.zeros(4))

    def _initial_state(self, e0: FloatArray) -> ProposedState:
        p = self.params
        return ProposedState(
            e_f=np.zeros(4),  # zero initial filter states (controller.md)
            u_f=0.0,
            phi_f=np.zeros(4),
            P=np.zeros((4, 4)),
            Q=np.zeros(4),
            w_hat=np.zeros(4),  # w_hat(0) = 0 (eq. 17)
            integral=0.0,
            E_e0=_scalar(p.E @ e0),  # s(0) = 0: no reaching phase (eq. 33)
            eps_r_hat=p.eps_r_hat0,  # eps_r_hat(0) (Corollary 1)
            lambda_min_P_max=0.0,
            e_in=e0.copy(),  # the error filters start at e(0): no start transient
        )

    def reset(self, e0: FloatArray, t0: float = 0.0) -> None:
        """Zero every filter, memory and estimate; start the integral surface at ``e0`` (4,)."""
        self.state = self._initial_state(np.asarray(e0, dtype=np.float64))
        self._signals.clear()

    def step(self, e: FloatArray, r: float = 0.0) -> float:
        """Return u_k (N) for the error ``e`` (4,) at t_k and advance the states to t_(k+1).

        ``r`` is not used: the law has no feed-forward (controller.md, "Signals"). With the
        error filters on, ``e`` is first replaced by the filtered error (the law reads it for e).
        """
        p = self.params
        x = self.state
        # the error the law sees: y_k = y_(k-1) + (1 - k_e)(e_k - y_(k-1)), or e_k where k_e = 0
        e = np.where(self.k_e == 0.0, e, x.e_in + (1.0 - self.k_e) * (e - x.e_in))
        x.e_in = e
        est = p.estimator
        H, E = p.H, p.E  # gain, surface row
        Phi = self.Phi

        # ---- u_k and the signals, from e_k and the states at t_k ----------------------
        # RBF regressor phi_i(e) = exp(-||e - c_i||^2 / (2 sigma_i^2)), eq. (17), (52)
        phi = p.rbf(e)

        # integral sliding variable s = E e - E e(0) - integral_0^t E (A + B H) e dt, eq. (33)
        s = _scalar(E @ e) - x.E_e0 - x.integral

        # u = H e + u_d + u_s, eq. (32); u_d = -phi^T w_hat, eq. (36)
        xi_hat = _scalar(phi @ x.w_hat)
        u_n = _scalar(H @ e)
        u_d = -xi_hat if est.enabled else 0.0
        u_s = self._robust_term(s)  # eq. (37), or (46) with the adaptive bound
        u_c = u_n + u_d + u_s  # the command of eq. (32)
        # actuator limit (option u_max): u = sat(u_c); NaN stays NaN
        u = u_c if p.u_max is None else min(max(u_c, -p.u_max), p.u_max)

        Gamma, lambda_min_P = self._estimation_error()  # eq. (30), Remark 4
        gamma_norm = float(np.linalg.norm(Gamma))

        signals = {
            "s": s,
            "xi_hat": xi_hat,
            **{f"w_hat_{i + 1}": float(w) for i, w in enumerate(x.w_hat)},
            "u_n": u_n,
            "u_d": u_d,
            "u_s": u_s,
            "gamma_norm": gamma_norm,
            "lambda_min_P": lambda_min_P,
            "eps_r_hat": x.eps_r_hat,
        }
        self._signals.record(signals)

        # ---- the states advance to t_(k+1) ---------------------------------------------
        # the variant adapts only outside the dead zone |Phi s| <= eps / (zeta - 1), eq. (47)-(48)
        adapting = abs(Phi * s) > self.dead_zone
        if est.enabled:
            self._advance_estimator(e, phi, s, u, (Gamma, gamma_norm, lambda_min_P), adapting)
        self._advance_surface(e, s, u - u_c, adapting)
        return u

    def _robust_term(self, s: float) -> float:
        """The control stage's robust term u_s of the sliding variable ``s``, eq. (37) or (46)."""
        p = self.params
        Phi = self.Phi
        sg: SignFunction = p.sign  # Remark 5
        a3, a4 = (p.a3, p.a4) if p.fixed_time_terms else (0.0, 0.0)
        # robust term; the a2 term's smoothed unit vector Phi s |Phi s| / ((Phi s)^2 + eps)
        unit = Phi * s * abs(Phi * s) / ((Phi * s) ** 2 + p.eps)
        if p.adaptive_bound:
            # eq. (46): a2 replaced by eps_r_hat zeta, the last term -a4 Phi sg(s)
            return (
                -p.a1 * Phi * s
                - self.state.eps_r_hat * p.zeta * unit
                - a3 * Phi * s * abs(s)
                - a4 * Phi * _scalar(sg(s))
            )
        # eq. (37)
        return -p.a1 * Phi * s - p.a2 * unit - a3 * Phi * s * abs(s) - a4 * Phi * _scalar(sg(Phi * s))

    def _estimation_error(self) -> tuple[FloatArray, float]:
        """The estimator's error Gamma = P w_hat - Q, eq. (30), and lambda_min(P), the
        excitation of Remark 4 (for T_max); zeros with the estimator off."""
        x = self.state
        Gamma = np.zeros(4)
        lambda_min_P = 0.0
        if self.params.estimator.enabled:
            # estimation error Gamma = P w_hat - Q, eq. (30)
            Gamma = x.P @ x.w_hat - x.Q
            # the excitation of Remark 4 (for T_max)
            lambda_min_P = float(np.linalg.eigvalsh(x.P)[0])
        return Gamma, lambda_min_P

    def _advance_estimator(
        self,
        e: FloatArray,
        phi: FloatArray,
        s: float,
        u: float,
        error: tuple[FloatArray, float, float],
        adapting: bool,
    ) -> None:
        """The estimator stage to t_(k+1): its filters, memory and weights, eq. (19)-(31), (48)
        (``error``: Gamma, ||Gamma|| and lambda_min(P) at t_k)."""
        p = self.params
        x = self.state
        est = p.estimator
        A, B = p.A, p.B  # design model (1/s), input column
        Phi = self.Phi
        sg: SignFunction = p.sign  # Remark 5
        Gamma, gamma_norm, lambda_min_P = error
        x.lambda_min_P_max = max(x.lambda_min_P_max, lambda_min_P)

        # regression target y_f = (e - e_f)/tau - A e_f - B u_f, eq. (22)-(24) (factor tau kept)
        y_f = (e - x.e_f) / est.tau - A @ x.e_f - B * x.u_f

        if p.adaptive_bound:
            # eq. (48): w_hat' = Lambda Phi phi s outside the dead zone, else 0
            w_dot = est.Lambda * Phi * phi * s if adapting else np.zeros(4)
        else:
            # eq. (31): w_hat' = Lambda (Phi phi s - mu Gamma - mu ||Gamma|| Gamma - mu0 sg(Gamma));
            # without the estimator's fixed-time terms only -mu Gamma remains of the three
            mu_cubic, mu0 = (est.mu, est.mu0) if p.estimator_fixed_time_terms else (0.0, 0.0)
            w_dot = est.Lambda * (Phi * phi * s - est.mu * Gamma - mu_cubic * gamma_norm * Gamma - mu0 * sg(Gamma))

        # memory, eq. (25)-(26), with Omega_f = B phi_f^T: Omega_f^T Omega_f = ||B||^2 phi_f phi_f^T
        # and Omega_f^T y_f = phi_f (B^T y_f); the -rho decay exact, the integrand held at t_k
        P_next = self.k_r * x.P + self.g_r * self.norm_B2 * np.outer(x.phi_f, x.phi_f)
        Q_next = self.k_r * x.Q + self.g_r * x.phi_f * _scalar(B @ y_f)

        # filters, eq. (19)-(21): exact for inputs held over the step; u_f takes the applied u
        k_f = self.k_f
        x.e_f = k_f * x.e_f + (1.0 - k_f) * e
        x.phi_f = k_f * x.phi_f + (1.0 - k_f) * phi
        x.u_f = k_f * x.u_f + (1.0 - k_f) * u

        x.P, x.Q = P_next, Q_next
        x.w_hat = x.w_hat + p.h * w_dot  # forward Euler

    def _advance_surface(self, e: FloatArray, s: float, saturated: float, adapting: bool) -> None:
        """The surface stage to t_(k+1): the bound estimate, eq. (47), and the integral of
        eq. (33) (``saturated``: u - u_c, what the actuator limit took off the command)."""
        p = self.params
        x = self.state
        Phi = self.Phi
        h = p.h
        # bound estimate, eq. (47): eps_r_hat' = eta |Phi s| outside the dead zone (forward Euler)
        if p.adaptive_bound and adapting:
            x.eps_r_hat = x.eps_r_hat + h * p.eta * abs(Phi * s)

        # integral of eq. (33), left rectangle, plus Phi (u - u_c): then s' = Phi (u_d + u_s) + E B d
        # whether the actuator saturates or not (anti-windup; the term is 0 without saturation)
        x.integral = x.integral + h * (_scalar(self.integrand_row @ e) + Phi * saturated)

    def estimator_state(self) -> dict[str, Any]:
        """Copies of the states at the current time (after the last step), as
        :meth:`controller.proposed.ProposedController.estimator_state` returns them."""
        x = self.state
        return {
            "e_f": x.e_f.copy(),
            "u_f": float(x.u_f),
            "phi_f": x.phi_f.copy(),
            "P": x.P.copy(),
            "Q": x.Q.copy(),
            "w_hat": x.w_hat.copy(),
            "eps_r_hat": float(x.eps_r_hat),
            "integral": float(x.integral),
        }

    @property
    def lambda_min_P_max(self) -> float:
        """Largest lambda_min(P) seen since the last reset (|B|^2.s)."""
        return float(self.state.lambda_min_P_max)


class LinearPython:
    """Linear state feedback ``u = H e`` (eq. 32 without u_c; also LQR with H = -K).

    Parameters
    ----------
    H : numpy.ndarray, shape (4,)
        The gain (N per error unit).
    """

    def __init__(self, H: FloatArray) -> None:
        self.H = np.asarray(H, dtype=np.float64)
        self._signals = _Signals(("u_n",))
        self.sig = self._signals.sig

    def reset(self, e0: FloatArray, t0: float = 0.0) -> None:
        """Nothing to reset but the record."""
        self._signals.clear()

    def step(self, e: FloatArray, r: float = 0.0) -> float:
        """Return ``u = H e`` (N)."""
        u = _scalar(self.H @ e)
        self._signals.record({"u_n": u})
        return u


class SlidingModePython:
    """Conventional sliding-mode control on the linear surface ``sigma = E e``.

    ::

        u = u_eq + u_sw,   u_eq = -(E B)^-1 E A e,   u_sw = -(E B)^-1 (k_r sigma + k_s sg(sigma))

    Parameters
    ----------
    A : numpy.ndarray, shape (4, 4)
        Design model (1/s).
    B : numpy.ndarray, shape (4,)
        Input column.
    E : numpy.ndarray, shape (4,)
        Surface row; ``E B != 0``.
    reaching_rate : float
        ``k_r`` (1/s).
    switching_gain : float
        ``k_s`` (N.s/s: the units of ``E B u``).
    sign : SignFunction
        ``sg``.
    """

    def __init__(
        self,
        *,
        A: FloatArray,
        B: FloatArray,
        E: FloatArray,
        reaching_rate: float,
        switching_gain: float,
        sign: SignFunction,
    ) -> None:
        self.A, self.B, self.E = A, B, E
        self.reaching_rate = reaching_rate
        self.switching_gain = switching_gain
        self.sign = sign
        self._signals = _Signals(("sigma", "u_eq", "u_sw"))
        self.sig = self._signals.sig

    def reset(self, e0: FloatArray, t0: float = 0.0) -> None:
        """Nothing to reset but the record (the surface has no memory: a reaching phase)."""
        self._signals.clear()

    def step(self, e: FloatArray, r: float = 0.0) -> float:
        """Return ``u = u_eq + u_sw`` (N)."""
        Phi = _scalar(self.E @ self.B)
        sigma = _scalar(self.E @ e)
        u_eq = -_scalar(self.E @ self.A @ e) / Phi  # equivalent control: sigma' = 0 on the design model
        u_sw = -(self.reaching_rate * sigma + self.switching_gain * _scalar(self.sign(sigma))) / Phi  # reaching law
        self._signals.record({"sigma": sigma, "u_eq": u_eq, "u_sw": u_sw})
        return u_eq + u_sw
