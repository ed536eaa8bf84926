"""Frozen, validated parameter sets of the controllers.

Every dataclass checks itself on construction and raises
:class:`controller.errors.ControllerConfigError` (a :class:`ValueError`) naming the
field, its value and what was expected. Arrays are stored as read-only float64
copies, so a frozen parameter set really cannot change after validation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controller.design import E_PAPER, as_system, closed_loop_poles, finite_array
from controller.errors import ControllerConfigError, DesignError

#: Sign approximations of Remark 5, by name.
SIGN_KINDS: tuple[str, ...] = ("smooth", "sign", "sat", "tanh")

#: The paper's RBF centres (Section 4.1), signs restored as controller.md reads them:
#: ``c_i = [s1 0.1, s2 0.1, s1 0.05, s2 0.05]`` for (s1, s2) in (-,-), (-,+), (+,-), (+,+).
PAPER_CENTRES: np.ndarray = np.array(
    [[s1 * 0.1, s2 * 0.1, s1 * 0.05, s2 * 0.05] for s1, s2 in ((-1, -1), (-1, 1), (1, -1), (1, 1))]
)
PAPER_CENTRES.flags.writeable = False


def _frozen_array(owner: str, name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    return finite_array(f"{owner}.{name}", value, shape, error=ControllerConfigError, frozen=True)


def _positive(owner: str, name: str, value: Any, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ControllerConfigError(f"{owner}.{name} must be a finite number, got {value!r}")
    if value < 0 or (value == 0 and not allow_zero):
        expected = ">= 0" if allow_zero else "> 0"
        raise ControllerConfigError(f"{owner}.{name} must be {expected}, got {value!r}")
    return float(value)


def _flag(owner: str, name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ControllerConfigError(f"{owner}.{name} must be true or false, got {value!r}")
    return bool(value)


@dataclass(frozen=True)
class SignFunction:
    """The sign approximation ``sg`` of Remark 5, used in eq. (31), (37) and (46).

    Attributes
    ----------
    kind : str
        ``"smooth"``: ``tanh(b y / 2) = (1 - exp(-b y)) / (1 + exp(-b y))`` (the paper's
        choice); ``"sign"``: the discontinuous sign (sign(0) = 0); ``"sat"``:
        ``max(-1, min(1, y / eps))``; ``"tanh"``: ``tanh(y / eps)``.
    b : float
        Slope parameter of ``"smooth"`` (> 0), default 10 (paper Section 4.1).
    eps : float
        Width of ``"sat"`` and ``"tanh"`` (> 0). Default 0.2, chosen so that
        ``"tanh"`` equals ``"smooth"`` with b = 10 (``tanh(y / 0.2) = tanh(10 y / 2)``).
    """

    kind: str = "smooth"
    b: float = 10.0
    eps: float = 0.2

    def __post_init__(self) -> None:
        if self.kind not in SIGN_KINDS:
            raise ControllerConfigError(f"SignFunction.kind must be one of {list(SIGN_KINDS)}, got {self.kind!r}")
        object.__setattr__(self, "b", _positive("SignFunction", "b", self.b))
        object.__setattr__(self, "eps", _positive("SignFunction", "eps", self.eps))

    @property
    def code(self) -> int:
        """The integer the compiled kernel uses for ``kind``."""
        return SIGN_KINDS.index(self.kind)

    def __call__(self, y: Any) -> np.ndarray:
        """Evaluate ``sg(y)`` elementwise with numpy (a reference for the compiled kernel)."""
        y = np.asarray(y, dtype=float)
        if self.kind == "smooth":
            return np.tanh(0.5 * self.b * y)
        if self.kind == "sign":
            return np.sign(y)
        if self.kind == "sat":
            return np.clip(y / self.eps, -1.0, 1.0)
        return np.tanh(y / self.eps)


@dataclass(frozen=True)
class RBFNetwork:
    """The Gaussian RBF network of eq. (17) and (52): ``phi_i(e) = exp(-||e - c_i||^2 / (2 sigma_i^2))``.

    Attributes
    ----------
    centres : numpy.ndarray, shape (4, 4)
        Row i is the centre ``c_i`` in error units (m, rad, m/s, rad/s). Default:
        :data:`PAPER_CENTRES`.
    widths : numpy.ndarray, shape (4,)
        ``sigma_i`` (> 0), default 0.15 each (paper Section 4.1).

    Notes
    -----
    The compiled step kernel is specialised to the paper's sizes: 4 error states and
    4 neurons.
    """

    centres: Any = field(default_factory=lambda: PAPER_CENTRES.copy())
    widths: Any = (0.15, 0.15, 0.15, 0.15)

    def __post_init__(self) -> None:
        object.__setattr__(self, "centres", _frozen_array("RBFNetwork", "centres", self.centres, (4, 4)))
        widths = (
            np.broadcast_to(np.asarray(self.widths, dtype=float), (4,)) if np.ndim(self.widths) == 0 else self.widths
        )
        widths = _frozen_array("RBFNetwork", "widths", widths, (4,))
        if np.any(widths <= 0):
            raise ControllerConfigError(f"RBFNetwork.widths must all be > 0, got {widths.tolist()}")
        object.__setattr__(self, "widths", widths)

    def __call__(self, e: Any) -> np.ndarray:
        """Return ``phi(e)`` (shape (4,)) with numpy (a reference for the compiled kernel)."""
        diff = np.asarray(e, dtype=float)[None, :] - self.centres
        return np.exp(-np.sum(diff**2, axis=1) / (2.0 * self.widths**2))


@dataclass(frozen=True)
class EstimatorParams:
    """Filters, memory and adaptive law of the RBF estimator (eq. 19-31).

    Attributes
    ----------
    tau : float
        Filter time constant (s, > 0), default 0.002.
    rho : float
        Forgetting rate of the memory P, Q (1/s, > 0), default 1.2.
    Lambda : numpy.ndarray, shape (4,)
        Diagonal of the adaptation gain (> 0 each), default 0.6 (``Lambda = 0.6 I``).
        A scalar is broadcast.
    mu, mu0 : float
        Gains of the Gamma terms of eq. (31) (>= 0), defaults 6 and 0.2. Unused by the
        adaptive-bound variant (eq. 48 has no Gamma terms).
    enabled : bool
        False: no estimator at all (``u_d = 0``, w_hat stays 0; the ablation
        "without u_d").
    """

    tau: float = 0.002
    rho: float = 1.2
    Lambda: Any = (0.6, 0.6, 0.6, 0.6)
    mu: float = 6.0
    mu0: float = 0.2
    enabled: bool = True

    def __post_init__(self) -> None:
        owner = "EstimatorParams"
        object.__setattr__(self, "tau", _positive(owner, "tau", self.tau))
        object.__setattr__(self, "rho", _positive(owner, "rho", self.rho))
        lam = (
            np.full(4, float(self.Lambda))
            if np.ndim(self.Lambda) == 0 and not isinstance(self.Lambda, str)
            else self.Lambda
        )
        lam = _frozen_array(owner, "Lambda", lam, (4,))
        if np.any(lam <= 0):
            raise ControllerConfigError(
                f"{owner}.Lambda must be > 0 (a positive definite diagonal), got {lam.tolist()}"
            )
        object.__setattr__(self, "Lambda", lam)
        object.__setattr__(self, "mu", _positive(owner, "mu", self.mu, allow_zero=True))
        object.__setattr__(self, "mu0", _positive(owner, "mu0", self.mu0, allow_zero=True))
        object.__setattr__(self, "enabled", _flag(owner, "enabled", self.enabled))


@dataclass(frozen=True)
class ProposedParams:
    """All parameters of the proposed controller (eq. 32-37) or its adaptive-bound variant (eq. 46-48).

    Attributes
    ----------
    A : numpy.ndarray, shape (4, 4)
        Design model's state matrix (1/s).
    B : numpy.ndarray, shape (4,)
        Design model's input column.
    H : numpy.ndarray, shape (4,)
        Nominal gain of ``u_n = H e``; ``A + B H`` must be Hurwitz.
    E : numpy.ndarray, shape (4,)
        Sliding-surface row; ``Phi = E B`` must be > 0 (for one input the robust
        terms ``-a Phi sg(Phi s)`` oppose s only if Phi > 0). Default :data:`E_PAPER`.
    h : float
        Communication step (s, > 0).
    a1, a2, a3, a4 : float
        Robust gains of eq. (37) (>= 0), defaults 0.25, 1.7, 6, 5. The variant uses
        no a2 (its place is taken by ``eps_r_hat zeta``).
    eps : float
        Regularisation of the a2 term's unit vector (> 0), default 1e-4.
    sign : SignFunction
        ``sg`` of Remark 5 in eq. (31), (37), (46).
    rbf : RBFNetwork
    estimator : EstimatorParams
    fixed_time_terms : bool
        False drops the controller's fixed-time terms, ``a3`` and ``a4`` of eq. (37) /
        (46) (the ablation "without the a3/a4 fixed-time terms"; the a1 and a2 terms
        and the whole adaptive law remain).
    estimator_fixed_time_terms : bool
        False drops the adaptive law's fixed-time terms, ``mu ||Gamma|| Gamma`` and
        ``mu0 sg(Gamma)`` of eq. (31) (the ``mu Gamma`` term remains). Unused by the
        variant, whose law (48) has no Gamma terms.
    adaptive_bound : bool
        True selects the variant of eq. (46)-(48) (Corollary 1).
    zeta, eta, eps_r_hat0 : float
        Variant only: ``zeta > 1`` (default 1.5), ``eta > 0`` (default 1),
        ``eps_r_hat(0) >= 0`` (default 0).
    theta_L : float
        Lemma 2's ``0 < theta_L < 1`` for the reported T_max, default 0.5.
    u_max : float or None
        Actuator limit (N, > 0): the output is ``sat(u) = clip(u, -u_max, u_max)`` and
        the integral of the sliding surface (33) is protected against windup by
        integrating the applied, saturated force (see
        :class:`controller.proposed.ProposedController`). None (default): no limit.
    error_filter : numpy.ndarray, shape (4,)
        Time constants (s, >= 0) of first-order low-pass filters on the error the law
        sees, per component ``[e_d, e_theta, e_d_dot, e_theta_dot]``; 0 (default) passes
        the component as measured. On hardware with noisy velocity estimates, filtering
        the velocity errors keeps the sensor noise out of u (the chattering) at the cost
        of a lag of about tau.
    """

    A: Any
    B: Any
    H: Any
    h: float
    E: Any = field(default_factory=lambda: E_PAPER.copy())
    a1: float = 0.25
    a2: float = 1.7
    a3: float = 6.0
    a4: float = 5.0
    eps: float = 1e-4
    sign: SignFunction = field(default_factory=SignFunction)
    rbf: RBFNetwork = field(default_factory=RBFNetwork)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    fixed_time_terms: bool = True
    estimator_fixed_time_terms: bool = True
    adaptive_bound: bool = False
    zeta: float = 1.5
    eta: float = 1.0
    eps_r_hat0: float = 0.0
    theta_L: float = 0.5
    u_max: float | None = None
    error_filter: Any = field(default_factory=lambda: np.zeros(4))

    def __post_init__(self) -> None:
        owner = "ProposedParams"
        try:
            A, B = as_system(self.A, self.B)
        except DesignError as exc:
            raise ControllerConfigError(f"{owner}: {exc}") from exc
        if A.shape != (4, 4):
            raise ControllerConfigError(f"{owner}.A must have shape (4, 4), got {A.shape}")
        A.flags.writeable = False
        B.flags.writeable = False
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        H = _frozen_array(owner, "H", self.H, (4,))
        object.__setattr__(self, "H", H)
        validate_hurwitz(owner, A, B, H)
        E = _frozen_array(owner, "E", self.E, (4,))
        validate_surface(owner, E, B)
        object.__setattr__(self, "E", E)
        object.__setattr__(self, "h", _positive(owner, "h", self.h))
        for name in ("a1", "a2", "a3", "a4"):
            object.__setattr__(self, name, _positive(owner, name, getattr(self, name), allow_zero=True))
        object.__setattr__(self, "eps", _positive(owner, "eps", self.eps))
        for name, kind in (("sign", SignFunction), ("rbf", RBFNetwork), ("estimator", EstimatorParams)):
            if not isinstance(getattr(self, name), kind):
                raise ControllerConfigError(f"{owner}.{name} must be a {kind.__name__}, got {getattr(self, name)!r}")
        object.__setattr__(self, "fixed_time_terms", _flag(owner, "fixed_time_terms", self.fixed_time_terms))
        object.__setattr__(
            self,
            "estimator_fixed_time_terms",
            _flag(owner, "estimator_fixed_time_terms", self.estimator_fixed_time_terms),
        )
        object.__setattr__(self, "adaptive_bound", _flag(owner, "adaptive_bound", self.adaptive_bound))
        zeta = _positive(owner, "zeta", self.zeta)
        if not zeta > 1.0:
            raise ControllerConfigError(f"{owner}.zeta must be > 1, got {self.zeta!r}")
        object.__setattr__(self, "zeta", zeta)
        object.__setattr__(self, "eta", _positive(owner, "eta", self.eta))
        object.__setattr__(self, "eps_r_hat0", _positive(owner, "eps_r_hat0", self.eps_r_hat0, allow_zero=True))
        theta_L = self.theta_L
        if isinstance(theta_L, bool) or not isinstance(theta_L, (int, float)) or not 0.0 < theta_L < 1.0:
            raise ControllerConfigError(f"{owner}.theta_L must lie in (0, 1), got {theta_L!r}")
        object.__setattr__(self, "theta_L", float(theta_L))
        if self.u_max is not None:
            object.__setattr__(self, "u_max", _positive(owner, "u_max", self.u_max))
        error_filter = _frozen_array(owner, "error_filter", self.error_filter, (4,))
        if np.any(error_filter < 0):
            raise ControllerConfigError(
                f"{owner}.error_filter must be 4 time constants >= 0 (s), got {error_filter.tolist()}"
            )
        object.__setattr__(self, "error_filter", error_filter)

    @property
    def Phi(self) -> float:
        """``E B`` (scalar)."""
        return float(self.E @ self.B)


def validate_surface(owner: str, E: np.ndarray, B: np.ndarray) -> float:
    """Return ``Phi = E B``; raise :class:`ControllerConfigError` unless it is > 0 (the sliding terms oppose s)."""
    Phi = float(np.asarray(E, dtype=float).reshape(4) @ np.asarray(B, dtype=float).reshape(4))
    if not Phi > 1e-12:
        raise ControllerConfigError(
            f"{owner}.E = {np.asarray(E).tolist()} gives E B = {Phi:.6g}; E B must be > 0 (use -E if it is negative)"
        )
    return Phi


def validate_hurwitz(owner: str, A: np.ndarray, B: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Return the poles of ``A + B H``; raise naming ``owner.H`` if one is not in the open left half-plane."""
    poles = closed_loop_poles(A, B, H)
    if not np.max(poles.real) < 0.0:
        raise ControllerConfigError(
            f"{owner}.H = {H.tolist()} does not stabilise the design model: A + B H has poles "
            f"{np.round(poles, 6).tolist()} (every real part must be < 0)"
        )
    return poles
