"""Shared fixtures: our CartPendulum FMUs, built once per session (or reused when up to date)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.fmu_build import build_fmu


@pytest.fixture(scope="session")
def fmu2_path() -> Path:
    """The FMI 2.0 CartPendulum FMU (Co-Simulation + Model Exchange)."""
    return build_fmu(2)


@pytest.fixture(scope="session")
def fmu3_path() -> Path:
    """The FMI 3.0 CartPendulum FMU (Co-Simulation + Model Exchange)."""
    return build_fmu(3)
