"""The comparison study's figures, per scenario: every method on one set of axes.

``overlay_errors.png``
    e_d and e_theta of every method on one time axis (ablations dashed).
``overlay_control.png``
    Their control inputs, over the whole run and the first 5 s.
``metrics_bar.png``
    A bar chart of :data:`BAR_METRICS`, with the reasons of missing values written under it.

The lines are thinned to the pixels (:func:`cosim.report.plot.decimate_minmax`);
matplotlib is imported only when a figure is drawn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.report.bars import BarRow, label_colors, metrics_bar_figure
from cosim.report.plot import save_figure_as
from cosim.results.folder import read_status
from cosim.study.methods import COMPARISON_METHODS
from cosim.study.records import RunRecord

if TYPE_CHECKING:
    from pandas import DataFrame


def _read_columns(record: RunRecord, columns: Sequence[str]) -> DataFrame | None:
    path = Path(record.run_dir) / "timeseries.csv"
    if not path.is_file():
        return None
    if record.status != "completed" and read_status(record.run_dir) == "completed":
        return None  # a cell that failed before stepping leaves its folder as it was: an earlier run's rows
    import pandas as pd

    try:
        return pd.read_csv(path, usecols=list(columns))
    except (ValueError, OSError, pd.errors.ParserError):
        return None


def overlay_figures(scenario_name: str, records: Sequence[RunRecord], out_dir: Path) -> list[Path]:
    """Write overlay_errors.png, overlay_control.png and metrics_bar.png of one scenario
    (lines thinned to the pixels: :func:`cosim.report.plot.decimate_minmax`)."""
    from matplotlib.figure import Figure

    from cosim.report.plot import pixel_columns, plot_line

    records = [r for r in records if r.scenario_name == scenario_name]
    colors = label_colors([r.method_id for r in records])
    groups = {m.id: m.group for m in COMPARISON_METHODS}
    # ablations dashed: they mostly lie on top of the method they ablate
    styles = {r.method_id: ("--" if groups.get(r.method_id) == "ablation" else "-") for r in records}
    data = {r.method_id: _read_columns(r, ("time", "e_d", "e_theta", "u")) for r in records}
    paths = []

    def label(record: RunRecord) -> str:
        return record.method_id + ("" if record.status == "completed" else f" ({record.status})")

    fig = Figure(figsize=(9.0, 8.0), layout="constrained")
    n_bins = pixel_columns(fig, dpi=110)
    axes = fig.subplots(2, 1, sharex=True)
    fig.suptitle(f"Tracking errors of every method ({scenario_name})")
    for record in records:
        frame = data[record.method_id]
        if frame is None:
            continue
        for ax, column in zip(axes, ("e_d", "e_theta"), strict=True):
            plot_line(
                ax,
                frame["time"],
                frame[column],
                n_bins=n_bins,
                lw=0.9,
                ls=styles[record.method_id],
                color=colors[record.method_id],
                label=label(record),
            )
    for ax, ylabel in zip(axes, ("e_d (m)", "e_θ (rad)"), strict=True):
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", fontsize="small", ncols=3)
    axes[-1].set_xlabel("time (s)")
    paths.append(save_figure_as(fig, out_dir / "overlay_errors.png"))

    fig = Figure(figsize=(9.0, 8.0), layout="constrained")
    axes = fig.subplots(2, 1)
    fig.suptitle(f"Control input u of every method ({scenario_name})")

    # the most chattering inputs are drawn first, so they do not hide the others
    def _chattering(record: RunRecord) -> float:
        value = record.summary.get("chattering")
        return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else 0.0

    ranked = sorted(records, key=_chattering, reverse=True)
    layer = {r.method_id: 2.0 + 0.01 * i for i, r in enumerate(ranked)}
    for record in records:
        frame = data[record.method_id]
        if frame is None:
            continue
        color, style = colors[record.method_id], styles[record.method_id]
        z = layer[record.method_id]
        plot_line(
            axes[0],
            frame["time"],
            frame["u"],
            n_bins=n_bins,
            lw=0.8,
            ls=style,
            color=color,
            label=label(record),
            zorder=z,
        )
        early = frame["time"] <= frame["time"].iloc[0] + 5.0
        plot_line(
            axes[1], frame["time"][early], frame["u"][early], n_bins=n_bins, lw=0.8, ls=style, color=color, zorder=z
        )
    axes[0].set_title("whole run", fontsize="medium")
    axes[1].set_title("first 5 s", fontsize="medium")
    for ax in axes:
        ax.set_ylabel("u (N)")
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", fontsize="small", ncols=3)
    paths.append(save_figure_as(fig, out_dir / "overlay_control.png"))

    rows = [BarRow(r.method_id, r.status, r.summary, r.failure, r.notes) for r in records]
    paths.append(save_figure_as(metrics_bar_figure(scenario_name, rows), out_dir / "metrics_bar.png"))
    return paths
