"""Pytest fixtures for the vendor-style test FMU; tests/conftest.py imports them, so
every test module can ask for ``vendor_fmu_path``, ``vendor_mapping_path`` and
``wrong_sign_mapping``.

(``tests/`` is on ``sys.path`` under pytest's default ``prepend`` import mode because
``tests/`` has no ``__init__.py``.)
"""

from __future__ import annotations

from pathlib import Path

import pytest

from vendor_plant.build import HERE, MAPPING_FILE, build_vendor_fmu

#: Builds go under the repository's git-ignored build folder.
VENDOR_BUILD_DIR = HERE.parents[1] / "build" / "vendor_plant"


@pytest.fixture(scope="session")
def vendor_fmu_path() -> Path:
    """Path of ``VendorCart.fmu`` (FMI 2.0 ME only), built on first use and cached."""
    return build_vendor_fmu(VENDOR_BUILD_DIR)


@pytest.fixture(scope="session")
def vendor_mapping_path() -> Path:
    """Path of ``tests/vendor_plant/mapping.toml``, the mapping for VendorCart.fmu."""
    return MAPPING_FILE


@pytest.fixture
def wrong_sign_mapping(vendor_mapping_path, tmp_path) -> Path:
    """``tmp_path/mapping.toml``: the vendor mapping with theta's sign reversed (a mapping
    error the plausibility check refuses; relative to a scenario in ``tmp_path``)."""
    correct = vendor_mapping_path.read_text()
    text = correct.replace(
        'theta = { variable = "phi_deg", scale = 0.017453292519943295 }',
        'theta = { variable = "phi_deg", scale = -0.017453292519943295 }',
    )
    assert text != correct
    path = tmp_path / "mapping.toml"
    path.write_text(text)
    return path
