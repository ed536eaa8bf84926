"""A run: one call from a scenario to a result folder.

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

from typing import TYPE_CHECKING

from cosim.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from cosim.run.scenario_run import RunResult, format_summary, prepare_output_dir, run_scenario

# imported on first use: the runner's child imports cosim.run.isolated first, and the
# CLI's parser reads no run code at all
__getattr__ = lazy_exports(
    __name__,
    {
        "RunResult": "scenario_run",
        "format_summary": "scenario_run",
        "prepare_output_dir": "scenario_run",
        "run_scenario": "scenario_run",
    },
)

__all__ = ["RunResult", "format_summary", "prepare_output_dir", "run_scenario"]
