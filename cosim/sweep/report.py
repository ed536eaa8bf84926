"""What a sweep shows: the robustness table, the figures, and (``--design sobol``) Sobol indices.

Robustness table (``robustness.md``, ``robustness.json``)
    The share of samples that converged (completed with a finite ``t_c``: both
    errors inside their tolerance band from ``t_c`` on), ``t_c`` at the 50th, 90th and
    99th percentiles over the converged samples (numpy's linear interpolation), and
    the worst case: the sample with the largest ``t_c`` (a sample that never
    converged is worse than any that did), with its parameters.
Figures (``figures/``)
    ``ecdf.png``: the ECDFs of ``t_c`` and the steady RMSEs; ``metric_vs_<key>.png``:
    each metric against each numeric swept parameter; ``failures.png``: the samples in
    the plane of the first two parameters, failed ones marked by kind
    (:func:`failure_kinds`). Each is drawn once, for its PNG and for ``report.html``
    (SVG, :mod:`cosim.sweep.page`); above :data:`DENSE_SAMPLES` samples the
    points are rasterized inside the SVG, so the page does not grow with the samples.
Sobol indices (``sobol.csv``, ``sobol.md``, ``figures/sobol.png``)
    First-order S1 and total ST of each metric for each design dimension,
    :func:`SALib.analyze.sobol.analyze` with ``calc_second_order=False`` on the runs
    in Saltelli's order (:mod:`cosim.sweep.sampling`), in the unit-cube coordinates
    the design drew. A group of D + 2 runs with a failed or non-finite run is left
    out (all of it: the estimators need the whole group). The bootstrap of the 95 %
    confidence half-widths is seeded with the campaign's seed + 1 (SALib takes 0 as
    "no seed"): the same folder gives the same ``sobol.csv``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from cosim.sweep.spec import SweepSpec

if TYPE_CHECKING:
    import numpy.typing as npt
    from matplotlib.axes import Axes
    from matplotlib.axis import Axis
    from matplotlib.figure import Figure
    from matplotlib.ticker import ScalarFormatter
    from pandas import DataFrame, Series

ECDF_METRICS = ("t_c", "rmse_ss_e_d", "rmse_ss_e_theta")
PLOTTED_METRICS = ("t_c", "rmse_ss_e_d", "rmse_ss_e_theta", "max_overshoot_e_theta", "u_max")
SOBOL_METRICS = ("t_c", "rmse_ss_e_d", "rmse_ss_e_theta", "u_max")


def _finite(values: npt.ArrayLike) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    return array[np.isfinite(array)]


def robustness_table(frame: DataFrame, spec: SweepSpec) -> dict[str, Any]:
    """The numbers of the robustness table (see the module docstring)."""
    import pandas as pd

    n = len(frame)
    completed = frame["status"] == "completed"
    # no t_c column when no sample has finished yet (an interrupted sweep's summary)
    t_c = frame["t_c"].astype(float) if "t_c" in frame else pd.Series(np.nan, index=frame.index)
    converged = completed & np.isfinite(t_c)
    values = t_c[converged].to_numpy()
    percentiles = {f"t_c_p{p}": (float(np.percentile(values, p)) if len(values) else None) for p in (50, 90, 99)}
    worst_index = None
    never = frame.index[completed & ~np.isfinite(t_c)]
    if len(never):
        worst_index = never[0]
    elif len(values):
        worst_index = t_c[converged].idxmax()
    worst = None
    if worst_index is not None:
        row = frame.loc[worst_index]
        worst = {
            "index": int(row["index"]),
            "key": row["key"],
            "t_c": None if not math.isfinite(float(t_c[worst_index])) else float(t_c[worst_index]),
            "parameters": {k: _plain(row[k]) for k in spec.keys},
        }
    return {
        "samples": n,
        "completed": int(completed.sum()),
        "failed": int((frame["status"] == "failed").sum()),
        "converged": int(converged.sum()),
        "share_converged": float(converged.sum()) / n if n else None,
        **percentiles,
        "worst": worst,
    }


def _plain(value: Any) -> Any:
    return value.item() if hasattr(value, "item") else value


def format_robustness(table: dict[str, Any]) -> str:
    """The robustness table as Markdown."""

    def seconds(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.3g} s"

    row = (
        f"| {table['samples']} | {table['completed']} | {table['failed']} | "
        f"{table['converged']} ({100 * (table['share_converged'] or 0):.1f} %) | {seconds(table['t_c_p50'])} | "
        f"{seconds(table['t_c_p90'])} | {seconds(table['t_c_p99'])} |"
    )
    lines = [
        "| samples | completed | failed | converged | t_c p50 | t_c p90 | t_c p99 |",
        "|---:|---:|---:|---:|---:|---:|---:|",
        row,
    ]
    worst = table["worst"]
    if worst is not None:
        params = ", ".join(
            f"{k.split('.')[-1]} = {v:.4g}" if isinstance(v, float) else f"{k.split('.')[-1]} = {v}"
            for k, v in worst["parameters"].items()
        )
        lines += [
            "",
            f"Worst case: sample {worst['index']} ({worst['key']}), t_c = "
            + ("never (not converged)" if worst["t_c"] is None else f"{worst['t_c']:.3g} s")
            + f"; {params}",
        ]
    return "\n".join(lines) + "\n"


def sobol_indices(frame: DataFrame, spec: SweepSpec, metrics: Sequence[str] = SOBOL_METRICS) -> DataFrame:
    """First-order and total Sobol indices per metric and dimension (a DataFrame), SALib's estimators."""
    import pandas as pd
    from SALib.analyze import sobol

    dims = spec.dimensions
    d = len(dims)
    group = d + 2
    n_groups = len(frame) // group
    problem = {"num_vars": d, "names": list(dims), "bounds": [[0.0, 1.0]] * d}
    rows = []
    for metric in metrics:
        if metric not in frame:
            continue
        y = frame[metric].astype(float).to_numpy()[: n_groups * group].reshape(n_groups, group)
        ok = np.isfinite(y).all(axis=1) & (
            frame["status"].to_numpy()[: n_groups * group].reshape(n_groups, group) == "completed"
        ).all(axis=1)
        y = y[ok]
        if len(y) < 2 or np.var(y) == 0:
            continue
        # the bootstrap of the confidence intervals seeded by the campaign: seed + 1, since SALib
        # takes 0 (the default campaign seed) as no seed, and sobol.csv then changed run to run
        result = sobol.analyze(
            problem, y.reshape(-1), calc_second_order=False, print_to_console=False, seed=spec.seed + 1
        )
        for k, name in enumerate(dims):
            rows.append(
                {
                    "metric": metric,
                    "parameter": name,
                    "S1": float(result["S1"][k]),
                    "S1_conf": float(result["S1_conf"][k]),
                    "ST": float(result["ST"][k]),
                    "ST_conf": float(result["ST_conf"][k]),
                    "groups": len(y),
                }
            )
    return pd.DataFrame(rows, columns=["metric", "parameter", "S1", "S1_conf", "ST", "ST_conf", "groups"])


def format_sobol(indices: DataFrame) -> str:
    """The Sobol indices as a Markdown table (estimate +- SALib's 95 % bootstrap half-width)."""
    lines = ["| metric | parameter | S1 | ST | groups |", "|---|---|---:|---:|---:|"]
    for row in indices.itertuples():
        lines.append(
            f"| {row.metric} | {row.parameter} | {row.S1:.3f} ± {row.S1_conf:.3f} | "
            f"{row.ST:.3f} ± {row.ST_conf:.3f} | {row.groups} |"
        )
    return "\n".join(lines) + "\n"


def _metric_label(metric: str) -> str:
    from cosim.metrics import METRIC_UNITS
    from cosim.report.labels import metric_title, with_unit

    return with_unit(metric_title(metric), METRIC_UNITS.get(metric, ""))


def _readable_ticks(axis: Axis) -> None:
    """At most five ticks, small or large numbers with a common power of ten (no run-together labels)."""
    from matplotlib.ticker import MaxNLocator

    axis.set_major_locator(MaxNLocator(5))
    # the default formatter of the linear axes drawn here
    cast("ScalarFormatter", axis.get_major_formatter()).set_powerlimits((-2, 3))


def _panels(ncols: int, *, width: float, height: float, title: str | None = None) -> tuple[Figure, list[Axes]]:
    from cosim.report.plot import new_figure

    fig, axes = new_figure(1, ncols, title=title, width=width, height=height, sharex=False)
    return fig, list(axes[0])


#: Above this many samples the points and ECDF steps are rasterized inside a vector figure
#: (the SVG of report.html), so its size follows the figure's pixels, not the sample count.
DENSE_SAMPLES = 200


@dataclass(frozen=True)
class SweepFigure:
    """One figure of a sweep, drawn once for its PNG file (``figures/<stem>.png`` at
    ``dpi``) and for report.html (SVG)."""

    stem: str
    caption: str
    figure: Figure
    dpi: float


def failure_kinds(frame: DataFrame) -> Series:
    """Each sample's kind of failure (a Series, ``""`` for a sample that did not fail).

    ``failure_kind`` of the isolated runner (``crash``, ``hang``, ``timeout``,
    ``error``, ``worker-lost``) when it has one; a run that ended itself with a failed
    status (an error the run caught and recorded) has none there: ``"error in the run"``,
    or ``"terminated by the FMU"`` when its run status says so.
    """
    import pandas as pd

    failed = (frame["status"] == "failed").to_numpy()
    kinds = (
        frame["failure_kind"].astype("string").fillna("").to_numpy(dtype=object)
        if "failure_kind" in frame
        else np.full(len(frame), "", dtype=object)
    )
    run_status = (
        frame["run_status"].astype("string").fillna("").to_numpy(dtype=object)
        if "run_status" in frame
        else np.full(len(frame), "", dtype=object)
    )
    out = []
    for is_failed, kind, status in zip(failed, kinds, run_status, strict=True):
        if not is_failed:
            out.append("")
        elif kind:
            out.append(str(kind))
        else:
            out.append("terminated by the FMU" if status == "terminated" else "error in the run")
    return pd.Series(out, index=frame.index, dtype=object)


def sweep_figures(frame: DataFrame, spec: SweepSpec, *, indices: DataFrame | None = None) -> list[SweepFigure]:
    """The figures of a sweep (see the module docstring), none written: the ECDFs, each
    metric against each numeric swept parameter, where the failures lie and, given the
    Sobol ``indices`` with rows, their bar chart."""
    figures = []
    dense = len(frame) > DENSE_SAMPLES
    completed = frame[frame["status"] == "completed"]

    def has_values(metric: str) -> bool:
        return metric in completed and len(_finite(completed[metric])) > 0

    def left_out(names: tuple[str, ...], drawn: list[str]) -> str:
        missing = [m for m in names if m not in drawn]
        return f"; left out, no completed sample has a value: {', '.join(missing)}" if missing else ""

    # t_c always (an empty ECDF: none converged); a metric no completed sample has is left out, not drawn empty
    ecdf_metrics = [m for m in ECDF_METRICS if m == "t_c" or has_values(m)]
    fig, axes = _panels(
        len(ecdf_metrics),
        width=max(4.0 * len(ecdf_metrics), 6.5),  # room for the title over a single panel
        height=3.4,
        title=f"ECDF over {len(frame)} samples (not converged / failed: missing mass)",
    )
    for ax, metric in zip(axes, ecdf_metrics, strict=True):
        values = np.sort(_finite(completed[metric])) if metric in completed else np.array([])
        if len(values):
            ax.step(values, np.arange(1, len(values) + 1) / len(frame), where="post", rasterized=dense)
        ax.set_xlabel(_metric_label(metric))
        ax.set_ylabel("share of all samples")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        _readable_ticks(ax.xaxis)
    figures.append(
        SweepFigure(
            "ecdf",
            "ECDF over every sample of " + ", ".join(ecdf_metrics) + left_out(ECDF_METRICS, ecdf_metrics),
            fig,
            110,
        )
    )
    numeric_keys = numeric_parameters(frame, spec)
    metrics = [m for m in PLOTTED_METRICS if has_values(m)]
    for key in numeric_keys if metrics else ():
        fig, axes = _panels(len(metrics), width=3.2 * len(metrics), height=3.0)
        for ax, metric in zip(axes, metrics, strict=True):
            ax.plot(completed[key], completed[metric].astype(float), ".", ms=4, rasterized=dense)
            ax.set_xlabel(key.split(".")[-1])
            ax.set_ylabel(_metric_label(metric))
            ax.grid(alpha=0.3)
            _readable_ticks(ax.xaxis)
            _readable_ticks(ax.yaxis)
        stem = f"metric_vs_{key.replace('.', '_')}"
        caption = f"{', '.join(metrics)} against {key} (completed samples)" + left_out(PLOTTED_METRICS, metrics)
        figures.append(SweepFigure(stem, caption, fig, 100))
    if len(numeric_keys) >= 1:
        x = numeric_keys[0]
        y = numeric_keys[1] if len(numeric_keys) > 1 else None
        fig, (ax,) = _panels(1, width=5, height=4)
        kinds = failure_kinds(frame)
        groups = [("completed", frame["status"] == "completed", "o")]
        groups += [(f"failed: {k}", kinds == k, "x") for k in sorted(set(kinds) - {""})]
        missing = frame["status"] == "missing"
        if missing.any():  # an interrupted sweep
            groups.append(("missing (not run yet)", missing, "."))
        for label, mask, marker in groups:
            ys = frame.loc[mask, y] if y else np.zeros(int(mask.sum()))
            ax.plot(frame.loc[mask, x], ys, marker, ms=4, label=label, rasterized=dense)
        ax.set_xlabel(x)
        ax.set_ylabel(y or "")
        ax.set_title("where the failures lie")
        ax.legend(fontsize=7)
        _readable_ticks(ax.xaxis)
        where = f"{x} and {y}" if y else x
        figures.append(SweepFigure("failures", f"every sample over {where}, failed ones by kind", fig, 100))
    if indices is not None and len(indices):
        figures.append(
            SweepFigure("sobol", "first-order (S1) and total (ST) Sobol indices", _sobol_figure(indices), 100)
        )
    return figures


def numeric_parameters(frame: DataFrame, spec: SweepSpec) -> list[str]:
    """The design dimensions whose values are numbers (the ones drawn on an axis)."""
    return [k for k in spec.dimensions if k in frame and np.issubdtype(np.asarray(frame[k]).dtype, np.number)]


def _sobol_figure(indices: DataFrame) -> Figure:
    metrics = list(dict.fromkeys(indices["metric"]))
    fig, axes = _panels(len(metrics), width=4 * len(metrics), height=3.4)
    for ax, metric in zip(axes, metrics, strict=True):
        part = indices[indices["metric"] == metric]
        x = np.arange(len(part))
        ax.bar(x - 0.2, part["S1"], 0.4, yerr=part["S1_conf"], label="first order S1")
        ax.bar(x + 0.2, part["ST"], 0.4, yerr=part["ST_conf"], label="total ST")
        ax.set_xticks(x, [p.split(".")[-1] for p in part["parameter"]], rotation=45)
        ax.set_title(_metric_label(metric))
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=7)
    return fig
