"""``report.html`` of a result folder: a run's page or the page of a folder of runs.

A sweep folder's page is the sweep's own (:func:`cosim.sweep.page.write_sweep_page`);
``cosim report DIR`` chooses it for a folder holding ``sweep.json``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.errors import CosimError
from cosim.report.collection_page import write_collection_report
from cosim.report.folders import RunFolder, is_run_folder, is_sweep_folder
from cosim.report.run_page import write_run_report

if TYPE_CHECKING:
    import numpy as np

__all__ = ["write_report"]


def write_report(
    path: str | os.PathLike,
    *,
    figures: bool | None = None,
    data: Mapping[str, np.ndarray] | None = None,
    drawn_figures: Sequence[tuple[str, str, Any]] | None = None,
    runs: Sequence[Path | RunFolder] | None = None,
) -> Path:
    """Write ``path/report.html`` for a run folder or a folder of runs; return its path.

    Parameters
    ----------
    path : path-like
        A run folder (timeseries.csv + metadata.json; or metadata.json alone, a run
        that failed before its first row) or a folder holding run folders.
    figures : bool, optional
        Draw the figures; by default as the run's scenario says (``[output].figures``)
        for a run folder, and always for a folder of runs.
    data, drawn_figures
        A run folder's rows and figures as the caller holds them
        (:func:`cosim.report.run_page.write_run_report`).
    runs : sequence of Path or RunFolder, optional
        The runs of a folder of runs, instead of every run folder found below ``path``.

    Raises
    ------
    cosim.errors.CosimError
        No such folder, no run in it, or a sweep folder (its page is
        :func:`cosim.sweep.page.write_sweep_page`, which ``cosim report`` calls).
    """
    root = Path(path)
    if runs is not None:
        return write_collection_report(root, runs=runs, figures=True if figures is None else figures)
    if is_sweep_folder(root):
        raise CosimError(f"{root}: a sweep folder; its report is cosim.sweep.page.write_sweep_page (cosim report DIR)")
    if is_run_folder(root) or (root.is_dir() and (root / "metadata.json").is_file()):
        return write_run_report(root, figures=figures, data=data, drawn_figures=drawn_figures)
    return write_collection_report(root, figures=True if figures is None else figures)
