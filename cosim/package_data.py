"""Where the data that travels with the package is: FMU sources, shipped scenarios, FMU builds.

The repository holds one copy of each data folder, at the top of the checkout where a
newcomer looks for it:

- ``fmu/`` (``CMakeLists.txt``, ``src/``, ``variables.toml``, ``CartPendulum.mo``) is
  installed as the data-only package ``cosim.fmu_sources``;
- ``scenarios/*.toml`` is installed as the data-only package ``cosim.scenarios``.

The mapping is ``package_dir`` in ``setup.py``. In a checkout (the folder holding our
``pyproject.toml`` next to the ``cosim`` package, as with ``pip install -e .`` or
``PYTHONPATH=<checkout>``) the folders are read in place; installed from a wheel they
are found through :mod:`importlib.resources`. The checkout is preferred so that a
worktree never reads another checkout's files through an editable install's finder.

Built FMUs go to, in this order of precedence:

1. ``$COSIM_FMU_BUILD_DIR`` when set;
2. ``<checkout>/build/fmu`` in a checkout (git-ignored, removed by ``make clean``);
3. the user cache of an installed package: ``$XDG_CACHE_HOME/cartpendulum-cosim/fmu``
   (default ``~/.cache/cartpendulum-cosim/fmu``; ``%LOCALAPPDATA%`` on Windows,
   ``~/Library/Caches`` on macOS), since site-packages may be read-only.

``cosim scenarios`` lists the shipped scenarios; ``cosim run NAME`` runs the shipped
scenario ``NAME`` when no file of that name exists (:func:`resolve_scenario_argument`).
"""

from __future__ import annotations

import difflib
import importlib.resources
import os
import tomllib
from pathlib import Path

from controller.build_cache import user_cache_dir
from cosim.errors import CosimError

#: Distribution name, also the folder name of the user cache.
DISTRIBUTION = "cartpendulum-cosim"
#: Environment variable that overrides where FMUs are built.
BUILD_DIR_VARIABLE = "COSIM_FMU_BUILD_DIR"
_FMU_PACKAGE = "cosim.fmu_sources"
_SCENARIO_PACKAGE = "cosim.scenarios"


class DataNotFoundError(CosimError):
    """A shipped data folder or scenario is missing (broken install or unknown name)."""

    exit_code = 2


def checkout_root() -> Path | None:
    """The repository checkout this ``cosim`` package lives in, or None when installed."""
    root = Path(__file__).resolve().parents[1]
    pyproject = root / "pyproject.toml"
    try:
        text = pyproject.read_text(encoding="utf-8")
    except OSError:
        return None
    return root if f'name = "{DISTRIBUTION}"' in text else None


def _data_folder(package: str, checkout_folder: str, marker: str) -> Path:
    root = checkout_root()
    if root is not None and (root / checkout_folder / marker).is_file():
        return root / checkout_folder
    try:
        # A data-only package has no __init__.py: files() gives a namespace's MultiplexedPath,
        # whose joinpath() is the real file. Wheels install unzipped, so CMake can read it.
        marker_path = importlib.resources.files(package).joinpath(marker)
    except ModuleNotFoundError:
        marker_path = None
    if not isinstance(marker_path, Path) or not marker_path.is_file():
        raise DataNotFoundError(
            f"the package data {package!r} (the checkout's {checkout_folder}/) is missing: "
            f"expected {marker} in it; reinstall {DISTRIBUTION}"
        )
    return marker_path.parent


def fmu_source_dir() -> Path:
    """The FMU's sources: ``CMakeLists.txt``, ``variables.toml``, ``CartPendulum.mo``, ``src/``."""
    return _data_folder(_FMU_PACKAGE, "fmu", "CMakeLists.txt")


def scenario_dir() -> Path:
    """The folder of the shipped scenario files (``*.toml``)."""
    return _data_folder(_SCENARIO_PACKAGE, "scenarios", "paper-s1.toml")


def fmu_build_root() -> Path:
    """Where FMUs are built and cached (see the module docstring for the order)."""
    override = os.environ.get(BUILD_DIR_VARIABLE)
    if override:
        return Path(override).expanduser().resolve()
    root = checkout_root()
    if root is not None:
        return root / "build" / "fmu"
    return user_cache_dir() / "fmu"


def shipped_scenarios() -> dict[str, Path]:
    """The shipped scenarios, name (file stem) to path, sorted by name."""
    return {path.stem: path for path in sorted(scenario_dir().glob("*.toml"))}


def did_you_mean(name: str | os.PathLike[str]) -> str:
    """``"; did you mean paper-s1?"`` for a misspelt shipped scenario name (the closest
    ones, by :func:`difflib.get_close_matches`), or ``""`` when none is close or the
    argument is a path with a folder (a path is never a shipped name)."""
    path = Path(name)
    if len(path.parts) != 1:
        return ""
    stem = path.name[:-5] if path.name.endswith(".toml") else path.name
    try:
        names = list(shipped_scenarios())
    except DataNotFoundError:  # a broken install: the loader's own message says enough
        return ""
    close = difflib.get_close_matches(stem, names, n=3, cutoff=0.6)
    return f"; did you mean {' or '.join(close)}?" if close else ""


def shipped_scenario(name: str) -> Path:
    """The path of the shipped scenario ``name`` (with or without ``.toml``).

    Raises
    ------
    DataNotFoundError
        No shipped scenario has that name; the message names the closest ones
        ("did you mean ...?") and lists the names there are.
    """
    scenarios = shipped_scenarios()
    stem = name[:-5] if name.endswith(".toml") else name
    if stem not in scenarios:
        raise DataNotFoundError(
            f"{name}: no such scenario file, and no shipped scenario of that name{did_you_mean(name)} "
            f"(shipped: {', '.join(scenarios)})"
        )
    return scenarios[stem]


def resolve_scenario_argument(argument: str | os.PathLike[str]) -> Path:
    """The scenario file a command-line argument names.

    An existing file wins; otherwise a bare name without a folder (``paper-s1`` or
    ``paper-s1.toml``) is a shipped scenario; anything else is returned unchanged so
    the loader reports the missing file.
    """
    path = Path(argument)
    if path.exists() or len(path.parts) != 1:
        return path
    try:
        return shipped_scenario(path.name)
    except DataNotFoundError:
        return path


def scenario_description(path: Path) -> str:
    """The ``[scenario].description`` of a scenario file (or why there is none)."""
    try:
        table = tomllib.loads(path.read_text(encoding="utf-8")).get("scenario", {})
    except (OSError, tomllib.TOMLDecodeError) as exc:
        return f"(unreadable: {exc})"
    return str(table.get("description", "")) or "(no description in the file)"
