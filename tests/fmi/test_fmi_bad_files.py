"""cosim.fmi.archive: every bad-FMU case gives an FmuError naming the file and the problem."""

from __future__ import annotations

import hashlib
import os
import re
import zipfile
from pathlib import Path

import fmpy
import pytest

from cosim.errors import FmuError
from cosim.fmi import extract_fmu, inspect_fmu


def _rewrite(source: Path, target: Path, *, drop=lambda name: False, replace=None, extra=()) -> Path:
    """Copy the zip ``source`` to ``target`` dropping / replacing entries, adding ``extra``."""
    replace = replace or {}
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if drop(item.filename):
                continue
            data = replace.get(item.filename, None)
            zout.writestr(item, zin.read(item.filename) if data is None else data)
        for name, data in extra:
            zout.writestr(name, data)
    return target


def _description(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as archive:
        return archive.read("modelDescription.xml").decode()


def test_good_fmu_is_described(vendor_fmu_path):
    info = inspect_fmu(vendor_fmu_path)
    assert info.path == Path(vendor_fmu_path).resolve()
    assert info.sha256 == hashlib.sha256(Path(vendor_fmu_path).read_bytes()).hexdigest()
    assert (info.model_name, info.fmi_version, info.fmi_major) == ("VendorCart", "2.0", 2)
    assert (info.has_cs, info.has_me, info.cs_binary, info.me_binary) == (False, True, False, True)
    assert info.platforms == (fmpy.platform,)
    assert info.has_sources and info.number_of_states == 4 and info.number_of_event_indicators == 0


def test_extract_and_cleanup(vendor_fmu_path):
    with extract_fmu(vendor_fmu_path) as extracted:
        folder = extracted.directory
        assert (folder / "modelDescription.xml").is_file()
        assert (folder / "binaries" / fmpy.platform / f"VendorCart{fmpy.sharedLibraryExtension}").is_file()
        assert extracted.model_description.modelName == "VendorCart"
    assert not folder.exists()
    extracted.cleanup()  # idempotent


def test_forgotten_extraction_is_removed_when_collected(vendor_fmu_path):
    import gc

    extracted = extract_fmu(vendor_fmu_path)
    folder = extracted.directory
    assert folder.is_dir()
    del extracted
    gc.collect()
    assert not folder.exists()


def test_missing_path(tmp_path):
    missing = tmp_path / "nothing.fmu"
    with pytest.raises(FmuError, match=r"nothing\.fmu does not exist"):
        inspect_fmu(missing)


def test_directory_is_not_a_file(tmp_path):
    with pytest.raises(FmuError, match="is not a file"):
        inspect_fmu(tmp_path)


def test_random_bytes(tmp_path):
    bad = tmp_path / "random.fmu"
    bad.write_bytes(os.urandom(4096))
    with pytest.raises(FmuError, match=r"random\.fmu is not a zip archive"):
        inspect_fmu(bad)


def test_truncated_copy(tmp_path, vendor_fmu_path):
    data = Path(vendor_fmu_path).read_bytes()
    bad = tmp_path / "truncated.fmu"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(FmuError, match=r"truncated\.fmu is a truncated or corrupted zip archive"):
        inspect_fmu(bad)


def test_corrupted_entry_fails_crc(tmp_path, vendor_fmu_path):
    bad = tmp_path / "crc.fmu"
    with zipfile.ZipFile(vendor_fmu_path) as zin, zipfile.ZipFile(bad, "w", zipfile.ZIP_STORED) as zout:
        for item in zin.infolist():
            zout.writestr(
                zipfile.ZipInfo(item.filename, item.date_time),
                zin.read(item.filename),
                compress_type=zipfile.ZIP_STORED,
            )
    raw = bytearray(bad.read_bytes())
    marker = raw.find(b"fmi2GetDerivatives")  # inside the stored C source
    assert marker > 0
    raw[marker] ^= 0x20
    bad.write_bytes(bytes(raw))
    with pytest.raises(FmuError, match=r"crc\.fmu is a corrupted zip archive: entry '.*' fails its CRC check"):
        inspect_fmu(bad)


def test_no_model_description(tmp_path, vendor_fmu_path):
    bad = _rewrite(vendor_fmu_path, tmp_path / "nomd.fmu", drop=lambda n: n == "modelDescription.xml")
    with pytest.raises(FmuError, match=r"nomd\.fmu has no modelDescription\.xml"):
        inspect_fmu(bad)


def test_model_description_not_well_formed(tmp_path, vendor_fmu_path):
    broken = _description(vendor_fmu_path).replace("</ModelVariables>", "</ModelVariablez>")
    bad = _rewrite(vendor_fmu_path, tmp_path / "badxml.fmu", replace={"modelDescription.xml": broken})
    with pytest.raises(FmuError, match=r"badxml\.fmu: modelDescription\.xml is not well-formed XML"):
        inspect_fmu(bad)


def test_model_description_invalid_against_schema(tmp_path, vendor_fmu_path):
    # well-formed, but a variable without its required valueReference attribute
    broken = _description(vendor_fmu_path).replace('name="x_mm" valueReference="0"', 'name="x_mm"')
    bad = _rewrite(vendor_fmu_path, tmp_path / "schema.fmu", replace={"modelDescription.xml": broken})
    with pytest.raises(FmuError, match=r"schema\.fmu: modelDescription\.xml is invalid.*valueReference"):
        inspect_fmu(bad)


def test_fmi_1_is_refused(tmp_path, vendor_fmu_path):
    fmi1 = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<fmiModelDescription fmiVersion="1.0" modelName="Old" modelIdentifier="Old" '
        'guid="{00000000-0000-0000-0000-000000000000}" numberOfContinuousStates="0" '
        'numberOfEventIndicators="0"><ModelVariables/></fmiModelDescription>'
    )
    bad = _rewrite(vendor_fmu_path, tmp_path / "fmi1.fmu", replace={"modelDescription.xml": fmi1})
    with pytest.raises(FmuError, match=r"fmi1\.fmu: FMI version 1\.0 \(FMI 1\.0\) is not supported"):
        inspect_fmu(bad)


def test_unknown_fmi_version_is_refused(tmp_path, vendor_fmu_path):
    future = _description(vendor_fmu_path).replace('fmiVersion="2.0"', 'fmiVersion="4.0"')
    bad = _rewrite(vendor_fmu_path, tmp_path / "fmi4.fmu", replace={"modelDescription.xml": future})
    with pytest.raises(FmuError, match=r"FMI version '4\.0' is not supported; expected 2\.0 or 3\.x"):
        inspect_fmu(bad)


def test_no_binary_for_this_platform_lists_platforms(tmp_path, vendor_fmu_path):
    bad = _rewrite(
        vendor_fmu_path,
        tmp_path / "nobin.fmu",
        drop=lambda n: n.startswith(f"binaries/{fmpy.platform}/"),
        extra=[("binaries/win64/VendorCart.dll", b"MZ"), ("binaries/darwin64/VendorCart.dylib", b"x")],
    )
    with pytest.raises(FmuError) as caught:
        inspect_fmu(bad)
    message = str(caught.value)
    assert "nobin.fmu has no binary for this platform" in message
    assert f"binaries/{fmpy.platform}/VendorCart{fmpy.sharedLibraryExtension}" in message
    assert "platforms in the archive: darwin64, win64" in message
    assert "ships C sources" in message
    # without the requirement the file is still described, for `cosim inspect`
    info = inspect_fmu(bad, require_binary=False)
    assert info.platforms == ("darwin64", "win64") and not info.me_binary


@pytest.mark.parametrize("entry", ["../evil", "sub/../../evil", "/tmp/evil_abs", "C:/evil", "..\\evil"])
def test_entries_outside_the_folder_are_refused(tmp_path, vendor_fmu_path, entry):
    bad = _rewrite(vendor_fmu_path, tmp_path / "evil.fmu", extra=[(entry, b"owned")])
    with zipfile.ZipFile(bad) as archive:  # the entry really is in the archive as written
        assert entry in archive.namelist()
    with pytest.raises(FmuError, match=r"evil\.fmu is refused: zip entry .*evil.* outside the extraction folder"):
        extract_fmu(bad)
    assert not (tmp_path.parent / "evil").exists()


def test_refused_before_any_extraction(tmp_path, vendor_fmu_path, monkeypatch):
    import tempfile

    made = []
    real_mkdtemp = tempfile.mkdtemp
    monkeypatch.setattr(tempfile, "mkdtemp", lambda *a, **k: made.append(1) or real_mkdtemp(*a, **k))
    bad = _rewrite(vendor_fmu_path, tmp_path / "evil2.fmu", extra=[("../evil", b"x")])
    with pytest.raises(FmuError, match=re.escape("'../evil'")):
        extract_fmu(bad)
    assert made == []
