"""The plant protocol: what the master needs from a plant, FMU or otherwise.

The master speaks only to this protocol; :mod:`cosim.fmi` implements it over
fmpy for any FMI 2.0 / 3.0 FMU (Co-Simulation or Model Exchange), and the tests
implement it with mock plants. Signals are in SI units and in the master's own
names; a plant adapter converts to and from the FMU's names and units.

Call sequence
-------------
::

    plant = SomePlant(...)          # load, resolve variables, instantiate
    plant.initialize(t0)            # parameters and start values set, initialisation done
    y = plant.outputs()             # outputs at t0, ordered as plant.output_names
    for k in range(n):              # t_k = t0 + k*h, computed from the integer k
        plant.set_inputs(u_k)       # ordered as plant.input_names
        plant.do_step(t_k, h)       # advance from t_k to t_k + h
        y = plant.outputs()         # outputs at t_(k+1)
    plant.close()                   # terminate and free; always called, also after an error

Timing (one-step zero-order hold)
---------------------------------
The inputs set before ``do_step(t_k, h)`` are held constant by the plant over the
whole interval [t_k, t_k + h). After ``do_step`` returns, ``outputs()`` gives the
plant's outputs at exactly t_k + h. The plant has no direct feed-through from its
inputs to its outputs, so outputs read at t_k do not depend on inputs set at t_k.

``initialize`` raises :class:`cosim.errors.PlantSetupError` when the plant refuses a
parameter or start value or fails to initialise (the master also treats a plain
``SimulationError`` from ``initialize`` as one: nothing has run, so it is bad input).
``do_step`` raises :class:`cosim.errors.SimulationError` when the plant reports an
error or its outputs become non-finite; the plant is then still safe to ``close()``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

#: Inputs the master drives, in this order: actuator force (N), disturbance force (N),
#: disturbance torque (N.m). A plant may leave the disturbance inputs unmapped.
MASTER_INPUTS: tuple[str, ...] = ("u", "F_dist", "tau_dist")

#: Outputs the master reads, in this order: cart position (m), pendulum angle (rad),
#: cart velocity (m/s), pendulum angular velocity (rad/s).
MASTER_OUTPUTS: tuple[str, ...] = ("d", "theta", "d_dot", "theta_dot")


@runtime_checkable
class Plant(Protocol):
    """A plant stepped at communication points; see the module docstring for timing."""

    input_names: tuple[str, ...]
    output_names: tuple[str, ...]

    def initialize(self, t0: float) -> None:
        """Finish set-up and initialise the plant at start time ``t0`` (s)."""

    def set_inputs(self, values: Sequence[float]) -> None:
        """Set the inputs (SI, ordered as ``input_names``) held over the next step."""

    def do_step(self, t: float, h: float) -> None:
        """Advance the plant from ``t`` to ``t + h`` (s) with the inputs held constant."""

    def outputs(self) -> np.ndarray:
        """Return the current outputs (SI, ordered as ``output_names``) as a new array."""

    def close(self) -> None:
        """Terminate and release the plant; safe to call more than once."""
