"""The fixed-step co-simulation master: plant, reference model, controller, fault, disturbance.

One communication step h, an integer step counter k and ``t_k = t0 + k*h`` computed
from k at every step (never accumulated, so the grid is exact to one rounding after
any number of steps). At each k = 0 .. n_steps - 1 (shared/spec/scenarios.md)::

    z_k      = plant.outputs()                     # outputs at t_k
    e_k      = z_k - z_r(t_k)
    u_k      = controller.step(t_k, e_k, r(t_k))
    xi_a     = fault(t_k, e_k, u_k);  u_tilde = u_k + xi_a
    F, tau   = disturbance(t_k, d_k, theta_k, d_dot_k)   # = -M0 delta_D(t_k, z_k), + cart friction
    plant.set_inputs(u_tilde, F, tau)              # held over [t_k, t_k + h)
    observers.on_step(k, row)                      # outputs at t_k, inputs applied from t_k
    plant.do_step(t_k, h)

That is the ``"gauss-seidel"`` coupling (the default). With ``coupling="jacobi"``
(libcosim's fixed-step algorithm, :mod:`cosim.loop.coupling`) the controller still
computes u_k from e_k, but the loop goes on with the u (and the controller's signals)
of t_(k-1), u_0 at k = 0: the plant holds u_(k-1) over [t_k, t_k + h).

With a :class:`cosim.loop.hardware.Hardware` that is not the identity, the controller
gets the *measured* error (sensor noise, quantisation, delay) and the plant the
actuator's force (computation delay, fault, saturation, rate limit) in place of
``u_k + xi_a``; see :mod:`cosim.loop.hardware`. Its columns come after the controller's.

**The final row** (k = n_steps, t_end = t0 + n_steps*h) holds the outputs, reference
and error at t_end, and the controller, fault and disturbance evaluated once more at
t_end: the values the loop *would* apply from t_end. They are never given to the
plant (the run ends), so the result has exactly one complete, finite row per
communication point, t0 .. t_end. Metrics that concern the applied input (effort,
chattering, u_max) use rows 0 .. n_steps - 1 only; see :mod:`cosim.metrics`.

The master speaks only the :class:`cosim.plant.Plant` and
:class:`controller.base.Controller` protocols: no FMI, no version branches, no file
writing. It calls ``plant.initialize(t0)`` but does not close the plant: whoever made
it closes it (a ``with`` block in :mod:`cosim.run.scenario_run`).

A non-finite controller output, fault or disturbance value raises
:class:`cosim.errors.SimulationError` naming the signal and the time. A controller
that raises in ``reset``/``step``/``signals``, or returns what the loop cannot use (a
``u`` that is not one number, signals of the wrong count), raises
:class:`cosim.errors.ControllerError` naming the controller, the call, k and t_k. A plant that
fails to initialise, or whose outputs at t0 are not finite, raises
:class:`cosim.errors.PlantSetupError` (bad input: nothing was stepped). On any error
the observers get ``on_finish`` with status ``"failed"`` (the time, the reason and the
stage: ``"initialisation"`` before the first ``do_step``, ``"simulation"`` from it
on), then the error propagates; rows recorded so far stay recorded.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from controller.base import Controller
from cosim.errors import ControllerError, MappingError, PlantSetupError, PlantTerminated, SimulationError
from cosim.loop.blocks import (
    ActuatorFault,
    ActuatorFaultEvaluator,
    Disturbance,
    DisturbanceGenerator,
    ReferenceModel,
    step_times,
)
from cosim.loop.checks import raise_non_finite
from cosim.loop.columns import controller_columns, result_columns
from cosim.loop.compiled import CompiledLoop, Fallback, compiled_form
from cosim.loop.coupling import COUPLINGS, HeldOutput
from cosim.loop.events import Observer, RowsObserver, RunInfo, RunOutcome
from cosim.loop.hardware import Hardware, HardwareChain
from cosim.loop.sizing import block_bytes_per_row, check_run_fits
from cosim.plant import MASTER_INPUTS, MASTER_OUTPUTS, Plant

_REF_CHUNK = 4096

__all__ = ["Master"]


class Master:
    """Fixed-step master closing the loop around a plant; see the module docstring.

    Parameters
    ----------
    plant : cosim.plant.Plant
        The plant, not yet initialised. Its ``input_names`` must contain ``"u"``;
        ``"F_dist"``/``"tau_dist"`` are needed only when the disturbance is active.
    controller : controller.base.Controller
        Built for the step ``h``.
    reference : ReferenceModel
        The reference model and its input r(t).
    t0 : float
        Start time (s).
    h : float
        Communication step (s), > 0.
    n_steps : int
        Number of plant steps; the run ends at ``t0 + n_steps*h``.
    disturbance : Disturbance, optional
        delta_D as forces; none when omitted.
    fault : ActuatorFault, optional
        Actuator fault; healthy when omitted.
    hardware : cosim.loop.hardware.Hardware, optional
        Actuator limits and delays, sensor noise, quantisation and delay (see
        :mod:`cosim.loop.hardware`); ideal when omitted. :attr:`hardware_is_identity` says
        whether it changes anything (the loop then skips it).
    coupling : {"gauss-seidel", "jacobi"}, keyword-only
        The exchange order (:mod:`cosim.loop.coupling`); default ``"gauss-seidel"``.
    loop : {"auto", "python", "compiled"}, keyword-only
        Which loop runs. The Python loop below is the reference implementation and
        runs any plant, controller and observer. The compiled loop
        (:mod:`cosim.loop.compiled`: C, calling the FMU's and the controller's C functions directly)
        computes the same rows about 20 times faster; ``"auto"`` (default) takes it
        exactly when every part has a compiled form: a plant whose
        ``native_step_interface()`` returns an interface (an FMU plant, Co-Simulation
        or Model Exchange: its Dormand-Prince steps then run compiled too), a
        controller with ``native_step()`` (every method with a closed form, a controller FMU) or
        ``input_values(times)`` (an open-loop input), observers with ``on_rows`` (the
        recorder, the progress bar, the streamed CSV, the real-time pacer); the
        hardware chain always has one. ``"python"`` forces the Python loop;
        ``"compiled"`` demands the compiled one (ValueError at run start naming the
        part without a compiled form). ``loop_used`` tells which one the last run
        took, ``loop_fallback`` why it took the Python loop.
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        reference: ReferenceModel,
        *,
        t0: float,
        h: float,
        n_steps: int,
        disturbance: Disturbance | None = None,
        fault: ActuatorFault | None = None,
        hardware: Hardware | None = None,
        coupling: str = "gauss-seidel",
        loop: str = "auto",
    ) -> None:
        if loop not in ("auto", "python", "compiled"):
            raise ValueError(f"Master: loop = {loop!r}: expected 'auto', 'python' or 'compiled'")
        if coupling not in COUPLINGS:
            raise ValueError(f"Master: coupling = {coupling!r}: expected one of {', '.join(map(repr, COUPLINGS))}")
        #: the exchange order (cosim.loop.coupling)
        self.coupling = coupling
        #: "auto": the compiled loop when every part has a compiled form, else the Python
        #: loop; "python": always the Python loop; "compiled": the compiled loop or ValueError.
        self.loop = loop
        #: which loop the last run took ("python" or "compiled"); None before a run
        self.loop_used: str | None = None
        #: why the last run took the Python loop (the part without a compiled form and the
        #: reason); None when it took the compiled loop or before a run
        self.loop_fallback: Fallback | None = None
        if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0):
            raise ValueError(f"Master: h = {h!r}: expected a finite number > 0")
        if not (isinstance(t0, (int, float)) and math.isfinite(t0)):
            raise ValueError(f"Master: t0 = {t0!r}: expected a finite number")
        if not (isinstance(n_steps, int) and n_steps >= 1):
            raise ValueError(f"Master: n_steps = {n_steps!r}: expected an integer >= 1")
        self.plant = plant
        self.controller = controller
        self.reference = reference
        self.t0 = float(t0)
        self.h = float(h)
        self.n_steps = n_steps
        self.disturbance = disturbance or Disturbance()
        self.fault = fault or ActuatorFault()
        self.hardware = hardware or Hardware()
        #: True when the hardware chain changes nothing (the loop then skips it).
        self.hardware_is_identity = self.hardware.is_identity
        # the hardware's columns come last, after the controller's
        #: the controller's columns: standard ones, then its extra signals
        self.controller_columns = controller_columns(tuple(controller.signal_names))
        self.columns = result_columns(tuple(controller.signal_names)) + self.hardware.columns()
        # the recorder preallocates n_steps + 1 rows of these columns: refuse what cannot fit
        # ... and the blocks evaluate the reference model and the sinusoid sums at every row
        blocks = block_bytes_per_row(
            reference_terms=len(reference.signal.terms),
            fault_terms=len(self.fault.sinusoids),
            n_states=reference.n,
        )
        check_run_fits(n_steps + 1, len(self.columns), what=f"Master: n_steps = {n_steps:,}", block_bytes=blocks)

        inputs = tuple(plant.input_names)
        unknown = [n for n in inputs if n not in MASTER_INPUTS]
        if unknown or "u" not in inputs:
            raise MappingError(
                f"plant inputs {list(inputs)}: expected 'u' and optionally 'F_dist', 'tau_dist' "
                f"(the master's inputs {list(MASTER_INPUTS)})"
            )
        if self.disturbance.kind != "none":
            missing = [n for n in ("F_dist", "tau_dist") if n not in inputs]
            if missing:
                raise MappingError(
                    f"the disturbance {self.disturbance.kind!r} is enabled but the plant has no "
                    f"input(s) {missing}: map them or set the disturbance type to 'none'"
                )
        if self.disturbance.friction and "F_dist" not in inputs:
            raise MappingError(
                "the cart friction is enabled but the plant has no input 'F_dist': map it or set "
                "the disturbance's friction to 0"
            )
        self._input_order = tuple(MASTER_INPUTS.index(n) for n in inputs)
        outputs = tuple(plant.output_names)
        missing = [n for n in MASTER_OUTPUTS if n not in outputs]
        if missing:
            raise MappingError(
                f"plant outputs {list(outputs)} lack {missing}: expected all of "
                f"the master's outputs {list(MASTER_OUTPUTS)}"
            )
        self._output_index = [outputs.index(n) for n in MASTER_OUTPUTS]
        self._identity_outputs = outputs == MASTER_OUTPUTS

    def times(self) -> np.ndarray:
        """The communication points of this run (see :func:`step_times`)."""
        return step_times(self.t0, self.h, self.n_steps)

    def _read_reordered(self) -> np.ndarray:
        return np.asarray(self.plant.outputs(), dtype=float)[self._output_index]

    def _read_as_array(self) -> np.ndarray:
        return np.asarray(self.plant.outputs(), dtype=float)

    def run(self, observers: Sequence[Observer] = ()) -> RunOutcome:
        """Run the loop to the end, notifying ``observers``; return the outcome.

        Raises
        ------
        cosim.errors.PlantSetupError
            The plant failed to initialise at ``t0`` or its outputs there are not
            finite (a plant's own SimulationError from ``initialize`` is raised as
            this class): nothing was stepped. Observers have been told (failed, stage
            ``"initialisation"``).
        cosim.errors.SimulationError
            Plant failure or a non-finite signal; observers have been told (failed).
        """
        info = RunInfo(columns=self.columns, t0=self.t0, h=self.h, n_steps=self.n_steps)
        for obs in observers:
            obs.on_start(info)
        position = _LoopPosition(t=self.t0)
        compiled: CompiledLoop | None = None
        try:
            signals = self._signals()
            y, outputs_are_arrays = self._initialise_plant()
            chain = None if self.hardware_is_identity else self.hardware.chain(self.h)
            y_meas = (
                chain.measure(y) if chain is not None and chain.sensors_on else y
            )  # the controller sees measurements
            try:
                self.controller.reset(y_meas - signals.z_ref[0], self.t0)
            except Exception as exc:
                raise ControllerError.raised(self.controller, "reset", 0, self.t0, exc) from exc
            compiled = self._compiled_loop(observers, signals.times)
            self.loop_used = "python" if compiled is None else "compiled"
            if compiled is not None:
                compiled.run(
                    y=y,
                    z_ref=signals.z_ref,
                    r_values=signals.r_values,
                    fault=signals.fault,
                    disturbance=signals.disturbance,
                    chain=chain,
                    y_meas=y_meas,
                    # compiled_form offers this loop only when every observer has on_rows
                    observers=cast("Sequence[RowsObserver]", observers),
                )
                position.rows_done = compiled.rows_done
            else:
                start = _LoopStart(y=y, y_meas=y_meas, chain=chain, outputs_are_arrays=outputs_are_arrays)
                self._python_loop(signals, start, observers, position)
        except BaseException as exc:
            if compiled is not None:  # where the compiled loop stopped
                position = _LoopPosition(t=compiled.t, rows_done=compiled.rows_done, stage=compiled.stage)
            # A plant that asked to end the simulation did not fail: the run is
            # "terminated" (by the FMU), still not "completed"; the caller decides.
            failed = RunOutcome(
                status="terminated" if isinstance(exc, PlantTerminated) else "failed",
                n_rows=position.rows_done,
                failure_time=position.t,
                reason=str(exc) or type(exc).__name__,
                error_type=type(exc).__name__,
                stage=position.stage,
            )
            for obs in observers:
                obs.on_finish(failed)
            raise
        outcome = RunOutcome(status="completed", n_rows=position.rows_done)
        for obs in observers:
            obs.on_finish(outcome)
        return outcome

    def _signals(self) -> _LoopSignals:
        """The blocks' values on the whole grid, made before the plant starts."""
        times = step_times(self.t0, self.h, self.n_steps)
        return _LoopSignals(
            times=times,
            z_ref=self.reference.trajectory(t0=self.t0, h=self.h, n_steps=self.n_steps),
            r_values=self.reference.signal.values(times),  # an array: bounded memory per step
            disturbance=self.disturbance.generator(),
            fault=self.fault.evaluator(times),
        )

    def _initialise_plant(self) -> tuple[np.ndarray, bool]:
        """Initialise the plant at t0; its outputs there in the master's order (finite), and
        whether the plant gives them as float arrays already."""
        t0 = self.t0
        try:
            self.plant.initialize(t0)
        except PlantSetupError:
            raise
        except SimulationError as exc:
            raise PlantSetupError(f"plant initialisation at t = {t0!r} s failed: {exc}") from exc
        first = self.plant.outputs()
        y = np.asarray(first, dtype=float)
        if not self._identity_outputs:
            y = y[self._output_index]
        if not np.all(np.isfinite(y)):
            raise PlantSetupError(
                f"plant outputs at t = {t0!r} s, before any step, are not finite: "
                # strict=False: the message must not fail on a plant giving a wrong number of outputs
                f"{dict(zip(MASTER_OUTPUTS, y.tolist(), strict=False))}"
            )
        return y, isinstance(first, np.ndarray)

    def _compiled_loop(self, observers: Sequence[Observer], times: np.ndarray) -> CompiledLoop | None:
        """The compiled loop for this run, or None for the Python loop (see ``loop``);
        :attr:`loop_fallback` says why the Python loop runs."""
        if self.loop == "python":
            self.loop_fallback = Fallback("Master(loop='python')", "the Python loop was asked for")
            return None
        form = compiled_form(self, observers, times)
        if isinstance(form, Fallback):
            self.loop_fallback = form
            if self.loop == "compiled":
                raise ValueError(f"Master(loop='compiled'): {form.part} has no compiled form: {form.reason}")
            return None
        self.loop_fallback = None
        return form

    def _python_loop(
        self, signals: _LoopSignals, start: _LoopStart, observers: Sequence[Observer], position: _LoopPosition
    ) -> None:
        """The reference loop: rows 0 .. n_steps from the plant's outputs at t0, the
        controller reset; ``position`` follows it (the master reports it if it stops)."""
        t0, h, n_steps = self.t0, self.h, self.n_steps
        plant = self.plant
        # jacobi: the loop goes on with the controller's u of the exchange before (reset already done)
        controller = HeldOutput(self.controller) if self.coupling == "jacobi" else self.controller
        z_ref, r_values = signals.z_ref, signals.r_values
        disturbance, fault = signals.disturbance, signals.fault.at
        read_signals = _SignalReader(controller, self.controller_columns)
        input_order = self._input_order
        all_inputs = input_order == (0, 1, 2)  # a plant taking all three inputs in order gets the tuple as it is
        on_steps = [obs.on_step for obs in observers]
        set_inputs, do_step = plant.set_inputs, plant.do_step
        read = self._read_reordered if not self._identity_outputs else self._read_as_array
        if self._identity_outputs and start.outputs_are_arrays:
            read = plant.outputs  # already the protocol's float array: no conversion per step
        chain, y, y_meas = start.chain, start.y, start.y_meas
        sensors_on = chain is not None and chain.sensors_on
        actuator_on = chain is not None and chain.actuator_on
        isfinite = math.isfinite
        chunk_start = chunk_end = 0
        for k in range(n_steps + 1):
            t = t0 + k * h
            position.t = t
            if k >= chunk_end:  # the reference as plain floats, a block at a time
                chunk_start, chunk_end = k, min(k + _REF_CHUNK, n_steps + 1)
                ref_rows = z_ref[chunk_start:chunk_end].tolist()
                r_rows = r_values[chunk_start:chunk_end].tolist()
            zl = ref_rows[k - chunk_start]
            yl = y.tolist()
            el = [yl[0] - zl[0], yl[1] - zl[1], yl[2] - zl[2], yl[3] - zl[3]]
            r = r_rows[k - chunk_start]
            if chain is None:
                u = _command(controller, k, t, np.array(el), r)
                xi = fault(k, el, u)
                u_tilde = u + xi
            else:
                measured = y_meas if k == 0 or not sensors_on else chain.measure(y)
                step = _HardwareStep(k=k, t=t, r=r, y_meas=measured, zl=zl, el=el)
                u, xi, u_tilde, hw_part = _through_hardware(chain, controller, step, fault, sensors_on, actuator_on)
            f_dist, tau_dist = disturbance(t, yl[0], yl[1], yl[2])
            if not isfinite(u_tilde + f_dist + tau_dist):
                raise_non_finite(t, u=u, xi_a=xi, u_tilde=u_tilde, F_dist=f_dist, tau_dist=tau_dist)
            row = [t, *yl, *zl, *el, r, u, xi, u_tilde, f_dist, tau_dist, *read_signals(k, t)]
            if chain is not None:
                row.extend(hw_part)
            if k < n_steps:
                applied = (u_tilde, f_dist, tau_dist)
                set_inputs(applied if all_inputs else [applied[i] for i in input_order])
            for on_step in on_steps:
                on_step(k, row)
            position.rows_done = k + 1
            if k == n_steps:
                break
            position.stage = "simulation"
            do_step(t, h)
            y = read()


@dataclass
class _LoopPosition:
    """Where the loop stands: the time, the rows recorded and the stage it reports if it stops."""

    t: float
    rows_done: int = 0
    #: ``"initialisation"`` before the first plant step, ``"simulation"`` from it on
    stage: str = "initialisation"


@dataclass(frozen=True)
class _LoopSignals:
    """The blocks' values of one run, made before the plant starts."""

    times: np.ndarray  # (n_steps + 1,) communication points t_k = t0 + k h
    z_ref: np.ndarray  # (n_steps + 1, 4) reference trajectory
    r_values: np.ndarray  # (n_steps + 1,) reference input
    disturbance: DisturbanceGenerator
    fault: ActuatorFaultEvaluator


@dataclass(frozen=True)
class _LoopStart:
    """The plant's outputs at t0, what the controller measured there and the hardware chain."""

    y: np.ndarray
    y_meas: np.ndarray
    chain: HardwareChain | None
    outputs_are_arrays: bool


@dataclass(frozen=True)
class _HardwareStep:
    """One step's values for the hardware chain: k, t_k, r, the measured outputs, z_ref and the true error."""

    k: int
    t: float
    r: float
    y_meas: np.ndarray
    zl: list[float]
    el: list[float]


class _SignalReader:
    """The controller's signals at each row, as the controller columns' values.

    Each controller column takes the signal of that name, or NaN (slot n_signals of
    signals + [nan]); when the signals already are the controller columns in order
    (the proposed controller) they are used as they come.
    """

    def __init__(self, controller: Controller, columns: Sequence[str]) -> None:
        self.controller = controller
        self.names = tuple(controller.signal_names)
        n_signals = len(self.names)
        gather = [self.names.index(n) if n in self.names else n_signals for n in columns]
        self.in_place = gather == list(range(n_signals))
        self.take = operator.itemgetter(*gather)

    def __call__(self, k: int, t: float) -> list[float]:
        controller, names = self.controller, self.names
        try:
            signals = controller.signals()
        except Exception as exc:
            raise ControllerError.raised(controller, "signals", k, t, exc) from exc
        try:
            values = signals.tolist() if isinstance(signals, np.ndarray) else list(signals)
        except TypeError as exc:
            raise ControllerError.returned(
                controller, "signals", k, t, signals, f"a sequence of {len(names)} numbers {list(names)}"
            ) from exc
        if len(values) != len(names):
            raise ControllerError.returned(
                controller, "signals", k, t, values, f"{len(names)} values, one per signal_names {list(names)}"
            )
        return values if self.in_place else list(self.take([*values, math.nan]))


def _command(controller: Controller, k: int, t: float, e: np.ndarray, r: float) -> float:
    """The controller's u_k as a float; what it raises or returns wrongly as a ControllerError."""
    try:
        u_out = controller.step(t, e, r)
    except Exception as exc:
        raise ControllerError.raised(controller, "step", k, t, exc) from exc
    try:
        return float(u_out)
    except (TypeError, ValueError) as exc:
        raise ControllerError.returned(
            controller, "step", k, t, u_out, "one number u (N): a float or a size-1 array"
        ) from exc


def _through_hardware(
    chain: HardwareChain,
    controller: Controller,
    step: _HardwareStep,
    fault: Callable[[int, list[float], float], float],
    sensors_on: bool,
    actuator_on: bool,
) -> tuple[float, float, float, list[float]]:
    """One step through the hardware chain: (u, xi_a, u_tilde, the hardware columns' values).

    The controller gets the measured error; the fault sees the true error ``step.el`` and
    the command reaching the actuator; the actuator's limits act last.
    """
    k, t, r, y_meas, zl, el = step.k, step.t, step.r, step.y_meas, step.zl, step.el
    hw_part: list[float] = []
    if sensors_on:
        ml = y_meas.tolist()
        hw_part.extend(ml)
        e_meas = np.array([ml[0] - zl[0], ml[1] - zl[1], ml[2] - zl[2], ml[3] - zl[3]])
    else:
        e_meas = np.array(el)
    u = _command(controller, k, t, e_meas, r)
    if not actuator_on:
        xi = fault(k, el, u)
        return u, xi, u + xi, hw_part
    u_delayed = chain.delayed_command(u)
    xi = fault(k, el, u_delayed)
    demand = u_delayed + xi
    hw_part.extend((u_delayed, demand))
    if not math.isfinite(demand):  # the master names it; the limits would hide a NaN
        return u, xi, demand, hw_part
    return u, xi, chain.limit(demand), hw_part
