"""The metrics bar chart of a set of runs: one panel per metric, one bar per run.

Drawn from plain rows (:class:`BarRow`: a label, a status and the run's summary), so
that the comparison study (``metrics_bar.png``) and the page of a folder of runs draw
it alike; matplotlib is imported only when a chart is drawn.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from cosim.metrics import METRIC_UNITS, missing_metric_word
from cosim.report.labels import metric_title, typeset_unit, with_unit

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["BAR_METRICS", "SAME_VALUE_RTOL", "BarRow", "common_value", "label_colors", "metrics_bar_figure"]


@dataclass(frozen=True)
class BarRow:
    """One run of a bar chart.

    Attributes
    ----------
    label : str
        The run's name on the chart (a method, a run folder).
    status : str
        ``"completed"``, or how the run ended (shown beside the label).
    summary : mapping
        The run's metrics (summary.json).
    failure : str or None
        Why the run failed, if it did: the note of its missing metrics.
    notes : mapping of str to str
        Why a metric is missing (summary.json's ``metric_notes``).
    """

    label: str
    status: str
    summary: Mapping[str, Any]
    failure: str | None = None
    notes: Mapping[str, str] = field(default_factory=dict)


def label_colors(labels: Sequence[str]) -> dict[str, Any]:
    """A distinct colour per label, in order (tab20's ten hues first, then their light shades)."""
    from matplotlib import colormaps

    cmap = colormaps["tab20"]
    # tab20's even entries are ten distinct hues; the odd ones (their light shades) come after
    order = [cmap(i) for i in range(0, 20, 2)] + [cmap(i) for i in range(1, 20, 2)]
    return {m: order[i % len(order)] for i, m in enumerate(labels)}


#: Characters per line of the bar chart's notes (12 in of "small" text hold about 200).
_NOTE_CHARS = 170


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


#: Values closer than this (relative to the largest magnitude) are one value to a chart:
#: bars or points 0.5 % apart look the same, and the panel says nothing.
SAME_VALUE_RTOL = 5e-3


def common_value(values: Sequence[Any]) -> float | None:
    """The value every finite number of ``values`` shares (within :data:`SAME_VALUE_RTOL`
    of the largest magnitude), when there are at least two; else None.

    A panel of such values carries no information (e.g. the largest |e_theta| of runs
    from the same initial state: the initial error, 0.34 rad, for every controller).
    """
    finite = [float(v) for v in values if isinstance(v, (int, float)) and math.isfinite(v)]
    if len(finite) < 2:
        return None
    spread, scale = max(finite) - min(finite), max(abs(v) for v in finite)
    return finite[0] if spread <= SAME_VALUE_RTOL * scale else None


def _missing_reasons(name: str, rows: Sequence[BarRow]) -> dict[str, list[str]]:
    """Reason -> labels, for the rows whose metric ``name`` is missing."""
    reasons: dict[str, list[str]] = {}
    for row in rows:
        word = missing_metric_word(name, row.summary.get(name))
        if word:
            note = (row.notes or {}).get(name) or (
                f"the run failed ({row.failure})" if row.status != "completed" and row.failure else word
            )
            reasons.setdefault(note, []).append(row.label)
    return reasons


def metrics_bar_figure(name: str, rows: Sequence[BarRow]) -> Figure:
    """The bar chart of :data:`BAR_METRICS` of every row, one bar per row in each panel
    (a matplotlib ``Figure``, not yet drawn); ``name`` (a scenario, a group of runs) is
    in its title.

    Panel titles are the readable metric names with typeset units (N²·s). A metric
    missing for some methods shows its word ("n/a", "not converged") in place of the
    bar; a metric missing for every method gets no panel, nor does a metric with the
    same value for every method (:func:`common_value`: the largest |e_theta| of runs
    from one initial state is its initial error). Either way the reasons
    (summary.json's ``metric_notes``) or the common value are written under the chart.
    """
    from matplotlib.figure import Figure
    from matplotlib.layout_engine import ConstrainedLayoutEngine
    from matplotlib.ticker import MaxNLocator

    records = list(rows)
    colors = label_colors([r.label for r in records])

    def label(row: BarRow) -> str:
        return row.label + ("" if row.status == "completed" else f" ({row.status})")

    present = [m for m in BAR_METRICS if any(not missing_metric_word(m, r.summary.get(m)) for r in records)]
    # a panel of one value for every method says nothing: left out, its value said under the chart
    same = {m: common_value([r.summary.get(m) for r in records]) for m in present}
    shown = [m for m in present if same[m] is None]
    # One note per (methods, reason), naming every metric it holds for (a failed method's
    # reason would otherwise repeat for each metric), wrapped here: matplotlib's own
    # wrap=True re-wraps word by word on every draw, seconds for a long failure reason.
    grouped: dict[tuple[str, str], list[str]] = {}
    for metric in BAR_METRICS:
        for reason, methods in _missing_reasons(metric, records).items():
            who = "every method" if len(methods) == len(records) else ", ".join(methods)
            grouped.setdefault((who, reason), []).append(
                f"{metric_title(metric)}{'' if metric in shown else ' (no panel)'}"
            )
    for metric in present:
        value = same[metric]
        if value is not None:
            unit = typeset_unit(METRIC_UNITS[metric])
            grouped.setdefault(
                ("every method", f"the same value, {value:.3g}{f' {unit}' if unit else ''}: a panel would say nothing"),
                [],
            ).append(f"{metric_title(metric)} (no panel)")
    footnotes = [
        line
        for (who, reason), names in grouped.items()
        for line in textwrap.wrap(f"{', '.join(names)}: {who}: {reason}", width=_NOTE_CHARS, subsequent_indent="    ")
    ]
    ncols = max(1, min(4, math.ceil(len(shown) / 2))) if shown else 1
    nrows = max(1, math.ceil(len(shown) / ncols))
    height = 0.5 * len(records) * nrows + 3.0 + 0.18 * len(footnotes)
    fig = Figure(figsize=(12.0, height), layout="constrained")
    fig.suptitle(f"Metrics of every method ({name})")
    if not shown:
        fig.text(0.5, 0.6, "no metric could be computed for any method", ha="center")
    else:
        axes = fig.subplots(nrows, ncols, sharey=True, squeeze=False).ravel()
        for ax in axes[len(shown) :]:
            ax.remove()  # no empty panels
        positions = list(range(len(records)))
        # the grid's last row may have more panels than metrics (removed above)
        for ax, metric in zip(axes, shown, strict=False):
            values = [record.summary.get(metric) for record in records]
            words = [missing_metric_word(metric, value) for value in values]
            heights = [
                0.0 if word or value is None else float(value) for value, word in zip(values, words, strict=True)
            ]
            ax.barh(positions, heights, color=[colors[r.label] for r in records])
            positive = [height for height, word in zip(heights, words, strict=True) if not word and height > 0]
            if positive and max(positive) / min(positive) > 100:
                ax.set_xscale("log")
            else:
                # at most 4 ticks, and small or large values as a x10^n offset: the labels of a
                # 0.001-spaced axis (rmse_ss_e_theta) run into each other otherwise
                ax.xaxis.set_major_locator(MaxNLocator(nbins=4))
                ax.ticklabel_format(axis="x", style="sci", scilimits=(-2, 4), useMathText=True)
            for pos, word in zip(positions, words, strict=True):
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
            ax.set_title(with_unit(metric_title(metric), METRIC_UNITS[metric]), fontsize="medium")
            ax.grid(True, axis="x", alpha=0.3)
        for row in range(nrows):
            axes[row * ncols].set_yticks(positions, [label(r) for r in records])
        axes[0].invert_yaxis()
    if footnotes:
        fig.text(0.01, 0.005, "Not drawn:\n" + "\n".join(footnotes), fontsize="small", va="bottom", ha="left")
        bottom = min(0.5, 0.02 + 0.17 * (len(footnotes) + 1) / height)  # room for the notes (inches -> fraction)
        engine = fig.get_layout_engine()
        assert isinstance(engine, ConstrainedLayoutEngine)  # the figure is made with layout="constrained"
        engine.set(rect=(0.0, bottom, 1.0, 1.0 - bottom))
    return fig
