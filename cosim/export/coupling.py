"""The coupling schedule of libcosim's fixed-step algorithm, reproduced in the cosim master.

libcosim (``fixed_step_algorithm``) steps every FMU over [t_k, t_k + h) with the
inputs it holds, and transfers outputs to inputs only after all have stepped (a
Jacobi scheme); it reads an FMU's outputs right after its step, before new inputs
are set. Our controller FMU's u is a direct feedthrough of y (see
:mod:`cosim.export.controller_slave`), which libcosim honours only during
initialisation. So in libcosim the plant is driven over [t_k, t_k + h) by

    u_applied(t_0) = u_0,   u_applied(t_k) = u_(k-1)  (k >= 1)

where u_k is the controller's law at t_k (from y_k): one communication step later
than in the cosim master (u_k over [t_k, t_k + h), README "timeseries.csv"). The
controller itself advances exactly as in our master, from y_k at t_k.

:func:`libcosim_ordering` wraps a controller so that the cosim master applies that
same schedule; with it, ``cosim run`` and libcosim running the exported SSP agree to
rounding (tests/test_export_ssp.py).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from controller.base import Controller


class LibcosimOrdering:
    """A controller whose output lags the wrapped one by one step, as libcosim applies it.

    ``step`` at t_k advances ``inner`` with e_k and returns u_(k-1) (u_0 at k = 0);
    ``signals()`` are the inner signals behind the returned u.
    """

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.name = f"{inner.name} (libcosim ordering)"
        self.signal_names = tuple(inner.signal_names)
        if hasattr(inner, "signal_info"):
            self.signal_info = inner.signal_info
        self._held: tuple[float, list[float]] | None = None

    def reset(self, e0: np.ndarray, t0: float = 0.0) -> None:
        self.inner.reset(e0, t0)
        self._held = None

    def step(self, t: float, e: np.ndarray, r: float = 0.0) -> float:
        u = float(self.inner.step(t, e, r))
        signals = list(np.asarray(self.inner.signals(), dtype=float).tolist())
        held = self._held if self._held is not None else (u, signals)
        self._held = (u, signals)
        self._out = held
        return held[0]

    def signals(self) -> list[float]:
        return list(self._out[1])

    def report(self) -> dict:
        return {**self.inner.report(), "ordering": "libcosim fixed-step (u_(k-1) applied over [t_k, t_k + h))"}


def libcosim_ordering(controller: Controller) -> LibcosimOrdering:
    """Wrap ``controller`` so that the cosim master applies libcosim's schedule (module docstring)."""
    return LibcosimOrdering(controller)
