"""Handing the loop over: the controller as an FMU, the system as an SSP 1.0 package.

* :func:`export_controller_fmu` (``cosim export-controller``): the scenario's
  controller, designed here, with its reference model, as a Co-Simulation FMU: compiled
  C (FMI 2.0 or 3.0) by default, or the Python form made with pythonfmu
  (:mod:`cosim.export.controller_fmu`).
* :func:`export_ssp` (``cosim export-ssp``): plant FMU + controller FMU + connections
  + parameter values + default experiment (:mod:`cosim.export.ssp`).

Everything this package needs from the rest of the toolkit goes through
:mod:`cosim.export.scenario_bridge`, the one place to port when the scenario changes form.
"""

from cosim.export.controller_fmu import (
    CONTROLLER_INPUTS,
    ExportError,
    controller_export_form,
    export_controller_fmu,
    target_requirements,
)
from cosim.export.ssp import export_ssp

__all__ = [
    "CONTROLLER_INPUTS",
    "ExportError",
    "controller_export_form",
    "export_controller_fmu",
    "export_ssp",
    "target_requirements",
]
