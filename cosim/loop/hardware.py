"""What hardware brings: actuator limits and delays, sensor noise, quantisation and delay.

A :class:`HardwareChain` sits between the controller and the plant (the actuator
side) and between the plant's outputs and the controller's measurement (the sensor
side). At communication step k (t_k = t0 + k h), with ``y_k`` the plant's true
outputs::

    sensor side     m_k    = q(y_k + n_k)              noise n_k ~ N(0, sd^2), then rounding to q
                    y_meas = m_(k - delay_steps)       (m_0 before the first delay_steps steps)
                    e_meas = y_meas - z_r(t_k)         what the controller gets
    actuator side   u_k    = controller(e_meas)        the command ("u")
                    u_del  = u_(k - computation_delay) (0 N before the first command arrives)
                    u_dem  = u_del + xi_a(t_k, e_k, u_del)   the (faulty) actuator's demand
                    u_tilde_k = u_tilde_(k-1) + clip(sat(u_dem) - u_tilde_(k-1), +-rate_max h)

What was chosen where the issue is silent (and why):

* The saturation acts **last**, on the force the actuator makes (bias and fault
  included): the limit is the amplifier's/motor's, so ``|u_tilde| <= u_max`` always
  holds, whatever the fault adds. The rate limit acts on the same force, from
  ``u_tilde_(-1) = 0`` (the actuator is at rest before t0); since both the previous
  force and the target are within the bound, so is the result.
* Noise is added before quantisation (``q(y + n)``: a noisy analogue signal read by
  a converter of resolution q). ``q(x) = q * round(x / q)`` (round half to even).
* The measurement delay holds the first reading for k < delay_steps (the controller
  sees the initial state until the first delayed sample arrives).
* The computation delay ``c`` means u_k is applied over ``[t_(k+c), t_(k+c+1))``; for
  k < c the actuator gets 0 N.
* The fault ``xi_a`` is evaluated with the *true* error (it is physics, not
  perception) and the delayed command that reaches the actuator.
* The noise of output i at step k is drawn from its own stream:
  ``numpy.random.default_rng(SeedSequence(seed).spawn(4)[i])``, in chunks (the same
  values as drawn one by one), so switching one output's noise on or off does not
  change the others'.

Columns this adds to the result (at the end of a row, only for the parts that are
on): ``d_meas``, ``theta_meas``, ``d_dot_meas``, ``theta_dot_meas`` (the measured
outputs the controller's error is formed from, when any sensor effect is on) and
``u_delayed``, ``u_demand`` (when any actuator effect is on). ``u`` stays the
command and ``u_tilde`` the force given to the plant. The error columns ``e_*``
stay the true errors (the metrics judge the plant, not the sensor).

:attr:`HardwareChain.is_identity` is true when nothing is on: a master (or a compiled
loop) may then skip the chain entirely.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from cosim.plant import MASTER_OUTPUTS

#: Unit and description of the columns a hardware chain adds.
HARDWARE_COLUMN_INFO: dict[str, tuple[str, str]] = {
    "d_meas": (
        "m",
        "cart position as the controller measures it at t_k (noise, quantisation, delay of [hardware.sensors])",
    ),
    "theta_meas": ("rad", "pendulum angle as the controller measures it at t_k ([hardware.sensors])"),
    "d_dot_meas": ("m/s", "cart velocity as the controller measures it at t_k ([hardware.sensors])"),
    "theta_dot_meas": ("rad/s", "pendulum angular velocity as the controller measures it at t_k ([hardware.sensors])"),
    "u_delayed": (
        "N",
        "command reaching the actuator over [t_k, t_k + h): u_(k - computation_delay), 0 before the first",
    ),
    "u_demand": ("N", "force the (faulty) actuator is asked for: u_delayed + xi_a, before saturation and rate limit"),
}

MEASURED_COLUMNS: tuple[str, ...] = tuple(f"{n}_meas" for n in MASTER_OUTPUTS)
ACTUATOR_COLUMNS: tuple[str, ...] = ("u_delayed", "u_demand")


@dataclass(frozen=True)
class ActuatorHardware:
    """``[hardware.actuator]``: saturation (N), rate limit (N/s), computation delay (steps).

    ``u_max`` and ``rate_max`` are None for "no limit".
    """

    u_max: float | None = None
    rate_max: float | None = None
    computation_delay: int = 0

    @property
    def is_identity(self) -> bool:
        return self.u_max is None and self.rate_max is None and self.computation_delay == 0


@dataclass(frozen=True)
class SensorHardware:
    """``[hardware.sensors]``: per-output noise sd and resolution (SI), delay (steps), seed.

    ``noise_sd`` and ``resolution`` map output names (:data:`cosim.plant.MASTER_OUTPUTS`)
    to values > 0 (noise sd may be 0); outputs not named are exact.
    """

    noise_sd: Mapping[str, float] = field(default_factory=dict)
    resolution: Mapping[str, float] = field(default_factory=dict)
    delay_steps: int = 0
    seed: int = 0

    @property
    def is_identity(self) -> bool:
        return not any(v > 0 for v in self.noise_sd.values()) and not self.resolution and self.delay_steps == 0


@dataclass(frozen=True)
class Hardware:
    """The hardware of a scenario: actuator and sensors."""

    actuator: ActuatorHardware = field(default_factory=ActuatorHardware)
    sensors: SensorHardware = field(default_factory=SensorHardware)

    @property
    def is_identity(self) -> bool:
        return self.actuator.is_identity and self.sensors.is_identity

    def columns(self) -> tuple[str, ...]:
        """The result columns this hardware adds (see the module docstring)."""
        return (() if self.sensors.is_identity else MEASURED_COLUMNS) + (
            () if self.actuator.is_identity else ACTUATOR_COLUMNS
        )

    def chain(self, h: float) -> HardwareChain:
        """A fresh per-run chain for the communication step ``h`` (s)."""
        return HardwareChain(self, h)


def quantise(values: np.ndarray, resolution: np.ndarray) -> np.ndarray:
    """Round each value to the nearest multiple of its resolution (0 = exact)."""
    safe = np.where(resolution > 0, resolution, 1.0)
    return np.where(resolution > 0, np.round(values / safe) * safe, values)


class ChainState(NamedTuple):
    """A :class:`HardwareChain`'s settings and state at one point of a run (:meth:`HardwareChain.kernel_state`)."""

    sensors_on: bool
    actuator_on: bool
    noisy: bool
    quantised: bool
    #: per output (SI), 0 for exact
    resolution: np.ndarray
    #: the measurements waiting in the sensor delay, oldest first (delay_steps x 4)
    delay_line: np.ndarray
    #: the commands waiting in the computation delay, oldest first (N)
    command_line: np.ndarray
    #: saturation (N; inf for none)
    u_max: float
    #: rate limit per step (N; inf for none)
    rate_step: float
    #: the force of the last step (N)
    last_force: float


class HardwareChain:
    """Per-run state of a :class:`Hardware` (delay lines, noise streams, last force).

    Call :meth:`measure` once per step with the true outputs, then :meth:`actuate`
    with the controller's command; in step order.
    """

    _CHUNK = 4096

    def __init__(self, spec: Hardware, h: float) -> None:
        self.spec = spec
        self.h = float(h)
        self.is_identity = spec.is_identity
        self.sensors_on = not spec.sensors.is_identity
        self.actuator_on = not spec.actuator.is_identity
        s = spec.sensors
        self._sd = np.array([float(s.noise_sd.get(n, 0.0)) for n in MASTER_OUTPUTS])
        self._q = np.array([float(s.resolution.get(n, 0.0)) for n in MASTER_OUTPUTS])
        self._noisy = bool(np.any(self._sd > 0))
        self._quantised = bool(np.any(self._q > 0))
        children = np.random.SeedSequence(s.seed).spawn(len(MASTER_OUTPUTS))
        self._rngs = [np.random.default_rng(c) for c in children]
        self._noise = np.zeros((0, len(MASTER_OUTPUTS)))
        self._noise_index = 0
        self._measurements: deque[np.ndarray] = deque()
        self._delay = s.delay_steps
        a = spec.actuator
        self._u_max = math.inf if a.u_max is None else float(a.u_max)
        self._rate_step = math.inf if a.rate_max is None else float(a.rate_max) * self.h
        self._commands: deque[float] = deque()
        self._c = a.computation_delay
        self._last_force = 0.0

    def _next_noise(self) -> np.ndarray:
        if self._noise_index >= len(self._noise):
            # standard_normal consumes each stream the same in chunks as one by one
            self._noise = np.column_stack([rng.standard_normal(self._CHUNK) for rng in self._rngs]) * self._sd
            self._noise_index = 0
        row = self._noise[self._noise_index]
        self._noise_index += 1
        return row

    def noise_rows(self, n: int) -> np.ndarray:
        """The next ``n`` rows of sensor noise (n x 4, SI), consumed: what the next ``n``
        calls of :meth:`measure` would add (zeros, nothing drawn, without noise). For the
        compiled loop, which draws them a block at a time."""
        if not self._noisy:
            return np.zeros((n, len(MASTER_OUTPUTS)))
        out = np.empty((n, len(MASTER_OUTPUTS)))
        filled = 0
        while filled < n:
            if self._noise_index >= len(self._noise):
                self._noise = np.column_stack([rng.standard_normal(self._CHUNK) for rng in self._rngs]) * self._sd
                self._noise_index = 0
            take = min(n - filled, len(self._noise) - self._noise_index)
            out[filled : filled + take] = self._noise[self._noise_index : self._noise_index + take]
            self._noise_index += take
            filled += take
        return out

    def kernel_state(self) -> ChainState:
        """The chain's settings and its state now, for the compiled loop's hardware record
        (:class:`cosim.loop.kernel.HardwareRecord`), which carries it on from here."""
        waiting = [0.0] * self._c if not self._commands else list(self._commands)
        return ChainState(
            sensors_on=self.sensors_on,
            actuator_on=self.actuator_on,
            noisy=self._noisy,
            quantised=self._quantised,
            resolution=self._q.copy(),
            delay_line=np.array(list(self._measurements), dtype=float).reshape(self._delay, len(MASTER_OUTPUTS)),
            command_line=np.array(waiting, dtype=float),
            u_max=self._u_max,
            rate_step=self._rate_step,
            last_force=self._last_force,
        )

    def measure(self, y: np.ndarray) -> np.ndarray:
        """The measured outputs at this step for the true outputs ``y`` (master order, SI)."""
        m = np.asarray(y, dtype=float)
        if self._noisy:
            m = m + self._next_noise()
        if self._quantised:
            m = quantise(m, self._q)
        if self._delay == 0:
            return m
        if not self._measurements:  # the first reading stands for the ones before t0
            self._measurements.extend([m] * self._delay)
        self._measurements.append(m)
        return self._measurements.popleft()

    def delayed_command(self, u: float) -> float:
        """Record the command u_k; return the one reaching the actuator now, u_(k-c) (0 before)."""
        if self._c == 0:
            return u
        if not self._commands:  # no command before t0: the actuator is asked for 0 N
            self._commands.extend([0.0] * self._c)
        self._commands.append(u)
        return self._commands.popleft()

    def limit(self, demand: float) -> float:
        """The force the actuator makes for ``demand`` (N): saturated, then rate limited."""
        target = min(max(demand, -self._u_max), self._u_max)
        last = self._last_force
        change = target - last
        # within the rate the target itself (exactly, not last + (target - last))
        force = target if abs(change) <= self._rate_step else last + math.copysign(self._rate_step, change)
        self._last_force = force
        return force


def hardware_columns(hardware: Hardware | None) -> tuple[str, ...]:
    """The columns ``hardware`` adds (none for None)."""
    return () if hardware is None else hardware.columns()
