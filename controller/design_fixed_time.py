"""The fixed-time bound T_max of Theorem 1 (paper eq. 38-43): :class:`FixedTimeBound`, :func:`fixed_time_bound`.

Conventions as in :mod:`controller.design` (``u = H e``, ``B`` of shape ``(4,)``, ``E`` a row,
``Phi = E B``); references are to Chen, Zhao, Jin, Wang, *Actuators* 2025, 14, 245.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from controller.errors import DesignError


@dataclass(frozen=True)
class FixedTimeBound:
    """The fixed-time bound of Theorem 1 and how it was obtained.

    Attributes
    ----------
    T_max : float
        ``2/(alpha theta_L) + 2/(beta theta_L)`` (s); ``inf`` if alpha or beta is 0.
    alpha, beta : float
        Coefficients of ``V1' <= -beta V1^(1/2) - alpha V1^(3/2) + omega``.
    alpha_controller, alpha_estimator : float
        The two candidates of the min defining alpha: ``2^(3/2) a3 Phi^2`` and
        ``sqrt(2) mu lambda_min(P)^2 / lambda_max(Lambda^-1)^(3/2)``.
    beta_controller, beta_estimator : float
        The two candidates of beta: ``sqrt(2) a4 Phi^2`` and
        ``sqrt(2) mu0 / lambda_max(Lambda^-1)^(1/2)``.
    alpha_limited_by, beta_limited_by : str
        ``"controller"`` or ``"estimator"``: which candidate is the min.
    dominant_term : str
        ``"alpha"`` (the V^(3/2) term, ``2/(alpha theta_L)``) or ``"beta"``
        (the V^(1/2) term, ``2/(beta theta_L)``): whichever contributes more to T_max.
    T_alpha, T_beta : float
        ``2/(alpha theta_L)`` and ``2/(beta theta_L)`` (s).
    lambda_min_P, theta_L, Phi : float
        Inputs used.
    note : str
        Caveat for readers of the report.
    """

    T_max: float
    alpha: float
    beta: float
    alpha_controller: float
    alpha_estimator: float
    beta_controller: float
    beta_estimator: float
    alpha_limited_by: str
    beta_limited_by: str
    dominant_term: str
    T_alpha: float
    T_beta: float
    lambda_min_P: float
    theta_L: float
    Phi: float
    note: str = field(default="")

    def to_dict(self) -> dict:
        """Return a JSON-serialisable dict (infinite times as the string ``"inf"``)."""
        return {k: ("inf" if isinstance(v, float) and math.isinf(v) else v) for k, v in asdict(self).items()}


def fixed_time_bound(
    *,
    a3: float,
    a4: float,
    Phi: float,
    mu: float,
    mu0: float,
    Lambda: Any,
    lambda_min_P: float,
    theta_L: float = 0.5,
) -> FixedTimeBound:
    """Return the fixed-time bound ``T_max`` of Lemma 2 / Theorem 1 (controller.md).

    ::

        beta  = min( sqrt(2) a4 lambda_min(Phi Phi^T),  sqrt(2) mu0 / lambda_max(Lambda^-1)^(1/2) )
        alpha = min( 2^(3/2) a3 lambda_min(Phi Phi^T),
                     sqrt(2) mu lambda_min(P)^2 / lambda_max(Lambda^-1)^(3/2) )
        T_max = 2 / (alpha theta_L) + 2 / (beta theta_L)

    For one input ``lambda_min(Phi Phi^T) = Phi^2``, and
    ``lambda_max(Lambda^-1) = 1 / lambda_min(Lambda)``.

    Parameters
    ----------
    a3, a4 : float
        Gains of the ``|s|``- and sign-terms of eq. (37) (>= 0).
    Phi : float
        ``E B`` (dimensionless for the paper's E).
    mu, mu0 : float
        Gains of the adaptive law eq. (31) (>= 0).
    Lambda : float or array_like
        Adaptation gain: a positive scalar, the diagonal, or a symmetric matrix.
    lambda_min_P : float
        Smallest eigenvalue of the memory matrix P (>= 0). It is zero unless the
        regressor is persistently exciting (Remark 4); a report uses the largest
        value seen in the run.
    theta_L : float, default 0.5
        Lemma 2's ``0 < theta_L < 1``.

    Returns
    -------
    FixedTimeBound

    References
    ----------
    Paper Lemma 2, Theorem 1 (eq. 38-42); shared/spec/controller.md, "Fixed-time bound".
    """
    for name, value in (("a3", a3), ("a4", a4), ("mu", mu), ("mu0", mu0), ("lambda_min_P", lambda_min_P)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise DesignError(f"fixed_time_bound: {name} must be a finite number >= 0, got {value!r}")
    if not (isinstance(Phi, (int, float)) and math.isfinite(Phi)):
        raise DesignError(f"fixed_time_bound: Phi must be a finite number, got {Phi!r}")
    if not (isinstance(theta_L, (int, float)) and 0.0 < theta_L < 1.0):
        raise DesignError(f"fixed_time_bound: theta_L must lie in (0, 1), got {theta_L!r}")
    Lambda_arr = np.atleast_1d(np.asarray(Lambda, dtype=float))
    eig_Lambda = np.linalg.eigvalsh(Lambda_arr) if Lambda_arr.ndim == 2 else Lambda_arr
    if eig_Lambda.size == 0 or not np.all(np.isfinite(eig_Lambda)) or np.min(eig_Lambda) <= 0:
        raise DesignError(f"fixed_time_bound: Lambda must be positive definite, got {Lambda_arr.tolist()}")
    lambda_max_inv = 1.0 / float(np.min(eig_Lambda))
    phi2 = float(Phi) ** 2
    beta_c = math.sqrt(2.0) * a4 * phi2
    beta_e = math.sqrt(2.0) * mu0 / math.sqrt(lambda_max_inv)
    alpha_c = 2.0**1.5 * a3 * phi2
    alpha_e = math.sqrt(2.0) * mu * lambda_min_P**2 / lambda_max_inv**1.5
    alpha = min(alpha_c, alpha_e)
    beta = min(beta_c, beta_e)
    T_alpha = math.inf if alpha <= 0 else 2.0 / (alpha * theta_L)
    T_beta = math.inf if beta <= 0 else 2.0 / (beta * theta_L)
    note = (
        "lambda_min(P) = 0: the regressor was not persistently exciting (Remark 4), so the bound is infinite; "
        if lambda_min_P == 0.0
        else ""
    ) + (
        "the paper's T_max ~ 106.1 s cannot be derived from its printed constants "
        "(it depends on lambda_min(P) and theta_L, which the paper does not give)"
    )
    return FixedTimeBound(
        T_max=T_alpha + T_beta,
        alpha=alpha,
        beta=beta,
        alpha_controller=alpha_c,
        alpha_estimator=alpha_e,
        beta_controller=beta_c,
        beta_estimator=beta_e,
        alpha_limited_by="controller" if alpha_c <= alpha_e else "estimator",
        beta_limited_by="controller" if beta_c <= beta_e else "estimator",
        dominant_term="alpha" if T_alpha >= T_beta else "beta",
        T_alpha=T_alpha,
        T_beta=T_beta,
        lambda_min_P=float(lambda_min_P),
        theta_L=float(theta_L),
        Phi=float(Phi),
        note=note,
    )
