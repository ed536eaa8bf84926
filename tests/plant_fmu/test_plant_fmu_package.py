"""The packaged FMUs: fmpy's validation, archive layout, reuse of builds, rebuild from sources/."""

from __future__ import annotations

import re
import shutil
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from cosim.package_data import fmu_source_dir
from cosim.plant_fmu import build as fmu_build


def test_fmpy_validation_reports_no_problems(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_archive_layout(fmu_path, version):
    with zipfile.ZipFile(fmu_path) as archive:
        names = set(archive.namelist())
    platform_dir = fmpy.platform if version == 2 else fmpy.platform_tuple
    assert "modelDescription.xml" in names
    assert f"binaries/{platform_dir}/CartPendulum{fmpy.sharedLibraryExtension}" in names
    expected_sources = {
        "model.c",
        "model.h",
        "dopri5.c",
        "dopri5.h",
        "stepper.c",
        "stepper.h",
        "instance.c",
        "instance.h",
        "config.h",
        f"fmi{version}Functions.c",
    }
    assert {f"sources/{name}" for name in expected_sources} <= names
    assert f"sources/fmi{5 - version}Functions.c" not in names  # only this version's glue
    assert ("sources/buildDescription.xml" in names) == (version == 3)


def test_both_interfaces_and_declared_source_files(fmu_path, version):
    description = read_model_description(str(fmu_path))
    assert description.fmiVersion == f"{version}.0"
    assert description.coSimulation is not None and description.modelExchange is not None
    assert description.coSimulation.canHandleVariableCommunicationStepSize
    files = set(description.buildConfigurations[0].sourceFileSets[0].sourceFiles)
    assert files == {"model.c", "dopri5.c", "stepper.c", "instance.c", f"fmi{version}Functions.c"}


def test_value_reference_header_matches_model_description(fmu_path):
    """The C header in sources/ carries the same value references as modelDescription.xml."""
    with zipfile.ZipFile(fmu_path) as archive:
        header = archive.read("sources/config.h").decode()
    from_header = {name: int(vr) for name, vr in re.findall(r"#define VR_(\w+) (\d+)u", header)}
    description = read_model_description(str(fmu_path))
    from_xml = {v.name.replace("der(", "der_").rstrip(")"): v.valueReference for v in description.modelVariables}
    assert from_header == from_xml
    guid = re.search(r'#define MODEL_GUID "([^"]+)"', header).group(1)
    assert guid == description.guid


def test_exported_symbols_are_only_the_fmi_api(fmu_path, version, tmp_path):
    nm = shutil.which("nm")
    if nm is None or fmpy.system != "linux":
        pytest.skip("symbol check needs nm on Linux")
    import subprocess

    platform_dir = fmpy.platform if version == 2 else fmpy.platform_tuple
    with zipfile.ZipFile(fmu_path) as archive:
        library = archive.extract(f"binaries/{platform_dir}/CartPendulum.so", tmp_path)
    output = subprocess.run([nm, "-D", "--defined-only", library], capture_output=True, text=True, check=True).stdout
    symbols = [line.split()[-1] for line in output.splitlines() if line.strip()]
    assert symbols, "no exported symbols at all"
    assert all(s.startswith(f"fmi{version}") for s in symbols), [s for s in symbols if not s.startswith("fmi")]
    assert f"fmi{version}DoStep" in symbols


def test_up_to_date_build_is_reused(fmu_path, version, tmp_path):
    before = fmu_path.stat().st_mtime_ns
    again = fmu_build.build_fmu(version)
    assert again == fmu_path and fmu_path.stat().st_mtime_ns == before
    copy = fmu_build.build_fmu(version, output=tmp_path / "copy.fmu")
    assert copy.read_bytes() == fmu_path.read_bytes()


def test_the_same_sources_built_elsewhere_and_later_give_the_same_bytes(fmu_path, version, tmp_path, monkeypatch):
    """A reproducible FMU: another checkout (path, file times), another build folder and
    another moment of packaging give the project's FMU byte for byte, so its SHA-256 (and
    a sweep's sample keys, which hash it) do not depend on where or when it was built."""
    import os

    source = tmp_path / "elsewhere" / "fmu"
    shutil.copytree(fmu_source_dir(), source)
    for path in source.rglob("*"):
        os.utime(path, (1_000_000_000, 1_000_000_000))  # 2001, not the checkout's times
    monkeypatch.setenv("COSIM_FMU_BUILD_DIR", str(tmp_path / "build"))
    rebuilt = fmu_build.build_fmu(version, source_dir=source)
    assert rebuilt != fmu_path and rebuilt.read_bytes() == fmu_path.read_bytes()
    with zipfile.ZipFile(rebuilt) as archive:
        for entry in archive.infolist():
            assert entry.date_time == (1980, 1, 1, 0, 0, 0), entry.filename
            executable = entry.filename.startswith("binaries/")
            assert entry.external_attr >> 16 == (0o100755 if executable else 0o100644), entry.filename


def test_bad_version_is_a_build_error():
    with pytest.raises(fmu_build.FmuBuildError, match="fmi_version = 4"):
        fmu_build.build_fmu(4)


def test_missing_cmake_is_a_build_error(monkeypatch, tmp_path):
    """Without CMake the build stops with a message saying so (forced rebuild in a scratch root)."""
    monkeypatch.setenv("COSIM_FMU_BUILD_DIR", str(tmp_path / "build"))
    monkeypatch.setattr(fmu_build.shutil, "which", lambda name: None)
    with pytest.raises(fmu_build.FmuBuildError, match="CMake"):
        fmu_build.build_fmu(2)


def test_compiler_failure_quotes_the_build_log(monkeypatch, tmp_path):
    """A source that does not compile: the error carries the compiler's message."""
    source = tmp_path / "fmu"
    shutil.copytree(fmu_source_dir(), source)
    broken = source / "src" / "model.c"
    broken.write_text(broken.read_text() + "\nthis is not C;\n")
    monkeypatch.setenv("COSIM_FMU_BUILD_DIR", str(tmp_path / "build"))
    with pytest.raises(fmu_build.FmuBuildError) as raised:
        fmu_build.build_fmu(2, source_dir=source)
    message = str(raised.value)
    assert "compiling the FMU" in message and "model.c" in message and "error" in message


def test_rebuilt_from_its_sources_by_fmpy_the_fmu_gives_the_same_trajectory(fmu_path, version, tmp_path):
    """fmpy's own source-FMU build (its CMake project, its FMI headers) from sources/ only."""
    from fmpy.build import build_platform_binary

    unzipdir = tmp_path / "unzipped"
    shutil.unpack_archive(str(fmu_path), unzipdir, format="zip")
    shutil.rmtree(unzipdir / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipdir, build_dir=tmp_path / "build")
    start = {"theta": 0.7, "u": 3.0}
    original = simulate_fmu(str(fmu_path), stop_time=5.0, output_interval=0.05, start_values=start)
    rebuilt = simulate_fmu(str(unzipdir), stop_time=5.0, output_interval=0.05, start_values=start)
    for name in ("d", "theta", "d_dot", "theta_dot"):
        np.testing.assert_allclose(rebuilt[name], original[name], rtol=0, atol=1e-12)
    assert np.ptp(original["theta"]) > 0.5
