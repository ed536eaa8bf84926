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
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.metrics import METRIC_UNITS, missing_metric_word
from cosim.report.plot import save_figure_as
from cosim.result_folder import read_status
from cosim.study.methods import COMPARISON_METHODS

#: Characters per line of the bar chart's notes (12 in of "small" text hold about 200).
_NOTE_CHARS = 170

if TYPE_CHECKING:
    from cosim.study.runner import RunRecord


def _read_columns(record: RunRecord, columns: Sequence[str]):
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


def _method_colors(methods: Sequence[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab20"]
    # tab20's even entries are ten distinct hues; the odd ones (their light shades) come after
    order = [cmap(i) for i in range(0, 20, 2)] + [cmap(i) for i in range(1, 20, 2)]
    return {m: order[i % len(order)] for i, m in enumerate(methods)}


def overlay_figures(scenario_name: str, records: Sequence[RunRecord], out_dir: Path) -> list[Path]:
    """Write overlay_errors.png, overlay_control.png and metrics_bar.png of one scenario
    (lines thinned to the pixels: :func:`cosim.report.plot.decimate_minmax`)."""
    from matplotlib.figure import Figure

    from cosim.report.plot import pixel_columns, plot_line

    records = [r for r in records if r.scenario_name == scenario_name]
    colors = _method_colors([r.method_id for r in records])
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
        for ax, column in zip(axes, ("e_d", "e_theta")):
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
    for ax, ylabel in zip(axes, ("e_d (m)", "e_θ (rad)")):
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

    paths.append(save_figure_as(metrics_bar_figure(scenario_name, records), out_dir / "metrics_bar.png"))
    return paths


#: Metrics of the bar chart (metrics_bar.png), one panel each.
BAR_METRICS: tuple[str, ...] = (
    "rmse_e_d",
    "rmse_e_theta",
    "rmse_ss_e_theta",
    "max_overshoot_e_theta",
    "t_c",
    "u_max",
    "u_effort",
    "chattering",
)


def _missing_reasons(name: str, records: Sequence[RunRecord]) -> dict[str, list[str]]:
    """Reason -> methods, for the records whose metric ``name`` is missing."""
    reasons: dict[str, list[str]] = {}
    for record in records:
        word = missing_metric_word(name, record.summary.get(name))
        if word:
            note = (record.notes or {}).get(name) or (
                f"the run failed ({record.failure})" if record.status != "completed" and record.failure else word
            )
            reasons.setdefault(note, []).append(record.method_id)
    return reasons


def metrics_bar_figure(scenario_name: str, records: Sequence[RunRecord]):
    """The bar chart of :data:`BAR_METRICS` of every method of one scenario (a matplotlib
    ``Figure``, not yet drawn).

    Panel titles are the readable metric names with typeset units (N²·s). A metric
    missing for some methods shows its word ("n/a", "not converged") in place of the
    bar; a metric missing for every method gets no panel. Either way the reasons
    (summary.json's ``metric_notes``) are written under the chart.
    """
    from matplotlib.figure import Figure
    from matplotlib.layout_engine import ConstrainedLayoutEngine
    from matplotlib.ticker import MaxNLocator

    from cosim.report.labels import metric_title, with_unit

    records = [r for r in records if r.scenario_name == scenario_name]
    colors = _method_colors([r.method_id for r in records])

    def label(record: RunRecord) -> str:
        return record.method_id + ("" if record.status == "completed" else f" ({record.status})")

    shown = [name for name in BAR_METRICS if any(not missing_metric_word(name, r.summary.get(name)) for r in records)]
    # One note per (methods, reason), naming every metric it holds for (a failed method's
    # reason would otherwise repeat for each metric), wrapped here: matplotlib's own
    # wrap=True re-wraps word by word on every draw, seconds for a long failure reason.
    grouped: dict[tuple[str, str], list[str]] = {}
    for name in BAR_METRICS:
        for reason, methods in _missing_reasons(name, records).items():
            who = "every method" if len(methods) == len(records) else ", ".join(methods)
            grouped.setdefault((who, reason), []).append(
                f"{metric_title(name)}{'' if name in shown else ' (no panel)'}"
            )
    footnotes = [
        line
        for (who, reason), names in grouped.items()
        for line in textwrap.wrap(f"{', '.join(names)}: {who}: {reason}", width=_NOTE_CHARS, subsequent_indent="    ")
    ]
    ncols = max(1, min(4, math.ceil(len(shown) / 2))) if shown else 1
    nrows = max(1, math.ceil(len(shown) / ncols))
    height = 0.5 * len(records) * nrows + 3.0 + 0.18 * len(footnotes)
    fig = Figure(figsize=(12.0, height), layout="constrained")
    fig.suptitle(f"Metrics of every method ({scenario_name})")
    if not shown:
        fig.text(0.5, 0.6, "no metric could be computed for any method", ha="center")
    else:
        axes = fig.subplots(nrows, ncols, sharey=True, squeeze=False).ravel()
        for ax in axes[len(shown) :]:
            ax.remove()  # no empty panels
        positions = list(range(len(records)))
        for ax, name in zip(axes, shown):
            values = [record.summary.get(name) for record in records]
            words = [missing_metric_word(name, value) for value in values]
            heights = [0.0 if word or value is None else float(value) for value, word in zip(values, words)]
            ax.barh(positions, heights, color=[colors[r.method_id] for r in records])
            positive = [height for height, word in zip(heights, words) if not word and height > 0]
            if positive and max(positive) / min(positive) > 100:
                ax.set_xscale("log")
            else:
                # at most 4 ticks, and small or large values as a x10^n offset: the labels of a
                # 0.001-spaced axis (rmse_ss_e_theta) run into each other otherwise
                ax.xaxis.set_major_locator(MaxNLocator(nbins=4))
                ax.ticklabel_format(axis="x", style="sci", scilimits=(-2, 4), useMathText=True)
            for pos, word in zip(positions, words):
                if word:
                    ax.text(
                        0.02,
                        pos,
                        f"{word} (see below)",
                        va="center",
                        transform=ax.get_yaxis_transform(),
                        fontsize="small",
                        color="0.35",
                    )
            ax.set_title(with_unit(metric_title(name), METRIC_UNITS[name]), fontsize="medium")
            ax.grid(True, axis="x", alpha=0.3)
        for row in range(nrows):
            axes[row * ncols].set_yticks(positions, [label(r) for r in records])
        axes[0].invert_yaxis()
    if footnotes:
        fig.text(0.01, 0.005, "Missing values:\n" + "\n".join(footnotes), fontsize="small", va="bottom", ha="left")
        bottom = min(0.5, 0.02 + 0.17 * (len(footnotes) + 1) / height)  # room for the notes (inches -> fraction)
        engine = fig.get_layout_engine()
        assert isinstance(engine, ConstrainedLayoutEngine)  # the figure is made with layout="constrained"
        engine.set(rect=(0.0, bottom, 1.0, 1.0 - bottom))
    return fig
