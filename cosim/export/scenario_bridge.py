"""The only calls this package makes into the scenario and run code (cosim.run, cosim.scenario).

Kept in one place so that when the scenario becomes a typed object only these few
functions change. Each takes a resolved scenario as :func:`cosim.scenario.load_scenario`
returns it (a typed :class:`cosim.scenario.Scenario`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def design_model(scenario, *, fmu: Path | None = None, mapping=None) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the controller's design model (cosim.assemble.design_model)."""
    from cosim.assemble import design_model as _design_model

    return _design_model(scenario, fmu=fmu, mapping=mapping)


def build_controller(scenario, A: np.ndarray, B: np.ndarray):
    """The scenario's controller object (cosim.assemble.build_controller)."""
    from cosim.assemble import build_controller as _build_controller

    return _build_controller(scenario, A, B)


def reference_terms(scenario) -> dict[str, Any]:
    """The reference input r(t) as plain data: ``{"terms": [...Sinusoid fields...], "offset": float}``."""
    import dataclasses

    from cosim.assemble import reference_signal

    signal = reference_signal(scenario)
    return {"terms": [dataclasses.asdict(t) for t in signal.terms], "offset": float(signal.offset)}


def timing(scenario) -> tuple[float, float, float, int]:
    """``(t0, t_stop, h, n_steps)`` of the scenario's ``[simulation]``."""
    sim = scenario.simulation
    return float(sim.start), float(sim.stop), float(sim.step), int(sim.n_steps)


def controller_table(scenario) -> tuple[str, dict[str, Any]]:
    """``(method, options)`` of the scenario's ``[controller]`` table."""
    return scenario.controller.method, dict(scenario.controller.options)


def scenario_name(scenario) -> str:
    return str(scenario.name)


def source(scenario) -> str:
    """The scenario's file (or "scenario") for error messages."""
    return str(scenario.info.file or "scenario")


def plant_fmu_and_mapping(scenario):
    """``(fmu_path, PlantMapping)`` of the scenario's plant, parameters and initial state included."""
    from cosim.assemble import fmu_path, plant_mapping

    return fmu_path(scenario), plant_mapping(scenario)


def master_side_blocks(scenario) -> dict[str, Any]:
    """The master-side blocks an SSP cannot carry: disturbance type and actuator-fault values."""
    import dataclasses

    return {"disturbance": scenario.disturbance.type, "fault": dataclasses.asdict(scenario.actuator_fault)}
