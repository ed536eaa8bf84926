"""The comparison study's figures, per scenario: every method on one set of axes.

``overlay_errors.png``
    e_d and e_theta as small multiples (:func:`small_multiples_figure`): one small
    pair of panels per method, every panel on the same axes, the proposed
    controller drawn in grey in each for reference. On one set of axes, 13 methods
    were a tangle in which several curves lie exactly on top of each other.
``overlay_control.png``
    Their control inputs, over the whole run and the first 5 s.
``metrics_bar.png``
    A bar chart of :data:`BAR_METRICS`, with the reasons of missing values written under it.

The lines are thinned to the pixels (:func:`cosim.report.plot.decimate_minmax`);
matplotlib is imported only when a figure is drawn.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.report.bars import BarRow, label_colors, metrics_bar_figure
from cosim.report.plot import save_figure_as
from cosim.results.folder import read_status
from cosim.study.methods import COMPARISON_METHODS
from cosim.study.records import RunRecord

if TYPE_CHECKING:
    from matplotlib.figure import Figure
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


#: The method drawn in grey in every panel of the small multiples (the paper's controller
#: with the paper's gains); without it, the first method of the "proposed" group.
REFERENCE_METHOD = "proposed-paper-H"
#: Methods per row of the small multiples.
SMALL_MULTIPLE_COLUMNS = 4


def small_multiples_figure(
    scenario_name: str, records: Sequence[RunRecord], data: Mapping[str, DataFrame | None]
) -> Figure:
    """e_d (m) and e_theta (rad) of every method, one small pair of panels per method.

    Every e_d panel has the same axes, and every e_theta panel: the eye compares
    shapes and sizes across panels. The time axis shows the transient, from the first
    row until every method's errors stay within 5 % of their largest magnitude
    (:func:`cosim.report.run_figures.transient_end`, the latest over the methods); the
    whole run of u is in ``overlay_control.png``. The :data:`REFERENCE_METHOD`'s errors
    (else those of the first method of the "proposed" group) are drawn in grey in
    every other method's panels. A method without rows (failed
    before stepping) keeps its panel, with its status written in it.
    """
    from matplotlib.figure import Figure

    from cosim.report.plot import pixel_columns, plot_line
    from cosim.report.run_figures import transient_end

    ncols = max(1, min(SMALL_MULTIPLE_COLUMNS, len(records)))
    nrows = max(1, math.ceil(len(records) / ncols))
    fig = Figure(figsize=(3.0 * ncols + 0.6, 2.9 * nrows + 0.9), layout="constrained")
    grid = fig.subplots(2 * nrows, ncols, sharex=True, squeeze=False)
    frames = {m: f for m, f in data.items() if f is not None and len(f) >= 2}
    ends = [
        transient_end(frame["time"].to_numpy(), [frame["e_d"].to_numpy(), frame["e_theta"].to_numpy()])
        for frame in frames.values()
    ]
    start = min((float(frame["time"].iloc[0]) for frame in frames.values()), default=0.0)
    window = max(ends, default=start + 1.0)
    groups = {m.id: m.group for m in COMPARISON_METHODS}
    candidates = [REFERENCE_METHOD] + [r.method_id for r in records if groups.get(r.method_id) == "proposed"]
    reference_id = next((m for m in candidates if m in frames), None)
    reference = frames.get(reference_id) if reference_id is not None else None
    fig.suptitle(
        f"Tracking errors of every method ({scenario_name}): the first {window - start:.3g} s"
        + (f", {reference_id} in grey in each panel" if reference_id is not None else "")
    )
    n_bins = pixel_columns(fig, dpi=110) // ncols
    limits: dict[str, list[float]] = {"e_d": [], "e_theta": []}
    for frame in frames.values():
        early = frame[frame["time"] <= window]
        for column in limits:
            limits[column] += [float(early[column].min()), float(early[column].max())]
    for index, record in enumerate(records):
        row, col = divmod(index, ncols)
        frame = frames.get(record.method_id)
        for offset, (column, ylabel) in enumerate((("e_d", "e_d (m)"), ("e_theta", "e_θ (rad)"))):
            ax = grid[2 * row + offset, col]
            if reference is not None and record.method_id != reference_id:
                early = reference[reference["time"] <= window]
                plot_line(ax, early["time"], early[column], n_bins=n_bins, lw=1.6, color="0.75", gid="reference")
            if frame is not None:
                early = frame[frame["time"] <= window]
                plot_line(ax, early["time"], early[column], n_bins=n_bins, lw=0.9, color="tab:blue")
            elif offset == 0:
                ax.text(0.5, 0.5, f"no rows ({record.status})", ha="center", va="center", transform=ax.transAxes)
            ax.axhline(0.0, color="0.5", lw=0.5)
            ax.grid(True, alpha=0.3)
            finite = [v for v in limits[column] if math.isfinite(v)]
            if finite:
                pad = 0.05 * (max(finite) - min(finite)) or 0.05
                ax.set_ylim(min(finite) - pad, max(finite) + pad)
            if col == 0:
                ax.set_ylabel(ylabel)
            else:
                ax.tick_params(labelleft=False)
            if offset == 0:
                status = "" if record.status == "completed" else f" ({record.status})"
                ax.set_title(record.method_id + status, fontsize="medium")
            if offset == 1 and index + ncols >= len(records):  # the lowest panel of its column
                ax.set_xlabel("time (s)")
                ax.tick_params(labelbottom=True)
    for index in range(len(records), nrows * ncols):  # no empty panels
        row, col = divmod(index, ncols)
        grid[2 * row, col].remove()
        grid[2 * row + 1, col].remove()
    grid[0, 0].set_xlim(start, window)
    return fig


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

    fig = small_multiples_figure(scenario_name, records, data)
    paths.append(save_figure_as(fig, out_dir / "overlay_errors.png"))

    fig = Figure(figsize=(9.0, 8.0), layout="constrained")
    n_bins = pixel_columns(fig, dpi=110)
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
