"""The scenario of a run: a frozen, typed :class:`Scenario` and the loader that builds it.

* :mod:`cosim.scenario.model`: the dataclasses (one per TOML table) and their defaults;
* :mod:`cosim.scenario.loader`: TOML file -> overrides -> validation -> :class:`Scenario`;
* :mod:`cosim.scenario.checks`: the value checks and their messages (file, key path, value, expectation);
* :mod:`cosim.scenario.overrides`: ``--set key.path=value`` and ``--unset key.path``;
* :mod:`cosim.scenario.writer`: a scenario back to TOML (:meth:`Scenario.to_toml`).
"""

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
