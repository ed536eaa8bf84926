"""Where the project's compiled artefacts are cached and how their builds are serialised.

Shared by every builder in the project: the C libraries (the controller's core and
cosim's, :mod:`controller.native_build`) and the plant FMUs (:mod:`cosim.plant_fmu.build`).
Nothing here runs a compiler.

- :func:`user_cache_dir`: the distribution's per-user cache folder;
- :func:`exclusive_lock`: an advisory file lock, so that concurrent processes build
  one artefact once;
- :func:`add_prebuilt_dir` / :func:`prebuilt_dirs`: read-only folders searched for
  ready builds first (an exported controller FMU carries the builds of the machine it
  was exported on).
"""

from __future__ import annotations

import contextlib
import os
import platform
from collections.abc import Iterator
from pathlib import Path

__all__ = ["DISTRIBUTION", "add_prebuilt_dir", "exclusive_lock", "prebuilt_dirs", "user_cache_dir"]

#: Distribution name: the folder name of the user cache.
DISTRIBUTION = "cartpendulum-cosim"

#: Folders searched for ready builds before a builder's own folder (:func:`add_prebuilt_dir`).
_PREBUILT_DIRS: list[Path] = []


def user_cache_dir() -> Path:
    """The distribution's user cache (``$XDG_CACHE_HOME/cartpendulum-cosim``, ``%LOCALAPPDATA%``
    on Windows, ``~/Library/Caches`` on macOS); also where installed FMU builds go.

    Returns
    -------
    pathlib.Path
        The folder (it may not exist yet).
    """
    if platform.system() == "Windows":
        base = os.environ.get("LOCALAPPDATA") or str(Path.home() / "AppData" / "Local")
    elif platform.system() == "Darwin":
        base = str(Path.home() / "Library" / "Caches")
    else:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / DISTRIBUTION


@contextlib.contextmanager
def exclusive_lock(lock_path: Path) -> Iterator[None]:
    """Hold an exclusive advisory lock on ``lock_path`` (no-op where fcntl is missing).

    Parameters
    ----------
    lock_path : pathlib.Path
        The lock file; created if missing, never removed. Its folder must exist.
    """
    try:
        import fcntl
    except ImportError:  # Windows: builds are not serialised
        yield
        return
    with lock_path.open("a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def add_prebuilt_dir(folder: str | os.PathLike[str]) -> None:
    """Search ``folder`` for ready builds (``<name>-<key>/<file>``) before a builder's own folder.

    Nothing is ever built or removed there. Each builder decides which of its builds
    fits (its own key); see :meth:`controller.native_build.CLibrary.find_prebuilt`.

    Parameters
    ----------
    folder : str or os.PathLike
        A folder of ready builds (e.g. an exported FMU's ``resources/kernels``).
    """
    path = Path(folder)
    if path not in _PREBUILT_DIRS:
        _PREBUILT_DIRS.append(path)


def prebuilt_dirs() -> list[Path]:
    """The folders given to :func:`add_prebuilt_dir`, in the order given (a copy)."""
    return list(_PREBUILT_DIRS)
