"""The one interface every controller implements, so the master can run any of them.

Call sequence (at a fixed communication step ``h`` given at construction)::

    ctrl.reset(e0, t0)           # initial tracking error e(t0) = z(t0) - z_r(t0)
    for k in range(n):           # t_k = t0 + k*h
        u_k = ctrl.step(t_k, e_k, r_k)   # force (N), held by the master over [t_k, t_k + h)
        values = ctrl.signals()          # internal signals behind u_k, ordered as signal_names

``step`` is called exactly once per communication step with the error read at t_k;
it returns u_k and advances the controller's internal states (filters, estimator,
integrals) to t_(k+1). ``signals()`` returns the internal signals *as used for u_k*
(s_k, w_hat_k, ...), so that a recorded row is self-consistent.

Optional attribute (not part of the checked protocol, so older controllers still
qualify): ``signal_info``, a mapping from each name of ``signal_names`` to
``(unit, description)``, e.g. ``{"u_d": ("N", "estimator term -phi^T w_hat (eq. 36)")}``.
The unit is written as in the result files (``"N"``, ``"N.s"``, ``"rad/s"``; ``"1"``
for a dimensionless signal); the master copies both into metadata.json. A controller
without it gets an empty unit and a generic description for its extra signals.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """A discrete-time tracking controller; see the module docstring for timing."""

    #: Short method name, e.g. ``"proposed"``, ``"lqr"``.
    name: str
    #: Names of the internal signals ``signals()`` returns, e.g. ``("s", "xi_hat", ...)``.
    #: (Optionally also ``signal_info``: name -> (unit, description); see the module docstring.)
    signal_names: tuple[str, ...]

    def reset(self, e0: np.ndarray, t0: float = 0.0) -> None:
        """Reset every internal state for a run starting at ``t0`` (s) with error ``e0``."""

    def step(self, t: float, e: np.ndarray, r: float = 0.0) -> float:
        """Return the control force u (N) for error ``e`` at time ``t`` (s), reference ``r``."""

    def signals(self) -> Sequence[float] | np.ndarray:
        """Return the internal signals behind the last ``step``, ordered as ``signal_names``
        (a sequence of floats or a 1-D float array)."""

    def report(self) -> dict:
        """Return JSON-serialisable gains and design facts (H, E, poles, T_max, ...)."""
