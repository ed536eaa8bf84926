"""``[controller] method = "fmu"``: a controller FMU (ours exported, or a vendor's) in the cosim loop.

Scenario keys (the mapping has the plant mapping's form, README "A vendor's plant FMU")::

    [controller]
    method = "fmu"
    fmu = "Controller.fmu"          # FMI 2.0 Co-Simulation, stepped at the scenario's h
    mapping = "ctrl_mapping.toml"   # optional; or an inline table

    # ctrl_mapping.toml
    [inputs]     # the plant's outputs (SI) the FMU reads: d, theta, d_dot, theta_dot
    d = { variable = "x_mm", scale = 0.001 }     # SI = scale * fmu_value + offset
    [outputs]    # u (N) required; every other key is recorded as a controller signal
    u = "F_cmd"
    [parameters] # set before initialisation, in the FMU's own names and units

Without a mapping: the four inputs and ``u`` by their own names, identity conversion,
and every other Real output of the FMU recorded as a signal under its name. Names are
checked as the plant's are (:func:`cosim.fmi.resolve_mapping`): a name that does
not exist gets the closest matches, a wrong causality or type is refused.

The master hands a controller the error e_k = y_k - z_r(t_k); a controller FMU reads
the plant outputs y_k (it carries its own reference, as an exported one does), so
:class:`FmuController` adds back the z_r(t_k) of the master's own reference model.
Per step: set y_k, read u_k and the signals (the FMU's direct feedthrough), then
``fmi2DoStep(t_k, h)``. :func:`cosim.run.assemble.fmu_controller` makes one from a scenario.

The compiled loop calls the FMU's fmi2SetReal, fmi2GetReal and fmi2DoStep by address
(:meth:`FmuController.native_step`: ``csrc/controller_step.c``, the same arithmetic in
the same order), so a controller FMU in the loop gives the Python loop's rows to 1e-12.
"""

from __future__ import annotations

import ctypes
import os
import weakref
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import MappingError, ScenarioError, SimulationError
from cosim.fmi.compiled_step import FmuControllerRecord, fmu_controller_step_address
from cosim.fmi.mapping import SignalMap, resolve_mapping

CONTROLLER_INPUT_SIGNALS = ("d", "theta", "d_dot", "theta_dot")


@dataclass(frozen=True)
class ControllerMapping:
    """A controller FMU's mapping: its inputs (the plant's outputs it reads), its outputs
    (``u`` and the signals it records), and the parameters set before initialisation
    (with where each was written, for messages)."""

    inputs: Mapping[str, SignalMap]
    outputs: Mapping[str, SignalMap]
    parameters: Mapping[str, Any] = field(default_factory=dict)
    parameter_sources: Mapping[str, str] = field(default_factory=dict)


def _mapping(table: Any, *, source: str, outputs_available: list[str]) -> ControllerMapping:
    def signal(value: Any, where: str) -> SignalMap:  # the plant mapping's one parser of a signal
        return SignalMap.parse(value, where=where, source=source)

    if table is None:
        inputs = {n: SignalMap(n) for n in CONTROLLER_INPUT_SIGNALS}
        outputs = {"u": SignalMap("u"), **{n: SignalMap(n) for n in outputs_available if n != "u"}}
        return ControllerMapping(inputs=inputs, outputs=outputs)
    if isinstance(table, (str, Path)):
        import tomllib

        path = Path(table)
        try:
            table = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise MappingError(f"{path}: cannot read the controller mapping: {exc}") from exc
        source = str(path)
    unknown = sorted(set(table) - {"inputs", "outputs", "parameters"})
    if unknown:
        raise MappingError(f"{source}: unknown key(s) {unknown}; expected inputs, outputs, parameters")
    raw_in, raw_out = dict(table.get("inputs", {})), dict(table.get("outputs", {}))
    bad = sorted(set(raw_in) - set(CONTROLLER_INPUT_SIGNALS))
    missing = [n for n in CONTROLLER_INPUT_SIGNALS if n not in raw_in]
    if bad or missing:
        raise MappingError(
            f"{source}: [inputs] must map exactly {list(CONTROLLER_INPUT_SIGNALS)} "
            f"(unknown: {bad or 'none'}, missing: {missing or 'none'})"
        )
    if "u" not in raw_out:
        raise MappingError(f"{source}: [outputs] must map 'u' (the control force, N)")
    inputs = {k: signal(raw_in[k], f"inputs.{k}") for k in CONTROLLER_INPUT_SIGNALS}
    outputs = {k: signal(v, f"outputs.{k}") for k, v in raw_out.items()}
    parameters = dict(table.get("parameters", {}))
    return ControllerMapping(
        inputs=inputs,
        outputs=outputs,
        parameters=parameters,
        parameter_sources={name: f"{source}: [parameters].{name}" for name in parameters},
    )


class FmuController:
    """A Co-Simulation controller FMU behind the :class:`controller.base.Controller` protocol.

    Parameters
    ----------
    fmu : path-like
        FMI 2.0 Co-Simulation FMU.
    mapping : None, str or mapping
        See the module docstring.
    z_ref : numpy.ndarray, shape (n_steps + 1, 4)
        The master's reference trajectory on the grid ``t0 + k h``.
    t0, h : float, keyword-only
        Grid of the run (s).
    source : str, keyword-only
        Where the settings came from, for messages.
    """

    def __init__(
        self,
        fmu: str | os.PathLike[str],
        mapping: str | Path | Mapping[str, Any] | None,
        z_ref: np.ndarray,
        *,
        t0: float,
        h: float,
        source: str,
    ) -> None:
        from fmpy import extract, read_model_description

        self.fmu = Path(fmu)
        if not self.fmu.is_file():
            raise ScenarioError(f"{source}: [controller].fmu = {str(fmu)!r}: no such file")
        md = read_model_description(str(self.fmu))
        if md.coSimulation is None or md.fmiVersion != "2.0":
            raise ScenarioError(
                f"{source}: [controller].fmu = {str(fmu)!r}: expected an FMI 2.0 Co-Simulation FMU, "
                f"got FMI {md.fmiVersion}{'' if md.coSimulation else ' without Co-Simulation'}"
            )
        real_outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.mapping = _mapping(mapping, source=f"{source}: [controller].mapping", outputs_available=real_outputs)
        self.resolved = resolve_mapping(md, self.mapping, fmu_name=self.fmu.name)
        self._md = md
        self._unzip = extract(str(self.fmu))
        weakref.finalize(self, _cleanup, self._unzip, self.__dict__)
        self.name = f"fmu:{self.fmu.name}"
        self.signal_names = tuple(k for k in self.mapping.outputs if k != "u")
        self._u_index = list(self.mapping.outputs).index("u")
        self._z_ref = z_ref.tolist()
        self._z_ref_array = np.ascontiguousarray(z_ref, dtype=np.float64)  # what the compiled step reads
        self._native: tuple[Any, ...] | None = None
        self.t0, self.h = float(t0), float(h)
        self._slave: Any = None
        self._signals: list[float] = [0.0] * len(self.signal_names)

    def reset(self, e0: np.ndarray, t0: float = 0.0) -> None:
        from fmpy.fmi2 import FMU2Slave

        self._free()
        slave = FMU2Slave(
            guid=self._md.guid,
            unzipDirectory=self._unzip,
            modelIdentifier=self._md.coSimulation.modelIdentifier,
            instanceName="controller",
        )
        slave.instantiate()
        slave.setupExperiment(startTime=float(t0))
        for variable, value in self.resolved.parameters:
            if variable.type == "Boolean":
                slave.setBoolean([variable.valueReference], [bool(value)])
            elif variable.type == "Integer":
                slave.setInteger([variable.valueReference], [int(value)])
            else:
                slave.setReal([variable.valueReference], [float(value)])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        self._slave = slave
        self._in_vrs = list(self.resolved.input_vrs)
        self._out_vrs = list(self.resolved.output_vrs)
        self._in_scale, self._in_offset = self.resolved.input_scale.tolist(), self.resolved.input_offset.tolist()
        self._out_scale, self._out_offset = self.resolved.output_scale.tolist(), self.resolved.output_offset.tolist()

    def step(self, t: float, e: np.ndarray, r: float = 0.0) -> float:
        k = round((t - self.t0) / self.h)
        z = self._z_ref[k]
        el = e.tolist() if isinstance(e, np.ndarray) else list(e)
        y = [el[i] + z[i] for i in range(4)]
        values = [(y[i] - self._in_offset[i]) / self._in_scale[i] for i in range(4)]
        try:
            self._slave.setReal(self._in_vrs, values)
            raw = self._slave.getReal(self._out_vrs)
            self._slave.doStep(currentCommunicationPoint=t, communicationStepSize=self.h)
        except Exception as exc:  # fmpy raises on a non-OK status
            raise SimulationError(f"controller FMU {self.fmu.name} failed at t = {t!r} s: {exc}") from exc
        out = [self._out_scale[i] * raw[i] + self._out_offset[i] for i in range(len(raw))]
        u = out[self._u_index]
        self._signals = [v for i, v in enumerate(out) if i != self._u_index]
        return u

    def signals(self) -> list[float]:
        return list(self._signals)

    def native_step(self) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """The step a compiled loop calls: ``(address, par, state, sig)`` as
        :class:`controller.native.NativeStep` has them (call after :meth:`reset`).

        ``par`` holds the ``cosim_fmu_controller`` record (the instance, the addresses of
        fmi2SetReal, fmi2GetReal and fmi2DoStep, the value references, the conversions,
        the reference trajectory), ``state`` is ``[k, status, call]``: the next row, and
        the status and call of a failed FMU call (0: none; :meth:`native_failure`).
        """
        slave = self._slave
        if slave is None:
            raise RuntimeError(f"{self.name}: native_step() before reset(): no FMU instance")
        # fmpy's ctypes functions of the FMU's binary: fmpy has no public name for them
        functions = slave._functions  # noqa: SLF001
        arrays: dict[str, np.ndarray] = {
            "input_vrs": np.array(self._in_vrs, dtype=np.uint32),
            "output_vrs": np.array(self._out_vrs, dtype=np.uint32),
            "input_scale": np.array(self._in_scale, dtype=np.float64),
            "input_offset": np.array(self._in_offset, dtype=np.float64),
            "output_scale": np.array(self._out_scale, dtype=np.float64),
            "output_offset": np.array(self._out_offset, dtype=np.float64),
            "inputs": np.zeros(4),
            "outputs": np.zeros(len(self._out_vrs)),
        }
        # the record lives inside a float64 array: the loop hands it over as the step's par
        par = np.zeros(-(-ctypes.sizeof(FmuControllerRecord) // 8))
        record = FmuControllerRecord.from_address(par.ctypes.data)
        record.instance = _address(slave.component)
        record.set_real = _address(functions["fmi2SetReal"])
        record.get_real = _address(functions["fmi2GetReal"])
        record.do_step = _address(functions["fmi2DoStep"])
        for name, array in arrays.items():
            setattr(record, name, array.ctypes.data)
        record.z_ref = self._z_ref_array.ctypes.data
        record.t0, record.h = self.t0, self.h
        record.n_outputs, record.u_index = len(self._out_vrs), self._u_index
        state = np.zeros(3)
        sig = np.zeros(max(1, len(self.signal_names)))
        self._native = (arrays, par, state, sig)  # kept alive: the loop's C reads them by address
        return fmu_controller_step_address(), par, state, sig

    def native_failure(self) -> SimulationError | None:
        """The error of an FMU call that failed inside the compiled loop, or None."""
        if self._native is None:
            return None
        state = self._native[2]
        status, call = int(state[1]), int(state[2])
        if status == 0:
            return None
        t = self.t0 + int(state[0]) * self.h
        function = {1: "fmi2SetReal", 2: "fmi2GetReal", 3: "fmi2DoStep"}.get(call, "an FMI call")
        return SimulationError(
            f"controller FMU {self.fmu.name} failed at t = {t!r} s: {function} returned status {status}"
        )

    def report(self) -> dict:
        return {
            "fmu": str(self.fmu),
            "model_name": self._md.modelName,
            "guid": self._md.guid,
            "inputs": {k: vars(s) for k, s in self.mapping.inputs.items()},
            "outputs": {k: vars(s) for k, s in self.mapping.outputs.items()},
        }

    def _free(self) -> None:
        _free_slave(self.__dict__)


def _address(obj: Any) -> int:
    return ctypes.cast(obj, ctypes.c_void_p).value or 0


def _free_slave(state: dict) -> None:
    slave = state.get("_slave")
    if slave is not None:
        state["_slave"] = None
        try:
            slave.terminate()
        except Exception:  # freeing must go on
            pass
        try:
            slave.freeInstance()
        except Exception:
            pass


def _cleanup(unzip: str, state: dict) -> None:
    import shutil

    _free_slave(state)
    shutil.rmtree(unzip, ignore_errors=True)
