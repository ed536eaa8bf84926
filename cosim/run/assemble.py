"""Step 1 of a run: the parts, built from the :class:`~cosim.scenario.Scenario` alone.

The plant FMU and its mapping, the controller's design model (A, B), the controller,
the signal blocks (reference, disturbance, actuator fault) and the master around
them; :func:`assemble` builds them all into a :class:`RunParts`, which keeps what was
made when a later part fails. :func:`cosim.run.scenario_run.run_scenario` runs them
(``Master.run``) and :func:`cosim.run.files.write_result_folder` writes the folder.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from controller import make_controller
from controller.design import linear_model
from cosim.errors import ScenarioError
from cosim.fmi import FmuPlant, PlantMapping, describe_fmu, linearize_fmu, resolve_mapping
from cosim.fmi.fmu_controller import FmuController
from cosim.loop.blocks import ActuatorFault, Disturbance, ReferenceModel, SinusoidSum
from cosim.loop.master import Master
from cosim.plant_fmu.build import default_fmu_path
from cosim.run.plausibility import check_plausibility, initial_operating_point
from cosim.scenario import Scenario

if TYPE_CHECKING:
    from controller.base import Controller
    from cosim.plant import Plant


def _source(scenario: Scenario) -> str:
    return scenario.info.file or "scenario"


# --------------------------------------------------------------------------- the parts


def reference_signal(scenario: Scenario) -> SinusoidSum:
    """The reference input r(t) of a scenario."""
    return SinusoidSum(terms=scenario.reference.terms, offset=scenario.reference.offset)


def disturbance_block(scenario: Scenario) -> Disturbance:
    """The disturbance block of a scenario."""
    d = scenario.disturbance
    if d.type == "none":
        return Disturbance(friction=d.friction, friction_velocity=d.friction_velocity)
    assert d.mass_matrix is not None  # the loader requires it for an active disturbance
    return Disturbance(
        kind=d.type,
        mass_matrix=d.mass_matrix,
        amplitudes=d.amplitudes,
        coefficients=d.coefficients,
        random_gain=d.random_gain,
        seed=d.seed,
        friction=d.friction,
        friction_velocity=d.friction_velocity,
    )


def fault_block(scenario: Scenario) -> ActuatorFault:
    """The actuator-fault block of a scenario."""
    f = scenario.actuator_fault
    return ActuatorFault(effectiveness=f.effectiveness, bias=f.bias, error_gains=f.error_gains, sinusoids=f.sinusoids)


def fmu_path(scenario: Scenario) -> Path:
    """The plant FMU: the scenario's, or our own built on demand."""
    if scenario.plant.fmu:
        path = Path(scenario.plant.fmu)
        if not path.is_file():
            raise ScenarioError(f"{_source(scenario)}: [plant].fmu = {str(path)!r}: no such file")
        return path
    return Path(default_fmu_path(scenario.plant.fmi))


def plant_mapping(scenario: Scenario) -> PlantMapping:
    """The :class:`cosim.fmi.PlantMapping` of a scenario, its parameters and initial state included.

    ``[plant.parameters]`` and ``[plant.initial_state]`` (as start values of the mapped
    state outputs, in FMU units) join the mapping's ``[parameters]``; one variable set
    in two places is refused (:meth:`cosim.scenario.PlantSettings.start_values`). Each
    keeps where it was written, which the resolution errors quote.
    """
    base = scenario.plant.mapping if scenario.plant.mapping is not None else PlantMapping.default()
    extra = scenario.plant.start_values()
    if not extra:
        return base
    sources = {name: f"{_source(scenario)}: {where}" for name, where in scenario.plant.start_value_sources().items()}
    return dataclasses.replace(
        base,
        parameters={**dict(base.parameters), **extra},
        parameter_sources={**dict(base.parameter_sources), **sources},
    )


def design_model(
    scenario: Scenario, *, fmu: Path | None = None, mapping: PlantMapping | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The controller's design model (A, B) from parameters, matrices or the FMU itself."""
    design = scenario.design
    A: Any
    B: Any
    if design.source == "parameters":
        assert design.parameters is not None  # the loader fills them in for this source
        A, B = linear_model(**design.parameters)
    elif design.source == "matrices":
        A, B = design.A, design.B
    else:
        if fmu is None:
            raise ScenarioError(f'{_source(scenario)}: [design].source = "linearize" needs a plant FMU')
        A, B = linearize_fmu(fmu, mapping, operating_point=list(design.operating_point), input_point=design.input_point)
    return np.asarray(A, dtype=float).reshape(4, 4), np.asarray(B, dtype=float).reshape(4)


def build_controller(scenario: Scenario, A: np.ndarray, B: np.ndarray) -> Controller:
    """The scenario's controller from its ``[controller]`` table (checked on load)."""
    if scenario.controller.method == "fmu":  # a controller FMU in the loop (cosim.fmi.fmu_controller)
        return fmu_controller(scenario, A, B)
    try:
        return make_controller(
            scenario.controller.method,
            A=A,
            B=B.reshape(4, 1),
            h=scenario.simulation.step,
            options=dict(scenario.controller.options),
        )
    except ValueError as exc:  # ControllerConfigError, DesignError: the user's [controller] table
        raise ScenarioError(f"{_source(scenario)}: [controller]: {exc}") from exc


#: The keys of ``[controller]`` with ``method = "fmu"``.
FMU_CONTROLLER_KEYS = ("method", "fmu", "mapping")


def fmu_controller(scenario: Scenario, A: np.ndarray, B: np.ndarray) -> FmuController:
    """The ``method = "fmu"`` controller of a scenario: a controller FMU in the loop
    (:mod:`cosim.fmi.fmu_controller`), given the master's reference trajectory."""
    options = dict(scenario.controller.options)
    src = _source(scenario)
    unknown = sorted(set(options) - set(FMU_CONTROLLER_KEYS))
    if unknown:
        raise ScenarioError(f'{src}: [controller] method = "fmu": unknown key(s) {unknown}; expected fmu, mapping')
    if not isinstance(options.get("fmu"), str):
        raise ScenarioError(
            f"{src}: [controller].fmu: expected the path of a controller FMU (a string), got {options.get('fmu')!r}"
        )
    fmu = Path(options["fmu"])  # made absolute by the scenario loader
    sim = scenario.simulation
    z_ref = ReferenceModel(A, B, reference_signal(scenario)).trajectory(t0=sim.start, h=sim.step, n_steps=sim.n_steps)
    return FmuController(fmu, options.get("mapping"), z_ref, t0=sim.start, h=sim.step, source=src)


def build_master(scenario: Scenario, plant: Plant, controller: Controller, A: np.ndarray, B: np.ndarray) -> Master:
    """The scenario's master loop around a plant and a controller (reference, disturbance, fault)."""
    sim = scenario.simulation
    return Master(
        plant,
        controller,
        ReferenceModel(A, B, reference_signal(scenario)),
        t0=sim.start,
        h=sim.step,
        n_steps=sim.n_steps,
        disturbance=disturbance_block(scenario),
        fault=fault_block(scenario),
        hardware=scenario.hardware,
        coupling=sim.coupling,
    )


def plant_provenance(plant: Plant) -> dict | None:
    """What a plant says of itself (FMU name, FMI version, SHA-256, interface used); None if nothing.

    Read from the plant's ``provenance`` property; a mock plant without one gives None.
    """
    provenance = getattr(plant, "provenance", None)
    return dict(provenance) if provenance is not None else None


#: The archive warnings printed so far in this process: a sweep's worker runs many samples of one FMU.
_WARNED: set[str] = set()


def _print_archive_warnings(warnings: Sequence[str]) -> None:
    """Print each of the FMU archive's warnings (:attr:`cosim.fmi.FmuInfo.warnings`) on stderr,
    once per process; ``metadata.json`` keeps them with the FMU's provenance."""
    for warning in warnings:
        if warning not in _WARNED:
            _WARNED.add(warning)
            print(f"warning: {warning}", file=sys.stderr)


@dataclass
class RunParts:
    """What :func:`assemble` built, filled in as it goes (a failed assembly keeps the parts it made)."""

    fmu_path: Path | None = None
    mapping: Any = None
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    controller: Any = None
    plant: Any = None
    master: Master | None = None
    fmu_info: dict | None = None
    plausibility: dict | None = None


def assemble(
    scenario: Scenario,
    parts: RunParts,
    *,
    plant_factory: Callable[[Scenario], Any] | None = None,
    controller_factory: Callable[[Scenario, np.ndarray, np.ndarray], Any] | None = None,
    controller: Any = None,
    plausibility: Mapping[str, Any] | None = None,
) -> RunParts:
    """Step 1 of a run: build the parts from the scenario into ``parts`` (see
    :func:`cosim.run.scenario_run.run_scenario`;
    ``plausibility``: a record made already, used instead of checking the mapping again)."""
    if plant_factory is None:
        parts.fmu_path = fmu_path(scenario)
        parts.mapping = plant_mapping(scenario)
        parts.fmu_info = {"path": str(parts.fmu_path)}
    parts.A, parts.B = design_model(scenario, fmu=parts.fmu_path, mapping=parts.mapping)
    if controller is not None:
        parts.controller = controller
    else:
        parts.controller = (controller_factory or build_controller)(scenario, parts.A, parts.B)
    if plant_factory is None:
        assert parts.fmu_path is not None
        info, description = describe_fmu(parts.fmu_path)
        _print_archive_warnings(info.warnings)
        # the mapping's names, causalities and types first, as FmuPlant checks them: its errors
        # are the user's to fix, before the plausibility check would only note them
        resolve_mapping(description, parts.mapping, fmu_name=info.path.name)
        # before the plant exists: the linearisation's instance is freed before the plant's is
        # made from the same (shared) folder, so no two instances of a vendor FMU coexist
        if plausibility is None:
            plausibility = check_plausibility(
                parts.fmu_path,
                parts.mapping,
                parts.A,
                parts.B,
                mode=scenario.plant.plausibility,
                operating_point=initial_operating_point(scenario.plant.initial_state),
                source=_source(scenario),
                design_is_fmu=scenario.design.source == "linearize",
                step=scenario.simulation.step,
                start_time=scenario.simulation.start,
                interface=scenario.plant.interface,
            )
        parts.plausibility = dict(plausibility)
        parts.plant = FmuPlant(
            parts.fmu_path, parts.mapping, interface=scenario.plant.interface, shared_extraction=True
        )
    else:
        parts.plant = plant_factory(scenario)
    parts.fmu_info = plant_provenance(parts.plant) or parts.fmu_info
    parts.master = build_master(scenario, parts.plant, parts.controller, parts.A, parts.B)
    return parts
