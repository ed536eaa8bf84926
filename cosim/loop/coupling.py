"""The master's coupling: in which order the controller's and the plant's values are exchanged.

``[simulation] coupling`` of a scenario (:data:`COUPLINGS`):

``"gauss-seidel"`` (the default)
    At t_k the controller sees the plant's outputs y_k and its u_k drives the plant over
    [t_k, t_k + h): the controller's output is passed on at once, in the same step
    (u_k is a direct feedthrough of y_k).

``"jacobi"``
    libcosim's fixed-step algorithm (and any master that steps every part, then
    exchanges outputs): at t_k every part steps with the inputs it holds, and only
    then are outputs transferred. The controller still computes u_k from y_k at t_k,
    but the plant holds the u of the exchange before: u_(k-1) over [t_k, t_k + h), and
    u_0 over [t_0, t_1) (during initialisation a master propagates values through the
    controller's direct feedthrough, so the plant starts with u_0). The master-side
    blocks (the actuator fault, the disturbance, the hardware chain) act on the value
    the plant receives, as they do in gauss-seidel.

A row k of the results holds the inputs applied from t_k: in jacobi its ``u`` and the
controller's signals are those the controller gave at t_(k-1) (at t_0 for k = 0), the
values the plant holds over [t_k, t_k + h). Both loops implement it: the Python loop
through :class:`HeldOutput` around the controller, the compiled kernel with the same
hold on its C side (``hold`` of its controller record).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from controller.base import Controller

#: The values of ``[simulation] coupling``.
COUPLINGS: tuple[str, ...] = ("gauss-seidel", "jacobi")


class HeldOutput:
    """The controller as a Jacobi master sees it: its outputs one exchange late.

    ``step`` at t_k advances ``inner`` with e_k and returns the u it gave at t_(k-1)
    (its own u at k = 0); :meth:`signals` are the inner signals behind that u. Every
    other attribute is the inner controller's, so that errors name it.

    Parameters
    ----------
    inner : controller.base.Controller
        The controller that steps.
    """

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.name = getattr(inner, "name", type(inner).__name__)
        self.signal_names = tuple(inner.signal_names)
        self._held: tuple[Any, Any] | None = None
        self._out: tuple[Any, Any] = (0.0, np.zeros(len(self.signal_names)))

    def reset(self, e0: np.ndarray, t0: float = 0.0) -> None:
        """Reset the inner controller; nothing is held yet."""
        self.inner.reset(e0, t0)
        self._held = None

    def step(self, t: float, e: np.ndarray, r: float = 0.0) -> Any:
        """Advance the inner controller at t_k; return the u held from t_(k-1) (N)."""
        u = self.inner.step(t, e, r)
        signals = self.inner.signals()
        # held across a step: a copy, whatever the inner controller does with its own array
        if isinstance(signals, np.ndarray):
            signals = signals.copy()
        elif isinstance(signals, (list, tuple)):
            signals = list(signals)
        current = (u, signals)
        self._out = self._held if self._held is not None else current
        self._held = current
        return self._out[0]

    def signals(self) -> Any:
        """The signals behind the u :meth:`step` returned last."""
        return self._out[1]

    def __getattr__(self, name: str) -> Any:
        # called only for attributes HeldOutput lacks: report, signal_info, ... of the inner one
        return getattr(self.inner, name)
