"""Result folders as written by ``cosim run`` and ``cosim compare`` (and sweeps): found and read.

A *run folder* is any folder holding a time series (``timeseries.csv``,
``timeseries.parquet`` or ``timeseries.mat``: :mod:`cosim.results.formats`) and
``metadata.json`` (``summary.json`` is read when present). A folder that is not one is searched
recursively for run folders (``cosim compare`` writes ``DIR/<scenario>/<method>/``),
so no command needs to know who wrote a folder.
"""

from __future__ import annotations

import difflib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import CosimError
from cosim.results.folder import PREVIOUS, STAGING_PREFIX
from cosim.results.formats import TIMESERIES_FILES, find_timeseries, read_timeseries

RUN_FILES = ("timeseries.csv", "metadata.json")  # a time series of any format stands for the first


@dataclass(frozen=True)
class RunFolder:
    """One run folder, read.

    Attributes
    ----------
    path : Path
    data : dict of str -> numpy array
        The columns of its time series (``time`` first), empty when it has no rows.
    columns : tuple of str
        The column names, in file order.
    metadata : dict
        metadata.json.
    summary : dict
        summary.json, ``{}`` when absent.
    """

    path: Path
    data: Mapping[str, np.ndarray]
    columns: tuple[str, ...]
    metadata: Mapping[str, Any]
    summary: Mapping[str, Any] = field(default_factory=dict)

    @property
    def units(self) -> dict[str, str]:
        """Column -> unit, from metadata.json's ``columns``."""
        info = self.metadata.get("columns") or {}
        return {name: (info.get(name) or {}).get("unit", "") for name in self.columns}

    @property
    def descriptions(self) -> dict[str, str]:
        """Column -> description, from metadata.json's ``columns``."""
        info = self.metadata.get("columns") or {}
        return {name: (info.get(name) or {}).get("description", "") for name in self.columns}

    @property
    def name(self) -> str:
        """The scenario name (metadata), else the folder name."""
        scenario = self.metadata.get("scenario") or {}
        return ((scenario.get("scenario") or {}).get("name")) or self.path.name


#: The file that makes a folder a sweep's (``cosim sweep -o DIR``, :mod:`cosim.sweep.store`).
SWEEP_FILE = "sweep.json"


def is_sweep_folder(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a sweep's folder: it holds ``sweep.json``."""
    return (Path(path) / SWEEP_FILE).is_file()


def is_run_folder(path: str | os.PathLike) -> bool:
    """Whether ``path`` holds a time series (csv, parquet or mat) and ``metadata.json``."""
    return (Path(path) / "metadata.json").is_file() and find_timeseries(path) is not None


def timeseries_path(folder: str | os.PathLike) -> Path:
    """The run folder's time series file (``timeseries.csv`` where there is none, for messages)."""
    return find_timeseries(folder) or Path(folder) / TIMESERIES_FILES["csv"]


def find_run_folders(path: str | os.PathLike) -> list[Path]:
    """``path`` itself if it is a run folder, else every run folder below it, sorted; hidden
    folders (a running run's ``.partial-*`` staging folder) are not searched.

    Raises
    ------
    cosim.errors.CosimError
        ``path`` does not exist, is not a folder, or holds no run folder.
    """
    root = Path(path)
    if not root.exists():
        raise CosimError(f"result folder {str(root)!r}: no such folder")
    if not root.is_dir():
        raise CosimError(f"result folder {str(root)!r}: not a folder")
    if is_run_folder(root):
        return [root]
    found = []
    without_rows = 0  # folders with metadata.json but no timeseries.csv: a lean sweep's samples
    # os.walk skips a folder that vanishes or cannot be read while it walks (a run's staging
    # folder published meanwhile); hidden folders are not results (``.partial-*`` staging, ``.git``)
    for folder, subfolders, files in os.walk(root):
        subfolders[:] = sorted(name for name in subfolders if not name.startswith("."))
        if "metadata.json" in files:
            # a result folder's previous/: the earlier complete result a failed run set aside
            subfolders[:] = [name for name in subfolders if name != PREVIOUS]
        if is_run_folder(folder) and not _set_aside(Path(folder), root):
            found.append(Path(folder))
        elif "metadata.json" in files:
            without_rows += 1
    found.sort()
    if not found:
        hint = (
            f"; {without_rows} folder(s) below it hold metadata.json but no timeseries.csv "
            "(cosim sweep keeps none unless run with --timeseries failed or all)"
            if without_rows
            else ""
        )
        raise CosimError(
            f"result folder {str(root)!r}: holds no run (a folder with a time series and metadata.json), "
            f"neither itself nor below it{hint}"
        )
    return found


def _set_aside(folder: Path, root: Path) -> bool:
    """Whether ``folder`` (below ``root``) is not a run of its own: inside a run's staging folder
    (``.partial-*``: a run that has not ended, or was killed) or a result folder's ``previous/``
    (an earlier complete result kept when a later run failed; :mod:`cosim.results.folder`)."""
    for inside in [folder, *folder.parents]:
        if inside == root:
            return False
        if inside.name.startswith(STAGING_PREFIX) or (
            inside.name == PREVIOUS and (inside.parent / "metadata.json").is_file()
        ):
            return True
    return False


def _read_json(path: Path) -> dict:
    try:
        with open(path, encoding="utf-8") as handle:
            return json.load(handle)
    except FileNotFoundError:
        return {}
    except (OSError, ValueError) as exc:
        raise CosimError(f"{path}: cannot be read as JSON: {exc}") from None


def load_run_folder(
    path: str | os.PathLike, *, data: Mapping[str, np.ndarray] | None = None, read_timeseries: bool = True
) -> RunFolder:
    """Read a run folder.

    Parameters
    ----------
    path : path-like
        The run folder.
    data : mapping of column name to array, optional
        The time series as the caller already holds it (the run that has just written
        the folder): used instead of reading timeseries.csv back.
    read_timeseries : bool
        False leaves the time series out (``data`` empty, ``columns`` from
        metadata.json's ``column_order``): for a report without figures.

    Raises
    ------
    cosim.errors.CosimError
        Not a run folder, or a file that cannot be read (the message names it).
    """
    folder = Path(path)
    if not is_run_folder(folder):
        missing = [name for name in RUN_FILES if not (folder / name).is_file()]
        if "timeseries.csv" in missing and find_timeseries(folder) is not None:
            missing.remove("timeseries.csv")
        elif "timeseries.csv" in missing:
            missing[missing.index("timeseries.csv")] = "timeseries.csv (or .parquet, .mat)"
        raise CosimError(f"result folder {str(folder)!r}: not a run folder (missing {', '.join(missing)})")
    metadata = _read_json(folder / "metadata.json")
    summary = _read_json(folder / "summary.json")
    if data is not None:
        columns = dict(data)
    elif read_timeseries:
        columns = _read_timeseries(timeseries_path(folder))
    else:
        columns = {}
    header = tuple(columns) if columns else tuple(metadata.get("column_order") or ())
    return RunFolder(path=folder, data=columns, columns=header, metadata=metadata, summary=summary)


def _read_timeseries(path: Path) -> dict[str, np.ndarray]:
    try:
        return read_timeseries(path)
    except ValueError as exc:
        raise CosimError(f"{path}: {exc}") from None


def resolve_columns(requested: Sequence[str], available: Sequence[str], *, source: str) -> list[str]:
    """Check column names against those of a run; CosimError with the closest matches otherwise."""
    for name in requested:
        if name not in available:
            close = difflib.get_close_matches(name, available, n=4, cutoff=0.5)
            hint = f"; closest: {', '.join(close)}" if close else ""
            raise CosimError(f"{source}: no column {name!r}{hint}; columns: {', '.join(available)}")
    return list(requested)


def default_columns(columns: Sequence[str], data: Mapping[str, np.ndarray]) -> list[str]:
    """The columns drawn when none are named: the tracking errors and the inputs that exist."""
    preferred = [c for c in ("e_d", "e_theta", "u", "u_tilde") if c in columns]
    if preferred:
        return preferred
    return [c for c in columns if c != "time" and np.any(np.isfinite(data[c]))][:4]
