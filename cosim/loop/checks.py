"""The loop's check of the signals it applies, shared by the Python and the compiled loop."""

from __future__ import annotations

import math

from cosim.errors import SimulationError

__all__ = ["raise_non_finite"]


def raise_non_finite(t: float, **values: float) -> None:
    # plain floats in the message (a numpy scalar's repr is "np.float64(...)")
    values = {name: float(value) for name, value in values.items()}
    t = float(t)
    bad = [name for name, value in values.items() if not math.isfinite(value)]
    # Name the first signal in the chain that went non-finite: the others follow from it.
    first = bad[0] if bad else "u_tilde + F_dist + tau_dist"
    source = {
        "u": "the controller output u",
        "xi_a": "the actuator fault xi_a",
        "u_tilde": "the actuator force u_tilde",
        "F_dist": "the disturbance force F_dist",
        "tau_dist": "the disturbance torque tau_dist",
    }.get(first, first)
    raise SimulationError(
        f"{source} is not finite at t = {t!r} s ({first} = {values.get(first)!r}); "
        f"values: " + ", ".join(f"{n} = {v!r}" for n, v in values.items())
    )
