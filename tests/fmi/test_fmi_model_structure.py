"""A ModelStructure element that names a variable the FMU does not have is refused naming the element.

Before: fmpy indexed its variable list with it, and the message was "modelDescription.xml is
invalid: list index out of range", naming nothing. The faulty FMU has 10 ScalarVariables
(FMI 2) and 11 ModelVariables (FMI 3: its independent variable ``time`` too).
"""

from __future__ import annotations

import zipfile

import pytest
from faults.fixtures import build_faulty_fmu, make_archive

from cosim.errors import FmuError
from cosim.fmi import inspect_fmu


@pytest.mark.parametrize(
    ("version", "words"),
    [
        (2, ['<ModelStructure><Outputs><Unknown index="99"> (the 1st element of <Outputs>)', "1 to 10"]),
        (3, ['<ModelStructure><Output valueReference="99"> (its 1st element)', "one of the 11 ModelVariables"]),
    ],
)
def test_an_index_or_value_reference_out_of_range_names_the_element(tmp_path, version, words):
    archive = make_archive("bad_model_structure", tmp_path, base_fmu=build_faulty_fmu("none", fmi_version=version))
    with pytest.raises(FmuError) as caught:
        inspect_fmu(archive)
    message = str(caught.value)
    assert message.startswith(f"FMU file {archive}: modelDescription.xml: ")
    for word in words:
        assert word in message
    assert "list index out of range" not in message


def test_a_dependency_out_of_range_names_the_element(tmp_path):
    healthy = build_faulty_fmu("none")
    with zipfile.ZipFile(healthy) as base:
        entries = {name: base.read(name) for name in base.namelist()}
    xml = entries["modelDescription.xml"].decode()
    entries["modelDescription.xml"] = xml.replace(
        '<Unknown index="2"/>', '<Unknown index="2" dependencies="5 0"/>'
    ).encode()
    bad = tmp_path / "dependency.fmu"
    with zipfile.ZipFile(bad, "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
    with pytest.raises(FmuError, match=r"<Unknown index=\"2\"> \(the 2nd element of <Outputs>\): dependencies '0'"):
        inspect_fmu(bad)
