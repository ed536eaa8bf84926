"""The controller FMU's Python model (pythonfmu 0.7 ``Fmi2Slave``), copied into the FMU.

This file runs on the *target* machine, inside whatever FMI 2.0 importer loads the
FMU; it imports only the standard library, numpy/scipy (through the staged
``controller`` package and ``cosim/loop/blocks.py`` in the FMU's resources) and the copy
of pythonfmu that the builder embeds. It never designs anything: the gains come
designed from ``resources/controller_form.json`` (written by
:func:`cosim.export.controller_fmu.export_controller_fmu`).

Timing (same convention as the cosim master, README "timeseries.csv")
--------------------------------------------------------------------
Communication points ``t_k = t0 + k h`` with the scenario's fixed ``h``. At t_k the
importer sets the plant outputs y_k (d, theta, d_dot, theta_dot; SI). Then

* the outputs (u and the controller's signals) are the law evaluated at t_k with
  y_k and the states at t_k: u_k, a direct feedthrough of the inputs; reading them
  before ``fmi2DoStep`` gives u_k without advancing anything;
* ``fmi2DoStep(t_k, h)`` commits u_k (resetting the controller with
  e_0 = y_0 - z_r(t0) at k = 0) and advances the states to t_(k+1); the outputs
  stay u_k (held over [t_k, t_k + h)) until new inputs are set.

Any other communication step than h (beyond a relative 1e-9, the rounding of
masters that count time in nanoseconds), or a current time off the grid, is refused:
``fmi2DoStep`` does not step, logs a line with status fmi2Error saying why, and
returns a non-OK status. pythonfmu 0.7 maps a ``False`` return of ``do_step`` to
fmi2Discard and a raised exception to fmi2Fatal (instance unusable); the refusal
uses ``False`` so that the importer may stop cleanly or retry with the right step.

A non-finite value never passes with fmi2OK: ``fmi2SetReal`` refuses a NaN or infinite
input, and an output the law makes non-finite (from finite but huge inputs, 1e308) is
refused by ``fmi2GetReal`` before it is returned and by ``fmi2DoStep``; each logs a line
of status fmi2Error saying which value and when. pythonfmu 0.7 reports the refusal of a
get or set call as fmi2Fatal (its only status for an exception there); ``fmi2DoStep``
returns fmi2Discard.
"""

from __future__ import annotations

import copy
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

if TYPE_CHECKING:  # nothing of these is copied into the FMU
    from xml.etree.ElementTree import Element

    from controller.base import Controller

FORM_FILE = "controller_form.json"
INPUT_NAMES = ("d", "theta", "d_dot", "theta_dot")


def _load_form(resources: str | None) -> dict:
    if resources is None:
        raise RuntimeError("the controller FMU needs its resources folder (controller_form.json)")
    return json.loads((Path(resources) / FORM_FILE).read_text(encoding="utf-8"))


def _state_copy(ctrl: Controller) -> Controller:
    """A copy of ``ctrl`` that can step without touching ``ctrl``: its mutable arrays and
    containers copied, read-only arrays (the packed gains) shared. Much cheaper per step
    than ``copy.deepcopy``."""
    trial = copy.copy(ctrl)
    for name, value in vars(ctrl).items():
        if isinstance(value, np.ndarray):
            if value.flags.writeable:
                setattr(trial, name, value.copy())
        elif isinstance(value, (list, dict, set)):
            setattr(trial, name, copy.deepcopy(value))
    return trial


class CartPendulumController(Fmi2Slave):
    """Tracking controller of the cart-pendulum (Chen et al. 2025), exported by cosim."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        form = _load_form(self.resources)
        self.form = form
        # The staged packages (controller/, cosim/loop/blocks.py) live in the resources.
        resources = str(Path(self.resources))
        if resources not in sys.path:
            sys.path.insert(0, resources)
        from controller import make_controller
        from controller.baselines import StateFeedbackController
        from controller.build_cache import add_prebuilt_dir
        from cosim.loop.blocks import ReferenceModel, Sinusoid, SinusoidSum

        # the exporting machine's build of the controller's C core, used where its key fits
        add_prebuilt_dir(Path(self.resources) / "kernels")

        # Instance attributes (not class attributes, which pythonfmu would prefer):
        # the model description's description/author/version come from the form.
        self.author = "cartpendulum-cosim"
        self.version = form["version"]
        self.description = form["description"]
        self.default_experiment = DefaultExperiment(
            start_time=form["t0"], stop_time=form["t_stop"], step_size=form["h"]
        )
        self.t0 = float(form["t0"])
        self.h = float(form["h"])
        self._n_planned = int(form["n_steps"])
        A, B = form["A"], form["B"]
        self._make: Callable[[], Controller]
        if form["build"] == "state-feedback":
            self._make = lambda: StateFeedbackController(A=A, B=B, H=form["H"], h=self.h, name=form["method"])
        else:
            self._make = lambda: make_controller(
                form["method"], A=A, B=[[b] for b in B], h=self.h, options=form["options"]
            )
        signal = SinusoidSum(
            terms=tuple(Sinusoid(**t) for t in form["reference"]["terms"]), offset=form["reference"]["offset"]
        )
        self._reference = ReferenceModel(A, B, signal)
        self._z_ref: list[list[float]] | None = None
        self._r: list[float] | None = None
        self._controller = self._make()
        self.signal_names = tuple(self._controller.signal_names)

        self._y = [0.0, 0.0, 0.0, 0.0]
        self._k = 0
        self._dirty = True
        self._trial: tuple[int, Controller] | None = None  # (k, controller advanced past k) from a read before doStep
        self._outputs = {"u": 0.0, **{n: 0.0 for n in self.signal_names}}
        for i, name in enumerate(INPUT_NAMES):
            self.register_variable(
                Real(
                    name,
                    causality=Fmi2Causality.input,
                    start=0.0,
                    getter=lambda i=i: self._y[i],
                    setter=lambda v, i=i: self._set_input(i, v),
                ),
                nested=False,
            )
        for name in ("u", *self.signal_names):
            self.register_variable(
                Real(name, causality=Fmi2Causality.output, getter=lambda name=name: self._output(name)), nested=False
            )
        self.register_variable(
            Real(
                "h",
                causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed,
                start=self.h,
                getter=lambda: self.h,
                setter=self._set_h,
            ),
            nested=False,
        )

    # ------------------------------------------------------------------ helpers
    def _set_h(self, value: float) -> None:
        if float(value) != self.h:
            self.log(
                f"parameter h = {value!r} s refused: this controller was designed for h = {self.h!r} s; "
                "export it again for another step",
                Fmi2Status.error,
            )
            raise ValueError(f"h = {value!r}: expected {self.h!r}")

    def _set_input(self, i: int, value: float) -> None:
        value = float(value)
        if not math.isfinite(value):
            # refused at fmi2SetReal: the law is never evaluated on it, no output comes of it
            self.log(
                f"input {INPUT_NAMES[i]} = {value!r} refused at t_{self._k}: the controller needs finite plant outputs",
                Fmi2Status.error,
            )
            raise ValueError(f"input {INPUT_NAMES[i]} = {value!r}: expected a finite number")
        # Any input set (even to the same value) means a new communication point.
        self._y[i] = value
        self._dirty = True

    def _reference_rows(self, k: int) -> tuple[list[float], float]:
        if self._z_ref is None or k >= len(self._z_ref):
            # z_r on the grid exactly as the cosim master computes it (one trajectory from t0);
            # past the planned stop, recompute further from t0 (same rows, longer).
            n = self._n_planned if self._z_ref is None else 2 * (len(self._z_ref) - 1)
            n = max(n, k + 1, 64)
            self._z_ref = self._reference.trajectory(t0=self.t0, h=self.h, n_steps=n).tolist()
            times = [self.t0 + j * self.h for j in range(n + 1)]
            self._r = self._reference.signal.values(np.asarray(times)).tolist()
        assert self._r is not None  # set with self._z_ref
        return self._z_ref[k], self._r[k]

    def _advance(self, ctrl: Controller, k: int) -> tuple[float, list[float]]:
        z, r = self._reference_rows(k)
        y = self._y
        e = np.array([y[0] - z[0], y[1] - z[1], y[2] - z[2], y[3] - z[3]])
        t = self.t0 + k * self.h
        if k == 0:
            ctrl.reset(e, self.t0)
        u = float(ctrl.step(t, e, r))
        signals = [float(v) for v in ctrl.signals()]
        return u, signals

    def _store(self, u: float, signals: Sequence[float]) -> None:
        self._outputs["u"] = u
        for name, value in zip(self.signal_names, signals, strict=True):
            self._outputs[name] = value

    def _output(self, name: str) -> float:
        if self._dirty:
            # Direct feedthrough: the law at t_k with the inputs just set, on a copy, so
            # that reading does not advance the controller (doStep reuses the copy).
            trial = _state_copy(self._controller)
            u, signals = self._advance(trial, self._k)
            self._refuse_non_finite(u, signals)  # before it is stored: nothing non-finite is ever read
            self._store(u, signals)
            self._trial = (self._k, trial)
            self._dirty = False
        return self._outputs[name]

    def _refuse_non_finite(self, u: float, signals: Sequence[float]) -> None:
        """A non-finite output (finite but huge inputs, 1e308, overflow the law) is never
        returned with fmi2OK: fmi2GetReal logs why and fails, and so does the next doStep."""
        bad = [(n, v) for n, v in zip(("u", *self.signal_names), (u, *signals), strict=True) if not math.isfinite(v)]
        if bad:
            t = self.t0 + self._k * self.h
            names = ", ".join(f"{n} = {v!r}" for n, v in bad[:4])
            self.log(
                f"non-finite output at t = {t!r} s: {names} (inputs d, theta, d_dot, theta_dot = {self._y!r}); "
                "not returned",
                Fmi2Status.error,
            )
            raise ValueError(f"non-finite controller output at t = {t!r} s: {names}")

    # ------------------------------------------------------------------ FMI
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """pythonfmu's model description plus ModelStructure/InitialUnknowns (required
        for outputs computed at initialisation). No ``dependencies`` attribute: every
        output depends on every input (direct feedthrough)."""
        from xml.etree.ElementTree import SubElement

        root = super().to_xml(model_options or {})
        structure = root.find("ModelStructure")
        initial = SubElement(structure, "InitialUnknowns")
        for i, var in enumerate(self.vars.values()):
            if var.causality == Fmi2Causality.output:
                SubElement(initial, "Unknown", attrib={"index": str(i + 1)})
        return root

    def exit_initialization_mode(self) -> None:
        self._dirty = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        # Masters that keep time in integer nanoseconds (libcosim) hand over h to ~1e-16 s:
        # a step within 1e-9 h of h is h; anything else is refused.
        if not math.isclose(step_size, self.h, rel_tol=1e-9, abs_tol=0.0):
            self.log(
                f"doStep refused at t = {current_time!r} s: communication step {step_size!r} s, but this "
                f"controller was designed and discretised for the fixed step h = {self.h!r} s "
                "(export it again for another step)",
                Fmi2Status.error,
            )
            return False
        k = self._k
        expected = self.t0 + k * self.h
        if not math.isclose(current_time, expected, rel_tol=0.0, abs_tol=1e-9 * max(1.0, abs(expected))):
            self.log(
                f"doStep refused: current time {current_time!r} s, expected t_{k} = {expected!r} s "
                f"(t0 = {self.t0!r} s, h = {self.h!r} s): the controller steps once per communication "
                "point, in order",
                Fmi2Status.error,
            )
            return False
        if not self._dirty and self._trial is not None and self._trial[0] == k:
            self._controller = self._trial[1]  # the read already advanced a copy past t_k
        else:
            self._store(*self._advance(self._controller, k))
        bad = {n: v for n, v in self._outputs.items() if not math.isfinite(v)}
        if bad:
            self.log(f"non-finite output at t = {current_time!r} s: {bad!r}; doStep refused", Fmi2Status.error)
            self._dirty = True  # a read now evaluates again, and refuses, rather than return these
            return False
        self._trial = None
        self._dirty = False
        self._k = k + 1
        return True
