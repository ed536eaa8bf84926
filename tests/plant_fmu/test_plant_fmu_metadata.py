"""fmu/CartPendulum.mo, the variable table and the FMUs' model descriptions agree.

The .mo is parsed here with a small declaration parser (and, independently, by
rumoca's model info); the table is read as raw TOML, not through cosim.plant_fmu.build.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
import rumoca
from fmpy import read_model_description

from cosim.package_data import fmu_source_dir

FMU_SOURCE_DIR = fmu_source_dir()

MO_PATH = FMU_SOURCE_DIR / "CartPendulum.mo"
TABLE_PATH = FMU_SOURCE_DIR / "variables.toml"
FMU_ONLY = {"time", "rk_tolerance", "der(d)", "der(theta)", "der(d_dot)", "der(theta_dot)"}

_DECLARATION = re.compile(
    r"^(?P<prefix>parameter|input|output)\s+(?P<type>Real|Boolean)\s+(?P<name>\w+)"
    r"\s*(?:\((?P<modifiers>[^)]*)\))?\s*(?:=\s*(?P<binding>[^\"]+?))?\s*(?:\"(?P<description>[^\"]*)\")?$",
    re.S,
)


def parse_mo_declarations(path: Path) -> dict[str, dict]:
    """Public declarations of the model: {name: {causality, type, unit, start, description}}."""
    text = re.sub(r"//[^\n]*", "", path.read_text())
    body = text.split("protected", 1)[0]
    # drop 'within;' and the model header with its description string
    body = re.sub(r"^\s*within\s*;\s*model\s+CartPendulum\s*(\"[^\"]*\")?", "", body)
    declarations = {}
    for statement in body.split(";"):
        statement = " ".join(statement.split())
        match = _DECLARATION.match(statement)
        if not match:
            continue
        modifiers = dict(
            (key, value.strip().strip('"'))
            for key, value in re.findall(r"(\w+)\s*=\s*(\"[^\"]*\"|[^,]+)", match["modifiers"] or "")
        )
        binding = match["binding"].strip() if match["binding"] else None
        if match["type"] == "Boolean":
            start = {"true": True, "false": False}[binding]
        elif binding is not None:
            start = float(binding)
        else:
            start = float(modifiers["start"]) if "start" in modifiers else None  # the states'; None for inputs
        declarations[match["name"]] = dict(
            causality=match["prefix"],
            type=match["type"],
            unit=modifiers.get("unit"),
            start=start,
            fixed=modifiers.get("fixed"),
            description=match["description"],
            min=float(modifiers["min"]) if "min" in modifiers else None,
            display_unit=modifiers.get("displayUnit"),
        )
    return declarations


@pytest.fixture(scope="module")
def mo():
    declarations = parse_mo_declarations(MO_PATH)
    assert len(declarations) == 15, sorted(declarations)  # 8 parameters, 3 inputs, 4 outputs
    return declarations


@pytest.fixture(scope="module")
def table():
    return {row["name"]: row for row in tomllib.loads(TABLE_PATH.read_text())["variable"]}


def test_table_and_mo_declare_the_same_variables(mo, table):
    in_mo = {name for name, row in table.items() if row.get("in_mo", True)}
    assert in_mo == set(mo)
    assert set(table) - in_mo == FMU_ONLY


def test_table_agrees_with_mo(mo, table):
    for name, declared in mo.items():
        row = table[name]
        assert row["causality"] == declared["causality"], name
        assert row["type"] == {"Real": "Float64", "Boolean": "Boolean"}[declared["type"]], name
        assert row.get("unit") == declared["unit"], name
        assert row["description"] == declared["description"], name
        assert row.get("min") == declared["min"] and row.get("display_unit") == declared["display_unit"], name
        if declared["causality"] == "output":
            # a state: its start value is the initial state (fixed = true; initial = "exact" in the FMU)
            assert row["start"] == declared["start"] and declared["fixed"] == "true", name
            assert row.get("state") is True and row["initial"] == "exact", name
        elif declared["causality"] == "input":
            assert declared["start"] is None and row["start"] == 0.0, name  # Modelica's default start
        else:
            assert row["start"] == declared["start"], name


def test_rumoca_reads_the_same_parameters_units_and_states(table):
    model = rumoca.Session().load(str(MO_PATH), model="CartPendulum")
    for parameter in model.parameters:
        row = table[parameter.name]
        assert row["causality"] == "parameter"
        assert parameter.value == pytest.approx(float(row["start"]), rel=0, abs=0), parameter.name
        assert parameter.unit == row.get("unit"), parameter.name
        assert parameter.description == row["description"]
    assert set(model.parameters.names) == {n for n, r in table.items() if r["causality"] == "parameter"} - FMU_ONLY
    assert set(model.inputs.names) == {"u", "F_dist", "tau_dist"}
    for variable in model.inputs:
        assert variable.unit == table[variable.name]["unit"]
    assert set(model.states.names) == {n for n, r in table.items() if r.get("state")}
    for variable in model.states:
        assert variable.unit == table[variable.name]["unit"] and variable.fixed


def test_fmu_variables_agree_with_mo(version, mo, fmu_path):
    description = read_model_description(str(fmu_path))
    variables = {v.name: v for v in description.modelVariables}
    # FMI 2.0 declares no independent variable (libcosim's FMI Library wants a start value on it)
    assert set(variables) == set(mo) | (FMU_ONLY if version == 3 else FMU_ONLY - {"time"})
    for name, declared in mo.items():
        v = variables[name]
        assert v.causality == declared["causality"], name
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        assert unit == declared["unit"], name
        assert v.description == declared["description"], name
        if declared["causality"] == "parameter":
            if declared["type"] == "Boolean":
                assert str(v.start).lower() == str(declared["start"]).lower(), name
            else:
                assert float(v.start) == declared["start"], name
        elif declared["causality"] == "input":
            assert float(v.start) == 0.0
        else:
            # a state: its start value, settable by an importer, is the initial state
            assert float(v.start) == declared["start"] and v.initial == "exact", name
    states = {v.derivative.name: v.name for v in description.modelVariables if v.derivative is not None}
    assert states == {"d": "der(d)", "theta": "der(theta)", "d_dot": "der(d_dot)", "theta_dot": "der(theta_dot)"}
    assert [u.variable.name for u in description.outputs] == ["d", "theta", "d_dot", "theta_dot"]
