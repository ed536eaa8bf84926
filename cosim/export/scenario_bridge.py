"""The only calls this package makes into the scenario and run code (cosim.run, cosim.scenario).

Kept in one place so that when the scenario changes form only these few functions
change. Each takes a resolved scenario as :func:`cosim.scenario.load_scenario` returns
it (a typed :class:`cosim.scenario.Scenario`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from cosim.fmi import PlantMapping
from cosim.loop.blocks import ReferenceModel
from cosim.run import assemble
from cosim.scenario import Scenario


def design_model(
    scenario: Scenario, *, fmu: Path | None = None, mapping: PlantMapping | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the controller's design model (:func:`cosim.run.assemble.design_model`)."""
    return assemble.design_model(scenario, fmu=fmu, mapping=mapping)


def build_controller(scenario: Scenario, A: np.ndarray, B: np.ndarray) -> Any:
    """The scenario's controller object (:func:`cosim.run.assemble.build_controller`)."""
    return assemble.build_controller(scenario, A, B)


def reference_model(scenario: Scenario, A: np.ndarray, B: np.ndarray) -> ReferenceModel:
    """The scenario's reference model z_r' = A z_r + B r(t), z_r(t0) = 0, as the master builds it."""
    return ReferenceModel(A, B, assemble.reference_signal(scenario))


def reference_terms(scenario: Scenario) -> dict[str, Any]:
    """The reference input r(t) as plain data: ``{"terms": [...Sinusoid fields...], "offset": float}``."""
    signal = assemble.reference_signal(scenario)
    return {"terms": [dataclasses.asdict(t) for t in signal.terms], "offset": float(signal.offset)}


def timing(scenario: Scenario) -> tuple[float, float, float, int]:
    """``(t0, t_stop, h, n_steps)`` of the scenario's ``[simulation]``."""
    sim = scenario.simulation
    return float(sim.start), float(sim.stop), float(sim.step), int(sim.n_steps)


def coupling(scenario: Scenario) -> str:
    """The scenario's ``[simulation] coupling``."""
    return str(scenario.simulation.coupling)


def controller_table(scenario: Scenario) -> tuple[str, dict[str, Any]]:
    """``(method, options)`` of the scenario's ``[controller]`` table."""
    return scenario.controller.method, dict(scenario.controller.options)


def scenario_name(scenario: Scenario) -> str:
    """The scenario's name."""
    return str(scenario.name)


def source(scenario: Scenario) -> str:
    """The scenario's file (or "scenario") for error messages."""
    return str(scenario.info.file or "scenario")


def plant_fmu_and_mapping(scenario: Scenario) -> tuple[Path, PlantMapping]:
    """``(fmu_path, PlantMapping)`` of the scenario's plant, parameters and initial state included."""
    return assemble.fmu_path(scenario), assemble.plant_mapping(scenario)


def master_side_blocks(scenario: Scenario) -> dict[str, Any]:
    """The master-side blocks an SSP cannot carry: disturbance type and actuator-fault values."""
    return {"disturbance": scenario.disturbance.type, "fault": dataclasses.asdict(scenario.actuator_fault)}
