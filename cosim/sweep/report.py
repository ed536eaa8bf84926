"""What a sweep shows: the robustness table, the figures, and (``--design sobol``) Sobol indices.

Robustness table (``robustness.md``, ``robustness.json``)
    The share of samples that converged (completed with a finite ``t_c``: both
    errors inside their tolerance band from ``t_c`` on), ``t_c`` at the 50th, 90th and
    99th percentiles over the converged samples (numpy's linear interpolation), and
    the worst case: the sample with the largest ``t_c`` (a sample that never
    converged is worse than any that did), with its parameters. Beside them the
    physical limit: ``t_floor`` over the samples that have one (least and largest: one
    value when the design model and the initial error are not swept) and ``t_c /
    t_floor`` at the same three percentiles over the converged samples that have it.
    For each requirement of the scenario (:func:`requirements_table`): the share of
    all samples that met it (a failed sample was not judged, so it did not), the
    smallest robustness over the judged samples and the sample that has it, with its
    parameters.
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
from collections.abc import Mapping, Sequence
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

#: Units of the scenario keys a sweep may vary, as the scenario file takes them (SI;
#: shared/spec/scenarios.md). ``plant.parameters.*`` are the FMU's own variables: their
#: units are read from the FMU (:func:`parameter_units`).
SCENARIO_KEY_UNITS: dict[str, str] = {
    "simulation.start": "s",
    "simulation.stop": "s",
    "simulation.step": "s",
    "plant.initial_state.d": "m",
    "plant.initial_state.theta": "rad",
    "plant.initial_state.d_dot": "m/s",
    "plant.initial_state.theta_dot": "rad/s",
    "actuator_fault.bias": "N",
    "disturbance.random_gain": "1",
    "metrics.tolerance_e_d": "m",
    "metrics.tolerance_e_theta": "rad",
    "metrics.steady_start": "s",
}
#: Units of the design model's parameters (``design.parameters.*``, shared/spec/plant.md).
DESIGN_PARAMETER_UNITS: dict[str, str] = {
    "Mc": "kg",
    "Mp": "kg",
    "lg": "m",
    "Ir": "kg.m2",
    "eta_c": "N.s/m",
    "eta_p": "N.m.s/rad",
    "g": "m/s2",
}
#: What an axis says of a parameter whose unit is not known (no unit declared by the FMU,
#: the FMU not readable, or a key of no table above).
UNKNOWN_UNIT = "unit unknown"
PLOTTED_METRICS = ("t_c", "rmse_ss_e_d", "rmse_ss_e_theta", "max_overshoot_e_theta", "u_max")
SOBOL_METRICS = ("t_c", "rmse_ss_e_d", "rmse_ss_e_theta", "u_max")


def _finite(values: npt.ArrayLike) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    return array[np.isfinite(array)]


def robustness_table(
    frame: DataFrame, spec: SweepSpec, requirements: Mapping[str, Mapping[str, str]] | None = None
) -> dict[str, Any]:
    """The numbers of the robustness table (see the module docstring); ``requirements``:
    see :func:`requirements_table` (the entry ``"requirements"`` is there when the
    summary has requirement columns)."""
    import pandas as pd

    n = len(frame)
    completed = frame["status"] == "completed"
    # no t_c column when no sample has finished yet (an interrupted sweep's summary)
    t_c = frame["t_c"].astype(float) if "t_c" in frame else pd.Series(np.nan, index=frame.index)
    converged = completed & np.isfinite(t_c)
    values = t_c[converged].to_numpy()
    percentiles = {f"t_c_p{p}": (float(np.percentile(values, p)) if len(values) else None) for p in (50, 90, 99)}
    floors = _finite(frame["t_floor"]) if "t_floor" in frame else np.empty(0)
    ratio = frame["ratio_t_c_t_floor"].astype(float) if "ratio_t_c_t_floor" in frame else None
    ratios = _finite(ratio[converged]) if ratio is not None else np.empty(0)
    percentiles.update(
        {f"t_c_over_t_floor_p{p}": (float(np.percentile(ratios, p)) if len(ratios) else None) for p in (50, 90, 99)}
    )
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
    table: dict[str, Any] = {
        "samples": n,
        "completed": int(completed.sum()),
        "failed": int((frame["status"] == "failed").sum()),
        "converged": int(converged.sum()),
        "share_converged": float(converged.sum()) / n if n else None,
        "t_floor_min": float(floors.min()) if len(floors) else None,
        "t_floor_max": float(floors.max()) if len(floors) else None,
        **percentiles,
        "worst": worst,
    }
    judged = requirements_table(frame, spec, requirements)
    if judged:
        table["requirements"] = judged
    return table


def requirements_table(
    frame: DataFrame, spec: SweepSpec, requirements: Mapping[str, Mapping[str, str]] | None = None
) -> list[dict[str, Any]]:
    """Per requirement: samples met and judged, share met, the smallest robustness and its sample.

    ``requirements`` (sweep.json's: name -> formula and unit) gives the order, the
    formulas and the units; without it the names come from the summary's
    ``requirement.<name>.robustness`` columns.
    """
    from cosim.sweep.store import REQUIREMENT_PREFIX

    suffix = ".robustness"
    names = [
        c[len(REQUIREMENT_PREFIX) : -len(suffix)]
        for c in frame
        if c.startswith(REQUIREMENT_PREFIX) and c.endswith(suffix)
    ]
    if requirements:
        names = [name for name in requirements if name in names] + [n for n in names if n not in requirements]
    out = []
    n = len(frame)
    for name in names:
        rho = frame[f"{REQUIREMENT_PREFIX}{name}{suffix}"].astype(float)
        verdict = frame[f"{REQUIREMENT_PREFIX}{name}.verdict"].astype("string").fillna("not judged")
        met = int((verdict == "met").sum())
        judged = int(verdict.isin(["met", "violated"]).sum())
        finite = rho[np.isfinite(rho)]
        least = None
        if len(finite):
            at = finite.idxmin()
            row = frame.loc[at]
            least = {
                "index": int(row["index"]),
                "key": row["key"],
                "robustness": float(finite[at]),
                "verdict": str(verdict[at]),
                "parameters": {k: _plain(row[k]) for k in spec.keys},
            }
        info = (requirements or {}).get(name) or {}
        out.append(
            {
                "name": name,
                "formula": info.get("formula"),
                "unit": info.get("unit"),
                "samples": n,
                "judged": judged,
                "met": met,
                "share_met": met / n if n else None,
                "least": least,
            }
        )
    return out


def _plain(value: Any) -> Any:
    return value.item() if hasattr(value, "item") else value


def format_robustness(table: dict[str, Any]) -> str:
    """The robustness table as Markdown."""

    def seconds(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.3g} s"

    def times(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.3g}"

    row = (
        f"| {table['samples']} | {table['completed']} | {table['failed']} | "
        f"{table['converged']} ({100 * (table['share_converged'] or 0):.1f} %) | {seconds(table['t_c_p50'])} | "
        f"{seconds(table['t_c_p90'])} | {seconds(table['t_c_p99'])} |"
    )
    low, high = table.get("t_floor_min"), table.get("t_floor_max")
    floor = seconds(low) if low == high else f"{seconds(low)} - {seconds(high)}"
    lines = [
        "| samples | completed | failed | converged | t_c p50 | t_c p90 | t_c p99 |",
        "|---:|---:|---:|---:|---:|---:|---:|",
        row,
        "",
        "| t_floor | t_c / t_floor p50 | t_c / t_floor p90 | t_c / t_floor p99 |",
        "|---:|---:|---:|---:|",
        f"| {floor} | " + " | ".join(times(table.get(f"t_c_over_t_floor_p{p}")) for p in (50, 90, 99)) + " |",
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
    if table.get("requirements"):
        lines += [
            "",
            "| requirement | met | share met | least robustness | sample with it |",
            "|---|---:|---:|---:|---|",
        ]
        for entry in table["requirements"]:
            least = entry["least"]
            unit = f" {entry['unit']}" if entry.get("unit") else ""
            where = (
                "n/a"
                if least is None
                else f"sample {least['index']} ({least['key']}): " + _parameter_text(least["parameters"])
            )
            lines.append(
                f"| {entry['name']} | {entry['met']} of {entry['samples']} | {100 * (entry['share_met'] or 0):.1f} % | "
                + ("n/a" if least is None else f"{least['robustness']:.4g}{unit}")
                + f" | {where} |"
            )
    return "\n".join(lines) + "\n"


def _parameter_text(parameters: Mapping[str, Any]) -> str:
    return ", ".join(
        f"{k.split('.')[-1]} = {v:.4g}" if isinstance(v, float) else f"{k.split('.')[-1]} = {v}"
        for k, v in parameters.items()
    )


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


def parameter_units(keys: Sequence[str], *, fmu_path: str | None = None) -> dict[str, str]:
    """The unit of each swept key (as written in the result files: ``"kg.m2"``; ``"1"``
    dimensionless), or :data:`UNKNOWN_UNIT`.

    ``plant.parameters.NAME``: the unit the FMU at ``fmu_path`` (sweep.json's ``fmu``)
    declares for its variable NAME (``"1"`` when it declares none: an integer mode, a
    switch); ``design.parameters.NAME``: :data:`DESIGN_PARAMETER_UNITS`; any other key:
    :data:`SCENARIO_KEY_UNITS`.
    """
    fmu_units: dict[str, str] | None = None
    if fmu_path and any(k.startswith("plant.parameters.") for k in keys):
        from cosim.errors import CosimError
        from cosim.fmi.variables import read_fmu_variables

        try:
            fmu_units = {v.name: v.unit for v in read_fmu_variables(fmu_path).variables}
        except (CosimError, OSError, ValueError):
            fmu_units = None  # the FMU moved or is unreadable: the units stay unknown
    units = {}
    for key in keys:
        head, _, name = key.rpartition(".")
        if head == "plant.parameters":
            known = fmu_units.get(name) if fmu_units is not None else None
            units[key] = UNKNOWN_UNIT if known is None else (known or "1")
        elif head == "design.parameters":
            units[key] = DESIGN_PARAMETER_UNITS.get(name, UNKNOWN_UNIT)
        else:
            units[key] = SCENARIO_KEY_UNITS.get(key, UNKNOWN_UNIT)
    return units


def parameter_label(key: str, units: Mapping[str, str] | None) -> str:
    """An axis label of a swept key: its last part with its unit, ``"Mc (kg)"``,
    ``"fault_mode (dimensionless)"``, ``"x (unit unknown)"``."""
    from cosim.report.labels import typeset_unit

    unit = (units or {}).get(key, UNKNOWN_UNIT)
    shown = typeset_unit(unit) or "dimensionless"
    return f"{key.split('.')[-1]} ({shown})"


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


#: Scatter (and Sobol) panels per row: at most 3 x 3.6 in, shown at the page's width
#: with no text under 10 px.
SCATTER_COLUMNS = 3
#: The width (px) at which report.html shows a figure, at most: its text column (70em of 16 px).
PAGE_WIDTH_PX = 1120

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


def sweep_figures(
    frame: DataFrame,
    spec: SweepSpec,
    *,
    indices: DataFrame | None = None,
    units: Mapping[str, str] | None = None,
) -> list[SweepFigure]:
    """The figures of a sweep (see the module docstring), none written: the ECDFs, each
    metric against each numeric swept parameter, where the failures lie (only when a
    sample failed) and, given the Sobol ``indices`` with rows, their bar chart.

    ``units``: each swept key's unit (:func:`parameter_units`), on the parameter axes.
    A metric with the same value in every completed sample
    (:func:`cosim.report.bars.common_value`) gets no scatter panel: the caption says so.
    The scatter panels wrap into rows of :data:`SCATTER_COLUMNS`, so that at the
    page's width (:data:`PAGE_WIDTH_PX`) no text is smaller than 10 px.
    """
    from cosim.report.bars import common_value
    from cosim.report.plot import new_figure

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
        ax.set_ylabel("share of all samples (dimensionless)")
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
    with_values = [m for m in PLOTTED_METRICS if has_values(m)]
    same = {m: common_value(list(_finite(completed[m]))) for m in with_values}
    metrics = [m for m in with_values if same[m] is None]
    flat = "".join(
        f"; no panel of {m}: {value:.4g} in every completed sample" for m, value in same.items() if value is not None
    )
    for key in numeric_keys if metrics else ():
        ncols = min(SCATTER_COLUMNS, len(metrics))
        nrows = math.ceil(len(metrics) / ncols)
        fig, grid = new_figure(nrows, ncols, width=3.6 * ncols, height=3.0 * nrows, sharex=True)
        axes = list(grid.ravel())
        for ax in axes[len(metrics) :]:
            ax.remove()  # no empty panels
        for index, (ax, metric) in enumerate(zip(axes[: len(metrics)], metrics, strict=True)):
            ax.plot(completed[key], completed[metric].astype(float), ".", ms=4, rasterized=dense)
            if index + ncols >= len(metrics):  # the lowest panel of its column
                ax.set_xlabel(parameter_label(key, units))
                ax.tick_params(labelbottom=True)
            ax.set_ylabel(_metric_label(metric))
            ax.grid(alpha=0.3)
            _readable_ticks(ax.xaxis)
            _readable_ticks(ax.yaxis)
        stem = f"metric_vs_{key.replace('.', '_')}"
        caption = (
            f"{', '.join(metrics)} against {key} (completed samples)" + left_out(PLOTTED_METRICS, with_values) + flat
        )
        figures.append(SweepFigure(stem, caption, fig, 100))
    if len(numeric_keys) >= 1 and (frame["status"] == "failed").any():  # no failure map without failures
        figures.append(_failure_map(frame, numeric_keys, units, dense))
    if indices is not None and len(indices):
        figures.append(
            SweepFigure("sobol", "first-order (S1) and total (ST) Sobol indices", _sobol_figure(indices, units), 100)
        )
    return figures


def _failure_map(
    frame: DataFrame, numeric_keys: list[str], units: Mapping[str, str] | None, dense: bool
) -> SweepFigure:
    """Every sample over the first one or two numeric swept keys, the failed ones by kind."""
    x = numeric_keys[0]
    y = numeric_keys[1] if len(numeric_keys) > 1 else None
    fig, (ax,) = _panels(1, width=5.5, height=4)
    kinds = failure_kinds(frame)
    groups = [("completed", frame["status"] == "completed", "o")]
    groups += [(f"failed: {k}", kinds == k, "x") for k in sorted(set(kinds) - {""})]
    missing = frame["status"] == "missing"
    if missing.any():  # an interrupted sweep
        groups.append(("missing (not run yet)", missing, "."))
    for label, mask, marker in groups:
        ys = frame.loc[mask, y] if y else np.zeros(int(mask.sum()))
        ax.plot(frame.loc[mask, x], ys, marker, ms=4, label=label, rasterized=dense)
    ax.set_xlabel(parameter_label(x, units))
    ax.set_ylabel(parameter_label(y, units) if y else "(one parameter swept: no second axis)")
    if not y:
        ax.set_yticks([])
    ax.set_title("where the failures lie")
    ax.legend(fontsize="small")
    _readable_ticks(ax.xaxis)
    where = f"{x} and {y}" if y else x
    return SweepFigure("failures", f"every sample over {where}, failed ones by kind", fig, 100)


def numeric_parameters(frame: DataFrame, spec: SweepSpec) -> list[str]:
    """The design dimensions whose values are numbers (the ones drawn on an axis)."""
    return [k for k in spec.dimensions if k in frame and np.issubdtype(np.asarray(frame[k]).dtype, np.number)]


def _sobol_figure(indices: DataFrame, units: Mapping[str, str] | None = None) -> Figure:
    from cosim.report.plot import new_figure

    metrics = list(dict.fromkeys(indices["metric"]))
    ncols = min(SCATTER_COLUMNS, len(metrics))
    nrows = math.ceil(len(metrics) / ncols)
    fig, grid = new_figure(nrows, ncols, width=4.0 * ncols, height=3.6 * nrows, sharex=False)
    axes = list(grid.ravel())
    for ax in axes[len(metrics) :]:
        ax.remove()
    for ax, metric in zip(axes[: len(metrics)], metrics, strict=True):
        part = indices[indices["metric"] == metric]
        x = np.arange(len(part))
        ax.bar(x - 0.2, part["S1"], 0.4, yerr=part["S1_conf"], label="first order S1")
        ax.bar(x + 0.2, part["ST"], 0.4, yerr=part["ST_conf"], label="total ST")
        ax.set_xticks(x, [parameter_label(p, units) for p in part["parameter"]], rotation=45)
        ax.set_ylabel("Sobol index (dimensionless)")
        ax.set_title(_metric_label(metric))
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize="small")
    return fig
