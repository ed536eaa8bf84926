"""The scenario of a run: a frozen, typed :class:`Scenario` and the loader that builds it.

* :mod:`cosim.scenario.spec`: every table and key (type, default, unit, allowed values), specified once;
* :mod:`cosim.scenario.model`: the dataclasses (one per TOML table) and their defaults;
* :mod:`cosim.scenario.loader`: TOML file -> overrides -> validation -> :class:`Scenario`;
* :mod:`cosim.scenario.checks`: the value checks and their messages (file, key path, value, expectation);
* :mod:`cosim.scenario.overrides`: ``--set key.path=value`` and ``--unset key.path``;
* :mod:`cosim.scenario.writer`: a scenario back to TOML (:meth:`Scenario.to_toml`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cosim.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from cosim.scenario.loader import load_scenario, n_steps, read_scenario_tables, validate_scenario
    from cosim.scenario.model import (
        DEFAULT_PHYSICAL_PARAMETERS,
        STATE_NAMES,
        ControllerSettings,
        DesignSettings,
        DisturbanceSettings,
        FaultSettings,
        FrozenMap,
        OutputSettings,
        PlantSettings,
        ReferenceSettings,
        Scenario,
        ScenarioInfo,
        SimulationSettings,
    )
    from cosim.scenario.overrides import apply_overrides, format_value, override_texts, parse_override

# Each name is imported from its module on first use (PEP 562): the sweep's --param parser,
# which every command's parser builds, reads cosim.scenario.spec alone, and the loader
# brings in the controller package and numpy.
_HOMES = {
    "load_scenario": "loader",
    "n_steps": "loader",
    "read_scenario_tables": "loader",
    "validate_scenario": "loader",
    "DEFAULT_PHYSICAL_PARAMETERS": "model",
    "STATE_NAMES": "model",
    "ControllerSettings": "model",
    "DesignSettings": "model",
    "DisturbanceSettings": "model",
    "FaultSettings": "model",
    "FrozenMap": "model",
    "OutputSettings": "model",
    "PlantSettings": "model",
    "ReferenceSettings": "model",
    "Scenario": "model",
    "ScenarioInfo": "model",
    "SimulationSettings": "model",
    "apply_overrides": "overrides",
    "format_value": "overrides",
    "override_texts": "overrides",
    "parse_override": "overrides",
}

__getattr__ = lazy_exports(__name__, _HOMES)

__all__ = [
    "DEFAULT_PHYSICAL_PARAMETERS",
    "STATE_NAMES",
    "ControllerSettings",
    "DesignSettings",
    "DisturbanceSettings",
    "FaultSettings",
    "FrozenMap",
    "OutputSettings",
    "PlantSettings",
    "ReferenceSettings",
    "Scenario",
    "ScenarioInfo",
    "SimulationSettings",
    "apply_overrides",
    "format_value",
    "load_scenario",
    "n_steps",
    "override_texts",
    "parse_override",
    "read_scenario_tables",
    "validate_scenario",
]
