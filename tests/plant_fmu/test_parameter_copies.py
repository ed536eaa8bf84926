"""plant.md's parameter defaults live in the FMU's variable table and in the controller
package; the scenario defaults reuse the controller's. Every copy must agree with
plant.md's table (written out here as the reference)."""

import pytest

from controller.design import PAPER_PARAMETERS, PLANT_PARAMETERS
from cosim.plant_fmu.build import load_variable_table
from cosim.scenario import DEFAULT_PHYSICAL_PARAMETERS

PLANT_MD = {"Mc": 18.04, "Mp": 4.06, "lg": 0.2, "Ir": 0.14, "eta_c": 44.84, "eta_p": 0.0015, "g": 9.81}
PLANT_MD_UNITS = {"Mc": "kg", "Mp": "kg", "lg": "m", "Ir": "kg.m2", "eta_c": "N.s/m", "eta_p": "N.m.s/rad", "g": "m/s2"}


def test_controller_defaults_are_plant_md():
    assert PLANT_PARAMETERS == PLANT_MD
    assert PAPER_PARAMETERS == {**PLANT_MD, "g": 9.8}


def test_scenario_defaults_are_plant_md():
    assert DEFAULT_PHYSICAL_PARAMETERS == PLANT_MD


@pytest.mark.parametrize("name", sorted(PLANT_MD))
def test_fmu_variable_table_start_values_are_plant_md(name):
    variable = load_variable_table().by_name(name)
    assert variable.causality == "parameter"
    assert variable.start == PLANT_MD[name]
    assert variable.unit == PLANT_MD_UNITS[name]
