"""Declared min/max of parameters and start values are checked before instantiation.

The FMUs here are our FMI 3.0 FMU and the vendor fixture (FMI 2.0) with min/max added
to their model descriptions: on the variable itself (FMI 2 ``<Real min= max=>``) and
through a declared type (FMI 3 ``<Float64Type min=>``).
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import pytest

from cosim.cli.parser import main
from cosim.errors import MappingError
from cosim.fmi import FmuPlant, PlantMapping

ROOT = Path(__file__).resolve().parents[2]
PAPER_S1 = str(ROOT / "scenarios" / "paper-s1.toml")
SHORT = ["--set", "simulation.stop=0.05", "--set", "output.figures=false", "-q"]


def _with_description(source: Path, target: Path, edit) -> Path:
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                edited = edit(data)
                assert edited != data  # the edit took
                data = edited
            zout.writestr(item, data)
    return target


@pytest.fixture
def bounded_vendor(vendor_fmu_path, tmp_path) -> Path:
    """VendorCart with m_cart in [1, 100] kg and the state x_mm (its start value) in [-500, 500] mm."""

    def edit(xml: bytes) -> bytes:
        xml = xml.replace(b'<Real unit="kg" start="18.04"/>', b'<Real unit="kg" start="18.04" min="1" max="100"/>')
        return re.sub(rb'(name="x_mm".*?<Real unit="mm")', rb'\1 min="-500" max="500"', xml, flags=re.S)

    return _with_description(vendor_fmu_path, tmp_path / "BoundedVendor.fmu", edit)


def _vendor_mapping(vendor_mapping_path: Path, **parameters) -> PlantMapping:
    base = PlantMapping.from_toml(vendor_mapping_path)
    return PlantMapping(base.inputs, base.outputs, {**base.parameters, **parameters})


def test_parameter_above_max_is_refused_before_loading(bounded_vendor, vendor_mapping_path):
    with pytest.raises(MappingError) as caught:
        FmuPlant(bounded_vendor, _vendor_mapping(vendor_mapping_path, m_cart=1000.0))
    message = str(caught.value)
    assert "BoundedVendor.fmu" in message
    assert "parameters.m_cart: 1000.0 kg is outside the range FMU variable 'm_cart' declares" in message
    assert "min = 1, max = 100" in message


def test_start_value_below_min_is_refused(bounded_vendor, vendor_mapping_path):
    with pytest.raises(MappingError, match=r"parameters\.x_mm: -501\.0 mm is outside .* min = -500, max = 500"):
        FmuPlant(bounded_vendor, _vendor_mapping(vendor_mapping_path, x_mm=-501.0))


def test_bounds_are_inclusive(bounded_vendor, vendor_mapping_path):
    mapping = _vendor_mapping(vendor_mapping_path, m_cart=100.0, x_mm=-500.0)
    with FmuPlant(bounded_vendor, mapping) as plant:
        plant.initialize(0.0)
        assert plant.outputs()[0] == pytest.approx(-0.5)  # x_mm's start value, in m


def test_min_through_a_declared_type_fmi3(fmu3_path, tmp_path):
    def edit(xml: bytes) -> bytes:
        # Mp's own min (DBL_MIN) would win over its type's: drop it, so the type's bound applies
        xml = re.sub(rb'(<Float64 name="Mp"[^>]*?) min="[^"]*"', rb"\1", xml)
        return xml.replace(
            b'<Float64Type name="Mass" quantity="Mass" unit="kg"/>',
            b'<Float64Type name="Mass" quantity="Mass" unit="kg" min="0.001"/>',
        )

    bounded = _with_description(fmu3_path, tmp_path / "bounded3.fmu", edit)
    mapping = PlantMapping(PlantMapping.default().inputs, PlantMapping.default().outputs, {"Mp": 0.0})
    with pytest.raises(MappingError, match=r"parameters\.Mp: 0\.0 kg is outside .* min = 0\.001, max = \+inf"):
        FmuPlant(bounded, mapping)
    with FmuPlant(bounded, PlantMapping(mapping.inputs, mapping.outputs, {"Mp": 0.001})) as plant:
        plant.initialize(0.0)


def test_cosim_run_with_a_parameter_out_of_range_is_exit_2(fmu2_path, tmp_path, capsys):
    bounded = _with_description(
        fmu2_path,
        tmp_path / "bounded2.fmu",
        lambda xml: re.sub(
            rb'(name="Mc".*?<Real [^>]*?)min="[^"]*"', rb'\1min="1" max="100"', xml, count=1, flags=re.S
        ),
    )
    out = tmp_path / "out"
    code = main(
        ["run", PAPER_S1, "--set", f"plant.fmu={bounded}", "--set", "plant.parameters.Mc=1000", "-o", str(out), *SHORT]
    )
    err = capsys.readouterr().err
    assert code == 2, err
    assert "[plant.parameters].Mc: 1000 kg" in err and "min = 1, max = 100" in err  # the key the user wrote
    assert not (out / "timeseries.csv").exists()
