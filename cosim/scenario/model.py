"""The typed scenario: one frozen dataclass per TOML table, the defaults in one place.

A :class:`Scenario` is what :func:`cosim.scenario.load_scenario` builds (once, from
a TOML file plus the ``--set``/``--unset`` overrides, validated once) and what
:func:`cosim.run.scenario_run.run_scenario` takes. It is immutable: derive variants with
:func:`dataclasses.replace`, e.g. ``replace(s, controller=ControllerSettings("lqr"))``.
It pickles (runs in other processes) and converts back to TOML
(:meth:`Scenario.to_toml`, every path absolute) and to a JSON-able dict
(:meth:`Scenario.to_dict`, recorded in metadata.json).

The dataclasses hold values that are already valid: they do not check them again
(:mod:`cosim.scenario.loader` does, with messages naming the file and key).
Their field defaults are the defaults of a scenario file; the paper's numbers among
them come from :mod:`cosim.loop.blocks` (reference, disturbance) and
:data:`controller.design.PLANT_PARAMETERS` (plant.md), where they are defined.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from controller.design import PLANT_PARAMETERS
from cosim.errors import ScenarioError
from cosim.fmi.mapping import PlantMapping, SignalMap
from cosim.loop.blocks import (
    PAPER_DISTURBANCE_AMPLITUDES,
    PAPER_DISTURBANCE_COEFFICIENTS,
    PAPER_RANDOM_GAIN,
    PAPER_REFERENCE_TERMS,
    Sinusoid,
)
from cosim.loop.hardware import Hardware
from cosim.metrics import MetricOptions
from cosim.plant import MASTER_OUTPUTS
from cosim.scenario.frozen import FrozenMap
from cosim.scenario.hardware_tables import hardware_to_dict
from cosim.scenario.requirements import Requirement
from cosim.scenario.writer import scenario_toml

#: The plant's state outputs, which ``[plant.initial_state]`` sets.
STATE_NAMES: tuple[str, ...] = MASTER_OUTPUTS
#: Physical parameters of plant.md with their defaults (``[design.parameters]``).
DEFAULT_PHYSICAL_PARAMETERS: dict[str, float] = dict(PLANT_PARAMETERS)


def _plain(value: Any) -> Any:
    """``value`` with tuples as lists and mappings as dicts (JSON and TOML friendly)."""
    if isinstance(value, Sinusoid):
        return dataclasses.asdict(value)
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


@dataclass(frozen=True)
class ScenarioInfo:
    """``[scenario]``: the name (default: the file's stem), a description; and provenance.

    ``file`` is the file the scenario was loaded from, ``overrides`` and ``unset`` the
    ``--set key=value`` and ``--unset key`` texts applied to it (recorded in
    metadata.json; :meth:`Scenario.to_toml` writes them as a comment only, the written
    tables already include them).
    """

    name: str = "scenario"
    description: str = ""
    file: str | None = None
    overrides: tuple[str, ...] = ()
    unset: tuple[str, ...] = ()


@dataclass(frozen=True)
class SimulationSettings:
    """``[simulation]``: start, stop and communication step (s); stop - start is a whole number of steps.

    ``coupling`` is the order in which the master exchanges values between the
    controller and the plant (:data:`COUPLINGS`): ``"gauss-seidel"`` (u_k, computed from
    y_k, drives the plant over [t_k, t_k + h)) or ``"jacobi"`` (libcosim's fixed-step
    algorithm: every part steps with the inputs it holds, then outputs are exchanged, so
    the plant holds u_(k-1) over [t_k, t_k + h), u_0 over the first step); see
    :mod:`cosim.loop.master`.
    """

    stop: float
    step: float
    start: float = 0.0
    coupling: str = "gauss-seidel"

    @property
    def n_steps(self) -> int:
        """Number of communication steps."""
        return round((self.stop - self.start) / self.step)


@dataclass(frozen=True)
class PlantSettings:
    """``[plant]``: which FMU, how it is driven and what is set on it before initialisation.

    Attributes
    ----------
    fmu : str or None
        Absolute path of the plant FMU; None = our CartPendulum FMU, built on demand.
    fmi : int
        FMI version (2 or 3) of our FMU when ``fmu`` is None.
    interface : str
        ``"auto"``, ``"cs"`` or ``"me"``.
    mapping : PlantMapping or None
        The signal mapping (:class:`cosim.fmi.PlantMapping`); None = our FMU's
        (:meth:`cosim.fmi.PlantMapping.default`).
    mapping_file : str or None
        The mapping file it was read from, if any (absolute; provenance only).
    parameters : FrozenMap
        FMU variable name -> value (FMU units), set before initialisation.
    initial_state : FrozenMap
        State name (:data:`STATE_NAMES`) -> value (SI). Where the mapping has an
        ``[initial_state]`` entry for that state, it sets that parameter (an FMU that
        takes its initial state from parameters such as ``phi_start``), converted with
        its :class:`~cosim.fmi.SignalMap` (``fmu = (SI - offset) / scale``); otherwise
        it sets the start value of the FMU variable the mapping's output of that state
        names, converted with that output's SignalMap: the way importers set the
        initial state of an FMU whose states are outputs with ``initial="exact"`` (our
        FMU's, the Reference FMUs').
    plausibility : str
        ``"refuse"``, ``"warn"`` or ``"off"``: what a mapping that disagrees with the
        design model or with the FMU's units does (:mod:`cosim.run.plausibility`).
    """

    fmu: str | None = None
    fmi: int = 2
    interface: Literal["auto", "cs", "me"] = "auto"
    mapping: PlantMapping | None = None
    mapping_file: str | None = None
    parameters: FrozenMap = field(default_factory=FrozenMap)
    initial_state: FrozenMap = field(default_factory=FrozenMap)
    plausibility: Literal["refuse", "warn", "off"] = "refuse"

    def output_mapping(self) -> Mapping[str, SignalMap]:
        """State name -> the :class:`cosim.fmi.SignalMap` of its output (the mapping's, or our FMU's)."""
        return (self.mapping if self.mapping is not None else PlantMapping.default()).outputs

    def start_values(self) -> dict[str, Any]:
        """FMU variables to set before initialisation: ``parameters``, plus the initial
        state, in FMU units: through the mapping's ``[initial_state]`` parameters, or as
        start values of the mapped state outputs (see :attr:`initial_state`).

        Raises
        ------
        cosim.errors.ScenarioError
            When one FMU variable would be set twice: in ``[plant.parameters]`` and by
            ``[plant.initial_state]``, or by the mapping's ``[parameters]`` and either
            of them; the message names both places (see :meth:`start_value_sources`).
        """
        return {name: value for name, (value, _) in self._start_values().items()}

    def start_value_sources(self) -> dict[str, str]:
        """FMU variable -> where the user set it (for messages), for :meth:`start_values`."""
        return {name: where for name, (_, where) in self._start_values().items()}

    def _start_values(self) -> dict[str, tuple[Any, str]]:
        mapping_parameters = dict(self.mapping.parameters) if self.mapping is not None else {}
        mapping_name = self.mapping_file or "the inline [plant].mapping"
        values: dict[str, tuple[Any, str]] = {}

        def add(variable: str, value: Any, where: str) -> None:
            earlier = values.get(variable)
            if earlier is None and variable in mapping_parameters:
                earlier = (mapping_parameters[variable], f"the mapping's [parameters].{variable} ({mapping_name})")
            if earlier is not None:
                raise ScenarioError(
                    f"FMU variable {variable!r} is set in two places: {earlier[1]} (= {earlier[0]!r}) and "
                    f"{where} (= {value!r}); set it in one place only"
                )
            values[variable] = (value, where)

        for name, value in self.parameters.items():
            add(name, value, f"[plant.parameters].{name}")
        outputs = self.output_mapping()
        by_parameter = self.mapping.initial_state if self.mapping is not None else {}
        for state, si_value in self.initial_state.items():
            if state in by_parameter:
                signal = by_parameter[state]
                what = f"FMU variable {signal.variable!r}, which the mapping's initial_state.{state} names"
            else:
                signal = outputs[state]
                what = f"the start value of {signal.variable!r}, which outputs.{state} maps"
            add(
                signal.variable,
                signal.from_si(si_value),
                f"[plant.initial_state].{state} = {si_value!r} (SI; {what}, in its units)",
            )
        return values


@dataclass(frozen=True)
class DesignSettings:
    """``[design]``: where the controller's design model (A, B) comes from.

    ``parameters`` is the physical parameters when they are used (``source =
    "parameters"``, or given explicitly for M0), else None; ``A`` (4x4) and ``B`` (4)
    are set for ``source = "matrices"`` only.
    """

    source: str = "parameters"
    parameters: FrozenMap | None = field(default_factory=lambda: FrozenMap(DEFAULT_PHYSICAL_PARAMETERS))
    A: tuple[tuple[float, ...], ...] | None = None
    B: tuple[float, ...] | None = None
    operating_point: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    input_point: float = 0.0


@dataclass(frozen=True)
class ReferenceSettings:
    """``[reference]``: r(t) = offset + sum of terms; default the paper's 0.5 sin(2t) + 0.12 cos(1.5t)."""

    offset: float = 0.0
    terms: tuple[Sinusoid, ...] = PAPER_REFERENCE_TERMS


@dataclass(frozen=True)
class DisturbanceSettings:
    """``[disturbance]``: the paper's delta_D (eq. 14), see :class:`cosim.loop.blocks.Disturbance`.

    ``mass_matrix`` (M0, 2x2) is None only when it is not needed (type "none" and no
    physical parameters to derive it from). ``friction`` (N) and ``friction_velocity``
    (m/s): the cart's unmodelled Coulomb friction, ``-friction tanh(d_dot /
    friction_velocity)`` added to F_dist (0: none), whatever the type.
    """

    type: str = "none"
    amplitudes: tuple[float, ...] = PAPER_DISTURBANCE_AMPLITUDES
    coefficients: tuple[float, ...] = PAPER_DISTURBANCE_COEFFICIENTS
    random_gain: float = PAPER_RANDOM_GAIN
    seed: int = 0
    mass_matrix: tuple[tuple[float, ...], ...] | None = None
    friction: float = 0.0
    friction_velocity: float = 1e-3


@dataclass(frozen=True)
class FaultSettings:
    """``[actuator_fault]``: see :class:`cosim.loop.blocks.ActuatorFault` (healthy by default)."""

    effectiveness: float = 1.0
    bias: float = 0.0
    error_gains: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    sinusoids: tuple[Sinusoid, ...] = ()


@dataclass(frozen=True)
class ControllerSettings:
    """``[controller]``: the method and its options as written (see :func:`controller.method_options`)."""

    method: str
    options: FrozenMap = field(default_factory=FrozenMap)

    def to_dict(self) -> dict[str, Any]:
        """The ``[controller]`` table: ``method`` plus the options."""
        return {"method": self.method, **_plain(self.options)}


@dataclass(frozen=True)
class OutputSettings:
    """``[output]``: the figures (whether, which formats, resolution, width), the HTML report,
    and the time series file: its ``format`` ("csv", "parquet", "mat"), the ``interval``
    (every n-th communication point written) and the ``variables`` (the columns written,
    ``time`` always first; None for all). The metrics always come from every row in memory."""

    figures: bool = True
    formats: tuple[str, ...] = ("png",)
    dpi: float = 110.0
    width: float = 8.0
    report: bool = True
    format: str = "csv"
    interval: int = 1
    variables: tuple[str, ...] | None = None


def _copy_tree(value: Any) -> Any:
    """A copy of nested dicts and lists (the leaves are immutable values)."""
    if type(value) is dict:
        return {k: _copy_tree(v) for k, v in value.items()}
    if type(value) is list:
        return [_copy_tree(v) for v in value]
    return value


@dataclass(frozen=True)
class Scenario:
    """A resolved scenario: every table typed, every default filled in, every path absolute."""

    simulation: SimulationSettings
    controller: ControllerSettings
    info: ScenarioInfo = field(default_factory=ScenarioInfo)
    plant: PlantSettings = field(default_factory=PlantSettings)
    design: DesignSettings = field(default_factory=DesignSettings)
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    disturbance: DisturbanceSettings = field(default_factory=DisturbanceSettings)
    actuator_fault: FaultSettings = field(default_factory=FaultSettings)
    metrics: MetricOptions = field(default_factory=MetricOptions)
    #: ``[hardware]``: :class:`cosim.loop.hardware.Hardware` (validated by
    #: :mod:`cosim.scenario.hardware_tables`); ideal by default.
    hardware: Hardware = field(default_factory=Hardware)
    output: OutputSettings = field(default_factory=OutputSettings)
    #: ``[requirements]``: named STL formulas (:mod:`cosim.scenario.requirements`); none by default.
    requirements: tuple[Requirement, ...] = ()

    @property
    def name(self) -> str:
        return self.info.name

    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain tables (JSON-able): what metadata.json records.

        ``None`` marks a value that is absent (no FMU path: our own FMU; no mapping:
        our FMU's); :func:`cosim.scenario.validate_scenario` of this dict gives the
        scenario back.

        Each call returns a new dict (the caller may change it); the tables are made
        once per (frozen) scenario, and a run asks for them three times.
        """
        tables = self.__dict__.get("_tables")
        if tables is None:
            tables = self._tables_of()
            object.__setattr__(self, "_tables", tables)
        return _copy_tree(tables)

    def _tables_of(self) -> dict[str, Any]:
        plant = self.plant
        return {
            "scenario": _plain(dataclasses.asdict(self.info)),
            "simulation": {
                "start": self.simulation.start,
                "stop": self.simulation.stop,
                "step": self.simulation.step,
                "coupling": self.simulation.coupling,
            },
            "plant": {
                "fmu": plant.fmu,
                "fmi": plant.fmi,
                "interface": plant.interface,
                "plausibility": plant.plausibility,
                "mapping": plant.mapping.to_dict() if plant.mapping is not None else None,
                "mapping_file": plant.mapping_file,
                "parameters": dict(plant.parameters),
                "initial_state": dict(plant.initial_state),
            },
            "design": _plain(dataclasses.asdict(self.design)),
            "reference": {"offset": self.reference.offset, "terms": _plain(self.reference.terms)},
            "disturbance": _plain(dataclasses.asdict(self.disturbance)),
            "actuator_fault": _plain(dataclasses.asdict(self.actuator_fault)),
            "controller": self.controller.to_dict(),
            "metrics": dataclasses.asdict(self.metrics),
            "hardware": hardware_to_dict(self.hardware),
            "output": {
                **dataclasses.asdict(self.output),
                "formats": list(self.output.formats),
                "variables": None if self.output.variables is None else list(self.output.variables),
            },
            # only when there are some: a scenario without requirements keeps the tables (and
            # the sweep sample keys, a hash of them) it had before requirements existed
            **({"requirements": {r.name: r.formula for r in self.requirements}} if self.requirements else {}),
        }

    def to_toml(self, *, header: str = "") -> str:
        """The scenario as a TOML file that loads back to the same scenario (paths absolute).

        ``header`` is written first as ``#`` comment lines. ``[scenario].file`` is left
        out: loading the text records the file it is loaded from.
        """
        tables = self.to_dict()
        for key in ("file", "overrides", "unset"):
            tables["scenario"].pop(key)
        return scenario_toml(tables, header=header)
