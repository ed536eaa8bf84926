"""A run: one call from a scenario to a result folder (or to a record in memory).

The package is callable: ``cosim.run(scenario)`` is :func:`cosim.run.scenario_run.run`
(the Python API's ``cosim.run`` names this package once any of its modules is
imported, and the function before: both calls are the same).

* :mod:`cosim.run.assemble`: the parts built from the scenario alone (plant, design
  model, controller, blocks, master);
* :mod:`cosim.run.scenario_run`: :func:`run_scenario`, assembling, running and writing;
* :mod:`cosim.run.files`: what a run writes into its folder (summary, metadata, figures);
* :mod:`cosim.run.isolated`: the run as a job of the isolated child (:mod:`cosim.runner`);
* :mod:`cosim.run.plausibility`: the vendor mapping's plausibility check.

May import: :mod:`cosim.report` (a run's figures and page), :mod:`cosim.runner`,
:mod:`cosim.results`, :mod:`cosim.scenario`, :mod:`cosim.loop`, :mod:`cosim.fmi`,
:mod:`cosim.plant_fmu`, :mod:`controller` and the base modules.
"""

from __future__ import annotations

import sys
import types
from typing import TYPE_CHECKING, Any

from cosim.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from cosim.run.scenario_run import RunRecord, RunResult, format_summary, prepare_output_dir, run, run_scenario

# imported on first use: the runner's child imports cosim.run.isolated first, and the
# CLI's parser reads no run code at all
__getattr__ = lazy_exports(
    __name__,
    {
        "RunRecord": "scenario_run",
        "RunResult": "scenario_run",
        "format_summary": "scenario_run",
        "prepare_output_dir": "scenario_run",
        "run": "scenario_run",
        "run_scenario": "scenario_run",
    },
)

__all__ = ["RunRecord", "RunResult", "format_summary", "prepare_output_dir", "run", "run_scenario"]


class _CallablePackage(types.ModuleType):
    """This package's class: calling it runs a scenario (:func:`cosim.run.scenario_run.run`).

    ``import cosim.run.anything`` binds the name ``run`` of the package ``cosim`` to this
    package, replacing the function ``cosim.run`` that the API exports; making the
    package callable keeps ``cosim.run(scenario)`` the same call whichever object the
    name holds at that moment.
    """

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from cosim.run.scenario_run import run as run_function

        return run_function(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
