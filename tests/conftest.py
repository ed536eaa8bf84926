"""Shared fixtures: our CartPendulum FMUs, built once per session (or reused when up to date),
the vendor-style test FMUs of tests/fixtures/vendor_plant and vendor_start, the faulty test FMU and hostile
archives of tests/fixtures/faults, the status test FMUs and one small sweep campaign."""

from __future__ import annotations

import os
import re
import sys
import zipfile
from pathlib import Path

import pytest

# The fixtures every test module can use, from the modules of tests/fixtures (on sys.path:
# pyproject.toml's pytest option pythonpath): the fault-case fixture of tests/fixtures/faults
# (issues 9 and 14), the status test FMUs (tests/fixtures/status_plant, me_status_plant), the
# small sweep campaign the sweep report and the browser tests read (the last two made once
# per session), and the vendor-style test FMUs' fixtures (the noqa: pytest finds a fixture
# by the name imported into conftest, which no code here uses).
from faults.fixtures import (  # noqa: F401
    fault_archive,
    faulty_fmu,
    faulty_fmu_path,
    faulty_mapping_path,
    faulty_scenario,
)
from status_fmus import me_status_fmus, status_fmu  # noqa: F401
from sweep_campaign import small_sweep  # noqa: F401
from vendor_plant.fixtures import vendor_fmu_path, vendor_mapping_path, wrong_sign_mapping  # noqa: F401
from vendor_start.fixtures import (  # noqa: F401
    vendor_start_cs_fmu_path,
    vendor_start_fmu_path,
    vendor_start_mapping_path,
)

from controller import native_build
from cosim.plant_fmu.build import build_fmu

# Every process a test starts (isolated runs, sweep workers, an exported controller in
# another master) loads the compiled kernels `make test` built, as a user's processes
# share their user cache; without this a copied controller package would build its own.
os.environ.setdefault(native_build.BUILD_DIR_VARIABLE, str(native_build.build_dir()))


@pytest.fixture(scope="session", autouse=True)
def _multiprocessing_temp_dir_fixed():
    """multiprocessing makes its own temporary folder (``pymp-*``, where the forkserver's
    socket goes) once per process, under tempfile's folder of that moment. A test that
    points tempfile at its own long tmp_path would otherwise leave it there for every later
    test of the process: a socket path over the 107 bytes AF_UNIX allows (Dask's nannies
    fail to start), and a folder removed with the test's."""
    import multiprocessing.util

    multiprocessing.util.get_temp_dir()


@pytest.fixture(scope="module", autouse=True)
def _sys_path_restored():
    """sys.path as each module found it, after the module: an exported controller FMU run in
    this process (fmpy, our master, libcosim) puts the FMU's resources first on sys.path, with
    their partial copy of cosim, and a process started later from this one (a sweep's Dask
    worker) would import cosim from there."""
    saved = list(sys.path)
    yield
    sys.path[:] = saved


@pytest.fixture(scope="session")
def fmu2_path() -> Path:
    """The FMI 2.0 CartPendulum FMU (Co-Simulation + Model Exchange)."""
    return build_fmu(2)


@pytest.fixture(scope="session")
def fmu3_path() -> Path:
    """The FMI 3.0 CartPendulum FMU (Co-Simulation + Model Exchange)."""
    return build_fmu(3)


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def version(request) -> int:
    """The FMI major version, 2 and 3 (a test may parametrize ``version`` itself)."""
    return request.param


@pytest.fixture
def fmu_path(version, fmu2_path, fmu3_path) -> Path:
    """Our CartPendulum FMU of the FMI version ``version``."""
    return fmu2_path if version == 2 else fmu3_path


@pytest.fixture
def cs_only_fmu(fmu2_path, tmp_path) -> Path:
    """Our FMI 2.0 FMU with its ModelExchange element removed: a Co-Simulation-only FMU."""
    cs_only = tmp_path / "cs_only.fmu"
    with zipfile.ZipFile(fmu2_path) as zin, zipfile.ZipFile(cs_only, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb"<ModelExchange[^>]*>.*?</ModelExchange>", b"", data, flags=re.S)
            zout.writestr(item, data)
    return cs_only
