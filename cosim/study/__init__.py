"""The comparison study: every method on the same plant FMU, scenarios and metric code.

``cosim compare SCENARIO.toml [...] -o DIR`` runs each method of
:data:`COMPARISON_METHODS` on each scenario, one :func:`cosim.run.scenario_run.run_scenario` call
per (scenario, method), each in its own run folder ``DIR/<scenario>/<method>/``
(timeseries.csv, metadata.json, summary.json, figures), and writes
``DIR/comparison.csv``, ``DIR/comparison.md``, ``DIR/comparison.json``,
``DIR/report.html`` and, per scenario, ``DIR/<scenario>/overlay_errors.png``,
``overlay_control.png`` and ``metrics_bar.png``.

One role per module:

:mod:`cosim.study.methods`
    The method registry (:data:`COMPARISON_METHODS`), :func:`select_methods`,
    :func:`method_scenario`.
:mod:`cosim.study.records`
    :class:`RunTask`, :class:`RunRecord`, :class:`ComparisonResult`.
:mod:`cosim.study.runner`
    One cell (:func:`run_one`), the pool of
    isolated runners and the ``--no-isolation`` path, and :func:`run_comparison`,
    which orchestrates them and writes the files.
:mod:`cosim.study.tables`
    The cells of comparison.csv and the Markdown tables.
:mod:`cosim.study.figures`
    The overlay figures, and the metrics bar chart (:mod:`cosim.report.bars`).
:mod:`cosim.study.readme`
    The results block of docs/comparison.md (:func:`update_results_page`; a README: :func:`update_readme`).

The names below are the package's public interface; the command line is in
:mod:`cosim.cli.parser` (``cosim compare``).
"""

from __future__ import annotations

from cosim.report.bars import BAR_METRICS, metrics_bar_figure
from cosim.study.figures import overlay_figures
from cosim.study.methods import COMPARISON_METHODS, METHOD_IDS, ComparisonMethod, method_scenario, select_methods
from cosim.study.readme import (
    README_BEGIN,
    README_END,
    readme_block,
    replace_readme_block,
    update_readme,
    update_results_page,
)
from cosim.study.records import ComparisonResult, RunRecord, RunTask
from cosim.study.runner import (
    run_comparison,
    run_one,
    run_tasks_isolated,
    run_tasks_unisolated,
)
from cosim.study.tables import (
    CSV_COLUMNS,
    GAIN_KEYS,
    MARKDOWN_METRICS,
    PAPER_TABLE2_ROW,
    csv_row,
    csv_text,
    gains_of,
    markdown_tables,
    metric_cell,
)

__all__ = [
    "BAR_METRICS",
    "COMPARISON_METHODS",
    "CSV_COLUMNS",
    "GAIN_KEYS",
    "MARKDOWN_METRICS",
    "METHOD_IDS",
    "PAPER_TABLE2_ROW",
    "README_BEGIN",
    "README_END",
    "ComparisonMethod",
    "ComparisonResult",
    "RunRecord",
    "RunTask",
    "csv_row",
    "csv_text",
    "gains_of",
    "markdown_tables",
    "method_scenario",
    "metric_cell",
    "metrics_bar_figure",
    "overlay_figures",
    "readme_block",
    "replace_readme_block",
    "run_comparison",
    "run_one",
    "run_tasks_isolated",
    "run_tasks_unisolated",
    "select_methods",
    "update_readme",
    "update_results_page",
]
