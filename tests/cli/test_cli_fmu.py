"""``cosim build-fmu`` and ``cosim inspect`` through cosim.cli.parser.main(argv)."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from cosim.cli.parser import main

# A second, different FMU for `inspect`: a heat-transfer model (FMI 2.0) whose units come
# only through declared types, with Integer, Boolean, String and Enumeration variables.
THERMAL_FMI2 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="ThermalMass" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="ThermalMass"/>
  <UnitDefinitions>
    <Unit name="K"><BaseUnit K="1"/></Unit>
    <Unit name="W"><BaseUnit kg="1" m="2" s="-3"/></Unit>
    <Unit name="J/K"><BaseUnit kg="1" m="2" s="-2" K="-1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Temperature"><Real quantity="ThermodynamicTemperature" unit="K"/></SimpleType>
    <SimpleType name="HeatFlow"><Real quantity="Power" unit="W"/></SimpleType>
    <SimpleType name="HeatCapacity"><Real unit="J/K"/></SimpleType>
    <SimpleType name="Mode"><Enumeration><Item name="off" value="1"/><Item name="on" value="2"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="C" valueReference="1" causality="parameter" variability="fixed" description="Heat capacity"><Real declaredType="HeatCapacity" start="450"/></ScalarVariable>
    <ScalarVariable name="T" valueReference="2" causality="output" variability="continuous" initial="exact" description="Temperature"><Real declaredType="Temperature" start="293.15"/></ScalarVariable>
    <ScalarVariable name="Q_flow" valueReference="3" causality="input" variability="continuous" description="Heat flow into the mass"><Real declaredType="HeatFlow" start="0"/></ScalarVariable>
    <ScalarVariable name="n_cycles" valueReference="4" causality="parameter" variability="fixed"><Integer start="3"/></ScalarVariable>
    <ScalarVariable name="insulated" valueReference="5" causality="parameter" variability="fixed"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="6" causality="parameter" variability="fixed"><String start="vessel"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="7" causality="parameter" variability="fixed"><Enumeration declaredType="Mode" start="2"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2"/></Outputs></ModelStructure>
</fmiModelDescription>
"""


@pytest.fixture
def thermal_fmu(tmp_path) -> Path:
    path = tmp_path / "ThermalMass.fmu"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("modelDescription.xml", THERMAL_FMI2)
    return path


COLUMNS = ("NAME", "TYPE", "CAUSALITY", "VARIABILITY", "INITIAL", "VR", "START", "UNIT", "DERIVATIVE", "DESCRIPTION")


def _table(output: str) -> dict[str, dict[str, str]]:
    """Split the aligned table into {name: {column: cell}} (every column of COLUMNS)."""
    lines = output.splitlines()
    header_index = next(i for i, line in enumerate(lines) if line.startswith("NAME"))
    header = lines[header_index]
    assert header.split() == list(COLUMNS)
    starts = [header.index(column) for column in COLUMNS]
    rows = {}
    for line in lines[header_index + 1 :]:
        cells = [line[a:b].strip() for a, b in zip(starts, [*starts[1:], None], strict=True)]
        rows[cells[0]] = dict(zip(COLUMNS, cells, strict=True))
    return rows


def _rows(output: str) -> dict[str, list[str]]:
    """{name: [causality, variability, unit, start, description]} of the table."""
    return {
        name: [row[c] for c in ("CAUSALITY", "VARIABILITY", "UNIT", "START", "DESCRIPTION")]
        for name, row in _table(output).items()
    }


@pytest.mark.parametrize("version", [2, 3])
def test_build_fmu_prints_the_path_last(version, capsys, fmu2_path, fmu3_path):
    assert main(["build-fmu", "--fmi", str(version)]) == 0
    last_line = capsys.readouterr().out.strip().splitlines()[-1]
    assert Path(last_line) == (fmu2_path if version == 2 else fmu3_path)
    assert read_model_description(last_line).fmiVersion == f"{version}.0"


def test_build_fmu_to_an_output_path(tmp_path, capsys, fmu3_path):
    target = tmp_path / "out" / "Plant.fmu"
    assert main(["build-fmu", "--fmi", "3", "-o", str(target)]) == 0
    assert Path(capsys.readouterr().out.strip().splitlines()[-1]) == target
    assert target.read_bytes() == fmu3_path.read_bytes()


def test_build_fmu_rejects_an_unknown_version(capsys):
    with pytest.raises(SystemExit) as raised:
        main(["build-fmu", "--fmi", "4"])
    assert raised.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_inspect_lists_our_fmu(version, capsys, fmu_path):
    assert main(["inspect", str(fmu_path)]) == 0
    output = capsys.readouterr().out
    count = 21 if version == 3 else 20  # FMI 2.0 declares no independent variable `time`
    assert (
        f"model 'CartPendulum', FMI {version}.0, Co-Simulation + Model Exchange, {count} variables, 4 continuous states"
    ) in output
    rows = _rows(output)
    assert len(rows) == count
    assert rows["Mc"] == ["parameter", "fixed", "kg", "18.04", "Cart mass"]
    assert rows["eta_p"][:4] == ["parameter", "fixed", "N.m.s/rad", "0.0015"]
    assert rows["linearized"][:4] == ["parameter", "fixed", "", "false"]
    assert rows["tau_dist"][:4] == ["input", "continuous", "N.m", "0.0"]
    assert rows["theta_dot"] == ["output", "continuous", "rad/s", "0.0", "Pendulum angular velocity"]  # a start value
    assert rows["der(d_dot)"][:3] == ["local", "continuous", "m/s2"]


def test_inspect_shows_type_initial_value_reference_and_derivatives(version, capsys, fmu_path):
    """The columns of plant.md's interface table, as its modelDescription.xml declares them."""
    assert main(["inspect", str(fmu_path)]) == 0
    table = _table(capsys.readouterr().out)
    real = "Real" if version == 2 else "Float64"
    assert {k: table["theta"][k] for k in ("TYPE", "CAUSALITY", "INITIAL", "DERIVATIVE")} == {
        "TYPE": real,
        "CAUSALITY": "output",
        "INITIAL": "exact",
        "DERIVATIVE": "der(theta)",
    }
    assert table["der(theta)"]["INITIAL"] == "calculated" and table["der(theta)"]["DERIVATIVE"] == ""
    assert table["linearized"]["TYPE"] == "Boolean"
    md = read_model_description(str(fmu_path))
    for variable in md.modelVariables:
        assert table[variable.name]["VR"] == str(variable.valueReference)


def test_inspect_json_for_scripts(capsys, fmu3_path, vendor_start_fmu_path):
    import json

    assert main(["inspect", str(fmu3_path), "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    assert listing["model_name"] == "CartPendulum" and listing["fmi_version"] == "3.0"
    assert listing["interfaces"] == ["Co-Simulation", "Model Exchange"] and listing["number_of_states"] == 4
    variables = {v["name"]: v for v in listing["variables"]}
    assert variables["Mc"] == {
        "name": "Mc",
        "type": "Float64",
        "causality": "parameter",
        "variability": "fixed",
        "initial": "exact",
        "value_reference": 1,
        "start": 18.04,
        "unit": "kg",
        "derivative": None,
        "derivative_of": None,
        "description": "Cart mass",
    }
    assert variables["linearized"]["start"] is False
    assert variables["d_dot"]["derivative"] == "der(d_dot)" and variables["der(d_dot)"]["derivative_of"] == "d_dot"
    # a vendor FMU whose states are locals and whose outputs are calculated
    assert main(["inspect", str(vendor_start_fmu_path), "--json"]) == 0
    variables = {v["name"]: v for v in json.loads(capsys.readouterr().out)["variables"]}
    assert variables["body.phi"]["causality"] == "local" and variables["body.phi"]["derivative"] == "der(body.phi)"
    assert variables["phi"]["initial"] == "calculated" and variables["phi"]["start"] is None
    assert variables["phi_start"]["causality"] == "parameter" and variables["phi_start"]["start"] == 5.0


def test_inspect_lists_a_different_fmu_with_declared_type_units(thermal_fmu, capsys):
    assert main(["inspect", str(thermal_fmu)]) == 0
    output = capsys.readouterr().out
    assert "model 'ThermalMass', FMI 2.0, Co-Simulation, 7 variables" in output
    rows = _rows(output)
    assert rows["C"] == ["parameter", "fixed", "J/K", "450", "Heat capacity"]
    assert rows["T"] == ["output", "continuous", "K", "293.15", "Temperature"]
    assert rows["Q_flow"][:4] == ["input", "continuous", "W", "0"]
    assert rows["n_cycles"][:4] == ["parameter", "fixed", "", "3"]
    assert rows["label"][:4] == ["parameter", "fixed", "", "vessel"]


def test_inspect_of_a_non_fmu_file_fails_clearly(tmp_path, capsys):
    not_an_fmu = tmp_path / "notes.fmu"
    not_an_fmu.write_text("just text")
    assert main(["inspect", str(not_an_fmu)]) == 2  # bad input: an FmuError
    error = capsys.readouterr().err
    assert str(not_an_fmu) in error and "is not a zip archive" in error


def test_inspect_of_a_zip_without_model_description_fails_clearly(tmp_path, capsys):
    archive_path = tmp_path / "empty.fmu"
    with zipfile.ZipFile(archive_path, "w") as archive:
        archive.writestr("readme.txt", "hello")
    assert main(["inspect", str(archive_path)]) == 2  # bad input: an FmuError
    error = capsys.readouterr().err
    assert str(archive_path) in error and "has no modelDescription.xml" in error


def test_inspect_of_a_broken_model_description_fails_clearly(tmp_path, capsys):
    archive_path = tmp_path / "broken.fmu"
    with zipfile.ZipFile(archive_path, "w") as archive:
        archive.writestr("modelDescription.xml", "<fmiModelDescription fmiVersion='2.0'")
    assert main(["inspect", str(archive_path)]) == 2  # bad input: an FmuError
    error = capsys.readouterr().err
    assert str(archive_path) in error and "modelDescription.xml is not well-formed XML" in error


def test_inspect_of_a_missing_file_fails_clearly(tmp_path, capsys):
    missing = tmp_path / "nowhere.fmu"
    assert main(["inspect", str(missing)]) == 2  # bad input: an FmuError
    assert f"FMU file {missing} does not exist" in capsys.readouterr().err


FMI1 = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<fmiModelDescription fmiVersion="1.0" modelName="Old" modelIdentifier="Old" '
    'guid="{00000000-0000-0000-0000-000000000000}" numberOfContinuousStates="0" numberOfEventIndicators="0">'
    '<ModelVariables><ScalarVariable name="x" valueReference="3" causality="output" variability="continuous">'
    '<Real start="1.5"/></ScalarVariable></ModelVariables></fmiModelDescription>'
)


def test_inspect_warns_where_the_runner_refuses(tmp_path, capsys):
    """What matters only for running (FMI 1.0, an entry that would escape the extraction
    folder, no binary) is a warning on stderr; the listing goes ahead. A run refuses the
    same files."""
    from cosim.errors import FmuError
    from cosim.fmi import inspect_fmu

    fmi1 = tmp_path / "old.fmu"
    with zipfile.ZipFile(fmi1, "w") as archive:
        archive.writestr("modelDescription.xml", FMI1)
    assert main(["inspect", str(fmi1)]) == 0
    captured = capsys.readouterr()
    assert _rows(captured.out)["x"][:4] == ["output", "continuous", "", "1.5"]
    assert f"cosim inspect: warning: FMU file {fmi1}: FMI version 1.0 (FMI 1.0) is not supported" in captured.err
    assert "(it would be refused for running)" in captured.err
    with pytest.raises(FmuError, match=r"FMI version 1\.0 \(FMI 1\.0\) is not supported"):
        inspect_fmu(fmi1)

    escaping = tmp_path / "escaping.fmu"
    with zipfile.ZipFile(escaping, "w") as archive:
        archive.writestr("modelDescription.xml", THERMAL_FMI2)
        archive.writestr("../outside.txt", "x")
    assert main(["inspect", str(escaping)]) == 0
    captured = capsys.readouterr()
    assert _rows(captured.out)["T"][:2] == ["output", "continuous"]
    assert (
        "warning: FMU file" in captured.err and "zip entry '../outside.txt' contains a '..' component" in captured.err
    )
    assert "has no binary for this platform" in captured.err  # ThermalMass ships no binary
    assert not (tmp_path.parent / "outside.txt").exists()
    with pytest.raises(FmuError, match=r"'\.\./outside\.txt' contains a '\.\.' component"):
        inspect_fmu(escaping, require_binary=False)

    # what stops the listing itself still refuses: two different modelDescription.xml
    import warnings

    ambiguous = tmp_path / "ambiguous.fmu"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # zipfile: "Duplicate name"
        with zipfile.ZipFile(ambiguous, "w") as archive:
            archive.writestr("modelDescription.xml", THERMAL_FMI2)
            archive.writestr("modelDescription.xml", THERMAL_FMI2.replace("ThermalMass", "Other"))
    assert main(["inspect", str(ambiguous)]) == 2
    assert "zip entry 'modelDescription.xml' appears more than once" in capsys.readouterr().err


def test_inspect_lists_an_fmu_that_strays_from_the_schema(tmp_path, capsys):
    """A vendor attribute and an undefined unit fail fmpy's validation: a run refuses such an
    FMU (cosim.fmi.archive), inspect still lists it."""
    from cosim.errors import FmuError
    from cosim.fmi import inspect_fmu

    xml = THERMAL_FMI2.replace('numberOfEventIndicators="0"', 'numberOfEventIndicators="0" vendorFlag="x"')
    xml = xml.replace('<Unit name="W"><BaseUnit kg="1" m="2" s="-3"/></Unit>', "")
    path = tmp_path / "Loose.fmu"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("modelDescription.xml", xml)
    with pytest.raises(FmuError, match=r"modelDescription\.xml is invalid"):
        inspect_fmu(path, require_binary=False)
    assert main(["inspect", str(path)]) == 0
    rows = _rows(capsys.readouterr().out)
    assert rows["Q_flow"][:4] == ["input", "continuous", "W", "0"]


def test_inspect_lists_a_scheduled_execution_only_fmi3_fmu(tmp_path, capsys):
    xml = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Clocked" instantiationToken="{1b2c3d4e-0000-4000-8000-000000000001}">
  <ScheduledExecution modelIdentifier="Clocked"/>
  <ModelVariables>
    <Float64 name="y" valueReference="1" causality="output" variability="discrete" description="Output"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="1"/></ModelStructure>
</fmiModelDescription>
"""
    path = tmp_path / "Clocked.fmu"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("modelDescription.xml", xml)
    assert main(["inspect", str(path)]) == 0
    output = capsys.readouterr().out
    assert "model 'Clocked', FMI 3.0, Scheduled Execution, 1 variables" in output
    assert _rows(output)["y"] == ["output", "discrete", "", "", "Output"]
