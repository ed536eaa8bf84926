"""Co-simulation master: steps a plant FMU with fmpy and closes the loop with a controller.

The public API (imported lazily, so ``import cosim`` stays fast)::

    import cosim

    scenario = cosim.load_scenario("paper-s1", overrides={"simulation.stop": 5.0})
    record = cosim.run(scenario)  # in memory: record.rows (a DataFrame), .summary, .metadata
    result = cosim.run_scenario(scenario, "results/mine", controller=my_controller)  # a result folder

:func:`load_scenario`, :class:`Scenario` (:mod:`cosim.scenario`); :func:`run`,
:class:`RunRecord`, :func:`run_scenario`, :class:`RunResult` (:mod:`cosim.run.scenario_run`); :class:`FmuPlant`,
:class:`PlantMapping`, :class:`SignalMap` (the FMI layer); :class:`Master` (the loop), :class:`Recorder`
(an observer); the errors of :mod:`cosim.errors`.
"""

from __future__ import annotations

import importlib
from typing import Any

from cosim.version import __version__ as __version__

_LAZY = {
    "load_scenario": "cosim.scenario",
    "validate_scenario": "cosim.scenario",
    "Scenario": "cosim.scenario",
    "run": "cosim.run.scenario_run",
    "RunRecord": "cosim.run.scenario_run",
    "run_scenario": "cosim.run.scenario_run",
    "RunResult": "cosim.run.scenario_run",
    "FmuPlant": "cosim.fmi",
    "PlantMapping": "cosim.fmi",
    "SignalMap": "cosim.fmi",
    "Master": "cosim.loop.master",
    "Recorder": "cosim.loop.observers",
    "CosimError": "cosim.errors",
    "FmuError": "cosim.errors",
    "FmuBuildError": "cosim.errors",
    "MappingError": "cosim.errors",
    "ScenarioError": "cosim.errors",
    "OutputError": "cosim.errors",
    "SimulationError": "cosim.errors",
    "ControllerError": "cosim.errors",
    "PlantSetupError": "cosim.errors",
    "UsageError": "cosim.errors",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'cosim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
