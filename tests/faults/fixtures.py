"""The fault-case fixture (issues 9 and 14): a faulty test FMU, hostile archives, and a
scenario that uses the faulty FMU as the plant.

Python API (tests import it as ``faults.fixtures``; ``tests/`` is on ``sys.path``):

- :func:`build_faulty_fmu` ``(mode="none", *, fault_time=1.0, slow_ms=0.0, fmi_version=2,
  out_dir=FAULTS_BUILD_DIR) -> Path``: FaultyPlant with one fault mode (:data:`FAULT_MODES`),
  cached under ``build/faults`` by a hash of the sources and the settings.
- :func:`make_archive` ``(kind, out_dir, *, base_fmu=None, entry_size=1 MiB, entries=None)
  -> Path``: one of :data:`ARCHIVE_KINDS`.
- :func:`write_faulty_scenario` ``(fmu_path, path, *, stop=3.0, step=0.01) -> Path``: the
  template ``faulty-plant.toml`` with ``[plant] fmu`` and ``mapping`` made absolute.
- :func:`analytic_states` ``(times, *, x0, u=0, F_dist=0, tau_dist=0, t0=0) -> ndarray``:
  FaultyPlant's exact solution for constant inputs, the reference of the healthy part.

Pytest fixtures (imported by ``tests/conftest.py``, so every test module can use them):
``faulty_fmu`` (a session-scoped factory with :func:`build_faulty_fmu`'s signature, no
``out_dir``), ``faulty_fmu_path`` (the healthy FMI 2.0 FMU, mode ``none``),
``fault_archive`` (a factory ``fault_archive(kind, **sizes) -> Path`` writing into a
temporary folder), ``faulty_scenario`` (a factory ``faulty_scenario(fmu_path, **options)
-> Path`` writing into the test's ``tmp_path``) and ``faulty_mapping_path``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from faults import archives, build
from faults.archives import ARCHIVE_KINDS, ArchiveKindError  # noqa: F401  (public API)
from faults.build import FAULT_MODES, FaultyBuildError  # noqa: F401  (public API)

HERE = build.HERE
#: Builds go under the repository's git-ignored build folder.
FAULTS_BUILD_DIR = HERE.parents[1] / "build" / "faults"
MAPPING_FILE = HERE / "mapping.toml"
SCENARIO_TEMPLATE = HERE / "faulty-plant.toml"

#: FaultyPlant's linear model, x = [d, theta, d_dot, theta_dot], x' = A x + B u
#: (+ F_dist on d_ddot, + tau_dist on theta_ddot); the template's design model.
A_FAULTY = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0]])
B_FAULTY = np.array([0.0, 0.0, 1.0, -1.0])


def build_faulty_fmu(
    mode: str = "none",
    *,
    fault_time: float = 1.0,
    slow_ms: float = 0.0,
    fmi_version: int = 2,
    out_dir: Path = FAULTS_BUILD_DIR,
) -> Path:
    """FaultyPlant packed with the fault mode ``mode``; see :func:`faults.build.build_faulty_fmu`.

    Parameters
    ----------
    mode : str
        One of :data:`FAULT_MODES`.
    fault_time : float
        Simulated time (s): the first doStep whose end reaches it misbehaves, so every
        output at t < fault_time is healthy.
    slow_ms : float
        Mode ``slow``: wall-clock sleep (ms) per doStep from ``fault_time`` on.
    fmi_version : int
        2 or 3 (Co-Simulation).
    out_dir : Path
        Cache folder [``build/faults``].
    """
    return build.build_faulty_fmu(
        mode, fault_time=fault_time, slow_ms=slow_ms, fmi_version=fmi_version, out_dir=out_dir
    )


def make_archive(
    kind: str,
    out_dir: Path,
    *,
    base_fmu: Path | None = None,
    entry_size: int = archives.MIB,
    entries: int | None = None,
) -> Path:
    """Write the hostile archive ``kind`` to ``out_dir/<kind>.fmu``; see :mod:`faults.archives`.

    ``base_fmu`` defaults to the healthy FMI 2.0 FaultyPlant, so the named defect is the
    archive's only one.
    """
    base = build_faulty_fmu("none") if base_fmu is None else Path(base_fmu)
    return archives.make_archive(kind, out_dir, base_fmu=base, entry_size=entry_size, entries=entries)


def write_faulty_scenario(fmu_path: Path, path: Path, *, stop: float = 3.0, step: float = 0.01) -> Path:
    """Write ``faulty-plant.toml`` for the FMU ``fmu_path`` to ``path``; return ``path``.

    The copy keeps the template's comments; ``[plant] fmu`` and ``mapping`` become
    absolute paths, and ``[simulation] stop`` and ``step`` are set (s). Anything else is
    changed as for any scenario, with ``cosim run --set``.
    """
    text = SCENARIO_TEMPLATE.read_text(encoding="utf-8")
    replacements = {
        r'^fmu = "[^"]*"': f"fmu = {_toml_string(Path(fmu_path).resolve())}",
        r'^mapping = "[^"]*"': f"mapping = {_toml_string(MAPPING_FILE)}",
        r"^stop = \S+": f"stop = {float(stop)!r}",
        r"^step = \S+": f"step = {float(step)!r}",
    }
    for pattern, replacement in replacements.items():
        text, count = re.subn(pattern, lambda _m, r=replacement: r, text, count=1, flags=re.MULTILINE)
        if count != 1:
            raise RuntimeError(f"{SCENARIO_TEMPLATE}: no line matches {pattern!r}")
    path = Path(path)
    path.write_text(text, encoding="utf-8")
    return path


def _toml_string(path: Path) -> str:
    return '"' + str(path).replace("\\", "\\\\").replace('"', '\\"') + '"'


def analytic_states(
    times, *, x0, u: float = 0.0, F_dist: float = 0.0, tau_dist: float = 0.0, t0: float = 0.0
) -> np.ndarray:
    """FaultyPlant's states for constant inputs, in closed form.

    With a = u + F_dist, b = tau_dist - u and tau = t - t0:
    d = d0 + d_dot0 tau + a tau^2 / 2, d_dot = d_dot0 + a tau,
    theta = b + (theta0 - b) cos(tau) + theta_dot0 sin(tau),
    theta_dot = -(theta0 - b) sin(tau) + theta_dot0 cos(tau).

    Parameters
    ----------
    times : array_like
        Times (s).
    x0 : sequence of 4 floats
        [d, theta, d_dot, theta_dot] at t0 (m, rad, m/s, rad/s).
    u, F_dist, tau_dist : float
        Constant inputs (N, N, N.m).

    Returns
    -------
    ndarray, shape (len(times), 4)
        Columns d, theta, d_dot, theta_dot.
    """
    tau = np.asarray(times, dtype=float) - t0
    d0, theta0, d_dot0, theta_dot0 = (float(v) for v in x0)
    a, b = u + F_dist, tau_dist - u
    return np.column_stack(
        [
            d0 + d_dot0 * tau + 0.5 * a * tau**2,
            b + (theta0 - b) * np.cos(tau) + theta_dot0 * np.sin(tau),
            d_dot0 + a * tau,
            -(theta0 - b) * np.sin(tau) + theta_dot0 * np.cos(tau),
        ]
    )


# ------------------------------------------------------------------ pytest fixtures


@pytest.fixture(scope="session")
def faulty_fmu() -> Callable[..., Path]:
    """Factory: ``faulty_fmu(mode, *, fault_time=1.0, slow_ms=0.0, fmi_version=2) -> Path``."""

    def factory(mode: str = "none", *, fault_time: float = 1.0, slow_ms: float = 0.0, fmi_version: int = 2) -> Path:
        return build_faulty_fmu(mode, fault_time=fault_time, slow_ms=slow_ms, fmi_version=fmi_version)

    return factory


@pytest.fixture(scope="session")
def faulty_fmu_path() -> Path:
    """The healthy FaultyPlant (FMI 2.0 CS, mode ``none``)."""
    return build_faulty_fmu("none")


@pytest.fixture(scope="session")
def fault_archive(tmp_path_factory) -> Callable[..., Path]:
    """Factory: ``fault_archive(kind, *, entry_size=1 MiB, entries=None) -> Path``, each call
    in a fresh temporary folder."""

    def factory(kind: str, **sizes) -> Path:
        return make_archive(kind, tmp_path_factory.mktemp(f"archive-{kind}"), **sizes)

    return factory


@pytest.fixture
def faulty_scenario(tmp_path) -> Callable[..., Path]:
    """Factory: ``faulty_scenario(fmu_path, *, stop=3.0, step=0.01, name="faulty-plant.toml")
    -> Path`` writes the scenario into the test's ``tmp_path``."""

    def factory(fmu_path: Path, *, stop: float = 3.0, step: float = 0.01, name: str = "faulty-plant.toml") -> Path:
        return write_faulty_scenario(fmu_path, tmp_path / name, stop=stop, step=step)

    return factory


@pytest.fixture(scope="session")
def faulty_mapping_path() -> Path:
    """``tests/faults/mapping.toml`` (the identity mapping, written out)."""
    return MAPPING_FILE
