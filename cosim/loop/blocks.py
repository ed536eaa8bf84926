"""Signal blocks between controller and plant: reference model, disturbance, actuator fault.

All three are evaluated once per communication step by :mod:`cosim.loop.master`. They hold
their constants as plain Python floats so the per-step path costs a few arithmetic
operations and no array allocation.

References
----------
Chen, Zhao, Jin, Wang, *Actuators* 2025, 14, 245: eq. (10)-(11) (actuator bias),
eq. (12) (reference model), eq. (14) (disturbance delta_D), Section 4 (scenarios).
See also ``shared/spec/scenarios.md`` and ``shared/spec/controller.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from controller import core_layout
from controller.native import NativeBuildError, NativeLayoutError, NativeReferenceModel

if TYPE_CHECKING:
    import numpy.typing as npt

_FUNCTIONS = ("sin", "cos")


def step_times(t0: float, h: float, n_steps: int) -> np.ndarray:
    """The communication points ``t_k = t0 + k*h``, k = 0..n_steps, as the master computes them.

    Each ``t_k`` is one multiplication and one addition from the integer k, exactly
    as in the master's loop (``t0 + k * h`` in float64), so it carries one rounding,
    however large k is. The reference model is evaluated on the same grid.
    """
    return t0 + np.arange(n_steps + 1, dtype=np.int64).astype(float) * h


@dataclass(frozen=True)
class Sinusoid:
    """One term ``amplitude * f(angular_frequency * t + phase)`` with ``f`` sin or cos.

    Parameters
    ----------
    amplitude : float
        Amplitude, in the unit of the signal it is part of (N for a force).
    angular_frequency : float
        Angular frequency (rad/s), >= 0; 0 gives the constant ``amplitude * f(phase)``.
    phase : float
        Phase (rad).
    function : {"sin", "cos"}
        The periodic function.
    """

    amplitude: float
    angular_frequency: float
    phase: float = 0.0
    function: str = "sin"

    def __post_init__(self) -> None:
        for name in ("amplitude", "angular_frequency", "phase"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"Sinusoid.{name} = {value!r}: expected a finite number")
        if self.angular_frequency < 0:
            raise ValueError(f"Sinusoid.angular_frequency = {self.angular_frequency!r}: expected a number >= 0")
        if self.function not in _FUNCTIONS:
            raise ValueError(f"Sinusoid.function = {self.function!r}: expected 'sin' or 'cos'")

    def sin_cos_coefficients(self) -> tuple[float, float]:
        """Return ``(a, b)`` with this term = ``a sin(w t) + b cos(w t)``."""
        if self.function == "sin":
            # A sin(wt + p) = A cos p sin(wt) + A sin p cos(wt)
            return self.amplitude * math.cos(self.phase), self.amplitude * math.sin(self.phase)
        # A cos(wt + p) = -A sin p sin(wt) + A cos p cos(wt)
        return -self.amplitude * math.sin(self.phase), self.amplitude * math.cos(self.phase)


#: The paper's reference r(t) = 0.5 sin(2t) + 0.12 cos(1.5t) (Section 4.1); the scenario's default.
PAPER_REFERENCE_TERMS: tuple[Sinusoid, ...] = (Sinusoid(0.5, 2.0, 0.0, "sin"), Sinusoid(0.12, 1.5, 0.0, "cos"))
#: The paper's disturbance constants (eq. 14, Section 4): a_1, a_2; c_1, c_2; the gain on rand.
PAPER_DISTURBANCE_AMPLITUDES: tuple[float, float] = (0.45, 0.15)
PAPER_DISTURBANCE_COEFFICIENTS: tuple[float, float] = (0.6, 0.8)
PAPER_RANDOM_GAIN: float = 0.8


@dataclass(frozen=True)
class SinusoidSum:
    """A signal ``offset + sum of sinusoids`` of time, e.g. the paper's reference r(t).

    Parameters
    ----------
    terms : sequence of Sinusoid
        The periodic terms.
    offset : float
        Constant added to the sum.
    """

    terms: tuple[Sinusoid, ...] = ()
    offset: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "terms", tuple(self.terms))
        if not math.isfinite(self.offset):
            raise ValueError(f"SinusoidSum.offset = {self.offset!r}: expected a finite number")

    def __call__(self, t: float) -> float:
        value = self.offset
        for term in self.terms:
            arg = term.angular_frequency * t + term.phase
            value += term.amplitude * (math.sin(arg) if term.function == "sin" else math.cos(arg))
        return value

    def values(self, times: np.ndarray) -> np.ndarray:
        """Vectorised evaluation at the times ``times`` (s)."""
        times = np.asarray(times, dtype=float)
        value = np.full(times.shape, float(self.offset))
        for term in self.terms:
            arg = term.angular_frequency * times + term.phase
            value += term.amplitude * (np.sin(arg) if term.function == "sin" else np.cos(arg))
        return value


class ReferenceModel:
    """The reference model ``z_r' = A z_r + B r(t)`` (eq. 12) integrated exactly.

    ``r`` is a sum of sinusoids, which is the output of the linear exosystem
    ``w' = S w`` with ``w = [sin(w_i t), cos(w_i t)]_i``. The augmented system
    ``[z_r; w]`` is linear and time-invariant, so one matrix exponential over the step
    h gives ``z_r(t_(k+1)) = Phi z_r(t_k) + Gamma w(t_k)`` exactly (to rounding). The
    exosystem state ``w(t_k)`` is re-evaluated from ``t_k = t0 + k h`` at every step
    instead of being propagated, so no phase error builds up. This integrates the ODE
    driven by the *continuous* r(t), not a zero-order hold of r.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Reference-model state matrix (1/s), normally the controller's design model.
    B : array_like, shape (n,) or (n, 1)
        Input vector (state unit per unit of r per second).
    signal : SinusoidSum
        The reference input r(t).
    z0 : array_like, shape (n,), optional
        Initial state ``z_r(t0)``; zero (the paper's choice) when omitted.
    """

    def __init__(
        self, A: npt.ArrayLike, B: npt.ArrayLike, signal: SinusoidSum, *, z0: npt.ArrayLike | None = None
    ) -> None:
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float).reshape(-1)
        if A.ndim != 2 or A.shape[0] != A.shape[1] or B.shape != (A.shape[0],):
            raise ValueError(f"ReferenceModel: A must be n x n and B of length n, got A {A.shape}, B {B.shape}")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise ValueError(f"ReferenceModel: A and B must be finite, got A = {A.tolist()}, B = {B.tolist()}")
        self.A = A
        self.B = B
        self.signal = signal
        self.n = A.shape[0]
        self.z0 = np.zeros(self.n) if z0 is None else np.asarray(z0, dtype=float).reshape(self.n)

    def augmented_step(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Return ``Phi`` (n x n) and ``Gamma`` (n x 2m) of the exact step over h."""
        n = self.n
        terms = self.signal.terms
        m = len(terms)
        size = n + 2 * m + 1  # the last exosystem state is the constant 1 for the offset
        M = np.zeros((size, size))
        M[:n, :n] = self.A
        for i, term in enumerate(terms):
            a, b = term.sin_cos_coefficients()
            w = term.angular_frequency
            js, jc = n + 2 * i, n + 2 * i + 1
            M[:n, js] = self.B * a
            M[:n, jc] = self.B * b
            M[js, jc] = w  # d/dt sin(wt) = w cos(wt)
            M[jc, js] = -w  # d/dt cos(wt) = -w sin(wt)
        M[:n, size - 1] = self.B * self.signal.offset
        # cached: a run with a known reference model imports no scipy (and validating a
        # scenario, the isolated run's parent, never does)
        from controller.expm_cache import cached_expm

        Md = cached_expm(M * h)
        return Md[:n, :n], Md[:n, n:]

    def _exo_states(self, times: np.ndarray) -> np.ndarray:
        columns = []
        for term in self.signal.terms:
            columns.append(np.sin(term.angular_frequency * times))
            columns.append(np.cos(term.angular_frequency * times))
        columns.append(np.ones_like(times))
        return np.column_stack(columns)

    def trajectory(self, *, t0: float, h: float, n_steps: int) -> np.ndarray:
        """Return ``z_r`` at the communication points ``t_k = t0 + k h``, k = 0..n_steps.

        Parameters
        ----------
        t0 : float
            Start time (s); ``z_r(t0) = z0``.
        h : float
            Communication step (s), > 0.
        n_steps : int
            Number of steps; the result has ``n_steps + 1`` rows.

        Returns
        -------
        numpy.ndarray, shape (n_steps + 1, n)
            Read-only: the same array for the same model and grid within a process.
        """
        if not h > 0:
            raise ValueError(f"ReferenceModel.trajectory: h = {h!r}: expected a number > 0")
        # The last trajectories of this process are kept (read-only): a sweep's child runs
        # sample after sample with the same nominal reference, 0.1 s each to recompute.
        key = (
            self.A.tobytes(),
            self.B.tobytes(),
            self.z0.tobytes(),
            repr(self.signal),
            float(t0),
            float(h),
            int(n_steps),
        )
        known = _TRAJECTORIES.get(key)
        if known is not None:
            return known
        out = self._compute_trajectory(t0=t0, h=h, n_steps=n_steps)
        out.flags.writeable = False
        _TRAJECTORIES.clear()  # one kept: it is 60 001 x 4 floats for a minute at 1 kHz
        _TRAJECTORIES[key] = out
        return out

    def _compute_trajectory(self, *, t0: float, h: float, n_steps: int) -> np.ndarray:
        """The trajectory from the controller's C core where it takes this model (4 states,
        at most its number of sinusoids), else :meth:`blocked_trajectory`.

        The C core steps ``z_(k+1) = Phi z_k + Gamma w(t_k)`` once per point, exactly as
        the exported controller FMU does on the target; a loop that takes z_r from here
        hands the controller the errors the FMU will compute, to the bit (the blocked
        numpy form rounds otherwise, by about 1e-16, which the controller's estimator and
        integral amplify to 1e-12 in u within seconds).
        """
        if self.n == 4 and len(self.signal.terms) <= core_layout.REFERENCE_MAX_TERMS:
            Phi, Gamma = self.augmented_step(h)
            omegas = [term.angular_frequency for term in self.signal.terms]
            try:
                native = NativeReferenceModel(Phi, Gamma, omegas)
            except (NativeBuildError, NativeLayoutError, OSError):
                pass  # no C core here (no compiler): the numpy form, equal to rounding
            else:
                return native.trajectory(self.z0, t0=t0, h=h, n_steps=n_steps)
        return self.blocked_trajectory(t0=t0, h=h, n_steps=n_steps)

    def blocked_trajectory(self, *, t0: float, h: float, n_steps: int) -> np.ndarray:
        """The trajectory in numpy, a block of 64 steps per matrix product (no C needed)."""
        Phi, Gamma = self.augmented_step(h)
        n = self.n
        times = step_times(t0, h, n_steps)
        forcing = self._exo_states(times[:-1]) @ Gamma.T  # Gamma w(t_k), all k at once
        # The recurrence z_(k+1) = Phi z_k + f_k, evaluated in blocks of m steps so
        # that the per-step work is one large matrix product instead of a Python loop:
        # inside a block, z_(s+j) = Phi^j z_s + sum_(i<j) Phi^(j-1-i) f_(s+i).
        m = min(64, n_steps)
        n_blocks = -(-n_steps // m)
        powers = np.empty((m + 1, n, n))
        powers[0] = np.eye(n)
        for j in range(1, m + 1):
            powers[j] = Phi @ powers[j - 1]
        toeplitz = np.zeros((m, n, m, n))  # [j-1, a, i, b] = Phi^(j-1-i)[a, b] for i <= j-1
        for j in range(1, m + 1):
            for i in range(j):
                toeplitz[j - 1, :, i, :] = powers[j - 1 - i]
        padded = np.zeros((n_blocks * m, n))
        padded[:n_steps] = forcing
        forced = (padded.reshape(n_blocks, m * n) @ toeplitz.reshape(m * n, m * n).T).reshape(n_blocks, m, n)
        starts = np.empty((n_blocks, n))
        z = self.z0.astype(float).copy()
        for b in range(n_blocks):
            starts[b] = z
            z = powers[m] @ z + forced[b, m - 1]
        from_starts = powers[1:].transpose(2, 0, 1).reshape(n, m * n)  # [b, (j, a)] = Phi^j[a, b]
        inside = (starts @ from_starts).reshape(n_blocks, m, n) + forced  # z_(s+j), j = 1..m
        out = np.empty((n_steps + 1, n))
        out[0] = self.z0
        out[1:] = inside.reshape(n_blocks * m, n)[:n_steps]
        return out


_TRAJECTORIES: dict[tuple, np.ndarray] = {}


def forget_trajectories() -> None:
    """Drop the reference trajectory kept for the next run of the same grid (a memory measurement starts clean)."""
    _TRAJECTORIES.clear()


# --------------------------------------------------------------------------- disturbance


@dataclass(frozen=True)
class Disturbance:
    """The paper's disturbance delta_D(t, z) (eq. 14, Section 4) as generalised forces.

    ``delta_D = g_k [a_1 sin(c_1 d t), a_2 cos(c_2 theta t)]`` in generalised
    accelerations (m/s^2, rad/s^2), with d and theta the plant's state at t (the text's
    "0.6 d t" read literally) and ``g_k = 1`` (``kind="paper"``, scenario 1) or
    ``g_k = random_gain * rand_k``, ``rand_k ~ U[-1, 1]`` drawn afresh at every
    communication step from ``numpy.random.default_rng(seed)`` (``kind="paper-random"``,
    scenario 2; one scalar per step multiplies both components). The plant receives
    ``[F_dist, tau_dist] = -M0 delta_D`` (N, N.m), ``M0`` the nominal mass matrix.
    ``kind="none"`` gives zero.

    Beside it, an unmodelled Coulomb friction on the cart (off by default): the cart
    force ``F_dist`` gets ``-friction tanh(d_dot / friction_velocity)`` more, with d_dot
    the cart's velocity at t_k, held over the step like every input. The tanh is the
    usual regularisation of the sign (below ``friction_velocity`` the force is
    proportional to the speed, so a cart at rest feels none); no stiction is modelled.
    No design model knows it: the controller meets it as a matched disturbance.

    Parameters
    ----------
    kind : {"none", "paper", "paper-random"}
    mass_matrix : 2x2 sequence of float
        Nominal mass matrix M0 (kg, kg.m, kg.m^2).
    amplitudes : (float, float)
        ``a_1`` (m/s^2), ``a_2`` (rad/s^2); the paper's 0.45, 0.15.
    coefficients : (float, float)
        ``c_1`` (1/(m s)), ``c_2`` (1/(rad s)); the paper's 0.6, 0.8.
    random_gain : float
        Gain on rand for ``paper-random``; the paper's 0.8.
    seed : int
        Seed of the random generator for ``paper-random``.
    friction : float
        Coulomb friction force on the cart (N, >= 0); 0: none.
    friction_velocity : float
        Velocity scale of the friction's tanh (m/s, > 0).

    The values are taken as given (a scenario's are validated by
    :mod:`cosim.scenario.loader`; build it from a :class:`~cosim.scenario.Scenario`
    with :func:`cosim.run.assemble.disturbance_block`).
    """

    kind: str = "none"
    mass_matrix: tuple[tuple[float, ...], ...] = ((0.0, 0.0), (0.0, 0.0))
    amplitudes: tuple[float, ...] = PAPER_DISTURBANCE_AMPLITUDES
    coefficients: tuple[float, ...] = PAPER_DISTURBANCE_COEFFICIENTS
    random_gain: float = PAPER_RANDOM_GAIN
    seed: int = 0
    friction: float = 0.0
    friction_velocity: float = 1e-3

    @property
    def active(self) -> bool:
        """Whether it gives any force: the paper's delta_D or the friction."""
        return self.kind != "none" or self.friction != 0.0

    def generator(self) -> DisturbanceGenerator:
        """Return a fresh per-run evaluator (its own random stream)."""
        return DisturbanceGenerator(self)


class DisturbanceGenerator:
    """Per-run state of a :class:`Disturbance`: call once per communication step, in order."""

    _CHUNK = 4096

    def __init__(self, spec: Disturbance) -> None:
        self.spec = spec
        self.paper = spec.kind != "none"
        self.active = spec.active
        self.random = spec.kind == "paper-random"
        self._friction = spec.friction
        self._friction_velocity = spec.friction_velocity
        (self._m11, self._m12), (self._m21, self._m22) = spec.mass_matrix
        self._a1, self._a2 = spec.amplitudes
        self._c1, self._c2 = spec.coefficients
        self._gain = spec.random_gain
        self._rng = np.random.default_rng(spec.seed)
        # Drawn in chunks for speed; Generator.uniform consumes the stream identically
        # whether drawn one by one or in blocks, so the values equal per-step draws.
        self._buffer: list[float] = []
        self._index = 0

    def _next_rand(self) -> float:
        if self._index >= len(self._buffer):
            self._buffer = self._rng.uniform(-1.0, 1.0, self._CHUNK).tolist()
            self._index = 0
        value = self._buffer[self._index]
        self._index += 1
        return value

    def draws(self, n: int) -> np.ndarray:
        """The next ``n`` values of rand_k (what the next n calls would use), consumed.

        Zeros (nothing consumed) unless the kind is ``paper-random``; for compiled loops.
        """
        if not self.random:
            return np.zeros(n)
        out = np.empty(n)
        filled = 0
        while filled < n:
            if self._index >= len(self._buffer):
                self._buffer = self._rng.uniform(-1.0, 1.0, self._CHUNK).tolist()
                self._index = 0
            take = min(n - filled, len(self._buffer) - self._index)
            out[filled : filled + take] = self._buffer[self._index : self._index + take]
            self._index += take
            filled += take
        return out

    def coefficients(self) -> np.ndarray:
        """``[active, random, m11, m12, m21, m22, a1, a2, c1, c2, gain]`` for compiled loops:
        ``F = -(m11 dd1 + m12 dd2)``, ``tau = -(m21 dd1 + m22 dd2)`` with
        ``dd1 = (s a1) sin(c1 d t)``, ``dd2 = (s a2) cos(c2 theta t)``, ``s = gain rand_k``
        (paper-random) or 1, all zero when inactive (see :meth:`__call__`). The friction has
        no compiled form: :func:`cosim.loop.compiled.compiled_form` declines a run with it."""
        return np.array(
            [
                float(self.paper),
                float(self.random),
                self._m11,
                self._m12,
                self._m21,
                self._m22,
                self._a1,
                self._a2,
                self._c1,
                self._c2,
                self._gain,
            ]
        )

    def __call__(self, t: float, d: float, theta: float, d_dot: float = 0.0) -> tuple[float, float]:
        """Return ``(F_dist, tau_dist)`` (N, N.m) at time t (s) for the state d (m), theta (rad)
        and the cart's velocity d_dot (m/s, for the friction)."""
        if not self.active:
            return 0.0, 0.0
        force = torque = 0.0
        if self.paper:
            scale = self._gain * self._next_rand() if self.random else 1.0
            dd1 = scale * self._a1 * math.sin(self._c1 * d * t)
            dd2 = scale * self._a2 * math.cos(self._c2 * theta * t)
            force = -(self._m11 * dd1 + self._m12 * dd2)
            torque = -(self._m21 * dd1 + self._m22 * dd2)
        if self._friction:
            force -= self._friction * math.tanh(d_dot / self._friction_velocity)
        return force, torque


# --------------------------------------------------------------------------- actuator fault


@dataclass(frozen=True)
class ActuatorFault:
    """Actuator bias / fault (eq. 10-11): ``u_tilde = u + xi_a`` with

    ``u_tilde = effectiveness * u + bias + error_gains . e + sum of sinusoids(t)``, so
    ``xi_a = (effectiveness - 1) u + bias + error_gains . e + sinusoids(t)``.

    The paper's ``xi_a = 0.2 e + 0.4`` is read as ``0.2 e_d + 0.4`` (error_gains =
    (0.2, 0, 0, 0), e_d = d - d_r in m): the text says only "0.2e" and the force needs
    a scalar. Scenario 2 adds the sinusoid ``0.9 sin(0.3 t)``.

    Parameters
    ----------
    effectiveness : float
        Multiplicative actuator effectiveness (1 = healthy; 0.7 = 30 % loss).
    bias : float
        Constant bias force (N).
    error_gains : (float, float, float, float)
        Gains on ``e = [e_d, e_theta, e_d_dot, e_theta_dot]`` (N/m, N/rad, N.s/m, N.s/rad).
    sinusoids : tuple of Sinusoid
        Time-varying bias terms (N).

    The values are taken as given (a scenario's are validated by
    :mod:`cosim.scenario.loader`).
    """

    effectiveness: float = 1.0
    bias: float = 0.0
    error_gains: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    sinusoids: tuple[Sinusoid, ...] = field(default_factory=tuple)

    def evaluator(self, times: np.ndarray | None = None) -> ActuatorFaultEvaluator:
        """Return the fast per-step form; ``times`` (s) precomputes the time terms for
        :meth:`~ActuatorFaultEvaluator.at`."""
        return ActuatorFaultEvaluator(self, times)


class ActuatorFaultEvaluator:
    """Fast per-step form of :class:`ActuatorFault`.

    ``__call__(t, e, u)`` evaluates at any time; ``at(k, e, u)`` uses the bias and
    sinusoids precomputed at the communication points ``times[k]`` given at
    construction (the master's path: the time terms do not depend on the state).
    """

    def __init__(self, spec: ActuatorFault, times: np.ndarray | None = None) -> None:
        self._extra = spec.effectiveness - 1.0
        self._bias = spec.bias
        self._g = spec.error_gains
        self._signal = SinusoidSum(terms=spec.sinusoids) if spec.sinusoids else None
        self._time_terms: np.ndarray | None = None
        self._chunk: list[float] = []
        self._chunk_start = self._chunk_end = 0
        if times is not None:
            terms = np.full(np.shape(times), float(spec.bias))
            if self._signal is not None:
                with np.errstate(over="ignore", invalid="ignore"):  # the master names a non-finite xi_a
                    terms += self._signal.values(times)
            self._time_terms = terms  # an array, read as floats a block at a time (bounded memory)

    @property
    def time_terms(self) -> np.ndarray | None:
        """The bias plus sinusoids (N) at the precomputed times, or None."""
        return self._time_terms

    @property
    def extra_gain(self) -> float:
        """``effectiveness - 1``: the coefficient of u in xi_a."""
        return self._extra

    @property
    def error_gains(self) -> tuple[float, ...]:
        """The gains on e (N per state unit)."""
        return self._g

    def at(self, k: int, e: Sequence[float], u: float) -> float:
        """``xi_a`` (N) at the k-th precomputed time for the error e and the force u (N)."""
        if not self._chunk_start <= k < self._chunk_end:
            time_terms = self._time_terms
            if time_terms is None:
                raise TypeError("ActuatorFaultEvaluator.at needs the times given at construction; call it as (t, e, u)")
            self._chunk_start = k
            self._chunk_end = min(k + 4096, len(time_terms))
            self._chunk = time_terms[k : self._chunk_end].tolist()
        g = self._g
        return (
            self._extra * u + self._chunk[k - self._chunk_start] + g[0] * e[0] + g[1] * e[1] + g[2] * e[2] + g[3] * e[3]
        )

    def __call__(self, t: float, e: Sequence[float], u: float) -> float:
        """Return ``xi_a`` (N) at time t (s) for the error e and the controller force u (N)."""
        g = self._g
        xi = self._extra * u + self._bias + g[0] * e[0] + g[1] * e[1] + g[2] * e[2] + g[3] * e[3]
        if self._signal is not None:
            xi += self._signal(t)
        return xi
