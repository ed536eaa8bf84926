"""Looking at results: re-plot and overlay result folders, one-file HTML reports.

* :func:`find_run_folders`, :func:`load_run_folder` (:mod:`cosim.report.folders`):
  any folder holding ``timeseries.csv`` and ``metadata.json`` is a run folder; a
  folder of run folders (``cosim compare``, sweeps) is searched recursively; a folder
  holding ``sweep.json`` is a sweep's (:func:`is_sweep_folder`).
* :func:`plot_columns`, :func:`decimate_minmax`, :func:`save_figure_as`
  (:mod:`cosim.report.plot`): the common look of every figure, lines thinned to what
  the pixels can show, deterministic SVG.
* :func:`diff_runs` (:mod:`cosim.report.diff`): the largest difference per column.
* :func:`write_report` (:mod:`cosim.report.pages`): ``report.html`` of a run
  (:mod:`cosim.report.run_page`) or a folder of runs (:mod:`cosim.report.collection_page`),
  made of the page kit :mod:`cosim.report.page_kit`; the metrics bar chart is
  :mod:`cosim.report.bars`. A sweep's page is :mod:`cosim.sweep.page`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cosim.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from cosim.report.diff import ColumnDifference, diff_runs
    from cosim.report.folders import RunFolder, find_run_folders, is_sweep_folder, load_run_folder, resolve_columns
    from cosim.report.pages import write_report
    from cosim.report.plot import FIGURE_FORMATS, decimate_minmax, plot_columns, save_figure_as

# Each name is imported from its module on first use (PEP 562): every cosim command
# builds the whole parser, whose figure options read cosim.report.plot's defaults,
# and should not pay for the report modules' imports (most of a second).
_HOMES = {
    "ColumnDifference": "diff",
    "diff_runs": "diff",
    "RunFolder": "folders",
    "find_run_folders": "folders",
    "is_sweep_folder": "folders",
    "load_run_folder": "folders",
    "resolve_columns": "folders",
    "write_report": "pages",
    "FIGURE_FORMATS": "plot",
    "decimate_minmax": "plot",
    "plot_columns": "plot",
    "save_figure_as": "plot",
}


__getattr__ = lazy_exports(__name__, _HOMES)


__all__ = [
    "FIGURE_FORMATS",
    "ColumnDifference",
    "RunFolder",
    "decimate_minmax",
    "diff_runs",
    "find_run_folders",
    "is_sweep_folder",
    "load_run_folder",
    "plot_columns",
    "resolve_columns",
    "save_figure_as",
    "write_report",
]
